//! Training: CTC on the 2K - 1 lattice with AdamW, seeded shuffling and dropout, early stopping on
//! a validation loss. Also the training-set builders: single repetitions, whole sequences with
//! transcripts, and mixes of runs of complete repetitions (the repcount_dev_mix recipe).

use crate::ctc::{ctc_loss, min_positions};
use crate::features::{unit_features, FeatureNorm, Unit};
use crate::model::Model;
use crate::tensor::surrogate;
use crate::DescribeError;
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use pmc_motion::{Labels, Sequence};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One training example: raw features of its units and its label symbols.
#[derive(Clone, Debug)]
pub struct Example {
    pub feats: Vec<f32>,
    pub labels: Vec<usize>,
    /// A clip label without a count: `labels` is one symbol c and the target is "one or more
    /// repetitions of c" ([`crate::ctc::ctc_loss_one_or_more`]).
    pub one_or_more: bool,
    /// Weight of the example in the early-stopping loss and NormED (1 unless a source is
    /// balanced against another).
    pub weight: f64,
}

impl Example {
    /// An example with a transcript (weight 1).
    pub fn new(feats: Vec<f32>, labels: Vec<usize>) -> Example {
        Example { feats, labels, one_or_more: false, weight: 1.0 }
    }
    /// An example with a clip label c: one or more repetitions of c (weight 1).
    pub fn one_or_more(feats: Vec<f32>, label: usize) -> Example {
        Example { feats, labels: vec![label], one_or_more: true, weight: 1.0 }
    }
    /// The loss and its gradient for this example's target.
    pub(crate) fn loss(&self, z: &[f32], t: usize, v: usize) -> Result<(f64, Vec<f64>), DescribeError> {
        if self.one_or_more {
            crate::ctc::ctc_loss_one_or_more(z, t, v, self.labels[0])
        } else {
            ctc_loss(z, t, v, &self.labels)
        }
    }
    /// Edit distance of a decoding to the target over the target's length: for one or more c,
    /// the distance to c^n with n the decoding's number of c (at least 1).
    pub(crate) fn normed(&self, decoded: &[usize]) -> f64 {
        if self.one_or_more {
            let n = decoded.iter().filter(|&&x| x == self.labels[0]).count().max(1);
            crate::metrics::edit_distance(decoded, &vec![self.labels[0]; n]) as f64 / n as f64
        } else {
            crate::metrics::edit_distance(decoded, &self.labels) as f64 / self.labels.len().max(1) as f64
        }
    }
    pub(crate) fn num_units(&self) -> usize {
        self.feats.len() / crate::features::DIM
    }
    /// Whether the 2K - 1 lattice can hold the transcript.
    pub(crate) fn feasible(&self) -> bool {
        let k = self.num_units();
        k > 0 && min_positions(&self.labels) <= 2 * k - 1
    }
}

/// Builds an example from units and concept names (unknown names are an error).
pub fn example(units: &[Unit], tokens: &[String], concepts: &[String]) -> Result<Example, DescribeError> {
    Ok(Example::new(unit_features(units)?, crate::ctc::label_symbols(tokens, concepts)?))
}

