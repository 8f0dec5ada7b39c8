//! Keypoint arrays in NPY: `T x J x 2` (x, y) or `T x J x 3` (x, y, confidence), any dtype the
//! [`crate::npy`] parser reads (uint8/16, int32/64, float32/64).
//!
//! * The layout comes from J (or the caller). NaN in both x and y, or a confidence of 0, marks a
//!   missing point; infinities, a NaN in only one coordinate, or a NaN / negative confidence are errors.
//! * Space: the caller's choice, else [`CoordSpace::Unit`] when every coordinate lies in [0, 1] and
//!   [`CoordSpace::Pixels`] otherwise.
//! * The writer writes float32 `T x J x 2` in the canonical 512 frame: sequences not already
//!   canonical go through [`pmc_motion::to_canonical`] first; missing points are NaN.

use crate::error::{Error, Result};
use crate::util::{self, Frame};
use crate::{atomic_write, npy};
use pmc_motion::{CoordSpace, Layout, Sequence};
use std::path::Path;

/// Reads a `T x J x 2|3` NPY keypoint array.
pub fn read_npy_sequence(path: &Path) -> Result<Sequence> {
    read_npy_sequence_with(path, None, None)
}

/// Reads a `T x J x 2|3` NPY keypoint array with a given layout and/or coordinate space.
pub fn read_npy_sequence_with(path: &Path, layout: Option<Layout>, space: Option<CoordSpace>) -> Result<Sequence> {
    let bytes = util::read_bytes(path)?;
    let a = npy::parse(&bytes).map_err(|e| Error::new(path, e))?;
    let err = |m: String| Error::new(path, m);
    if a.shape.len() != 3 || !(a.shape[2] == 2 || a.shape[2] == 3) {
        return Err(err(format!("expected shape (T, J, 2) or (T, J, 3), found {:?}", a.shape)));
    }
    let (t_n, j, c) = (a.shape[0], a.shape[1], a.shape[2]);
    if t_n == 0 {
        return Err(err("empty sequence (0 frames)".into()));
    }
    let layout = match layout {
        Some(l) if l.num_joints() != j => {
            return Err(err(format!("{j} joints per frame, but {} has {}", l.describe(), l.num_joints())))
        }
        Some(l) => l,
        None => Layout::from_num_joints(j).ok_or_else(|| err(format!("{j} joints per frame matches no known layout")))?,
    };
    let mut frames: Vec<Frame> = Vec::with_capacity(t_n);
    let mut unit = true;
    for t in 0..t_n {
        let mut xy = Vec::with_capacity(j);
        let mut conf = Vec::with_capacity(j);
        for k in 0..j {
            let b = (t * j + k) * c;
            let (x, y) = (a.data[b], a.data[b + 1]);
            let cv = if c == 3 { a.data[b + 2] } else { 1.0 };
            let at = || format!("frame {t}, joint {k}");
            if x.is_infinite() || y.is_infinite() || x.is_nan() != y.is_nan() {
                return Err(err(format!("{}: non-finite position ({x}, {y})", at())));
            }
            let cf = util::confidence(cv, at).map_err(err)?;
            if x.is_nan() || cf == 0.0 {
                xy.push([f64::NAN; 2]);
                conf.push(0.0);
            } else {
                unit &= (0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y);
                xy.push([x, y]);
                conf.push(cf);
            }
        }
        frames.push((xy, conf));
    }
    let space = space.unwrap_or(if unit { CoordSpace::Unit } else { CoordSpace::Pixels });
    util::build(path, layout, frames, space, "npy", 0)
}

/// The NPY bytes of a sequence: float32 `T x J x 2`, canonical coordinates.
pub fn npy_bytes(seq: &Sequence) -> std::result::Result<Vec<u8>, String> {
    let canon;
    let s = if seq.space == CoordSpace::Canonical {
        seq
    } else {
        canon = pmc_motion::to_canonical(seq).map_err(|e| format!("cannot map to the canonical frame: {e}"))?.0;
        &canon
    };
    let data: Vec<f32> = s.positions().iter().flat_map(|p| [p[0] as f32, p[1] as f32]).collect();
    let mut buf = Vec::with_capacity(data.len() * 4 + 128);
    npy::write_f32(&mut buf, &[s.num_frames(), s.num_joints(), 2], &data).map_err(|e| e.to_string())?;
    Ok(buf)
}

/// Writes a sequence as float32 `T x J x 2` NPY in canonical coordinates, atomically.
pub fn write_npy(seq: &Sequence, path: &Path) -> Result<()> {
    let bytes = npy_bytes(seq).map_err(|m| Error::new(path, m))?;
    atomic_write(path, &bytes)
}
