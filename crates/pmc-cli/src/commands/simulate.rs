//! `pmc simulate`: synthetic labelled exercise sequences from the built-in simulator.

use anyhow::{bail, Context, Result};
use pmc_motion::{Dataset, Item};
use pmc_sim::{parse_program, repcount_ready, simulate_dataset_with_progress, simulate_sequence, SimConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Output:\n  \
A directory receives a RepCount-layout dataset (keypoints_xy_u16.npy, detected_u8.npy, index.csv;\n  \
per-frame normalised to [0, 1] exactly as RepCount; single dropped joints are interpolated because\n  \
the layout only marks whole frames as undetected). A file ending in .json (pmc sequence JSON with\n  \
labels), .csv or .npy receives one sequence in pixels, for drawing with `pmc render`.\n\n\
Exercises: jump_jack, squat, front_raise, lunge, torso_twist, high_knees, push_up, pull_up, situp,\n  \
bench_pressing. The same seed always gives the same output, bit for bit.\n\n\
Examples:\n  \
pmc simulate -o sim_rc --sequences 50 --seed 1\n  \
pmc simulate -o sim_rc --exercises squat,jump_jack,push_up --multi-fraction 1\n  \
pmc simulate --program \"squat x4, jump_jack x6\" -o demo.json\n  \
pmc simulate --program \"lunge x5\" --sequences 10 -o lunges_rc --fps 25\n  \
pmc info sim_rc --per-sequence")]
pub struct Args {
    /// Output directory (RepCount layout) or a .json/.csv/.npy file (one sequence, pixels).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Number of sequences (default 20; with --program, 1).
    #[arg(long)]
    pub sequences: Option<usize>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Exercises to draw from, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub exercises: Vec<String>,
    /// A fixed program for every sequence, e.g. "squat x4, jump_jack x6".
    #[arg(long)]
    pub program: Option<String>,
    /// Frames per second (default 30).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Fraction of multi-exercise sequences (0-1, default 0.5).
    #[arg(long)]
    pub multi_fraction: Option<f64>,
    /// No keypoint noise and no dropped detections.
    #[arg(long)]
    pub clean: bool,
    /// A JSON simulator configuration (fields of pmc_sim::SimConfig; missing fields take defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub limit: super::common::FrameLimit,
}

/// About how many frames one sequence of `program` (a fixed program, or `None`: drawn as
/// `pmc_sim::simulate_dataset` draws them) has: repetitions and idle filler at their ranges' middles.
fn mean_sequence_frames(cfg: &SimConfig, program: Option<&[(String, usize)]>) -> f64 {
    let mid = |r: [f64; 2]| (r[0] + r[1]) / 2.0;
    let (reps, blocks) = match program {
        Some(p) => (p.iter().map(|(_, n)| *n as f64).sum::<f64>(), p.len() as f64),
        None => {
            let multi_blocks = (cfg.blocks[0] + cfg.blocks[1]) as f64 / 2.0;
            let blocks = 1.0 + cfg.multi_fraction * (multi_blocks - 1.0);
            (blocks * (cfg.reps[0] + cfg.reps[1]) as f64 / 2.0, blocks)
        }
    };
    cfg.fps * (reps * mid(cfg.rep_seconds) + (blocks + 1.0) * mid(cfg.idle_seconds))
}

