//! A whole-span pose classifier: softmax (multinomial logistic) regression over a span of a
//! prepared sequence resampled to a fixed number of frames. A second opinion beside the CTC
//! describer on *which* concept a span is (it never counts): `examples/penn_combined.rs` measures
//! it alone and combined with the describer on Penn Action.
//!
//! * Features ([`span_features`], [`SpanFeatures`]): the span of a
//!   [`crate::features::prepare`]d sequence (common-13, canonical 512 frame, per-frame
//!   normalised, gap-free) resampled to [`R`] frames by linear interpolation in time, coordinates
//!   divided by 512 (R x 13 x 2), and phase-free summaries of the span's own frames: per joint
//!   and axis the mean, standard deviation, minimum, maximum and mean absolute step, and the
//!   correlation of every pair of the 26 coordinate series ([`DEFAULT_FEATURES`]). Measured on
//!   Penn Action's 1258 clips (`examples/penn_combined.rs`: 5-fold CV by clip, stratified, 15
//!   actions, trained on each clip and its mirror, lambda 1e-3), the classifier alone names
//!   0.977 / 0.975 / 0.971 of the clips (seeds 0 / 1 / 2) with these, 0.921 / 0.915 / 0.920 with
//!   the resampled positions alone; the correlations bring most of the gain (positions +
//!   correlations 0.965, seed 0). The frame-to-frame differences of the resampled frames
//!   (`steps`) are left out: a linear function of the positions, they add nothing a linear
//!   classifier could not already express, and with the positions they measured worse (0.897 /
//!   0.890, seeds 0 / 1).
//! * Classifier ([`SpanClassifier`]): every dimension standardised with the training samples'
//!   mean and standard deviation, then logits `W z + b`; fitted by minimising the mean
//!   cross-entropy + (lambda / 2) |W|^2 (the bias is not penalised) with L-BFGS (memory
//!   [`MEMORY`]) and a backtracking (Armijo) line search from zero weights, for at most
//!   [`MAX_ITER`] iterations, stopping early once the largest gradient component is under
//!   [`GRAD_TOL`] or the loss changes by under 1e-12 relatively. No randomness: the fit is a
//!   deterministic function of the samples and their order.

use crate::features::J;
use crate::DescribeError;
use pmc_motion::Sequence;
use serde::{Deserialize, Serialize};

/// Frames a span is resampled to.
pub const R: usize = 32;
/// L-BFGS memory.
pub const MEMORY: usize = 10;
/// L-BFGS iteration cap.
pub const MAX_ITER: usize = 500;
/// Stop once the largest gradient component is below this.
pub const GRAD_TOL: f64 = 1e-6;
/// The default L2 weight (on the mean cross-entropy's scale).
pub const DEFAULT_LAMBDA: f64 = 1e-3;

/// Which groups of values of a span the classifier reads, in this order (all / 512 where they are
/// coordinates):
/// * `positions`: the R resampled frames (R x 13 x 2, frame-major);
/// * `steps`: the R - 1 differences between consecutive resampled frames ((R - 1) x 13 x 2);
/// * `stats`: per joint and axis, the mean, standard deviation, minimum and maximum over the
///   span's own frames (13 x 2 x 4): where each joint is and how far it travels, whatever the
///   phase or the number of repetitions in the span;
/// * `speed`: per joint and axis, the mean absolute frame-to-frame step over the span's frames
///   (13 x 2);
/// * `correlations`: the Pearson correlation over the span's frames of every pair of the 26
///   coordinate series (joint-major, x before y; 26 x 25 / 2 = 325 values, 0 where a series is
///   constant): which joints move together, and in which direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SpanFeatures {
    pub positions: bool,
    pub steps: bool,
    pub stats: bool,
    pub speed: bool,
    pub correlations: bool,
}

/// Values per group.
const POS_DIM: usize = R * J * 2;
const STEP_DIM: usize = (R - 1) * J * 2;
const STAT_DIM: usize = J * 2 * 4;
const SPEED_DIM: usize = J * 2;
const CORR_DIM: usize = J * 2 * (J * 2 - 1) / 2;

