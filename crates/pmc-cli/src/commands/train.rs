//! `pmc train`: trains a description model (CTC over the 2K - 1 lattice) on a labelled dataset.

use super::common;
use anyhow::{anyhow, bail, Result};
use pmc_describe::model::{Context, InputKind};
use pmc_describe::recipe::{train_recipe, Augment, RecipeParams};
use pmc_describe::train::TrainParams;
use pmc_io::Format;
use pmc_motion::{Dataset, Labels, Sequence};
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  RAYON_NUM_THREADS=1 pmc train ../shared/data/repcount_dev ../shared/data/penn_action -o models/default\n  pmc train data/ -o m/ --singles-per-concept 5 --context attention")]
pub struct Args {
    /// Labelled datasets: with annotated repetitions (RepCount layout; at least one) and with a
    /// clip label only (Penn Action: its actions become concepts, trained as "one or more
    /// repetitions" of them).
    #[arg(required = true, num_args = 1..)]
    pub input: Vec<PathBuf>,
    /// Output model directory (model.safetensors + config.json).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Input format (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    #[command(flatten)]
    pub opts: RecipeOpts,
}

/// Synthesised training videos by default (`--synthetic`).
pub const DEFAULT_SYNTHETIC: usize = 200;

/// Recipe options shared by `pmc train` and `pmc eval describe`.
#[derive(clap::Args, Clone)]
pub struct RecipeOpts {
    /// Context window in units (odd).
    #[arg(long, default_value_t = 9)]
    pub ws: usize,
    /// Hidden units of the network.
    #[arg(long, default_value_t = 48)]
    pub hidden: usize,
    /// Temporal context module: conv or attention.
    #[arg(long, default_value = "conv", value_parser = parse_context)]
    pub context: Context,
    /// Units: primitives (pmc-primitives extraction at its current default settings, saved in
    /// the model), fixed:N (cubic pieces of N frames), frames (raw-frame baseline).
    #[arg(long, default_value = "primitives", value_parser = parse_input)]
    pub units: InputKind,
    /// Low-resource recipe: boundary annotations of only k repetitions per concept.
    #[arg(long)]
    pub singles_per_concept: Option<usize>,
    /// Self-training rounds of the low-resource recipe (--singles-per-concept).
    #[arg(long, default_value_t = 2)]
    pub self_train_rounds: usize,
    /// Mixes built from the training videos, per epoch (at most 10,000).
    #[arg(long, default_value_t = 60, value_parser = super::common::at_most::<10_000>)]
    pub mixes: usize,
    /// Crops of consecutive repetitions per training video per epoch (at most 1,000).
    #[arg(long, default_value_t = 4, value_parser = super::common::at_most::<1_000>)]
    pub crops: usize,
    /// Time-stretch factors of the augmentation (comma-separated; 1 alone = none).
    #[arg(long, default_value = "0.7,0.85,1.2,1.4", value_delimiter = ',')]
    pub stretches: Vec<f64>,
    /// No left-right mirroring.
    #[arg(long)]
    pub no_mirror: bool,
    /// No augmentation at all: identity variant, whole videos + mixes only, no crops.
    #[arg(long)]
    pub no_augment: bool,
    /// Dropout after the unit encoder in training.
    #[arg(long, default_value_t = 0.2)]
    pub dropout: f32,
    /// AdamW weight decay.
    #[arg(long, default_value_t = 0.05)]
    pub weight_decay: f64,
    /// Standard deviation of the feature noise in training.
    #[arg(long, default_value_t = 0.05)]
    pub noise: f32,
    /// Select the epoch (and stop early) by the early-stopping videos' CTC loss instead of their
    /// greedy-decoding NormED.
    #[arg(long)]
    pub select_by_loss: bool,
    /// Most training epochs per round (at most 10,000).
    #[arg(long, default_value_t = 60, value_parser = super::common::at_most::<10_000>)]
    pub epochs: usize,
    /// Learning rate.
    #[arg(long, default_value_t = 2e-3)]
    pub lr: f64,
    /// The weight of a clip-labelled video (an action label without counts: Penn Action) in the
    /// training loss; annotated videos weigh 1.
    #[arg(long, default_value_t = 1.0, value_parser = super::common::unit_interval)]
    pub clip_weight: f64,
    /// Epochs without improvement before early stopping.
    #[arg(long, default_value_t = 10)]
    pub patience: usize,
    /// Seed of the split, initialisation and draws (same seed, same model).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Models in the trained committee: complete models (network, feature normalisation, phase
    /// counter) trained by the same recipe with seeds --seed, --seed + D, ... (D fixed), each
    /// with its own early-stopping split, initialisation and draws. `pmc describe` lets each
    /// describe the sequence and keeps the medoid description (the one with the smallest summed
    /// token edit distance to the others: the median count, the majority exercise). 1 = a
    /// single model (`pmc describe --single` uses a committee's first model alone); training
    /// takes N times as long.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=16))]
    pub committee: u16,
    /// Also train on this many synthesised videos: random programs (1-3 blocks of 1-8
    /// repetitions, cov_f log-uniform in [0.01, 1]) synthesised from a concept library learnt on
    /// the training videos' annotated repetitions, padded with real unlabelled lead-in / lead-out
    /// motion of the training videos, labelled with their own repetition spans; fitted on only
    /// (never early-stopping videos). Default: 200, or 0 with
    /// --singles-per-concept (the library needs every repetition annotated; asking for them
    /// there is an error). 0 = none; at most 10,000 (about 3.6 million frames).
    #[arg(long, value_parser = super::common::at_most::<10_000>)]
    pub synthetic: Option<usize>,
    /// With synthesised training videos: this many more, synthesised alike, join the real
    /// early-stopping videos (whole), so the epoch is chosen for synthesised input too (at most
    /// 10,000).
    #[arg(long, default_value_t = 10, value_parser = super::common::at_most::<10_000>)]
    pub synthetic_val: usize,
    /// Start pose of the synthesised videos' blocks: `real` (one of the training occurrences'
    /// own start poses: real bodies and camera views; `auto` is the same here, the library learnt
    /// inside the command stores them) or `gaussian` (near the library's mean body).
    #[arg(long, default_value_t = pmc_concepts::StartPose::Auto)]
    pub synthetic_start: pmc_concepts::StartPose,
    /// Groups per concept of the library the synthesised videos come from (as `pmc concepts
    /// learn --groups`).
    #[arg(long, default_value_t = pmc_concepts::library::DEFAULT_GROUPS as u16, value_parser = clap::value_parser!(u16).range(1..=16))]
    pub synthetic_groups: u16,
    /// Start poses the library of the synthesised videos stores (as `pmc concepts learn
    /// --start-poses`).
    #[arg(long, default_value_t = pmc_concepts::library::DEFAULT_START_POSES)]
    pub synthetic_start_poses: pmc_concepts::StartPoses,
    /// A concept library whose concepts learnt from real bodies (`pmc concepts learn
    /// ../shared/data/repcount_dev ../shared/data/penn_action -o LIB`) stand in for those learnt
    /// from the training videos in the synthesised videos, so the network also reads motion with
    /// true proportions (what `pmc synthesize` makes with such a library); its other concepts are
    /// not used.
    #[arg(long, value_name = "LIB")]
    pub synthetic_bodies: Option<PathBuf>,
    /// Print one line per epoch to stderr.
    #[arg(long)]
    pub verbose: bool,
}

