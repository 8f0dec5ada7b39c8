//! `pmc eval synthesis DATASET`: the synthesis evaluation suite (FID / Acc / Div / MM over runs,
//! controlled-synthesis APE / AVE after exact DTW, baselines, report, cov_f ablation plot), and
//! `pmc eval train-classifier DATASET`: (re)trains the GRU action classifier the suite uses as its
//! feature extractor.
//!
//! Split (both commands): per exercise, in index order, every 4th video (the 4th, 8th, ...) is
//! held out; the classifier and (by default) the concept library learn from the others, and the
//! real reference repetitions and controlled cases come from the held-out videos.

use anyhow::{anyhow, bail, Context, Result};
use pmc_concepts::describe::{learn_from_dataset, spans};
use pmc_concepts::{ConceptLibrary, LearnParams};
use pmc_describe::model::Model;
use pmc_eval::classifier::{train, Classifier, ClassifierConfig, TrainOptions};
use pmc_eval::data::{classes_of, poses_of, prepare, repetitions, split};
use pmc_eval::suite::{markdown, ControlledCase, Suite, SuiteOptions};
use pmc_motion::Dataset;
use std::path::{Path, PathBuf};
use std::time::Instant;


/// The bundled classifier directory: `models/classifier` under the current directory if present,
/// else the one of the source tree this binary was built from.
fn default_classifier_dir() -> PathBuf {
    let local = PathBuf::from("models/classifier");
    if local.join("config.json").exists() {
        return local;
    }
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/classifier"))
}

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc eval synthesis ../shared/data/repcount_dev --runs 20 --markdown docs/synthesis_eval.md --plots docs/figures\n  pmc eval synthesis ../shared/data/repcount_dev --json --seed 1")]
pub struct SynthesisArgs {
    /// RepCount-layout dataset supplying the real repetitions.
    pub dataset: PathBuf,
    /// Concept library to evaluate; default: learnt here on the training videos of the split (the
    /// bundled library is learnt on every video, so using it leaks the held-out videos).
    #[arg(long)]
    pub concepts: Option<PathBuf>,
    /// Classifier directory (config.json + model.safetensors); default: the bundled models/classifier.
    #[arg(long)]
    pub classifier: Option<PathBuf>,
    /// Description model giving the held-out videos' programs and timing for controlled
    /// synthesis; default: one model (`--committee 1`) trained here with `pmc train`'s default
    /// recipe otherwise, on the training videos of the split (2-3 minutes; a committee would
    /// take three times as long; the bundled models/default saw the held-out videos, pass
    /// `--model models/default` to use it anyway).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Seeded runs the metrics are averaged over (at most 1,000).
    #[arg(long, default_value_t = 20, value_parser = super::common::at_most::<1_000>)]
    pub runs: usize,
    /// Suite seed: every run's draws are derived from it (same seed, same report).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also write the Markdown tables here.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Write cov_f_ablation.png into this directory.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Worker threads (the report does not depend on it); default: available cores.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Hold out every N-th video of each exercise.
    #[arg(long, default_value_t = 4)]
    pub split_every: usize,
    /// Skip controlled synthesis (action-conditioned rows only).
    #[arg(long)]
    pub no_controlled: bool,
    /// Start pose of PMC's sampled blocks (the cov_f rows and the nearest-copy queries): `real`
    /// (a learnt occurrence's own start pose; needs a library that stores them) or `gaussian`
    /// (N(mu, cov_f sigma^2) around the mean body). One more PMC row at cov_f 0.01 uses the other,
    /// and the whole-repetition Gaussian gets a real-start row too.
    #[arg(long, default_value_t = pmc_concepts::synth::DEFAULT_START)]
    pub start: pmc_concepts::StartPose,
    /// Groups per concept of the library learnt here (as `pmc concepts learn --groups`).
    #[arg(long, default_value_t = pmc_concepts::library::DEFAULT_GROUPS as u16, value_parser = clap::value_parser!(u16).range(1..=16))]
    pub groups: u16,
    /// Start poses the library learnt here stores (as `pmc concepts learn --start-poses`).
    #[arg(long, default_value_t = pmc_concepts::library::DEFAULT_START_POSES)]
    pub start_poses: pmc_concepts::StartPoses,
}

#[derive(clap::Args)]
#[command(after_help = "Example:\n  RAYON_NUM_THREADS=1 pmc eval train-classifier ../shared/data/repcount_dev -o models/classifier")]
pub struct TrainClassifierArgs {
    pub dataset: PathBuf,
    /// Output classifier directory (config.json + model.safetensors).
    #[arg(short, long, default_value = "models/classifier")]
    pub output: PathBuf,
    /// Training epochs.
    #[arg(long, default_value_t = 40)]
    pub epochs: usize,
    /// Seed of the initialisation and draws (same seed, same classifier).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Hold out every N-th video of each exercise.
    #[arg(long, default_value_t = 4)]
    pub split_every: usize,
}

