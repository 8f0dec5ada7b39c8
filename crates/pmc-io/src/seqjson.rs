//! The project's own sequence JSON (`"format": "pmc-sequence"`); see the crate README for the spec.

use crate::csv::{space_from_name, space_name};
use crate::error::{Error, Result};
use crate::util::{self, Frame, Msg};
use crate::atomic_write;
use pmc_motion::{Annotation, Item, Labels, Layout, Sequence};
use serde_json::Value;
use std::path::Path;

pub const FORMAT_TAG: &str = "pmc-sequence";
pub const VERSION: u64 = 1;

/// Whether a parsed JSON document is a pmc sequence.
pub(crate) fn looks_like(v: &Value) -> bool {
    v.get("format").and_then(Value::as_str) == Some(FORMAT_TAG)
}

/// Reads a pmc sequence JSON file (its labels, where present, are in the item).
pub fn read_sequence_json(path: &Path) -> Result<Item> {
    let v = util::read_json(path)?;
    from_value(&v, path)
}

pub(crate) fn from_value(v: &Value, path: &Path) -> Result<Item> {
    let (layout, frames, meta) = parse(v).map_err(|m| Error::new(path, m))?;
    let Meta { space, fps, name, first_frame, image_size, source_format, annotation, labels } = meta;
    let mut seq = util::build(path, layout, frames, space, "pmc", first_frame)?.with_fps(fps);
    if let Some(n) = name {
        seq.source.name = n;
    }
    seq.source.image_size = image_size;
    if let Some(f) = source_format {
        seq.source.format = f;
    }
    seq.annotation = annotation;
    if let Some(l) = &labels {
        check_labels(l, seq.num_frames()).map_err(|m| Error::new(path, m))?;
    }
    Ok(Item { sequence: seq, labels })
}

struct Meta {
    space: pmc_motion::CoordSpace,
    fps: Option<f64>,
    name: Option<String>,
    first_frame: usize,
    image_size: Option<[u32; 2]>,
    source_format: Option<String>,
    annotation: Annotation,
    labels: Option<Labels>,
}

fn check_labels(l: &Labels, frames: usize) -> Msg<()> {
    if l.cycle_types.len() != l.cycles.len() {
        return Err(format!("labels: {} cycles but {} cycle types", l.cycles.len(), l.cycle_types.len()));
    }
    for &(a, b) in &l.cycles {
        if a > b || b > frames {
            return Err(format!("labels: cycle {a}-{b} outside the sequence's {frames} frames"));
        }
    }
    Ok(())
}

fn parse(v: &Value) -> Msg<(Layout, Vec<Frame>, Meta)> {
    if !v.is_object() {
        return Err(format!("expected a JSON object, found {}", util::kind(v)));
    }
    match v.get("format").and_then(Value::as_str) {
        Some(FORMAT_TAG) => {}
        Some(other) => return Err(format!("\"format\" is '{other}', expected '{FORMAT_TAG}'")),
        None => return Err(format!("missing \"format\": \"{FORMAT_TAG}\"")),
    }
    match v.get("version").and_then(Value::as_u64) {
        Some(VERSION) => {}
        Some(n) => return Err(format!("unsupported version {n} (this reader knows version {VERSION})")),
        None => return Err("missing or bad \"version\"".into()),
    }
    let ls = util::field(v, "layout", "document")?.as_str().ok_or("\"layout\" must be a string")?;
    let layout = Layout::from_name(ls).ok_or_else(|| format!("unknown layout '{ls}'"))?;
    let space = match v.get("space") {
        None | Some(Value::Null) => pmc_motion::CoordSpace::Pixels,
        Some(Value::String(s)) => space_from_name(s).ok_or_else(|| format!("unknown space '{s}'"))?,
        Some(x) => return Err(format!("\"space\" must be a string, found {}", util::kind(x))),
    };
    let fps = match v.get("fps") {
        None | Some(Value::Null) => None,
        Some(f) => {
            let f = util::num(f, "fps")?;
            if f <= 0.0 {
                return Err(format!("fps must be positive, found {f}"));
            }
            Some(f)
        }
    };
    let name = match v.get("name") {
        None | Some(Value::Null) => None,
        Some(Value::String(s)) => Some(s.clone()),
        Some(x) => return Err(format!("\"name\" must be a string, found {}", util::kind(x))),
    };
    let first_frame = match v.get("first_frame") {
        None | Some(Value::Null) => 0,
        Some(x) => x.as_u64().and_then(|n| usize::try_from(n).ok()).ok_or("\"first_frame\" must be a non-negative integer")?,
    };
    let image_size = match v.get("image_size") {
        None | Some(Value::Null) => None,
        Some(x) => {
            let a = util::arr(x, "image_size")?;
            let d: Option<Vec<u32>> = a.iter().map(|n| n.as_u64().and_then(|n| u32::try_from(n).ok())).collect();
            match d.as_deref() {
                Some([w, h]) => Some([*w, *h]),
                _ => return Err("\"image_size\" must be [width, height]".into()),
            }
        }
    };
    let source_format = v.get("source_format").and_then(Value::as_str).map(String::from);
    let text = |key: &str| match v.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::String(s)) => Ok(Some(s.clone())),
        Some(x) => Err(format!("\"{key}\" must be a string, found {}", util::kind(x))),
    };
    let annotation = Annotation { action: text("action")?, view: text("view")? };
    let labels = match v.get("labels") {
        None | Some(Value::Null) => None,
        Some(l) => Some(serde_json::from_value::<Labels>(l.clone()).map_err(|e| format!("bad \"labels\": {e}"))?),
    };
    let j = layout.num_joints();
    let frames_v = util::arr(util::field(v, "frames", "document")?, "frames")?;
    if frames_v.is_empty() {
        return Err("empty sequence: \"frames\" is empty".into());
    }
    let mut frames = Vec::with_capacity(frames_v.len());
    for (t, f) in frames_v.iter().enumerate() {
        let pts = util::arr(f, &format!("frames[{t}]"))?;
        if pts.len() != j {
            return Err(format!("frames[{t}]: {} points, {} has {j}", pts.len(), layout.describe()));
        }
        let mut xy = Vec::with_capacity(j);
        let mut conf = Vec::with_capacity(j);
        for (k, p) in pts.iter().enumerate() {
            let what = format!("frames[{t}][{k}]");
            if p.is_null() {
                xy.push([f64::NAN; 2]);
                conf.push(0.0);
                continue;
            }
            let n = util::numbers(p, &what)?;
            let c = match n.len() {
                2 => 1.0,
                3 => util::confidence(n[2], || what.clone())?,
                m => return Err(format!("{what}: expected null, [x, y] or [x, y, c], found {m} numbers")),
            };
            xy.push([n[0], n[1]]);
            conf.push(c);
        }
        frames.push((xy, conf));
    }
    Ok((layout, frames, Meta { space, fps, name, first_frame, image_size, source_format, annotation, labels }))
}

