//! Count refinement from the periodicity of the pose signal.
//!
//! The CTC network under-detects repetitions it is unsure of: on slow exercises (squats, bench
//! presses, sit-ups: 2-4 long primitives per repetition) it often emits a few tokens, or none, for
//! a clearly periodic stretch of motion. This step checks each decoded block against a
//! training-free count of the same stretch and takes that count when the network has clearly
//! missed repetitions:
//!
//! 1. Every block gets a *territory*: its own span extended by `extend` mean repetition lengths
//!    of the block on both sides, but never past the midpoint of the gap to a neighbouring block
//!    (nor the sequence ends); then grown period by period while the motion beyond continues the
//!    territory's own movement and repeats it ([`grow_territory`]; the network often covers only
//!    part of a periodic stretch it under-detects).
//! 2. On the territory: the prepared pose signal (T x 2J) is smoothed (Gaussian, sigma 2 frames)
//!    and centred; its first principal component (power iteration on the 2J x 2J covariance) is
//!    the 1D movement signal; the period P comes from its multi-dimensional autocorrelation
//!    ([`crate::periodicity_period`]).
//! 3. Peaks: local maxima that rise more than `prominence` x (90th - 10th percentile) above the
//!    lowest value within +-P frames; maxima closer than `merge` x P keep the higher. Counted on
//!    the component and on its negation (which extremum is the rest pose is unknown): n
//!    repetitions from rest to rest show n far-pose extrema and n + 1 rest-pose ones, so the
//!    count is the smaller of the two.
//! 4. When that count is at least `min_count` and at least `factor` x the block's CTC count, the
//!    block takes it; its repetitions run between consecutive rest extrema (when there are
//!    count + 1 of them), else from midpoint to midpoint around the far extrema (the ends
//!    extended by half the median spacing). Concept and score (the mean score of the block's CTC
//!    tokens) stay.
//! 5. A sequence with no decoded token at all is one territory; if it is periodic (count >=
//!    `min_count`, autocorrelation at the period >= `min_periodicity`), it becomes one block of
//!    the concept with the largest summed posterior, score = that concept's mean posterior.
//!
//! 6. **Phase step** (models with a learnt phase counter, [`crate::phase`]): a block whose count
//!    the phase counter exceeds by at least `phase_min_ratio` (1.5x) takes round((count + phase
//!    count) / 2), the phase count taken over the whole sequence for a one-block description and
//!    over the block's territory otherwise; its repetitions are then a uniform split in phase of
//!    the active frames. A phase count below the block's count changes nothing
//!    (`phase_raise_only`).
//!
//! Every step keeps the network's own counts unless it clearly missed repetitions: they only ever
//! add repetitions.

use crate::model::Model;
use crate::pipeline::{model_features, Block, Description, Repetition};
use crate::DescribeError;
use pmc_motion::Sequence;

