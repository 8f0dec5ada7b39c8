//! Open vocabulary: how sure the describer is that a block's movement is a concept the model
//! knows, so that a block matching none is called [`UNKNOWN`] (and still counted), and new
//! concepts taught from one or a few example clips without retraining the network.
//!
//! * Unknown ([`Vocabulary::score_confidence`]): a block's confidence is a logistic function of
//!   its [`block_score`], the sum of the logits of its naming score (the mean of the network's and
//!   the span classifier's probability of the concept it names; the network's alone in a model
//!   without a classifier) and of its repetitions' mean score (the network's posterior of their
//!   tokens), with coefficients and a default threshold ([`Vocabulary::min_confidence`]) measured
//!   by leaving each concept out of training in turn (`pmc eval open`, [`SCORE_CALIBRATION`],
//!   [`DEFAULT_MIN_CONFIDENCE`]): the probability that the block is of a known concept for equal
//!   priors, and a threshold under which at most about 5% of known blocks fall. Measured there,
//!   these scores told left-out concepts from known ones far better (block AUROC 0.81-0.82 for
//!   single models, 0.82-0.85 for committees of three; the naming score alone 0.76-0.79) than the
//!   distance to the prototypes below (0.54), which serve teaching.
//! * Prototypes (teaching): the phase-free summaries of a span ([`FEATURES`]:
//!   [`crate::classify::SpanFeatures`] `stats+speed+corr`, read with each frame's width restored
//!   by its re-estimated aspect ratio; phase-free because a block's span holds any number of
//!   repetitions, starting at any phase), standardised, projected on their first [`DIMS`]
//!   principal directions and whitened by the pooled within-concept covariance there (shrunk by
//!   [`SHRINK`] towards its mean variance); the whole map is one matrix
//!   ([`Vocabulary::projection`]). A concept is its prototype, the mean of its samples in that
//!   space; the distance of a block to a concept is the squared Euclidean distance over the
//!   dimensions (about 1 for a sample of the concept). A taught concept is a prototype made from
//!   its examples ([`Vocabulary::teach`]); a block takes its name when it is the nearest
//!   prototype ([`Vocabulary::taught_name`]).
//! * Distance confidence ([`Vocabulary::confidence`], the confidence of a taught block):
//!   `1 / (1 + exp(-(a + b ln d)))`, fitted by logistic regression (slope penalised, [`RIDGE`])
//!   on distances of training samples the space was fitted without: known ones ([`CAL_FOLDS`]
//!   folds over videos) and unknown ones (each concept against a space fitted without it), the
//!   two kinds weighted equally.
//!
//! Deterministic: the fit is a function of the samples and their order (the principal directions
//! by subspace iteration from a fixed ChaCha8 start).

use crate::classify::{restored_span_features_with, SpanFeatures};
use crate::DescribeError;
use pmc_motion::Sequence;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The name of a block whose movement matches no concept the model knows.
pub const UNKNOWN: &str = "unknown";
/// The feature groups a vocabulary reads.
pub const FEATURES: SpanFeatures = SpanFeatures { positions: false, steps: false, stats: true, speed: true, correlations: true };
/// Dimensions of the whitened space (fewer when there are fewer samples).
pub const DIMS: usize = 24;
/// Shrinkage of the within-concept covariance towards its mean variance.
pub const SHRINK: f64 = 0.5;
/// Subspace iterations of the principal directions.
const ITERATIONS: usize = 60;
/// (a, b) of [`Vocabulary::score_confidence`]: the logistic fit (equal priors) of known against
/// unknown blocks on their [`block_score`], leave-one-concept-out on repcount_dev with the
/// default recipe, a committee of three (`pmc eval open ../shared/data/repcount_dev --seed 0`:
/// `blocks.calibration_fit`; docs/results.md, "Open vocabulary").
pub const SCORE_CALIBRATION: [f64; 2] = [-0.2555, 0.5786];
/// The quantile of the known blocks' confidences the default threshold is set at: 4%, so that
/// on blocks the calibration never saw (another seed's splits and networks) at most 5% fall
/// under it (the 5% quantile let 5.3% of seed 1's fall under it).
pub const THRESHOLD_QUANTILE: f64 = 0.04;
/// The default threshold on [`Vocabulary::score_confidence`]: the same run's known blocks'
/// [`THRESHOLD_QUANTILE`] under that fit (`blocks.threshold_fit`).
pub const DEFAULT_MIN_CONFIDENCE: f64 = 0.1696;
/// [`SCORE_CALIBRATION`] for models without a span classifier, whose naming score is the
/// network's probability alone: fitted on single models' blocks (`pmc eval open ...
/// --committee 1 --seed 0 --no-classifier`), threshold at their 5% quantile. A fit on
/// committees' blocks (`--seed 0 --no-classifier`) did not carry to another seed's (6.0% of
/// seed 1's known blocks under its threshold), while this one keeps 1.0-2.8% of committees'
/// known blocks under it on seeds 0 and 1.
pub const NETWORK_SCORE_CALIBRATION: [f64; 2] = [-0.1917, 0.2328];
/// [`DEFAULT_MIN_CONFIDENCE`] for models without a span classifier.
pub const NETWORK_MIN_CONFIDENCE: f64 = 0.2139;

