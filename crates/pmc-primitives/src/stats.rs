//! Statistics of an extraction: reconstruction error, rate, compression, and primitives per
//! labelled repetition.
//!
//! Definitions:
//! * **Reconstruction error**: the L2 distance, in canonical units, between a joint's executed
//!   position and its target, for every (frame, joint) pair. *Against raw*: the target is the raw
//!   input mapped to canonical coordinates, over detected points only (missing ones have no
//!   truth). *Against cleaned*: the target is the interpolated and glitch-repaired input the
//!   program was fitted to, over all frames. A frame's error is the mean of its joints' distances
//!   ("mean per-joint L2"); the reported **mean** is over all (frame, joint) pairs (equal to the
//!   mean over frames when every detected frame has all joints, as in RepCount) and the reported
//!   **median** is the median over frames of the frame errors, pooled over sequences for a
//!   dataset. The median over individual (frame, joint) pairs is reported as `*_point_median`.
//! * **Primitives per second**: primitives / duration, with the sequence's fps, or 30 fps where
//!   the source records none (`fps_assumed`).
//! * **Compression ratio**: numbers stored in the program / numbers in the keypoints
//!   ([`crate::ConcreteProgram::compression_ratio`]).
//! * **Primitives per repetition**: a primitive belongs to the labelled repetition [s, e) that
//!   contains its temporal midpoint (start + end) / 2; each repetition's count is the number of
//!   primitives belonging to it. A sequence's mode is its most frequent count (ties: the smaller).
//!   Reported: the median count over all repetitions, and the fraction of all repetitions whose
//!   count equals their own sequence's mode.

use crate::Extraction;
use pmc_motion::Labels;
use serde::{Deserialize, Serialize};

/// The frame rate assumed where a sequence records none.
pub const DEFAULT_FPS: f64 = 30.0;

/// Statistics of one sequence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SequenceStats {
    pub name: String,
    pub num_frames: usize,
    pub num_primitives: usize,
    /// Mean per-joint L2 error against the raw input, detected points only.
    pub error_raw_mean: f64,
    pub error_raw_median: f64,
    pub error_raw_point_median: f64,
    /// Number of detected (frame, joint) pairs the raw error is taken over.
    pub error_raw_points: usize,
    /// Mean per-joint L2 error against the cleaned input.
    pub error_clean_mean: f64,
    pub error_clean_median: f64,
    pub mean_primitive_frames: f64,
    pub primitives_per_second: f64,
    pub fps_assumed: bool,
    pub compression_ratio: f64,
    /// Primitive count of each labelled repetition (empty without labels).
    pub primitives_per_repetition: Vec<usize>,
    /// The most frequent count (ties: the smaller), if there are repetitions.
    pub repetition_mode: Option<usize>,
    /// How many repetitions have the mode count.
    pub repetitions_at_mode: usize,
    pub points_repaired: usize,
    pub frames_repaired: usize,
}

/// Pooled statistics of a dataset.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DatasetStats {
    pub sequences: usize,
    pub frames: usize,
    pub primitives: usize,
    pub error_raw_mean: f64,
    pub error_raw_median: f64,
    pub error_raw_point_median: f64,
    /// 90th percentile of the frame errors against raw.
    pub error_raw_p90: f64,
    pub error_clean_mean: f64,
    pub error_clean_median: f64,
    pub mean_primitive_frames: f64,
    pub primitives_per_second: f64,
    pub compression_ratio: f64,
    pub repetitions: usize,
    /// Median primitives per labelled repetition (NaN without labels).
    pub primitives_per_repetition_median: f64,
    pub primitives_per_repetition_mean: f64,
    /// Fraction of repetitions whose count equals their sequence's mode (NaN without labels).
    pub repetitions_at_mode_fraction: f64,
    pub points_repaired: usize,
    pub frames_repaired: usize,
}

/// Collects per-sequence statistics and the pooled error samples for dataset medians.
#[derive(Clone, Debug, Default)]
pub struct StatsAccumulator {
    raw: Vec<f32>,
    raw_frames: Vec<f32>,
    clean: Vec<f32>,
    clean_frames: Vec<f32>,
    per_sequence: Vec<SequenceStats>,
}

fn median_f32(v: &mut [f32]) -> f64 {
    quantile_f32(v, 0.5)
}

fn quantile_f32(v: &mut [f32], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_unstable_by(|a, b| a.total_cmp(b));
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    let f = pos - lo as f64;
    v[lo] as f64 * (1.0 - f) + v[hi] as f64 * f
}