impl Default for RecipeOpts {
    /// `pmc train`'s defaults (the command line with no recipe flags).
    fn default() -> RecipeOpts {
        #[derive(clap::Parser)]
        struct Defaults {
            #[command(flatten)]
            opts: RecipeOpts,
        }
        <Defaults as clap::Parser>::try_parse_from(["pmc"]).map(|d| d.opts).expect("the recipe flags all have defaults")
    }
}

impl RecipeOpts {
    /// The synthesised videos `--synthetic` / `--synthetic-val` ask for: their options (fitting
    /// and early-stopping videos together) and how many of them, the last, are early-stopping
    /// videos; an error when they cannot be combined with the other options.
    pub fn synthetic_options(&self, seed: u64) -> Result<(pmc_concepts::augment::SyntheticOptions, usize)> {
        let videos = match (self.synthetic, self.singles_per_concept) {
            (Some(n), Some(_)) if n > 0 => {
                return Err(anyhow!("--synthetic learns its concept library from every annotated repetition; it cannot be combined with --singles-per-concept"))
            }
            (Some(n), _) => n,
            (None, Some(_)) => 0,
            (None, None) => DEFAULT_SYNTHETIC,
        };
        let val = if videos > 0 { self.synthetic_val } else { 0 };
        let body_concepts = match &self.synthetic_bodies {
            Some(path) if videos == 0 => bail!("{}: --synthetic-bodies needs synthesised training videos (--synthetic 0 asks for none)", path.display()),
            Some(path) => {
                let lib = pmc_concepts::ConceptLibrary::load(path).map_err(|e| anyhow!("{e}"))?;
                let body: Vec<pmc_concepts::ConceptModel> = lib.concepts.into_iter().filter(|c| c.space == pmc_concepts::ConceptSpace::Body).collect();
                if body.is_empty() {
                    bail!("{}: --synthetic-bodies: the library has no concept learnt from real bodies", path.display());
                }
                body
            }
            None => Vec::new(),
        };
        let so = pmc_concepts::augment::SyntheticOptions {
            videos: videos + val,
            seed,
            start: self.synthetic_start,
            groups: self.synthetic_groups as usize,
            start_poses: self.synthetic_start_poses,
            body_concepts,
            ..Default::default()
        };
        Ok((so, val))
    }
}

