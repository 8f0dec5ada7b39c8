//! The description network (candle, CPU): per-unit encoder, temporal context over a window of WS
//! units, and outputs over blank + concepts at the 2K - 1 positions (K units, K - 1 boundaries).

use crate::features::{FeatureNorm, Unit, DIM};
use crate::tensor::{checked_var, detached_copy, me};
use crate::DescribeError;
use candle_core::{Device, Tensor, Var};
use pmc_motion::Sequence;
use pmc_primitives::ExtractParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which temporal context module.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Context {
    /// A 1D convolution of width WS over the unit sequence, then a pointwise layer (residual).
    Conv,
    /// Single-head self-attention restricted to |i - j| <= WS / 2 (residual), then a pointwise layer.
    Attention,
}

/// What the model's units are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputKind {
    /// Primitives from `pmc-primitives` extraction.
    Primitives,
    /// Fixed-length least-squares cubic pieces of this many frames.
    Fixed(usize),
    /// Raw frames (the baseline).
    Frames,
}

impl InputKind {
    /// Units of a prepared (canonical) sequence; primitives are extracted with `ep`.
    pub fn units(self, seq: &Sequence, ep: &ExtractParams) -> Result<Vec<Unit>, DescribeError> {
        let u = match self {
            InputKind::Fixed(n) => crate::features::fixed_units(seq, n),
            InputKind::Frames => crate::features::frames_as_units(seq),
            InputKind::Primitives => crate::features::primitive_units(seq, ep)?,
        };
        if u.is_empty() {
            return Err(DescribeError::Input("sequence too short for any unit".into()));
        }
        Ok(u)
    }
}

pub(crate) const CONFIG_FORMAT: &str = "pmc-describe-model";

/// Everything needed to rebuild a model besides its weights (saved as config.json).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    pub format: String,
    pub version: u32,
    /// Concept names; symbol k + 1 is concepts[k], symbol 0 the blank.
    pub concepts: Vec<String>,
    /// Context window in units.
    pub ws: usize,
    pub hidden: usize,
    pub context: Context,
    pub input: InputKind,
    pub norm: FeatureNorm,
    /// The `pmc_primitives::ExtractParams` the model was trained with (primitive input only):
    /// describe time extracts with exactly these, never with whatever the current default is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extract: Option<serde_json::Value>,
    /// Free-form notes (training data, seed, command).
    #[serde(default)]
    pub notes: BTreeMap<String, serde_json::Value>,
    /// The learnt phase counter's hyper-parameters when the model has one ([`crate::phase`]);
    /// its tensors are saved with the prefix `phase.`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<crate::phase::PhaseConfig>,
    /// A committee's further voters (see [`Model::committee`]): each a complete single model
    /// (network, feature normalisation, phase counter) of the same concepts and extraction,
    /// trained with its own seed and early-stopping split. Voter k's tensors (k = 1, 2, ...) are
    /// saved with the prefix `voter{k}.`. Empty for a single model (and absent from its file).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub voters: Vec<ModelConfig>,
    /// The span classifier that names each described block together with the network
    /// ([`crate::classify`]; the describer averages the two distributions). One per model,
    /// committees included (it is fitted once, on every training video); None in models trained
    /// without one, which name blocks by the network alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub classifier: Option<crate::classify::SpanClassifier>,
    /// The open vocabulary ([`crate::vocab`]): one prototype per concept in a space of
    /// phase-free span features, so that a block matching none is called unknown, plus the
    /// concepts taught from examples (`pmc concepts add`), which only it knows. None in models
    /// without one: every block keeps the network's name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vocabulary: Option<crate::vocab::Vocabulary>,
}

impl ModelConfig {
    pub fn new(concepts: Vec<String>, ws: usize, hidden: usize, context: Context, input: InputKind, norm: FeatureNorm) -> Self {
        ModelConfig {
            format: CONFIG_FORMAT.into(),
            version: 1,
            concepts,
            ws,
            hidden,
            context,
            input,
            norm,
            extract: None,
            notes: BTreeMap::new(),
            phase: None,
            voters: Vec::new(),
            classifier: None,
            vocabulary: None,
        }
    }

    /// Records the extraction parameters (primitive input).
    pub fn with_extract(mut self, p: &ExtractParams) -> Self {
        self.extract = serde_json::to_value(p).ok();
        self
    }