impl SpanFeatures {
    const NAMES: [&'static str; 5] = ["pos", "steps", "stats", "speed", "corr"];

    fn flags(self) -> [bool; 5] {
        [self.positions, self.steps, self.stats, self.speed, self.correlations]
    }

    /// Number of values.
    pub fn dim(self) -> usize {
        self.flags().iter().zip([POS_DIM, STEP_DIM, STAT_DIM, SPEED_DIM, CORR_DIM]).map(|(&f, d)| if f { d } else { 0 }).sum()
    }

    /// The groups' short names joined by `+` (`pos+stats+speed+corr`), as [`parse`](Self::parse) reads them.
    pub fn name(self) -> String {
        let v: Vec<&str> = self.flags().iter().zip(Self::NAMES).filter(|(&f, _)| f).map(|(_, n)| n).collect();
        v.join("+")
    }

    /// Groups from short names joined by `+` (`pos`, `steps`, `stats`, `speed`, `corr`; at least one).
    pub fn parse(s: &str) -> Result<SpanFeatures, DescribeError> {
        let mut f = [false; 5];
        for part in s.split('+') {
            let k = Self::NAMES
                .iter()
                .position(|n| *n == part)
                .ok_or_else(|| DescribeError::Input(format!("unknown span feature group '{part}' (pos, steps, stats, speed, corr)")))?;
            f[k] = true;
        }
        let out = SpanFeatures { positions: f[0], steps: f[1], stats: f[2], speed: f[3], correlations: f[4] };
        if out.dim() == 0 {
            return Err(DescribeError::Input("no span feature group".into()));
        }
        Ok(out)
    }
}

/// The features [`span_features`] computes: positions, stats, speed and correlations (no
/// steps); chosen on Penn Action with `examples/penn_combined.rs` (module docs).
pub const DEFAULT_FEATURES: SpanFeatures = SpanFeatures { positions: true, steps: false, stats: true, speed: true, correlations: true };

/// The features of frames [start, end) of a prepared sequence, [`DEFAULT_FEATURES`].
pub fn span_features(prep: &Sequence, start: usize, end: usize) -> Result<Vec<f32>, DescribeError> {
    span_features_with(prep, start, end, DEFAULT_FEATURES)
}

/// [`span_features`] of frames [start, end) with each frame's x extent multiplied by its
/// width/height ratio as re-estimated from limb-length constancy over the span
/// ([`pmc_motion::preprocess::aspect_ratios`]): the proportions per-frame normalisation took away.
pub fn restored_span_features(prep: &Sequence, start: usize, end: usize) -> Result<Vec<f32>, DescribeError> {
    restored_span_features_with(prep, start, end, DEFAULT_FEATURES)
}

/// [`span_features_with`] of frames [start, end) with each frame's width restored as
/// [`restored_span_features`] does.
pub fn restored_span_features_with(prep: &Sequence, start: usize, end: usize, kind: SpanFeatures) -> Result<Vec<f32>, DescribeError> {
    if start >= end || end > prep.num_frames() {
        return Err(DescribeError::Input(format!("span [{start}, {end}) is empty or outside 0..{}", prep.num_frames())));
    }
    let span = prep.slice(start, end);
    let r = pmc_motion::preprocess::aspect_ratios(&span)
        .ok_or_else(|| DescribeError::Input(format!("restored span features need the common-13 layout, not {:?}", prep.layout())))?;
    span_features_with(&pmc_motion::preprocess::rescale_width(&span, &r), 0, end - start, kind)
}

/// The features of frames [start, end) of a prepared sequence (see [`SpanFeatures`]). Errors:
/// not 13 joints, an empty or out-of-range span, a missing or non-finite position, no group.
pub fn span_features_with(prep: &Sequence, start: usize, end: usize, kind: SpanFeatures) -> Result<Vec<f32>, DescribeError> {
    if prep.num_joints() != J {
        return Err(DescribeError::Input(format!("span features need {J} joints, the sequence has {}", prep.num_joints())));
    }
    if start >= end || end > prep.num_frames() {
        return Err(DescribeError::Input(format!("span [{start}, {end}) is empty or outside 0..{}", prep.num_frames())));
    }
    if kind.dim() == 0 {
        return Err(DescribeError::Input("no span feature group".into()));
    }
    let n = end - start;
    // The span's coordinate series / 512, one per joint and axis (joint-major, x before y).
    let mut series: Vec<Vec<f64>> = (0..J * 2).map(|_| Vec::with_capacity(n)).collect();
    for t in start..end {
        for j in 0..J {
            let p = prep.get(t, j);
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(DescribeError::Input(format!("missing or non-finite position of joint {j} at frame {t}")));
            }
            series[2 * j].push(p[0] / 512.0);
            series[2 * j + 1].push(p[1] / 512.0);
        }
    }
    // Resampled to R frames (frame-major R x 26).
    let mut pos = vec![0.0f64; R * J * 2];
    for i in 0..R {
        let s = if n > 1 { i as f64 * (n - 1) as f64 / (R - 1) as f64 } else { 0.0 };
        let lo = (s.floor() as usize).min(n - 1);
        let (hi, f) = ((lo + 1).min(n - 1), s - lo as f64);
        for (q, v) in series.iter().enumerate() {
            pos[i * J * 2 + q] = v[lo] + f * (v[hi] - v[lo]);
        }
    }
    let mut out: Vec<f32> = Vec::with_capacity(kind.dim());
    if kind.positions {
        out.extend(pos.iter().map(|&v| v as f32));
    }
    if kind.steps {
        out.extend((J * 2..R * J * 2).map(|k| (pos[k] - pos[k - J * 2]) as f32));
    }
    let nf = n as f64;
    let means: Vec<f64> = series.iter().map(|v| v.iter().sum::<f64>() / nf).collect();
    if kind.stats {
        for (v, &m) in series.iter().zip(&means) {
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / nf).sqrt();
            let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            out.extend([m as f32, sd as f32, lo as f32, hi as f32]);
        }
    }
    if kind.speed {
        for v in &series {
            out.push((v.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / (n - 1).max(1) as f64) as f32);
        }
    }
    if kind.correlations {
        let centred: Vec<Vec<f64>> = series.iter().zip(&means).map(|(v, &m)| v.iter().map(|x| x - m).collect()).collect();
        let norm: Vec<f64> = centred.iter().map(|v| v.iter().map(|x| x * x).sum::<f64>().sqrt()).collect();
        for a in 0..J * 2 {
            for b in a + 1..J * 2 {
                // Below 1e-9 (in units of 512 px) a series is constant.
                let c = if norm[a] > 1e-9 && norm[b] > 1e-9 { dot(&centred[a], &centred[b]) / (norm[a] * norm[b]) } else { 0.0 };
                out.push(c as f32);
            }
        }
    }
    Ok(out)
}

