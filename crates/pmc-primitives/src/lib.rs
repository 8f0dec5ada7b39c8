//! Primitive extraction: the second level of the PMC hierarchy (keypoints -> primitives).
//!
//! A sequence is cut into segments [a, b) shared by all joints; within a segment every joint's
//! trajectory is one cubic Bezier curve with uniform time parameterisation u = (t - a) / (b - a);
//! consecutive primitives share their boundary point (C0). The segmentation minimises
//! fitting error + lambda per segment by dynamic programming ([`segment`]), after glitch repair
//! ([`clean`]), and the final curves come from a robust C0-continuous refit.
//!
//! ```
//! use pmc_motion::{CoordSpace, Layout, Sequence};
//! use pmc_primitives::{extract, ExtractParams};
//! // 40 frames of a joint moving on a parabola (canonical coordinates), 13 joints.
//! let xy: Vec<[f64; 2]> = (0..40)
//!     .flat_map(|t| (0..13).map(move |j| [100.0 + 5.0 * t as f64, 200.0 + j as f64 + 0.2 * (t * t) as f64]))
//!     .collect();
//! let seq = Sequence::from_positions(Layout::Common13, xy, CoordSpace::Canonical).unwrap();
//! let program = extract(&seq, &ExtractParams::default()).unwrap();
//! assert_eq!(program.num_frames, 40);
//! assert!(program.reconstruction_error < 1e-3);
//! let back = program.execute().unwrap(); // keypoints again
//! assert_eq!(back.num_frames(), 40);
//! ```
//!
//! Architecture invariant: depends on `pmc-motion` only (no I/O, no model code); never prints.

pub mod bezier;
pub mod clean;
pub mod program;
pub mod segment;
pub mod stats;

pub use bezier::{CubicBezier, PinvCache};
pub use clean::{CleanParams, CleanReport};
pub use program::{ConcreteProgram, Primitive};
pub use stats::{DatasetStats, SequenceStats, StatsAccumulator};

use pmc_motion::{CanonicalTransform, CoordSpace, MotionError, Sequence};
use serde::{Deserialize, Serialize};

/// Errors of primitive extraction. Bad input and bad parameters are errors, never panics.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum Error {
    #[error("empty sequence (no frames)")]
    Empty,
    #[error("sequence of {frames} frames is shorter than the minimum primitive length {min_len}")]
    TooShort { frames: usize, min_len: usize },
    #[error("no segmentation of {frames} frames into primitives of {min_len}-{max_len} frames exists")]
    NoSegmentation { frames: usize, min_len: usize, max_len: usize },
    #[error("no joint is detected in any of the {frames} frames")]
    NoDetections { frames: usize },
    #[error("invalid parameters: {0}")]
    InvalidParams(String),
    #[error("invalid program: {0}")]
    InvalidProgram(String),
    #[error("JSON: {0}")]
    Json(String),
    #[error(transparent)]
    Motion(#[from] MotionError),
}

/// Parameters of [`extract`]. `Default` is the recommended setting (the crate README's results
/// say why); [`ExtractParams::validate`] is run by `extract`, so invalid values are reported as
/// [`Error::InvalidParams`] and never produce a program. A saved parameter set (a model's config)
/// is read back with [`ExtractParams::from_saved`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExtractParams {
    /// Cost per primitive, in squared canonical units (summed over joints, axes and frames).
    pub lambda: f64,
    /// Shortest primitive in frames (>= 3: a cubic needs 4 samples, the boundary frame included).
    pub min_len: usize,
    /// Longest primitive in frames.
    pub max_len: usize,
    /// Preference for boundaries at low-speed frames: an interior boundary at frame b costs
    /// `speed_weight * lambda * (min(speed(b) / median speed, 3) - 1)` extra (speed = mean joint
    /// speed of the smoothed cleaned input, central differences): negative at slower than median
    /// frames, so it moves boundaries without changing the typical count. Must be < 1 so every
    /// primitive still costs something. 0 switches it off.
    pub speed_weight: f64,
    /// Glitch repair before segmentation and fitting.
    pub clean: CleanParams,
    /// Standard deviation (frames) of the Gaussian smoothing of the positions the speed signal of
    /// `speed_weight` is computed from (per-frame normalisation jitter makes raw speeds noisy).
    pub speed_sigma: f64,
    /// Period-aware length prior (0 = off): when the sequence is periodic ([`estimate_period`],
    /// P frames), m primitives per period are chosen (the count per period of the DP without the
    /// prior, rounded, and kept so that P / m lies in [min_len, max_len]) and every segment of n
    /// frames costs `period_prior * lambda * ((n - P / m) / (P / m))^2` extra, so the segments of
    /// one sequence have similar lengths, commensurate with its repetitions.
    #[serde(default)]
    pub period_prior: f64,
    /// Phase of the prior: false = uniform (t / P, so the prior is one towards length P / m);
    /// true = anchored on the cycles of the motion ([`estimate_phase`]), so a slower or faster
    /// repetition gets proportionally longer or shorter segments: the prior then asks each
    /// segment to cover 1 / m of its cycle.
    #[serde(default)]
    pub period_prior_anchored: bool,
    /// Reweighting passes of the robust final fit (0 = plain least squares).
    pub robust_iters: usize,
    /// Distance (canonical units) below which a point's robust weight stops growing.
    pub robust_delta: f64,
}