    /// The saved extraction parameters ([`ExtractParams::from_saved`]: fields the saved set lacks
    /// take their value in [`ExtractParams::unsaved_baseline`], so a model keeps the primitives it
    /// was trained on when defaults change; a set that uses a removed option is refused).
    /// Primitive models without saved parameters are an error.
    pub fn extract_params(&self) -> Result<ExtractParams, DescribeError> {
        let saved = self
            .extract
            .as_ref()
            .ok_or_else(|| DescribeError::Model("primitive model has no saved extraction parameters".into()))?;
        ExtractParams::from_saved(saved).map_err(|e| DescribeError::Model(e.to_string()))
    }

    pub(crate) fn num_symbols(&self) -> usize {
        self.concepts.len() + 1
    }

    pub fn validate(&self) -> Result<(), DescribeError> {
        if self.format != CONFIG_FORMAT {
            return Err(DescribeError::Model(format!("config format '{}' is not '{CONFIG_FORMAT}'", self.format)));
        }
        if self.concepts.is_empty() {
            return Err(DescribeError::Model("config lists no concepts".into()));
        }
        if self.ws == 0 || self.ws % 2 == 0 || self.ws > 99 {
            return Err(DescribeError::Model(format!("window size {} must be odd, 1..99", self.ws)));
        }
        if self.hidden == 0 || self.hidden > 4096 {
            return Err(DescribeError::Model(format!("hidden size {} out of range", self.hidden)));
        }
        if self.input == InputKind::Primitives {
            self.extract_params()?;
        }
        if let Some(c) = &self.classifier {
            c.validate()?;
            if c.concepts != self.concepts {
                return Err(DescribeError::Model(format!(
                    "the span classifier's concepts ({}) are not the model's ({})",
                    c.concepts.join(", "),
                    self.concepts.join(", ")
                )));
            }
        }
        if let Some(v) = &self.vocabulary {
            v.validate()?;
            let known: Vec<&str> = v.prototypes.iter().filter(|p| !p.taught).map(|p| p.concept.as_str()).collect();
            if known != self.concepts.iter().map(String::as_str).collect::<Vec<_>>() {
                return Err(DescribeError::Model(format!(
                    "the vocabulary's learnt concepts ({}) are not the model's ({})",
                    known.join(", "),
                    self.concepts.join(", ")
                )));
            }
        }
        self.norm.validate()
    }
}

/// The network: named parameters plus its config, its phase counter and a committee's further
/// voters.
pub struct Model {
    pub config: ModelConfig,
    params: BTreeMap<String, Var>,
    device: Device,
    /// The learnt phase counter (present exactly when `config.phase` is).
    phase: Option<crate::phase::PhaseCounter>,
    /// A committee's further voters (present exactly as `config.voters`).
    voters: Vec<Model>,
}

impl Model {
    /// Parameter names and shapes for a config.
    fn shapes(c: &ModelConfig) -> Vec<(String, Vec<usize>)> {
        let (h, v) = (c.hidden, c.num_symbols());
        let mut s = vec![
            ("enc1.w".to_string(), vec![DIM, h]),
            ("enc1.b".to_string(), vec![h]),
            ("enc2.w".to_string(), vec![h, h]),
            ("enc2.b".to_string(), vec![h]),
        ];
        match c.context {
            Context::Conv => {
                s.push(("ctx.conv.w".into(), vec![h, h, c.ws]));
                s.push(("ctx.conv.b".into(), vec![h]));
            }
            Context::Attention => {
                for n in ["q", "k", "v", "o"] {
                    s.push((format!("ctx.att.{n}"), vec![h, h]));
                }
            }
        }
        s.extend([
            ("ctx.ff.w".to_string(), vec![h, h]),
            ("ctx.ff.b".to_string(), vec![h]),
            ("bnd.w".to_string(), vec![2 * h, h]),
            ("bnd.b".to_string(), vec![h]),
            ("out.w".to_string(), vec![h, v]),
            ("out.b".to_string(), vec![v]),
        ]);
        s
    }

