//! `pmc eval ...`: evaluation commands. `pmc eval describe DATASET`: k-fold cross-validation over
//! videos of the description model (class-agnostic counting MAE / OBO, exercise accuracy; SeqAcc,
//! NormED and mAP@0.3/0.5/0.7 on mixes built from each validation fold), with baselines.

use super::common;
use super::train::{training_data, RecipeOpts, TrainingData};
use anyhow::Result;
use pmc_describe::cv::{cross_validate, evaluate_clips, evaluate_model, table, CvOptions};
use pmc_io::Format;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub cmd: EvalCmd,
}

#[derive(clap::Subcommand)]
pub enum EvalCmd {
    /// Cross-validated description metrics (or one model's metrics with --model).
    Describe(DescribeArgs),
    /// Open vocabulary, leave-one-concept-out: unknown detection (AUROC, reliability), counting
    /// of unknown movement, teaching a left-out concept from 1 or 3 example clips.
    Open(super::eval_open::OpenArgs),
    /// Synthesis metrics: FID / Acc / Div / MM over runs, controlled APE / AVE, baselines.
    Synthesis(super::eval_synthesis::SynthesisArgs),
    /// (Re)train the action classifier the synthesis metrics use as feature extractor.
    TrainClassifier(super::eval_synthesis::TrainClassifierArgs),
    /// Synthesis -> description round trip: random programs synthesised, written as .npy,
    /// described back; exact-transcript and right-concept rates, continuity.
    Roundtrip(super::roundtrip::Args),
    /// Physical plausibility of synthesised motion against real clips of each concept: limb
    /// lengths, joint angles, proportions, hip travel, wrists overhead.
    Plausibility(super::plausibility::Args),
    /// The live describer against the offline one on labelled datasets: agreement of the final
    /// programs, edit distance to the truth, latency of the repetition events, revisions.
    Live(LiveArgs),
}

#[derive(clap::Args)]
#[command(after_help = "Example:\n  pmc eval live ../shared/data/repcount_dev ../shared/data/repcount_dev_mix")]
pub struct LiveArgs {
    /// Labelled datasets (RepCount layout: annotated repetitions).
    #[arg(required = true, num_args = 1..)]
    pub dataset: Vec<PathBuf>,
    /// Input format (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Model directory; default: the bundled model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Print the reports as JSON (one object per dataset).
    #[arg(long)]
    pub json: bool,
}

fn run_live(a: LiveArgs) -> Result<()> {
    let model = super::describe::load_model(&a.model)?;
    let describer = pmc_describe::Describer::new(&model);
    for dir in &a.dataset {
        let ds = common::read(dir, a.format)?;
        anyhow::ensure!(ds.items.iter().any(|it| it.labels.is_some()), "{}: no labelled sequences (annotated repetitions) to measure", dir.display());
        let bar = super::progress::sequences("live", ds.len());
        let r = pmc_describe::live::evaluate(&describer, pmc_describe::LiveParams::default(), &ds.items, &mut |i, _| bar.set_position(i as u64))?;
        bar.finish_and_clear();
        if a.json {
            let mut v = serde_json::to_value(&r)?;
            if let Some(o) = v.as_object_mut() {
                o.insert("dataset".into(), dir.display().to_string().into());
            }
            println!("{}", serde_json::to_string(&v)?);
            continue;
        }
        let n = r.sequences.max(1) as f64;
        println!("live vs offline: {} ({} sequences{})", dir.display(), r.sequences, if r.skipped > 0 { format!(", {} without any detection skipped", r.skipped) } else { String::new() });
        println!("  final program = offline    {:>4} / {}  ({:.1}%; identical spans too: {})", r.final_same_tokens, r.sequences, 100.0 * r.final_same_tokens as f64 / n, r.final_identical);
        println!("  reported = offline         {:>4} / {}  (the repetition events alone, before revisions)", r.reported_same_tokens, r.sequences);
        println!("  NormED vs truth            offline {:.3}   final {:.3}   reported {:.3}", r.normed_offline, r.normed_final, r.normed_reported);
        println!("  latency (true end -> event) median {:.2} s   p90 {:.2} s   mean {:.2} s   ({} of {} true repetitions matched by an event)", r.latency_median_s, r.latency_p90_s, r.latency_mean_s, r.matched_repetitions, r.true_repetitions);
        println!("  revisions                  {} ({} renamed, {} added, {} removed) in {} sequences; {} events in all", r.revisions, r.renamed, r.added, r.removed, r.revised_sequences, r.events);
        println!("  speed                      {:.0}x real time on this thread ({:.0} s of stream in {:.1} s)", r.stream_s / r.live_s.max(1e-9), r.stream_s, r.live_s);
    }
    Ok(())
}

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  RAYON_NUM_THREADS=1 pmc eval describe ../shared/data/repcount_dev --folds 5 --baselines\n  RAYON_NUM_THREADS=1 pmc eval describe ../shared/data/repcount_dev ../shared/data/penn_action --confusion penn_confusion.png\n  pmc eval describe data/ --singles-per-concept 5 --json")]
pub struct DescribeArgs {
    /// Labelled datasets: with annotated repetitions (RepCount layout) and with clip labels only
    /// (Penn Action, measured by top-1 accuracy: the concept with most repetitions in a clip's
    /// program). The folds split each (clips stratified by action).
    #[arg(required = true, num_args = 1..)]
    pub dataset: Vec<PathBuf>,
    /// Input format (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Evaluate this trained model on the whole dataset instead of cross-validating (only valid
    /// on data the model was not trained on).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Cross-validation folds over the videos.
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// Mixes built from each validation fold (at most 10,000).
    #[arg(long, default_value_t = 20, value_parser = common::at_most::<10_000>)]
    pub eval_mixes: usize,
    /// Also run the raw-frame network and the training-free periodicity counter.
    #[arg(long)]
    pub baselines: bool,
    /// Repeat the cross-validation with this many seeds (--seed, --seed + 1, ...; each seeds the
    /// folds, the early-stopping split and the training) and report the mean and standard
    /// deviation: one seed's numbers vary a lot on a dataset this small.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=20))]
    pub seeds: u16,
    /// Write the full JSON report here.
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Draw the clip-labelled videos' confusion matrix (true action x top-1 concept) to this PNG
    /// (of the first seed's run).
    #[arg(long)]
    pub confusion: Option<PathBuf>,
    #[command(flatten)]
    pub opts: RecipeOpts,
}