/// Parameters of [`refine_counts`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RefineParams {
    /// Replace a block's count when the peak count is at least this many times larger.
    pub factor: f64,
    /// Smallest peak count that may replace a CTC count.
    pub min_count: usize,
    /// Peak prominence as a fraction of the component's 10-90 percentile range.
    pub prominence: f64,
    /// Peaks closer than this fraction of the period are merged.
    pub merge: f64,
    /// Gaussian smoothing (frames) of the pose signal.
    pub sigma: f64,
    /// Autocorrelation at the period needed to create a block where the network emitted nothing.
    pub min_periodicity: f64,
    /// How far a block's territory reaches beyond its own span, in mean repetition lengths of
    /// the block (never past the midpoint of the gap to a neighbouring block).
    pub extend: f64,
    /// Blocks of fewer repetitions than this, next to another block, are absorbed into a
    /// neighbour before the peak check (0 or 1 = off, the default: at 2 the 5-fold CV measured
    /// single videos a little better, MAE 0.389 / OBO 0.384 / exercise accuracy 0.726 against
    /// 0.393 / 0.356 / 0.712, the mixes a little worse, NormED 0.542 against 0.526, and it would
    /// swallow a real single repetition between two sets).
    #[serde(default)]
    pub min_block: usize,
    /// Territory growth (see [`grow_territory`]): the next period must reach this fraction of the
    /// territory's amplitude along its principal direction and correlate at least this much with
    /// the adjacent period inside (0 = no growth). At 0.5 (the default) the 5-fold CV improved on
    /// each of seeds 0-2 (mean MAE 0.460 -> 0.452, OBO 0.333 -> 0.347, NormED 0.573 -> 0.571),
    /// synthesised `bench_pressing x6` is counted right (x3 without), the sports2d clip stays
    /// `jump_jack x2` (without the correlation test its walk-off became 2 more), and the
    /// 1800-frame benchmark goes from 34.6 to 42 ms.
    #[serde(default)]
    pub grow_amplitude: f64,
    /// Weight of the learnt phase counter's count ([`crate::phase`]) in a block's final count:
    /// round((1 - w) x block count + w x phase count); 0 = off (`pmc describe --no-phase`), and
    /// off for a model without a phase counter. At 0.5 (the default, with the three settings
    /// below) the 5-fold CV over seeds 0-2 measured mean MAE 0.452 -> 0.376, OBO 0.347 -> 0.397,
    /// mix NormED 0.571 -> 0.563, mix mAP@0.5 0.184 -> 0.179 (crate README); the synthesis round
    /// trip lost about 4 exact programs in 100 (synthesised squats are under-counted by it).
    #[serde(default)]
    pub phase_weight: f64,
    /// The phase step applies only to programs of at most this many blocks (0 = any, the
    /// default). With counts that may also be lowered, applying it to every block (over its
    /// territory) had raised the mixes' NormED (0.571 -> 0.606) and halved their mAP@0.5, so it
    /// was 1; raising only, every block measured better than one-block programs only on every
    /// 5-fold CV mean (seeds 0-2, committee: MAE 0.310 / 0.313, OBO 0.507 / 0.484, NormED 0.445 /
    /// 0.450, mAP@0.5 0.293 / 0.284; crate README).
    #[serde(default)]
    pub phase_max_blocks: usize,
    /// The phase step changes a block's count only when the phase count and the block's count
    /// differ by at least this factor (the larger over the smaller; <= 1 = always). Default 1.5;
    /// 1 and 2 measured within noise of it (mean MAE 0.379 / 0.388, OBO 0.397 / 0.384).
    #[serde(default)]
    pub phase_min_ratio: f64,
    /// For a program of one block, the phase counter counts the whole sequence instead of the
    /// block's territory (the network often covers only part of what it under-detects): mean MAE
    /// 0.376 against 0.405 over the territory (ratio 1.5, seeds 0-2).
    #[serde(default)]
    pub phase_whole_sequence: bool,
    /// The phase step may only raise a block's count, never lower it (default true). The failure
    /// it corrects is the network's under-detection; the phase counter itself under-counts long
    /// runs of fast repetitions (15 for stu3_31's 92 jumping jacks, which the network counts 82-92).
    /// 5-fold CV, seeds 0-2, committee, one-block programs: mean MAE 0.324 -> 0.313, OBO 0.438 ->
    /// 0.484, mixes unchanged (crate README).
    #[serde(default)]
    pub phase_raise_only: bool,
    /// A description the network left empty, on a sequence not periodic enough for step 5, takes
    /// one block from the phase counter's count of the whole sequence when that is >= 1 (see
    /// `fill_from_phase`). Off by default: it lowered the 5-fold CV MAE (0.313 -> 0.304 with
    /// one-block raising) but described a person standing still, with 0.5 px keypoint noise, as
    /// `bench_pressing x6`, and 8 of the 10 DeepMimic clips left empty without it (all but
    /// backflip and walk) as exercises.
    #[serde(default)]
    pub phase_fill_empty: bool,
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams { factor: 2.0, min_count: 2, prominence: 0.4, merge: 0.5, sigma: 2.0, min_periodicity: 0.3, extend: 1.0, min_block: 0, grow_amplitude: 0.5, phase_weight: 0.5, phase_max_blocks: 0, phase_min_ratio: 1.5, phase_whole_sequence: true, phase_raise_only: true, phase_fill_empty: false }
    }
}

/// Peak analysis of a stretch of motion.
#[derive(Clone, Debug, PartialEq)]
pub struct PeakCount {
    /// The smaller of the peak counts of the component and of its negation.
    pub count: usize,
    /// Frames (relative to the stretch) of the extrema the repetitions are placed by.
    pub extrema: Vec<usize>,
    /// Whether `extrema` are the count + 1 rest poses bounding the repetitions (else the count
    /// far poses, one inside each repetition).
    pub bounded: bool,
    /// Period in frames.
    pub period: usize,
    /// Normalised autocorrelation at the period.
    pub periodicity: f64,
}

/// Gaussian smoothing along time of a T x D row-major signal, then mean removal per dimension.
pub(crate) fn smooth_centre(frames: &[f32], d: usize, sigma: f64) -> Vec<f64> {
    let t = frames.len() / d;
    let mut x = smooth_signal(frames, d, sigma);
    for k in 0..d {
        let m = (0..t).map(|i| x[i * d + k]).sum::<f64>() / t.max(1) as f64;
        for i in 0..t {
            x[i * d + k] -= m;
        }
    }
    x
}

/// Gaussian smoothing along time of a T x D row-major signal (the kernel renormalised at the
/// ends), without mean removal.
pub(crate) fn smooth_signal(frames: &[f32], d: usize, sigma: f64) -> Vec<f64> {
    let t = frames.len() / d;
    let r = (3.0 * sigma).ceil().max(1.0) as usize;
    let w: Vec<f64> = (0..=2 * r).map(|k| (-((k as f64 - r as f64).powi(2)) / (2.0 * sigma * sigma).max(1e-9)).exp()).collect();
    let mut x = vec![0.0f64; t * d];
    smooth_kernel(frames, d, &w, &mut x);
    x
}