    /// A freshly initialised model (Xavier-uniform weights from ChaCha8 with `seed`, zero biases).
    pub fn init(config: ModelConfig, seed: u64) -> Result<Model, DescribeError> {
        config.validate()?;
        let device = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = BTreeMap::new();
        for (name, shape) in Self::shapes(&config) {
            let n: usize = shape.iter().product();
            let data: Vec<f32> = if shape.len() == 1 {
                vec![0.0; n]
            } else {
                let (fan_in, fan_out) = if shape.len() == 3 {
                    (shape[1] * shape[2], shape[0] * shape[2])
                } else {
                    (shape[0], shape[1])
                };
                let a = (6.0 / (fan_in + fan_out) as f64).sqrt() as f32;
                (0..n).map(|_| rng.random_range(-a..a)).collect()
            };
            let t = Tensor::from_vec(data, shape.as_slice(), &device).map_err(me)?;
            params.insert(name, Var::from_tensor(&t).map_err(me)?);
        }
        Ok(Model { config, params, device, phase: None, voters: Vec::new() })
    }

    /// Attaches a trained phase counter (recorded in the config).
    pub fn with_phase(mut self, phase: crate::phase::PhaseCounter) -> Model {
        self.config.phase = Some(phase.config.clone());
        self.phase = Some(phase);
        self
    }

    /// The learnt phase counter, when the model has one.
    pub fn phase(&self) -> Option<&crate::phase::PhaseCounter> {
        self.phase.as_ref()
    }

    /// Rebuilds a model from config JSON text and safetensors bytes, checking every shape.
    pub fn from_bytes(config_json: &str, weights: &[u8]) -> Result<Model, DescribeError> {
        let value: serde_json::Value =
            serde_json::from_str(config_json).map_err(|e| DescribeError::Model(format!("config.json: {e}")))?;
        refuse_ensembles(&value)?;
        let config: ModelConfig =
            serde_json::from_str(config_json).map_err(|e| DescribeError::Model(format!("config.json: {e}")))?;
        let device = Device::Cpu;
        let tensors = candle_core::safetensors::load_buffer(weights, &device)
            .map_err(|e| DescribeError::Model(format!("weights: {e}")))?;
        Self::from_tensor_map(config, &tensors)
    }

    /// A model (and its voters) from its config and a map of its tensors.
    fn from_tensor_map(mut config: ModelConfig, tensors: &std::collections::HashMap<String, Tensor>) -> Result<Model, DescribeError> {
        config.validate()?;
        let device = Device::Cpu;
        // The voters' configs come back from the loaded voters (`with_voters`).
        let voter_configs = std::mem::take(&mut config.voters);
        let params = Self::params_from(&config, tensors, "")?;
        let phase = match &config.phase {
            Some(pc) => Some(crate::phase::PhaseCounter::from_tensors(pc.clone(), crate::features::J, tensors)?),
            None => None,
        };
        let mut voters = Vec::with_capacity(voter_configs.len());
        for (k, vc) in voter_configs.into_iter().enumerate() {
            if !vc.voters.is_empty() {
                return Err(DescribeError::Model(format!("config.json: voter {} has voters of its own", k + 1)));
            }
            let prefix = format!("voter{}.", k + 1);
            let sub: std::collections::HashMap<String, Tensor> =
                tensors.iter().filter_map(|(n, t)| n.strip_prefix(&prefix).map(|r| (r.to_string(), t.clone()))).collect();
            let v = Self::from_tensor_map(vc, &sub).map_err(|e| DescribeError::Model(format!("voter {}: {e}", k + 1)))?;
            voters.push(v);
        }
        let model = Model { config, params, device, phase, voters: Vec::new() };
        model.with_voters(voters)
    }

    /// A committee: `first` and the `rest` each describe a sequence and the description with
    /// the smallest summed token edit distance to the others is taken (the medoid; ties go to the
    /// earliest member), see [`crate::Describer`]. The members must be single
    /// models (no voters of their own) of the same concepts, input kind and extraction; each
    /// keeps its own network, feature normalisation and phase counter. No `rest`: `first` as it is.
    pub fn committee(first: Model, rest: Vec<Model>) -> Result<Model, DescribeError> {
        if !first.voters.is_empty() {
            return Err(DescribeError::Model("committee members must not have voters of their own".into()));
        }
        first.with_voters(rest)
    }

