//! `pmc eval ...`: evaluation commands. `pmc eval describe DATASET`: k-fold cross-validation over
//! videos of the description model (class-agnostic counting MAE / OBO, exercise accuracy; SeqAcc,
//! NormED and mAP@0.3/0.5/0.7 on mixes built from each validation fold), with baselines.

use super::common;
use super::train::{labelled_videos, RecipeOpts};
use anyhow::Result;
use pmc_describe::cv::{cross_validate, evaluate_model, table, CvOptions};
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
    /// Synthesis metrics: FID / Acc / Div / MM over runs, controlled APE / AVE, baselines.
    Synthesis(super::eval_synthesis::SynthesisArgs),
    /// (Re)train the action classifier the synthesis metrics use as feature extractor.
    TrainClassifier(super::eval_synthesis::TrainClassifierArgs),
    /// Synthesis -> description round trip: random programs synthesised, written as .npy,
    /// described back; exact-transcript and right-concept rates, continuity.
    Roundtrip(super::roundtrip::Args),
}

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  RAYON_NUM_THREADS=1 pmc eval describe ../shared/data/repcount_dev --folds 5 --baselines\n  pmc eval describe data/ --singles-per-concept 5 --json")]
pub struct DescribeArgs {
    pub dataset: PathBuf,
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Evaluate this trained model on the whole dataset instead of cross-validating (only valid
    /// on data the model was not trained on).
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// Mixes built from each validation fold.
    #[arg(long, default_value_t = 20)]
    pub eval_mixes: usize,
    /// Also run the raw-frame network and the training-free periodicity counter.
    #[arg(long)]
    pub baselines: bool,
    /// Write the full JSON report here.
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub opts: RecipeOpts,
}

pub fn run(a: Args) -> Result<()> {
    match a.cmd {
        EvalCmd::Describe(d) => run_describe(d),
        EvalCmd::Synthesis(s) => super::eval_synthesis::run_synthesis(s),
        EvalCmd::TrainClassifier(t) => super::eval_synthesis::run_train(t),
        EvalCmd::Roundtrip(r) => super::roundtrip::run(r),
    }
}

fn run_describe(a: DescribeArgs) -> Result<()> {
    let ds = common::read(&a.dataset, a.format)?;
    let (videos, concepts) = labelled_videos(&ds)?;
    let mut report = if let Some(m) = &a.model {
        let model = super::describe::load_model(&Some(m.clone()))?;
        serde_json::json!({"class_agnostic": true, "model": evaluate_model(&model, &videos)?})
    } else {
        let p = a.opts.params();
        let o = CvOptions { folds: a.folds, eval_mixes: a.eval_mixes, baselines: a.baselines, raw_frames: a.baselines, seed: a.opts.seed, verbose: a.opts.verbose };
        cross_validate(&videos, &concepts, &p, &o, &mut |s| eprintln!("{s}"))?
    };
    report["dataset"] = serde_json::json!(a.dataset.display().to_string());
    if let Some(p) = &a.json_out {
        pmc_io::atomic_write(p, serde_json::to_string_pretty(&report)?.as_bytes())?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", table(&report));
    }
    Ok(())
}
