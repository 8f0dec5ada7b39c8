//! The evaluation feature extractor: an action classifier on single repetitions, as in
//! Action2Motion / ACTOR: a 2-layer GRU (hidden 128, zero initial state) over the repetition
//! resampled to a fixed number of frames, a 30-unit layer with tanh whose output is the feature,
//! then the class layer. Written out with candle tensors (gates in PyTorch's r, z, n order), own
//! seeded initialisation, AdamW with cross entropy. Saved as `config.json` + `model.safetensors`.

use crate::data::{resample, Repetition};
use crate::metrics::Poses;
use crate::{Error, Result};
use candle_core::{DType, Device, Tensor, Var, D};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

fn me(e: candle_core::Error) -> Error {
    Error::Model(e.to_string())
}

pub const FORMAT: &str = "pmc-classifier-1";

/// Architecture, input convention and provenance of a classifier.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassifierConfig {
    pub format: String,
    pub classes: Vec<String>,
    /// Joints per frame (common-13) and frames per repetition after resampling.
    pub joints: usize,
    pub seq_len: usize,
    pub hidden: usize,
    pub layers: usize,
    pub feature_dim: usize,
    /// Input value = (canonical coordinate - offset) / scale.
    pub input_offset: f64,
    pub input_scale: f64,
    /// Training record (free-form JSON: split, epochs, accuracies).
    #[serde(default)]
    pub training: serde_json::Value,
}

impl ClassifierConfig {
    pub fn new(classes: Vec<String>, joints: usize) -> ClassifierConfig {
        ClassifierConfig {
            format: FORMAT.into(),
            classes,
            joints,
            seq_len: 32,
            hidden: 128,
            layers: 2,
            feature_dim: 30,
            input_offset: 256.0,
            input_scale: 200.0,
            training: serde_json::Value::Null,
        }
    }
    pub fn validate(&self) -> Result<()> {
        if self.format != FORMAT {
            return Err(Error::Model(format!("config format '{}' is not '{FORMAT}'", self.format)));
        }
        if self.classes.len() < 2 || self.joints == 0 || self.seq_len < 2 || self.hidden == 0 || self.layers == 0 || self.feature_dim == 0 {
            return Err(Error::Model("config: needs >= 2 classes and non-zero sizes".into()));
        }
        if self.seq_len > 4096 || self.hidden > 4096 || self.layers > 8 || self.joints > 256 {
            return Err(Error::Model("config: sizes out of range".into()));
        }
        if !(self.input_scale.is_finite() && self.input_scale > 0.0 && self.input_offset.is_finite()) {
            return Err(Error::Model("config: input scale must be > 0".into()));
        }
        Ok(())
    }
    fn input_dim(&self) -> usize {
        self.joints * 2
    }
    fn shapes(&self) -> Vec<(String, Vec<usize>)> {
        let h = self.hidden;
        let mut v = Vec::new();
        for l in 0..self.layers {
            let inp = if l == 0 { self.input_dim() } else { h };
            v.push((format!("gru.l{l}.w_ih"), vec![3 * h, inp]));
            v.push((format!("gru.l{l}.w_hh"), vec![3 * h, h]));
            v.push((format!("gru.l{l}.b_ih"), vec![3 * h]));
            v.push((format!("gru.l{l}.b_hh"), vec![3 * h]));
        }
        v.push(("feat.w".into(), vec![self.feature_dim, h]));
        v.push(("feat.b".into(), vec![self.feature_dim]));
        v.push(("cls.w".into(), vec![self.classes.len(), self.feature_dim]));
        v.push(("cls.b".into(), vec![self.classes.len()]));
        v
    }
}

/// A GRU action classifier.
pub struct Classifier {
    pub config: ClassifierConfig,
    params: BTreeMap<String, Var>,
    device: Device,
}

/// Training options of [`train`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainOptions {
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    pub weight_decay: f64,
    pub seed: u64,
    /// Augmentation: random crop of up to this fraction at either end before resampling.
    pub crop: f64,
}

impl Default for TrainOptions {
    fn default() -> TrainOptions {
        TrainOptions { epochs: 40, batch: 32, lr: 1e-3, weight_decay: 1e-4, seed: 0, crop: 0.1 }
    }
}