pub fn parse_context(s: &str) -> Result<Context, String> {
    match s {
        "conv" => Ok(Context::Conv),
        "attention" | "attn" => Ok(Context::Attention),
        _ => Err(format!("unknown context '{s}' (conv, attention)")),
    }
}

pub fn parse_input(s: &str) -> Result<InputKind, String> {
    if s == "frames" {
        return Ok(InputKind::Frames);
    }
    if s == "primitives" {
        return Ok(InputKind::Primitives);
    }
    if let Some(n) = s.strip_prefix("fixed:") {
        return n.parse::<usize>().ok().filter(|&n| n >= 4).map(InputKind::Fixed).ok_or_else(|| format!("bad unit length in '{s}'"));
    }
    Err(format!("unknown units '{s}' (primitives, fixed:N, frames)"))
}

impl RecipeOpts {
    pub fn params(&self) -> RecipeParams {
        let augment = if self.no_augment {
            Augment { crops_per_video: 0, mixes: self.mixes, ..Augment::none() }
        } else {
            Augment {
                stretches: self.stretches.clone(),
                mirror: !self.no_mirror,
                crops_per_video: self.crops,
                mixes: self.mixes,
                ..Augment::default()
            }
        };
        RecipeParams {
            ws: self.ws,
            hidden: self.hidden,
            context: self.context,
            input: self.units,
            // Saved in the model's config.json; the recipe's extraction (no period prior, see
            // pmc-describe's RecipeParams).
            extract: pmc_describe::recipe::RecipeParams::default().extract,
            augment,
            singles_per_concept: self.singles_per_concept,
            self_train_rounds: self.self_train_rounds,
            train: TrainParams {
                max_epochs: self.epochs,
                lr: self.lr,
                patience: self.patience,
                seed: self.seed,
                dropout: self.dropout,
                weight_decay: self.weight_decay,
                feature_noise: self.noise,
                select_by_ned: !self.select_by_loss,
                ..TrainParams::default()
            },
            seed: self.seed,
            committee: self.committee as usize,
            clip_weight: self.clip_weight,
            ..RecipeParams::default()
        }
    }
}