/// A fitted softmax-regression classifier over span features.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpanClassifier {
    /// Class names; class k is concepts[k].
    pub concepts: Vec<String>,
    /// Per-dimension standardisation (D values each; std > 0).
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    /// Weights on the standardised features, C x D row-major.
    pub w: Vec<f32>,
    /// Biases, C.
    pub b: Vec<f32>,
    /// Whether it reads spans with each frame's width restored by its re-estimated aspect ratio
    /// ([`restored_span_features`]) instead of as prepared ([`span_features`]).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub aspect_restored: bool,
}

/// How a fit went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitReport {
    /// L-BFGS iterations used.
    pub iterations: usize,
    /// The final objective (mean cross-entropy + L2).
    pub loss: f64,
    /// Whether it stopped on a tolerance before the iteration cap.
    pub converged: bool,
}

impl SpanClassifier {
    /// Fits on (features, class) samples with L2 weight `lambda` ([`fit_with`](Self::fit_with)
    /// with [`MAX_ITER`]).
    pub fn fit(samples: &[(Vec<f32>, usize)], concepts: Vec<String>, lambda: f64) -> Result<SpanClassifier, DescribeError> {
        Ok(Self::fit_with(samples, concepts, lambda, MAX_ITER)?.0)
    }

    /// Fits with at most `max_iter` L-BFGS iterations. Errors: no samples or concepts, samples of
    /// different or zero length, a class out of range, a non-finite value, lambda negative or
    /// non-finite.
    pub fn fit_with(
        samples: &[(Vec<f32>, usize)],
        concepts: Vec<String>,
        lambda: f64,
        max_iter: usize,
    ) -> Result<(SpanClassifier, FitReport), DescribeError> {
        let bad = |m: String| Err(DescribeError::Input(m));
        if samples.is_empty() {
            return bad("no training samples".into());
        }
        if concepts.is_empty() {
            return bad("no concepts".into());
        }
        if !(lambda >= 0.0 && lambda.is_finite()) {
            return bad(format!("lambda {lambda} must be finite and >= 0"));
        }
        let d = samples[0].0.len();
        if d == 0 {
            return bad("samples have no features".into());
        }
        let c = concepts.len();
        for (i, (x, y)) in samples.iter().enumerate() {
            if x.len() != d {
                return bad(format!("sample {i} has {} features, sample 0 has {d}", x.len()));
            }
            if *y >= c {
                return bad(format!("sample {i} has class {y}, only {c} concepts"));
            }
            if x.iter().any(|v| !v.is_finite()) {
                return bad(format!("sample {i} has a non-finite feature"));
            }
        }
        let (mean, std) = standardisation(samples.iter().map(|(x, _)| x.as_slice()), d);
        let z: Vec<f64> =
            samples.iter().flat_map(|(x, _)| x.iter().zip(&mean).zip(&std).map(|((&v, m), s)| (v as f64 - m) / s)).collect();
        let y: Vec<usize> = samples.iter().map(|s| s.1).collect();
        let prob = Problem { z: &z, y: &y, d, c, lambda };
        let (theta, report) = lbfgs(&prob, max_iter);
        let row = d + 1;
        let cls = SpanClassifier {
            concepts,
            mean: mean.iter().map(|&v| v as f32).collect(),
            std: std.iter().map(|&v| v as f32).collect(),
            w: (0..c).flat_map(|k| theta[k * row..k * row + d].iter().map(|&v| v as f32)).collect(),
            b: (0..c).map(|k| theta[k * row + d] as f32).collect(),
            aspect_restored: false,
        };
        cls.validate()?;
        Ok((cls, report))
    }