impl Default for ExtractParams {
    fn default() -> ExtractParams {
        ExtractParams {
            lambda: 17000.0,
            min_len: 4,
            max_len: 30,
            speed_weight: 0.3,
            speed_sigma: 2.0,
            period_prior: 32.0,
            period_prior_anchored: true,
            clean: CleanParams::default(),
            robust_iters: 5,
            robust_delta: 1.0,
        }
    }
}

impl ExtractParams {
    /// The default setting: lambda 17000 and the anchored period prior at weight 32, which makes
    /// a periodic motion's repetitions get the same number of primitives more often.
    pub fn with_period_prior() -> ExtractParams {
        ExtractParams::default()
    }

    /// The default setting without the period prior, at lambda 20000: the setting of description
    /// models trained without the prior, such as the bundled one (`pmc primitives
    /// --no-period-prior`).
    pub fn without_period_prior() -> ExtractParams {
        ExtractParams { lambda: 20000.0, period_prior: 0.0, ..ExtractParams::default() }
    }

    /// What a saved parameter set (a model's config) that lacks a field is completed with: the
    /// defaults with every knob added after the first saved models switched off (today: the
    /// period prior). Completing with [`ExtractParams::default`] instead would silently run an
    /// older model on primitives it was not trained on whenever a default changes. A new knob
    /// must be added here in its off state.
    pub fn unsaved_baseline() -> ExtractParams {
        ExtractParams { period_prior: 0.0, ..ExtractParams::default() }
    }

    /// Reads a saved parameter set (the JSON object a model's config stores) back:
    ///
    /// 1. The keys of [`REMOVED_OPTIONS`], options earlier versions had, are accepted only at
    ///    the value that switched them off (which is what extraction does without them); any
    ///    other value is an [`Error::InvalidParams`] naming the key, since this version cannot
    ///    reproduce the primitives such a model was trained on.
    /// 2. Fields the set lacks are completed from [`ExtractParams::unsaved_baseline`] (saved
    ///    objects merged over the baseline's recursively, so a partial `clean` is completed too),
    ///    never from today's defaults.
    /// 3. The result is [`ExtractParams::validate`]d.
    ///
    /// Other unknown keys are ignored, as plain deserialisation does.
    pub fn from_saved(saved: &serde_json::Value) -> Result<ExtractParams, Error> {
        let obj = saved.as_object().ok_or_else(|| {
            Error::Json(format!("saved extraction parameters must be a JSON object, got {}", json_kind(saved)))
        })?;
        let mut saved = obj.clone();
        for (key, off) in REMOVED_OPTIONS {
            if let Some(v) = saved.remove(key) {
                if v.as_f64() != Some(off) {
                    return Err(Error::InvalidParams(format!(
                        "saved extraction parameters set `{key}` = {v}, an option pmc no longer has; retrain the model with this version"
                    )));
                }
            }
        }
        let mut base = serde_json::to_value(ExtractParams::unsaved_baseline()).map_err(|e| Error::Json(e.to_string()))?;
        fn merge(a: &mut serde_json::Value, b: &serde_json::Value) {
            match (a, b) {
                (serde_json::Value::Object(a), serde_json::Value::Object(b)) => {
                    for (k, v) in b {
                        match a.get_mut(k) {
                            Some(x) => merge(x, v),
                            None => {
                                a.insert(k.clone(), v.clone());
                            }
                        }
                    }
                }
                (a, b) => *a = b.clone(),
            }
        }
        merge(&mut base, &serde_json::Value::Object(saved));
        let p: ExtractParams =
            serde_json::from_value(base).map_err(|e| Error::Json(format!("saved extraction parameters: {e}")))?;
        p.validate()?;
        Ok(p)
    }

