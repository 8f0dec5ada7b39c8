//! The training recipe used by `pmc train` and by cross-validation in `pmc eval describe`.
//!
//! * A seeded video-level split of the *training* videos into fit and early-stopping parts (the
//!   caller's validation fold is never seen here).
//! * Units of every training video are extracted once per augmentation variant (time-stretch by
//!   resampling the keypoints before extraction, left-right mirror) and cached.
//! * Every epoch draws fresh examples from the cache: random crops of consecutive complete
//!   repetitions (transcript `concept xn`), whole videos with their transcripts, and mixes of 2-3
//!   pieces of different concepts; small feature noise is added in training.
//! * The low-resource variant: boundary annotations of only k repetitions per concept, transcripts
//!   for the rest, then self-training rounds (align, extract, filter, retrain) while the
//!   early-stopping loss improves.

use crate::ctc::label_symbols;
use crate::features::{mirror, resample, unit_features, Unit, DIM};
use crate::model::{Context, InputKind, Model, ModelConfig};
use crate::describer::aligned_blocks;
use crate::train::{train_epochs, EpochLog, Example, TrainParams};
use crate::DescribeError;
use pmc_motion::{Labels, Sequence};
use pmc_primitives::ExtractParams;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Augmentation settings.
#[derive(Clone, Debug)]
pub struct Augment {
    /// Time-stretch factors (1.0 is always included).
    pub stretches: Vec<f64>,
    pub mirror: bool,
    /// Crops of consecutive repetitions per video per epoch.
    pub crops_per_video: usize,
    /// Most repetitions in a crop.
    pub max_crop_reps: usize,
    /// Extra frames (at most) before the first / after the last repetition of a crop.
    pub margin: usize,
    /// Mixes per epoch.
    pub mixes: usize,
}

impl Default for Augment {
    fn default() -> Self {
        Augment {
            stretches: vec![0.7, 0.85, 1.0, 1.2, 1.4],
            mirror: true,
            crops_per_video: 4,
            max_crop_reps: 8,
            margin: 15,
            mixes: 60,
        }
    }
}

impl Augment {
    /// No augmentation: identity variant only, whole videos and mixes of whole runs.
    pub fn none() -> Self {
        Augment { stretches: vec![1.0], mirror: false, ..Augment::default() }
    }
}

/// One augmentation variant of a video (stretched, possibly mirrored): raw unit features and each
/// unit's frame span (frames of the stretched sequence) and the stretch factor.
#[derive(Clone, Debug)]
pub struct Variant {
    pub(crate) factor: f64,
    pub(crate) feats: Vec<f32>,
    pub(crate) spans: Vec<(usize, usize)>,
}

impl Variant {
    /// Rows whose unit midpoint lies in original frames [a, b).
    fn rows(&self, a: usize, b: usize) -> (usize, usize) {
        let (fa, fb) = (a as f64 * self.factor, b as f64 * self.factor);
        let mut lo = self.spans.len();
        let mut hi = 0;
        for (i, &(s, e)) in self.spans.iter().enumerate() {
            let m = 0.5 * (s + e) as f64;
            if m >= fa && m < fb {
                lo = lo.min(i);
                hi = i + 1;
            }
        }
        (lo, hi.max(lo))
    }
    fn slice(&self, lo: usize, hi: usize) -> &[f32] {
        &self.feats[lo * DIM..hi * DIM]
    }
}

/// All variants of one video; `variants[0]` is the identity.
#[derive(Clone, Debug)]
pub struct Cached {
    pub(crate) variants: Vec<Variant>,
}

/// Extracts the units of every video under every variant of `aug` (identity first).
pub(crate) fn build_cache(
    videos: &[(Sequence, Labels)],
    kind: InputKind,
    ep: &ExtractParams,
    aug: &Augment,
) -> Result<Vec<Cached>, DescribeError> {
    let mut factors = vec![1.0];
    factors.extend(aug.stretches.iter().copied().filter(|f| (f - 1.0).abs() > 1e-9 && *f > 0.0));
    let mirrors: &[bool] = if aug.mirror { &[false, true] } else { &[false] };
    videos
        .iter()
        .map(|(s, _)| {
            let mut variants = Vec::new();
            for &m in mirrors {
                let base = if m { mirror(s) } else { s.clone() };
                for &f in &factors {
                    let seq = resample(&base, f);
                    let u = kind.units(&seq, ep)?;
                    variants.push(Variant {
                        factor: seq.num_frames() as f64 / s.num_frames().max(1) as f64,
                        feats: unit_features(&u)?,
                        spans: u.iter().map(|x| (x.start_frame, x.end_frame)).collect(),
                    });
                }
            }
            Ok(Cached { variants })
        })
        .collect()
}

