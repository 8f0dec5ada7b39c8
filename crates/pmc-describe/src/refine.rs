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
//!    ([`crate::signal::periodicity_period`]).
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
//! 6. **Phase step** (models with a learnt phase counter, [`crate::phase`]): a block whose count
//!    the phase counter exceeds by at least `phase_min_ratio` (1.5x) takes round((count + phase
//!    count) / 2), the phase count taken over the whole sequence for a one-block description and
//!    over the block's territory otherwise; its repetitions are then a uniform split in phase of
//!    the active frames. A phase count below the block's count changes nothing: the phase counter
//!    under-counts long runs of fast repetitions, the failure it corrects is the network's
//!    under-detection.
//!
//! Every step keeps the network's own counts unless it clearly missed repetitions: they only ever
//! add repetitions.

use crate::description::{Block, Description, Repetition};
use crate::model::Model;
use crate::signal::{first_component, first_direction, flat_frames, peaks, percentile, periodicity_period, smooth_centre};
use crate::DescribeError;
use pmc_motion::Sequence;

/// Parameters of [`refine_counts`].
#[derive(Clone, Debug, PartialEq)]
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
    /// Territory growth (see [`grow_territory`]): the next period must reach this fraction of the
    /// territory's amplitude along its principal direction and correlate at least this much with
    /// the adjacent period inside (0 = no growth).
    pub grow_amplitude: f64,
    /// Weight of the learnt phase counter's count ([`crate::phase`]) in a block's raised count:
    /// round((1 - w) x block count + w x phase count); 0 = no phase step (`pmc describe
    /// --no-phase`, and always for a model without a phase counter).
    pub phase_weight: f64,
    /// The phase step changes a block's count only when the phase count exceeds it by at least
    /// this factor (<= 1 = whenever it is larger).
    pub phase_min_ratio: f64,
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams { factor: 2.0, min_count: 2, prominence: 0.4, merge: 0.5, sigma: 2.0, min_periodicity: 0.3, extend: 1.0, grow_amplitude: 0.5, phase_weight: 0.5, phase_min_ratio: 1.5 }
    }
}

/// Peak analysis of a stretch of motion.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PeakCount {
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


