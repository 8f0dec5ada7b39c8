//! Inputs of the description model: units (primitives, or raw frames for the baseline) and their
//! feature vectors.
//!
//! Every source goes through the same preprocessing ([`prepare`]): the common 13-joint layout,
//! interpolation of missing joints, per-frame min-max normalisation (what RepCount's upstream
//! pipeline did), then the canonical 512 frame (`x * 400 + 56`). So one model serves RepCount,
//! MediaPipe JSON, the simulator and mocap alike.

use crate::DescribeError;
use pmc_motion::{preprocess, Layout, Sequence};
use serde::{Deserialize, Serialize};

/// Joints used by the model (the layout every other layout shares).
pub const LAYOUT: Layout = Layout::Common13;
/// Number of joints.
pub const J: usize = 13;
/// Feature dimension per unit: 4 control points per joint relative to the body centre (J x 8),
/// per-joint displacement over the unit (J x 2), ln(duration in frames).
pub const DIM: usize = J * 8 + J * 2 + 1;

/// One input unit: a span of frames [start_frame, end_frame) and one cubic Bezier per joint
/// (4 control points, canonical coordinates).
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    pub start_frame: usize,
    pub end_frame: usize,
    pub curves: Vec<[[f64; 2]; 4]>,
}

/// The common preprocessing: common-13 layout, missing joints interpolated, per-frame
/// normalisation, canonical frame.
pub fn prepare(seq: &Sequence) -> Result<Sequence, DescribeError> {
    if seq.is_empty() {
        return Err(DescribeError::Input("empty sequence (no frames)".into()));
    }
    let s = seq.to_layout(LAYOUT).map_err(|e| DescribeError::Input(e.to_string()))?;
    let s = preprocess::interpolate_missing(&s).map_err(|e| DescribeError::Input(e.to_string()))?;
    let s = preprocess::per_frame_normalise(&s);
    let (s, _) = preprocess::to_canonical(&s).map_err(|e| DescribeError::Input(e.to_string()))?;
    Ok(s)
}

/// How much a prepared sequence moves and how much like a body: the gate that keeps a still or
/// non-human input from being described as repetitions. Both look at the joints that move most,
/// because in many motions only a limb moves (a bench press or a push-up seen from the side
/// moves the arms, strumming a guitar one hand).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Liveliness {
    /// The largest spread over time of a joint's position (root of the summed per-axis
    /// variances), canonical units (the body's extent is about 400).
    pub movement: f64,
    /// Median over the [`MOVING_JOINTS`] most moving joints of the root-mean-square
    /// frame-to-frame step over the joint's spread: a body's joints move smoothly (small),
    /// independent random points jump (about 1.4).
    pub jerkiness: f64,
}

/// How many of the most moving joints the jerkiness looks at: 3 of 13, so one fast joint (a
/// racket arm's wrist in a single swing) does not decide it alone.
pub const MOVING_JOINTS: usize = 3;
/// Below this movement a sequence is still. On RepCount the least moving sequence has 33; on
/// Penn Action's 1258 training clips 4 have less (one annotated with every joint fixed, three
/// guitar strums whose hand barely moves); a still pose with +-2 px of detection jitter has
/// at most 3.5 (`examples/liveliness.rs`).
pub const MIN_MOVEMENT: f64 = 5.0;
/// Above this jerkiness a sequence is not a body: RepCount's and Penn Action's sequences have at
/// most 1.12, uniform noise and a still pose's jitter at least 1.38 (`examples/liveliness.rs`).
pub const MAX_JERKINESS: f64 = 1.3;