/// Per output frame: the kernel weights `w` (centred) of the frames inside the sequence, summed
/// in window order, and per coordinate the weighted sum in the same order (the coordinates in
/// the inner loop, so it vectorises; every sum adds the same terms in the same order as a
/// per-coordinate loop would).
#[inline(always)]
fn smooth_kernel_body(frames: &[f32], d: usize, w: &[f64], x: &mut [f64]) {
    let t = frames.len() / d;
    let r = w.len() / 2;
    let mut acc = vec![0.0f64; d];
    for i in 0..t {
        acc.iter_mut().for_each(|a| *a = 0.0);
        let mut ws = 0.0;
        for (o, &wk) in w.iter().enumerate() {
            let j = i as i64 + o as i64 - r as i64;
            if j < 0 || j as usize >= t {
                continue;
            }
            let row = &frames[j as usize * d..(j as usize + 1) * d];
            for (a, &f) in acc.iter_mut().zip(row) {
                *a += wk * f as f64;
            }
            ws += wk;
        }
        for (o, a) in x[i * d..(i + 1) * d].iter_mut().zip(&acc) {
            *o = a / ws;
        }
    }
}

crate::avx2_dispatch!(fn smooth_kernel / smooth_kernel_avx2 = smooth_kernel_body(frames: &[f32], d: usize, w: &[f64], x: &mut [f64]) -> ());

/// First principal component scores of a centred T x D signal (power iteration from a fixed
/// start, so deterministic).
fn first_component(x: &[f64], d: usize) -> Vec<f64> {
    let t = x.len() / d;
    let w = first_direction(x, d);
    (0..t).map(|i| (0..d).map(|k| x[i * d + k] * w[k]).sum()).collect()
}

/// Adds the outer product of every row of the row-major `x` (rows of `d`) to `c` (d x d), row
/// after row (each entry's sum in row order).
#[inline(always)]
fn covariance_body(x: &[f64], d: usize, c: &mut [f64]) {
    for row in x.chunks_exact(d) {
        for (a, ca) in c.chunks_exact_mut(d).enumerate() {
            let ra = row[a];
            for (cb, rb) in ca.iter_mut().zip(row) {
                *cb += ra * rb;
            }
        }
    }
}

crate::avx2_dispatch!(fn covariance / covariance_avx2 = covariance_body(x: &[f64], d: usize, c: &mut [f64]) -> ());

/// Unit direction of the first principal component of a centred T x D signal.
fn first_direction(x: &[f64], d: usize) -> Vec<f64> {
    let t = x.len() / d;
    let mut c = vec![0.0f64; d * d];
    covariance(&x[..t * d], d, &mut c);
    let mut w = vec![1.0f64 / (d as f64).sqrt(); d];
    for _ in 0..100 {
        let mut n: Vec<f64> = (0..d).map(|a| (0..d).map(|b| c[a * d + b] * w[b]).sum()).collect();
        let norm = n.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 1e-12 {
            break;
        }
        n.iter_mut().for_each(|v| *v /= norm);
        let delta: f64 = n.iter().zip(&w).map(|(a, b)| (a - b).abs()).sum();
        w = n;
        if delta < 1e-10 {
            break;
        }
    }
    w
}

/// Frames [a, b) of a sequence as a row-major (b - a) x 2J signal.
pub(crate) fn flat_frames(seq: &Sequence, a: usize, b: usize) -> Vec<f32> {
    (a..b).flat_map(|t| seq.frame(t).iter().flat_map(|q| [q[0] as f32, q[1] as f32])).collect()
}

/// Grows a territory [lo, hi) period by period (within [lo_n, hi_n)) while the motion next to it
/// continues the territory's own movement: projected on the territory's first principal
/// direction (about the territory's mean pose), the next period's 10-90 percentile range must
/// reach `p.grow_amplitude` of the territory's, and the next period must repeat the adjacent
/// period inside (normalised correlation about the mean pose >= `p.grow_amplitude`). The network often covers only part of a
/// periodic stretch it under-detects; another movement (walking off) has little amplitude along
/// the exercise's direction and stops the growth.
pub fn grow_territory(seq: &Sequence, lo: usize, hi: usize, lo_n: usize, hi_n: usize, p: &RefineParams) -> (usize, usize) {
    let hi_n = hi_n.min(seq.num_frames());
    if p.grow_amplitude <= 0.0 || hi < lo + 16 || hi > hi_n || lo < lo_n {
        return (lo, hi);
    }
    let d = seq.num_joints() * 2;
    // Smoothed signal over the whole reachable range, once.
    let all = smooth_centre(&flat_frames(seq, lo_n, hi_n), d, p.sigma);
    let row = |t: usize| &all[(t - lo_n) * d..(t - lo_n + 1) * d];
    let mean: Vec<f64> = (0..d).map(|k| (lo..hi).map(|t| row(t)[k]).sum::<f64>() / (hi - lo) as f64).collect();
    let centred: Vec<f64> = (lo..hi).flat_map(|t| row(t).iter().zip(&mean).map(|(a, m)| a - m).collect::<Vec<_>>()).collect();
    let Some((period, _)) = crate::periodicity_period(&centred, d, 8) else { return (lo, hi) };
    let w = first_direction(&centred, d);
    let proj = |t: usize| -> f64 { row(t).iter().zip(&mean).zip(&w).map(|((a, m), w)| (a - m) * w).sum() };
    let range = |a: usize, b: usize| -> f64 {
        let v: Vec<f64> = (a..b).map(proj).collect();
        percentile(&v, 0.9) - percentile(&v, 0.1)
    };
    // Normalised correlation (about the territory's mean pose) of frames [a, b) with the same
    // number of frames from `c`: does the candidate period repeat its neighbour inside?
    let repeat = |a: usize, b: usize, c: usize| -> f64 {
        let (mut s, mut e1, mut e2) = (0.0, 0.0, 0.0);
        for k in 0..b - a {
            let (x, y) = (row(a + k), row(c + k));
            for i in 0..d {
                let (u, v) = (x[i] - mean[i], y[i] - mean[i]);
                s += u * v;
                e1 += u * u;
                e2 += v * v;
            }
        }
        s / (e1 * e2).sqrt().max(1e-12)
    };
    let amp = range(lo, hi);
    if amp <= 1e-9 {
        return (lo, hi);
    }
    let (mut a, mut b) = (lo, hi);
    while a > lo_n {
        let na = a.saturating_sub(period).max(lo_n);
        if a - na < period / 2 || range(na, a) < p.grow_amplitude * amp || repeat(na, a, na + period) < p.grow_amplitude {
            break;
        }
        a = na;
    }
    while b < hi_n {
        let nb = (b + period).min(hi_n);
        if nb - b < period / 2 || range(b, nb) < p.grow_amplitude * amp || repeat(b, nb, b - period) < p.grow_amplitude {
            break;
        }
        b = nb;
    }
    (a, b)
}

fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[((s.len() - 1) as f64 * q).round() as usize]
}

/// Prominent local maxima of `sig`, merged within `min_gap` frames (the higher one kept).
fn peaks(sig: &[f64], period: usize, prominence: f64, min_gap: usize) -> Vec<usize> {
    let amp = percentile(sig, 0.9) - percentile(sig, 0.1);
    let mut idx: Vec<usize> = Vec::new();
    if amp <= 1e-9 || sig.len() < 3 {
        return idx;
    }
    for t in 1..sig.len() - 1 {
        if sig[t] >= sig[t - 1] && sig[t] > sig[t + 1] {
            let lo = sig[t.saturating_sub(period)..(t + period + 1).min(sig.len())].iter().cloned().fold(f64::INFINITY, f64::min);
            if sig[t] - lo > prominence * amp {
                match idx.last_mut() {
                    Some(last) if t - *last < min_gap => {
                        if sig[t] > sig[*last] {
                            *last = t;
                        }
                    }
                    _ => idx.push(t),
                }
            }
        }
    }
    idx
}

/// Peak count of frames [a, b) of a prepared sequence; `None` for a stretch too short to have a
/// period (under 16 frames) or without one.
pub fn peak_count(seq: &Sequence, a: usize, b: usize, p: &RefineParams) -> Option<PeakCount> {
    let b = b.min(seq.num_frames());
    if b < a + 16 {
        return None;
    }
    let d = seq.num_joints() * 2;
    let x = smooth_centre(&flat_frames(seq, a, b), d, p.sigma);
    let (period, periodicity) = crate::periodicity_period(&x, d, 8)?;
    let pc = first_component(&x, d);
    let gap = ((p.merge * period as f64) as usize).max(2);
    let up = peaks(&pc, period, p.prominence, gap);
    let neg: Vec<f64> = pc.iter().map(|v| -v).collect();
    let down = peaks(&neg, period, p.prominence, gap);
    // n repetitions from rest to rest show n extrema of one sign (the far pose) and n + 1 of the
    // other (the rest pose): the count is the smaller number; the repetitions run between
    // consecutive rest extrema when the other sign has exactly one more, else around the far ones.
    let (few, many) = if up.len() <= down.len() { (up, down) } else { (down, up) };
    let count = few.len();
    let (extrema, bounded) = if many.len() == count + 1 && count > 0 { (many, true) } else { (few, false) };
    Some(PeakCount { count, extrema, bounded, period, periodicity })
}

/// Repetition spans (relative frames): between consecutive bounding extrema, or around inner
/// extrema (midpoints between consecutive ones, the ends extended by half the median spacing),
/// clamped to [0, len).
fn spans(pc: &PeakCount, len: usize) -> Vec<(usize, usize)> {
    if pc.bounded {
        return pc.extrema.windows(2).map(|w| (w[0], w[1].min(len))).filter(|w| w.1 > w.0).collect();
    }
    spans_from_extrema(&pc.extrema, len)
}

fn spans_from_extrema(ext: &[usize], len: usize) -> Vec<(usize, usize)> {
    if ext.is_empty() {
        return Vec::new();
    }
    let mut gaps: Vec<usize> = ext.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_unstable();
    let half = gaps.get(gaps.len() / 2).map_or(len / 2, |g| g / 2);
    let mut cuts = vec![ext[0].saturating_sub(half)];
    for w in ext.windows(2) {
        cuts.push((w[0] + w[1]) / 2);
    }
    cuts.push((ext[ext.len() - 1] + half).min(len));
    for k in 1..cuts.len() {
        if cuts[k] <= cuts[k - 1] {
            cuts[k] = cuts[k - 1] + 1;
        }
    }
    cuts.windows(2).map(|w| (w[0], w[1])).collect()
}

