//! CSV keypoints: one row per (frame, joint), header required.
//!
//! ```text
//! # pmc layout=coco17 space=pixels fps=30        (optional; written by pmc)
//! frame,joint,x,y,confidence
//! 0,nose,512.5,100.25,0.98
//! 0,left_eye,,,0                                  (empty x, y: missing)
//! ```
//!
//! * Columns are found by name (`frame`, `joint`, `x`, `y`, and optionally `confidence` / `conf` /
//!   `score` / `visibility`), in any order; extra columns are ignored.
//! * `joint` is a 0-based index or a joint name. The layout is, in order of preference: the one given
//!   by the caller, the `# pmc layout=` comment, the smallest layout holding every joint name used,
//!   or the layout whose joint count is the largest index + 1.
//! * Frames run from the smallest to the largest frame number; (frame, joint) pairs without a row,
//!   and rows with empty or `nan` x and y, are missing (a row with x, y and confidence 0 keeps its
//!   position, with confidence 0).
//! * Space: the `# pmc space=` comment, else [`CoordSpace::Pixels`].

use crate::error::{Error, Result};
use crate::repcount::split_csv_line;
use crate::util::{self, Frame, Msg};
use crate::atomic_write;
use pmc_motion::{CoordSpace, Layout, Sequence};
use std::path::Path;

/// Reads a keypoint CSV.
pub fn read_csv(path: &Path) -> Result<Sequence> {
    read_csv_with(path, None)
}

/// Reads a keypoint CSV with a given layout (None: inferred).
pub fn read_csv_with(path: &Path, layout: Option<Layout>) -> Result<Sequence> {
    let bytes = util::read_bytes(path)?;
    let text = std::str::from_utf8(&bytes).map_err(|_| Error::new(path, "not UTF-8 text"))?;
    let (layout, frames, first, space, fps) = parse(text, layout).map_err(|m| Error::new(path, m))?;
    let seq = util::build(path, layout, frames, space, "csv", first)?;
    Ok(seq.with_fps(fps))
}

pub(crate) fn space_from_name(s: &str) -> Option<CoordSpace> {
    Some(match s {
        "pixels" => CoordSpace::Pixels,
        "unit_per_frame" => CoordSpace::UnitPerFrame,
        "unit" => CoordSpace::Unit,
        "canonical" => CoordSpace::Canonical,
        "world" => CoordSpace::World,
        _ => return None,
    })
}

pub(crate) fn space_name(s: CoordSpace) -> &'static str {
    match s {
        CoordSpace::Pixels => "pixels",
        CoordSpace::UnitPerFrame => "unit_per_frame",
        CoordSpace::Unit => "unit",
        CoordSpace::Canonical => "canonical",
        CoordSpace::World => "world",
    }
}

enum JointRef {
    Index(usize),
    Name(String),
}

struct Row {
    line: usize,
    frame: i64,
    joint: JointRef,
    xy: Option<[f64; 2]>,
    conf: f32,
}