/// The score a block's confidence is calibrated on: logit(naming score) + logit(mean repetition
/// score), each clamped to [1e-6, 1 - 1e-6] (NaN read as 0.5).
pub fn block_score(naming: f64, repetition: f64) -> f64 {
    let logit = |p: f64| {
        let p = if p.is_nan() { 0.5 } else { p.clamp(1e-6, 1.0 - 1e-6) };
        (p / (1.0 - p)).ln()
    };
    logit(naming) + logit(repetition)
}
/// Folds over videos of the known samples' calibration distances.
pub const CAL_FOLDS: usize = 5;
/// L2 weight on the distance calibration's slope (ln distance standardised): the training
/// samples may separate perfectly.
pub const RIDGE: f64 = 0.05;
/// L2 weight on the score calibration's slope (the block score standardised): barely any, the
/// blocks of left-out concepts never separate (a penalised slope flattened the reliability
/// curve: expected calibration error 0.076 against 0.059 on seed 1).
pub const SCORE_RIDGE: f64 = 1e-6;

/// The space's size and shrinkage ([`Vocabulary::fit_with`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitParams {
    pub dims: usize,
    pub shrink: f64,
}

impl Default for FitParams {
    fn default() -> Self {
        FitParams { dims: DIMS, shrink: SHRINK }
    }
}

/// One concept's prototype.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Prototype {
    pub concept: String,
    /// Mean of its samples in the whitened space (DIMS values).
    pub mean: Vec<f32>,
    /// Samples it was fitted on.
    pub samples: usize,
    /// Taught from examples ([`Vocabulary::teach`]) rather than learnt with the network: a
    /// block nearest to it takes its name.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub taught: bool,
}

/// The open vocabulary of a model (saved in its config, [`crate::model::ModelConfig::vocabulary`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vocabulary {
    /// Per-feature standardisation (D values each; std > 0).
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    /// Standardised features to the whitened space: P x D, row-major.
    pub projection: Vec<f32>,
    pub prototypes: Vec<Prototype>,
    /// (a, b) of the confidence `1 / (1 + exp(-(a + b ln d)))`.
    pub calibration: [f64; 2],
    /// (a, b) of a block's confidence from its [`block_score`] x: `1 / (1 + exp(-(a + b x)))`.
    pub score_calibration: [f64; 2],
    /// Blocks with a lower confidence are unknown (by default; `Describer::min_confidence`).
    pub min_confidence: f64,
}

/// What a vocabulary makes of one block.
#[derive(Clone, Debug, PartialEq)]
pub struct Judgement {
    /// Index of the nearest prototype.
    pub nearest: usize,
    /// Its distance.
    pub distance: f64,
    /// The confidence that the block is of a known concept.
    pub confidence: f64,
}

/// How a fit went (the training samples' own figures).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitSummary {
    pub samples: usize,
    pub dims: usize,
    /// Cross-fitted distances of known samples: median and 95th percentile.
    pub known_median: f64,
    pub known_p95: f64,
    /// Distances of each concept's samples to a space fitted without it: median and 5th
    /// percentile.
    pub other_median: f64,
    pub other_p05: f64,
    /// AUROC of the confidence, known vs left-out-concept samples.
    pub auroc: f64,
}

/// A training sample: features, concept index, group (samples of one video share a group: its
/// mirror image and its blocks are left out together).
pub type Sample = (Vec<f32>, usize, usize);