/// Describes the units of a prepared sequence `seq`: CTC decoding and alignment
/// ([`crate::pipeline::describe_units`]), then the count refinement unless `refine` is `None`.
/// The one path of `pmc describe`, the cross-validation and the benchmark.
pub fn describe_refined(
    model: &Model,
    units: &[crate::features::Unit],
    seq: &Sequence,
    name: &str,
    beam: usize,
    refine: Option<&RefineParams>,
) -> Result<Description, DescribeError> {
    if model.voters().is_empty() {
        return describe_refined_single(model, units, seq, name, beam, refine);
    }
    // A committee: every member describes the same units; the medoid description is kept.
    // Phase-counter input windows, grown territories and peak counts depend on the sequence and
    // the settings only, so the members share them.
    let memo = SharedWork::default();
    let mut all = std::iter::once(model)
        .chain(model.voters())
        .map(|m| describe_one(m, units, seq, name, beam, refine, &memo))
        .collect::<Result<Vec<_>, _>>()?;
    let k = medoid(&all.iter().map(|d| d.tokens()).collect::<Vec<_>>());
    Ok(all.swap_remove(k))
}

/// One model's description: its network's decoding, then its refinement (shared work from `memo`).
fn describe_one(
    model: &Model,
    units: &[crate::features::Unit],
    seq: &Sequence,
    name: &str,
    beam: usize,
    refine: Option<&RefineParams>,
    memo: &SharedWork,
) -> Result<Description, DescribeError> {
    let d = crate::pipeline::describe_units(model, units, name, seq.num_frames(), beam)?;
    match refine {
        Some(p) => refine_counts_with(model, units, seq, d, p, memo),
        None => Ok(d),
    }
}

/// [`describe_refined`] with `model`'s own network and phase counter only (a committee's first
/// member; its voters are ignored).
pub fn describe_refined_single(
    model: &Model,
    units: &[crate::features::Unit],
    seq: &Sequence,
    name: &str,
    beam: usize,
    refine: Option<&RefineParams>,
) -> Result<Description, DescribeError> {
    describe_one(model, units, seq, name, beam, refine, &SharedWork::default())
}

/// The index of the medoid of token sequences: the one with the smallest summed edit distance
/// to all the others (ties: the earliest). For one-concept descriptions of one exercise this is
/// the median count; a concept most members agree on wins over a count. 0 for an empty slice.
pub fn medoid<T: PartialEq>(seqs: &[Vec<T>]) -> usize {
    let cost = |i: usize| -> usize { seqs.iter().map(|b| crate::metrics::edit_distance(&seqs[i], b)).sum() };
    (0..seqs.len()).min_by_key(|&i| (cost(i), i)).unwrap_or(0)
}

/// One setting's phase-counter input windows: (offsets, sigma's bits, the windows).
type PhaseWindows = (Vec<i32>, u64, std::rc::Rc<Vec<f32>>);

/// Work the members of a committee share on one sequence under one [`RefineParams`]:
/// phase-counter input windows (once per setting: offsets, sigma), grown territories and peak
/// counts (once per stretch). Each entry is a pure function of its key, the sequence and the
/// parameters, so sharing changes no result.
#[derive(Default)]
struct SharedWork {
    windows: std::cell::RefCell<Vec<PhaseWindows>>,
    grown: std::cell::RefCell<std::collections::HashMap<[usize; 4], (usize, usize)>>,
    peaks: std::cell::RefCell<std::collections::HashMap<(usize, usize), Option<PeakCount>>>,
}

impl SharedWork {
    /// [`grow_territory`], memoised.
    fn grow(&self, seq: &Sequence, lo: usize, hi: usize, lo_n: usize, hi_n: usize, p: &RefineParams) -> (usize, usize) {
        *self.grown.borrow_mut().entry([lo, hi, lo_n, hi_n]).or_insert_with(|| grow_territory(seq, lo, hi, lo_n, hi_n, p))
    }

    /// [`peak_count`], memoised.
    fn peaks(&self, seq: &Sequence, a: usize, b: usize, p: &RefineParams) -> Option<PeakCount> {
        self.peaks.borrow_mut().entry((a, b)).or_insert_with(|| peak_count(seq, a, b, p)).clone()
    }

    /// [`crate::phase::window_features`] of `seq` under `c`'s offsets and sigma, memoised.
    fn phase_windows(&self, seq: &Sequence, c: &crate::phase::PhaseConfig) -> std::rc::Rc<Vec<f32>> {
        let mut v = self.windows.borrow_mut();
        if let Some((_, _, f)) = v.iter().find(|(o, s, _)| o == &c.offsets && *s == c.sigma.to_bits()) {
            return f.clone();
        }
        let f = std::rc::Rc::new(crate::phase::window_features(seq, c));
        v.push((c.offsets.clone(), c.sigma.to_bits(), f.clone()));
        f
    }
}

/// Applies the refinement to a CTC description of `seq` (the prepared sequence the units came
/// from; `units` are its units, used only when the network emitted nothing).
pub fn refine_counts(
    model: &Model,
    units: &[crate::features::Unit],
    seq: &Sequence,
    desc: Description,
    p: &RefineParams,
) -> Result<Description, DescribeError> {
    refine_counts_with(model, units, seq, desc, p, &SharedWork::default())
}

