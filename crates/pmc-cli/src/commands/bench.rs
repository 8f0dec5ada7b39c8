//! `pmc bench`: single-threaded throughput benchmarks.

use anyhow::{anyhow, Result};
use pmc_primitives::{extract, Error as PrimError, ExtractParams};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc bench primitives\n  pmc bench primitives ../shared/data/repcount_dev --repeat 3\n  pmc bench primitives --no-period-prior")]
pub struct Args {
    /// What to benchmark: `primitives` (extraction at default settings) or `describe` (one
    /// 1800-frame sequence end to end with the bundled model: load, primitives, network, decode,
    /// align).
    #[arg(value_parser = ["primitives", "describe"])]
    pub what: String,
    /// A RepCount-layout dataset (default ../shared/data/repcount_dev).
    pub dataset: Option<PathBuf>,
    /// Passes over the dataset; the best is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// `describe`: model directory (default: the bundled model).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// `primitives`: extract with the defaults before the period prior (lambda 20000, no prior)
    /// instead of today's defaults.
    #[arg(long)]
    pub no_period_prior: bool,
}

/// Peak resident memory (VmHWM) in KiB, from /proc/self/status.
fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

pub fn run(a: Args) -> Result<()> {
    if a.what == "describe" {
        return super::describe::bench(a.dataset, a.model, a.repeat);
    }
    let dir = a.dataset.unwrap_or_else(|| PathBuf::from("../shared/data/repcount_dev"));
    let ds = pmc_io::read_repcount(&dir)?;
    let params = if a.no_period_prior { ExtractParams::without_period_prior() } else { ExtractParams::default() };
    let mut best = f64::INFINITY;
    let (mut frames, mut prims) = (0usize, 0usize);
    for _ in 0..a.repeat.max(1) {
        let t0 = Instant::now();
        frames = 0;
        prims = 0;
        for item in &ds.items {
            match extract(&item.sequence, &params) {
                Ok(p) => {
                    frames += p.num_frames;
                    prims += p.len();
                }
                Err(PrimError::NoDetections { .. }) => {}
                Err(e) => return Err(anyhow!("{}: {e}", item.sequence.source.name)),
            }
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    let which = if a.no_period_prior { "the defaults without the period prior" } else { "default parameters" };
    println!("bench primitives: {} ({} sequences), one thread, {which}", dir.display(), ds.len());
    println!("  frames      {frames} -> {prims} primitives");
    println!("  time        {:.3} s (best of {})", best, a.repeat.max(1));
    println!("  throughput  {:.0} frames/s", frames as f64 / best);
    match peak_rss_kib() {
        Some(k) => println!("  peak memory {:.1} MiB (VmHWM, whole process incl. the loaded dataset)", k as f64 / 1024.0),
        None => println!("  peak memory unavailable (no /proc/self/status)"),
    }
    Ok(())
}