impl Vocabulary {
    /// The features a vocabulary reads for frames [start, end) of a prepared sequence.
    pub fn features(prep: &Sequence, start: usize, end: usize) -> Result<Vec<f32>, DescribeError> {
        restored_span_features_with(prep, start, end, FEATURES)
    }

    /// Fits a vocabulary of `concepts` on samples (see [`Sample`]): the space and the prototypes
    /// on all of them; the calibration on distances of samples the space was fitted without
    /// (known: [`CAL_FOLDS`]-fold over videos; unknown: each concept's samples against a space and
    /// prototypes fitted without that concept). Errors: fewer than two concepts, a concept
    /// without samples, samples of different lengths, a class out of range, a non-finite value.
    pub fn fit(samples: &[Sample], concepts: &[String]) -> Result<(Vocabulary, FitSummary), DescribeError> {
        Self::fit_with(samples, concepts, FitParams::default())
    }

    /// [`Vocabulary::fit`] with other dimensions and shrinkage (`examples/vocab_sweep.rs`).
    pub fn fit_with(samples: &[Sample], concepts: &[String], fp: FitParams) -> Result<(Vocabulary, FitSummary), DescribeError> {
        let fit_space = |s: &[Sample], c: &[String]| fit_space(s, c, fp);
        let mut v = fit_space(samples, concepts)?;
        // Known distances: each fold of videos against the space fitted on the others.
        let mut groups: Vec<usize> = samples.iter().map(|s| s.2).collect();
        groups.sort_unstable();
        groups.dedup();
        let fold_of = |g: usize| groups.binary_search(&g).unwrap_or(0) % CAL_FOLDS;
        let mut known = Vec::new();
        for f in 0..CAL_FOLDS.min(groups.len()) {
            let (held, rest): (Vec<&Sample>, Vec<&Sample>) = samples.iter().partition(|s| fold_of(s.2) == f);
            let rest: Vec<Sample> = rest.into_iter().cloned().collect();
            // A fold that would leave a concept without samples is skipped.
            let Ok(vf) = fit_space(&rest, concepts) else { continue };
            for (x, _, _) in held {
                known.push(vf.nearest_distance(x)?);
            }
        }
        // Unknown distances: each concept against the others' space.
        let mut other = Vec::new();
        if concepts.len() > 2 {
            for c in 0..concepts.len() {
                let rest: Vec<Sample> = samples.iter().filter(|s| s.1 != c).map(|s| (s.0.clone(), if s.1 > c { s.1 - 1 } else { s.1 }, s.2)).collect();
                let names: Vec<String> = concepts.iter().enumerate().filter(|(k, _)| *k != c).map(|(_, n)| n.clone()).collect();
                let vc = fit_space(&rest, &names)?;
                for (x, _, _) in samples.iter().filter(|s| s.1 == c) {
                    other.push(vc.nearest_distance(x)?);
                }
            }
        }
        if known.is_empty() || other.is_empty() {
            return Err(DescribeError::Input("vocabulary: too few videos or concepts to calibrate on (three concepts of two videos each at least)".into()));
        }
        v.calibration = fit_logistic(&known, &other);
        let kc: Vec<f64> = known.iter().map(|&x| v.confidence(x)).collect();
        let oc: Vec<f64> = other.iter().map(|&x| v.confidence(x)).collect();
        let summary = FitSummary {
            samples: samples.len(),
            dims: v.dims(),
            known_median: quantile_of(&known, 0.5),
            known_p95: quantile_of(&known, 0.95),
            other_median: quantile_of(&other, 0.5),
            other_p05: quantile_of(&other, 0.05),
            auroc: auroc(&kc, &oc),
        };
        v.validate()?;
        Ok((v, summary))
    }

    /// The distance of a feature vector to its nearest prototype.
    fn nearest_distance(&self, feats: &[f32]) -> Result<f64, DescribeError> {
        Ok(self.distances(&self.embed(feats)?).into_iter().fold(f64::INFINITY, f64::min))
    }

    /// Feature dimension D.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Dimension P of the whitened space.
    pub fn dims(&self) -> usize {
        self.projection.len() / self.mean.len().max(1)
    }