    pub fn with_lambda(mut self, lambda: f64) -> Self {
        self.lambda = lambda;
        self
    }
    pub fn with_lengths(mut self, min_len: usize, max_len: usize) -> Self {
        self.min_len = min_len;
        self.max_len = max_len;
        self
    }

    /// Checks every parameter; the message names the offending one.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |m: String| Err(Error::InvalidParams(m));
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return bad(format!("lambda must be finite and >= 0, got {}", self.lambda));
        }
        if self.min_len < 3 {
            return bad(format!("min_len must be >= 3 (a cubic needs 4 samples), got {}", self.min_len));
        }
        if self.max_len < self.min_len {
            return bad(format!("max_len ({}) must be >= min_len ({})", self.max_len, self.min_len));
        }
        if self.max_len > 100_000 {
            return bad(format!("max_len must be <= 100000, got {}", self.max_len));
        }
        if !(self.speed_weight.is_finite() && (0.0..1.0).contains(&self.speed_weight)) {
            return bad(format!("speed_weight must be in [0, 1), got {}", self.speed_weight));
        }
        if !(self.speed_sigma.is_finite() && (0.0..=50.0).contains(&self.speed_sigma)) {
            return bad(format!("speed_sigma must be in [0, 50], got {}", self.speed_sigma));
        }
        if !(self.period_prior.is_finite() && self.period_prior >= 0.0) {
            return bad(format!("period_prior must be finite and >= 0, got {}", self.period_prior));
        }
        if self.robust_iters > 100 {
            return bad(format!("robust_iters must be <= 100, got {}", self.robust_iters));
        }
        if !(self.robust_delta.is_finite() && self.robust_delta > 0.0) {
            return bad(format!("robust_delta must be finite and > 0, got {}", self.robust_delta));
        }
        let c = &self.clean;
        if c.enabled {
            if c.half_window == 0 || c.half_window > 50 {
                return bad(format!("clean.half_window must be in 1..=50, got {}", c.half_window));
            }
            if !(c.k.is_finite() && c.k > 0.0) || !(c.min_dev.is_finite() && c.min_dev >= 0.0) {
                return bad(format!("clean.k must be > 0 and clean.min_dev >= 0, got {} and {}", c.k, c.min_dev));
            }
            if !(c.frame_fraction > 0.0 && c.frame_fraction <= 1.0) {
                return bad(format!("clean.frame_fraction must be in (0, 1], got {}", c.frame_fraction));
            }
        }
        Ok(())
    }
}

/// Options earlier versions of [`ExtractParams`] had, with the value that switched each off:
/// saved parameter sets may hold them at that value ([`ExtractParams::from_saved`]).
pub const REMOVED_OPTIONS: [(&str, f64); 6] = [
    ("dp_smooth_sigma", 0.0),
    ("dp_minor_weight", 1.0),
    ("length_exponent", 0.0),
    ("period_prims", 0.0),
    ("minima_bonus", 0.0),
    ("period_prior_len", 0.0),
];

/// How a JSON value is named in an error message.
fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

/// An extraction with everything needed to measure and draw it.
#[derive(Clone, Debug)]
pub struct Extraction {
    pub program: ConcreteProgram,
    /// The map from the input's coordinates to canonical ones (invert it to draw over the source).
    pub transform: CanonicalTransform,
    /// The input in canonical coordinates, missing points still NaN.
    pub raw: Sequence,
    /// The input the program was fitted to: canonical, interpolated, glitch-repaired.
    pub cleaned: Sequence,
    pub clean_report: CleanReport,
    /// The DP objective of the chosen segmentation.
    pub dp_cost: f64,
}

