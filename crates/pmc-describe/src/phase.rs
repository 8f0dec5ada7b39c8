//! A learnt, class-agnostic repetition-phase counter.
//!
//! A small MLP reads a window of frames of the prepared pose signal (smoothed, standardised per
//! sequence) and predicts, per frame, the phase of the repetition the frame is in as a point on
//! the unit circle, (cos 2 pi phi, sin 2 pi phi), with phi = 0 at an annotated repetition's first
//! frame and 1 at its end; frames outside every annotated repetition are trained towards the
//! origin. It never sees the exercise: one head for every concept.
//!
//! Counting a stretch: frames whose predicted point lies farther than `threshold` from the origin
//! are active; the count is the total forward rotation over consecutive active frames divided by
//! 2 pi. [`crate::refine`] averages it with the block's count (see `RefineParams::phase_weight`).
//!
//! Trained in `pmc train` (and in every fold of the cross-validation) on the training videos'
//! annotated repetitions, with their left-right mirrors; seeded initialisation, shuffling and
//! input noise; a fixed number of epochs (no early stopping).

use crate::tensor::me;
use crate::DescribeError;
use candle_core::{Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use pmc_motion::Sequence;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Hyper-parameters of the phase counter (saved in the model's config as `phase`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhaseConfig {
    /// Frame offsets of the input window (frames outside the sequence repeat its ends).
    pub offsets: Vec<i32>,
    /// Gaussian smoothing (frames) of the pose signal before, and of the prediction after.
    pub sigma: f64,
    pub hidden: usize,
    pub epochs: usize,
    pub lr: f64,
    pub weight_decay: f64,
    pub batch: usize,
    /// Standard deviation of the Gaussian noise added to the inputs in training.
    pub noise: f32,
    /// Every `stride`-th frame of a training video is a training sample.
    pub stride: usize,
    /// Smallest distance of the predicted point from the origin for a frame to be active.
    pub threshold: f64,
    pub seed: u64,
}

impl Default for PhaseConfig {
    fn default() -> Self {
        PhaseConfig {
            offsets: vec![-8, -4, 0, 4, 8],
            sigma: 2.0,
            hidden: 128,
            epochs: 30,
            lr: 1e-3,
            weight_decay: 1e-4,
            batch: 256,
            noise: 0.05,
            stride: 2,
            threshold: 0.3,
            seed: 0,
        }
    }
}

/// The trained phase counter.
pub struct PhaseCounter {
    pub config: PhaseConfig,
    params: BTreeMap<String, Var>,
}

/// Tensor names are saved with this prefix beside the description network's.
pub(crate) const PREFIX: &str = "phase.";

impl PhaseCounter {
    fn shapes(c: &PhaseConfig, input: usize) -> Vec<(String, Vec<usize>)> {
        let h = c.hidden;
        vec![
            ("l1.w".into(), vec![input, h]),
            ("l1.b".into(), vec![h]),
            ("l2.w".into(), vec![h, h]),
            ("l2.b".into(), vec![h]),
            ("out.w".into(), vec![h, 2]),
            ("out.b".into(), vec![2]),
        ]
    }

    fn validate(c: &PhaseConfig) -> Result<(), DescribeError> {
        if c.offsets.is_empty() || c.hidden == 0 || c.stride == 0 || c.batch == 0 || !(c.sigma >= 0.0) || !(c.threshold >= 0.0) {
            return Err(DescribeError::Model("phase config: offsets, hidden, stride and batch must be non-empty / positive".into()));
        }
        Ok(())
    }

    /// Input width for sequences of `joints` joints.
    pub fn input_dim(c: &PhaseConfig, joints: usize) -> usize {
        c.offsets.len() * joints * 2
    }

    fn init(config: PhaseConfig, input: usize) -> Result<PhaseCounter, DescribeError> {
        Self::validate(&config)?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x9a5e);
        let mut params = BTreeMap::new();
        for (name, shape) in Self::shapes(&config, input) {
            let n: usize = shape.iter().product();
            let data: Vec<f32> = if shape.len() == 1 {
                vec![0.0; n]
            } else {
                // Variance 1 / fan_in (uniform).
                let a = (3.0 / shape[0] as f64).sqrt() as f32;
                (0..n).map(|_| rng.random_range(-a..a)).collect()
            };
            let t = Tensor::from_vec(data, shape.as_slice(), &Device::Cpu).map_err(me)?;
            params.insert(name, Var::from_tensor(&t).map_err(me)?);
        }
        Ok(PhaseCounter { config, params })
    }

    /// Rebuilds the counter from saved tensors (`phase.` prefix), checking shapes and values.
    pub(crate) fn from_tensors(
        config: PhaseConfig,
        joints: usize,
        tensors: &std::collections::HashMap<String, Tensor>,
    ) -> Result<PhaseCounter, DescribeError> {
        Self::validate(&config)?;
        let mut params = BTreeMap::new();
        for (name, shape) in Self::shapes(&config, Self::input_dim(&config, joints)) {
            let v = crate::tensor::checked_var(tensors, &format!("{PREFIX}{name}"), &shape)?;
            params.insert(name, v);
        }
        Ok(PhaseCounter { config, params })
    }

    /// The tensors to save, with the `phase.` prefix.
    pub fn tensors(&self) -> Vec<(String, Tensor)> {
        self.params.iter().map(|(k, v)| (format!("{PREFIX}{k}"), v.as_tensor().clone())).collect()
    }

    /// A detached deep copy.
    pub(crate) fn snapshot(&self) -> Result<PhaseCounter, DescribeError> {
        Ok(PhaseCounter { config: self.config.clone(), params: crate::tensor::detached_copy(&self.params)? })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let p = |n: &str| self.params[n].as_tensor();
        let h = x.matmul(p("l1.w"))?.broadcast_add(p("l1.b"))?.relu()?;
        let h = h.matmul(p("l2.w"))?.broadcast_add(p("l2.b"))?.relu()?;
        h.matmul(p("out.w"))?.broadcast_add(p("out.b"))
    }

    /// Per-frame predicted (cos, sin) of the phase of a prepared sequence, smoothed over time.
    pub fn predict(&self, seq: &Sequence) -> Result<Vec<[f64; 2]>, DescribeError> {
        self.predict_windows(seq, &window_features(seq, &self.config))
    }

    /// [`PhaseCounter::predict`] given the sequence's [`window_features`] under this counter's
    /// settings (computed once for several counters of the same settings).
    pub(crate) fn predict_windows(&self, seq: &Sequence, f: &[f32]) -> Result<Vec<[f64; 2]>, DescribeError> {
        let t_n = seq.num_frames();
        if t_n == 0 {
            return Ok(Vec::new());
        }
        let d_in = Self::input_dim(&self.config, seq.num_joints());
        let expected = self.params["l1.w"].as_tensor().dims()[0];
        if d_in != expected || f.len() != t_n * d_in {
            return Err(DescribeError::Input(format!(
                "phase counter expects {} joints, the sequence has {}",
                expected / 2 / self.config.offsets.len(),
                seq.num_joints()
            )));
        }
        let x = Tensor::from_slice(f, (t_n, d_in), &Device::Cpu).map_err(me)?;
        let y: Vec<f32> = self.forward(&x).and_then(|y| y.flatten_all()).and_then(|y| y.to_vec1()).map_err(me)?;
        let s = crate::signal::smooth_signal(&y, 2, self.config.sigma);
        Ok(s.chunks(2).map(|c| [c[0], c[1]]).collect())
    }
}

