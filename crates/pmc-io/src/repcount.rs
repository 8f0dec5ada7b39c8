//! The RepCount split layout (`keypoints_xy_u16.npy`, `detected_u8.npy`, `index.csv`): a dataset of
//! many sequences with repetition labels. The simulator writes the same layout.

use crate::error::{Context, Error, Result};
use crate::{atomic_write, npy};
use pmc_motion::{CoordSpace, Dataset, Item, Labels, Layout, Sequence, SourceMeta};
use std::path::Path;

pub const KEYPOINTS_FILE: &str = "keypoints_xy_u16.npy";
pub const DETECTED_FILE: &str = "detected_u8.npy";
pub const INDEX_FILE: &str = "index.csv";
const HEADER: &str = "seq,name,offset,num_frames,type,count,cycles,cycle_types,transcript";

/// Whether `dir` looks like a RepCount-layout dataset.
pub fn is_repcount_dir(dir: &Path) -> bool {
    dir.is_dir() && dir.join(KEYPOINTS_FILE).is_file() && dir.join(INDEX_FILE).is_file()
}

/// Reads a RepCount-layout directory. Frames marked undetected (or all zero) become missing.
pub fn read_repcount(dir: &Path) -> Result<Dataset> {
    let kp_path = dir.join(KEYPOINTS_FILE);
    let det_path = dir.join(DETECTED_FILE);
    let idx_path = dir.join(INDEX_FILE);
    if !dir.is_dir() {
        return Err(Error::new(dir, "not a directory"));
    }
    let kp = npy::parse(&std::fs::read(&kp_path).ctx(&kp_path)?).map_err(|e| Error::new(&kp_path, e))?;
    if kp.shape.len() != 3 || kp.shape[2] != 2 {
        return Err(Error::new(&kp_path, format!("expected shape (N, J, 2), found {:?}", kp.shape)));
    }
    let (n, j) = (kp.shape[0], kp.shape[1]);
    let layout = Layout::from_num_joints(j)
        .ok_or_else(|| Error::new(&kp_path, format!("{j} joints per frame matches no known layout")))?;
    let scale = match kp.dtype {
        npy::Dtype::U16 => 1.0 / 65535.0,
        npy::Dtype::F32 | npy::Dtype::F64 => 1.0,
        other => return Err(Error::new(&kp_path, format!("unsupported dtype {other:?} (expected uint16)"))),
    };
    let detected: Vec<bool> = if det_path.exists() {
        let d = npy::parse(&std::fs::read(&det_path).ctx(&det_path)?).map_err(|e| Error::new(&det_path, e))?;
        if d.shape != [n] {
            return Err(Error::new(&det_path, format!("expected shape ({n},), found {:?}", d.shape)));
        }
        d.data.iter().map(|&v| v != 0.0).collect()
    } else {
        (0..n).map(|t| kp.data[t * j * 2..(t + 1) * j * 2].iter().any(|&v| v != 0.0)).collect()
    };
    let text = std::fs::read_to_string(&idx_path).ctx(&idx_path)?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    match lines.next() {
        Some((_, h)) if h.trim() == HEADER => {}
        Some((_, h)) => return Err(Error::new(&idx_path, format!("unexpected header '{h}' (want '{HEADER}')"))),
        None => return Err(Error::new(&idx_path, "empty index")),
    }
    let mut items = Vec::new();
    // Sequence name -> its 1-based line: later steps key sequences by name (one output file each).
    let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for (ln, line) in lines {
        let bad = |m: String| Error::new(&idx_path, format!("line {}: {m}", ln + 1));
        let f = split_csv_line(line).map_err(|m| bad(m.to_string()))?;
        let f: Vec<&str> = f.iter().map(String::as_str).collect();
        if f.len() != 9 {
            return Err(bad(format!("expected 9 fields, found {}", f.len())));
        }
        let name = f[1].trim();
        if let Some(first) = seen.insert(name.to_string(), ln + 1) {
            return Err(bad(format!("sequence name '{name}' repeats line {first} (names must be unique)")));
        }
        let num = |s: &str, what: &str| s.trim().parse::<usize>().map_err(|_| bad(format!("bad {what} '{s}'")));
        let offset = num(f[2], "offset")?;
        let frames = num(f[3], "num_frames")?;
        let count = num(f[5], "count")?;
        if offset.checked_add(frames).is_none_or(|e| e > n) {
            return Err(bad(format!("rows {offset}..{} exceed the {n} frames of {KEYPOINTS_FILE}", offset + frames)));
        }
        let mut cycles = Vec::new();
        for c in f[6].split(';').filter(|c| !c.trim().is_empty()) {
            let (a, b) = c.split_once('-').ok_or_else(|| bad(format!("bad cycle '{c}'")))?;
            let (a, b) = (num(a, "cycle start")?, num(b, "cycle end")?);
            if a > b || b > frames {
                return Err(bad(format!("cycle {a}-{b} outside the sequence's {frames} frames")));
            }
            cycles.push((a, b));
        }
        let cycle_types: Vec<String> =
            f[7].split(';').filter(|c| !c.trim().is_empty()).map(|s| s.trim().to_string()).collect();
        if cycle_types.len() != cycles.len() {
            return Err(bad(format!("{} cycles but {} cycle types", cycles.len(), cycle_types.len())));
        }
        let mut xy = Vec::with_capacity(frames * j);
        let mut conf = Vec::with_capacity(frames * j);
        for t in offset..offset + frames {
            for jj in 0..j {
                if detected[t] {
                    let b = (t * j + jj) * 2;
                    xy.push([kp.data[b] * scale, kp.data[b + 1] * scale]);
                    conf.push(1.0);
                } else {
                    xy.push([f64::NAN, f64::NAN]);
                    conf.push(0.0);
                }
            }
        }
        let seq = Sequence::new(layout, xy, conf, CoordSpace::UnitPerFrame)
            .map_err(|e| bad(e.to_string()))?
            .with_source(SourceMeta {
                name: name.to_string(),
                path: Some(dir.display().to_string()),
                format: "repcount".into(),
                image_size: None,
                first_frame: 0,
            });
        let labels = Labels {
            exercise: f[4].trim().to_string(),
            count,
            cycles,
            cycle_types,
            transcript: f[8].trim().to_string(),
        };
        items.push(Item { sequence: seq, labels: Some(labels) });
    }
    Ok(Dataset { items })
}