/// Extracts the concrete program of any sequence (it is mapped to canonical coordinates first).
pub fn extract(seq: &Sequence, params: &ExtractParams) -> Result<ConcreteProgram, Error> {
    extract_detailed(seq, params).map(|e| e.program)
}

/// The major body joints of a layout: shoulders, elbows, wrists, hips, knees and ankles (those of
/// them the layout has). Empty if it has none of them.
pub fn major_joints(layout: pmc_motion::Layout) -> Vec<usize> {
    const MAJOR: [&str; 12] = [
        "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
        "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    ];
    MAJOR.iter().filter_map(|n| layout.joint_index(n)).collect()
}

fn major_or_all(layout: pmc_motion::Layout, j: usize) -> Vec<usize> {
    let m = major_joints(layout);
    if m.is_empty() { (0..j).collect() } else { m }
}

/// Hysteresis of the cycle anchors of [`estimate_phase`], in standard deviations of the signal.
const ANCHOR_HYSTERESIS: f64 = 0.3;

/// The dominant period (frames) of a sequence's motion from the normalised autocorrelation of
/// the mean-centred positions of `joints`: the first local maximum over lags 8..=min(T/2, 300)
/// whose correlation is at least half the highest local maximum's and above 0.3. `None` when
/// the motion is not periodic enough (or too short).
pub fn estimate_period(xy: &[[f64; 2]], j: usize, joints: &[usize]) -> Option<f64> {
    let t_n = xy.len() / j;
    let d = 2 * joints.len();
    let max_lag = (t_n / 2).min(300);
    if d == 0 || max_lag < 10 {
        return None;
    }
    let mut y: Vec<f64> = xy.chunks_exact(j).flat_map(|f| joints.iter().flat_map(move |&k| [f[k][0], f[k][1]])).collect();
    for c in 0..d {
        let m = (0..t_n).map(|t| y[t * d + c]).sum::<f64>() / t_n as f64;
        for t in 0..t_n {
            y[t * d + c] -= m;
        }
    }
    let e: Vec<f64> = y.chunks_exact(d).map(|f| f.iter().map(|v| v * v).sum()).collect();
    let mut pre = vec![0.0; t_n + 1];
    for t in 0..t_n {
        pre[t + 1] = pre[t] + e[t];
    }
    let r: Vec<f64> = (0..=max_lag + 1)
        .map(|l| {
            let n = t_n - l;
            let s: f64 = (0..n).map(|t| y[t * d..(t + 1) * d].iter().zip(&y[(t + l) * d..(t + l + 1) * d]).map(|(a, b)| a * b).sum::<f64>()).sum();
            let den = ((pre[n] - pre[0]) * (pre[t_n] - pre[l])).sqrt();
            if den > 1e-12 { s / den } else { 0.0 }
        })
        .collect();
    let peaks: Vec<usize> = (8..=max_lag).filter(|&l| r[l] > r[l - 1] && r[l] >= r[l + 1]).collect();
    let top = peaks.iter().map(|&l| r[l]).fold(f64::NEG_INFINITY, f64::max);
    peaks.into_iter().find(|&l| r[l] >= 0.5 * top && r[l] > 0.3).map(|l| l as f64)
}

/// The length prior's target P / m for period `period` and about `m` primitives per period: m is
/// rounded to an integer >= 1 and then kept so that P / m lies in [min_len, max_len] where
/// possible.
pub fn prior_target_length(period: f64, m: f64, min_len: usize, max_len: usize) -> f64 {
    let mut m = if m.is_finite() { m.round().max(1.0) } else { 1.0 };
    let (lo, hi) = ((period / max_len as f64).ceil().max(1.0), (period / min_len as f64).floor().max(1.0));
    if m < lo {
        m = lo;
    }
    if m > hi {
        m = hi;
    }
    period / m
}

/// Cycle lengths (frames) [`estimate_phase`] tries, besides a hint and its halves, thirds and
/// quarters.
pub const PHASE_CANDIDATES: [f64; 11] = [12.0, 16.0, 20.0, 25.0, 32.0, 40.0, 50.0, 64.0, 80.0, 100.0, 128.0];
/// Most irregularity (median |gap - median gap| / median gap) of the anchors of a hinted cycle
/// length, and of one found by search.
pub const PHASE_HINT_MAX_IRREGULARITY: f64 = 0.2;
pub const PHASE_MAX_IRREGULARITY: f64 = 0.06;
/// Least fraction of the sequence the accepted anchors must span.
pub const PHASE_MIN_COVERAGE: f64 = 0.5;

/// The cycles of a periodic motion found by [`estimate_phase`].
#[derive(Clone, Debug, PartialEq)]
pub struct CyclePhase {
    /// Phase in cycles, len T + 1: +1 from one anchor to the next (round(gap / cycle) where
    /// anchors are more than 1.5 cycles apart), linear in between, extended at 1 / cycle before
    /// the first and after the last anchor.
    pub phase: Vec<f64>,
    /// The median anchor gap (frames).
    pub cycle: f64,
    pub anchors: Vec<f64>,
    /// Median |gap - cycle| / cycle.
    pub irregularity: f64,
}

/// The phase of a periodic motion, anchored on its cycles. For a cycle length c,
/// [`cycle_anchors`] gives anchors; c is consistent if it has >= 3 anchors spanning at least
/// [`PHASE_MIN_COVERAGE`] of the sequence with a median gap in [0.6 c, 1.6 c]. The `hint` (e.g.
/// [`estimate_period`]) is used if consistent with irregularity <= [`PHASE_HINT_MAX_IRREGULARITY`];
/// otherwise the most regular consistent one of [`PHASE_CANDIDATES`] (ties: the shorter) if its
/// irregularity is <= [`PHASE_MAX_IRREGULARITY`]; otherwise `None`. Deterministic.
pub fn estimate_phase(xy: &[[f64; 2]], j: usize, joints: &[usize], hint: Option<f64>) -> Option<CyclePhase> {
    let t_n = xy.len() / j.max(1);
    // (irregularity, median gap, anchors) of candidate c, if its anchors are consistent with it.
    let score = |c: f64| -> Option<(f64, f64, Vec<f64>)> {
        if !(c >= PHASE_CANDIDATES[0] && c <= t_n as f64 / 3.0) {
            return None;
        }
        let an = cycle_anchors(xy, j, joints, c);
        if an.len() < 3 || an[an.len() - 1] - an[0] < PHASE_MIN_COVERAGE * t_n as f64 {
            return None;
        }
        let mut gaps: Vec<f64> = an.windows(2).map(|w| w[1] - w[0]).collect();
        gaps.sort_by(|a, b| a.total_cmp(b));
        let med = gaps[gaps.len() / 2];
        if !(0.6 * c..=1.6 * c).contains(&med) {
            return None;
        }
        let mut dev: Vec<f64> = gaps.iter().map(|g| (g - med).abs()).collect();
        dev.sort_by(|a, b| a.total_cmp(b));
        Some((dev[dev.len() / 2] / med, med, an))
    };
    // The hint's anchors when they are consistent with it, else the most regular candidate.
    let chosen = match hint.and_then(score).filter(|b| b.0 <= PHASE_HINT_MAX_IRREGULARITY) {
        Some(b) => Some(b),
        None => {
            let mut best: Option<(f64, f64, Vec<f64>)> = None;
            for b in PHASE_CANDIDATES.iter().filter_map(|&c| score(c)) {
                if best.as_ref().is_none_or(|x| b.0 < x.0) {
                    best = Some(b);
                }
            }
            best.filter(|b| b.0 <= PHASE_MAX_IRREGULARITY)
        }
    };
    let (irregularity, cycle, anchors) = chosen?;
    let mut knots: Vec<(f64, f64)> = vec![(anchors[0], 0.0)];
    for w in anchors.windows(2) {
        let gap = w[1] - w[0];
        let cycles = if gap > 1.5 * cycle { (gap / cycle).round() } else { 1.0 };
        let last = knots[knots.len() - 1].1;
        knots.push((w[1], last + cycles));
    }
    let (first, last) = (knots[0], knots[knots.len() - 1]);
    let phase = (0..=t_n)
        .map(|t| {
            let t = t as f64;
            if t <= first.0 {
                return first.1 - (first.0 - t) / cycle;
            }
            if t >= last.0 {
                return last.1 + (t - last.0) / cycle;
            }
            let i = knots.partition_point(|k| k.0 <= t);
            let (a, b) = (knots[i - 1], knots[i]);
            a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
        })
        .collect();
    Some(CyclePhase { phase, cycle, anchors, irregularity })
}

/// The cycle anchors (fractional frames, increasing) of [`estimate_phase`]: the upward zero
/// crossings, with hysteresis, of the detrended, smoothed first principal component of `joints`.
pub fn cycle_anchors(xy: &[[f64; 2]], j: usize, joints: &[usize], period: f64) -> Vec<f64> {
    let t_n = xy.len() / j;
    let linear = Vec::<f64>::new;
    let d = 2 * joints.len();
    if d == 0 || t_n < 4 || !(period >= 2.0) {
        return linear();
    }
    let y: Vec<f64> = xy.chunks_exact(j).flat_map(|f| joints.iter().flat_map(move |&k| [f[k][0], f[k][1]])).collect();
    // Detrend: minus the centred moving average over one period (prefix sums; shrinks at the ends).
    let half = (period / 2.0).round().max(1.0) as usize;
    let mut pre = vec![0.0; (t_n + 1) * d];
    for t in 0..t_n {
        for c in 0..d {
            pre[(t + 1) * d + c] = pre[t * d + c] + y[t * d + c];
        }
    }
    let mut z = vec![0.0; t_n * d];
    for t in 0..t_n {
        let (lo, hi) = (t.saturating_sub(half), (t + half + 1).min(t_n));
        let n = (hi - lo) as f64;
        for c in 0..d {
            z[t * d + c] = y[t * d + c] - (pre[hi * d + c] - pre[lo * d + c]) / n;
        }
    }
    // First principal component by power iteration on the covariance (deterministic start).
    let mut cov = vec![0.0; d * d];
    for f in z.chunks_exact(d) {
        for a in 0..d {
            for b in a..d {
                cov[a * d + b] += f[a] * f[b];
            }
        }
    }
    for a in 0..d {
        for b in 0..a {
            cov[a * d + b] = cov[b * d + a];
        }
    }
    let mut v = vec![1.0 / (d as f64).sqrt(); d];
    for _ in 0..50 {
        let w: Vec<f64> = (0..d).map(|a| (0..d).map(|b| cov[a * d + b] * v[b]).sum()).collect();
        let n = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n <= 1e-12 {
            return linear();
        }
        v = w.into_iter().map(|x| x / n).collect();
    }
    let sig: Vec<f64> = z.chunks_exact(d).map(|f| f.iter().zip(&v).map(|(a, b)| a * b).sum()).collect();
    // Gaussian smoothing, sigma = period / 8 (renormalised at the ends).
    let sigma = (period / 8.0).max(0.5);
    let r = (3.0 * sigma).ceil() as usize;
    let kern: Vec<f64> = (0..=r).map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp()).collect();
    let sm: Vec<f64> = (0..t_n)
        .map(|t| {
            let (lo, hi) = (t.saturating_sub(r), (t + r + 1).min(t_n));
            let (mut s, mut w) = (0.0, 0.0);
            for u in lo..hi {
                let k = kern[u.abs_diff(t)];
                s += k * sig[u];
                w += k;
            }
            s / w
        })
        .collect();
    // Anchors: upward zero crossings (linearly interpolated) with hysteresis: a crossing counts
    // once the signal has been below -h before it and rises above +h after it (h = 0.3 standard
    // deviations), so wiggles that do not swing through the whole cycle are no cycles.
    let sd = (sm.iter().map(|x| x * x).sum::<f64>() / t_n as f64).sqrt();
    if sd <= 1e-9 {
        return linear();
    }
    let h = ANCHOR_HYSTERESIS * sd;
    let mut anchors: Vec<f64> = Vec::new();
    let (mut armed, mut crossing) = (false, None);
    for t in 0..t_n {
        if sm[t] < -h {
            armed = true;
            crossing = None;
        } else if armed && t > 0 && sm[t - 1] < 0.0 && sm[t] >= 0.0 {
            crossing = Some((t - 1) as f64 + -sm[t - 1] / (sm[t] - sm[t - 1]));
        }
        if armed && sm[t] > h {
            if let Some(c) = crossing.take() {
                anchors.push(c);
            }
            armed = false;
        }
    }
    anchors
}

