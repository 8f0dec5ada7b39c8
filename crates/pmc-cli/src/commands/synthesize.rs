//! `pmc synthesize`: motion from a program (`jump_jack x3; squat x2`), sampled from a concept library.

use super::concepts::load_library;
use anyhow::{anyhow, Context as _, Result};
use pmc_concepts::synth::OutRepetition;
use pmc_concepts::{max_frame_step, synthesize, Program, SynthOptions};
use pmc_describe::Description;
use pmc_motion::Sequence;
use pmc_render::{segments_by_label, write_gif, RenderOptions, Scene};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc synthesize 'jump_jack x3; squat x2' -o out.npy --gif out.gif\n  pmc synthesize 'squat x5' --seed 7 --cov-f 0.05 -o squats.json\n  pmc describe real.json --json > real.described.json && pmc synthesize 'squat x4' --timing-from real.described.json -o s.npy\n\nPROGRAM is text (`a x2; b`, `x` or `×`, `;` or `,`) or its JSON form {\"blocks\": [{\"concept\": \"a\", \"count\": 2}]}; a path to a file holding either is read too.")]
pub struct Args {
    pub program: String,
    /// Concept library; default: the bundled models/default/concepts.json.
    #[arg(long)]
    pub concepts: Option<PathBuf>,
    /// Seed of the sampled repetitions (same seed, same output).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Variance scale of the samples: N(mu, cov_f * sigma^2).
    #[arg(long = "cov-f", default_value_t = 0.01)]
    pub cov_f: f64,
    /// Start pose of each sampled block: `real` (a learnt occurrence's own start pose, a real body
    /// and camera view) or `gaussian` (drawn around the library's mean start pose).
    #[arg(long, default_value_t = pmc_concepts::synth::DEFAULT_START)]
    pub start: pmc_concepts::StartPose,
    /// Frame rate of the output.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Frames the first pose is held before the first repetition and the last after the last.
    #[arg(long, default_value_t = pmc_concepts::synth::HOLD_FRAMES)]
    pub hold: usize,
    /// Output sequence: .json (pmc sequence), .npy (float32 T x J x 2, canonical) or .csv.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Also render an animated GIF (each frame's width/height ratio re-estimated from limb
    /// proportions for drawing, as the library's space is normalised per frame).
    #[arg(long)]
    pub gif: Option<PathBuf>,
    /// Follow the per-repetition durations of a described sequence (`pmc describe --json` output;
    /// the first object of JSON Lines).
    #[arg(long = "timing-from")]
    pub timing_from: Option<PathBuf>,
}

/// Per-repetition frame counts of a description file.
pub fn read_timing(path: &Path) -> Result<Vec<usize>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let first = text.lines().find(|l| !l.trim().is_empty()).ok_or_else(|| anyhow!("{}: empty", path.display()))?;
    let d: Description = serde_json::from_str(first)
        .or_else(|_| serde_json::from_str(&text))
        .map_err(|e| anyhow!("{}: not a `pmc describe --json` description: {e}", path.display()))?;
    let t: Vec<usize> = d
        .program
        .iter()
        .flat_map(|b| b.repetitions.iter().map(|r| r.end_frame.saturating_sub(r.start_frame)))
        .filter(|&n| n > 0)
        .collect();
    if t.is_empty() {
        return Err(anyhow!("{}: the description has no repetitions", path.display()));
    }
    Ok(t)
}

/// The program argument: text, JSON, or a file holding either.
pub fn read_program(arg: &str, known: &[String]) -> Result<Program> {
    let p = Path::new(arg);
    let text = if p.is_file() { std::fs::read_to_string(p).with_context(|| format!("reading {arg}"))? } else { arg.to_string() };
    Ok(Program::parse(&text, known)?)
}

/// Renders a sequence with one timeline segment per repetition (coloured by label).
pub fn render_gif(seq: &Sequence, reps: &[OutRepetition], label: impl Fn(&OutRepetition) -> String, path: &Path) -> Result<()> {
    let spans: Vec<(usize, usize)> = reps.iter().map(|r| (r.start_frame, r.end_frame)).collect();
    let labels: Vec<String> = reps.iter().map(label).collect();
    // Drawn with each frame's aspect ratio re-estimated (the library's space is per-frame normalised).
    let shown = pmc_concepts::display::restore_aspect(seq);
    let scene = Scene::new(&shown).with_segments(segments_by_label(&spans, &labels));
    let opts = RenderOptions { width: 360, height: 360, ..RenderOptions::default() };
    write_gif(&scene, &opts, path).map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let lib = load_library(&a.concepts)?;
    let program = read_program(&a.program, &lib.names())?;
    let timing = a.timing_from.as_deref().map(read_timing).transpose()?;
    let opts = SynthOptions { cov_f: a.cov_f, seed: a.seed, fps: a.fps, timing, hold: a.hold, start: a.start, ..SynthOptions::default() };
    let s = synthesize(&lib, &program, &opts)?;
    let mut seq = s.sequence()?;
    seq.source.name = program.to_string();
    pmc_io::write_output(&seq, &a.output)?;
    println!(
        "{}: {} repetitions, {} primitives, {} frames ({:.1} s at {} fps), largest joint step {:.1}; wrote {}",
        program,
        s.repetitions.len(),
        s.program.primitives.len(),
        seq.num_frames(),
        seq.num_frames() as f64 / a.fps,
        a.fps,
        max_frame_step(&seq),
        a.output.display()
    );
    if let Some(g) = &a.gif {
        render_gif(&seq, &s.repetitions, |r| r.concept.clone(), g)?;
        println!("wrote {}", g.display());
    }
    Ok(())
}
