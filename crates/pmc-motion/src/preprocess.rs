//! Preprocessing: filling missing joints, smoothing, the canonical 512 frame and per-frame normalisation.

use crate::{CoordSpace, MotionError, Sequence};
use serde::{Deserialize, Serialize};

/// Canvas size of the canonical frame.
pub const CANVAS: f64 = 512.0;
/// Target body height in the canonical frame.
pub const BODY_HEIGHT: f64 = 400.0;

/// Fills every missing joint position by linear interpolation in time between the nearest frames
/// where that joint was observed; before the first (after the last) observation it holds the first
/// (last) observed value. Filled points get confidence 0 so they stay recognisable.
///
/// Fails when a joint is never observed in the whole sequence: there is nothing to interpolate from,
/// and zeros would be a silently wrong answer.
pub fn interpolate_missing(seq: &Sequence) -> Result<Sequence, MotionError> {
    let mut out = seq.clone();
    let (t_n, j_n) = (seq.num_frames(), seq.num_joints());
    if t_n == 0 {
        return Err(MotionError::Empty);
    }
    let names = seq.layout().joint_names();
    let xy = out.positions_mut();
    for j in 0..j_n {
        let observed: Vec<usize> = (0..t_n).filter(|&t| !xy[t * j_n + j][0].is_nan()).collect();
        if observed.is_empty() {
            return Err(MotionError::Value(format!(
                "joint {} is never detected in {} frames; cannot interpolate it",
                names[j], t_n
            )));
        }
        if observed.len() == t_n {
            continue;
        }
        let first = observed[0];
        let last = *observed.last().unwrap();
        for t in 0..first {
            xy[t * j_n + j] = xy[first * j_n + j];
        }
        for t in last + 1..t_n {
            xy[t * j_n + j] = xy[last * j_n + j];
        }
        for w in observed.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b == a + 1 {
                continue;
            }
            let (pa, pb) = (xy[a * j_n + j], xy[b * j_n + j]);
            for t in a + 1..b {
                let u = (t - a) as f64 / (b - a) as f64;
                xy[t * j_n + j] = [pa[0] + u * (pb[0] - pa[0]), pa[1] + u * (pb[1] - pa[1])];
            }
        }
    }
    // Positions are now all finite; filled ones keep confidence 0 (conf was already 0 there).
    let _ = out.conf_mut();
    Ok(out)
}

/// Gaussian smoothing in time with standard deviation `sigma` frames (window +-3 sigma, renormalised
/// at the ends). Missing points are ignored by the kernel and stay missing.
pub fn smooth(seq: &Sequence, sigma: f64) -> Sequence {
    if sigma <= 0.0 || seq.num_frames() < 2 {
        return seq.clone();
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> =
        (-radius..=radius).map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let (t_n, j_n) = (seq.num_frames() as isize, seq.num_joints());
    let src = seq.positions();
    let mut out = seq.clone();
    let dst = out.positions_mut();
    for t in 0..t_n {
        for j in 0..j_n {
            if src[t as usize * j_n + j][0].is_nan() {
                continue;
            }
            let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
            for (ki, k) in (-radius..=radius).enumerate() {
                let s = t + k;
                if s < 0 || s >= t_n {
                    continue;
                }
                let p = src[s as usize * j_n + j];
                if p[0].is_nan() {
                    continue;
                }
                sx += kernel[ki] * p[0];
                sy += kernel[ki] * p[1];
                sw += kernel[ki];
            }
            dst[t as usize * j_n + j] = [sx / sw, sy / sw];
        }
    }
    out
}

/// The similarity (uniform scale + offset) from a sequence's own coordinates to the canonical frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CanonicalTransform {
    pub scale: f64,
    pub offset: [f64; 2],
}