pub fn run(a: Args) -> Result<()> {
    // Checked before anything is simulated; a directory is built beside the target and swapped in whole.
    let file_output = pmc_io::is_file_output(&a.output, pmc_io::OutputKind::EXTENSIONS)?;
    let plan = pmc_io::OutputPlan::new().inputs(a.config.as_deref());
    let plan = if file_output { plan.file(&a.output, pmc_io::OutputKind::EXTENSIONS) } else { plan.dir(&a.output, pmc_io::REPCOUNT_DIR) };
    let outputs = plan.prepare()?;
    let tmp = outputs.temp(&a.output).to_path_buf();
    let mut cfg = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
            serde_json::from_str::<SimConfig>(&text).with_context(|| format!("{}: bad simulator configuration", p.display()))?
        }
        None => SimConfig::default(),
    };
    if let Some(f) = a.fps {
        cfg.fps = f;
    }
    if !a.exercises.is_empty() {
        cfg.exercises = a.exercises.iter().map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
    }
    if let Some(m) = a.multi_fraction {
        cfg.multi_fraction = m;
    }
    if a.clean {
        cfg.noise = [0.0, 0.0];
        cfg.drop_frame_prob = 0.0;
        cfg.drop_joint_prob = 0.0;
    }
    cfg.validate()?;
    let program = a.program.as_deref().map(parse_program).transpose()?;
    let n = a.sequences.unwrap_or(if program.is_some() { 1 } else { 20 });
    if n == 0 {
        bail!("--sequences must be at least 1");
    }
    let what = if n == 1 { "the simulated sequence makes".to_string() } else { format!("{n} simulated sequences make") };
    a.limit.check(&what, n as f64 * mean_sequence_frames(&cfg, program.as_deref()), true)?;
    let bar = super::progress::bar("simulate", n as u64, "sequences");
    let ds = match program {
        Some(program) => {
            let mut master = ChaCha8Rng::seed_from_u64(a.seed);
            let mut items = Vec::with_capacity(n);
            for k in 0..n {
                let mut rng = if k == 0 { ChaCha8Rng::seed_from_u64(a.seed) } else { ChaCha8Rng::seed_from_u64(rand::Rng::random(&mut master)) };
                let (mut seq, labels) = simulate_sequence(&program, &cfg, &mut rng)?;
                seq.source.name = format!("sim_{k:04}");
                items.push(Item { sequence: seq, labels: Some(labels) });
                bar.set_position(k as u64 + 1);
            }
            Dataset { items }
        }
        None => simulate_dataset_with_progress(n, &cfg, a.seed, &mut |k| bar.set_position(k as u64))?,
    };
    bar.finish_and_clear();
    let out = &a.output;
    let written = if let Some(kind) = pmc_io::OutputKind::from_path(out).filter(|_| file_output) {
        if ds.len() != 1 {
            bail!("{}: a .json/.csv/.npy file holds one sequence, but {} were simulated; write a directory instead", out.display(), ds.len());
        }
        pmc_io::write_item_as(&ds.items[0], kind, &tmp).map_err(|e| anyhow::anyhow!(outputs.message(e)))?;
        "one sequence, pixels"
    } else {
        pmc_io::write_repcount(&repcount_ready(&ds)?, &tmp).map_err(|e| anyhow::anyhow!(outputs.message(e)))?;
        "RepCount layout"
    };
    outputs.commit()?;
    let frames = ds.total_frames();
    let reps: usize = ds.items.iter().filter_map(|i| i.labels.as_ref()).map(|l| l.count).sum();
    let missing: usize = ds.items.iter().map(|i| i.sequence.missing_count()).sum();
    let all: usize = ds.items.iter().map(|i| i.sequence.positions().len()).sum();
    println!("wrote {} ({written})", out.display());
    println!("  sequences   {}  (seed {})", ds.len(), a.seed);
    println!("  frames      {frames}  ({:.1} s at {} fps)", frames as f64 / cfg.fps, cfg.fps);
    println!("  repetitions {reps} of {}", ds.concepts().join(", "));
    println!("  missing     {:.2}% of joint positions", 100.0 * missing as f64 / all.max(1) as f64);
    for (k, i) in ds.items.iter().enumerate().take(10) {
        let t = i.labels.as_ref().map(|l| l.transcript.as_str()).unwrap_or("-");
        println!("  [{k:>3}] {:<10} {:>6} frames  {t}", i.sequence.source.name, i.sequence.num_frames());
    }
    if ds.len() > 10 {
        println!("  ... {} more", ds.len() - 10);
    }
    Ok(())
}
