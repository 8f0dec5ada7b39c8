//! MediaPipe BlazePose JSON: `{"frames": [{"frame": 0, "t": 0.0, "image_px": [[x, y, z, visibility] x 33]}, ...]}`.
//!
//! * Points come from `image_px` (pixels, [`CoordSpace::Pixels`]) or, where absent, `landmarks` /
//!   `normalized` (unit image coordinates, [`CoordSpace::Unit`]). A point is `[x, y, z?, visibility?]`
//!   or `{"x":..,"y":..,"visibility":..}`; visibility becomes the confidence (1 when absent).
//! * A frame whose points are `null` or `[]` has no detection (all joints missing).
//! * Frames are placed by `frame` (gaps become missing frames); fps is a top-level `fps` if given,
//!   otherwise from the spacing of `t` (seconds).

use crate::error::{Error, Result};
use crate::util::{self, Frame, Msg};
use pmc_motion::{CoordSpace, Layout, Sequence};
use serde_json::Value;
use std::path::Path;

/// Whether a parsed JSON document looks like MediaPipe output.
pub(crate) fn looks_like(v: &Value) -> bool {
    v.get("frames").and_then(Value::as_array).is_some_and(|f| {
        f.iter().find(|x| x.is_object()).is_some_and(|x| {
            x.get("image_px").is_some() || x.get("landmarks").is_some() || x.get("normalized").is_some()
        })
    })
}

/// Reads a MediaPipe JSON file as a BlazePose-33 sequence.
pub fn read_mediapipe_json(path: &Path) -> Result<Sequence> {
    let v = util::read_json(path)?;
    from_value(&v, path)
}

pub(crate) fn from_value(v: &Value, path: &Path) -> Result<Sequence> {
    let (frames, space, first, fps) = parse(v).map_err(|m| Error::new(path, m))?;
    let seq = util::build(path, Layout::BlazePose33, frames, space, "mediapipe_json", first)?;
    Ok(seq.with_fps(fps))
}

fn parse(v: &Value) -> Msg<(Vec<Frame>, CoordSpace, usize, Option<f64>)> {
    let frames = util::arr(util::field(v, "frames", "document")?, "frames")?;
    if frames.is_empty() {
        return Err("empty sequence: \"frames\" is empty".into());
    }
    let mut space: Option<CoordSpace> = None;
    let mut numbered = Vec::with_capacity(frames.len());
    let mut times = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let what = format!("frames[{i}]");
        if !f.is_object() {
            return Err(format!("{what}: expected an object, found {}", util::kind(f)));
        }
        let n = match f.get("frame") {
            Some(x) => {
                let n = util::num(x, &format!("{what}.frame"))?;
                if n.fract() != 0.0 || n.abs() > util::MAX_FRAMES as f64 {
                    return Err(format!("{what}.frame: bad frame number {n}"));
                }
                n as i64
            }
            None => i as i64,
        };
        if let Some(t) = f.get("t").filter(|t| !t.is_null()) {
            times.push((n as f64, util::num(t, &format!("{what}.t"))?));
        }
        let (pts, sp) = if let Some(p) = f.get("image_px") {
            (p, CoordSpace::Pixels)
        } else if let Some(p) = f.get("landmarks").or_else(|| f.get("normalized")) {
            (p, CoordSpace::Unit)
        } else {
            return Err(format!("{what}: no \"image_px\" or \"landmarks\""));
        };
        match space {
            None => space = Some(sp),
            Some(s) if s != sp => return Err(format!("{what}: mixes pixel and normalised landmarks")),
            _ => {}
        }
        let frame = match pts {
            Value::Null => util::missing_frame(33),
            Value::Array(a) if a.is_empty() => util::missing_frame(33),
            Value::Array(a) => {
                if a.len() != 33 {
                    return Err(format!("{what}: {} landmarks, BlazePose has 33", a.len()));
                }
                let mut xy = Vec::with_capacity(33);
                let mut conf = Vec::with_capacity(33);
                for (k, p) in a.iter().enumerate() {
                    let w = format!("{what} landmark {k}");
                    let (x, y, c) = point(p, &w)?;
                    xy.push([x, y]);
                    conf.push(util::confidence(c, || w.clone())?);
                }
                (xy, conf)
            }
            other => return Err(format!("{what}: landmarks must be an array, found {}", util::kind(other))),
        };
        numbered.push((n, frame));
    }
    let fps = match v.get("fps") {
        Some(f) if !f.is_null() => {
            let f = util::num(f, "fps")?;
            if f <= 0.0 {
                return Err(format!("fps must be positive, found {f}"));
            }
            Some(f)
        }
        _ => {
            times.sort_by(|a, b| a.0.total_cmp(&b.0));
            util::fps_from_times(&times)
        }
    };
    let (frames, first) = util::order_frames(numbered, 33, true)?;
    Ok((frames, space.unwrap_or(CoordSpace::Pixels), first, fps))
}

fn point(p: &Value, what: &str) -> Msg<(f64, f64, f64)> {
    match p {
        Value::Array(a) => {
            if a.len() < 2 || a.len() > 4 {
                return Err(format!("{what}: expected [x, y, z, visibility], found {} numbers", a.len()));
            }
            let x = util::num(&a[0], what)?;
            let y = util::num(&a[1], what)?;
            let c = if a.len() == 4 { util::num(&a[3], what)? } else { 1.0 };
            Ok((x, y, c))
        }
        Value::Object(_) => {
            let x = util::num(util::field(p, "x", what)?, what)?;
            let y = util::num(util::field(p, "y", what)?, what)?;
            let c = match p.get("visibility") {
                Some(c) => util::num(c, what)?,
                None => 1.0,
            };
            Ok((x, y, c))
        }
        other => Err(format!("{what}: expected a point, found {}", util::kind(other))),
    }
}