/// What [`train`] measured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainReport {
    pub train_repetitions: usize,
    pub final_train_loss: f64,
    pub train_accuracy: f64,
    pub seconds: f64,
}

impl Classifier {
    /// Fresh parameters: PyTorch's GRU / Linear default, U(-1/sqrt(fan), 1/sqrt(fan)), from a
    /// ChaCha8 stream seeded by `seed` (parameters drawn in name order).
    pub fn init(config: ClassifierConfig, seed: u64) -> Result<Classifier> {
        config.validate()?;
        let device = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = BTreeMap::new();
        let mut shapes = config.shapes();
        shapes.sort_by(|a, b| a.0.cmp(&b.0));
        for (name, shape) in shapes {
            let fan = if name.starts_with("gru") { config.hidden } else if name.starts_with("feat") { config.hidden } else { config.feature_dim };
            let a = (1.0 / fan as f64).sqrt() as f32;
            let n: usize = shape.iter().product();
            let data: Vec<f32> = (0..n).map(|_| rng.random_range(-a..a)).collect();
            let t = Tensor::from_vec(data, shape.as_slice(), &device).map_err(me)?;
            params.insert(name, Var::from_tensor(&t).map_err(me)?);
        }
        Ok(Classifier { config, params, device })
    }

    pub fn from_bytes(config_json: &str, weights: &[u8]) -> Result<Classifier> {
        let config: ClassifierConfig = serde_json::from_str(config_json).map_err(|e| Error::Model(format!("config.json: {e}")))?;
        config.validate()?;
        let device = Device::Cpu;
        let tensors = candle_core::safetensors::load_buffer(weights, &device).map_err(|e| Error::Model(format!("weights: {e}")))?;
        let mut params = BTreeMap::new();
        for (name, shape) in config.shapes() {
            let t = tensors.get(&name).ok_or_else(|| Error::Model(format!("weights lack tensor '{name}'")))?;
            if t.dims() != shape.as_slice() {
                return Err(Error::Model(format!("tensor '{name}' has shape {:?}, expected {shape:?}", t.dims())));
            }
            let t = t.to_dtype(DType::F32).map_err(me)?;
            let vals: Vec<f32> = t.flatten_all().map_err(me)?.to_vec1().map_err(me)?;
            if vals.iter().any(|v| !v.is_finite()) {
                return Err(Error::Model(format!("tensor '{name}' has non-finite values")));
            }
            params.insert(name, Var::from_tensor(&t).map_err(me)?);
        }
        Ok(Classifier { config, params, device })
    }

    /// Loads `dir/config.json` and `dir/model.safetensors`.
    pub fn load_dir(dir: &std::path::Path) -> Result<Classifier> {
        let c = dir.join("config.json");
        let w = dir.join("model.safetensors");
        let cfg = std::fs::read_to_string(&c).map_err(|e| Error::Model(format!("{}: {e}", c.display())))?;
        let wb = std::fs::read(&w).map_err(|e| Error::Model(format!("{}: {e}", w.display())))?;
        Classifier::from_bytes(&cfg, &wb)
    }

    /// The safetensors bytes and the config JSON text.
    pub fn to_bytes(&self) -> Result<(Vec<u8>, String)> {
        let map: Vec<(String, Tensor)> = self.params.iter().map(|(k, v)| (k.clone(), v.as_tensor().clone())).collect();
        let bytes = safetensors_bytes(&map)?;
        let cfg = serde_json::to_string_pretty(&self.config).map_err(|e| Error::Model(e.to_string()))?;
        Ok((bytes, cfg))
    }