/// Window features of a prepared sequence (T x offsets x 2J, row-major): the pose signal smoothed
/// (Gaussian, `sigma`), minus its mean pose, divided by the mean over coordinates of their
/// standard deviations (one scale for all, so which joints move is kept), sampled at the offsets.
pub(crate) fn window_features(seq: &Sequence, c: &PhaseConfig) -> Vec<f32> {
    let t_n = seq.num_frames();
    let d = seq.num_joints() * 2;
    let x = crate::signal::smooth_centre(&crate::signal::flat_frames(seq, 0, t_n), d, c.sigma);
    let sd = (0..d)
        .map(|k| ((0..t_n).map(|t| x[t * d + k].powi(2)).sum::<f64>() / t_n.max(1) as f64).sqrt())
        .sum::<f64>()
        / d as f64;
    let scale = 1.0 / (sd + 1e-3);
    let mut out = Vec::with_capacity(t_n * d * c.offsets.len());
    for t in 0..t_n {
        for &o in &c.offsets {
            let s = (t as i64 + o as i64).clamp(0, t_n as i64 - 1) as usize;
            out.extend(x[s * d..(s + 1) * d].iter().map(|v| (v * scale) as f32));
        }
    }
    out
}

/// Per-frame training targets: (cos, sin) of the phase inside each annotated span, 0 elsewhere.
pub(crate) fn phase_targets(t_n: usize, cycles: &[(usize, usize)]) -> Vec<[f32; 2]> {
    let mut y = vec![[0.0f32; 2]; t_n];
    for &(s, e) in cycles {
        let e = e.min(t_n);
        if e <= s {
            continue;
        }
        for (t, v) in y.iter_mut().enumerate().take(e).skip(s) {
            let ph = 2.0 * std::f64::consts::PI * (t - s) as f64 / (e - s) as f64;
            *v = [ph.cos() as f32, ph.sin() as f32];
        }
    }
    y
}

