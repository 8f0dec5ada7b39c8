//! `pmc bench`: single-threaded throughput benchmarks.

use anyhow::{anyhow, Result};
use pmc_primitives::{extract, Error as PrimError, ExtractParams};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc bench primitives\n  pmc bench primitives ../shared/data/repcount_dev --repeat 3\n  pmc bench describe\n  pmc bench long\n  pmc bench long --frames 200000\n  RAYON_NUM_THREADS=1 pmc bench live")]
pub struct Args {
    /// What to benchmark: `primitives` (extraction at default settings) or `describe` (one
    /// 1800-frame sequence end to end with the bundled model: load, primitives, network, decode,
    /// align) or `long` (one sequence of 10k, 100k and 1M frames described: time and peak
    /// memory, each in its own process).
    /// `live`: the live describer over a one-hour stream, speed and peak memory at 10 and 60
    /// minutes.
    /// `serve`: through a local `pmc serve`, opening the sample video to its program, and an
    /// edit to the edited motion.
    #[arg(value_parser = ["primitives", "describe", "long", "live", "serve"])]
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
    /// `long`: measure this one length (frames) in this process instead of 10k, 100k and 1M.
    #[arg(long)]
    pub frames: Option<usize>,
}

use super::bench_long::peak_rss_kib;

pub fn run(a: Args) -> Result<()> {
    if a.what == "describe" {
        return super::describe::bench(a.dataset, a.model, a.repeat);
    }
    if a.what == "serve" {
        return super::serve::bench(a.repeat);
    }
    if a.what == "live" {
        return super::bench_live::run(&a.dataset, &a.model);
    }
    if a.what == "long" {
        return match a.frames {
            Some(n) => super::bench_long::run_one(n, &a.dataset, &a.model),
            None => super::bench_long::run_all(&a.dataset, &a.model),
        };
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