fn median_usize(v: &[usize]) -> f64 {
    let mut v: Vec<f32> = v.iter().map(|&x| x as f32).collect();
    median_f32(&mut v)
}

/// Counts the primitives of each labelled repetition (midpoint rule, see the module docs).
pub fn primitives_per_repetition(bounds: &[(usize, usize)], cycles: &[(usize, usize)]) -> Vec<usize> {
    cycles
        .iter()
        .map(|&(s, e)| {
            bounds
                .iter()
                .filter(|&&(a, b)| {
                    let mid2 = a + b; // twice the midpoint, to stay in integers
                    2 * s <= mid2 && mid2 < 2 * e
                })
                .count()
        })
        .collect()
}

/// The most frequent value (ties: the smaller) and how often it occurs.
pub fn mode(v: &[usize]) -> Option<(usize, usize)> {
    let mut s = v.to_vec();
    s.sort_unstable();
    let mut best: Option<(usize, usize)> = None;
    let mut i = 0;
    while i < s.len() {
        let mut k = i;
        while k < s.len() && s[k] == s[i] {
            k += 1;
        }
        if best.is_none_or(|(_, c)| k - i > c) {
            best = Some((s[i], k - i));
        }
        i = k;
    }
    best
}

impl StatsAccumulator {
    pub fn new() -> StatsAccumulator {
        StatsAccumulator::default()
    }

    /// Measures one extraction (with the sequence's repetition labels, if any) and keeps its error
    /// samples for the pooled medians.
    pub fn add(&mut self, ex: &Extraction, labels: Option<&Labels>) -> SequenceStats {
        let s = measure_into(ex, labels, &mut self.raw, &mut self.raw_frames, &mut self.clean, &mut self.clean_frames);
        self.per_sequence.push(s.clone());
        s
    }

    pub fn per_sequence(&self) -> &[SequenceStats] {
        &self.per_sequence
    }

    /// The pooled statistics over everything added.
    pub fn finish(&self) -> DatasetStats {
        let ps = &self.per_sequence;
        let frames: usize = ps.iter().map(|s| s.num_frames).sum();
        let prims: usize = ps.iter().map(|s| s.num_primitives).sum();
        let seconds: f64 = ps
            .iter()
            .map(|s| if s.primitives_per_second > 0.0 { s.num_primitives as f64 / s.primitives_per_second } else { 0.0 })
            .sum();
        let mean = |v: &[f32]| if v.is_empty() { f64::NAN } else { v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64 };
        let (mut raw, mut rf, clean, mut cf) =
            (self.raw.clone(), self.raw_frames.clone(), self.clean.clone(), self.clean_frames.clone());
        let reps: Vec<usize> = ps.iter().flat_map(|s| s.primitives_per_repetition.iter().copied()).collect();
        let at_mode: usize = ps.iter().map(|s| s.repetitions_at_mode).sum();
        let stored: f64 = ps.iter().map(|s| s.compression_ratio * s.num_frames as f64).sum();
        DatasetStats {
            sequences: ps.len(),
            frames,
            primitives: prims,
            error_raw_mean: mean(&raw),
            error_raw_median: median_f32(&mut rf),
            error_raw_point_median: median_f32(&mut raw),
            error_raw_p90: quantile_f32(&mut rf, 0.9),
            error_clean_mean: mean(&clean),
            error_clean_median: median_f32(&mut cf),
            mean_primitive_frames: if prims > 0 { frames as f64 / prims as f64 } else { f64::NAN },
            primitives_per_second: if seconds > 0.0 { prims as f64 / seconds } else { f64::NAN },
            compression_ratio: if frames > 0 { stored / frames as f64 } else { f64::NAN },
            repetitions: reps.len(),
            primitives_per_repetition_median: median_usize(&reps),
            primitives_per_repetition_mean: if reps.is_empty() {
                f64::NAN
            } else {
                reps.iter().sum::<usize>() as f64 / reps.len() as f64
            },
            repetitions_at_mode_fraction: if reps.is_empty() { f64::NAN } else { at_mode as f64 / reps.len() as f64 },
            points_repaired: ps.iter().map(|s| s.points_repaired).sum(),
            frames_repaired: ps.iter().map(|s| s.frames_repaired).sum(),
        }
    }
}

/// Statistics of one extraction on its own.
pub fn measure(ex: &Extraction, labels: Option<&Labels>) -> SequenceStats {
    measure_into(ex, labels, &mut Vec::new(), &mut Vec::new(), &mut Vec::new(), &mut Vec::new())
}