/// Grows a territory [lo, hi) period by period (within [lo_n, hi_n)) while the motion next to it
/// continues the territory's own movement: projected on the territory's first principal
/// direction (about the territory's mean pose), the next period's 10-90 percentile range must
/// reach `p.grow_amplitude` of the territory's, and the next period must repeat the adjacent
/// period inside (normalised correlation about the mean pose >= `p.grow_amplitude`). The network often covers only part of a
/// periodic stretch it under-detects; another movement (walking off) has little amplitude along
/// the exercise's direction and stops the growth.
pub(crate) fn grow_territory(seq: &Sequence, lo: usize, hi: usize, lo_n: usize, hi_n: usize, p: &RefineParams) -> (usize, usize) {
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
    let Some((period, _)) = periodicity_period(&centred, d, 8) else { return (lo, hi) };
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

/// Peak count of frames [a, b) of a prepared sequence; `None` for a stretch too short to have a
/// period (under 16 frames) or without one.
pub(crate) fn peak_count(seq: &Sequence, a: usize, b: usize, p: &RefineParams) -> Option<PeakCount> {
    let b = b.min(seq.num_frames());
    if b < a + 16 {
        return None;
    }
    let d = seq.num_joints() * 2;
    let x = smooth_centre(&flat_frames(seq, a, b), d, p.sigma);
    let (period, periodicity) = periodicity_period(&x, d, 8)?;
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

/// One setting's phase-counter input windows: (offsets, sigma's bits, the windows).
type PhaseWindows = (Vec<i32>, u64, std::rc::Rc<Vec<f32>>);

/// Work the members of a committee share on one sequence under one [`RefineParams`]:
/// phase-counter input windows (once per setting: offsets, sigma), grown territories and peak
/// counts (once per stretch). Each entry is a pure function of its key, the sequence and the
/// parameters, so sharing changes no result.
#[derive(Default)]
pub(crate) struct SharedWork {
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
/// from; `units` are its units, used only when the network emitted nothing); `memo` holds work
/// shared with the other members of a committee.
pub(crate) fn refine(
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
        let Some(pc) = pc else { return Ok(desc) };
        let Some((concept, score)) = posterior_concept(model, units)? else { return Ok(desc) };
        let reps: Vec<Repetition> =
            spans(&pc, t_n).into_iter().map(|(s, e)| Repetition { start_frame: s, end_frame: e, score }).collect();
        let Some(block) = Block::from_repetitions(concept, reps) else { return Ok(desc) };
        let program = phase_adjust(model, seq, vec![(block, (0, t_n))], p, memo)?;
        return Ok(Description { program, ..desc });
    }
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
    let f = model.features(units)?;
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

/// The phase step of the refinement: each block's count becomes round((1 - w) x its count + w x
/// the phase counter's count of its territory) (w = `p.phase_weight`, at least 1 repetition); a
/// block whose count changes gets its repetitions from a uniform split of the territory's
/// active frames in phase ([`crate::phase::phase_spans`]). Without a phase counter, or at w = 0,
/// the blocks are returned as they are.
fn phase_adjust(model: &Model, seq: &Sequence, blocks: Vec<(Block, (usize, usize))>, p: &RefineParams, memo: &SharedWork) -> Result<Vec<Block>, DescribeError> {
    let w = p.phase_weight;
    let ph = match model.phase() {
        Some(ph) if w > 0.0 && !blocks.is_empty() => ph,
        _ => return Ok(blocks.into_iter().map(|(b, _)| b).collect()),
    };
    let pred = ph.predict_windows(seq, &memo.phase_windows(seq, &ph.config))?;
    // For one block, the whole sequence: the network often covers only part of what it
    // under-detects.
    let whole = blocks.len() == 1;
    let mut out = Vec::with_capacity(blocks.len());
    for (b, (lo, hi)) in blocks {
        let (lo, hi) = if whole { (0, pred.len()) } else { (lo, hi) };
        let (active, cum, total) = crate::phase::phase_count(&pred, lo, hi, ph.config.threshold);
        let n = (((1.0 - w) * b.count as f64 + w * total).round() as usize).max(1);
        let ratio = (b.count as f64).max(total) / (b.count as f64).min(total).max(1e-9);
        if n <= b.count || active.len() < n || (p.phase_min_ratio > 1.0 && ratio < p.phase_min_ratio) {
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
            confidence: None,
        }
    }

    #[test]
    fn an_under_detected_block_takes_the_peak_count_and_a_right_one_stays() {
        // 10 cycles of 60 frames; the network found 2 repetitions spread over the whole stretch.
        let s = sine_seq(600, 60.0, 30.0);
        let m = tiny_model();
        let p = RefineParams::default();
        let d = Description { name: "t".into(), num_frames: 600, program: vec![block("a", &[(0, 300), (300, 600)])], reason: None };
        let r = refine(&m, &[], &s, d, &p, &SharedWork::default()).unwrap();
        assert_eq!(r.program.len(), 1);
        let b = &r.program[0];
        assert_eq!(b.concept, "a");
        assert!((9..=10).contains(&b.count), "count {}", b.count);
        assert_eq!(b.count, b.repetitions.len());
        assert!(b.repetitions.windows(2).all(|w| w[0].end_frame <= w[1].start_frame && w[0].start_frame < w[0].end_frame));
        assert!(b.repetitions.iter().all(|x| x.score == 0.5));
        // A block whose count is within a factor 2 of the peaks is left exactly as it was.
        let spans: Vec<(usize, usize)> = (0..6).map(|i| (i * 100, i * 100 + 100)).collect();
        let d = Description { name: "t".into(), num_frames: 600, program: vec![block("a", &spans)], reason: None };
        let r = refine(&m, &[], &s, d.clone(), &p, &SharedWork::default()).unwrap();
        assert_eq!(r, d);
        // Still motion: nothing to refine, nothing created.
        let still = sine_seq(600, 60.0, 0.0);
        let empty = Description { name: "t".into(), num_frames: 600, program: vec![], reason: None };
        assert_eq!(refine(&m, &[], &still, empty.clone(), &p, &SharedWork::default()).unwrap(), empty);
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
    fn the_phase_step_raises_an_under_count_and_never_lowers_a_count() {
        // A phase counter trained on simulated repetitions of two exercises.
        let sim = pmc_sim::SimConfig {
            exercises: vec!["jump_jack".into(), "squat".into()],
            reps: [2, 8],
            rep_seconds: [0.8, 1.6],
            multi_fraction: 0.0,
            ..pmc_sim::SimConfig::default()
        };
        let prepared = |n: usize, seed: u64| -> Vec<(Sequence, pmc_motion::Labels)> {
            let ds = pmc_sim::simulate_dataset(n, &sim, seed).unwrap();
            ds.items.iter().map(|it| (crate::features::prepare(&it.sequence).unwrap(), it.labels.clone().unwrap())).collect()
        };
        let (train, test) = (prepared(16, 11), prepared(8, 12));
        let data: Vec<(&Sequence, &[(usize, usize)])> = train.iter().map(|(s, l)| (s, l.cycles.as_slice())).collect();
        let pc = crate::phase::PhaseConfig { hidden: 32, epochs: 15, ..crate::phase::PhaseConfig::default() };
        let ph = crate::phase::train_phase(&data, &pc, &mut |_, _| {}).unwrap();
        let (s, l) = test.iter().max_by_key(|(_, l)| l.count).unwrap();
        assert!(l.count >= 4, "test sequence with {} repetitions", l.count);
        let pred = ph.predict(s).unwrap();
        let (_, _, total) = crate::phase::phase_count(&pred, 0, pred.len(), ph.config.threshold);
        let m = tiny_model().with_phase(ph);
        // Peak replacement and growth off, so only the phase step can change the count.
        let p = RefineParams { factor: 1e9, grow_amplitude: 0.0, ..RefineParams::default() };
        let run = |d: &Description, p: &RefineParams| refine(&m, &[], s, d.clone(), p, &SharedWork::default()).unwrap();
        // One block that found 1 repetition: the mean of its count and the phase count of the
        // whole sequence.
        let t_n = s.num_frames();
        let d = Description { name: "t".into(), num_frames: t_n, program: vec![block("a", &[(0, t_n / 3)])], reason: None };
        let want = ((1.0 + total) / 2.0).round() as usize;
        assert!(want >= 2, "phase total {total:.2}");
        let out = run(&d, &p);
        assert_eq!(out.program[0].count, want, "phase total {total:.2}");
        assert_eq!(out.program[0].repetitions.len(), want);
        assert!(out.program[0].repetitions.windows(2).all(|w| w[0].end_frame == w[1].start_frame));
        // Off (weight 0): the count stays.
        assert_eq!(run(&d, &RefineParams { phase_weight: 0.0, ..p.clone() }).program[0].count, 1);
        // An over-count (3x the phase count) is never lowered.
        let big = (3.0 * total).round() as usize;
        let spans: Vec<(usize, usize)> = (0..big).map(|k| (k * t_n / big, (k + 1) * t_n / big)).collect();
        let over = Description { program: vec![block("a", &spans)], ..d.clone() };
        assert_eq!(run(&over, &p), over);
    }

    #[test]
    fn too_short_or_still_gives_none() {
        let s = sine_seq(10, 60.0, 30.0);
        assert!(peak_count(&s, 0, 10, &RefineParams::default()).is_none());
        let still = sine_seq(300, 60.0, 0.0);
        assert!(peak_count(&still, 0, 300, &RefineParams::default()).map_or(true, |p| p.count == 0));
    }
}
