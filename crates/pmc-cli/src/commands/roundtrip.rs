//! `pmc eval roundtrip`: random programs synthesised with a concept library, written as `.npy` and
//! described back with the description model, exactly as `pmc synthesize ... -o OUT.npy` followed
//! by `pmc describe OUT.npy` (same code path, count refinement included); exact-transcript and right-concept rates, per-concept breakdown,
//! count accuracy and the worst frame-to-frame joint step.

use super::common;
use super::concepts::load_library;
use anyhow::{anyhow, Result};
use pmc_concepts::roundtrip::{run as run_roundtrip, RoundTripOptions};
use pmc_io::Format;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc eval roundtrip\n  pmc eval roundtrip --programs 20 --seed 3 --concepts lib.json --json\n  pmc eval roundtrip --verbose   # every program and its description")]
pub struct Args {
    /// Concept library; default: the bundled models/default/concepts.json.
    #[arg(long)]
    pub concepts: Option<PathBuf>,
    /// Description model directory; default: the bundled model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Number of random programs.
    #[arg(long, default_value_t = 100)]
    pub programs: usize,
    /// Seed of the random programs and their synthesis.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Most blocks per program.
    #[arg(long, default_value_t = 3)]
    pub max_blocks: usize,
    /// Most repetitions per block.
    #[arg(long, default_value_t = 5)]
    pub max_count: usize,
    /// Covariance factor of sampled repetitions (0 = the concept means, 1 = the learnt spread).
    #[arg(long = "cov-f", default_value_t = 0.01)]
    pub cov_f: f64,
    /// Start pose of each sampled block: `real` (a learnt occurrence's own start pose, a real body
    /// and camera view) or `gaussian` (drawn around the library's mean start pose).
    #[arg(long, default_value_t = pmc_concepts::synth::DEFAULT_START)]
    pub start: pmc_concepts::StartPose,
    /// Rest frames held before and after (as `pmc synthesize --hold`).
    #[arg(long, default_value_t = pmc_concepts::synth::HOLD_FRAMES)]
    pub hold: usize,
    #[command(flatten)]
    pub describe: super::describe::DescribeFlags,
    /// Print every program and its description (default: only those that came back wrong).
    #[arg(long)]
    pub verbose: bool,
    /// Print the report as JSON (every case included).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub limit: common::FrameLimit,
}

pub fn run(a: Args) -> Result<()> {
    let lib = load_library(&a.concepts)?;
    let model = super::describe::load_model(&a.model)?;
    let names: Vec<String> = lib.names().into_iter().filter(|c| model.config.concepts.contains(c)).collect();
    if names.is_empty() {
        return Err(anyhow!("the library and the description model share no concept"));
    }
    // All programs together, before any is made: blocks uniform in 1..=max_blocks, counts in
    // 1..=max_count, each repetition at the mean duration over the concepts (at 30 fps).
    let mut per_rep = 0.0;
    for c in &names {
        per_rep += super::synthesize::mean_repetition_frames(&lib, c, pmc_concepts::SynthOptions::default().fps)? / names.len() as f64;
    }
    let mean = |m: usize| (1.0 + m.max(1) as f64) / 2.0;
    let per_program = 2.0 * a.hold as f64 + mean(a.max_blocks) * mean(a.max_count) * per_rep;
    let what = format!("{} programs of up to {} blocks of up to {} repetitions make", a.programs, a.max_blocks, a.max_count);
    a.limit.check(&what, a.programs as f64 * per_program, true)?;
    let bar = super::progress::bar("roundtrip", a.programs as u64, "programs");
    let tmp = tempdir()?;
    let describer = a.describe.describer(&model);
    let opts = RoundTripOptions {
        programs: a.programs,
        seed: a.seed,
        max_blocks: a.max_blocks,
        max_count: a.max_count,
        cov_f: a.cov_f,
        hold: a.hold,
        start: a.start,
        ..RoundTripOptions::default()
    };
    let mut describe = |i: usize, seq: &pmc_motion::Sequence| -> pmc_concepts::Result<pmc_describe::Description> {
        // Through the file format, as `pmc describe OUT.npy` reads it.
        let f = tmp.join(format!("p{i}.npy"));
        let io = |e: anyhow::Error| pmc_concepts::Error::Describe(format!("{}: {e}", f.display()));
        pmc_io::write_output(seq, &f).map_err(|e| io(e.into()))?;
        let back = common::read(&f, Format::Auto).map_err(io)?;
        let _ = std::fs::remove_file(&f);
        let s = &back.items.first().ok_or_else(|| io(anyhow!("no sequence read back")))?.sequence;
        // Exactly `pmc describe`'s path (count refinement included unless --no-refine).
        let d = describer.describe(s).map_err(|e| io(e.into()));
        bar.set_position(i as u64 + 1);
        d
    };
    let res = run_roundtrip(&lib, &names, &opts, &mut describe);
    bar.finish_and_clear();
    let _ = std::fs::remove_dir_all(&tmp);
    let rep = res?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&rep)?);
        return Ok(());
    }
    for (i, c) in rep.cases.iter().enumerate() {
        if a.verbose || !c.exact {
            let tag = if c.exact { "ok  " } else if c.concepts_right { "cnt " } else { "MISS" };
            println!("{i:>3} {tag} {:<45} -> {}", c.program, if c.described.is_empty() { "(no repetitions)" } else { &c.described });
        }
    }
    print!("{}", rep.table());
    Ok(())
}

fn tempdir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("pmc-roundtrip-{}", std::process::id()));
    std::fs::create_dir_all(&d).map_err(|e| anyhow!("creating {}: {e}", d.display()))?;
    Ok(d)
}