fn subset(ds: &Dataset, keep: &[bool], want: bool) -> Dataset {
    Dataset { items: ds.items.iter().zip(keep).filter(|(_, &k)| k == want).map(|(it, _)| it.clone()).collect() }
}

pub fn run_train(a: TrainClassifierArgs) -> Result<()> {
    let outputs = pmc_io::OutputPlan::new().input(&a.dataset).dir(&a.output, pmc_io::MODEL_DIR).prepare()?;
    let ds = pmc_io::read_repcount(&a.dataset).with_context(|| format!("reading {}", a.dataset.display()))?;
    let classes = classes_of(&ds);
    if classes.len() < 2 {
        bail!("{}: fewer than two exercises", a.dataset.display());
    }
    let (sp, is_test) = split(&ds, &classes, a.split_every)?;
    let tr = repetitions(&ds, &classes, &|i| !is_test[i], 4)?;
    let te = repetitions(&ds, &classes, &|i| is_test[i], 4)?;
    eprintln!("split: {} training videos ({} repetitions), {} held-out videos ({} repetitions)", sp.train.len(), tr.len(), sp.test.len(), te.len());
    let opts = TrainOptions { epochs: a.epochs, seed: a.seed, ..TrainOptions::default() };
    let cfg = ClassifierConfig::new(classes.clone(), pmc_describe::features::LAYOUT.num_joints());
    let (mut model, rep) = train(cfg, &tr, &opts, &mut |e, l| eprintln!("epoch {e:>3}  loss {l:.4}"))?;
    let (acc, per) = model.accuracy(&te)?;
    eprintln!("held-out accuracy {acc:.3} on {} repetitions; train accuracy {:.3}; {:.1} s", te.len(), rep.train_accuracy, rep.seconds);
    for (c, p) in classes.iter().zip(&per) {
        eprintln!("  {c:<16} {p:.3}");
    }
    model.config.training = serde_json::json!({
        "dataset": a.dataset.display().to_string(),
        "split": sp,
        "options": opts,
        "train_repetitions": tr.len(),
        "heldout_repetitions": te.len(),
        "heldout_accuracy": acc,
        "heldout_accuracy_per_class": classes.iter().zip(&per).map(|(c, p)| (c.clone(), if p.is_finite() { serde_json::json!(p) } else { serde_json::Value::Null })).collect::<serde_json::Map<_, _>>(),
        "train_accuracy": rep.train_accuracy,
        "final_train_loss": rep.final_train_loss,
    });
    model.save_dir(outputs.temp(&a.output)).map_err(|e| anyhow!(outputs.message(e)))?;
    outputs.commit()?;
    eprintln!("wrote {}", a.output.display());
    Ok(())
}

/// `pmc train`'s default recipe on the training videos of the split, one model (not a
/// committee, to keep the suite within its 10-minute budget).
fn train_split_model(train_ds: &Dataset, seed: u64) -> Result<(Model, String)> {
    let opts = super::train::RecipeOpts { seed, committee: 1, ..Default::default() };
    let (videos, concepts) = super::train::labelled_videos(train_ds)?;
    let (model, rep) = super::train::train_with_opts(&videos, &[], &concepts, &opts, &mut |_, _| {})?;
    let note = format!(
        "description model: trained here with pmc train's default recipe (seed {seed}) on the {} training videos of the split",
        videos.len()
    );
    eprintln!("description model trained in {:.1} s", rep.seconds);
    Ok((model, note))
}

/// Writes one output file through the output plan (parents created, temporary and rename).
fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let outputs = pmc_io::OutputPlan::new().file(path, &[]).prepare()?;
    pmc_io::atomic_write(outputs.temp(path), bytes).map_err(|e| anyhow!(outputs.message(e)))?;
    Ok(outputs.commit()?)
}

