//! `pmc eval open DATASET`: the open vocabulary's leave-one-concept-out evaluation (unknown
//! detection, counting of unknown movement, teaching from k example clips), see
//! [`pmc_describe::open::evaluate`].

use super::common;
use super::train::{training_data, RecipeOpts, TrainingData};
use anyhow::{anyhow, Result};
use pmc_describe::open::{evaluate, OpenOptions};
use pmc_io::Format;
use std::path::PathBuf;

/// The simulator's exercises that no real dataset of the project has: the extra unknowns.
pub const SIM_UNKNOWNS: [&str; 3] = ["lunge", "torso_twist", "high_knees"];

#[derive(clap::Args)]
#[command(after_help = "Example:\n  RAYON_NUM_THREADS=1 pmc eval open ../shared/data/repcount_dev --reliability reliability.png --json-out open.json")]
pub struct OpenArgs {
    /// Labelled datasets with annotated repetitions (RepCount layout), one concept per video.
    #[arg(required = true, num_args = 1..)]
    pub dataset: Vec<PathBuf>,
    /// Input format (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Simulated sequences per exercise the data lacks (lunge, torso_twist, high_knees), per-frame
    /// normalised like RepCount, described as extra unknowns by every round's model (0: none).
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u16).range(0..=100))]
    pub sim_unknowns: u16,
    /// Draws of example clips per number of examples (k = 1 and 3) and left-out concept.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u16).range(1..=50))]
    pub draws: u16,
    /// Write the full JSON report (every described sequence, every teaching draw) here.
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    /// Draw the reliability curve of the block confidences to this PNG.
    #[arg(long)]
    pub reliability: Option<PathBuf>,
    /// Train each round's model without the span classifier, so blocks are named and scored by
    /// the network alone (as the bundled model does): the calibration of such models.
    #[arg(long)]
    pub no_classifier: bool,
    #[command(flatten)]
    pub opts: RecipeOpts,
}

pub fn run(a: OpenArgs) -> Result<()> {
    let mut plan = pmc_io::OutputPlan::new();
    for d in &a.dataset {
        plan = plan.input(d);
    }
    if let Some(p) = &a.json_out {
        plan = plan.file(p, &["json"]);
    }
    if let Some(p) = &a.reliability {
        plan = plan.file(p, &["png"]);
    }
    let outputs = plan.prepare()?;
    let TrainingData { videos, clips, concepts } = training_data(&a.dataset, a.format, true)?;
    if !clips.is_empty() {
        return Err(anyhow!("pmc eval open takes datasets with annotated repetitions only ({} clip-labelled clips given)", clips.len()));
    }
    let extra = sim_unknowns(a.sim_unknowns as usize, a.opts.seed)?;
    let mut p = a.opts.params();
    p.classifier = !a.no_classifier;
    let o = OpenOptions { seed: a.opts.seed, draws: a.draws as usize, ..OpenOptions::default() };
    let spin = super::progress::spinner("eval open");
    let report = evaluate(&videos, &extra, &concepts, &p, &o, &mut |s| spin.suspend(|| eprintln!("{s}")));
    spin.finish_and_clear();
    let mut report = report?;
    report["dataset"] = serde_json::json!(a.dataset.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "));
    report["classifier"] = serde_json::json!(!a.no_classifier);
    report["sim_unknowns"] = serde_json::json!({"per_exercise": a.sim_unknowns, "exercises": SIM_UNKNOWNS});
    if let Some(path) = &a.json_out {
        pmc_io::atomic_write(outputs.temp(path), serde_json::to_string_pretty(&report)?.as_bytes()).map_err(|e| anyhow!(outputs.message(e)))?;
    }
    if let Some(path) = &a.reliability {
        let bins: Vec<pmc_eval::plot::ReliabilityBin> = report["reliability"]
            .as_array()
            .map(|v| {
                v.iter()
                    .map(|b| pmc_eval::plot::ReliabilityBin {
                        mean_confidence: b["mean_confidence"].as_f64().unwrap_or(f64::NAN),
                        positive_share: b["known_share"].as_f64().unwrap_or(f64::NAN),
                        items: b["blocks"].as_u64().unwrap_or(0) as usize,
                    })
                    .collect()
            })
            .unwrap_or_default();
        let title = format!("open vocabulary, leave-one-concept-out (AUROC {:.3})", report["blocks"]["auroc"].as_f64().unwrap_or(f64::NAN));
        pmc_eval::plot::reliability_curve(&bins, &title, outputs.temp(path)).map_err(|e| anyhow!(outputs.message(e)))?;
    }
    outputs.commit()?;
    print!("{}", table(&report));
    Ok(())
}

/// `n` simulated single-block sequences of each of [`SIM_UNKNOWNS`], made like RepCount's
/// (per-frame normalised), prepared, labelled with their exercise and count.
fn sim_unknowns(n: usize, seed: u64) -> Result<Vec<(pmc_motion::Sequence, pmc_motion::Labels)>> {
    let mut out = Vec::new();
    for (k, ex) in SIM_UNKNOWNS.iter().enumerate() {
        if n == 0 {
            break;
        }
        let cfg = pmc_sim::SimConfig { exercises: vec![ex.to_string()], multi_fraction: 0.0, reps: [4, 12], ..pmc_sim::SimConfig::default() };
        let ds = pmc_sim::simulate_dataset(n, &cfg, seed.wrapping_add(0x51_u64 * (k as u64 + 1)))?;
        let ds = pmc_sim::repcount_ready(&ds)?;
        for (i, it) in ds.items.into_iter().enumerate() {
            let mut l = it.labels.ok_or_else(|| anyhow!("simulated {ex}: no labels"))?;
            l.exercise = ex.to_string();
            let mut s = pmc_describe::features::prepare(&it.sequence)?;
            s.source.name = format!("sim_{ex}_{i}");
            out.push((s, l));
        }
    }
    Ok(out)
}

fn table(r: &serde_json::Value) -> String {
    let f = |v: &serde_json::Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.3}"));
    let b = &r["blocks"];
    let v = &r["videos"];
    let u = &r["unknown_counting"];
    let mut s = String::new();
    s += &format!(
        "unknown detection ({} known / {} unknown blocks): AUROC {}  known called unknown {}  unknown flagged {}  calibration error {}\n",
        b["known"], b["unknown"], f(&b["auroc"]), f(&b["known_called_unknown"]), f(&b["unknown_flagged"]), f(&b["expected_calibration_error"])
    );
    s += &format!(
        "videos ({} known / {} unknown): AUROC {}  known accuracy {}  known called unknown {}  unknown flagged {}\n",
        v["known"], v["unknown"], f(&v["auroc"]), f(&v["known_accuracy"]), f(&v["known_called_unknown"]), f(&v["unknown_flagged"])
    );
    s += &format!("counting unknown videos ({}): MAE {}  OBO {}\n", u["videos"], f(&u["mae"]), f(&u["obo"]));
    if let Some(t) = r["teach"].as_object() {
        for (k, x) in t {
            s += &format!(
                "teach {k} ({} draws): taught concept right {}  known accuracy {} -> {} (drop {})\n",
                x["draws"], f(&x["accuracy"]), f(&x["known_before"]), f(&x["known_after"]), f(&x["known_drop"])
            );
        }
    }
    s
}