#[derive(Clone, Debug)]
pub struct TrainParams {
    pub max_epochs: usize,
    pub lr: f64,
    pub weight_decay: f64,
    /// Examples per optimiser step.
    pub batch: usize,
    pub dropout: f32,
    /// Epochs without validation improvement before stopping.
    pub patience: usize,
    pub seed: u64,
    /// Wall-clock limit in seconds (0 = none); training stops after the epoch that passes it.
    pub time_limit_s: f64,
    /// Uniform noise of this standard deviation added to the normalised features in training.
    pub feature_noise: f32,
    /// Select the epoch (and stop early) by the validation NormED of greedy decoding (ties: by
    /// loss) instead of by the validation loss alone.
    pub select_by_ned: bool,
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            max_epochs: 60,
            lr: 2e-3,
            weight_decay: 1e-2,
            batch: 8,
            dropout: 0.1,
            patience: 8,
            seed: 0,
            time_limit_s: 0.0,
            feature_noise: 0.0,
            select_by_ned: false,
        }
    }
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct EpochLog {
    pub epoch: usize,
    pub train_loss: f64,
    pub val_loss: f64,
    /// Validation NormED of greedy decoding (NaN when not computed).
    pub val_ned: f64,
    pub seconds: f64,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct TrainReport {
    pub epochs: Vec<EpochLog>,
    pub best_epoch: usize,
    pub best_val_loss: f64,
    pub skipped_infeasible: usize,
    pub seconds: f64,
}

fn normalised(model: &Model, ex: &Example) -> Vec<f32> {
    let mut f = ex.feats.clone();
    model.config.norm.apply(&mut f);
    f
}

/// Weighted mean CTC loss per token over examples (infeasible ones skipped).
pub(crate) fn mean_loss(model: &Model, examples: &[Example]) -> Result<f64, DescribeError> {
    let mut tot = 0.0;
    let mut n = 0.0;
    for ex in examples.iter().filter(|e| e.feasible()) {
        let (z, t, v) = model.logits(&normalised(model, ex))?;
        let (l, _) = ex.loss(&z, t, v)?;
        tot += ex.weight * l / (ex.labels.len().max(1) as f64);
        n += ex.weight;
    }
    Ok(if n > 0.0 { tot / n } else { f64::NAN })
}

/// Weighted mean over examples of the greedy decoding's NormED ([`Example::normed`]).
pub(crate) fn mean_ned(model: &Model, examples: &[Example]) -> Result<f64, DescribeError> {
    let (mut tot, mut n) = (0.0, 0.0);
    for ex in examples {
        let (z, t, v) = model.logits(&normalised(model, ex))?;
        let d = crate::ctc::greedy_decode(&z, t, v)?;
        tot += ex.weight * ex.normed(&d);
        n += ex.weight;
    }
    Ok(if n > 0.0 { tot / n } else { 0.0 })
}

/// Trains `model` in place on a fixed example set; see [`train_epochs`].
pub fn train(
    model: &mut Model,
    train: &[Example],
    val: &[Example],
    p: &TrainParams,
    progress: &mut dyn FnMut(&EpochLog),
) -> Result<TrainReport, DescribeError> {
    if !train.iter().any(|e| e.feasible()) {
        return Err(DescribeError::Input("no usable training examples".into()));
    }
    train_epochs(model, &mut |_| Ok(train.to_vec()), val, p, progress)
}

/// Trains `model` in place on examples drawn afresh for every epoch by `epoch_set` (augmentation);
/// keeps the parameters of the epoch with the best validation loss (or the last epoch when `val`
/// is empty). `progress` is called once per epoch.
pub(crate) fn train_epochs(
    model: &mut Model,
    epoch_set: &mut dyn FnMut(usize) -> Result<Vec<Example>, DescribeError>,
    val: &[Example],
    p: &TrainParams,
    progress: &mut dyn FnMut(&EpochLog),
) -> Result<TrainReport, DescribeError> {
    let start = std::time::Instant::now();
    let params = ParamsAdamW { lr: p.lr, weight_decay: p.weight_decay, ..ParamsAdamW::default() };
    let mut opt = AdamW::new(model.vars(), params).map_err(|e| DescribeError::Model(e.to_string()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed ^ 0x5eed);
    let mut report = TrainReport { best_val_loss: f64::INFINITY, ..Default::default() };
    let mut best: Option<Model> = None;
    let mut since_best = 0;
    let mut best_key = (f64::INFINITY, f64::INFINITY);
    let noise_a = p.feature_noise * 3f32.sqrt();
    for epoch in 0..p.max_epochs {
        let set = epoch_set(epoch)?;
        let usable: Vec<&Example> = set.iter().filter(|e| e.feasible()).collect();
        report.skipped_infeasible += set.len() - usable.len();
        if usable.is_empty() {
            return Err(DescribeError::Input("no usable training examples".into()));
        }
        let mut order: Vec<usize> = (0..usable.len()).collect();
        order.shuffle(&mut rng);
        let mut tot = 0.0;
        for chunk in order.chunks(p.batch.max(1)) {
            let mut acc: Option<candle_core::Tensor> = None;
            // The batch's weighted mean: an example of weight 0 takes no share of the step.
            let wsum: f64 = chunk.iter().map(|&i| usable[i].weight).sum();
            if wsum <= 0.0 {
                continue;
            }
            for &i in chunk {
                let ex = usable[i];
                let mut f = normalised(model, ex);
                if noise_a > 0.0 {
                    for v in f.iter_mut() {
                        *v += rng.random_range(-noise_a..noise_a);
                    }
                }
                let x = model.input_tensor(&f)?;
                let mask = if p.dropout > 0.0 { Some(model.dropout_mask(ex.num_units(), p.dropout, &mut rng)?) } else { None };
                let y = model.forward(&x, mask.as_ref())?;
                let (t, v) = y.dims2().map_err(|e| DescribeError::Model(e.to_string()))?;
                let z: Vec<f32> = y.flatten_all().and_then(|a| a.to_vec1()).map_err(|e| DescribeError::Model(e.to_string()))?;
                let (l, g) = ex.loss(&z, t, v)?;
                // Per-token loss, averaged over the batch by the examples' weights.
                let scale = ex.weight / (ex.labels.len().max(1) as f64 * wsum);
                tot += l / ex.labels.len().max(1) as f64;
                let g: Vec<f64> = g.iter().map(|x| x * scale).collect();
                let s = surrogate(&y, &g)?;
                acc = Some(match acc {
                    None => s,
                    Some(a) => (a + s).map_err(|e| DescribeError::Model(e.to_string()))?,
                });
            }
            if let Some(a) = acc {
                opt.backward_step(&a).map_err(|e| DescribeError::Model(e.to_string()))?;
            }
        }
        let train_loss = tot / usable.len() as f64;
        let val_loss = if val.is_empty() { train_loss } else { mean_loss(model, val)? };
        let val_ned = if p.select_by_ned && !val.is_empty() { mean_ned(model, val)? } else { f64::NAN };
        let log = EpochLog { epoch, train_loss, val_loss, val_ned, seconds: start.elapsed().as_secs_f64() };
        progress(&log);
        report.epochs.push(log);
        let key = if p.select_by_ned && !val.is_empty() { (val_ned, val_loss) } else { (val_loss, 0.0) };
        if key < best_key {
            best_key = key;
            report.best_val_loss = val_loss;
            report.best_epoch = epoch;
            best = Some(model.snapshot()?);
            since_best = 0;
        } else {
            since_best += 1;
            if since_best >= p.patience {
                break;
            }
        }
        if p.time_limit_s > 0.0 && start.elapsed().as_secs_f64() > p.time_limit_s {
            break;
        }
    }
    if let Some(b) = best {
        model.copy_from(&b)?;
    }
    report.seconds = start.elapsed().as_secs_f64();
    Ok(report)
}

/// Feature normalisation fitted on examples.
pub fn fit_norm(examples: &[Example]) -> FeatureNorm {
    FeatureNorm::fit(examples.iter().map(|e| e.feats.as_slice()))
}

/// A labelled, prepared (canonical) sequence.
pub(crate) struct Video<'a> {
    pub seq: &'a Sequence,
    pub labels: &'a Labels,
}

/// A mix: the frames and the labels of runs of complete repetitions of 2-3 different exercises
/// from different videos, concatenated (the repcount_dev_mix recipe). `cycles[v]` are the
/// repetition spans of video v to draw from (annotated, or from forced alignment).
pub(crate) fn make_mix(
    videos: &[Video],
    cycles: &[Vec<(usize, usize, String)>],
    rng: &mut ChaCha8Rng,
) -> Option<(Sequence, Labels)> {
    let n_ex = if rng.random_bool(0.5) { 2 } else { 3 };
    let mut pool: Vec<usize> = (0..videos.len()).filter(|&i| cycles[i].len() >= 2).collect();
    pool.shuffle(rng);
    let mut used: Vec<String> = Vec::new();
    let mut seq: Option<Sequence> = None;
    let mut labels = Labels { exercise: "mixed".into(), ..Default::default() };
    for vi in pool {
        if used.len() == n_ex {
            break;
        }
        let cy = &cycles[vi];
        let ex = &cy[0].2;
        if used.contains(ex) || cy.iter().any(|c| &c.2 != ex) {
            continue;
        }
        let n = rng.random_range(2..=cy.len().min(8));
        let i0 = rng.random_range(0..=cy.len() - n);
        let s = videos[vi].seq;
        let margin_a = rng.random_range(0..=15usize);
        let margin_b = rng.random_range(0..=15usize);
        let a = cy[i0].0.saturating_sub(margin_a);
        let b = (cy[i0 + n - 1].1 + margin_b).min(s.num_frames());
        let piece = s.slice(a, b);
        let off = seq.as_ref().map(|q| q.num_frames()).unwrap_or(0);
        for c in &cy[i0..i0 + n] {
            labels.cycles.push((c.0 - a + off, c.1.min(b) - a + off));
            labels.cycle_types.push(c.2.clone());
        }
        match seq.as_mut() {
            None => seq = Some(piece),
            Some(q) => q.concat(&piece).ok()?,
        }
        used.push(ex.clone());
    }
    if used.len() < 2 {
        return None;
    }
    labels.count = labels.cycles.len();
    labels.transcript = Labels::transcript_of(&labels.blocks());
    seq.map(|s| (s, labels))
}

/// Annotated cycles of a video as (start, end, concept).
pub(crate) fn annotated_cycles(l: &Labels) -> Vec<(usize, usize, String)> {
    l.cycles.iter().zip(&l.cycle_types).map(|(&(a, b), c)| (a, b, c.clone())).collect()
}