    /// The whitened embedding of a feature vector. Errors: wrong length, non-finite values.
    pub fn embed(&self, feats: &[f32]) -> Result<Vec<f64>, DescribeError> {
        let d = self.dim();
        let z = crate::classify::standardise(feats, &self.mean, &self.std, "the vocabulary")?;
        Ok(self.projection.chunks_exact(d).map(|row| row.iter().zip(&z).map(|(&w, v)| w as f64 * v).sum()).collect())
    }

    /// The distance of an embedding to every prototype, in order.
    pub fn distances(&self, e: &[f64]) -> Vec<f64> {
        let p = e.len().max(1) as f64;
        self.prototypes.iter().map(|pr| pr.mean.iter().zip(e).map(|(&m, v)| (m as f64 - v).powi(2)).sum::<f64>() / p).collect()
    }

    /// The confidence that a block at distance `d` from its nearest prototype is of a known
    /// concept.
    pub fn confidence(&self, d: f64) -> f64 {
        sigmoid(self.calibration[0] + self.calibration[1] * d.max(1e-12).ln())
    }

    /// The confidence that a block is of a known concept from its [`block_score`] x (see
    /// [`Vocabulary::score_calibration`]).
    pub fn score_confidence(&self, x: f64) -> f64 {
        sigmoid(self.score_calibration[0] + self.score_calibration[1] * if x.is_nan() { 0.0 } else { x })
    }

    /// The [`block_score`] a confidence of [`Vocabulary::score_confidence`] came from.
    pub fn score_of_confidence(&self, c: f64) -> f64 {
        let c = c.clamp(1e-12, 1.0 - 1e-12);
        ((c / (1.0 - c)).ln() - self.score_calibration[0]) / self.score_calibration[1]
    }

    /// Whether any concept was taught.
    pub fn has_taught(&self) -> bool {
        self.prototypes.iter().any(|p| p.taught)
    }

    /// The nearest prototype of a feature vector, its distance and the confidence.
    pub fn judge(&self, feats: &[f32]) -> Result<Judgement, DescribeError> {
        let dist = self.distances(&self.embed(feats)?);
        let nearest = (1..dist.len()).fold(0, |a, k| if dist[k] < dist[a] { k } else { a });
        Ok(Judgement { nearest, distance: dist[nearest], confidence: self.confidence(dist[nearest]) })
    }

    /// The taught concept a block of these features takes, with its distance confidence: where
    /// the nearest prototype is a taught one. (Measured leave one concept out, docs/results.md
    /// "Open vocabulary": requiring a margin over the nearest learnt prototype, or a distance
    /// confidence above the known samples' 97% quantile, named fewer taught blocks right.)
    pub fn taught_name(&self, feats: &[f32]) -> Result<Option<(String, f64)>, DescribeError> {
        let j = self.judge(feats)?;
        let p = &self.prototypes[j.nearest];
        Ok(p.taught.then(|| (p.concept.clone(), j.confidence)))
    }

    /// The prototype of a concept, by name.
    pub fn prototype(&self, concept: &str) -> Option<&Prototype> {
        self.prototypes.iter().find(|p| p.concept == concept)
    }

    /// Adds a taught concept: its prototype is the mean embedding of `examples` (feature vectors
    /// of [`Vocabulary::features`]). Errors: no examples, a name the vocabulary has, a bad vector.
    pub fn teach(&mut self, name: &str, examples: &[Vec<f32>]) -> Result<(), DescribeError> {
        if examples.is_empty() {
            return Err(DescribeError::Input(format!("no examples of '{name}'")));
        }
        if self.prototype(name).is_some() || name == UNKNOWN {
            return Err(DescribeError::Input(format!("the model already knows a concept named '{name}'")));
        }
        let p = self.dims();
        let mut m = vec![0.0f64; p];
        for x in examples {
            let e = self.embed(x)?;
            m.iter_mut().zip(&e).for_each(|(a, v)| *a += v / examples.len() as f64);
        }
        self.prototypes.push(Prototype { concept: name.to_string(), mean: m.iter().map(|&v| v as f32).collect(), samples: examples.len(), taught: true });
        Ok(())
    }