/// Prepared (canonical) labelled videos of a dataset, and its concepts.
pub fn labelled_videos(ds: &Dataset) -> Result<(Vec<(Sequence, Labels)>, Vec<String>)> {
    let mut out = Vec::new();
    for it in &ds.items {
        let Some(l) = &it.labels else { continue };
        if l.cycle_types.is_empty() {
            continue;
        }
        // Sequences that cannot be prepared (e.g. no detection at all) are skipped, and said so.
        match pmc_describe::features::prepare(&it.sequence) {
            Ok(s) => out.push((s, l.clone())),
            Err(e) => eprintln!("pmc: skipping {}: {e}", it.sequence.source.name),
        }
    }
    if out.is_empty() {
        return Err(anyhow!("no labelled sequences with repetitions"));
    }
    let mut c: Vec<String> = out.iter().flat_map(|(_, l)| l.cycle_types.iter().cloned()).collect();
    c.sort();
    c.dedup();
    Ok((out, c))
}

/// Prepared clip-labelled videos of a dataset: its sequences with a clip-level action and no
/// repetition labels (Penn Action), each labelled `Labels::exercise` = the action's concept name
/// ([`pmc_io::pennaction::concept_name`]), nothing else.
pub fn clip_labelled_videos(ds: &Dataset) -> Vec<(Sequence, Labels)> {
    let mut out = Vec::new();
    for it in &ds.items {
        if it.labels.as_ref().is_some_and(|l| !l.cycle_types.is_empty()) {
            continue;
        }
        let Some(action) = &it.sequence.annotation.action else { continue };
        match pmc_describe::features::prepare(&it.sequence) {
            Ok(s) => out.push((s, Labels { exercise: pmc_io::pennaction::concept_name(action).to_string(), ..Default::default() })),
            Err(e) => eprintln!("pmc: skipping {}: {e}", it.sequence.source.name),
        }
    }
    out
}

/// The training material of several datasets: videos with annotated repetitions, clip-labelled
/// videos, and the vocabulary (every name of either, sorted).
pub struct TrainingData {
    pub videos: Vec<(Sequence, Labels)>,
    pub clips: Vec<(Sequence, Labels)>,
    pub concepts: Vec<String>,
}

/// Reads `inputs` (each a dataset with annotated repetitions or with clip labels) as
/// [`TrainingData`]; an input that holds neither is an error, and so is none with annotated
/// repetitions where `need_annotated`.
pub fn training_data(inputs: &[PathBuf], format: Format, need_annotated: bool) -> Result<TrainingData> {
    let (mut videos, mut clips, mut concepts) = (Vec::new(), Vec::new(), Vec::new());
    for path in inputs {
        let ds = common::read(path, format)?;
        let clip = clip_labelled_videos(&ds);
        let ann = labelled_videos(&ds).map(|(v, _)| v).unwrap_or_default();
        if clip.is_empty() && ann.is_empty() {
            return Err(anyhow!("{}: no sequences with annotated repetitions or a clip label", path.display()));
        }
        videos.extend(ann);
        clips.extend(clip);
    }
    if videos.is_empty() && need_annotated {
        return Err(anyhow!("no labelled sequences with repetitions (a dataset with annotated repetitions is needed beside clip-labelled ones)"));
    }
    concepts.extend(videos.iter().flat_map(|(_, l)| l.cycle_types.iter().cloned()));
    concepts.extend(clips.iter().map(|(_, l)| l.exercise.clone()));
    concepts.sort();
    concepts.dedup();
    Ok(TrainingData { videos, clips, concepts })
}