/// The per-point error samples of an extraction: (against raw, detected only; against cleaned).
pub fn error_samples(ex: &Extraction) -> (Vec<f32>, Vec<f32>) {
    let (mut r, mut c) = (Vec::new(), Vec::new());
    push_errors(ex, &mut r, &mut Vec::new(), &mut c, &mut Vec::new());
    (r, c)
}

fn push_errors(
    ex: &Extraction,
    raw: &mut Vec<f32>,
    raw_frames: &mut Vec<f32>,
    clean: &mut Vec<f32>,
    clean_frames: &mut Vec<f32>,
) -> (usize, f64, usize, f64) {
    let p = &ex.program;
    let j = p.num_joints();
    let mut frame = vec![[0.0; 2]; j];
    let (mut nr, mut sr, mut nc, mut sc) = (0usize, 0.0f64, 0usize, 0.0f64);
    let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    for t in 0..p.num_frames {
        if !p.eval_frame_into(t, &mut frame) {
            continue;
        }
        let (r0, sr0, sc0) = (nr, sr, sc);
        for (jj, &q) in frame.iter().enumerate() {
            let r = ex.raw.get(t, jj);
            if !r[0].is_nan() {
                let d = dist(q, r);
                raw.push(d as f32);
                sr += d;
                nr += 1;
            }
            let d = dist(q, ex.cleaned.get(t, jj));
            clean.push(d as f32);
            sc += d;
            nc += 1;
        }
        if nr > r0 {
            raw_frames.push(((sr - sr0) / (nr - r0) as f64) as f32);
        }
        clean_frames.push(((sc - sc0) / j as f64) as f32);
    }
    (nr, sr, nc, sc)
}

fn measure_into(
    ex: &Extraction,
    labels: Option<&Labels>,
    raw: &mut Vec<f32>,
    raw_frames: &mut Vec<f32>,
    clean: &mut Vec<f32>,
    clean_frames: &mut Vec<f32>,
) -> SequenceStats {
    let p = &ex.program;
    let (r0, rf0, cf0) = (raw.len(), raw_frames.len(), clean_frames.len());
    let (nr, sr, nc, sc) = push_errors(ex, raw, raw_frames, clean, clean_frames);
    let mut rp = raw[r0..].to_vec();
    let mut rs = raw_frames[rf0..].to_vec();
    let mut cs = clean_frames[cf0..].to_vec();
    let fps = p.fps.filter(|f| f.is_finite() && *f > 0.0);
    let seconds = p.num_frames as f64 / fps.unwrap_or(DEFAULT_FPS);
    let spans: Vec<(usize, usize)> = p.primitives.iter().map(|q| (q.start_frame, q.end_frame)).collect();
    let per_rep = labels.map(|l| primitives_per_repetition(&spans, &l.cycles)).unwrap_or_default();
    let m = mode(&per_rep);
    SequenceStats {
        name: p.name.clone(),
        num_frames: p.num_frames,
        num_primitives: p.len(),
        error_raw_mean: if nr > 0 { sr / nr as f64 } else { f64::NAN },
        error_raw_median: median_f32(&mut rs),
        error_raw_point_median: median_f32(&mut rp),
        error_raw_points: nr,
        error_clean_mean: if nc > 0 { sc / nc as f64 } else { f64::NAN },
        error_clean_median: median_f32(&mut cs),
        mean_primitive_frames: if p.is_empty() { f64::NAN } else { p.num_frames as f64 / p.len() as f64 },
        primitives_per_second: if seconds > 0.0 { p.len() as f64 / seconds } else { 0.0 },
        fps_assumed: fps.is_none(),
        compression_ratio: p.compression_ratio(),
        repetition_mode: m.map(|x| x.0),
        repetitions_at_mode: m.map_or(0, |x| x.1),
        primitives_per_repetition: per_rep,
        points_repaired: ex.clean_report.points_repaired,
        frames_repaired: ex.clean_report.frames_repaired,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn midpoint_rule_and_mode() {
        let b = [(0, 10), (10, 20), (20, 30), (30, 34), (34, 50)];
        // midpoints 5, 15, 25, 32, 42
        assert_eq!(primitives_per_repetition(&b, &[(0, 20), (20, 40), (40, 50)]), vec![2, 2, 1]);
        assert_eq!(mode(&[2, 2, 1, 3, 3]), Some((2, 2)));
        assert_eq!(mode(&[]), None);
    }
}