    /// Feature dimension D.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The features this classifier reads for frames [start, end) of a prepared sequence.
    pub fn features(&self, prep: &Sequence, start: usize, end: usize) -> Result<Vec<f32>, DescribeError> {
        if self.aspect_restored {
            restored_span_features(prep, start, end)
        } else {
            span_features(prep, start, end)
        }
    }

    /// Class probabilities of frames [start, end) of a prepared sequence.
    pub fn read(&self, prep: &Sequence, start: usize, end: usize) -> Result<Vec<f64>, DescribeError> {
        self.probs(&self.features(prep, start, end)?)
    }

    /// Class probabilities (softmax of the logits) of one feature vector. Errors: wrong length,
    /// a non-finite value.
    pub fn probs(&self, feats: &[f32]) -> Result<Vec<f64>, DescribeError> {
        let d = self.dim();
        let z = standardise(feats, &self.mean, &self.std, "the classifier")?;
        let logits: Vec<f64> = (0..self.concepts.len())
            .map(|k| self.b[k] as f64 + self.w[k * d..(k + 1) * d].iter().zip(&z).map(|(&w, v)| w as f64 * v).sum::<f64>())
            .collect();
        Ok(softmax(&logits))
    }

    /// The most probable concept and its probability.
    pub fn predict(&self, feats: &[f32]) -> Result<(String, f64), DescribeError> {
        let p = self.probs(feats)?;
        let k = argmax(&p);
        Ok((self.concepts[k].clone(), p[k]))
    }

    /// Checks shapes and values (a deserialised classifier may be anything).
    pub fn validate(&self) -> Result<(), DescribeError> {
        let (c, d) = (self.concepts.len(), self.mean.len());
        let bad = |m: String| Err(DescribeError::Model(format!("span classifier: {m}")));
        if c == 0 || d == 0 {
            return bad(format!("{c} concepts, {d} features"));
        }
        if self.std.len() != d || self.w.len() != c * d || self.b.len() != c {
            return bad(format!(
                "shapes: mean {d}, std {}, w {} (expected {}), b {} (expected {c})",
                self.std.len(),
                self.w.len(),
                c * d,
                self.b.len()
            ));
        }
        if self.mean.iter().chain(&self.std).chain(&self.w).chain(&self.b).any(|v| !v.is_finite()) {
            return bad("non-finite values".into());
        }
        if self.std.iter().any(|&s| s <= 0.0) {
            return bad("non-positive standard deviation".into());
        }
        Ok(())
    }
}

