//! Drawing aid for motion in the per-frame-normalised space the library lives in.
//!
//! RepCount's keypoints were min-max normalised per frame, so in every frame the body fills the
//! canvas in x and in y: a standing person is drawn as wide as tall, and the width/height ratio
//! jumps as the arms go up. The library (and so everything synthesised from it) inherits this.
//! [`restore_aspect`] re-estimates, for drawing only, each frame's lost width/height ratio r from
//! the limbs: with per-frame-normalised limb vectors (dx, dy), the true squared lengths are
//! proportional to r^2 dx^2 + dy^2, so r is the least-squares fit of a dx^2 + b dy^2 = L^2 to
//! standard adult limb proportions L (arms, torso sides, legs: the limbs that stay roughly in the
//! image plane in these exercises), r = sqrt(a / b), smoothed over time by a running median.
//! Nothing that is measured (description, round trip, continuity) goes through it.

use pmc_motion::{Layout, Sequence};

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

/// The width/height ratio r of one frame: the r in [1/4, 4] (log grid) for which the limb lengths
/// sqrt(r^2 dx^2 + dy^2), scaled by their best common factor, are closest (weighted relative
/// squared error) to the standard ones. `None` for a degenerate frame.
fn frame_ratio(f: &[[f64; 2]]) -> Option<f64> {
    const STEPS: usize = 80;
    let d: Vec<(f64, f64, f64, f64)> = LIMBS
        .iter()
        .map(|&(i, j, l, w)| ((f[j][0] - f[i][0]).powi(2), (f[j][1] - f[i][1]).powi(2), l, w))
        .collect();
    if d.iter().any(|x| !(x.0.is_finite() && x.1.is_finite())) {
        return None;
    }
    let mut best: Option<(f64, f64)> = None;
    for k in 0..=STEPS {
        let r = 4f64.powf(2.0 * k as f64 / STEPS as f64 - 1.0);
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
}

/// The sequence with each frame's x extent rescaled by its estimated width/height ratio (about
/// the frame's x centre, height kept), for drawing. Layouts other than common-13 are returned
/// unchanged.
pub fn restore_aspect(seq: &Sequence) -> Sequence {
    if seq.layout() != Layout::Common13 || seq.num_frames() == 0 {
        return seq.clone();
    }
    let t_n = seq.num_frames();
    let raw: Vec<Option<f64>> = (0..t_n).map(|t| frame_ratio(seq.frame(t))).collect();
    let fallback = {
        let mut v: Vec<f64> = raw.iter().flatten().copied().collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v.get(v.len() / 2).copied().unwrap_or(1.0)
    };
    const HALF: usize = 7;
    let ratio: Vec<f64> = (0..t_n)
        .map(|t| {
            let mut w: Vec<f64> = raw[t.saturating_sub(HALF)..(t + HALF + 1).min(t_n)].iter().flatten().copied().collect();
            if w.is_empty() {
                return fallback;
            }
            w.sort_by(|a, b| a.total_cmp(b));
            w[w.len() / 2]
        })
        .collect();
    let centre: Vec<f64> = (0..t_n)
        .map(|t| {
            let f = seq.frame(t);
            let lo = f.iter().map(|p| p[0]).filter(|v| v.is_finite()).fold(f64::MAX, f64::min);
            let hi = f.iter().map(|p| p[0]).filter(|v| v.is_finite()).fold(f64::MIN, f64::max);
            if lo <= hi { 0.5 * (lo + hi) } else { 256.0 }
        })
        .collect();
    seq.map_positions(|t, _, p| [centre[t] + (p[0] - centre[t]) * ratio[t], p[1]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmc_motion::CoordSpace;

    /// A standing figure of the reference proportions, width squeezed by `r` then normalised to
    /// fill the square: restore_aspect must bring the ratio back.
    #[test]
    fn recovers_a_known_aspect() {
        // Joints (x, y) in body heights: nose, shoulders, elbows, wrists, hips, knees, ankles.
        let body: [[f64; 2]; 13] = [
            [0.0, 0.0],
            [-0.12, 0.16],
            [0.12, 0.16],
            [-0.26, 0.28],
            [0.26, 0.28],
            [-0.34, 0.4],
            [0.34, 0.4],
            [-0.08, 0.45],
            [0.08, 0.45],
            [-0.1, 0.695],
            [0.1, 0.695],
            [-0.1, 0.94],
            [0.1, 0.94],
        ];
        // Make the limbs exactly the reference lengths' direction-preserving versions is not
        // needed: compare the ratio restored from the normalised figure with the ratio the
        // same procedure gives on the unnormalised one.
        let w = 0.68;
        let h = 0.94;
        let norm: Vec<[f64; 2]> = body.iter().map(|p| [56.0 + 400.0 * (p[0] + 0.34) / w, 56.0 + 400.0 * p[1] / h]).collect();
        let seq = Sequence::from_positions(Layout::Common13, norm.repeat(3), CoordSpace::Canonical).unwrap();
        let out = restore_aspect(&seq);
        let f = out.frame(1);
        let width = f.iter().map(|p| p[0]).fold(f64::MIN, f64::max) - f.iter().map(|p| p[0]).fold(f64::MAX, f64::min);
        let height = f.iter().map(|p| p[1]).fold(f64::MIN, f64::max) - f.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
        // True width/height 0.72; the fit to standard proportions gets it within 25 %.
        let r = width / height;
        assert!((r - w / h).abs() < 0.25 * (w / h), "ratio {r} vs {}", w / h);
        // Other layouts are untouched.
        let s13 = Sequence::from_positions(Layout::Coco17, vec![[1.0, 2.0]; 17], CoordSpace::Canonical).unwrap();
        assert_eq!(restore_aspect(&s13).positions(), s13.positions());
    }
}