fn refine_counts_with(
    model: &Model,
    units: &[crate::features::Unit],
    seq: &Sequence,
    desc: Description,
    p: &RefineParams,
    memo: &SharedWork,
) -> Result<Description, DescribeError> {
    let t_n = seq.num_frames();
    if desc.program.is_empty() {
        if units.is_empty() {
            return Ok(desc);
        }
        let pc = memo.peaks(seq, 0, t_n, p).filter(|pc| pc.count >= p.min_count && pc.periodicity >= p.min_periodicity);
        let Some(pc) = pc else { return fill_from_phase(model, units, seq, desc, p, memo) };
        let Some((concept, score)) = posterior_concept(model, units)? else { return Ok(desc) };
        let reps: Vec<Repetition> =
            spans(&pc, t_n).into_iter().map(|(s, e)| Repetition { start_frame: s, end_frame: e, score }).collect();
        let Some(block) = Block::from_repetitions(concept, reps) else { return Ok(desc) };
        let program = phase_adjust(model, seq, vec![(block, (0, t_n))], p, memo)?;
        return Ok(Description { program, ..desc });
    }
    let desc = Description { program: absorb_short_blocks(desc.program, p.min_block), ..desc };
    let n = desc.program.len();
    let mut out: Vec<(Block, (usize, usize))> = Vec::with_capacity(n);
    for i in 0..n {
        let b = &desc.program[i];
        let lo_n = if i == 0 { 0 } else { (desc.program[i - 1].end_frame + b.start_frame) / 2 };
        let hi_n = if i + 1 == n { t_n } else { (b.end_frame + desc.program[i + 1].start_frame) / 2 };
        let ext = (p.extend * (b.end_frame - b.start_frame) as f64 / b.count.max(1) as f64).min(t_n as f64) as usize;
        let (lo, hi) = (b.start_frame.saturating_sub(ext).max(lo_n), (b.end_frame + ext).min(hi_n));
        let (lo, hi) = memo.grow(seq, lo, hi, lo_n, hi_n, p);
        let pc = memo.peaks(seq, lo, hi, p);
        match pc {
            Some(pc) if pc.count >= p.min_count && pc.count as f64 >= p.factor * b.count as f64 => {
                let score = b.repetitions.iter().map(|r| r.score).sum::<f64>() / b.repetitions.len().max(1) as f64;
                let reps: Vec<Repetition> = spans(&pc, hi - lo)
                    .into_iter()
                    .map(|(s, e)| Repetition { start_frame: lo + s, end_frame: lo + e, score })
                    .collect();
                let block = Block::from_repetitions(b.concept.clone(), reps).unwrap_or_else(|| b.clone());
                out.push((block, (lo, hi)));
            }
            _ => out.push((b.clone(), (lo, hi))),
        }
    }
    let program = phase_adjust(model, seq, out, p, memo)?;
    Ok(Description { program, ..desc })
}

/// The concept with the largest summed (non-blank) posterior over the network's outputs for
/// `units`, and its mean posterior (the score of repetitions the network did not decode).
fn posterior_concept(model: &Model, units: &[crate::features::Unit]) -> Result<Option<(String, f64)>, DescribeError> {
    let f = model_features(model, units)?;
    let (z, t, v) = model.logits(&f)?;
    let lp = crate::ctc::log_softmax(&z, t, v);
    let mut mass = vec![0.0f64; v];
    for row in lp.chunks(v) {
        for (c, x) in row.iter().enumerate().skip(1) {
            mass[c] += x.exp();
        }
    }
    let Some((best, m)) = mass.iter().enumerate().skip(1).max_by(|a, b| a.1.total_cmp(b.1)) else { return Ok(None) };
    Ok(Some((model.config.concepts.get(best - 1).cloned().unwrap_or_default(), m / t.max(1) as f64)))
}

/// Step 5's fallback when the pose signal is not periodic enough (`p.phase_fill_empty`): a
/// description the network left empty becomes one block of [`posterior_concept`] when the phase
/// counter counts at least one repetition (rounded) over the whole sequence; its repetitions
/// split the active frames uniformly in phase. Otherwise `desc` stays empty.
fn fill_from_phase(model: &Model, units: &[crate::features::Unit], seq: &Sequence, desc: Description, p: &RefineParams, memo: &SharedWork) -> Result<Description, DescribeError> {
    let ph = match model.phase() {
        Some(ph) if p.phase_fill_empty && p.phase_weight > 0.0 => ph,
        _ => return Ok(desc),
    };
    let pred = ph.predict_windows(seq, &memo.phase_windows(seq, &ph.config))?;
    let (active, cum, total) = crate::phase::phase_count(&pred, 0, pred.len(), ph.config.threshold);
    let n = total.round() as usize;
    if n == 0 || active.len() < n {
        return Ok(desc);
    }
    let Some((concept, score)) = posterior_concept(model, units)? else { return Ok(desc) };
    let reps: Vec<Repetition> = crate::phase::phase_spans(&active, &cum, total, n)
        .into_iter()
        .map(|(s, e)| Repetition { start_frame: s, end_frame: e, score })
        .collect();
    let Some(block) = Block::from_repetitions(concept, reps) else { return Ok(desc) };
    Ok(Description { program: vec![block], ..desc })
}

