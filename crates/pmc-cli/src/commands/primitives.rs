//! `pmc primitives`: extract cubic-spline primitives (concrete programs) from keypoints.

use super::common;
use anyhow::{Context, Result};
use pmc_io::Format;
use pmc_primitives::{extract_detailed, DatasetStats, Error as PrimError, ExtractParams, StatsAccumulator};
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Output (canonical 512 coordinates; end_frame exclusive, a joint's curve is evaluated at frame t \
in [start_frame, end_frame) with u = (t - start_frame) / (end_frame - start_frame)):\n  \
{\"name\", \"layout\", \"fps\", \"num_frames\", \"primitives\": [{\"start_frame\", \"end_frame\", \"curves\": \
[[[x0,y0],[x1,y1],[x2,y2],[x3,y3]], ...one per joint]}], \"reconstruction_error\"}\n  \
One JSON object for a single sequence, JSON Lines (one object per sequence) for a dataset.\n\n\
Examples:\n  pmc primitives ../shared/data/repcount_dev -o programs.jsonl --stats-json stats.json\n  \
pmc primitives ../shared/data/repcount_dev --lambda 10000 --min-len 4 --max-len 30 -o p.jsonl\n  \
pmc primitives ../shared/data/repcount_dev --no-period-prior -o p.jsonl   (lambda 20000, no period prior)")]
pub struct Args {
    /// A keypoint file, a folder of per-frame files, or a dataset directory.
    pub input: PathBuf,
    /// Input format (auto detects it from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Output file: a JSON object (one sequence) or JSON Lines (a dataset).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Cost per primitive (squared canonical units); larger gives fewer, longer primitives.
    #[arg(long)]
    pub lambda: Option<f64>,
    /// Shortest primitive in frames (>= 3).
    #[arg(long)]
    pub min_len: Option<usize>,
    /// Longest primitive in frames.
    #[arg(long)]
    pub max_len: Option<usize>,
    /// The defaults before the period prior (lambda 20000, no prior: what the first description
    /// models were trained with); the other flags still override it.
    #[arg(long)]
    pub no_period_prior: bool,
    /// Weight of the period-aware length prior (0 = off): each primitive should cover 1 / m of
    /// the motion's cycle, m per cycle from the plain DP's count.
    #[arg(long)]
    pub period_prior: Option<f64>,
    /// The prior's phase: anchored on the motion's cycles (true) or uniform, t / period (false).
    #[arg(long)]
    pub period_prior_anchored: Option<bool>,
    /// Also write the statistics (pooled and per sequence) as JSON to this file.
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
    /// Extract only shard K of N (1 <= K <= N) of a dataset's sequences: those whose name's
    /// FNV-1a 64-bit hash mod N is K - 1; the output is then JSON Lines (README: Large corpora).
    #[arg(long, value_name = "K/N", value_parser = common::Shard::parse)]
    pub shard: Option<common::Shard>,
}

pub fn run(a: Args) -> Result<()> {
    let mut plan = pmc_io::OutputPlan::new().input(&a.input).file(&a.output, &["json", "jsonl"]);
    if let Some(p) = &a.stats_json {
        plan = plan.file(p, &["json"]);
    }
    let outputs = plan.prepare()?;
    let ds = common::read(&a.input, a.format)?;
    let several = ds.len() > 1;
    let ds = common::shard_dataset(ds, a.shard, &a.input);
    let mut params = if a.no_period_prior { ExtractParams::without_period_prior() } else { ExtractParams::default() };
    if let Some(l) = a.lambda {
        params.lambda = l;
    }
    if let Some(m) = a.min_len {
        params.min_len = m;
    }
    if let Some(m) = a.max_len {
        params.max_len = m;
    }
    if let Some(w) = a.period_prior {
        params.period_prior = w;
    }
    if let Some(b) = a.period_prior_anchored {
        params.period_prior_anchored = b;
    }
    params.validate()?;
    let mut acc = StatsAccumulator::new();
    let mut lines = Vec::new();
    let mut skipped = Vec::new();
    let bar = super::progress::sequences("primitives", ds.len());
    for item in &ds.items {
        bar.inc(1);
        let name = &item.sequence.source.name;
        match extract_detailed(&item.sequence, &params) {
            Ok(ex) => {
                acc.add(&ex, item.labels.as_ref());
                lines.push(ex.program.to_json()?);
            }
            // A sequence with nothing detected has no program; say so and go on with the rest.
            Err(e @ PrimError::NoDetections { .. }) if several => skipped.push(format!("{name}: {e}")),
            Err(e) => return Err(e).with_context(|| format!("sequence '{name}'")),
        }
    }
    bar.finish_and_clear();
    // A shard may keep no sequence: an empty file, which merges as nothing.
    let mut out = lines.join("\n");
    if !lines.is_empty() {
        out.push('\n');
    }
    let named = |e: pmc_io::Error| anyhow::anyhow!(outputs.message(e));
    pmc_io::atomic_write(outputs.temp(&a.output), out.as_bytes()).map_err(named)?;
    let d = acc.finish();
    if let Some(p) = &a.stats_json {
        let v = serde_json::json!({
            "input": a.input.display().to_string(),
            "params": params,
            "skipped": skipped,
            "dataset": d,
            "per_sequence": acc.per_sequence(),
        });
        pmc_io::atomic_write(outputs.temp(p), serde_json::to_string_pretty(&v)?.as_bytes()).map_err(named)?;
    }
    outputs.commit()?;
    for s in &skipped {
        eprintln!("pmc: skipped {s}");
    }
    print_stats(&d, &params);
    println!("  wrote       {} ({} programs)", a.output.display(), lines.len());
    if let Some(p) = &a.stats_json {
        println!("  stats       {}", p.display());
    }
    Ok(())
}

fn print_stats(d: &DatasetStats, p: &ExtractParams) {
    println!(
        "primitives (lambda {}, lengths {}-{}, period prior {}{}): {} sequences, {} frames",
        p.lambda,
        p.min_len,
        p.max_len,
        p.period_prior,
        if p.period_prior > 0.0 { if p.period_prior_anchored { " anchored" } else { " uniform" } } else { "" },
        d.sequences,
        d.frames
    );
    println!(
        "  primitives  {} ({:.1} frames each, {:.2} per second, compression {:.3})",
        d.primitives, d.mean_primitive_frames, d.primitives_per_second, d.compression_ratio
    );
    println!(
        "  error raw   mean {:.2}  median {:.2}  p90 {:.2}  (canonical units, detected frames only)",
        d.error_raw_mean, d.error_raw_median, d.error_raw_p90
    );
    println!("  error clean mean {:.2}  median {:.2}  (against the repaired input)", d.error_clean_mean, d.error_clean_median);
    if d.repetitions > 0 {
        println!(
            "  repetitions {}: primitives per repetition median {} (mean {:.2}), {:.1}% at their sequence's mode",
            d.repetitions,
            d.primitives_per_repetition_median,
            d.primitives_per_repetition_mean,
            100.0 * d.repetitions_at_mode_fraction
        );
    }
    println!("  repaired    {} points, {} frames", d.points_repaired, d.frames_repaired);
}