    /// Checks shapes and values (a deserialised vocabulary may be anything).
    pub fn validate(&self) -> Result<(), DescribeError> {
        let bad = |m: String| Err(DescribeError::Model(format!("vocabulary: {m}")));
        let d = self.mean.len();
        if d == 0 || self.std.len() != d || self.projection.is_empty() || self.projection.len() % d != 0 {
            return bad(format!("shapes: mean {d}, std {}, projection {}", self.std.len(), self.projection.len()));
        }
        let p = self.dims();
        if self.prototypes.len() < 2 {
            return bad(format!("{} prototypes (need two)", self.prototypes.len()));
        }
        for pr in &self.prototypes {
            if pr.mean.len() != p {
                return bad(format!("prototype '{}' has {} values, the space has {p}", pr.concept, pr.mean.len()));
            }
        }
        let mut names: Vec<&str> = self.prototypes.iter().map(|p| p.concept.as_str()).collect();
        names.sort();
        if names.windows(2).any(|w| w[0] == w[1]) || names.contains(&UNKNOWN) {
            return bad("duplicate or reserved concept names".into());
        }
        let values = self.mean.iter().chain(&self.std).chain(&self.projection).chain(self.prototypes.iter().flat_map(|p| &p.mean));
        if values.clone().any(|v| !v.is_finite())
            || self.calibration.iter().chain(&self.score_calibration).any(|v| !v.is_finite())
            || !self.min_confidence.is_finite()
        {
            return bad("non-finite values".into());
        }
        if self.std.iter().any(|&s| s <= 0.0) {
            return bad("non-positive standard deviation".into());
        }
        if self.score_calibration[1] <= 0.0 {
            return bad("the score calibration's slope must be positive".into());
        }
        if !(0.0..=1.0).contains(&self.min_confidence) {
            return bad(format!("min_confidence {} outside [0, 1]", self.min_confidence));
        }
        Ok(())
    }
}

/// The space and prototypes of a vocabulary (calibration left neutral: a = 0, b = -1, threshold
/// 0), see [`Vocabulary::fit`].
fn fit_space(samples: &[Sample], concepts: &[String], fp: FitParams) -> Result<Vocabulary, DescribeError> {
    let bad = |m: String| Err(DescribeError::Input(format!("vocabulary: {m}")));
    let c_n = concepts.len();
    if samples.is_empty() || c_n < 2 {
        return bad(format!("{} samples of {c_n} concepts (need two concepts at least)", samples.len()));
    }
    let d = samples[0].0.len();
    let mut counts = vec![0usize; c_n];
    for (i, (x, c, _)) in samples.iter().enumerate() {
        if x.len() != d || d == 0 {
            return bad(format!("sample {i} has {} features, sample 0 has {d}", x.len()));
        }
        if *c >= c_n {
            return bad(format!("sample {i} has concept {c}, only {c_n} concepts"));
        }
        if x.iter().any(|v| !v.is_finite()) {
            return bad(format!("sample {i} has a non-finite feature"));
        }
        counts[*c] += 1;
    }
    if let Some(c) = counts.iter().position(|&n| n == 0) {
        return bad(format!("no samples of '{}'", concepts[c]));
    }
    let n = samples.len();
    let (mean, std) = crate::classify::standardisation(samples.iter().map(|(x, _, _)| x.as_slice()), d);
    let z: Vec<Vec<f64>> =
        samples.iter().map(|(x, _, _)| x.iter().zip(&mean).zip(&std).map(|((&v, m), s)| (v as f64 - m) / s).collect()).collect();
    // Principal directions (D x P, orthonormal columns) by subspace iteration on Z^T Z.
    let p = fp.dims.min(n.saturating_sub(c_n)).min(d).max(1);
    let q = principal_directions(&z, d, p);
    let y: Vec<Vec<f64>> = z.iter().map(|zi| (0..p).map(|k| (0..d).map(|j| q[j * p + k] * zi[j]).sum()).collect()).collect();
    // Pooled within-concept covariance in the projected space, shrunk, and its Cholesky factor.
    let mut mu = vec![vec![0.0; p]; c_n];
    for (yi, (_, c, _)) in y.iter().zip(samples) {
        mu[*c].iter_mut().zip(yi).for_each(|(m, v)| *m += v / counts[*c] as f64);
    }
    let mut s = vec![0.0; p * p];
    for (yi, (_, c, _)) in y.iter().zip(samples) {
        for a in 0..p {
            for b in 0..p {
                s[a * p + b] += (yi[a] - mu[*c][a]) * (yi[b] - mu[*c][b]);
            }
        }
    }
    let dof = (n - c_n).max(1) as f64;
    s.iter_mut().for_each(|v| *v /= dof);
    let avg = (0..p).map(|a| s[a * p + a]).sum::<f64>() / p as f64;
    let avg = if avg > 1e-12 { avg } else { 1.0 };
    for a in 0..p {
        for b in 0..p {
            s[a * p + b] *= 1.0 - fp.shrink;
        }
        s[a * p + a] += fp.shrink * avg;
    }
    let Some(l) = cholesky(&s, p) else { return bad("the within-concept covariance is not positive definite".into()) };
    let linv = lower_inverse(&l, p);
    // The whole map: projection = L^-1 Q^T (P x D).
    let mut projection = vec![0.0f32; p * d];
    for r in 0..p {
        for j in 0..d {
            projection[r * d + j] = (0..=r).map(|k| linv[r * p + k] * q[j * p + k]).sum::<f64>() as f32;
        }
    }
    let mut proto = vec![vec![0.0; p]; c_n];
    for (yi, (_, c, _)) in y.iter().zip(samples) {
        let e: Vec<f64> = (0..p).map(|r| (0..=r).map(|k| linv[r * p + k] * yi[k]).sum()).collect();
        proto[*c].iter_mut().zip(&e).for_each(|(m, v)| *m += v / counts[*c] as f64);
    }
    let prototypes = concepts
        .iter()
        .zip(&proto)
        .zip(&counts)
        .map(|((c, m), &k)| Prototype { concept: c.clone(), mean: m.iter().map(|&v| v as f32).collect(), samples: k, taught: false })
        .collect();
    Ok(Vocabulary {
        mean: mean.iter().map(|&x| x as f32).collect(),
        std: std.iter().map(|&x| x as f32).collect(),
        projection,
        prototypes,
        calibration: [0.0, -1.0],
        score_calibration: SCORE_CALIBRATION,
        min_confidence: DEFAULT_MIN_CONFIDENCE,
    })
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// The q-quantile of sorted values (nearest rank below).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((q * (sorted.len() - 1) as f64).floor() as usize).min(sorted.len() - 1)]
}