    fn with_voters(mut self, voters: Vec<Model>) -> Result<Model, DescribeError> {
        for v in &voters {
            if !v.voters.is_empty()
                || v.config.concepts != self.config.concepts
                || v.config.input != self.config.input
                || v.config.extract != self.config.extract
            {
                return Err(DescribeError::Model(
                    "committee voters must be single models with the same concepts, input and extraction".into(),
                ));
            }
        }
        let mut cfgs: Vec<ModelConfig> = voters.iter().map(|v| v.config.clone()).collect();
        for c in &mut cfgs {
            c.notes.clear();
        }
        self.config.voters = cfgs;
        self.voters = voters;
        Ok(self)
    }

    /// The committee's first member alone (a detached copy without the voters).
    pub fn without_voters(&self) -> Result<Model, DescribeError> {
        let mut m = self.snapshot_single()?;
        m.config.voters.clear();
        Ok(m)
    }

    /// A detached copy of everything but the voters (its config still lists them).
    fn snapshot_single(&self) -> Result<Model, DescribeError> {
        let params = detached_copy(&self.params)?;
        let phase = self.phase.as_ref().map(|p| p.snapshot()).transpose()?;
        Ok(Model { config: self.config.clone(), params, device: self.device.clone(), phase, voters: Vec::new() })
    }

    /// The model with a span classifier naming its blocks (see [`ModelConfig::classifier`]);
    /// an error where its concepts are not the model's.
    pub fn with_classifier(mut self, c: crate::classify::SpanClassifier) -> Result<Model, DescribeError> {
        self.config.classifier = Some(c);
        self.config.validate()?;
        Ok(self)
    }

    /// The model with an open vocabulary (see [`ModelConfig::vocabulary`]); an error where its
    /// learnt concepts are not the model's.
    pub fn with_vocabulary(mut self, v: crate::vocab::Vocabulary) -> Result<Model, DescribeError> {
        self.config.vocabulary = Some(v);
        self.config.validate()?;
        Ok(self)
    }

    /// The open vocabulary, where the model has one.
    pub fn vocabulary(&self) -> Option<&crate::vocab::Vocabulary> {
        self.config.vocabulary.as_ref()
    }

    /// The span classifier, where the model has one.
    pub fn classifier(&self) -> Option<&crate::classify::SpanClassifier> {
        self.config.classifier.as_ref()
    }

    /// A committee's further voters (empty for a single model).
    pub fn voters(&self) -> &[Model] {
        &self.voters
    }

    /// Number of committee members (1 for a single model).
    pub fn num_voters(&self) -> usize {
        1 + self.voters.len()
    }

    /// The tensors `prefix + name` of one network, shapes and values checked.
    fn params_from(
        config: &ModelConfig,
        tensors: &std::collections::HashMap<String, Tensor>,
        prefix: &str,
    ) -> Result<BTreeMap<String, Var>, DescribeError> {
        let mut params = BTreeMap::new();
        for (name, shape) in Self::shapes(config) {
            let v = checked_var(tensors, &format!("{prefix}{name}"), &shape)?;
            params.insert(name, v);
        }
        Ok(params)
    }

    /// Loads `dir/config.json` and `dir/model.safetensors`.
    pub fn load_dir(dir: &std::path::Path) -> Result<Model, DescribeError> {
        let cfg = std::fs::read_to_string(dir.join("config.json"))
            .map_err(|e| DescribeError::Model(format!("{}: {e}", dir.join("config.json").display())))?;
        let w = std::fs::read(dir.join("model.safetensors"))
            .map_err(|e| DescribeError::Model(format!("{}: {e}", dir.join("model.safetensors").display())))?;
        Model::from_bytes(&cfg, &w)
    }

    /// Writes `dir/model.safetensors` and `dir/config.json` (each via a temporary file and rename).
    pub fn save_dir(&self, dir: &std::path::Path) -> Result<(), DescribeError> {
        let io = |e: std::io::Error| DescribeError::Model(format!("{}: {e}", dir.display()));
        std::fs::create_dir_all(dir).map_err(io)?;
        let map = self.tensor_map();
        let tmp = dir.join("model.safetensors.tmp");
        candle_core::safetensors::save(&map, &tmp).map_err(me)?;
        std::fs::rename(&tmp, dir.join("model.safetensors")).map_err(io)?;
        let tmp = dir.join("config.json.tmp");
        std::fs::write(&tmp, self.config_json()?).map_err(io)?;
        std::fs::rename(&tmp, dir.join("config.json")).map_err(io)?;
        Ok(())
    }