/// A repetition with a known span: (start, end, concept, index of the token in the transcript).
pub(crate) type Cycle = (usize, usize, String, usize);

/// A training video as the epoch sampler sees it.
#[derive(Clone, Debug)]
pub(crate) struct Item {
    pub(crate) video: usize,
    pub(crate) transcript: Vec<String>,
    /// Known repetition spans (annotated or pseudo-labelled), in order.
    pub(crate) cycles: Vec<Cycle>,
    /// A clip label without a count: `transcript` is one concept, the target one or more
    /// repetitions of it; never part of a mix.
    pub(crate) one_or_more: bool,
    /// The weight of this item's examples in the training loss.
    pub(crate) weight: f64,
}

/// A random piece of an item: a crop of consecutive known repetitions (when it has any, with
/// probability 1 - p_whole) or the whole video. Returns (raw features, tokens).
fn piece(
    it: &Item,
    cache: &[Cached],
    aug: &Augment,
    p_whole: f64,
    rng: &mut ChaCha8Rng,
) -> Option<(Vec<f32>, Vec<String>)> {
    let c = &cache[it.video];
    let v = &c.variants[rng.random_range(0..c.variants.len())];
    if it.cycles.is_empty() || rng.random_bool(p_whole) {
        return Some((v.feats.clone(), it.transcript.clone()));
    }
    let i0 = rng.random_range(0..it.cycles.len());
    let want = rng.random_range(1..=aug.max_crop_reps.max(1));
    let mut i1 = i0 + 1;
    while i1 < it.cycles.len() && i1 - i0 < want && it.cycles[i1].3 == it.cycles[i1 - 1].3 + 1 {
        i1 += 1;
    }
    let a = it.cycles[i0].0.saturating_sub(rng.random_range(0..=aug.margin));
    // Do not run into the previous / next repetition's frames.
    let a = if i0 > 0 { a.max(it.cycles[i0 - 1].1.min(it.cycles[i0].0)) } else { a };
    let mut b = it.cycles[i1 - 1].1 + rng.random_range(0..=aug.margin);
    if i1 < it.cycles.len() {
        b = b.min(it.cycles[i1].0.max(it.cycles[i1 - 1].1));
    }
    let (lo, hi) = v.rows(a, b);
    let n = i1 - i0;
    if hi < lo + n {
        return None;
    }
    Some((v.slice(lo, hi).to_vec(), it.cycles[i0..i1].iter().map(|c| c.2.clone()).collect()))
}