/// The q-quantile of unsorted values (nearest rank below).
pub(crate) fn quantile_of(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    quantile(&s, q)
}

/// The area under the ROC curve of scores `pos` (should be high) against `neg` (ties count half).
pub fn auroc(pos: &[f64], neg: &[f64]) -> f64 {
    if pos.is_empty() || neg.is_empty() {
        return f64::NAN;
    }
    let mut wins = 0.0;
    for &a in pos {
        for &b in neg {
            wins += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    wins / (pos.len() * neg.len()) as f64
}

/// Logistic regression of "known" on ln(distance): known distances are positives, other-concept
/// distances negatives, each kind weighing half; ln d standardised, the slope penalised by
/// [`RIDGE`] (so that classes the training samples separate perfectly still get a finite slope,
/// and held-out blocks, which lie farther than any training sample, a graded confidence).
/// Newton's method from (0, 0); returns (a, b) on the unstandardised ln d.
fn fit_logistic(known: &[f64], other: &[f64]) -> [f64; 2] {
    let ln = |v: &[f64]| -> Vec<f64> { v.iter().map(|d| d.max(1e-12).ln()).collect() };
    fit_logistic_on(&ln(known), &ln(other), RIDGE)
}

/// Logistic regression of positives against negatives on one value x, each kind weighing half, x
/// standardised, the slope penalised by `ridge`; returns (a, b) of `1 / (1 + exp(-(a + b x)))`
/// on the unstandardised x.
pub fn fit_logistic_on(pos: &[f64], neg: &[f64], ridge: f64) -> [f64; 2] {
    let (known, other) = (pos, neg);
    let ln: Vec<f64> = known.iter().chain(other).copied().collect();
    let m = ln.iter().sum::<f64>() / ln.len() as f64;
    let sd = (ln.iter().map(|x| (x - m).powi(2)).sum::<f64>() / ln.len() as f64).sqrt().max(1e-9);
    let xs: Vec<(f64, f64, f64)> = ln
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let pos = i < known.len();
            ((x - m) / sd, if pos { 1.0 } else { 0.0 }, if pos { 0.5 / known.len() as f64 } else { 0.5 / other.len().max(1) as f64 })
        })
        .collect();
    let mut w = [0.0f64; 2];
    for _ in 0..100 {
        let (mut g, mut h) = ([0.0, ridge * w[1]], [[1e-9, 0.0], [0.0, ridge]]);
        for &(x, y, wt) in &xs {
            let p = sigmoid(w[0] + w[1] * x);
            let r = wt * (p - y);
            g[0] += r;
            g[1] += r * x;
            let s = wt * p * (1.0 - p);
            h[0][0] += s;
            h[0][1] += s * x;
            h[1][1] += s * x * x;
        }
        h[1][0] = h[0][1];
        let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
        if det.abs() < 1e-300 {
            break;
        }
        let step = [(h[1][1] * g[0] - h[0][1] * g[1]) / det, (h[0][0] * g[1] - h[1][0] * g[0]) / det];
        w[0] -= step[0];
        w[1] -= step[1];
        if step[0].abs() + step[1].abs() < 1e-10 {
            break;
        }
    }
    // a + b (ln d - m) / sd = (a - b m / sd) + (b / sd) ln d
    [w[0] - w[1] * m / sd, w[1] / sd]
}