/// [`Liveliness`] of a prepared sequence ([`prepare`]: gap-free, canonical).
pub fn liveliness(prep: &Sequence) -> Liveliness {
    let (t_n, j_n) = (prep.num_frames(), prep.num_joints());
    if t_n < 2 || j_n == 0 {
        return Liveliness { movement: 0.0, jerkiness: 0.0 };
    }
    let n = t_n as f64;
    // (spread, jerkiness) per joint.
    let mut joints: Vec<(f64, f64)> = Vec::with_capacity(j_n);
    for j in 0..j_n {
        let (mut m, mut q, mut step) = ([0.0f64; 2], [0.0f64; 2], 0.0f64);
        for t in 0..t_n {
            let p = prep.get(t, j);
            for a in 0..2 {
                m[a] += p[a];
                q[a] += p[a] * p[a];
            }
            if t > 0 {
                let o = prep.get(t - 1, j);
                step += (p[0] - o[0]).powi(2) + (p[1] - o[1]).powi(2);
            }
        }
        let s = (0..2).map(|a| (q[a] / n - (m[a] / n).powi(2)).max(0.0)).sum::<f64>().sqrt();
        joints.push((s, if s > 1e-9 { (step / (n - 1.0)).sqrt() / s } else { 0.0 }));
    }
    // Most moving first; ties (and NaN, which a prepared sequence has none of) in joint order.
    joints.sort_by(|a, b| b.0.total_cmp(&a.0));
    let top = &joints[..MOVING_JOINTS.min(j_n)];
    let mut jerk: Vec<f64> = top.iter().map(|p| p.1).collect();
    jerk.sort_by(|a, b| a.total_cmp(b));
    Liveliness { movement: joints[0].0, jerkiness: jerk[jerk.len() / 2] }
}

/// Why a prepared sequence is not described at all (`None`: it is a moving body): still
/// (movement below [`MIN_MOVEMENT`]) or not body-like (jerkiness above [`MAX_JERKINESS`]).
pub fn not_a_moving_body(prep: &Sequence) -> Option<String> {
    let l = liveliness(prep);
    if !(l.movement >= MIN_MOVEMENT) {
        return Some(format!("no movement (its most moving joint moves {:.1} canonical units, less than {MIN_MOVEMENT})", l.movement));
    }
    if !(l.jerkiness <= MAX_JERKINESS) {
        return Some(format!(
            "not a body (joints jump {:.2} of their spread between frames, more than {MAX_JERKINESS})",
            l.jerkiness
        ));
    }
    None
}

/// Raw frames as units (the baseline): each frame is a constant curve of duration 1.
pub(crate) fn frames_as_units(seq: &Sequence) -> Vec<Unit> {
    (0..seq.num_frames())
        .map(|t| Unit {
            start_frame: t,
            end_frame: t + 1,
            curves: seq.frame(t).iter().map(|&p| [p; 4]).collect(),
        })
        .collect()
}

/// Primitives of a prepared (canonical) sequence from `pmc_primitives::extract` with `params`:
/// one unit per primitive, its curves' control points as extracted.
pub(crate) fn primitive_units(seq: &Sequence, params: &pmc_primitives::ExtractParams) -> Result<Vec<Unit>, DescribeError> {
    let prog = pmc_primitives::extract(seq, params).map_err(|e| DescribeError::Input(format!("primitive extraction: {e}")))?;
    Ok(prog
        .primitives
        .iter()
        .map(|p| Unit { start_frame: p.start_frame, end_frame: p.end_frame, curves: p.curves.iter().map(|c| c.points).collect() })
        .collect())
}

/// Time-stretch by `factor` (> 1 = slower, more frames): round(T * factor) frames, each the
/// linear interpolation of the input at time t / factor. For a prepared (gap-free) sequence.
pub fn resample(seq: &Sequence, factor: f64) -> Sequence {
    let t_n = seq.num_frames();
    if t_n < 2 || (factor - 1.0).abs() < 1e-9 || !(factor > 0.0) {
        return seq.clone();
    }
    let n = ((t_n as f64 * factor).round() as usize).max(2);
    let j = seq.num_joints();
    let mut xy = Vec::with_capacity(n * j);
    let mut conf = Vec::with_capacity(n * j);
    for i in 0..n {
        let s = (i as f64 / factor).min((t_n - 1) as f64);
        let a = s.floor() as usize;
        let b = (a + 1).min(t_n - 1);
        let w = s - a as f64;
        for k in 0..j {
            let (p, q) = (seq.get(a, k), seq.get(b, k));
            xy.push([p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])]);
            conf.push(seq.frame_conf(if w < 0.5 { a } else { b })[k]);
        }
    }
    match Sequence::new(seq.layout(), xy, conf, seq.space) {
        Ok(s) => s.with_fps(seq.fps).with_source(seq.source.clone()),
        Err(_) => seq.clone(),
    }
}