/// One epoch's examples: per item `crops_per_video` pieces (crops, or the whole video) and one
/// whole video, plus `aug.mixes` mixes of 2-3 pieces of different concepts.
pub(crate) fn epoch_examples(
    items: &[Item],
    cache: &[Cached],
    concepts: &[String],
    aug: &Augment,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<Example>, DescribeError> {
    let mut out = Vec::new();
    for it in items {
        let n = if it.cycles.is_empty() { 1 } else { aug.crops_per_video };
        for k in 0..n + usize::from(!it.cycles.is_empty()) {
            let pw = if k == n { 1.0 } else { 0.0 };
            if let Some((f, t)) = piece(it, cache, aug, pw, rng) {
                let labels = label_symbols(&t, concepts)?;
                let ex = if it.one_or_more { Example::one_or_more(f, labels[0]) } else { Example::new(f, labels) };
                out.push(Example { weight: it.weight, ..ex });
            }
        }
    }
    for _ in 0..aug.mixes {
        let parts = if rng.random_bool(0.5) { 2 } else { 3 };
        let mut order: Vec<usize> = (0..items.len()).collect();
        order.shuffle(rng);
        let mut used: Vec<&str> = Vec::new();
        let (mut f, mut t) = (Vec::new(), Vec::new());
        for i in order {
            if used.len() == parts {
                break;
            }
            let first = items[i].transcript.first().map(String::as_str).unwrap_or("");
            if items[i].one_or_more || used.contains(&first) || items[i].transcript.iter().any(|x| x != first) {
                continue;
            }
            if let Some((pf, pt)) = piece(&items[i], cache, aug, 0.2, rng) {
                f.extend(pf);
                t.extend(pt);
                used.push(first);
            }
        }
        if used.len() >= 2 {
            out.push(Example::new(f, label_symbols(&t, concepts)?));
        }
    }
    Ok(out)
}

#[derive(Clone, Debug)]
pub struct RecipeParams {
    pub ws: usize,
    pub hidden: usize,
    pub context: Context,
    pub input: InputKind,
    /// Primitive extraction of the training and described sequences (saved in the model's config).
    /// Default: [`ExtractParams::without_period_prior`] (lambda 20000, no period prior), not
    /// `ExtractParams::default()`: the network describes better from those primitives, although
    /// the period prior's are more consistent per repetition (figures in the crate README).
    pub extract: ExtractParams,
    pub augment: Augment,
    /// None: every annotated repetition; Some(k): k per concept.
    pub singles_per_concept: Option<usize>,
    pub self_train_rounds: usize,
    /// Fraction of the training videos held out for early stopping.
    pub val_fraction: f64,
    pub train: TrainParams,
    pub seed: u64,
    /// Members of a trained committee (>= 1; see [`Model::committee`]): complete models (network,
    /// feature normalisation, phase counter) trained by this recipe with seeds `seed`, `seed` +
    /// D, `seed` + 2D, ... (D a fixed odd constant), so each has its own early-stopping split,
    /// initialisation and example draws; at describe time each describes the sequence and the
    /// medoid description is kept. Member 0 is exactly the model `committee = 1` trains.
    pub committee: usize,
    /// The learnt phase counter ([`crate::phase`]), trained on every training video's annotated
    /// repetitions after the network (its seed is offset by `seed`); None: no phase counter.
    /// Only with full annotations: with `singles_per_concept` the unannotated repetitions would
    /// be taught as rest, so none is trained.
    pub phase: Option<crate::phase::PhaseConfig>,
    /// The last `train_only` videos are extra training material (synthesised ones): fitted on,
    /// but never held out for early stopping, and left out of the feature normalisation, which
    /// is fitted on real videos only.
    pub train_only: usize,
    /// Of those `train_only` extra videos, the last `val_extra` are early-stopping videos instead
    /// (whole, beside the real ones), not fitted on: so the epoch is chosen for both kinds of
    /// input the model will be asked to describe.
    pub val_extra: usize,
    /// The `clip_labelled` videos just before the `train_only` ones are real clips with a clip
    /// label only (`Labels::exercise` the concept, no repetitions: Penn Action): their target is
    /// "one or more repetitions of it" ([`crate::ctc::ctc_loss_one_or_more`]). They get their own
    /// early-stopping share (`val_fraction` of them, weighted to count as much as the annotated
    /// videos' early-stopping examples together), join the feature normalisation, and are never
    /// part of a mix, the phase counter's data or self-training.
    pub clip_labelled: usize,
    /// The weight of a clip-labelled video's examples in the training loss (annotated and
    /// synthesised ones weigh 1).
    pub clip_weight: f64,
    /// Also fit the span classifier that names the described blocks with the network
    /// ([`crate::classify`], [`ModelConfig::classifier`]) on every real training video's blocks
    /// of annotated repetitions and whole clip-labelled videos, each with its mirror image
    /// (once for a committee).
    pub classifier: bool,
    /// Also fit the open vocabulary ([`crate::vocab`], [`ModelConfig::vocabulary`]) on the same
    /// spans as the span classifier (once for a committee), where there are three concepts at
    /// least (its calibration leaves each out in turn).
    pub vocabulary: bool,
}

impl Default for RecipeParams {
    fn default() -> Self {
        RecipeParams {
            ws: 9,
            hidden: 48,
            context: Context::Conv,
            input: InputKind::Primitives,
            extract: ExtractParams::without_period_prior(),
            augment: Augment::default(),
            singles_per_concept: None,
            self_train_rounds: 2,
            val_fraction: 0.15,
            train: TrainParams::default(),
            seed: 0,
            committee: 1,
            phase: Some(crate::phase::PhaseConfig::default()),
            train_only: 0,
            val_extra: 0,
            clip_labelled: 0,
            clip_weight: 1.0,
            classifier: true,
            vocabulary: true,
        }
    }
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RecipeReport {
    /// Real videos fitted on.
    pub train_videos: usize,
    /// Extra (synthesised) videos fitted on ([`RecipeParams::train_only`]).
    pub extra_videos: usize,
    /// Extra videos used for early stopping ([`RecipeParams::val_extra`]).
    pub extra_val_videos: usize,
    pub val_videos: usize,
    /// Clip-labelled videos fitted on and held out for early stopping
    /// ([`RecipeParams::clip_labelled`]).
    #[serde(default)]
    pub clip_videos: usize,
    #[serde(default)]
    pub clip_val_videos: usize,
    pub singles: usize,
    /// (round, best early-stopping loss, pseudo-labelled repetitions used).
    pub rounds: Vec<(usize, f64, usize)>,
    pub best_epochs: Vec<usize>,
    pub seconds: f64,
    pub cache_seconds: f64,
    /// Seconds spent training the phase counter (0 when none).
    #[serde(default)]
    pub phase_seconds: f64,
    /// Seconds spent fitting the span classifier and the open vocabulary (0 when neither).
    #[serde(default)]
    pub classifier_seconds: f64,
}

/// Seed step between committee members ([`RecipeParams::committee`]).
pub(crate) const COMMITTEE_SEED_STEP: u64 = 0x9E37_79B9_7F4A_7C15;

/// Trains a model on prepared, labelled videos with the recipe. `cache`: the output of
/// [`build_cache`] for these videos with `p.input`, `p.extract`, `p.augment` (built here if None).
pub fn train_recipe(
    videos: &[(Sequence, Labels)],
    cache: Option<&[Cached]>,
    concepts: &[String],
    p: &RecipeParams,
    progress: &mut dyn FnMut(&str, &EpochLog),
) -> Result<(Model, RecipeReport), DescribeError> {
    if p.committee > 1 {
        let start = std::time::Instant::now();
        // The members share the videos and augmentation, so their unit cache is built once.
        let built;
        let cache = match cache {
            Some(c) => c,
            None => {
                built = build_cache(videos, p.input, &p.extract, &p.augment)?;
                &built[..]
            }
        };
        let mut models = Vec::with_capacity(p.committee);
        let mut report = RecipeReport::default();
        for k in 0..p.committee as u64 {
            let pk = RecipeParams {
                committee: 1,
                classifier: false,
                vocabulary: false,
                seed: p.seed.wrapping_add(k.wrapping_mul(COMMITTEE_SEED_STEP)),
                ..p.clone()
            };
            let (m, r) = train_recipe(videos, Some(cache), concepts, &pk, &mut |tag, l| progress(&format!("voter {k} {tag}"), l))?;
            if k == 0 {
                report = r;
                report.cache_seconds = start.elapsed().as_secs_f64() - report.seconds;
            } else {
                report.rounds.extend(r.rounds);
                report.best_epochs.extend(r.best_epochs);
                report.phase_seconds += r.phase_seconds;
            }
            models.push(m);
        }
        let first = models.remove(0);
        let mut model = Model::committee(first, models)?;
        model = attach_naming(model, videos, p, concepts, &mut report)?;
        report.seconds = start.elapsed().as_secs_f64();
        return Ok((model, report));
    }
    let start = std::time::Instant::now();
    if p.clip_labelled + p.train_only > videos.len() {
        return Err(DescribeError::Input(format!(
            "{} clip-labelled and {} extra videos declared, but only {} videos given",
            p.clip_labelled,
            p.train_only,
            videos.len()
        )));
    }
    // Two real videos at least: one to fit, one to stop early on.
    if videos.len() - p.train_only < 2 || (p.clip_labelled == 0 && videos.len() < p.train_only + 2) {
        return Err(DescribeError::Input("need at least 2 labelled real videos to train".into()));
    }
    if p.val_extra > p.train_only {
        return Err(DescribeError::Input(format!("val_extra ({}) must be <= train_only ({})", p.val_extra, p.train_only)));
    }
    let n_real = videos.len() - p.train_only;
    let n_ann = n_real - p.clip_labelled;
    let n_fit = videos.len() - p.val_extra;
    let built;
    let cache = match cache {
        Some(c) if c.len() == videos.len() => c,
        Some(_) => return Err(DescribeError::Input("cache does not match the videos".into())),
        None => {
            built = build_cache(videos, p.input, &p.extract, &p.augment)?;
            &built[..]
        }
    };
    let cache_seconds = start.elapsed().as_secs_f64();
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let mut idx: Vec<usize> = (0..n_ann).collect();
    idx.shuffle(&mut rng);
    // Annotated videos held out for early stopping: a share of them where there are two or more.
    let n_val = if n_ann >= 2 { ((n_ann as f64 * p.val_fraction).round() as usize).clamp(1, n_ann - 1) } else { 0 };
    let (val_i, tr_i) = idx.split_at(n_val);
    let mut tr_i = tr_i.to_vec();
    // Clip-labelled videos: their own early-stopping share (own generator, so adding clips does
    // not change the annotated videos' split).
    let mut crng = ChaCha8Rng::seed_from_u64(p.seed ^ 0xc11b);
    let mut cidx: Vec<usize> = (n_ann..n_real).collect();
    cidx.shuffle(&mut crng);
    let n_cval = if cidx.len() >= 2 { ((cidx.len() as f64 * p.val_fraction).round() as usize).clamp(1, cidx.len() - 1) } else { 0 };
    let (cval_i, ctr_i) = cidx.split_at(n_cval);
    tr_i.extend_from_slice(ctr_i);
    tr_i.sort();
    let real_tr = tr_i.clone();
    tr_i.extend(n_real..n_fit);
    let is_clip = |v: usize| v >= n_ann && v < n_real;
    let all_cycles = |v: usize| -> Vec<Cycle> {
        let l = &videos[v].1;
        l.cycles.iter().zip(&l.cycle_types).enumerate().map(|(k, (&(a, b), c))| (a, b, c.clone(), k)).collect()
    };
    // Boundary annotations that may be used.
    let mut known: Vec<Vec<Cycle>> = vec![Vec::new(); videos.len()];
    match p.singles_per_concept {
        None => {
            for &v in &tr_i {
                known[v] = all_cycles(v);
            }
        }
        Some(k) => {
            for c in concepts {
                let mut all: Vec<(usize, Cycle)> =
                    tr_i.iter().flat_map(|&v| all_cycles(v).into_iter().filter(|x| &x.2 == c).map(move |x| (v, x))).collect();
                all.shuffle(&mut rng);
                for (v, x) in all.into_iter().take(k) {
                    known[v].push(x);
                }
            }
            for k in known.iter_mut() {
                k.sort_by_key(|x| x.3);
            }
            // Extra (synthesised) videos come with every boundary.
            for v in n_real..n_fit {
                known[v] = all_cycles(v);
            }
        }
    }
    let singles: usize = known.iter().map(|k| k.len()).sum();
    let items_with = |known: &[Vec<Cycle>]| -> Vec<Item> {
        tr_i.iter()
            .map(|&v| {
                let clip = is_clip(v);
                let transcript = if clip { vec![videos[v].1.exercise.clone()] } else { videos[v].1.cycle_types.clone() };
                Item { video: v, transcript, cycles: known[v].clone(), one_or_more: clip, weight: if clip { p.clip_weight } else { 1.0 } }
            })
            .collect()
    };
    // Early stopping: the held-out training videos, whole, plus mixes of their runs (fixed).
    let val_items: Vec<Item> = val_i
        .iter()
        .map(|&v| Item { video: v, transcript: videos[v].1.cycle_types.clone(), cycles: all_cycles(v), one_or_more: false, weight: 1.0 })
        .collect();
    let mut val: Vec<Example> = val_items
        .iter()
        .map(|it| Ok(Example::new(cache[it.video].variants[0].feats.clone(), label_symbols(&it.transcript, concepts)?)))
        .collect::<Result<_, DescribeError>>()?;
    if p.singles_per_concept.is_none() && val_items.len() >= 2 {
        let mut vr = ChaCha8Rng::seed_from_u64(p.seed ^ 0x7a1);
        let aug1 = Augment { stretches: vec![1.0], mirror: false, crops_per_video: 0, mixes: 10, ..p.augment.clone() };
        let cache1: Vec<Cached> = cache.iter().map(|c| Cached { variants: vec![c.variants[0].clone()] }).collect();
        let mixes = epoch_examples(&val_items, &cache1, concepts, &aug1, &mut vr)?;
        val.extend(mixes.into_iter().skip(val_items.len()));
    }
    // Early-stopping extra videos, whole (after the mixes, which are drawn from the real ones).
    for v in n_fit..videos.len() {
        val.push(Example::new(cache[v].variants[0].feats.clone(), label_symbols(&videos[v].1.cycle_types, concepts)?));
    }
    // Early-stopping clips, weighted to count as much as the examples above together.
    if !cval_i.is_empty() {
        let w = val.len().max(1) as f64 / cval_i.len() as f64;
        for &v in cval_i {
            let c = label_symbols(std::slice::from_ref(&videos[v].1.exercise), concepts)?[0];
            val.push(Example { weight: w, ..Example::one_or_more(cache[v].variants[0].feats.clone(), c) });
        }
    }
    // Feature normalisation from the identity variant of the fitting videos.
    let norm = crate::features::FeatureNorm::fit(real_tr.iter().map(|&v| cache[v].variants[0].feats.as_slice()));
    let mut cfg = ModelConfig::new(concepts.to_vec(), p.ws, p.hidden, p.context, p.input, norm);
    if p.input == InputKind::Primitives {
        cfg = cfg.with_extract(&p.extract);
    }
    let mut report = RecipeReport {
        train_videos: real_tr.len() - ctr_i.len(),
        extra_videos: p.train_only - p.val_extra,
        extra_val_videos: p.val_extra,
        val_videos: val_i.len(),
        clip_videos: ctr_i.len(),
        clip_val_videos: cval_i.len(),
        singles,
        rounds: Vec::new(),
        best_epochs: Vec::new(),
        seconds: 0.0,
        cache_seconds,
        phase_seconds: 0.0,
        classifier_seconds: 0.0,
    };
    let items = items_with(&known);
    let mut model = Model::init(cfg, p.seed)?;
    let mut tp = p.train.clone();
    let mut erng = ChaCha8Rng::seed_from_u64(p.seed ^ 0xe90c);
    let r0 = train_epochs(
        &mut model,
        &mut |_| epoch_examples(&items, cache, concepts, &p.augment, &mut erng),
        &val,
        &tp,
        &mut |l| progress("round 0", l),
    )?;
    report.rounds.push((0, r0.best_val_loss, 0));
    report.best_epochs.push(r0.best_epoch);
    let mut best_val = r0.best_val_loss;
    if p.singles_per_concept.is_some() {
        for round in 1..=p.self_train_rounds {
            let annotated: Vec<usize> = tr_i.iter().copied().filter(|&v| !is_clip(v)).collect();
            let pseudo = pseudo_label(&model, videos, &annotated, cache, concepts, &known)?;
            let n_pseudo: usize = pseudo.iter().map(|x| x.len()).sum();
            let items = items_with(&pseudo);
            let mut cand = model.snapshot()?;
            tp.seed = p.train.seed.wrapping_add(round as u64);
            let tag = format!("round {round}");
            let mut erng = ChaCha8Rng::seed_from_u64(p.seed ^ 0xe90c ^ round as u64);
            let r = train_epochs(
                &mut cand,
                &mut |_| epoch_examples(&items, cache, concepts, &p.augment, &mut erng),
                &val,
                &tp,
                &mut |l| progress(&tag, l),
            )?;
            report.rounds.push((round, r.best_val_loss, n_pseudo));
            report.best_epochs.push(r.best_epoch);
            if r.best_val_loss < best_val {
                best_val = r.best_val_loss;
                model = cand;
            } else {
                break;
            }
        }
    }
    if let (Some(pc), None, true) = (&p.phase, p.singles_per_concept, n_ann > 0) {
        let t0 = std::time::Instant::now();
        let mut pc = pc.clone();
        pc.seed = pc.seed.wrapping_add(p.seed);
        // Clip-labelled videos have no repetition spans: they would be taught as rest.
        let data: Vec<(&Sequence, &[(usize, usize)])> =
            videos.iter().enumerate().filter(|&(v, _)| !is_clip(v)).map(|(_, (s, l))| (s, l.cycles.as_slice())).collect();
        let ph = crate::phase::train_phase(&data, &pc, &mut |epoch, train_loss| {
            let seconds = t0.elapsed().as_secs_f64();
            progress("phase", &EpochLog { epoch, train_loss, val_loss: f64::NAN, val_ned: f64::NAN, seconds })
        })?;
        model = model.with_phase(ph);
        report.phase_seconds = t0.elapsed().as_secs_f64();
    }
    model = attach_naming(model, videos, p, concepts, &mut report)?;
    report.seconds = start.elapsed().as_secs_f64();
    Ok((model, report))
}

/// The span classifier and the open vocabulary, as `p` asks.
fn attach_naming(mut model: Model, videos: &[(Sequence, Labels)], p: &RecipeParams, concepts: &[String], report: &mut RecipeReport) -> Result<Model, DescribeError> {
    let t0 = std::time::Instant::now();
    if p.classifier {
        model = model.with_classifier(fit_classifier(videos, p, concepts)?)?;
    }
    // A vocabulary's calibration needs a concept left out with two others kept.
    if p.vocabulary && concepts.len() >= 3 {
        model = model.with_vocabulary(fit_vocabulary(videos, p, concepts)?)?;
    }
    report.classifier_seconds = t0.elapsed().as_secs_f64();
    Ok(model)
}

/// The L2 weight of the span classifier.
pub const CLASSIFIER_LAMBDA: f64 = crate::classify::DEFAULT_LAMBDA;

/// The labelled spans the span classifier and the open vocabulary are fitted on, from the real
/// videos of a recipe's input ([`RecipeParams`]'s layout: annotated, clip-labelled, extra):
/// every block of consecutive annotated repetitions of one concept (its span from the first
/// one's start to the last one's end), every whole annotated video of one concept, and every
/// whole clip-labelled video, as (video, start, end, concept index). Extra (synthesised) videos
/// are left out.
pub fn labelled_spans(
    videos: &[(Sequence, Labels)],
    p: &RecipeParams,
    concepts: &[String],
) -> Result<Vec<(usize, usize, usize, usize)>, DescribeError> {
    let n_real = videos.len() - p.train_only;
    let n_ann = n_real - p.clip_labelled;
    let mut out = Vec::new();
    for (v, (seq, l)) in videos[..n_real].iter().enumerate() {
        let spans: Vec<(usize, usize, &str)> = if v < n_ann {
            let mut out: Vec<(usize, usize, &str)> = Vec::new();
            for (&(a, b), c) in l.cycles.iter().zip(&l.cycle_types) {
                match out.last_mut() {
                    Some(last) if last.2 == c.as_str() && a >= last.0 => last.1 = b.max(last.1),
                    _ => out.push((a, b, c.as_str())),
                }
            }
            if let (1, Some(c)) = (out.len(), out.first().map(|x| x.2)) {
                out.push((0, seq.num_frames(), c));
            }
            out
        } else {
            vec![(0, seq.num_frames(), l.exercise.as_str())]
        };
        for (a, b, c) in spans {
            let k = label_symbols(&[c.to_string()], concepts)?[0] - 1;
            let (a, b) = (a.min(seq.num_frames()), b.min(seq.num_frames()));
            if b > a {
                out.push((v, a, b, k));
            }
        }
    }
    Ok(out)
}

/// `features` of every one of [`labelled_spans`] and of the same span of the video's mirror
/// image, in that order: (features, concept index, video).
fn mirrored_span_samples(
    videos: &[(Sequence, Labels)],
    p: &RecipeParams,
    concepts: &[String],
    features: fn(&Sequence, usize, usize) -> Result<Vec<f32>, DescribeError>,
) -> Result<Vec<(Vec<f32>, usize, usize)>, DescribeError> {
    let mut samples = Vec::new();
    let mut mirrored: Option<(usize, Sequence)> = None;
    for (v, a, b, k) in labelled_spans(videos, p, concepts)? {
        let seq = &videos[v].0;
        if mirrored.as_ref().map(|m| m.0) != Some(v) {
            mirrored = Some((v, mirror(seq)));
        }
        let m = &mirrored.as_ref().expect("set above").1;
        samples.push((features(seq, a, b)?, k, v));
        samples.push((features(m, a, b)?, k, v));
    }
    Ok(samples)
}

/// Fits the span classifier on [`labelled_spans`], each also mirrored, read with restored
/// aspect ratios.
pub fn fit_classifier(
    videos: &[(Sequence, Labels)],
    p: &RecipeParams,
    concepts: &[String],
) -> Result<crate::classify::SpanClassifier, DescribeError> {
    let samples: Vec<(Vec<f32>, usize)> =
        mirrored_span_samples(videos, p, concepts, crate::classify::restored_span_features)?.into_iter().map(|(x, k, _)| (x, k)).collect();
    let cls = crate::classify::SpanClassifier::fit(&samples, concepts.to_vec(), CLASSIFIER_LAMBDA)?;
    Ok(crate::classify::SpanClassifier { aspect_restored: true, ..cls })
}

/// Fits the open vocabulary ([`crate::vocab`]) on [`labelled_spans`], each also mirrored (a
/// video's spans and their mirror images form one group), with the score calibration of a
/// model with (`p.classifier`) or without a span classifier.
pub fn fit_vocabulary(
    videos: &[(Sequence, Labels)],
    p: &RecipeParams,
    concepts: &[String],
) -> Result<crate::vocab::Vocabulary, DescribeError> {
    let samples = mirrored_span_samples(videos, p, concepts, crate::vocab::Vocabulary::features)?;
    let mut v = crate::vocab::Vocabulary::fit(&samples, concepts)?.0;
    // Blocks of a model without a span classifier are scored by the network alone.
    if !p.classifier {
        v.score_calibration = crate::vocab::NETWORK_SCORE_CALIBRATION;
        v.min_confidence = crate::vocab::NETWORK_MIN_CONFIDENCE;
    }
    Ok(v)
}

/// Self-training: force-align every fitting video to its transcript and keep the repetitions with
/// a mean posterior >= 0.5 and a length within [0.5, 2] x the video's median aligned length;
/// annotated repetitions (`known`) replace pseudo ones of the same token.
fn pseudo_label(
    model: &Model,
    videos: &[(Sequence, Labels)],
    tr_i: &[usize],
    cache: &[Cached],
    concepts: &[String],
    known: &[Vec<Cycle>],
) -> Result<Vec<Vec<Cycle>>, DescribeError> {
    let mut out = vec![Vec::new(); videos.len()];
    for &v in tr_i {
        let var = &cache[v].variants[0];
        let units: Vec<Unit> = var.spans.iter().map(|&(a, b)| Unit { start_frame: a, end_frame: b, curves: Vec::new() }).collect();
        let mut f = var.feats.clone();
        model.config.norm.apply(&mut f);
        let (z, t, vv) = model.logits(&f)?;
        let labels = label_symbols(&videos[v].1.cycle_types, concepts)?;
        let mut cy: Vec<Cycle> = Vec::new();
        if let Ok(blocks) = aligned_blocks(model, &units, (&z, t, vv), &labels) {
            let reps: Vec<_> = blocks.into_iter().flat_map(|b| {
                let c = b.concept.clone();
                b.repetitions.into_iter().map(move |r| (r, c.clone()))
            }).collect();
            let mut lens: Vec<usize> = reps.iter().map(|(r, _)| r.end_frame - r.start_frame).collect();
            lens.sort();
            let med = lens.get(lens.len() / 2).copied().unwrap_or(0) as f64;
            for (k, (r, c)) in reps.into_iter().enumerate() {
                let len = (r.end_frame - r.start_frame) as f64;
                if r.score >= 0.5 && len >= 0.5 * med && len <= 2.0 * med {
                    cy.push((r.start_frame, r.end_frame, c, k));
                }
            }
        }
        for kc in &known[v] {
            cy.retain(|x| x.3 != kc.3);
            cy.push(kc.clone());
        }
        cy.sort_by_key(|x| x.3);
        out[v] = cy;
    }
    Ok(out)
}