/// The first `p` principal directions of rows `z` (each of length `d`, centred): a D x P matrix
/// (row-major) with orthonormal columns, by subspace iteration on Z^T Z from a fixed start.
fn principal_directions(z: &[Vec<f64>], d: usize, p: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x0_9e_ab);
    let mut q: Vec<f64> = (0..d * p).map(|_| rng.random_range(-1.0..1.0)).collect();
    orthonormalise(&mut q, d, p);
    let mut zq = vec![0.0; z.len() * p];
    for _ in 0..ITERATIONS {
        // zq = Z Q (N x P), then q = Z^T zq (D x P).
        for (i, zi) in z.iter().enumerate() {
            for k in 0..p {
                zq[i * p + k] = (0..d).map(|j| zi[j] * q[j * p + k]).sum();
            }
        }
        q.iter_mut().for_each(|v| *v = 0.0);
        for (i, zi) in z.iter().enumerate() {
            for j in 0..d {
                let zij = zi[j];
                if zij != 0.0 {
                    for k in 0..p {
                        q[j * p + k] += zij * zq[i * p + k];
                    }
                }
            }
        }
        orthonormalise(&mut q, d, p);
    }
    q
}

/// Modified Gram-Schmidt on the columns of a D x P row-major matrix (a column that vanishes is
/// replaced by a unit vector).
fn orthonormalise(q: &mut [f64], d: usize, p: usize) {
    for k in 0..p {
        for m in 0..k {
            let dot: f64 = (0..d).map(|j| q[j * p + k] * q[j * p + m]).sum();
            for j in 0..d {
                q[j * p + k] -= dot * q[j * p + m];
            }
        }
        let norm = (0..d).map(|j| q[j * p + k].powi(2)).sum::<f64>().sqrt();
        if norm > 1e-300 {
            (0..d).for_each(|j| q[j * p + k] /= norm);
        } else {
            (0..d).for_each(|j| q[j * p + k] = if j == k % d { 1.0 } else { 0.0 });
        }
    }
}

/// Lower-triangular L with L L^T = s (p x p, row-major); None when not positive definite.
fn cholesky(s: &[f64], p: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..=i {
            let sum: f64 = (0..j).map(|k| l[i * p + k] * l[j * p + k]).sum();
            if i == j {
                let v = s[i * p + i] - sum;
                if !(v > 0.0) {
                    return None;
                }
                l[i * p + i] = v.sqrt();
            } else {
                l[i * p + j] = (s[i * p + j] - sum) / l[j * p + j];
            }
        }
    }
    Some(l)
}