/// Writes a dataset in the RepCount layout. Positions must be in [0, 1] (apply per-frame
/// normalisation first); missing frames are written as zeros with `detected = 0`, exactly as upstream.
pub fn write_repcount(dataset: &Dataset, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).ctx(dir)?;
    let Some(first) = dataset.items.first() else {
        return Err(Error::new(dir, "refusing to write an empty dataset"));
    };
    let layout = first.sequence.layout();
    let j = layout.num_joints();
    if Layout::from_num_joints(j) != Some(layout) {
        // The layout stores no layout name: a reader takes it from the joint count.
        return Err(Error::new(dir, format!(
            "a {layout} dataset cannot be stored in the RepCount layout: it would read back as {} (same joint count); map it first (--to-layout common13)",
            Layout::from_num_joints(j).map(|l| l.name()).unwrap_or("no layout")
        )));
    }
    let mut kp: Vec<u16> = Vec::new();
    let mut det: Vec<u8> = Vec::new();
    let mut index = String::from(HEADER);
    index.push('\n');
    let mut offset = 0;
    for (k, item) in dataset.items.iter().enumerate() {
        let s = &item.sequence;
        if s.layout() != layout {
            return Err(Error::new(dir, format!("sequence {k} is {} but the dataset is {layout}", s.layout())));
        }
        for t in 0..s.num_frames() {
            let detected = s.frame_detected(t);
            det.push(detected as u8);
            for p in s.frame(t) {
                for v in p {
                    if detected && v.is_nan() {
                        return Err(Error::new(dir, format!(
                            "sequence {k} frame {t}: a single missing joint cannot be stored in the RepCount layout (it marks whole frames only); interpolate missing joints first"
                        )));
                    }
                    if detected && !(-1e-9..=1.0 + 1e-9).contains(v) {
                        return Err(Error::new(dir, format!("sequence {k} frame {t}: coordinate {v} outside [0, 1]")));
                    }
                    kp.push(if detected && !v.is_nan() { (v.clamp(0.0, 1.0) * 65535.0).round() as u16 } else { 0 });
                }
            }
        }
        let l = item.labels.clone().unwrap_or_default();
        let cycles: Vec<String> = l.cycles.iter().map(|(a, b)| format!("{a}-{b}")).collect();
        index.push_str(&format!(
            "{k},{},{offset},{},{},{},{},{},{}\n",
            s.source.name.replace(',', "_"),
            s.num_frames(),
            l.exercise,
            l.count,
            cycles.join(";"),
            l.cycle_types.join(";"),
            quote_csv(&l.transcript)
        ));
        offset += s.num_frames();
    }
    let mut buf = Vec::new();
    npy::write_u16(&mut buf, &[offset, j, 2], &kp).ctx(dir)?;
    atomic_write(&dir.join(KEYPOINTS_FILE), &buf)?;
    let mut buf = Vec::new();
    npy::write_u8(&mut buf, &[offset], &det).ctx(dir)?;
    atomic_write(&dir.join(DETECTED_FILE), &buf)?;
    atomic_write(&dir.join(INDEX_FILE), index.as_bytes())
}

/// Splits one CSV line, honouring double-quoted fields (with `""` escapes).
pub(crate) fn split_csv_line(line: &str) -> std::result::Result<Vec<String>, &'static str> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', false) if cur.is_empty() => quoted = true,
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', true) => quoted = false,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    if quoted {
        return Err("unterminated quoted field");
    }
    out.push(cur);
    Ok(out)
}

fn quote_csv(s: &str) -> String {
    if s.contains([',', '"']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