/// Mean joint speed per frame (central differences, one-sided at the ends).
fn joint_speed(xy: &[[f64; 2]], j: usize) -> Vec<f64> {
    let t_n = xy.len() / j;
    (0..t_n)
        .map(|t| {
            let (a, b) = (t.saturating_sub(1), (t + 1).min(t_n - 1));
            if a == b {
                return 0.0;
            }
            let s: f64 = (0..j)
                .map(|jj| {
                    let (p, q) = (xy[a * j + jj], xy[b * j + jj]);
                    ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt()
                })
                .sum();
            s / (j as f64 * (b - a) as f64)
        })
        .collect()
}

/// [`extract`], returning the canonical raw and cleaned inputs and the transform as well.
pub fn extract_detailed(seq: &Sequence, params: &ExtractParams) -> Result<Extraction, Error> {
    extract_impl(seq, params, None)
}

/// [`extract_detailed`] with the period prior's phase taken from known cycles [s, e) (e.g.
/// labelled repetitions: +1 per cycle, linear within one, held in gaps) instead of estimated;
/// only matters when `period_prior > 0`. It exists to measure how much a perfect phase would
/// help; it needs labels, so it cannot replace the estimate.
pub fn extract_detailed_with_cycles(seq: &Sequence, params: &ExtractParams, cycles: &[(usize, usize)]) -> Result<Extraction, Error> {
    extract_impl(seq, params, Some(cycles))
}

