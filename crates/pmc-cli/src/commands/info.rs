//! `pmc info`: what is in a file or dataset.

use super::common;
use anyhow::Result;
use pmc_io::Format;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc info ../shared/data/repcount_dev\n  pmc info keypoints.json --json\n  pmc info run/ --format openpose --per-sequence")]
pub struct Args {
    /// A keypoint file, a folder of per-frame files, or a dataset directory.
    pub input: PathBuf,
    /// Input format (auto detects it from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Print one line per sequence as well as the summary.
    #[arg(long)]
    pub per_sequence: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let ds = common::read(&a.input, a.format)?;
    let layouts: Vec<String> = {
        let mut v: Vec<String> = ds.items.iter().map(|i| i.sequence.layout().describe().to_string()).collect();
        v.sort();
        v.dedup();
        v
    };
    let total = ds.total_frames();
    let joints_total: usize = ds.items.iter().map(|i| i.sequence.positions().len()).sum();
    let missing: usize = ds.items.iter().map(|i| i.sequence.missing_count()).sum();
    let undetected: usize = ds
        .items
        .iter()
        .map(|i| (0..i.sequence.num_frames()).filter(|&t| !i.sequence.frame_detected(t)).count())
        .sum();
    let fps: Vec<f64> = ds.items.iter().filter_map(|i| i.sequence.fps).collect();
    let labelled = ds.items.iter().filter(|i| i.labels.is_some()).count();
    let reps: usize = ds.items.iter().filter_map(|i| i.labels.as_ref()).map(|l| l.count).sum();
    let missing_pct = if joints_total > 0 { 100.0 * missing as f64 / joints_total as f64 } else { 0.0 };
    // Clip-level action annotations (Penn Action): clips per action, in name order.
    let mut actions = std::collections::BTreeMap::<String, usize>::new();
    for i in &ds.items {
        if let Some(act) = &i.sequence.annotation.action {
            *actions.entry(act.clone()).or_default() += 1;
        }
    }
    if a.json {
        let per: Vec<serde_json::Value> = ds
            .items
            .iter()
            .map(|i| {
                let s = &i.sequence;
                serde_json::json!({
                    "name": s.source.name, "num_frames": s.num_frames(), "num_joints": s.num_joints(),
                    "layout": s.layout().name(), "fps": s.fps, "missing_fraction": s.missing_fraction(),
                    "transcript": i.labels.as_ref().map(|l| l.transcript.clone()),
                    "action": s.annotation.action, "view": s.annotation.view,
                })
            })
            .collect();
        let v = serde_json::json!({
            "input": a.input.display().to_string(), "sequences": ds.len(), "frames": total,
            "layouts": layouts, "missing_percent": missing_pct, "undetected_frames": undetected,
            "labelled_sequences": labelled, "repetitions": reps, "concepts": ds.concepts(),
            "actions": actions, "per_sequence": per,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("{}", a.input.display());
    println!("  sequences   {}", ds.len());
    println!("  frames      {total}");
    println!("  joints      {}", ds.items[0].sequence.num_joints());
    println!("  layout      {}", layouts.join(", "));
    if fps.is_empty() {
        println!("  fps         unknown");
    } else {
        let (lo, hi) = fps.iter().fold((f64::MAX, f64::MIN), |(l, h), &f| (l.min(f), h.max(f)));
        if (hi - lo).abs() < 1e-9 {
            println!("  fps         {lo}");
        } else {
            println!("  fps         {lo}-{hi}");
        }
    }
    println!("  missing     {missing_pct:.2}% of joint positions ({undetected} frames with no detection)");
    if labelled > 0 {
        println!("  labels      {labelled} sequences, {reps} repetitions of {}", ds.concepts().join(", "));
    }
    if !actions.is_empty() {
        let list: Vec<String> = actions.iter().map(|(act, n)| format!("{act} {n}")).collect();
        let clips: usize = actions.values().sum();
        println!("  actions     {clips} clip{}: {}", if clips == 1 { "" } else { "s" }, list.join(", "));
    }
    if a.per_sequence || ds.len() == 1 {
        for (k, i) in ds.items.iter().enumerate() {
            let s = &i.sequence;
            let annotated = match (&s.annotation.action, &s.annotation.view) {
                (Some(act), Some(view)) => format!("{act} ({view} view)"),
                (Some(act), None) => act.clone(),
                (None, Some(view)) => format!("({view} view)"),
                (None, None) => "-".to_string(),
            };
            let t = i.labels.as_ref().map(|l| l.transcript.clone()).unwrap_or(annotated);
            println!(
                "  [{k:>3}] {:<24} {:>6} frames  {:>5.1}% missing  {t}",
                s.source.name,
                s.num_frames(),
                100.0 * s.missing_fraction()
            );
        }
    }
    Ok(())
}