/// Trains a model on prepared, labelled videos (and clip-labelled ones, [`TrainingData`]) with
/// the recipe of `opts`, first adding the synthesised training videos `--synthetic` asks for
/// (made from the annotated videos only). The one training path of `pmc train` and of `pmc eval
/// synthesis`'s split model.
pub fn train_with_opts(
    videos: &[(Sequence, Labels)],
    clips: &[(Sequence, Labels)],
    concepts: &[String],
    opts: &RecipeOpts,
    progress: &mut dyn FnMut(&str, &pmc_describe::train::EpochLog),
) -> Result<(pmc_describe::model::Model, pmc_describe::recipe::RecipeReport)> {
    let mut p = opts.params();
    p.clip_labelled = clips.len();
    let (so, val) = opts.synthetic_options(p.seed)?;
    let mut all = videos.to_vec();
    all.extend_from_slice(clips);
    if so.videos == 0 {
        return Ok(train_recipe(&all, None, concepts, &p, progress)?);
    }
    let t0 = std::time::Instant::now();
    let extra = pmc_concepts::augment::synthetic_from_videos(videos, &p.extract, &so).map_err(|e| anyhow!("synthetic training videos: {e}"))?;
    if opts.verbose {
        eprintln!("{} synthetic training videos in {:.1} s", extra.len(), t0.elapsed().as_secs_f64());
    }
    p.train_only = extra.len();
    p.val_extra = val;
    all.extend(extra);
    Ok(train_recipe(&all, None, concepts, &p, progress)?)
}

pub fn run(a: Args) -> Result<()> {
    // A model directory is built beside the target and swapped in whole (its other files kept).
    let mut plan = pmc_io::OutputPlan::new();
    for i in &a.input {
        plan = plan.input(i);
    }
    let outputs = plan.dir(&a.output, pmc_io::MODEL_DIR).prepare()?;
    let TrainingData { videos, clips, concepts } = training_data(&a.input, a.format, true)?;
    let verbose = a.opts.verbose;
    // One bar per training run (a committee member, a self-training round: its tag), over its
    // most epochs (early stopping may end it sooner).
    let bar = super::progress::bar("train", a.opts.epochs as u64, "epochs");
    let mut last_tag = String::new();
    let trained = train_with_opts(&videos, &clips, &concepts, &a.opts, &mut |tag, l| {
        if tag != last_tag {
            last_tag = tag.to_string();
            bar.set_message(last_tag.clone());
            bar.reset();
        }
        bar.set_position(l.epoch as u64);
        if verbose {
            bar.suspend(|| eprintln!("{tag} epoch {:>3}  train {:.4}  val {:.4}  ned {:.3}  {:.1}s", l.epoch, l.train_loss, l.val_loss, l.val_ned, l.seconds));
        }
    });
    bar.finish_and_clear();
    let (mut model, rep) = trained?;
    let inputs: Vec<String> = a.input.iter().map(|p| p.display().to_string()).collect();
    model.config.notes.insert("trained_on".into(), serde_json::json!(inputs.join(", ")));
    model.config.notes.insert("videos".into(), serde_json::json!(videos.len()));
    if !clips.is_empty() {
        model.config.notes.insert("clip_labelled_videos".into(), serde_json::json!(clips.len()));
    }
    if rep.extra_videos > 0 {
        model.config.notes.insert("synthetic_videos".into(), serde_json::json!(rep.extra_videos));
        model.config.notes.insert("synthetic_early_stopping_videos".into(), serde_json::json!(rep.extra_val_videos));
    }
    model.config.notes.insert("seed".into(), serde_json::json!(a.opts.seed));
    if model.num_voters() > 1 {
        model.config.notes.insert("committee".into(), serde_json::json!(model.num_voters()));
    }
    model.config.notes.insert("report".into(), serde_json::to_value(&rep)?);
    model.save_dir(outputs.temp(&a.output)).map_err(|e| anyhow!(outputs.message(e)))?;
    outputs.commit()?;
    let committee = match model.num_voters() {
        1 => String::new(),
        n => format!("a committee of {n} models (the figures are its first model's) "),
    };
    let clip_part = if clips.is_empty() { String::new() } else { format!(", {} clip-labelled videos ({} for validation)", rep.clip_videos, rep.clip_val_videos) };
    println!(
        "trained {committee}on {} videos ({} for validation){clip_part} and {} synthesised videos ({} more for validation), {} single repetitions, rounds {:?}, {:.1} s -> {}",
        rep.train_videos,
        rep.val_videos,
        rep.extra_videos,
        rep.extra_val_videos,
        rep.singles,
        rep.rounds,
        rep.seconds,
        a.output.display()
    );
    Ok(())
}