/// The per-dimension mean and standard deviation (population; 1 where it is at most 1e-6) of
/// `rows` of length `d`: the standardisation the span classifier and the open vocabulary fit.
pub(crate) fn standardisation<'a>(rows: impl Iterator<Item = &'a [f32]> + Clone, d: usize) -> (Vec<f64>, Vec<f64>) {
    let n = rows.clone().count() as f64;
    let mut mean = vec![0.0f64; d];
    for x in rows.clone() {
        mean.iter_mut().zip(x).for_each(|(m, &v)| *m += v as f64 / n);
    }
    let mut var = vec![0.0f64; d];
    for x in rows {
        var.iter_mut().zip(x).zip(&mean).for_each(|((s, &v), m)| *s += (v as f64 - m).powi(2) / n);
    }
    let std = var.iter().map(|v| v.sqrt()).map(|s| if s > 1e-6 { s } else { 1.0 }).collect();
    (mean, std)
}

/// `feats` standardised by per-dimension `mean` and `std`. Errors: a length other than theirs
/// (the message names `reader`), a non-finite value.
pub(crate) fn standardise(feats: &[f32], mean: &[f32], std: &[f32], reader: &str) -> Result<Vec<f64>, DescribeError> {
    if feats.len() != mean.len() {
        return Err(DescribeError::Input(format!("{} features, {reader} reads {}", feats.len(), mean.len())));
    }
    if feats.iter().any(|v| !v.is_finite()) {
        return Err(DescribeError::Input("a non-finite feature".into()));
    }
    Ok(feats.iter().zip(mean).zip(std).map(|((&v, &m), &s)| (v as f64 - m as f64) / s as f64).collect())
}

/// Softmax of logits (max-shifted).
pub fn softmax(logits: &[f64]) -> Vec<f64> {
    let m = logits.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = logits.iter().map(|v| (v - m).exp()).collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|v| v / s).collect()
}

/// Index of the largest value (the first on a tie; NaN never wins).
pub fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] || v[best].is_nan() {
            best = i;
        }
    }
    best
}

/// The objective over standardised samples: `z` N x D row-major, classes `y`; parameters are C
/// rows of (D weights, bias).
struct Problem<'a> {
    z: &'a [f64],
    y: &'a [usize],
    d: usize,
    c: usize,
    lambda: f64,
}

impl Problem<'_> {
    fn loss_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        let (d, c, row) = (self.d, self.c, self.d + 1);
        let n = self.y.len() as f64;
        let mut grad = vec![0.0; theta.len()];
        let mut loss = 0.0;
        let mut p = vec![0.0; c];
        for (xi, &yi) in self.z.chunks_exact(d).zip(self.y) {
            for k in 0..c {
                p[k] = theta[k * row + d] + dot(&theta[k * row..k * row + d], xi);
            }
            let m = p.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let s: f64 = p.iter().map(|v| (v - m).exp()).sum();
            loss += m + s.ln() - p[yi];
            for k in 0..c {
                let g = ((p[k] - m).exp() / s - if k == yi { 1.0 } else { 0.0 }) / n;
                let gk = &mut grad[k * row..(k + 1) * row];
                gk[..d].iter_mut().zip(xi).for_each(|(a, v)| *a += g * v);
                gk[d] += g;
            }
        }
        loss /= n;
        for k in 0..c {
            for i in 0..d {
                let v = theta[k * row + i];
                loss += 0.5 * self.lambda * v * v;
                grad[k * row + i] += self.lambda * v;
            }
        }
        (loss, grad)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(u, v)| u * v).sum()
}