#[allow(clippy::type_complexity)]
fn parse(text: &str, given: Option<Layout>) -> Msg<(Layout, Vec<Frame>, usize, CoordSpace, Option<f64>)> {
    let mut meta_layout = None;
    let mut space = CoordSpace::Pixels;
    let mut fps = None;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let header = loop {
        match lines.next() {
            None => return Err("empty CSV (no header)".into()),
            Some((ln, l)) if l.trim_start().starts_with('#') => {
                for kv in l.trim_start().trim_start_matches('#').split_whitespace() {
                    let Some((k, v)) = kv.split_once('=') else { continue };
                    match k {
                        "layout" => {
                            meta_layout = Some(
                                Layout::from_name(v).ok_or_else(|| format!("line {}: unknown layout '{v}'", ln + 1))?,
                            )
                        }
                        "space" => {
                            space = space_from_name(v).ok_or_else(|| format!("line {}: unknown space '{v}'", ln + 1))?
                        }
                        "fps" => {
                            let f: f64 = v.parse().map_err(|_| format!("line {}: bad fps '{v}'", ln + 1))?;
                            if !(f.is_finite() && f > 0.0) {
                                return Err(format!("line {}: bad fps '{v}'", ln + 1));
                            }
                            fps = Some(f);
                        }
                        _ => {}
                    }
                }
            }
            Some((ln, l)) => break (ln, l),
        }
    };
    let cols: Vec<String> = split_csv_line(header.1)
        .map_err(|m| format!("line {}: {m}", header.0 + 1))?
        .into_iter()
        .map(|c| c.trim().to_ascii_lowercase())
        .collect();
    let col = |names: &[&str]| cols.iter().position(|c| names.contains(&c.as_str()));
    let (Some(cf), Some(cj), Some(cx), Some(cy)) =
        (col(&["frame"]), col(&["joint", "keypoint", "landmark"]), col(&["x"]), col(&["y"]))
    else {
        return Err(format!(
            "line {}: header must name the columns frame, joint, x, y[, confidence]; found '{}'",
            header.0 + 1,
            header.1.trim()
        ));
    };
    let cc = col(&["confidence", "conf", "c", "score", "visibility"]);
    let mut rows = Vec::new();
    for (ln, l) in lines {
        if l.trim_start().starts_with('#') {
            continue;
        }
        let bad = |m: String| format!("line {}: {m}", ln + 1);
        let f = split_csv_line(l).map_err(|m| bad(m.into()))?;
        let get = |c: usize| f.get(c).map(|s| s.trim()).ok_or_else(|| bad(format!("expected {} fields, found {}", cols.len(), f.len())));
        let fr = get(cf)?;
        let frame: i64 = fr.parse().map_err(|_| bad(format!("bad frame number '{fr}'")))?;
        if frame.unsigned_abs() > util::MAX_FRAMES as u64 {
            return Err(bad(format!("frame number {frame} out of range")));
        }
        let js = get(cj)?;
        if js.is_empty() {
            return Err(bad("empty joint".into()));
        }
        let joint = match js.parse::<usize>() {
            Ok(i) => JointRef::Index(i),
            Err(_) => JointRef::Name(js.to_ascii_lowercase()),
        };
        let coord = |s: &str, what: &str| -> Msg<Option<f64>> {
            if s.is_empty() {
                return Ok(None);
            }
            let v: f64 = s.parse().map_err(|_| bad(format!("bad {what} '{s}'")))?;
            if v.is_nan() {
                Ok(None)
            } else if v.is_infinite() {
                Err(bad(format!("non-finite {what} '{s}'")))
            } else {
                Ok(Some(v))
            }
        };
        let x = coord(get(cx)?, "x")?;
        let y = coord(get(cy)?, "y")?;
        let conf = match cc {
            Some(c) => {
                let s = get(c)?;
                if s.is_empty() {
                    1.0
                } else {
                    let v: f64 = s.parse().map_err(|_| bad(format!("bad confidence '{s}'")))?;
                    util::confidence(v, || format!("line {}", ln + 1))?
                }
            }
            None => 1.0,
        };
        let xy = match (x, y) {
            (Some(x), Some(y)) => Some([x, y]),
            (None, None) => None,
            _ => return Err(bad("only one of x and y is given".into())),
        };
        rows.push(Row { line: ln + 1, frame, joint, xy, conf: if xy.is_some() { conf } else { 0.0 } });
    }
    if rows.is_empty() {
        return Err("empty sequence: no data rows after the header".into());
    }
    let layout = match given.or(meta_layout) {
        Some(l) => l,
        None => infer_layout(&rows)?,
    };
    let j = layout.num_joints();
    let f0 = rows.iter().map(|r| r.frame).min().unwrap_or(0);
    let f1 = rows.iter().map(|r| r.frame).max().unwrap_or(0);
    let span = (f1 - f0 + 1) as usize;
    if span > rows.len() * 10 + 1000 {
        return Err(format!("frame numbers span {f0}..{f1}, far more frames than the {} rows", rows.len()));
    }
    let mut xy = vec![[f64::NAN; 2]; span * j];
    let mut conf = vec![0.0f32; span * j];
    let mut seen = vec![false; span * j];
    for r in rows {
        let k = match &r.joint {
            JointRef::Index(i) if *i < j => *i,
            JointRef::Index(i) => {
                return Err(format!("line {}: joint index {i} out of range for {} ({j} joints)", r.line, layout.describe()))
            }
            JointRef::Name(n) => layout
                .joint_index(n)
                .ok_or_else(|| format!("line {}: joint '{n}' is not in {}", r.line, layout.describe()))?,
        };
        let idx = (r.frame - f0) as usize * j + k;
        if seen[idx] {
            return Err(format!("line {}: second row for frame {}, joint {}", r.line, r.frame, layout.joint_names()[k]));
        }
        seen[idx] = true;
        if let Some(p) = r.xy {
            xy[idx] = p;
            conf[idx] = r.conf;
        }
    }
    let frames: Vec<Frame> = (0..span).map(|t| (xy[t * j..(t + 1) * j].to_vec(), conf[t * j..(t + 1) * j].to_vec())).collect();
    Ok((layout, frames, f0.max(0) as usize, space, fps))
}

fn infer_layout(rows: &[Row]) -> Msg<Layout> {
    let mut names: Vec<&str> = rows
        .iter()
        .filter_map(|r| match &r.joint {
            JointRef::Name(n) => Some(n.as_str()),
            _ => None,
        })
        .collect();
    if !names.is_empty() {
        names.sort_unstable();
        names.dedup();
        let mut cands: Vec<Layout> = Layout::ALL
            .into_iter()
            .filter(|l| names.iter().all(|n| l.joint_names().contains(n)))
            .collect();
        cands.sort_by_key(|l| l.num_joints());
        return cands.first().copied().ok_or_else(|| {
            let shown: Vec<&str> = names.iter().take(5).copied().collect();
            format!("joint names ({}{}) match no known layout", shown.join(", "), if names.len() > 5 { ", ..." } else { "" })
        });
    }
    let max = rows
        .iter()
        .filter_map(|r| match r.joint {
            JointRef::Index(i) => Some(i),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    let n = max.saturating_add(1);
    Layout::from_num_joints(n).ok_or_else(|| format!("{n} joints (largest joint index {max}) matches no known layout"))
}

/// The CSV text of a sequence (all points; missing ones with empty x, y and confidence 0).
pub fn csv_string(seq: &Sequence) -> String {
    let names = seq.layout().joint_names();
    let mut s = format!("# pmc layout={} space={}", seq.layout().name(), space_name(seq.space));
    if let Some(f) = seq.fps {
        s.push_str(&format!(" fps={f}"));
    }
    s.push_str("\nframe,joint,x,y,confidence\n");
    let first = seq.source.first_frame;
    for t in 0..seq.num_frames() {
        for (j, (p, c)) in seq.frame(t).iter().zip(seq.frame_conf(t)).enumerate() {
            if p[0].is_nan() {
                s.push_str(&format!("{},{},,,0\n", first + t, names[j]));
            } else {
                s.push_str(&format!("{},{},{},{},{}\n", first + t, names[j], p[0], p[1], c));
            }
        }
    }
    s
}

/// Writes a sequence as CSV (`frame,joint,x,y,confidence`), atomically.
pub fn write_csv(seq: &Sequence, path: &Path) -> Result<()> {
    atomic_write(path, csv_string(seq).as_bytes())
}