/// The phase step of the refinement: each block's count becomes round((1 - w) x its count + w x
/// the phase counter's count of its territory) (w = `p.phase_weight`, at least 1 repetition); a
/// block whose count changes gets its repetitions from a uniform split of the territory's
/// active frames in phase ([`crate::phase::phase_spans`]). Without a phase counter, or at w = 0,
/// the blocks are returned as they are.
fn phase_adjust(model: &Model, seq: &Sequence, blocks: Vec<(Block, (usize, usize))>, p: &RefineParams, memo: &SharedWork) -> Result<Vec<Block>, DescribeError> {
    let w = p.phase_weight;
    let ph = match model.phase() {
        Some(ph) if w > 0.0 && !blocks.is_empty() && (p.phase_max_blocks == 0 || blocks.len() <= p.phase_max_blocks) => ph,
        _ => return Ok(blocks.into_iter().map(|(b, _)| b).collect()),
    };
    let pred = ph.predict_windows(seq, &memo.phase_windows(seq, &ph.config))?;
    let whole = p.phase_whole_sequence && blocks.len() == 1;
    let mut out = Vec::with_capacity(blocks.len());
    for (b, (lo, hi)) in blocks {
        let (lo, hi) = if whole { (0, pred.len()) } else { (lo, hi) };
        let (active, cum, total) = crate::phase::phase_count(&pred, lo, hi, ph.config.threshold);
        let n = (((1.0 - w) * b.count as f64 + w * total).round() as usize).max(1);
        let ratio = (b.count as f64).max(total) / (b.count as f64).min(total).max(1e-9);
        if n == b.count || (p.phase_raise_only && n < b.count) || active.len() < n || (p.phase_min_ratio > 1.0 && ratio < p.phase_min_ratio) {
            out.push(b);
            continue;
        }
        let score = b.repetitions.iter().map(|r| r.score).sum::<f64>() / b.repetitions.len().max(1) as f64;
        let reps: Vec<Repetition> = crate::phase::phase_spans(&active, &cum, total, n)
            .into_iter()
            .map(|(s, e)| Repetition { start_frame: s, end_frame: e, score })
            .collect();
        // phase_spans gives n >= 1 spans here (active.len() >= n); an empty split keeps the block.
        out.push(Block::from_repetitions(b.concept.clone(), reps).unwrap_or(b));
    }
    Ok(out)
}

