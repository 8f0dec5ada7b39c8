//! Helpers shared by the readers: JSON access with clear messages, point validation, frame assembly.

use crate::error::{Error, Result};
use pmc_motion::{CoordSpace, Item, Layout, Sequence, SourceMeta};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Plain-message result used inside readers; the file name is added at the boundary.
pub(crate) type Msg<T> = std::result::Result<T, String>;

/// Largest number of frames a reader will create (guards against absurd frame numbers).
pub(crate) const MAX_FRAMES: usize = 10_000_000;

pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    if path.is_dir() {
        return Err(Error::new(path, "is a directory, expected a file"));
    }
    std::fs::read(path).map_err(|e| Error::new(path, format!("cannot read: {e}")))
}

pub(crate) fn parse_json_bytes(bytes: &[u8]) -> Msg<Value> {
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err("empty file (expected JSON)".into());
    }
    serde_json::from_slice(bytes).map_err(|e| {
        if e.is_eof() {
            format!("truncated JSON ({e})")
        } else {
            format!("malformed JSON ({e})")
        }
    })
}

pub(crate) fn read_json(path: &Path) -> Result<Value> {
    let bytes = read_bytes(path)?;
    parse_json_bytes(&bytes).map_err(|m| Error::new(path, m))
}

/// A finite number.
pub(crate) fn num(v: &Value, what: &str) -> Msg<f64> {
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        Some(x) => Err(format!("{what}: non-finite number {x}")),
        None => Err(format!("{what}: expected a number, found {}", kind(v))),
    }
}

pub(crate) fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

pub(crate) fn arr<'a>(v: &'a Value, what: &str) -> Msg<&'a Vec<Value>> {
    v.as_array().ok_or_else(|| format!("{what}: expected an array, found {}", kind(v)))
}

pub(crate) fn field<'a>(v: &'a Value, key: &str, what: &str) -> Msg<&'a Value> {
    match v {
        Value::Object(m) => m.get(key).ok_or_else(|| format!("{what}: missing key \"{key}\"")),
        other => Err(format!("{what}: expected an object, found {}", kind(other))),
    }
}

/// A flat list of finite numbers.
pub(crate) fn numbers(v: &Value, what: &str) -> Msg<Vec<f64>> {
    arr(v, what)?.iter().enumerate().map(|(i, x)| num(x, &format!("{what}[{i}]"))).collect()
}

/// Checks a confidence: finite and non-negative; values slightly above 1 (heatmap scores) are clamped.
/// `what` names the value in the error (built only when there is one: readers call this per point).
pub(crate) fn confidence(c: f64, what: impl FnOnce() -> String) -> Msg<f32> {
    if !c.is_finite() {
        return Err(format!("{}: non-finite confidence {c}", what()));
    }
    if c < 0.0 {
        return Err(format!("{}: negative confidence {c}", what()));
    }
    Ok(c.min(1.0) as f32)
}

/// One observed frame: positions and confidences of every joint (NaN + 0 where missing).
pub(crate) type Frame = (Vec<[f64; 2]>, Vec<f32>);

pub(crate) fn missing_frame(j: usize) -> Frame {
    (vec![[f64::NAN; 2]; j], vec![0.0; j])
}

/// Converts flat `x, y, c` triples to a frame; `c == 0` marks a missing point.
pub(crate) fn frame_from_triples(vals: &[f64], j: usize, what: &str) -> Msg<Frame> {
    let mut xy = Vec::with_capacity(j);
    let mut conf = Vec::with_capacity(j);
    for k in 0..j {
        let (x, y, c) = (vals[3 * k], vals[3 * k + 1], vals[3 * k + 2]);
        let c = confidence(c, || format!("{what} joint {k}"))?;
        if c == 0.0 {
            xy.push([f64::NAN; 2]);
            conf.push(0.0);
        } else {
            xy.push([x, y]);
            conf.push(c);
        }
    }
    Ok((xy, conf))
}

/// Bounding-box area of the observed points of a frame (0 when fewer than two).
pub(crate) fn bbox_area(f: &Frame) -> f64 {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut n = 0;
    for p in f.0.iter().filter(|p| !p[0].is_nan()) {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
        n += 1;
    }
    if n < 2 {
        0.0
    } else {
        ((x1 - x0) * (y1 - y0)).max(0.0)
    }
}