    /// Every tensor to save: the network, the phase counter
    /// (`phase.`) and each committee voter's own (`voter{k}.`).
    fn tensor_map(&self) -> std::collections::HashMap<String, Tensor> {
        let mut map: std::collections::HashMap<String, Tensor> =
            self.params.iter().map(|(k, v)| (k.clone(), v.as_tensor().clone())).collect();
        if let Some(ph) = &self.phase {
            map.extend(ph.tensors());
        }
        for (k, v) in self.voters.iter().enumerate() {
            map.extend(v.tensor_map().into_iter().map(|(n, t)| (format!("voter{}.{n}", k + 1), t)));
        }
        map
    }

    pub fn config_json(&self) -> Result<String, DescribeError> {
        serde_json::to_string_pretty(&self.config).map_err(|e| DescribeError::Model(e.to_string()))
    }

    pub fn vars(&self) -> Vec<Var> {
        self.params.values().cloned().collect()
    }

    /// Copies all parameter values from another model of the same config.
    pub(crate) fn copy_from(&mut self, other: &Model) -> Result<(), DescribeError> {
        for (k, v) in &self.params {
            let o = other.params.get(k).ok_or_else(|| DescribeError::Model(format!("missing '{k}'")))?;
            v.set(o.as_tensor()).map_err(me)?;
        }
        Ok(())
    }

    /// A detached deep copy.
    pub(crate) fn snapshot(&self) -> Result<Model, DescribeError> {
        let voters = self.voters.iter().map(|m| m.snapshot()).collect::<Result<Vec<_>, _>>()?;
        Ok(Model { voters, ..self.snapshot_single()? })
    }

    fn p(&self, n: &str) -> &Tensor {
        // Names come from `shapes`, which `init`/`from_bytes` always fill.
        self.params[n].as_tensor()
    }

    fn linear(&self, x: &Tensor, name: &str) -> candle_core::Result<Tensor> {
        x.matmul(self.p(&format!("{name}.w")))?.broadcast_add(self.p(&format!("{name}.b")))
    }

    /// Normalised features (K x DIM, row-major) as a tensor.
    pub(crate) fn input_tensor(&self, feats: &[f32]) -> Result<Tensor, DescribeError> {
        if feats.is_empty() || feats.len() % DIM != 0 {
            return Err(DescribeError::Input(format!("{} feature values is not a positive multiple of {DIM}", feats.len())));
        }
        Tensor::from_slice(feats, (feats.len() / DIM, DIM), &self.device).map_err(me)
    }

    /// Logits (2K - 1 x V) for K units of normalised features. `dropout`: an optional
    /// (K x hidden) mask applied after the encoder during training.
    pub fn forward(&self, x: &Tensor, dropout: Option<&Tensor>) -> Result<Tensor, DescribeError> {
        self.forward_inner(x, dropout).map_err(me)
    }

    /// Each unit's hidden state after the temporal context (K x hidden, row-major): the
    /// representation the output layer reads.
    pub fn hidden_states(&self, feats: &[f32]) -> Result<(Vec<f32>, usize, usize), DescribeError> {
        let x = self.input_tensor(feats)?;
        let c = self.context_inner(&x, None).map_err(me)?;
        let (k, h) = c.dims2().map_err(me)?;
        Ok((c.flatten_all().map_err(me)?.to_vec1().map_err(me)?, k, h))
    }

    fn forward_inner(&self, x: &Tensor, dropout: Option<&Tensor>) -> candle_core::Result<Tensor> {
        let k = x.dim(0)?;
        let c = self.context_inner(x, dropout)?;
        let out_p = self.linear(&c, "out")?; // K x V
        if k == 1 {
            return Ok(out_p);
        }
        let pair = Tensor::cat(&[c.narrow(0, 0, k - 1)?, c.narrow(0, 1, k - 1)?], 1)?;
        let b = self.linear(&pair, "bnd")?.relu()?;
        let out_b = self.linear(&b, "out")?; // K-1 x V
        // Interleave: p0 b0 p1 b1 ... p_{K-1}.
        let v = out_p.dim(1)?;
        let inter = Tensor::stack(&[out_p.narrow(0, 0, k - 1)?, out_b], 1)?.reshape((2 * (k - 1), v))?;
        Tensor::cat(&[inter, out_p.narrow(0, k - 1, 1)?], 0)
    }