/// L-BFGS with a backtracking (Armijo) line search from zero parameters.
fn lbfgs(prob: &Problem, max_iter: usize) -> (Vec<f64>, FitReport) {
    let mut theta = vec![0.0; prob.c * (prob.d + 1)];
    let (mut f, mut g) = prob.loss_grad(&theta);
    let mut hist: Vec<(Vec<f64>, Vec<f64>, f64)> = Vec::new();
    for iter in 0..max_iter {
        if g.iter().fold(0.0f64, |m, v| m.max(v.abs())) < GRAD_TOL {
            return (theta, FitReport { iterations: iter, loss: f, converged: true });
        }
        // Two-loop recursion for the direction -H g.
        let mut q = g.clone();
        let mut alphas = Vec::with_capacity(hist.len());
        for (s, yv, rho) in hist.iter().rev() {
            let a = rho * dot(s, &q);
            q.iter_mut().zip(yv).for_each(|(qi, yi)| *qi -= a * yi);
            alphas.push(a);
        }
        let gamma = hist.last().map_or(1.0 / dot(&g, &g).sqrt().max(1e-12), |(s, yv, _)| dot(s, yv) / dot(yv, yv));
        q.iter_mut().for_each(|v| *v *= gamma);
        for ((s, yv, rho), a) in hist.iter().zip(alphas.iter().rev()) {
            let b = rho * dot(yv, &q);
            q.iter_mut().zip(s).for_each(|(qi, si)| *qi += (a - b) * si);
        }
        let mut dir: Vec<f64> = q.iter().map(|v| -v).collect();
        let mut slope = dot(&g, &dir);
        if slope.is_nan() || slope >= 0.0 {
            // Not a descent direction (numerical trouble): restart from steepest descent.
            hist.clear();
            let scale = 1.0 / dot(&g, &g).sqrt().max(1e-12);
            dir = g.iter().map(|v| -v * scale).collect();
            slope = dot(&g, &dir);
        }
        let mut step = 1.0;
        let (t_new, f_new, g_new) = loop {
            let cand: Vec<f64> = theta.iter().zip(&dir).map(|(a, d)| a + step * d).collect();
            let (fc, gc) = prob.loss_grad(&cand);
            if fc <= f + 1e-4 * step * slope || step < 1e-10 {
                break (cand, fc, gc);
            }
            step *= 0.5;
        };
        if f_new.is_nan() || f_new > f {
            // The line search found no decrease: keep the current point.
            return (theta, FitReport { iterations: iter + 1, loss: f, converged: true });
        }
        let s: Vec<f64> = t_new.iter().zip(&theta).map(|(a, b)| a - b).collect();
        let yv: Vec<f64> = g_new.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &yv);
        if sy > 1e-12 {
            hist.push((s, yv, 1.0 / sy));
            if hist.len() > MEMORY {
                hist.remove(0);
            }
        }
        let done = (f - f_new).abs() < 1e-12 * f.abs().max(1.0);
        (theta, f, g) = (t_new, f_new, g_new);
        if done {
            return (theta, FitReport { iterations: iter + 1, loss: f, converged: true });
        }
    }
    (theta, FitReport { iterations: max_iter, loss: f, converged: false })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmc_motion::{CoordSpace, Layout};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn names(c: usize) -> Vec<String> {
        (0..c).map(|k| format!("c{k}")).collect()
    }

    /// Three Gaussian blobs in 5 dimensions, well apart.
    fn blobs(n: usize, seed: u64) -> Vec<(Vec<f32>, usize)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|i| {
                let y = i % 3;
                let x: Vec<f32> = (0..5).map(|k| if k == y { 4.0 } else { 0.0 } + rng.random_range(-1.0f32..1.0)).collect();
                (x, y)
            })
            .collect()
    }

    #[test]
    fn learns_separable_data() {
        let train = blobs(90, 1);
        let (cls, rep) = SpanClassifier::fit_with(&train, names(3), 1e-3, MAX_ITER).unwrap();
        assert!(rep.converged && rep.loss < 0.1, "{rep:?}");
        cls.validate().unwrap();
        for (x, y) in blobs(60, 2) {
            let p = cls.probs(&x).unwrap();
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            assert_eq!(argmax(&p), y);
        }
        // Deterministic, and survives a serde round trip.
        assert_eq!(SpanClassifier::fit(&train, names(3), 1e-3).unwrap(), cls);
        let back: SpanClassifier = serde_json::from_str(&serde_json::to_string(&cls).unwrap()).unwrap();
        back.validate().unwrap();
        assert_eq!(back.predict(&train[0].0).unwrap().0, "c0");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let data = blobs(12, 3);
        let z: Vec<f64> = data.iter().flat_map(|(x, _)| x.iter().map(|&v| v as f64)).collect();
        let y: Vec<usize> = data.iter().map(|s| s.1).collect();
        let prob = Problem { z: &z, y: &y, d: 5, c: 3, lambda: 0.3 };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let theta: Vec<f64> = (0..3 * 6).map(|_| rng.random_range(-0.5..0.5)).collect();
        let (_, g) = prob.loss_grad(&theta);
        for i in 0..theta.len() {
            let h = 1e-6;
            let (mut a, mut b) = (theta.clone(), theta.clone());
            a[i] += h;
            b[i] -= h;
            let num = (prob.loss_grad(&a).0 - prob.loss_grad(&b).0) / (2.0 * h);
            assert!((num - g[i]).abs() < 1e-6, "component {i}: numeric {num}, analytic {}", g[i]);
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let good = blobs(9, 5);
        assert!(SpanClassifier::fit(&[], names(3), 1e-3).is_err());
        assert!(SpanClassifier::fit(&good, vec![], 1e-3).is_err());
        assert!(SpanClassifier::fit(&good, names(3), f64::NAN).is_err());
        assert!(SpanClassifier::fit(&good, names(3), -1.0).is_err());
        assert!(SpanClassifier::fit(&good, names(2), 1e-3).is_err()); // class 2 out of range
        let mut ragged = good.clone();
        ragged[3].0.pop();
        assert!(SpanClassifier::fit(&ragged, names(3), 1e-3).is_err());
        let mut nan = good.clone();
        nan[2].0[1] = f32::NAN;
        assert!(SpanClassifier::fit(&nan, names(3), 1e-3).is_err());
        let cls = SpanClassifier::fit(&good, names(3), 1e-3).unwrap();
        assert!(cls.probs(&[0.0; 4]).is_err());
        assert!(cls.probs(&[0.0, 0.0, f32::INFINITY, 0.0, 0.0]).is_err());
        let mut broken = cls.clone();
        broken.w.pop();
        assert!(broken.validate().is_err());
        let mut broken = cls.clone();
        broken.b[0] = f32::NAN;
        assert!(broken.validate().is_err());
        let mut broken = cls.clone();
        broken.std[0] = 0.0;
        assert!(broken.validate().is_err());
        let mut broken = cls;
        broken.concepts.push("extra".into());
        assert!(broken.validate().is_err());
    }

    #[test]
    fn span_features_resample_and_scale() {
        // Joint j at (j, 512 t / 9) over 10 frames: x still, y a linear ramp in time.
        let xy: Vec<[f64; 2]> = (0..10).flat_map(|t| (0..J).map(move |j| [j as f64, 512.0 * t as f64 / 9.0])).collect();
        let seq = Sequence::from_positions(Layout::Common13, xy, CoordSpace::Canonical).unwrap();
        let all = SpanFeatures { positions: true, steps: true, stats: true, speed: true, correlations: true };
        assert_eq!(SpanFeatures::parse(&all.name()).unwrap(), all);
        assert_eq!(SpanFeatures::parse("pos+stats+speed+corr").unwrap(), DEFAULT_FEATURES);
        assert!(SpanFeatures::parse("pos+bogus").is_err());
        let f = span_features_with(&seq, 0, 10, all).unwrap();
        assert_eq!(f.len(), all.dim());
        assert_eq!(all.dim(), POS_DIM + STEP_DIM + STAT_DIM + SPEED_DIM + CORR_DIM);
        let close = |a: f32, b: f64| (a as f64 - b).abs() < 1e-6;
        for i in 0..R {
            assert!(close(f[(i * J + 4) * 2], 4.0 / 512.0));
            assert!(close(f[(i * J + 4) * 2 + 1], i as f64 / (R - 1) as f64));
        }
        let steps = &f[POS_DIM..POS_DIM + STEP_DIM];
        assert!(steps.chunks(2).all(|s| close(s[0], 0.0) && close(s[1], 1.0 / (R - 1) as f64)));
        let stats = &f[POS_DIM + STEP_DIM..POS_DIM + STEP_DIM + STAT_DIM];
        let sd_y = ((0..10).map(|t| (t as f64 / 9.0 - 0.5).powi(2)).sum::<f64>() / 10.0).sqrt();
        for j in 0..J {
            let (x, y) = (&stats[j * 8..j * 8 + 4], &stats[j * 8 + 4..j * 8 + 8]);
            let xj = j as f64 / 512.0;
            assert!(close(x[0], xj) && close(x[1], 0.0) && close(x[2], xj) && close(x[3], xj));
            assert!(close(y[0], 0.5) && close(y[1], sd_y) && close(y[2], 0.0) && close(y[3], 1.0));
        }
        let speed = &f[POS_DIM + STEP_DIM + STAT_DIM..POS_DIM + STEP_DIM + STAT_DIM + SPEED_DIM];
        assert!(speed.chunks(2).all(|s| close(s[0], 0.0) && close(s[1], 1.0 / 9.0)));
        // Correlations: the y ramps all 1 with each other, the still x series 0 with anything.
        let corr = &f[f.len() - CORR_DIM..];
        let mut k = 0;
        for a in 0..J * 2 {
            for b in a + 1..J * 2 {
                assert!(close(corr[k], if a % 2 == 1 && b % 2 == 1 { 1.0 } else { 0.0 }), "pair {a} {b}: {}", corr[k]);
                k += 1;
            }
        }
        // A sub-span and a single frame.
        let g = span_features(&seq, 9, 10).unwrap();
        assert_eq!(g.len(), DEFAULT_FEATURES.dim());
        assert!(g[..POS_DIM].chunks(2).all(|p| close(p[1], 1.0)));
        assert!(g.iter().all(|v| v.is_finite()));
        assert!(span_features(&seq, 3, 3).is_err());
        assert!(span_features(&seq, 0, 11).is_err());
        let none = SpanFeatures { positions: false, steps: false, stats: false, speed: false, correlations: false };
        assert!(span_features_with(&seq, 0, 10, none).is_err());
        let seq25 = Sequence::from_positions(Layout::Body25, vec![[0.0; 2]; 25 * 3], CoordSpace::Canonical).unwrap();
        assert!(span_features(&seq25, 0, 3).is_err());
    }

    #[test]
    fn a_restored_reading_rescales_each_frame_by_its_ratio_and_is_recorded() {
        // A standing body (common-13) whose width breathes between 0.5x and 1.5x over 40 frames.
        let body: [[f64; 2]; J] = [
            [0.0, -80.0],
            [-20.0, -60.0],
            [20.0, -60.0],
            [-25.0, -35.0],
            [25.0, -35.0],
            [-28.0, -10.0],
            [28.0, -10.0],
            [-12.0, 0.0],
            [12.0, 0.0],
            [-13.0, 40.0],
            [13.0, 40.0],
            [-14.0, 80.0],
            [14.0, 80.0],
        ];
        let xy: Vec<[f64; 2]> = (0..40)
            .flat_map(|t| {
                let w = 1.0 + 0.5 * (t as f64 / 6.0).sin();
                body.iter().map(move |p| [256.0 + w * p[0], 256.0 + p[1]])
            })
            .collect();
        let seq = Sequence::from_positions(Layout::Common13, xy, CoordSpace::Canonical).unwrap();
        let (a, b) = (5, 35);
        let span = seq.slice(a, b);
        let r = pmc_motion::preprocess::aspect_ratios(&span).unwrap();
        let want = span_features(&pmc_motion::preprocess::rescale_width(&span, &r), 0, b - a).unwrap();
        assert_eq!(restored_span_features(&seq, a, b).unwrap(), want);
        assert_ne!(span_features(&seq, a, b).unwrap(), want);
        assert!(restored_span_features(&seq, 3, 3).is_err() && restored_span_features(&seq, 0, 41).is_err());
        // The classifier reads what it was fitted on, and says so in its file only when restored.
        let samples = vec![(span_features(&seq, 0, 20).unwrap(), 0), (span_features(&seq, 20, 40).unwrap(), 1)];
        let plain = SpanClassifier::fit(&samples, names(2), DEFAULT_LAMBDA).unwrap();
        assert!(!plain.aspect_restored && !serde_json::to_string(&plain).unwrap().contains("aspect_restored"));
        assert_eq!(plain.features(&seq, a, b).unwrap(), span_features(&seq, a, b).unwrap());
        let restored = SpanClassifier { aspect_restored: true, ..plain.clone() };
        assert_eq!(restored.features(&seq, a, b).unwrap(), want);
        assert_eq!(restored.read(&seq, a, b).unwrap(), restored.probs(&want).unwrap());
        let back: SpanClassifier = serde_json::from_str(&serde_json::to_string(&restored).unwrap()).unwrap();
        assert_eq!(back, restored);
    }
}