    /// Writes `dir/model.safetensors` and `dir/config.json` atomically.
    pub fn save_dir(&self, dir: &std::path::Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::Io(format!("{}: {e}", dir.display())))?;
        let (w, c) = self.to_bytes()?;
        pmc_io::atomic_write(&dir.join("model.safetensors"), &w).map_err(|e| Error::Io(e.to_string()))?;
        pmc_io::atomic_write(&dir.join("config.json"), c.as_bytes()).map_err(|e| Error::Io(e.to_string()))?;
        Ok(())
    }

    fn p(&self, n: &str) -> Result<&Tensor> {
        self.params.get(n).map(|v| v.as_tensor()).ok_or_else(|| Error::Model(format!("missing parameter '{n}'")))
    }

    fn vars(&self) -> Vec<Var> {
        self.params.values().cloned().collect()
    }

    /// The input tensor [B, T, 2J] of repetitions (each resampled to `seq_len`).
    pub fn input(&self, reps: &[&Poses]) -> Result<Tensor> {
        let (t, j) = (self.config.seq_len, self.config.joints);
        let mut data = Vec::with_capacity(reps.len() * t * 2 * j);
        for r in reps {
            if r.is_empty() || r.iter().any(|f| f.len() != j) {
                return Err(Error::Input(format!("classifier input: every frame needs {j} joints")));
            }
            let rs = resample(r, t)?;
            for f in &rs {
                for p in f {
                    for v in p {
                        if !v.is_finite() {
                            return Err(Error::Input("classifier input: non-finite coordinate".into()));
                        }
                        data.push(((v - self.config.input_offset) / self.config.input_scale) as f32);
                    }
                }
            }
        }
        Tensor::from_vec(data, (reps.len(), t, 2 * j), &self.device).map_err(me)
    }

    /// Features (tanh of the 30-unit layer) and logits of an input batch [B, T, D].
    pub fn forward(&self, x: &Tensor) -> Result<(Tensor, Tensor)> {
        let (b, t, _) = x.dims3().map_err(me)?;
        let h_dim = self.config.hidden;
        let mut layer_in = x.clone();
        let mut last = None;
        for l in 0..self.config.layers {
            let w_ih = self.p(&format!("gru.l{l}.w_ih"))?;
            let w_hh = self.p(&format!("gru.l{l}.w_hh"))?;
            let b_ih = self.p(&format!("gru.l{l}.b_ih"))?;
            let b_hh = self.p(&format!("gru.l{l}.b_hh"))?;
            let d = layer_in.dim(2).map_err(me)?;
            // Input projections of every step at once: [B, T, 3H].
            let gi_all = layer_in
                .reshape((b * t, d))
                .and_then(|v| v.matmul(&w_ih.t()?))
                .and_then(|v| v.broadcast_add(b_ih))
                .and_then(|v| v.reshape((b, t, 3 * h_dim)))
                .map_err(me)?;
            let w_hh_t = w_hh.t().map_err(me)?;
            let mut h = Tensor::zeros((b, h_dim), DType::F32, &self.device).map_err(me)?;
            let mut outs = Vec::with_capacity(t);
            for s in 0..t {
                let gi = gi_all.narrow(1, s, 1).and_then(|v| v.squeeze(1)).map_err(me)?;
                let gh = h.matmul(&w_hh_t).and_then(|v| v.broadcast_add(b_hh)).map_err(me)?;
                let r = (gi.narrow(1, 0, h_dim).map_err(me)? + gh.narrow(1, 0, h_dim).map_err(me)?)
                    .and_then(|v| candle_nn::ops::sigmoid(&v))
                    .map_err(me)?;
                let z = (gi.narrow(1, h_dim, h_dim).map_err(me)? + gh.narrow(1, h_dim, h_dim).map_err(me)?)
                    .and_then(|v| candle_nn::ops::sigmoid(&v))
                    .map_err(me)?;
                let n = (gi.narrow(1, 2 * h_dim, h_dim).map_err(me)? + (&r * gh.narrow(1, 2 * h_dim, h_dim).map_err(me)?).map_err(me)?)
                    .and_then(|v| v.tanh())
                    .map_err(me)?;
                // h' = (1 - z) n + z h = n + z (h - n).
                h = (&n + (&z * (&h - &n).map_err(me)?).map_err(me)?).map_err(me)?;
                if l + 1 < self.config.layers {
                    outs.push(h.clone());
                }
            }
            if l + 1 < self.config.layers {
                layer_in = Tensor::stack(&outs, 1).map_err(me)?;
            } else {
                last = Some(h);
            }
        }
        let h = last.ok_or_else(|| Error::Model("no GRU layer".into()))?;
        let (fw, fb) = (self.p("feat.w")?, self.p("feat.b")?);
        let feat = h.matmul(&fw.t().map_err(me)?).and_then(|v| v.broadcast_add(fb)).and_then(|v| v.tanh()).map_err(me)?;
        let logits = feat.matmul(&self.p("cls.w")?.t().map_err(me)?).map_err(me)?;
        let logits = logits.broadcast_add(self.p("cls.b")?).map_err(me)?;
        Ok((feat, logits))
    }

    /// Features (rows of `feature_dim`) and predicted classes of repetitions, in batches.
    pub fn features(&self, reps: &[&Poses]) -> Result<(Vec<Vec<f64>>, Vec<usize>)> {
        let mut feats = Vec::with_capacity(reps.len());
        let mut preds = Vec::with_capacity(reps.len());
        for chunk in reps.chunks(256) {
            let x = self.input(chunk)?;
            let (f, lg) = self.forward(&x)?;
            let f: Vec<Vec<f32>> = f.to_vec2().map_err(me)?;
            let p: Vec<u32> = lg.argmax(D::Minus1).and_then(|v| v.to_vec1()).map_err(me)?;
            feats.extend(f.into_iter().map(|r| r.into_iter().map(f64::from).collect::<Vec<f64>>()));
            preds.extend(p.into_iter().map(|v| v as usize));
        }
        Ok((feats, preds))
    }

    /// Log-probabilities (log-softmax of the logits) of repetitions, one row of
    /// `classes.len()` per repetition, in batches.
    pub fn log_probs(&self, reps: &[&Poses]) -> Result<Vec<Vec<f64>>> {
        let mut out = Vec::with_capacity(reps.len());
        for chunk in reps.chunks(256) {
            let x = self.input(chunk)?;
            let (_, lg) = self.forward(&x)?;
            let lp: Vec<Vec<f32>> = candle_nn::ops::log_softmax(&lg, D::Minus1).and_then(|v| v.to_vec2()).map_err(me)?;
            out.extend(lp.into_iter().map(|r| r.into_iter().map(f64::from).collect::<Vec<f64>>()));
        }
        Ok(out)
    }

    /// Clip-level accuracy of labelled units grouped by `Repetition::video`: a clip's prediction
    /// is the class with the highest log-probability summed over its units (the product of the
    /// units' probabilities: every unit is evidence, a confident one counts more than a majority
    /// vote would let it). Returns (overall, per class (NaN for a class with no clip), clips).
    pub fn clip_accuracy(&self, reps: &[Repetition]) -> Result<(f64, Vec<f64>, usize)> {
        if reps.is_empty() {
            return Err(Error::Input("clip accuracy: no units".into()));
        }
        let r: Vec<&Poses> = reps.iter().map(|r| &r.poses).collect();
        let lp = self.log_probs(&r)?;
        let c = self.config.classes.len();
        let mut clips: BTreeMap<usize, (usize, Vec<f64>)> = BTreeMap::new();
        for (u, l) in reps.iter().zip(&lp) {
            let e = clips.entry(u.video).or_insert_with(|| (u.class, vec![0.0; c]));
            for (s, v) in e.1.iter_mut().zip(l) {
                *s += v;
            }
        }
        let mut hit = vec![0usize; c];
        let mut tot = vec![0usize; c];
        for (class, sum) in clips.values() {
            let pred = (0..c).max_by(|&a, &b| sum[a].total_cmp(&sum[b])).unwrap_or(0);
            if *class < c {
                tot[*class] += 1;
                hit[*class] += usize::from(pred == *class);
            }
        }
        let n = clips.len();
        let all = hit.iter().sum::<usize>() as f64 / n as f64;
        Ok((all, (0..c).map(|k| if tot[k] == 0 { f64::NAN } else { hit[k] as f64 / tot[k] as f64 }).collect(), n))
    }

    /// Accuracy on labelled repetitions, overall and per class (NaN for a class with none).
    pub fn accuracy(&self, reps: &[Repetition]) -> Result<(f64, Vec<f64>)> {
        if reps.is_empty() {
            return Err(Error::Input("accuracy: no repetitions".into()));
        }
        let r: Vec<&Poses> = reps.iter().map(|r| &r.poses).collect();
        let (_, pred) = self.features(&r)?;
        let c = self.config.classes.len();
        let mut hit = vec![0usize; c];
        let mut tot = vec![0usize; c];
        for (p, r) in pred.iter().zip(reps) {
            if r.class < c {
                tot[r.class] += 1;
                hit[r.class] += (*p == r.class) as usize;
            }
        }
        let all = hit.iter().sum::<usize>() as f64 / reps.len() as f64;
        Ok((all, (0..c).map(|k| if tot[k] == 0 { f64::NAN } else { hit[k] as f64 / tot[k] as f64 }).collect()))
    }
}