/// Absorbs every block of fewer than `min_reps` repetitions that has a neighbouring block: its
/// repetitions take the concept of the neighbour (the one on both sides when they agree, else the
/// one with more repetitions, the earlier on a tie) and adjacent blocks of one concept merge. A
/// program of one block is left as it is.
pub fn absorb_short_blocks(mut program: Vec<Block>, min_reps: usize) -> Vec<Block> {
    loop {
        if program.len() < 2 {
            return program;
        }
        let Some(i) = (0..program.len()).filter(|&i| program[i].count < min_reps).min_by_key(|&i| (program[i].count, i)) else {
            return program;
        };
        let prev = i.checked_sub(1).map(|k| &program[k]);
        let next = program.get(i + 1);
        let target = match (prev, next) {
            (Some(a), Some(b)) if a.concept == b.concept => a.concept.clone(),
            (Some(a), Some(b)) => if b.count > a.count { b.concept.clone() } else { a.concept.clone() },
            (Some(a), None) => a.concept.clone(),
            (None, Some(b)) => b.concept.clone(),
            (None, None) => return program,
        };
        program[i].concept = target;
        // Merge runs of adjacent blocks of the same concept.
        let mut merged: Vec<Block> = Vec::with_capacity(program.len());
        for b in program {
            match merged.last_mut() {
                Some(m) if m.concept == b.concept => {
                    m.repetitions.extend(b.repetitions);
                    m.count = m.repetitions.len();
                    m.end_frame = b.end_frame.max(m.end_frame);
                }
                _ => merged.push(b),
            }
        }
        program = merged;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmc_motion::{CoordSpace, Layout};

    fn sine_seq(t_n: usize, period: f64, amp: f64) -> Sequence {
        let j = Layout::Common13.num_joints();
        let mut xy = Vec::new();
        for t in 0..t_n {
            let s = (t as f64 * std::f64::consts::TAU / period).sin();
            for k in 0..j {
                xy.push([200.0 + 10.0 * k as f64, 100.0 + 20.0 * k as f64 + amp * s * (k % 3) as f64]);
            }
        }
        Sequence::from_positions(Layout::Common13, xy, CoordSpace::Canonical).unwrap()
    }

    #[test]
    fn peaks_count_a_periodic_signal() {
        let s = sine_seq(600, 60.0, 30.0);
        let pc = peak_count(&s, 0, 600, &RefineParams::default()).unwrap();
        assert_eq!(pc.count, 10);
        assert!((pc.period as i64 - 60).abs() <= 2, "period {}", pc.period);
        let spans = spans(&pc, 600);
        assert_eq!(spans.len(), pc.count);
        assert!(spans.windows(2).all(|w| w[0].1 == w[1].0));
    }

    fn tiny_model() -> Model {
        use crate::features::{FeatureNorm, DIM};
        use crate::model::{Context, InputKind, ModelConfig};
        let norm = FeatureNorm { mean: vec![0.0; DIM], std: vec![1.0; DIM] };
        let cfg = ModelConfig::new(vec!["a".into(), "b".into()], 3, 8, Context::Conv, InputKind::Primitives, norm)
            .with_extract(&pmc_primitives::ExtractParams::default());
        Model::init(cfg, 0).unwrap()
    }

    fn block(concept: &str, spans: &[(usize, usize)]) -> Block {
        Block {
            concept: concept.into(),
            count: spans.len(),
            start_frame: spans[0].0,
            end_frame: spans[spans.len() - 1].1,
            repetitions: spans.iter().map(|&(s, e)| Repetition { start_frame: s, end_frame: e, score: 0.5 }).collect(),
        }
    }

    #[test]
    fn an_under_detected_block_takes_the_peak_count_and_a_right_one_stays() {
        // 10 cycles of 60 frames; the network found 2 repetitions spread over the whole stretch.
        let s = sine_seq(600, 60.0, 30.0);
        let m = tiny_model();
        let p = RefineParams::default();
        let d = Description { name: "t".into(), num_frames: 600, program: vec![block("a", &[(0, 300), (300, 600)])] };
        let r = refine_counts(&m, &[], &s, d, &p).unwrap();
        assert_eq!(r.program.len(), 1);
        let b = &r.program[0];
        assert_eq!(b.concept, "a");
        assert!((9..=10).contains(&b.count), "count {}", b.count);
        assert_eq!(b.count, b.repetitions.len());
        assert!(b.repetitions.windows(2).all(|w| w[0].end_frame <= w[1].start_frame && w[0].start_frame < w[0].end_frame));
        assert!(b.repetitions.iter().all(|x| x.score == 0.5));
        // A block whose count is within a factor 2 of the peaks is left exactly as it was.
        let spans: Vec<(usize, usize)> = (0..6).map(|i| (i * 100, i * 100 + 100)).collect();
        let d = Description { name: "t".into(), num_frames: 600, program: vec![block("a", &spans)] };
        let r = refine_counts(&m, &[], &s, d.clone(), &p).unwrap();
        assert_eq!(r, d);
        // Still motion: nothing to refine, nothing created.
        let still = sine_seq(600, 60.0, 0.0);
        let empty = Description { name: "t".into(), num_frames: 600, program: vec![] };
        assert_eq!(refine_counts(&m, &[], &still, empty.clone(), &p).unwrap(), empty);
    }

    #[test]
    fn short_blocks_are_absorbed_into_their_neighbours() {
        let prog = vec![
            block("a", &[(0, 10), (10, 20), (20, 30)]),
            block("b", &[(30, 40)]),
            block("a", &[(40, 50), (50, 60)]),
            block("c", &[(60, 70), (70, 80), (80, 90), (90, 100)]),
            block("b", &[(100, 110)]),
        ];
        let out = absorb_short_blocks(prog, 2);
        let summary: Vec<(String, usize, usize, usize)> = out.iter().map(|b| (b.concept.clone(), b.count, b.start_frame, b.end_frame)).collect();
        assert_eq!(summary, vec![("a".into(), 6, 0, 60), ("c".into(), 5, 60, 110)]);
        assert!(out.iter().all(|b| b.count == b.repetitions.len()));
        // One block alone stays, whatever its count; min 0 or 1 changes nothing.
        let one = vec![block("b", &[(0, 10)])];
        assert_eq!(absorb_short_blocks(one.clone(), 2), one);
        let two = vec![block("a", &[(0, 10)]), block("b", &[(10, 20)])];
        assert_eq!(absorb_short_blocks(two.clone(), 1), two);
        // Two single-repetition blocks: the first takes its only neighbour's concept.
        let out = absorb_short_blocks(two, 2);
        assert_eq!(out.len(), 1);
        assert_eq!((out[0].concept.as_str(), out[0].count), ("b", 2));
    }

    #[test]
    fn territory_grows_over_the_same_movement_and_stops_at_another() {
        // 10 cycles of 60 frames, then 200 frames of a different movement (other joints).
        let j = Layout::Common13.num_joints();
        let mut xy = Vec::new();
        for t in 0..800 {
            let s = (t as f64 * std::f64::consts::TAU / 60.0).sin();
            for k in 0..j {
                let (a, b) = if t < 600 { (if k % 3 == 1 { 30.0 * s } else { 0.0 }, 0.0) } else { (0.0, if k % 3 == 2 { 30.0 * s } else { 0.0 }) };
                xy.push([200.0 + 10.0 * k as f64 + b, 100.0 + 20.0 * k as f64 + a]);
            }
        }
        let seq = Sequence::from_positions(Layout::Common13, xy, CoordSpace::Canonical).unwrap();
        let p = RefineParams { grow_amplitude: 0.5, ..RefineParams::default() };
        let (a, b) = grow_territory(&seq, 240, 420, 0, 800, &p);
        assert!(a <= 60, "grew left to {a}");
        assert!((570..=640).contains(&b), "grew right to {b}, must stop near 600");
        // Off: the territory stays.
        let off = RefineParams { grow_amplitude: 0.0, ..p };
        assert_eq!(grow_territory(&seq, 240, 420, 0, 800, &off), (240, 420));
    }

    #[test]
    fn too_short_or_still_gives_none() {
        let s = sine_seq(10, 60.0, 30.0);
        assert!(peak_count(&s, 0, 10, &RefineParams::default()).is_none());
        let still = sine_seq(300, 60.0, 0.0);
        assert!(peak_count(&still, 0, 300, &RefineParams::default()).map_or(true, |p| p.count == 0));
    }
}