/// Left-right mirror of a prepared (canonical, common-13) sequence: x -> 512 - x and every left
/// joint swapped with its right twin (the canonical frame's mirror of per-frame `x -> 1 - x`).
pub fn mirror(seq: &Sequence) -> Sequence {
    let twin: Vec<usize> = seq.layout().mirror_twins();
    let src = seq.clone();
    seq.map_positions(|t, j, _| {
        let p = src.get(t, twin[j]);
        [512.0 - p[0], p[1]]
    })
}

/// Least-squares cubic Bezier fits on fixed-length pieces of `len` frames (the last piece takes the
/// remainder; pieces under 4 frames are merged into the previous one). A simple, extraction-free
/// segmentation used in tests and as a fallback.
pub fn fixed_units(seq: &Sequence, len: usize) -> Vec<Unit> {
    let t_n = seq.num_frames();
    let len = len.max(4);
    let mut bounds = Vec::new();
    let mut a = 0;
    while a < t_n {
        let mut b = (a + len).min(t_n);
        if t_n - b < 4 {
            b = t_n;
        }
        bounds.push((a, b));
        a = b;
    }
    bounds
        .into_iter()
        .map(|(a, b)| Unit {
            start_frame: a,
            end_frame: b,
            curves: (0..seq.num_joints()).map(|j| fit_bezier(&(a..b).map(|t| seq.get(t, j)).collect::<Vec<_>>())).collect(),
        })
        .collect()
}

fn bern(u: f64) -> [f64; 4] {
    let v = 1.0 - u;
    [v * v * v, 3.0 * u * v * v, 3.0 * u * u * v, u * u * u]
}

/// Least-squares cubic Bezier through samples at u = i / (n - 1); fewer than 4 samples give a line.
pub(crate) fn fit_bezier(p: &[[f64; 2]]) -> [[f64; 2]; 4] {
    let n = p.len();
    if n == 0 {
        return [[0.0; 2]; 4];
    }
    if n < 4 {
        let (a, b) = (p[0], p[n - 1]);
        let l = |u: f64| [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])];
        return [a, l(1.0 / 3.0), l(2.0 / 3.0), b];
    }
    let mut m = [[0.0f64; 4]; 4];
    let mut r = [[0.0f64; 2]; 4];
    for (i, q) in p.iter().enumerate() {
        let b = bern(i as f64 / (n - 1) as f64);
        for x in 0..4 {
            for y in 0..4 {
                m[x][y] += b[x] * b[y];
            }
            r[x][0] += b[x] * q[0];
            r[x][1] += b[x] * q[1];
        }
    }
    // Gaussian elimination with partial pivoting on the 4 x 4 normal equations.
    for c in 0..4 {
        let piv = (c..4).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs())).unwrap_or(c);
        m.swap(c, piv);
        r.swap(c, piv);
        let d = m[c][c];
        if d.abs() < 1e-12 {
            continue;
        }
        for row in 0..4 {
            if row != c {
                let f = m[row][c] / d;
                for k in 0..4 {
                    m[row][k] -= f * m[c][k];
                }
                r[row][0] -= f * r[c][0];
                r[row][1] -= f * r[c][1];
            }
        }
    }
    let mut out = [[0.0; 2]; 4];
    for c in 0..4 {
        let d = if m[c][c].abs() < 1e-12 { 1.0 } else { m[c][c] };
        out[c] = [r[c][0] / d, r[c][1] / d];
    }
    out
}