/// The sequence JSON text of a sequence with optional labels (one frame per line).
pub fn sequence_json_string(seq: &Sequence, labels: Option<&Labels>) -> String {
    let q = |s: &str| serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into());
    let mut s = String::with_capacity(64 + seq.positions().len() * 24);
    s.push_str(&format!(
        "{{\"format\": \"{FORMAT_TAG}\", \"version\": {VERSION}, \"layout\": \"{}\", \"fps\": {}, \"space\": \"{}\",\n",
        seq.layout().name(),
        seq.fps.filter(|f| f.is_finite()).map(|f| f.to_string()).unwrap_or_else(|| "null".into()),
        space_name(seq.space)
    ));
    s.push_str(&format!(" \"name\": {}, \"first_frame\": {}", q(&seq.source.name), seq.source.first_frame));
    if let Some([w, h]) = seq.source.image_size {
        s.push_str(&format!(", \"image_size\": [{w}, {h}]"));
    }
    if !seq.source.format.is_empty() {
        s.push_str(&format!(", \"source_format\": {}", q(&seq.source.format)));
    }
    for (key, value) in [("action", &seq.annotation.action), ("view", &seq.annotation.view)] {
        if let Some(v) = value {
            s.push_str(&format!(", \"{key}\": {}", q(v)));
        }
    }
    if let Some(l) = labels {
        if let Ok(js) = serde_json::to_string(l) {
            s.push_str(&format!(",\n \"labels\": {js}"));
        }
    }
    s.push_str(",\n \"frames\": [\n");
    for t in 0..seq.num_frames() {
        s.push_str("  [");
        for (k, (p, c)) in seq.frame(t).iter().zip(seq.frame_conf(t)).enumerate() {
            if k > 0 {
                s.push_str(", ");
            }
            if p[0].is_nan() {
                s.push_str("null");
            } else {
                s.push_str(&format!("[{}, {}, {}]", p[0], p[1], c));
            }
        }
        s.push_str(if t + 1 < seq.num_frames() { "],\n" } else { "]\n" });
    }
    s.push_str(" ]\n}\n");
    s
}

/// Writes a sequence as pmc sequence JSON, atomically.
pub fn write_sequence_json(seq: &Sequence, path: &Path) -> Result<()> {
    atomic_write(path, sequence_json_string(seq, None).as_bytes())
}

/// Writes a dataset item (sequence and labels) as pmc sequence JSON, atomically.
pub fn write_item_json(item: &Item, path: &Path) -> Result<()> {
    atomic_write(path, sequence_json_string(&item.sequence, item.labels.as_ref()).as_bytes())
}