/// Trains a phase counter on prepared sequences with their annotated repetition spans (every
/// repetition of each sequence must be annotated: unannotated frames are taught as inactive).
/// Each sequence is also used left-right mirrored.
pub fn train_phase(
    videos: &[(&Sequence, &[(usize, usize)])],
    config: &PhaseConfig,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<PhaseCounter, DescribeError> {
    let Some(first) = videos.first() else { return Err(DescribeError::Input("phase counter: no training videos".into())) };
    let joints = first.0.num_joints();
    let d_in = PhaseCounter::input_dim(config, joints);
    let mut xs: Vec<f32> = Vec::new();
    let mut ys: Vec<f32> = Vec::new();
    for (seq, cycles) in videos {
        if seq.num_joints() != joints {
            return Err(DescribeError::Input("phase counter: training sequences have different layouts".into()));
        }
        let y = phase_targets(seq.num_frames(), cycles);
        for s in [(*seq).clone(), crate::features::mirror(seq)] {
            let f = window_features(&s, config);
            for t in (0..s.num_frames()).step_by(config.stride) {
                xs.extend_from_slice(&f[t * d_in..(t + 1) * d_in]);
                ys.extend_from_slice(&y[t]);
            }
        }
    }
    let n = ys.len() / 2;
    if n == 0 {
        return Err(DescribeError::Input("phase counter: no training frames".into()));
    }
    let model = PhaseCounter::init(config.clone(), d_in)?;
    let vars: Vec<Var> = model.params.values().cloned().collect();
    let params = ParamsAdamW { lr: config.lr, weight_decay: config.weight_decay, ..ParamsAdamW::default() };
    let mut opt = AdamW::new(vars, params).map_err(me)?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x7f4a);
    let mut order: Vec<usize> = (0..n).collect();
    let mut bx: Vec<f32> = Vec::with_capacity(config.batch * d_in);
    let mut by: Vec<f32> = Vec::with_capacity(config.batch * 2);
    for epoch in 0..config.epochs {
        order.shuffle(&mut rng);
        let mut tot = 0.0;
        for chunk in order.chunks(config.batch) {
            bx.clear();
            by.clear();
            for &i in chunk {
                bx.extend(xs[i * d_in..(i + 1) * d_in].iter().map(|v| v + config.noise * gauss(&mut rng)));
                by.extend_from_slice(&ys[i * 2..i * 2 + 2]);
            }
            let x = Tensor::from_slice(&bx, (chunk.len(), d_in), &Device::Cpu).map_err(me)?;
            let y = Tensor::from_slice(&by, (chunk.len(), 2), &Device::Cpu).map_err(me)?;
            let out = model.forward(&x).map_err(me)?;
            let loss = (out - y).and_then(|d| d.sqr()).and_then(|d| d.mean_all()).map_err(me)?;
            tot += loss.to_scalar::<f32>().map_err(me)? as f64 * chunk.len() as f64;
            opt.backward_step(&loss).map_err(me)?;
        }
        progress(epoch, tot / n as f64);
    }
    Ok(model)
}

