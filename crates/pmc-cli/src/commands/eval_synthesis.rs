//! `pmc eval synthesis DATASET`: the synthesis evaluation suite (FID / Acc / Div / MM over runs,
//! controlled-synthesis APE / AVE after exact DTW, baselines, report, cov_f ablation plot), and
//! `pmc eval train-classifier DATASET`: (re)trains the GRU action classifier the suite uses as its
//! feature extractor.
//!
//! Split (both commands): per exercise, in index order, every 4th video (the 4th, 8th, ...) is
//! held out; the classifier and (by default) the concept library learn from the others, and the
//! real reference repetitions and controlled cases come from the held-out videos. Penn Action
//! clips (an action per clip, no count) are split the same way per action; their units are in
//! the body space (`pmc_eval::data::clip_units`), RepCount's stay per-frame normalised.

use anyhow::{anyhow, bail, Context, Result};
use pmc_concepts::describe::{learn_from_dataset, learn_with, spans, LearnOptions};
use pmc_concepts::{ConceptLibrary, LearnParams};
use pmc_describe::model::Model;
use pmc_eval::classifier::{train, Classifier, ClassifierConfig, TrainOptions};
use pmc_eval::data::{classes_of, clip_repetitions, clip_units, poses_of, prepare, real_units, repetitions, split};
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
#[command(after_help = "Examples:\n  pmc eval synthesis ../shared/data/repcount_dev --runs 20 --markdown docs/synthesis_eval.md --plots docs/figures\n  pmc eval synthesis ../shared/data/repcount_dev --json --seed 1\n  pmc eval synthesis ../shared/data/penn_action --model M --classifier C   # body space")]
pub struct SynthesisArgs {
    /// Dataset supplying the real repetitions: RepCount layout (annotated repetitions, per-frame
    /// normalised), or Penn Action clips (body space: the repetitions `--model` describes as each
    /// clip's action, else the clip's active span; the library is learnt on the training clips).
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
    /// `--model models/default` to use it anyway). For Penn Action: the model that finds the
    /// clips' repetitions (and the held-out clips' programs); it must know their actions.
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
#[command(after_help = "Examples:\n  RAYON_NUM_THREADS=1 pmc eval train-classifier ../shared/data/repcount_dev -o models/classifier\n  RAYON_NUM_THREADS=1 pmc eval train-classifier ../shared/data/repcount_dev ../shared/data/penn_action --model M -o cls_joint   # 17 classes")]
pub struct TrainClassifierArgs {
    /// Datasets: RepCount layout (annotated repetitions, per-frame normalised) and/or Penn Action
    /// clips (an action per clip: units in the body space, the repetitions `--model` describes as
    /// the clip's action, else its active span). One classifier over the union of their classes.
    #[arg(required = true)]
    pub datasets: Vec<PathBuf>,
    /// Description model that finds the repetitions of clip-labelled (Penn Action) clips; it must
    /// know their actions. Default: the bundled model (RepCount's 8 exercises only).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output classifier directory (config.json + model.safetensors).
    #[arg(short, long, default_value = "models/classifier")]
    pub output: PathBuf,
    /// Training epochs.
    #[arg(long, default_value_t = 40, value_parser = super::common::at_most::<10_000>)]
    pub epochs: usize,
    /// GRU hidden size (smaller trains faster).
    #[arg(long, default_value_t = 128, value_parser = super::common::at_most::<4096>)]
    pub hidden: usize,
    /// Seed of the initialisation and draws (same seed, same classifier).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Hold out every N-th video (clip) of each exercise (action).
    #[arg(long, default_value_t = 4)]
    pub split_every: usize,
}

fn subset(ds: &Dataset, keep: &[bool], want: bool) -> Dataset {
    Dataset { items: ds.items.iter().zip(keep).filter(|(_, &k)| k == want).map(|(it, _)| it.clone()).collect() }
}

/// A dataset of the evaluation: RepCount layout, or Penn Action clips made clip-labelled.
struct Source {
    name: String,
    ds: Dataset,
    /// Clip-labelled (Penn Action): units in the body space from the description model.
    clips: bool,
}

fn read_source(path: &Path) -> Result<Source> {
    let name = path.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| path.display().to_string());
    if pmc_io::pennaction::is_pennaction_dir(path) {
        let mut ds = pmc_io::pennaction::read_pennaction_dir(path).with_context(|| format!("reading {}", path.display()))?;
        if pmc_io::pennaction::label_clips(&mut ds) == 0 {
            bail!("{}: no clip carries an action label", path.display());
        }
        return Ok(Source { name, ds, clips: true });
    }
    let ds = pmc_io::read_repcount(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(Source { name, ds, clips: false })
}

/// The description model for clip-labelled sources: `--model` or the bundled one, refused when
/// it does not know every one of `actions`, those of the clips it is to find repetitions of.
fn clip_model(path: &Path, actions: &[String], model: &Option<PathBuf>) -> Result<Model> {
    let m = super::describe::load_model(model)?;
    let missing: Vec<&String> = actions.iter().filter(|c| !m.config.concepts.contains(c)).collect();
    if !missing.is_empty() {
        let which = model.as_ref().map_or("the bundled model".to_string(), |d| format!("model {}", d.display()));
        bail!(
            "{}: clip-labelled dataset, and {which} does not know its actions {} (pass --model M trained on them, e.g. with `pmc train` on Penn Action)",
            path.display(),
            missing.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
        );
    }
    Ok(m)
}

fn class_map(classes: &[String], per: &[f64]) -> serde_json::Map<String, serde_json::Value> {
    classes
        .iter()
        .zip(per)
        .filter(|(_, p)| p.is_finite())
        .map(|(c, p)| (c.clone(), serde_json::json!(p)))
        .collect()
}

pub fn run_train(a: TrainClassifierArgs) -> Result<()> {
    let outputs = pmc_io::OutputPlan::new()
        .inputs(a.datasets.iter().map(|p| p.as_path()))
        .inputs(a.model.as_deref())
        .dir(&a.output, pmc_io::MODEL_DIR)
        .prepare()?;
    let sources: Vec<Source> = a.datasets.iter().map(|p| read_source(p)).collect::<Result<_>>()?;
    let mut model = None;
    for (p, s) in a.datasets.iter().zip(&sources) {
        if s.clips {
            let m = clip_model(p, &classes_of(&s.ds), &a.model)?;
            model.get_or_insert(m);
        }
    }
    let mut classes: Vec<String> = sources.iter().flat_map(|s| classes_of(&s.ds)).collect();
    classes.sort();
    classes.dedup();
    if classes.len() < 2 {
        bail!("fewer than two exercises in {}", a.datasets.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "));
    }
    // Per source: its split, training and held-out units.
    let mut tr_all = Vec::new();
    let mut parts = Vec::new();
    for (p, s) in a.datasets.iter().zip(&sources) {
        let (sp, is_test) = split(&s.ds, &classes, a.split_every).with_context(|| p.display().to_string())?;
        let (tr, tlog) = real_units(&s.ds, &classes, &|i| !is_test[i], model.as_ref(), 4)?;
        let (te, hlog) = real_units(&s.ds, &classes, &|i| is_test[i], model.as_ref(), 4)?;
        let what = if s.clips { "clips" } else { "videos" };
        let unit = if s.clips { "units" } else { "repetitions" };
        eprintln!(
            "{}: split (every {}th per class held out): {} training {what} ({} {unit}), {} held-out {what} ({} {unit})",
            s.name, a.split_every, sp.train.len(), tr.len(), sp.test.len(), te.len()
        );
        if let (Some(t), Some(h)) = (&tlog, &hlog) {
            print_clip_logs(t, h);
        }
        tr_all.extend(tr.iter().cloned());
        parts.push((sp, tr.len(), te, tlog, hlog));
    }
    let opts = TrainOptions { epochs: a.epochs, seed: a.seed, ..TrainOptions::default() };
    let mut cfg = ClassifierConfig::new(classes.clone(), pmc_describe::features::LAYOUT.num_joints());
    cfg.hidden = a.hidden;
    let (mut clf, rep) = train(cfg, &tr_all, &opts, &mut |e, l| eprintln!("epoch {e:>3}  loss {l:.4}"))?;
    let te_all: Vec<_> = parts.iter().flat_map(|p| p.2.iter().cloned()).collect();
    let (acc, per) = clf.accuracy(&te_all)?;
    eprintln!(
        "held-out accuracy {acc:.3} on {} units (all sources); train accuracy {:.3} on {} units; {:.1} s training",
        te_all.len(),
        rep.train_accuracy,
        tr_all.len(),
        rep.seconds
    );
    let mut per_source = Vec::new();
    let mut src_per: Vec<Vec<f64>> = Vec::new();
    for ((s, p), part) in sources.iter().zip(&a.datasets).zip(&parts) {
        let (sp, ntr, te, tlog, hlog) = part;
        let (sacc, sper) = clf.accuracy(te)?;
        let unit = if s.clips { "units" } else { "repetitions" };
        eprintln!("  {}: held-out accuracy {sacc:.3} on {} {unit}", s.name, te.len());
        let mut j = serde_json::json!({
            "dataset": p.display().to_string(),
            "clip_labelled": s.clips,
            "split": sp,
            "train_units": ntr,
            "heldout_units": te.len(),
            "heldout_accuracy": sacc,
            "heldout_accuracy_per_class": class_map(&classes, &sper),
        });
        if s.clips {
            let (cacc, cper, n) = clf.clip_accuracy(te)?;
            eprintln!("  {}: held-out clip accuracy {cacc:.3} on {n} clips (a clip's class: the highest log-probability summed over its units)", s.name);
            j["heldout_clips"] = serde_json::json!(n);
            j["heldout_clip_accuracy"] = serde_json::json!(cacc);
            j["heldout_clip_accuracy_per_class"] = serde_json::Value::Object(class_map(&classes, &cper));
            j["train_clip_log"] = serde_json::to_value(tlog)?;
            j["heldout_clip_log"] = serde_json::to_value(hlog)?;
            src_per.push(cper);
        }
        src_per.push(sper);
        per_source.push(j);
    }
    // Per class: all held-out units, then each source's units (and clips for clip-labelled ones).
    eprintln!("held-out accuracy per class: all units, then per source (units; clips for clip-labelled sources, before their units):");
    let mut head = format!("  {:<16} {:>6}", "class", "all");
    for s in &sources {
        if s.clips {
            head.push_str(&format!(" {:>14}", format!("{}/clips", truncate(&s.name, 8))));
        }
        head.push_str(&format!(" {:>14}", truncate(&s.name, 14)));
    }
    eprintln!("{head}");
    for (k, c) in classes.iter().enumerate() {
        let cell = |v: f64| if v.is_finite() { format!("{v:.3}") } else { "-".into() };
        let mut line = format!("  {c:<16} {:>6}", cell(per[k]));
        for col in &src_per {
            line.push_str(&format!(" {:>14}", cell(col[k])));
        }
        eprintln!("{line}");
    }
    let mut training = serde_json::json!({
        "datasets": a.datasets.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "model": a.model.as_ref().map(|p| p.display().to_string()),
        "options": opts,
        "hidden": a.hidden,
        "sources": per_source,
        "train_repetitions": tr_all.len(),
        "heldout_repetitions": te_all.len(),
        "heldout_accuracy": acc,
        "heldout_accuracy_per_class": class_map(&classes, &per),
        "train_accuracy": rep.train_accuracy,
        "final_train_loss": rep.final_train_loss,
        "seconds": rep.seconds,
    });
    if sources.len() == 1 {
        training["dataset"] = serde_json::json!(a.datasets[0].display().to_string());
        training["split"] = serde_json::to_value(&parts[0].0)?;
    }
    clf.config.training = training;
    clf.save_dir(outputs.temp(&a.output)).map_err(|e| anyhow!(outputs.message(e)))?;
    outputs.commit()?;
    eprintln!("wrote {}", a.output.display());
    Ok(())
}

/// What [`clip_units`] did with the training and the held-out clips, on stderr.
fn print_clip_logs(train: &pmc_eval::data::ClipLog, heldout: &pmc_eval::data::ClipLog) {
    for (side, l) in [("training", train), ("held-out", heldout)] {
        eprintln!(
            "  {side} clips: {} described as their action, {} as one active span (not described so), {} mirrored, {} skipped",
            l.described, l.whole, l.mirrored, l.skipped.len()
        );
        for k in &l.skipped {
            eprintln!("    skipped {k}");
        }
    }
}

fn truncate(s: &str, n: usize) -> String {
    s.chars().take(n).collect()
}

/// The held-out names the classifier was trained without, for the dataset named `name` (its
/// record's `sources`, or the single-dataset `split` of older classifiers).
fn trained_heldout(clf: &Classifier, name: &str) -> Option<Vec<String>> {
    let t = &clf.config.training;
    if let Some(srcs) = t.get("sources").and_then(|s| s.as_array()) {
        let same = |d: &serde_json::Value| d.as_str().map(|d| Path::new(d).file_name().map(|f| f.to_string_lossy() == name).unwrap_or(false)).unwrap_or(false);
        let s = srcs.iter().find(|s| s.get("dataset").is_some_and(same))?;
        return serde_json::from_value(s.get("split")?.get("test")?.clone()).ok();
    }
    let trained_on = t.get("dataset")?.as_str()?;
    if Path::new(trained_on).file_name()?.to_string_lossy() != name {
        return None;
    }
    serde_json::from_value(t.get("split")?.get("test")?.clone()).ok()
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
    let src = read_source(&a.dataset)?;
    let cdir = a.classifier.clone().unwrap_or_else(default_classifier_dir);
    let clf = Classifier::load_dir(&cdir).with_context(|| "loading the classifier (train one with `pmc eval train-classifier`)")?;
    let classes = clf.config.classes.clone();
    // The suite's classes: the dataset's that the classifier knows (by name).
    let ds_classes = classes_of(&src.ds);
    let (known, unknown): (Vec<String>, Vec<String>) = ds_classes.into_iter().partition(|c| classes.contains(c));
    if known.is_empty() {
        bail!("the classifier knows none of the dataset's classes ({}; it knows {})", unknown.join(", "), classes.join(", "));
    }
    if !unknown.is_empty() {
        eprintln!("note: the classifier does not know {}: left out of the suite", unknown.join(", "));
    }
    let eval: Vec<usize> = known.iter().filter_map(|c| classes.iter().position(|x| x == c)).collect();
    let (sp, is_test) = split(&src.ds, &known, a.split_every)?;
    if let Some(trained_test) = trained_heldout(&clf, &src.name) {
        if trained_test != sp.test {
            eprintln!("warning: the classifier was trained with a different held-out set; its features may have seen held-out videos");
        }
    }
    if src.clips {
        return run_synthesis_clips(&a, &src, &clf, &known, &eval, &sp, &is_test, t_all);
    }
    let ds = src.ds;
    let in_eval = |r: &pmc_eval::data::Repetition| eval.contains(&r.class);
    let tr: Vec<_> = repetitions(&ds, &classes, &|i| !is_test[i], 4)?.into_iter().filter(in_eval).collect();
    let te: Vec<_> = repetitions(&ds, &classes, &|i| is_test[i], 4)?.into_iter().filter(in_eval).collect();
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
            // The description `pmc describe` gives (CTC decoding plus the count refinement),
            // every block named by its concept (an `unknown` one could not be synthesised).
            let d = match pmc_describe::Describer::new(&model).min_confidence(0.0).describe(&it.sequence).with_context(|| name.clone()) {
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

    let notes = vec![
        format!("Split: per exercise every {}th video held out: {} training videos ({} repetitions), {} held-out videos ({} repetitions): {}.", a.split_every, sp.train.len(), tr.len(), sp.test.len(), te.len(), sp.test.join(", ")),
        lib_note,
        model_note,
        format!("Controlled synthesis: {} held-out videos described by the description model (program + per-repetition timing){}.", cases.len(), if skipped.is_empty() { String::new() } else { format!("; skipped: {}", skipped.join("; ")) }),
        format!("{} runs, seed {}; mean ± 95% interval (1.96 std / sqrt(runs)).", a.runs, a.seed),
    ];
    run_suite(&a, &clf, &lib, &eval, &tr, &te, &cases, notes, t_all)
}

/// The suite over prepared pieces, and its report (printed, and as Markdown and plots where
/// asked).
#[allow(clippy::too_many_arguments)]
fn run_suite(
    a: &SynthesisArgs,
    clf: &Classifier,
    lib: &ConceptLibrary,
    eval: &[usize],
    tr: &[pmc_eval::data::Repetition],
    te: &[pmc_eval::data::Repetition],
    cases: &[ControlledCase],
    notes: Vec<String>,
    t_all: Instant,
) -> Result<()> {
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let opts = SuiteOptions { runs: a.runs, seed: a.seed, threads, start: a.start, ..SuiteOptions::default() };
    let t0 = Instant::now();
    let suite = Suite::with_classes(clf, lib, eval, tr, te, cases, opts)?;
    let spin = super::progress::spinner(&format!("eval synthesis: {} runs", a.runs));
    let rep = suite.run();
    spin.finish_and_clear();
    let rep = rep?;
    eprintln!("suite: {} runs in {:.1} s (total {:.1} s, {threads} threads)", a.runs, t0.elapsed().as_secs_f64(), t_all.elapsed().as_secs_f64());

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

/// The suite on a clip-labelled dataset (Penn Action) in the body space: units of the training
/// and held-out clips from the description model ([`clip_units`]), the library learnt here on the
/// training clips only (body space, as `pmc concepts learn`), generated body-space motion compared
/// as it is, controlled synthesis from the held-out clips the model describes as their action.
#[allow(clippy::too_many_arguments)]
fn run_synthesis_clips(
    a: &SynthesisArgs,
    src: &Source,
    clf: &Classifier,
    known: &[String],
    eval: &[usize],
    sp: &pmc_eval::data::Split,
    is_test: &[bool],
    t_all: Instant,
) -> Result<()> {
    let ds = &src.ds;
    let classes = &clf.config.classes;
    let model = clip_model(&a.dataset, known, &a.model)?;
    let model_name = a.model.as_ref().map_or("the bundled model".to_string(), |d| d.display().to_string());
    let t0 = Instant::now();
    let (tr_clips, tr_log) = clip_units(ds, classes, &|i| !is_test[i], &model, 4);
    let (te_clips, te_log) = clip_units(ds, classes, &|i| is_test[i], &model, 4);
    let tr = clip_repetitions(&tr_clips);
    let te = clip_repetitions(&te_clips);
    eprintln!(
        "split (every {}th clip per action held out): train {} clips / {} units; held-out {} clips / {} units [{:.1} s]",
        a.split_every,
        sp.train.len(),
        tr.len(),
        sp.test.len(),
        te.len(),
        t0.elapsed().as_secs_f64()
    );
    print_clip_logs(&tr_log, &te_log);

    let t0 = Instant::now();
    let (lib, lib_note) = match &a.concepts {
        Some(p) => (ConceptLibrary::load(p).map_err(|e| anyhow!("{e}"))?, format!("concept library: {} (given; if it was learnt on held-out clips the PMC rows are optimistic)", p.display())),
        None => {
            let train_ds = subset(ds, is_test, false);
            let opts = LearnOptions {
                params: LearnParams { groups: a.groups as usize, start_poses: a.start_poses, ..LearnParams::default() },
                fps: 30.0,
                extract: model.config.extract_params()?,
                one_facing: true,
                body_space: true,
                ..LearnOptions::default()
            };
            let (lib, log) = learn_with(&train_ds, Some(&model), &opts, "pmc eval synthesis: the training clips' repetitions described by the model, body space")
                .map_err(|e| anyhow!("learning the concept library: {e}"))?;
            (
                lib,
                format!(
                    "concept library: learnt on the {} training clips in the body space ({} occurrences from the repetitions {model_name} describes as each clip's action, {} in camera views with fewer than {} occurrences left out, {} clips skipped: not described as their action or not preparable), F = 8, groups {}, start poses {}",
                    train_ds.len(),
                    log.aligned,
                    log.other_views,
                    pmc_concepts::describe::MIN_VIEW_OCCURRENCES,
                    log.skipped.len(),
                    a.groups,
                    a.start_poses
                ),
            )
        }
    };
    eprintln!("{lib_note} [{:.1} s]", t0.elapsed().as_secs_f64());

    let mut cases = Vec::new();
    let controlled_note = if a.no_controlled {
        "Controlled synthesis: skipped (--no-controlled).".to_string()
    } else {
        // A held-out clip the model describes as its action: that program and timing (a clip
        // not so described has no description to follow and is left out).
        for c in te_clips.iter().filter(|c| c.described) {
            let spans: Vec<(usize, usize, String)> = c.units.iter().map(|&(s, e)| (s, e, classes[c.class].clone())).collect();
            if let Some(case) = ControlledCase::new(&c.name, &c.poses, &spans, classes) {
                cases.push(case);
            }
        }
        let n_whole = te_clips.len() - cases.len();
        eprintln!("controlled: {} held-out clips described as their action ({n_whole} not, left out)", cases.len());
        format!(
            "Controlled synthesis: the {} held-out clips {model_name} describes as their action (program + per-repetition timing of those repetitions; {n_whole} clips not so described left out), body space.",
            cases.len()
        )
    };
    let notes = vec![
        format!(
            "Split: per action every {}th clip (index order) held out: {} training clips ({} units), {} held-out clips ({} units). Units: the repetitions {model_name} describes as the clip's action (a lone one: the clip's active span), a clip not so described its active span; body space (one similarity transform per clip, height 400), mirrored to face right.",
            a.split_every,
            sp.train.len(),
            tr.len(),
            sp.test.len(),
            te.len()
        ),
        lib_note,
        format!("description model: {model_name} (finds the clips' repetitions; if it was trained on the held-out clips, their units and descriptions are its readings of seen clips)"),
        controlled_note,
        format!("{} runs, seed {}; mean ± 95% interval (1.96 std / sqrt(runs)).", a.runs, a.seed),
    ];
    run_suite(a, clf, &lib, eval, &tr, &te, &cases, notes, t_all)
}