/// Raw (unnormalised) features of each unit, DIM values each.
pub(crate) fn unit_features(units: &[Unit]) -> Result<Vec<f32>, DescribeError> {
    let hips = LAYOUT.hip_joints();
    let mut out = Vec::with_capacity(units.len() * DIM);
    for (k, u) in units.iter().enumerate() {
        if u.curves.len() != J {
            return Err(DescribeError::Input(format!("unit {k} has {} curves, expected {J}", u.curves.len())));
        }
        if u.end_frame <= u.start_frame {
            return Err(DescribeError::Input(format!("unit {k} has an empty frame span")));
        }
        if u.curves.iter().flatten().flatten().any(|v| !v.is_finite()) {
            return Err(DescribeError::Input(format!("unit {k} has a non-finite control point")));
        }
        // Body centre: mid-hip at the unit's start.
        let mut c = [0.0; 2];
        for &h in &hips {
            c[0] += u.curves[h][0][0] / hips.len() as f64;
            c[1] += u.curves[h][0][1] / hips.len() as f64;
        }
        for curve in &u.curves {
            for p in curve {
                out.push((p[0] - c[0]) as f32);
                out.push((p[1] - c[1]) as f32);
            }
        }
        for curve in &u.curves {
            out.push((curve[3][0] - curve[0][0]) as f32);
            out.push((curve[3][1] - curve[0][1]) as f32);
        }
        out.push(((u.end_frame - u.start_frame) as f32).ln());
    }
    Ok(out)
}

/// Per-dimension mean and standard deviation of the features, saved with the model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeatureNorm {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl FeatureNorm {
    /// Statistics over the rows of several feature matrices (each `rows x DIM`).
    pub fn fit<'a>(feats: impl Iterator<Item = &'a [f32]>) -> FeatureNorm {
        let mut s = vec![0.0f64; DIM];
        let mut s2 = vec![0.0f64; DIM];
        let mut n = 0usize;
        for f in feats {
            for row in f.chunks_exact(DIM) {
                for (i, &v) in row.iter().enumerate() {
                    s[i] += v as f64;
                    s2[i] += (v as f64) * (v as f64);
                }
                n += 1;
            }
        }
        let n = n.max(1) as f64;
        let mean: Vec<f32> = s.iter().map(|&v| (v / n) as f32).collect();
        let std: Vec<f32> = s2
            .iter()
            .zip(&s)
            .map(|(&q, &m)| ((q / n - (m / n).powi(2)).max(0.0).sqrt() as f32).max(1e-3))
            .collect();
        FeatureNorm { mean, std }
    }

    pub fn apply(&self, feats: &mut [f32]) {
        for row in feats.chunks_exact_mut(DIM) {
            for i in 0..DIM {
                row[i] = (row[i] - self.mean[i]) / self.std[i];
            }
        }
    }

    pub fn validate(&self) -> Result<(), DescribeError> {
        if self.mean.len() != DIM || self.std.len() != DIM {
            return Err(DescribeError::Model(format!("feature normalisation has {} values, expected {DIM}", self.mean.len())));
        }
        if self.mean.iter().chain(&self.std).any(|v| !v.is_finite()) || self.std.iter().any(|&v| v <= 0.0) {
            return Err(DescribeError::Model("feature normalisation has non-finite or non-positive values".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bezier_fit_recovers_a_cubic() {
        let ctrl = [[0.0, 0.0], [10.0, 30.0], [20.0, -5.0], [40.0, 2.0]];
        let pts: Vec<[f64; 2]> = (0..9)
            .map(|i| {
                let b = bern(i as f64 / 8.0);
                [
                    (0..4).map(|k| b[k] * ctrl[k][0]).sum(),
                    (0..4).map(|k| b[k] * ctrl[k][1]).sum(),
                ]
            })
            .collect();
        let f = fit_bezier(&pts);
        for k in 0..4 {
            assert!((f[k][0] - ctrl[k][0]).abs() < 1e-9 && (f[k][1] - ctrl[k][1]).abs() < 1e-9);
        }
    }

    #[test]
    fn features_reject_bad_units() {
        let u = Unit { start_frame: 0, end_frame: 0, curves: vec![[[0.0; 2]; 4]; J] };
        assert!(unit_features(&[u]).is_err());
        let u = Unit { start_frame: 0, end_frame: 2, curves: vec![[[0.0; 2]; 4]; 3] };
        assert!(unit_features(&[u]).is_err());
        let mut u = Unit { start_frame: 0, end_frame: 2, curves: vec![[[0.0; 2]; 4]; J] };
        u.curves[2][1][0] = f64::NAN;
        assert!(unit_features(&[u]).is_err());
    }
}