/// A standard normal draw (Box-Muller).
fn gauss(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    ((-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()) as f32
}

/// Phase count of frames [a, b) of a prediction: the active frames (farther than `threshold`
/// from the origin), the cumulative forward rotation in cycles at each of them, and the total.
pub fn phase_count(pred: &[[f64; 2]], a: usize, b: usize, threshold: f64) -> (Vec<usize>, Vec<f64>, f64) {
    let b = b.min(pred.len());
    let active: Vec<usize> = (a..b).filter(|&t| pred[t][0].hypot(pred[t][1]) > threshold).collect();
    let mut cum = Vec::with_capacity(active.len());
    let mut total = 0.0;
    let tau = 2.0 * std::f64::consts::PI;
    for (k, &t) in active.iter().enumerate() {
        if k > 0 {
            let p = active[k - 1];
            let d = pred[t][1].atan2(pred[t][0]) - pred[p][1].atan2(pred[p][0]);
            let d = (d + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI;
            total += d.max(0.0) / tau;
        }
        cum.push(total);
    }
    (active, cum, total)
}

/// `n` repetition spans over the active frames of a phase count: the k-th boundary is the first
/// active frame at which the cumulative rotation reaches k / n of the total (a uniform split in
/// phase, not in time); the spans run from the first active frame to one past the last.
pub(crate) fn phase_spans(active: &[usize], cum: &[f64], total: f64, n: usize) -> Vec<(usize, usize)> {
    if active.is_empty() || n == 0 {
        return Vec::new();
    }
    let mut cuts = vec![active[0]];
    for k in 1..n {
        let target = total * k as f64 / n as f64;
        let i = cum.iter().position(|&c| c >= target).unwrap_or(cum.len() - 1);
        let c = active[i].max(cuts[cuts.len() - 1] + 1);
        cuts.push(c);
    }
    cuts.push((active[active.len() - 1] + 1).max(cuts[cuts.len() - 1] + 1));
    cuts.windows(2).map(|w| (w[0], w[1])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_and_counting_follow_the_circle() {
        let y = phase_targets(40, &[(0, 10), (10, 20), (20, 30)]);
        let pred: Vec<[f64; 2]> = y.iter().map(|v| [v[0] as f64, v[1] as f64]).collect();
        let (active, cum, total) = phase_count(&pred, 0, 40, 0.3);
        assert_eq!(active.len(), 30, "frames 30-39 are inactive");
        // Each repetition rotates 9/10 of a cycle inside and wraps forward at the boundary.
        assert!((total - 2.9).abs() < 1e-6, "{total}");
        let spans = phase_spans(&active, &cum, total, 3);
        assert_eq!(spans.len(), 3);
        assert_eq!(spans[0].0, 0);
        assert_eq!(spans[2].1, 30);
        // Backward rotation does not count.
        let rev: Vec<[f64; 2]> = pred.iter().rev().cloned().collect();
        assert!(phase_count(&rev, 0, 40, 0.3).2 < 0.5);
    }

    #[test]
    fn spans_are_ordered_and_non_empty_even_for_few_active_frames() {
        let spans = phase_spans(&[5, 6], &[0.0, 0.1], 0.1, 3);
        assert_eq!(spans.len(), 3);
        for w in spans.windows(2) {
            assert_eq!(w[0].1, w[1].0);
        }
        assert!(spans.iter().all(|s| s.1 > s.0));
    }
}
