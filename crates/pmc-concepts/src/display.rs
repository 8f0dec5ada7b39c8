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

use crate::synth::OutRepetition;
use crate::{ConceptLibrary, ConceptSpace};
use pmc_motion::{preprocess, Sequence};

/// The sequence with each frame's x extent rescaled by its estimated width/height ratio
/// ([`preprocess::aspect_ratios`]), for drawing. Layouts other than common-13 are returned
/// unchanged.
pub fn restore_aspect(seq: &Sequence) -> Sequence {
    match preprocess::aspect_ratios(seq) {
        Some(r) => preprocess::rescale_width(seq, &r),
        None => seq.clone(),
    }
}

/// A synthesised (or edited) sequence as it should be drawn: the frames of repetitions of concepts
/// learnt per-frame normalised get their aspect ratio re-estimated ([`restore_aspect`]); frames of
/// real-body concepts ([`ConceptSpace::Body`]) are drawn as they are. A frame outside every
/// repetition follows the nearest one; with no repetitions the sequence is restored whole.
pub fn for_drawing(seq: &Sequence, lib: &ConceptLibrary, reps: &[OutRepetition]) -> Sequence {
    let body = |c: &str| lib.get(c).is_ok_and(|m| m.space == ConceptSpace::Body);
    if reps.is_empty() || !reps.iter().any(|r| body(&r.concept)) {
        return restore_aspect(seq);
    }
    let Some(r) = preprocess::aspect_ratios(seq) else { return seq.clone() };
    // Frame t keeps its shape where the nearest repetition is of a real-body concept.
    let keep: Vec<bool> = (0..seq.num_frames())
        .map(|t| {
            let gap = |x: &OutRepetition| if t < x.start_frame { x.start_frame - t } else { t.saturating_sub(x.end_frame.saturating_sub(1)) };
            reps.iter().min_by_key(|x| gap(x)).is_some_and(|x| body(&x.concept))
        })
        .collect();
    let ratios: Vec<f64> = r.iter().zip(&keep).map(|(&v, &k)| if k { 1.0 } else { v }).collect();
    preprocess::rescale_width(seq, &ratios)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmc_motion::{CoordSpace, Layout};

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