impl CanonicalTransform {
    pub const IDENTITY: CanonicalTransform = CanonicalTransform { scale: 1.0, offset: [0.0, 0.0] };

    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0] * self.scale + self.offset[0], p[1] * self.scale + self.offset[1]]
    }
    pub fn invert(&self, p: [f64; 2]) -> [f64; 2] {
        [(p[0] - self.offset[0]) / self.scale, (p[1] - self.offset[1]) / self.scale]
    }
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// The transform to the canonical frame for this sequence.
///
/// * Per-frame unit-normalised data (RepCount): `x * 400 + 56`, as method.md fixes.
/// * Already canonical: identity.
/// * Otherwise: scale so the median over frames of the head-to-ankle extent is 400, and centre the
///   median of the per-frame bounding-box centres at (256, 256). Where a layout lacks head or ankle
///   joints (or none is observed), the full vertical extent of the skeleton is used.
pub fn canonical_transform(seq: &Sequence) -> Result<CanonicalTransform, MotionError> {
    match seq.space {
        CoordSpace::Canonical => return Ok(CanonicalTransform::IDENTITY),
        CoordSpace::UnitPerFrame => {
            let off = (CANVAS - BODY_HEIGHT) / 2.0;
            return Ok(CanonicalTransform { scale: BODY_HEIGHT, offset: [off, off] });
        }
        _ => {}
    }
    let layout = seq.layout();
    let (heads, ankles) = (layout.head_joints(), layout.ankle_joints());
    let mut heights = Vec::new();
    let mut cx = Vec::new();
    let mut cy = Vec::new();
    for t in 0..seq.num_frames() {
        let f = seq.frame(t);
        let obs: Vec<[f64; 2]> = f.iter().copied().filter(|p| !p[0].is_nan()).collect();
        if obs.is_empty() {
            continue;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &obs {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        cx.push(0.5 * (x0 + x1));
        cy.push(0.5 * (y0 + y1));
        let top = heads.iter().map(|&j| f[j][1]).filter(|v| !v.is_nan()).fold(f64::MAX, f64::min);
        let bot = ankles.iter().map(|&j| f[j][1]).filter(|v| !v.is_nan()).fold(f64::MIN, f64::max);
        let h = if top < f64::MAX && bot > f64::MIN && bot > top { bot - top } else { y1 - y0 };
        if h > 0.0 {
            heights.push(h);
        }
    }
    let h = median(&mut heights).ok_or_else(|| {
        MotionError::Value("no frame with a measurable body height (all joints missing or coincident)".into())
    })?;
    let scale = BODY_HEIGHT / h;
    let c = [median(&mut cx).unwrap(), median(&mut cy).unwrap()];
    let half = CANVAS / 2.0;
    Ok(CanonicalTransform { scale, offset: [half - c[0] * scale, half - c[1] * scale] })
}

/// Maps a sequence into the canonical 512 frame, returning it with the transform (for the inverse).
pub fn to_canonical(seq: &Sequence) -> Result<(Sequence, CanonicalTransform), MotionError> {
    let tr = canonical_transform(seq)?;
    let mut out = seq.map_positions(|_, _, p| tr.apply(p));
    out.space = CoordSpace::Canonical;
    Ok((out, tr))
}

/// Maps a canonical sequence back to the source coordinates of `tr`.
pub fn from_canonical(seq: &Sequence, tr: &CanonicalTransform, space: CoordSpace) -> Sequence {
    let mut out = seq.map_positions(|_, _, p| tr.invert(p));
    out.space = space;
    out
}

/// Per-frame min-max normalisation to [0, 1] per axis over the observed joints: the normalisation
/// RepCount's keypoints went through upstream, so features computed after it are the same for every
/// source. A frame whose extent on an axis is zero maps that axis to 0.5.
pub fn per_frame_normalise(seq: &Sequence) -> Sequence {
    let j_n = seq.num_joints();
    let mut out = seq.clone();
    let dst = out.positions_mut();
    for t in 0..seq.num_frames() {
        let f = &mut dst[t * j_n..(t + 1) * j_n];
        for axis in 0..2 {
            let (mut lo, mut hi) = (f64::MAX, f64::MIN);
            for p in f.iter().filter(|p| !p[0].is_nan()) {
                lo = lo.min(p[axis]);
                hi = hi.max(p[axis]);
            }
            if lo > hi {
                continue;
            }
            let span = hi - lo;
            for p in f.iter_mut().filter(|p| !p[0].is_nan()) {
                p[axis] = if span > 0.0 { (p[axis] - lo) / span } else { 0.5 };
            }
        }
    }
    out.space = CoordSpace::UnitPerFrame;
    out
}

/// Standard lengths in body heights (anthropometric tables, rounded) and weights, keyed by
/// common-13 joint pairs: upper arms, forearms, torso sides, thighs, shanks, and at half weight the
/// shoulder and hip widths (foreshortened in side views).
const LIMBS: [(usize, usize, f64, f64); 12] = [
    (1, 3, 0.186, 1.0),
    (3, 5, 0.146, 1.0),
    (2, 4, 0.186, 1.0),
    (4, 6, 0.146, 1.0),
    (1, 7, 0.29, 1.0),
    (2, 8, 0.29, 1.0),
    (7, 9, 0.245, 1.0),
    (9, 11, 0.246, 1.0),
    (8, 10, 0.245, 1.0),
    (10, 12, 0.246, 1.0),
    (1, 2, 0.23, 0.5),
    (7, 8, 0.17, 0.5),
];

/// Grid steps of [`frame_ratio`] (STEPS + 1 values of r) and the lanes its errors are computed in.
const STEPS: usize = 80;
const LANES: usize = 8;
const PADDED: usize = (STEPS + 1).div_ceil(LANES) * LANES;

/// The width/height ratio r of one common-13 frame: the r in [1/4, 4] (log grid) for which the
/// limb lengths sqrt(r^2 dx^2 + dy^2), scaled by their best common factor, are closest (weighted
/// relative squared error) to the standard ones. `None` for a degenerate frame.
fn frame_ratio(f: &[[f64; 2]]) -> Option<f64> {
    // The grid and its squares, computed once (the last value repeated to fill the lanes).
    static GRID: std::sync::OnceLock<([f64; PADDED], [f64; PADDED])> = std::sync::OnceLock::new();
    let (grid, grid2) = GRID.get_or_init(|| {
        let r: [f64; PADDED] = std::array::from_fn(|k| 4f64.powf(2.0 * k.min(STEPS) as f64 / STEPS as f64 - 1.0));
        (r, r.map(|r| r * r))
    });
    let mut d = [(0.0, 0.0, 0.0, 0.0); LIMBS.len()];
    for (x, &(i, j, l, w)) in d.iter_mut().zip(&LIMBS) {
        *x = ((f[j][0] - f[i][0]).powi(2), (f[j][1] - f[i][1]).powi(2), l, w);
        if !(x.0.is_finite() && x.1.is_finite()) {
            return None;
        }
    }
    let (mut err, mut den) = ([0.0; PADDED], [0.0; PADDED]);
    ratio_errors(&d, grid2, &mut err, &mut den);
    let mut best: Option<(f64, f64)> = None;
    for k in 0..=STEPS {
        if den[k] <= 0.0 {
            continue;
        }
        if best.is_none_or(|(e, _)| err[k] < e) {
            best = Some((err[k], grid[k]));
        }
    }
    best.map(|b| b.1)
}

type Limb = (f64, f64, f64, f64);

/// For every grid value r^2: the error of [`frame_ratio`] and its scale's denominator, each
/// lane summing over the limbs in order, so every value has the bits of the plain per-r loop.
#[inline(always)]
fn ratio_errors_body(d: &[Limb; LIMBS.len()], r2: &[f64; PADDED], err: &mut [f64; PADDED], den_out: &mut [f64; PADDED]) {
    for c in 0..PADDED / LANES {
        let r2c: &[f64] = &r2[c * LANES..(c + 1) * LANES];
        let mut m = [[0.0; LANES]; LIMBS.len()];
        let (mut num, mut den) = ([0.0; LANES], [0.0; LANES]);
        for (mk, x) in m.iter_mut().zip(d) {
            for l in 0..LANES {
                mk[l] = (r2c[l] * x.0 + x.1).sqrt();
                num[l] += x.3 * mk[l] * x.2;
                den[l] += x.3 * mk[l] * mk[l];
            }
        }
        let mut e = [0.0; LANES];
        for (mk, x) in m.iter().zip(d) {
            for l in 0..LANES {
                e[l] += x.3 * ((num[l] / den[l] * mk[l] - x.2) / x.2).powi(2);
            }
        }
        err[c * LANES..(c + 1) * LANES].copy_from_slice(&e);
        den_out[c * LANES..(c + 1) * LANES].copy_from_slice(&den);
    }
}

crate::avx2_dispatch!(
    /// [`ratio_errors_body`] compiled for AVX2 where the CPU has it: Rust never fuses a multiply
    /// and an add, so the bits are the same either way.
    fn ratio_errors / ratio_errors_avx2 = ratio_errors_body(d: &[Limb; LIMBS.len()], r2: &[f64; PADDED], err: &mut [f64; PADDED], den: &mut [f64; PADDED]) -> ()
);

/// Each frame's width/height ratio as per-frame normalisation lost it, re-estimated from limb-length
/// constancy: with normalised limb vectors (dx, dy) the true squared lengths are proportional to
/// r^2 dx^2 + dy^2, so r is the grid value that best fits standard adult limb proportions (arms,
/// torso sides, legs: the limbs that stay roughly in the image plane in these exercises),
/// smoothed over time by a running median of 15 frames (frames where it cannot be estimated take
/// the sequence's median, else 1). `None` for a layout other than common-13 or no frames.
pub fn aspect_ratios(seq: &Sequence) -> Option<Vec<f64>> {
    if seq.layout() != crate::Layout::Common13 || seq.num_frames() == 0 {
        return None;
    }
    let t_n = seq.num_frames();
    let raw: Vec<Option<f64>> = (0..t_n).map(|t| frame_ratio(seq.frame(t))).collect();
    let fallback = {
        let mut v: Vec<f64> = raw.iter().flatten().copied().collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v.get(v.len() / 2).copied().unwrap_or(1.0)
    };
    const HALF: usize = 7;
    Some(
        (0..t_n)
            .map(|t| {
                let mut w: Vec<f64> = raw[t.saturating_sub(HALF)..(t + HALF + 1).min(t_n)].iter().flatten().copied().collect();
                if w.is_empty() {
                    return fallback;
                }
                w.sort_by(|a, b| a.total_cmp(b));
                w[w.len() / 2]
            })
            .collect(),
    )
}

/// The sequence with frame t's x extent multiplied by `ratios[t]` about the frame's x centre
/// (height kept). `ratios` must have one value per frame.
pub fn rescale_width(seq: &Sequence, ratios: &[f64]) -> Sequence {
    let centre: Vec<f64> = (0..seq.num_frames())
        .map(|t| {
            let f = seq.frame(t);
            let lo = f.iter().map(|p| p[0]).filter(|v| v.is_finite()).fold(f64::MAX, f64::min);
            let hi = f.iter().map(|p| p[0]).filter(|v| v.is_finite()).fold(f64::MIN, f64::max);
            if lo <= hi { 0.5 * (lo + hi) } else { CANVAS / 2.0 }
        })
        .collect();
    seq.map_positions(|t, _, p| [centre[t] + (p[0] - centre[t]) * ratios[t], p[1]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Layout;

    fn seq_with_gap() -> Sequence {
        let l = Layout::Common13;
        let mut xy = Vec::new();
        let mut conf = Vec::new();
        for t in 0..5 {
            for j in 0..13 {
                if j == 3 && (t == 1 || t == 2 || t == 4) || j == 4 && t == 0 {
                    xy.push([f64::NAN, f64::NAN]);
                    conf.push(0.0);
                } else {
                    xy.push([t as f64 * 3.0 + j as f64, 10.0 * j as f64]);
                    conf.push(1.0);
                }
            }
        }
        Sequence::new(l, xy, conf, CoordSpace::Pixels).unwrap()
    }

    #[test]
    fn interpolation_is_linear_and_holds_ends() {
        let s = interpolate_missing(&seq_with_gap()).unwrap();
        assert_eq!(s.missing_count(), 0);
        // joint 3 observed at t=0 (x=3) and t=3 (x=12): t=1 -> 6, t=2 -> 9, t=4 holds 12
        assert!((s.get(1, 3)[0] - 6.0).abs() < 1e-12);
        assert!((s.get(2, 3)[0] - 9.0).abs() < 1e-12);
        assert!((s.get(4, 3)[0] - 12.0).abs() < 1e-12);
        // joint 4 missing at t=0 holds the first observation (t=1: x = 3 + 4)
        assert!((s.get(0, 4)[0] - 7.0).abs() < 1e-12);
        assert_eq!(s.frame_conf(1)[3], 0.0);
    }

    #[test]
    fn never_observed_joint_is_an_error() {
        let l = Layout::Common13;
        let mut xy = vec![[1.0, 2.0]; 2 * 13];
        let mut conf = vec![1.0; 2 * 13];
        for t in 0..2 {
            xy[t * 13 + 5] = [f64::NAN, f64::NAN];
            conf[t * 13 + 5] = 0.0;
        }
        let s = Sequence::new(l, xy, conf, CoordSpace::Pixels).unwrap();
        let e = interpolate_missing(&s).unwrap_err().to_string();
        assert!(e.contains("left_wrist"), "{e}");
    }

    #[test]
    fn canonical_round_trip_and_height() {
        let s = interpolate_missing(&seq_with_gap()).unwrap();
        let (c, tr) = to_canonical(&s).unwrap();
        let back = from_canonical(&c, &tr, CoordSpace::Pixels);
        for (a, b) in back.positions().iter().zip(s.positions()) {
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
        }
        // head (joint 0, y=0) to ankles (joints 11/12, y=120): height 120 -> 400.
        let h = c.get(0, 12)[1] - c.get(0, 0)[1];
        assert!((h - 400.0).abs() < 1e-9, "{h}");
    }

    #[test]
    fn unit_per_frame_uses_fixed_map() {
        let mut s = interpolate_missing(&seq_with_gap()).unwrap();
        s.space = CoordSpace::UnitPerFrame;
        let tr = canonical_transform(&s).unwrap();
        assert_eq!(tr.apply([0.0, 1.0]), [56.0, 456.0]);
    }

    #[test]
    fn per_frame_normalise_spans_unit_square() {
        let s = per_frame_normalise(&interpolate_missing(&seq_with_gap()).unwrap());
        for t in 0..s.num_frames() {
            let xs: Vec<f64> = s.frame(t).iter().map(|p| p[0]).collect();
            let lo = xs.iter().cloned().fold(f64::MAX, f64::min);
            let hi = xs.iter().cloned().fold(f64::MIN, f64::max);
            assert!(lo.abs() < 1e-12 && (hi - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn smoothing_keeps_constants() {
        let s = Sequence::from_positions(Layout::Common13, vec![[5.0, 7.0]; 13 * 10], CoordSpace::Pixels).unwrap();
        let sm = smooth(&s, 2.0);
        for p in sm.positions() {
            assert!((p[0] - 5.0).abs() < 1e-12 && (p[1] - 7.0).abs() < 1e-12);
        }
    }

    #[test]
    fn frame_ratio_is_the_plain_grid_search() {
        // The straightforward search over the same grid, for frames of a squeezed standard body
        // with a deterministic wobble on each joint.
        let plain = |f: &[[f64; 2]]| -> Option<f64> {
            let d: Vec<(f64, f64, f64, f64)> = LIMBS.iter().map(|&(i, j, l, w)| ((f[j][0] - f[i][0]).powi(2), (f[j][1] - f[i][1]).powi(2), l, w)).collect();
            if d.iter().any(|x| !(x.0.is_finite() && x.1.is_finite())) {
                return None;
            }
            let mut best: Option<(f64, f64)> = None;
            for k in 0..=80 {
                let r = 4f64.powf(2.0 * k as f64 / 80.0 - 1.0);
                let m: Vec<f64> = d.iter().map(|x| (r * r * x.0 + x.1).sqrt()).collect();
                let (num, den) = d.iter().zip(&m).fold((0.0, 0.0), |(a, b), (x, mk)| (a + x.3 * mk * x.2, b + x.3 * mk * mk));
                if den <= 0.0 {
                    continue;
                }
                let sc = num / den;
                let err: f64 = d.iter().zip(&m).map(|(x, mk)| x.3 * ((sc * mk - x.2) / x.2).powi(2)).sum();
                if best.is_none_or(|(e, _)| err < e) {
                    best = Some((err, r));
                }
            }
            best.map(|b| b.1)
        };
        for t in 0..200 {
            let squeeze = 0.3 + 0.02 * t as f64;
            let f: Vec<[f64; 2]> = (0..13).map(|j| [squeeze * (j as f64 * 7.3 + (t * j) as f64 % 5.0), j as f64 * 11.0 + (t as f64 * 0.7).sin()]).collect();
            assert_eq!(frame_ratio(&f).map(f64::to_bits), plain(&f).map(f64::to_bits), "frame {t}");
        }
        let mut f = vec![[0.0; 2]; 13];
        assert_eq!(frame_ratio(&f), plain(&f));
        f[3][0] = f64::NAN;
        assert_eq!(frame_ratio(&f), None);
    }
}