/// Phase (+1 per cycle, linear within one) from cycles [s, e); held constant in gaps, extended
/// at the mean cycle rate before the first and after the last.
fn phase_from_cycles(cycles: &[(usize, usize)], t_n: usize) -> Vec<f64> {
    let mut knots: Vec<(f64, f64)> = Vec::new();
    for (k, &(s, e)) in cycles.iter().enumerate() {
        for (f, ph) in [(s as f64, k as f64), (e as f64, k as f64 + 1.0)] {
            if knots.last().is_none_or(|&(lf, _)| f > lf) {
                knots.push((f, ph));
            }
        }
    }
    let rate = if knots.len() >= 2 {
        let (a, b) = (knots[0], knots[knots.len() - 1]);
        (b.1 - a.1) / (b.0 - a.0)
    } else {
        0.0
    };
    (0..=t_n)
        .map(|t| {
            let t = t as f64;
            if knots.is_empty() {
                return 0.0;
            }
            if t <= knots[0].0 {
                return knots[0].1 - (knots[0].0 - t) * rate;
            }
            let last = knots[knots.len() - 1];
            if t >= last.0 {
                return last.1 + (t - last.0) * rate;
            }
            let i = knots.partition_point(|k| k.0 <= t);
            let (a, b) = (knots[i - 1], knots[i]);
            a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
        })
        .collect()
}