pub fn run_synthesis(a: SynthesisArgs) -> Result<()> {
    let t_all = Instant::now();
    let ds = pmc_io::read_repcount(&a.dataset).with_context(|| format!("reading {}", a.dataset.display()))?;
    let cdir = a.classifier.clone().unwrap_or_else(default_classifier_dir);
    let clf = Classifier::load_dir(&cdir).with_context(|| "loading the classifier (train one with `pmc eval train-classifier`)")?;
    let classes = clf.config.classes.clone();
    let ds_classes = classes_of(&ds);
    if let Some(c) = ds_classes.iter().find(|c| !classes.contains(c)) {
        bail!("the dataset has exercise '{c}' the classifier does not know ({})", classes.join(", "));
    }
    let (sp, is_test) = split(&ds, &classes, a.split_every)?;
    if let Some(t) = clf.config.training.get("split").and_then(|s| s.get("test")) {
        let trained_test: Vec<String> = serde_json::from_value(t.clone()).unwrap_or_default();
        if trained_test != sp.test {
            eprintln!("warning: the classifier was trained with a different held-out set; its features may have seen held-out videos");
        }
    }
    let tr = repetitions(&ds, &classes, &|i| !is_test[i], 4)?;
    let te = repetitions(&ds, &classes, &|i| is_test[i], 4)?;
    eprintln!("split (every {}th video per exercise held out): train {} videos / {} repetitions; held-out {} videos / {} repetitions", a.split_every, sp.train.len(), tr.len(), sp.test.len(), te.len());
    eprintln!("held-out videos: {}", sp.test.join(", "));

    let t0 = Instant::now();
    let (lib, lib_note) = match &a.concepts {
        Some(p) => (ConceptLibrary::load(p).map_err(|e| anyhow!("{e}"))?, format!("concept library: {} (given; if it was learnt on held-out videos the PMC rows are optimistic)", p.display())),
        None => {
            let train_ds = subset(&ds, &is_test, false);
            let (lib, log) = learn_from_dataset(&train_ds, None, &LearnParams { groups: a.groups as usize, start_poses: a.start_poses, ..LearnParams::default() }, 30.0, "pmc eval synthesis: annotated repetitions of the training split")
                .map_err(|e| anyhow!("learning the concept library: {e}"))?;
            for s in &log.skipped {
                eprintln!("library: skipped {s}");
            }
            (lib, format!("concept library: learnt on the {} training videos' annotated repetitions ({} occurrences), F = 8, default extraction", train_ds.len(), log.annotated))
        }
    };
    eprintln!("{lib_note} [{:.1} s]", t0.elapsed().as_secs_f64());

    let t0 = Instant::now();
    let mut cases = Vec::new();
    let mut skipped = Vec::new();
    let mut model_note = String::from("description model: none (--no-controlled)");
    if !a.no_controlled {
        let (model, note) = match &a.model {
            Some(d) => (Model::load_dir(d).map_err(|e| anyhow!("{e}"))?, format!("description model: {} (given; if it saw the held-out videos, the controlled rows are optimistic)", d.display())),
            None => train_split_model(&subset(&ds, &is_test, false), a.seed)?,
        };
        eprintln!("{note} [{:.1} s]", t0.elapsed().as_secs_f64());
        model_note = note;
        let bar = super::progress::bar("eval synthesis: describing", is_test.iter().filter(|t| **t).count() as u64, "held-out videos");
        for (i, it) in ds.items.iter().enumerate() {
            if !is_test[i] {
                continue;
            }
            bar.inc(1);
            let name = it.sequence.source.name.clone();
            // The description `pmc describe` gives (CTC decoding plus the count refinement).
            let d = match pmc_describe::Describer::new(&model).describe(&it.sequence).with_context(|| name.clone()) {
                Ok(d) => d,
                Err(e) => {
                    skipped.push(format!("{e:#}"));
                    continue;
                }
            };
            let prep = prepare(&it.sequence)?;
            match ControlledCase::new(&name, &poses_of(&prep), &spans(&d), &classes) {
                Some(c) => cases.push(c),
                None => skipped.push(format!("{name}: description '{}' names no evaluated concept", d.tokens().join(" "))),
            }
        }
        bar.finish_and_clear();
        for s in &skipped {
            eprintln!("controlled: skipped {s}");
        }
        eprintln!("controlled: {} held-out cases described [{:.1} s]", cases.len(), t0.elapsed().as_secs_f64());
    }

    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let opts = SuiteOptions { runs: a.runs, seed: a.seed, threads, start: a.start, ..SuiteOptions::default() };
    let t0 = Instant::now();
    let suite = Suite::new(&clf, &lib, &tr, &te, &cases, opts)?;
    let spin = super::progress::spinner(&format!("eval synthesis: {} runs", a.runs));
    let rep = suite.run();
    spin.finish_and_clear();
    let rep = rep?;
    eprintln!("suite: {} runs in {:.1} s (total {:.1} s, {threads} threads)", a.runs, t0.elapsed().as_secs_f64(), t_all.elapsed().as_secs_f64());

    let notes = vec![
        format!("Split: per exercise every {}th video held out: {} training videos ({} repetitions), {} held-out videos ({} repetitions): {}.", a.split_every, sp.train.len(), tr.len(), sp.test.len(), te.len(), sp.test.join(", ")),
        lib_note,
        model_note,
        format!("Controlled synthesis: {} held-out videos described by the description model (program + per-repetition timing){}.", cases.len(), if skipped.is_empty() { String::new() } else { format!("; skipped: {}", skipped.join("; ")) }),
        format!("{} runs, seed {}; mean ± 95% interval (1.96 std / sqrt(runs)).", a.runs, a.seed),
    ];
    let md = markdown(&rep, &notes);
    if let Some(p) = &a.markdown {
        write_file(p, md.as_bytes())?;
    }
    if let Some(d) = &a.plots {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
        let p = d.join("cov_f_ablation.png");
        pmc_eval::plot::cov_f_ablation(&rep, &p)?;
        eprintln!("wrote {}", p.display());
    }
    if a.json {
        println!("{}", serde_json::to_string(&rep)?);
    } else {
        print!("{md}");
    }
    Ok(())
}