    /// Encoder and temporal context: K x hidden.
    fn context_inner(&self, x: &Tensor, dropout: Option<&Tensor>) -> candle_core::Result<Tensor> {
        let k = x.dim(0)?;
        let h = self.config.hidden;
        let mut e = self.linear(x, "enc1")?.relu()?;
        e = self.linear(&e, "enc2")?.relu()?;
        if let Some(m) = dropout {
            e = e.mul(m)?;
        }
        let c = match self.config.context {
            Context::Conv => {
                let ws = self.config.ws;
                let xin = e.t()?.unsqueeze(0)?; // 1 x H x K
                let y = xin.conv1d(self.p("ctx.conv.w"), ws / 2, 1, 1, 1)?; // 1 x H x K
                let y = y.squeeze(0)?.t()?.broadcast_add(self.p("ctx.conv.b"))?;
                (e + y)?.relu()?
            }
            Context::Attention => {
                let q = e.matmul(self.p("ctx.att.q"))?;
                let kk = e.matmul(self.p("ctx.att.k"))?;
                let v = e.matmul(self.p("ctx.att.v"))?;
                let scores = (q.matmul(&kk.t()?)? / (h as f64).sqrt())?;
                let half = (self.config.ws / 2) as i64;
                let mask: Vec<f32> = (0..k)
                    .flat_map(|i| (0..k).map(move |j| if (i as i64 - j as i64).abs() <= half { 0.0 } else { -1e9 }))
                    .collect();
                let mask = Tensor::from_vec(mask, (k, k), x.device())?;
                let att = candle_nn::ops::softmax_last_dim(&(scores + mask)?)?;
                let y = att.matmul(&v)?.matmul(self.p("ctx.att.o"))?;
                (e + y)?
            }
        };
        &c + self.linear(&c, "ctx.ff")?.relu()?
    }

    /// Logits as a row-major Vec (2K - 1) x V.
    pub fn logits(&self, feats: &[f32]) -> Result<(Vec<f32>, usize, usize), DescribeError> {
        let x = self.input_tensor(feats)?;
        let y = self.forward(&x, None)?;
        let (t, v) = y.dims2().map_err(me)?;
        let data: Vec<f32> = y.flatten_all().map_err(me)?.to_vec1().map_err(me)?;
        Ok((data, t, v))
    }

    /// Units of a prepared sequence as the model reads them (primitives with its saved
    /// extraction parameters).
    pub fn units(&self, prep: &Sequence) -> Result<Vec<Unit>, DescribeError> {
        let ep = if self.config.input == InputKind::Primitives { self.config.extract_params()? } else { ExtractParams::default() };
        self.config.input.units(prep, &ep)
    }

    /// Unit features normalised as the network was trained on them.
    pub fn features(&self, units: &[Unit]) -> Result<Vec<f32>, DescribeError> {
        let mut f = crate::features::unit_features(units)?;
        self.config.norm.apply(&mut f);
        Ok(f)
    }

    /// A dropout mask (K x hidden) with keep probability 1 - p, scaled by 1 / (1 - p).
    pub(crate) fn dropout_mask(&self, k: usize, p: f32, rng: &mut ChaCha8Rng) -> Result<Tensor, DescribeError> {
        let h = self.config.hidden;
        let keep = 1.0 - p;
        let m: Vec<f32> = (0..k * h).map(|_| if rng.random::<f32>() < keep { 1.0 / keep } else { 0.0 }).collect();
        Tensor::from_vec(m, (k, h), &self.device).map_err(me)
    }

    pub fn device(&self) -> &Device {
        &self.device
    }
}

/// Models saved with `"members": N > 1` (an ensemble whose networks' probabilities were averaged,
/// a variant pmc no longer has) are refused; `"members": 1` (a single network) loads as before.
fn refuse_ensembles(config: &serde_json::Value) -> Result<(), DescribeError> {
    let voters = config.get("voters").and_then(|v| v.as_array()).into_iter().flatten();
    for c in std::iter::once(config).chain(voters) {
        match c.get("members") {
            None => {}
            Some(m) if m.as_u64() == Some(1) => {}
            Some(m) => {
                return Err(DescribeError::Model(format!(
                    "config.json: an ensemble of {m} networks, which this version of pmc cannot describe with; retrain the model (a committee: pmc train --committee N)"
                )))
            }
        }
    }
    Ok(())
}