pub fn run(a: Args) -> Result<()> {
    match a.cmd {
        EvalCmd::Describe(d) => run_describe(d),
        EvalCmd::Open(o) => super::eval_open::run(o),
        EvalCmd::Synthesis(s) => super::eval_synthesis::run_synthesis(s),
        EvalCmd::TrainClassifier(t) => super::eval_synthesis::run_train(t),
        EvalCmd::Roundtrip(r) => super::roundtrip::run(r),
        EvalCmd::Plausibility(r) => super::plausibility::run(r),
        EvalCmd::Live(l) => run_live(l),
    }
}

fn run_describe(a: DescribeArgs) -> Result<()> {
    let mut plan = pmc_io::OutputPlan::new();
    for d in &a.dataset {
        plan = plan.input(d);
    }
    if let Some(p) = &a.json_out {
        plan = plan.file(p, &["json"]);
    }
    if let Some(p) = &a.confusion {
        plan = plan.file(p, &["png"]);
    }
    let outputs = plan.prepare()?;
    let TrainingData { videos, clips, concepts } = training_data(&a.dataset, a.format, a.model.is_none())?;
    if a.confusion.is_some() && clips.is_empty() {
        anyhow::bail!("--confusion: no clip-labelled dataset given (a Penn Action folder), so there is no confusion matrix");
    }
    let subset: Vec<&str> = pmc_io::pennaction::SHARED_WITH_REPCOUNT.iter().map(|(_, c)| *c).collect();
    let mut report = if let Some(m) = &a.model {
        let model = super::describe::load_model(&Some(m.clone()))?;
        let mut r = serde_json::json!({"class_agnostic": true});
        if !videos.is_empty() {
            r["model"] = evaluate_model(&model, &videos)?;
        }
        if !clips.is_empty() {
            r["clips"] = evaluate_clips(&model, &clips, &subset)?;
        }
        r
    } else {
        let mut runs = Vec::new();
        for k in 0..a.seeds as u64 {
            let mut p = a.opts.params();
            p.seed = a.opts.seed + k;
            p.train.seed = p.seed;
            let (so, val) = a.opts.synthetic_options(p.seed)?;
            p.val_extra = val;
            let extract = p.extract;
            let extra: Option<pmc_describe::cv::ExtraVideos> = (so.videos > 0).then(|| {
                let f: pmc_describe::cv::ExtraVideos = std::sync::Arc::new(move |tr: &[(pmc_motion::Sequence, pmc_motion::Labels)], seed: u64| {
                    let so = pmc_concepts::augment::SyntheticOptions { seed, ..so.clone() };
                    pmc_concepts::augment::synthetic_from_videos(tr, &extract, &so)
                        .map_err(|e| pmc_describe::DescribeError::Input(format!("synthetic training videos: {e}")))
                });
                f
            });
            let o = CvOptions { folds: a.folds, eval_mixes: a.eval_mixes, baselines: a.baselines, raw_frames: a.baselines, seed: p.seed, verbose: a.opts.verbose, extra };
            if a.seeds > 1 {
                eprintln!("seed {} ({} of {})", p.seed, k + 1, a.seeds);
            }
            let spin = super::progress::spinner("eval describe");
            let run = cross_validate(&videos, &clips, &subset, &concepts, &p, &o, &mut |s| spin.suspend(|| eprintln!("{s}")));
            spin.finish_and_clear();
            runs.push(run?);
        }
        if runs.len() == 1 {
            runs.remove(0)
        } else {
            let summary = seed_summary(&runs);
            serde_json::json!({"class_agnostic": true, "seeds": runs.len(), "summary": summary, "runs": runs})
        }
    };
    report["dataset"] = serde_json::json!(a.dataset.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "));
    if let Some(p) = &a.json_out {
        pmc_io::atomic_write(outputs.temp(p), serde_json::to_string_pretty(&report)?.as_bytes())
            .map_err(|e| anyhow::anyhow!(outputs.message(e)))?;
    }
    if let Some(p) = &a.confusion {
        let clips_report = if report["clips"].is_object() { &report["clips"] } else { &report["runs"][0]["clips"] };
        let c = &clips_report["confusion"];
        let names = |v: &serde_json::Value| -> Vec<String> {
            v.as_array().map(|a| a.iter().filter_map(|x| x.as_str().map(String::from)).collect()).unwrap_or_default()
        };
        let (rows, cols) = (names(&c["rows"]), names(&c["columns"]));
        let counts: Vec<Vec<usize>> = serde_json::from_value(c["counts"].clone())?;
        let title = if a.model.is_some() { "clips: top-1 concept" } else { "clips: top-1 concept, cross-validated" };
        pmc_eval::plot::confusion_matrix(&rows, &cols, &counts, title, outputs.temp(p)).map_err(|e| anyhow::anyhow!(outputs.message(e)))?;
    }
    outputs.commit()?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if let Some(runs) = report["runs"].as_array() {
        for r in runs {
            println!("seed {}", r["options"]["seed"]);
            print!("{}", table(r));
        }
        print!("{}", summary_table(&report["summary"], runs.len()));
    } else {
        print!("{}", table(&report));
    }
    Ok(())
}

/// The headline metrics of each variant: (key in the report, path to the value).
const HEADLINE: [(&str, &[&str]); 6] = [
    ("mae", &["overall", "mae"]),
    ("obo", &["overall", "obo"]),
    ("exercise_accuracy", &["overall", "exercise_accuracy"]),
    ("mix_seqacc", &["mixes", "seqacc"]),
    ("mix_normed", &["mixes", "normed"]),
    ("mix_map@0.5", &["mixes", "localisation", "map@0.5"]),
];

/// Mean and (population) standard deviation over runs of every variant's headline metrics.
fn seed_summary(runs: &[serde_json::Value]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for variant in ["model", "model_no_classifier", "model_ctc_only", "raw_frames", "periodicity"] {
        if runs[0].get(variant).is_none() {
            continue;
        }
        let mut m = serde_json::Map::new();
        for (key, path) in HEADLINE {
            let vals: Vec<f64> = runs
                .iter()
                .filter_map(|r| path.iter().try_fold(&r[variant], |v, k| v.get(*k)).and_then(|v| v.as_f64()))
                .collect();
            if vals.len() != runs.len() {
                continue;
            }
            let n = vals.len() as f64;
            let mean = vals.iter().sum::<f64>() / n;
            let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
            m.insert(key.to_string(), serde_json::json!({"mean": mean, "std": sd, "values": vals}));
        }
        out.insert(variant.to_string(), serde_json::Value::Object(m));
    }
    // The clip-labelled videos' top-1 accuracy (overall and on the subset).
    for part in ["clips", "clips_no_classifier"] {
        if !runs[0][part].is_object() {
            continue;
        }
        let mut m = serde_json::Map::new();
        for key in ["top1", "subset_top1"] {
            let vals: Vec<f64> = runs.iter().filter_map(|r| r[part][key].as_f64()).collect();
            if vals.len() == runs.len() {
                let n = vals.len() as f64;
                let mean = vals.iter().sum::<f64>() / n;
                let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
                m.insert(key.to_string(), serde_json::json!({"mean": mean, "std": sd, "values": vals}));
            }
        }
        out.insert(part.to_string(), serde_json::Value::Object(m));
    }
    serde_json::Value::Object(out)
}

fn summary_table(summary: &serde_json::Value, n: usize) -> String {
    let mut s = format!("mean +- std over {n} seeds\n{:<16}", "variant");
    for (key, _) in HEADLINE {
        s += &format!(" {key:>17}");
    }
    s += "\n";
    if let Some(obj) = summary.as_object() {
        for (variant, m) in obj {
            if variant.starts_with("clips") {
                let f = |k: &str| match (m[k]["mean"].as_f64(), m[k]["std"].as_f64()) {
                    (Some(a), Some(b)) => format!("{a:.3} +- {b:.3}"),
                    _ => "-".into(),
                };
                s += &format!("{variant} top-1 {}, on the subset {}\n", f("top1"), f("subset_top1"));
                continue;
            }
            s += &format!("{variant:<16}");
            for (key, _) in HEADLINE {
                s += &match (m[key]["mean"].as_f64(), m[key]["std"].as_f64()) {
                    (Some(a), Some(b)) => format!(" {:>17}", format!("{a:.3} +- {b:.3}")),
                    _ => format!(" {:>17}", "-"),
                };
            }
            s += "\n";
        }
    }
    s
}