/// The inverse of a lower-triangular matrix (p x p, row-major, non-zero diagonal).
fn lower_inverse(l: &[f64], p: usize) -> Vec<f64> {
    let mut inv = vec![0.0; p * p];
    for j in 0..p {
        inv[j * p + j] = 1.0 / l[j * p + j];
        for i in j + 1..p {
            let sum: f64 = (j..i).map(|k| l[i * p + k] * inv[k * p + j]).sum();
            inv[i * p + j] = -sum / l[i * p + i];
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of `c` concepts around distinct centres in `d` dimensions, `per` videos each with
    /// two samples (a video and its near copy).
    fn clusters(c: usize, per: usize, d: usize, seed: u64) -> Vec<Sample> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let centres: Vec<Vec<f32>> = (0..c).map(|_| (0..d).map(|_| rng.random_range(-3.0..3.0)).collect()).collect();
        let mut out = Vec::new();
        for k in 0..c {
            for v in 0..per {
                let x: Vec<f32> = centres[k].iter().map(|&m| m + rng.random_range(-0.5..0.5)).collect();
                let y: Vec<f32> = x.iter().map(|&m| m + rng.random_range(-0.05..0.05)).collect();
                out.push((x, k, k * per + v));
                out.push((y, k, k * per + v));
            }
        }
        out
    }

    #[test]
    fn a_held_out_cluster_is_far_and_a_taught_one_is_near() {
        let names: Vec<String> = (0..5).map(|k| format!("c{k}")).collect();
        let all = clusters(6, 12, 40, 7);
        let known: Vec<Sample> = all.iter().filter(|s| s.1 < 5).cloned().collect();
        let (mut v, summary) = Vocabulary::fit(&known, &names).unwrap();
        assert!(summary.auroc > 0.95, "{summary:?}");
        // Known samples are confident, the sixth cluster is not.
        let conf = |v: &Vocabulary, x: &[f32]| v.judge(x).unwrap();
        let kn: Vec<f64> = known.iter().map(|s| conf(&v, &s.0).confidence).collect();
        let un: Vec<f64> = all.iter().filter(|s| s.1 == 5).map(|s| conf(&v, &s.0).confidence).collect();
        assert!(auroc(&kn, &un) > 0.95);
        let worst_known = kn.iter().cloned().fold(1.0, f64::min);
        assert!(un.iter().all(|&c| c < worst_known), "{un:?} vs {worst_known}");
        // Taught from one video of the sixth cluster, its other videos are nearest to it.
        let sixth: Vec<&Sample> = all.iter().filter(|s| s.1 == 5).collect();
        v.teach("c5", &[sixth[0].0.clone()]).unwrap();
        let right = sixth[2..].iter().filter(|s| v.prototypes[conf(&v, &s.0).nearest].concept == "c5").count();
        assert_eq!(right, sixth.len() - 2);
        assert!(v.teach("c5", &[sixth[0].0.clone()]).unwrap_err().to_string().contains("already knows"));
        assert!(v.teach(UNKNOWN, &[sixth[0].0.clone()]).is_err());
        // Deterministic, and it survives serialisation.
        let (again, _) = Vocabulary::fit(&known, &names).unwrap();
        let (first, _) = Vocabulary::fit(&known, &names).unwrap();
        assert_eq!(again, first);
        let back: Vocabulary = serde_json::from_str(&serde_json::to_string(&v).unwrap()).unwrap();
        back.validate().unwrap();
        assert_eq!(back.prototypes.len(), 6);
    }

    #[test]
    fn bad_samples_are_refused() {
        let names = vec!["a".to_string(), "b".to_string()];
        assert!(Vocabulary::fit(&[], &names).is_err());
        let s = clusters(2, 3, 5, 1);
        let only_a: Vec<Sample> = s.iter().filter(|x| x.1 == 0).cloned().collect();
        assert!(Vocabulary::fit(&only_a, &names).unwrap_err().to_string().contains("no samples of 'b'"));
        let mut nan = s.clone();
        nan[0].0[0] = f32::NAN;
        assert!(Vocabulary::fit(&nan, &names).unwrap_err().to_string().contains("non-finite"));
        let mut short = s.clone();
        short[1].0.pop();
        assert!(Vocabulary::fit(&short, &names).is_err());
    }

    #[test]
    fn the_triangular_helpers_invert() {
        let s = [4.0, 2.0, 0.4, 2.0, 3.0, 0.5, 0.4, 0.5, 2.0];
        let l = cholesky(&s, 3).unwrap();
        let inv = lower_inverse(&l, 3);
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..3).map(|k| inv[i * 3 + k] * l[k * 3 + j]).sum();
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        assert!(cholesky(&[1.0, 2.0, 2.0, 1.0], 2).is_none());
    }
}