fn extract_impl(seq: &Sequence, params: &ExtractParams, oracle_cycles: Option<&[(usize, usize)]>) -> Result<Extraction, Error> {
    params.validate()?;
    let t_n = seq.num_frames();
    if t_n == 0 {
        return Err(Error::Empty);
    }
    if t_n < params.min_len {
        return Err(Error::TooShort { frames: t_n, min_len: params.min_len });
    }
    let j = seq.num_joints();
    if j == 0 {
        return Err(Error::Motion(MotionError::Shape("layout has no joints".into())));
    }
    if seq.missing_count() == seq.positions().len() {
        return Err(Error::NoDetections { frames: t_n });
    }
    let (raw, transform) = pmc_motion::to_canonical(seq)?;
    let mut cleaned = pmc_motion::interpolate_missing(&raw)?;
    let mut xy = cleaned.positions().to_vec();
    let clean_report = clean::repair(&mut xy, j, &params.clean);
    let conf = cleaned.confidences().to_vec();
    cleaned = Sequence::new(seq.layout(), xy, conf, CoordSpace::Canonical)?
        .with_fps(seq.fps)
        .with_source(seq.source.clone());
    let xy = cleaned.positions();

    // DP input: every joint's coordinates, frame-major.
    let flat: Vec<f64> = xy.iter().flat_map(|p| [p[0], p[1]]).collect();
    // Boundary cost per unit of lambda.
    let unit_bc: Option<Vec<f64>> = (params.speed_weight > 0.0).then(|| {
        let sm = (params.speed_sigma > 0.0).then(|| pmc_motion::preprocess::smooth(&cleaned, params.speed_sigma));
        let sp = joint_speed(sm.as_ref().map_or(xy, |s| s.positions()), j);
        let mut sorted = sp.clone();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let med = sorted[sorted.len() / 2];
        // Centred on the median speed: a boundary at a resting frame earns up to `scale`, one at
        // median speed costs nothing, faster ones cost up to 2 x `scale`.
        let mut bc: Vec<f64> =
            sp.iter().map(|s| if med > 1e-12 { params.speed_weight * ((s / med).min(3.0) - 1.0) } else { 0.0 }).collect();
        bc.push(0.0);
        bc
    });
    let run_dp = |lambda: f64, phase: Option<&[f64]>| {
        let bc: Option<Vec<f64>> = unit_bc.as_ref().map(|u| u.iter().map(|v| v * lambda).collect());
        let opt = segment::DpOptions {
            lambda,
            min_len: params.min_len,
            max_len: params.max_len,
            boundary_cost: bc.as_deref(),
            phase,
            phase_weight: params.period_prior * lambda,
        };
        segment::segment(&flat, 2 * j, &opt).ok_or(Error::NoSegmentation {
            frames: t_n,
            min_len: params.min_len,
            max_len: params.max_len,
        })
    };
    let period = (params.period_prior > 0.0).then(|| estimate_period(xy, j, &major_or_all(seq.layout(), j))).flatten();
    // The motion's phase in repetitions (+1 per period), if the prior is on and there is one.
    let cycle_phase: Option<Vec<f64>> = if params.period_prior <= 0.0 {
        None
    } else if let Some(c) = oracle_cycles.filter(|c| !c.is_empty()) {
        Some(phase_from_cycles(c, t_n))
    } else if params.period_prior_anchored {
        estimate_phase(xy, j, &major_or_all(seq.layout(), j), period)
            .filter(|c| c.cycle >= 2.0 * params.min_len as f64)
            .map(|c| c.phase)
            .or_else(|| period.map(|p| (0..=t_n).map(|t| t as f64 / p).collect()))
    } else {
        period.map(|p| (0..=t_n).map(|t| t as f64 / p).collect())
    };
    let mut seg = run_dp(params.lambda, None)?;
    if let Some(cp) = cycle_phase {
        // m primitives per cycle, from the plain DP's count; the phase is rescaled to units of
        // 1 / m cycle, the length the prior asks of each segment.
        let cycles = (cp[t_n] - cp[0]).max(1e-9);
        let mean_period = t_n as f64 / cycles;
        let m = (seg.bounds.len() - 1) as f64 / cycles;
        let m = mean_period / prior_target_length(mean_period, m, params.min_len, params.max_len);
        let phase: Vec<f64> = cp.iter().map(|v| v * m).collect();
        seg = run_dp(params.lambda, Some(&phase))?;
    }
    let curves = segment::fit_c0_robust(xy, j, &seg.bounds, params.robust_iters, params.robust_delta);
    let primitives: Vec<Primitive> = seg
        .bounds
        .windows(2)
        .zip(curves)
        .map(|(w, curves)| Primitive { start_frame: w[0], end_frame: w[1], curves })
        .collect();
    let program = ConcreteProgram {
        name: seq.source.name.clone(),
        layout: seq.layout(),
        fps: seq.fps,
        num_frames: t_n,
        primitives,
        reconstruction_error: f64::NAN,
    };
    if let Some(k) = program.primitives.iter().position(|p| p.curves.iter().any(|c| !c.is_finite())) {
        return Err(Error::InvalidProgram(format!("fit produced non-finite control points in primitive {k}")));
    }
    let mut ex = Extraction { program, transform, raw, cleaned, clean_report, dp_cost: seg.cost };
    let (r, _) = stats::error_samples(&ex);
    ex.program.reconstruction_error =
        if r.is_empty() { f64::NAN } else { r.iter().map(|&x| x as f64).sum::<f64>() / r.len() as f64 };
    Ok(ex)
}