/// The safetensors serialisation of named tensors (sorted by name, deterministic bytes).
fn safetensors_bytes(tensors: &[(String, Tensor)]) -> Result<Vec<u8>> {
    let dir = std::env::temp_dir().join(format!("pmc-eval-{}-{:?}", std::process::id(), std::thread::current().id()));
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io(e.to_string()))?;
    let path = dir.join("w.safetensors");
    let map: std::collections::HashMap<String, Tensor> = tensors.iter().cloned().collect();
    candle_core::safetensors::save(&map, &path).map_err(me)?;
    let b = std::fs::read(&path).map_err(|e| Error::Io(e.to_string()))?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(b)
}

/// Trains a classifier on labelled repetitions (classes index `config.classes`). `progress` gets
/// (epoch, mean loss) after each epoch.
pub fn train(
    config: ClassifierConfig,
    reps: &[Repetition],
    opts: &TrainOptions,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<(Classifier, TrainReport)> {
    let t0 = std::time::Instant::now();
    if reps.is_empty() {
        return Err(Error::Input("train: no repetitions".into()));
    }
    if opts.epochs == 0 || opts.batch == 0 || !(opts.lr.is_finite() && opts.lr > 0.0) || !(0.0..0.5).contains(&opts.crop) {
        return Err(Error::Input("train: epochs, batch > 0, lr > 0, crop in [0, 0.5)".into()));
    }
    if reps.iter().any(|r| r.class >= config.classes.len()) {
        return Err(Error::Input("train: a repetition's class is outside the config's classes".into()));
    }
    let model = Classifier::init(config, opts.seed)?;
    let params = ParamsAdamW { lr: opts.lr, weight_decay: opts.weight_decay, ..ParamsAdamW::default() };
    let mut opt = AdamW::new(model.vars(), params).map_err(me)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5eed_c1a5);
    let mut order: Vec<usize> = (0..reps.len()).collect();
    let mut last_loss = f64::NAN;
    for epoch in 0..opts.epochs {
        order.shuffle(&mut rng);
        let mut tot = 0.0;
        let mut nb = 0usize;
        for chunk in order.chunks(opts.batch) {
            let cropped: Vec<Poses> = chunk
                .iter()
                .map(|&i| {
                    let p = &reps[i].poses;
                    let n = p.len();
                    let m = ((n as f64) * opts.crop).floor() as usize;
                    if m == 0 || n < 4 {
                        return p.clone();
                    }
                    let a = rng.random_range(0..=m);
                    let b = n - rng.random_range(0..=m);
                    if b > a + 1 { p[a..b].to_vec() } else { p.clone() }
                })
                .collect();
            let refs: Vec<&Poses> = cropped.iter().collect();
            let x = model.input(&refs)?;
            let y: Vec<u32> = chunk.iter().map(|&i| reps[i].class as u32).collect();
            let y = Tensor::from_vec(y, chunk.len(), &model.device).map_err(me)?;
            let (_, logits) = model.forward(&x)?;
            let loss = candle_nn::loss::cross_entropy(&logits, &y).map_err(me)?;
            let lv = loss.to_scalar::<f32>().map_err(me)? as f64;
            if !lv.is_finite() {
                return Err(Error::Model(format!("training diverged at epoch {epoch} (loss {lv})")));
            }
            opt.backward_step(&loss).map_err(me)?;
            tot += lv;
            nb += 1;
        }
        last_loss = tot / nb.max(1) as f64;
        progress(epoch, last_loss);
    }
    let (train_acc, _) = model.accuracy(reps)?;
    let rep = TrainReport { train_repetitions: reps.len(), final_train_loss: last_loss, train_accuracy: train_acc, seconds: t0.elapsed().as_secs_f64() };
    Ok((model, rep))
}