/// Puts numbered frames in order. With `fill_gaps`, frame numbers missing between the first and the
/// last become missing frames (when the span is sane); otherwise frames are simply sorted.
/// Returns the frames and the first frame number.
pub(crate) fn order_frames(mut frames: Vec<(i64, Frame)>, j: usize, fill_gaps: bool) -> Msg<(Vec<Frame>, usize)> {
    if frames.is_empty() {
        return Err("no frames".into());
    }
    frames.sort_by_key(|f| f.0);
    for w in frames.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(format!("frame {} appears twice", w[0].0));
        }
    }
    let first = frames[0].0;
    let last = frames[frames.len() - 1].0;
    let span = (last as i128 - first as i128 + 1) as u128;
    let first_frame = usize::try_from(first.max(0)).unwrap_or(0);
    if !fill_gaps || span > (frames.len() as u128 * 10 + 1000) || span > MAX_FRAMES as u128 {
        return Ok((frames.into_iter().map(|f| f.1).collect(), first_frame));
    }
    let mut out = Vec::with_capacity(span as usize);
    let mut next = first;
    for (n, f) in frames {
        while next < n {
            out.push(missing_frame(j));
            next += 1;
        }
        out.push(f);
        next = n + 1;
    }
    Ok((out, first_frame))
}

/// Builds a sequence from frames, with the source description.
pub(crate) fn build(
    path: &Path,
    layout: Layout,
    frames: Vec<Frame>,
    space: CoordSpace,
    format: &str,
    first_frame: usize,
) -> Result<Sequence> {
    if frames.is_empty() {
        return Err(Error::new(path, "empty sequence (no frames)"));
    }
    let mut xy = Vec::with_capacity(frames.len() * layout.num_joints());
    let mut conf = Vec::with_capacity(frames.len() * layout.num_joints());
    for (t, (fx, fc)) in frames.into_iter().enumerate() {
        if fx.len() != layout.num_joints() || fc.len() != fx.len() {
            return Err(Error::new(path, format!("frame {t}: {} joints, expected {}", fx.len(), layout.num_joints())));
        }
        xy.extend(fx);
        conf.extend(fc);
    }
    let seq = Sequence::new(layout, xy, conf, space).map_err(|e| Error::new(path, e.to_string()))?;
    Ok(seq.with_source(source_meta(path, format, first_frame)))
}

pub(crate) fn source_meta(path: &Path, format: &str, first_frame: usize) -> SourceMeta {
    SourceMeta {
        name: stem(path),
        path: Some(path.display().to_string()),
        format: format.to_string(),
        image_size: None,
        first_frame,
    }
}

/// The file stem without `_keypoints`/`_joints3d` style suffixes' extensions.
pub(crate) fn stem(path: &Path) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string())
}

/// Frames per second from time stamps: frames spanned over seconds spanned, rounded to 0.01 and
/// snapped to the nearest integer within 0.05.
pub(crate) fn fps_from_times(frames: &[(f64, f64)]) -> Option<f64> {
    // (frame number, time) pairs.
    let (f0, t0) = *frames.first()?;
    let (f1, t1) = *frames.last()?;
    if t1 <= t0 || f1 <= f0 || t1.is_nan() || t0.is_nan() {
        return None;
    }
    Some(snap_fps((f1 - f0) / (t1 - t0)))
}

pub(crate) fn snap_fps(fps: f64) -> f64 {
    let r = fps.round();
    if (fps - r).abs() < 0.05 {
        r
    } else {
        (fps * 100.0).round() / 100.0
    }
}

/// Trailing digits of a name (`clip_000012_keypoints` → 12), ignoring a given suffix.
pub(crate) fn trailing_number(name: &str) -> Option<i64> {
    let digits: String = name.chars().rev().take_while(|c| c.is_ascii_digit()).collect();
    if digits.is_empty() {
        return None;
    }
    let digits: String = digits.chars().rev().collect();
    let d = digits.trim_start_matches('0');
    if d.is_empty() {
        return Some(0);
    }
    d.parse::<i64>().ok()
}

/// The numeric part of an image id: a number, or the last run of digits in a string (`"000123.jpg"`).
pub(crate) fn image_number(v: &Value) -> Option<i64> {
    if let Some(n) = v.as_i64() {
        return Some(n);
    }
    let s = v.as_str()?;
    let stem = s.rsplit_once('.').map(|(a, _)| a).unwrap_or(s);
    trailing_number(stem)
}

/// Reads every clip file of a folder with `read`, as unlabelled items in the files' order; a clip
/// whose name another file already gave is refused (the error names both files).
pub(crate) fn read_clips(files: &[PathBuf], mut read: impl FnMut(&Path) -> Result<Sequence>) -> Result<Vec<Item>> {
    let mut items: Vec<Item> = Vec::with_capacity(files.len());
    let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for (k, f) in files.iter().enumerate() {
        let sequence = read(f)?;
        if let Some(&i) = seen.get(&sequence.source.name) {
            let other = files[i].file_name().unwrap_or_default().to_string_lossy();
            return Err(Error::new(f, format!("clip name '{}' is also that of {other} (names must be unique)", sequence.source.name)));
        }
        seen.insert(sequence.source.name.clone(), k);
        items.push(Item { sequence, labels: None });
    }
    Ok(items)
}
