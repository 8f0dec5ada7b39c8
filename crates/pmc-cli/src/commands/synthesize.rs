//! `pmc synthesize`: motion from a program (`jump_jack x3; squat x2`), sampled from a concept library.

use super::concepts::library_for;
use anyhow::{anyhow, Context as _, Result};
use pmc_concepts::synth::OutRepetition;
use pmc_concepts::{max_frame_step, synthesize, Program, SynthOptions};
use pmc_describe::Description;
use pmc_motion::Sequence;
use pmc_render::{segments_by_label, write_gif_with_progress, RenderOptions, Scene};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc synthesize 'jump_jack x3; squat x2' -o out.npy --gif out.gif\n  pmc synthesize 'squat x5' --seed 7 --cov-f 0.05 -o squats.json\n  pmc synthesize 'lunge x3' --model models/taught -o lunges.npy   # the library of a `pmc concepts add` model\n  pmc describe real.json --json > real.described.json && pmc synthesize 'squat x4' --timing-from real.described.json -o s.npy\n\nPROGRAM is text (`a x2; b`, `x` or `×`, `;` or `,`) or its JSON form {\"blocks\": [{\"concept\": \"a\", \"count\": 2}]}; a path to a file holding either is read too.")]
pub struct Args {
    pub program: String,
    /// Concept library; default: the bundled models/default/concepts.json.
    #[arg(long)]
    pub concepts: Option<PathBuf>,
    /// The concept library of a model directory, DIR/concepts.json (such as `pmc concepts add`
    /// writes beside the model it taught).
    #[arg(long, value_name = "DIR", conflicts_with = "concepts")]
    pub model: Option<PathBuf>,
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
    /// Also render an animated GIF (concepts learnt from real bodies drawn as they are; in those
    /// learnt per-frame normalised, each frame's width/height ratio re-estimated from limb
    /// proportions for drawing).
    #[arg(long)]
    pub gif: Option<PathBuf>,
    /// Follow the per-repetition durations of a described sequence (`pmc describe --json` output;
    /// the first object of JSON Lines).
    #[arg(long = "timing-from")]
    pub timing_from: Option<PathBuf>,
    #[command(flatten)]
    pub limit: super::common::FrameLimit,
}

/// Per-repetition frame counts of a description file.
pub fn read_timing(path: &Path) -> Result<Vec<usize>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let first = text.lines().find(|l| !l.trim().is_empty()).ok_or_else(|| anyhow!("{}: empty", path.display()))?;
    let d: Description = serde_json::from_str(first)
        .or_else(|_| serde_json::from_str(&text))
        .map_err(|e| anyhow!("{}: not a `pmc describe --json` description: {e}", path.display()))?;
    // Repetitions are numbered from 1 over the whole program, as a reader counts them.
    let reps: Vec<&pmc_describe::Repetition> = d.program.iter().flat_map(|b| b.repetitions.iter()).collect();
    let mut t = Vec::with_capacity(reps.len());
    for (i, r) in reps.iter().enumerate() {
        if r.end_frame <= r.start_frame {
            return Err(anyhow!(
                "{}: repetition {} ends (frame {}) at or before its start (frame {})",
                path.display(),
                i + 1,
                r.end_frame,
                r.start_frame
            ));
        }
        if let Some(p) = i.checked_sub(1).map(|j| reps[j]) {
            if r.start_frame < p.end_frame {
                return Err(anyhow!(
                    "{}: repetition {} starts (frame {}) before repetition {} ends (frame {}): repetitions must be in order and not overlap",
                    path.display(),
                    i + 1,
                    r.start_frame,
                    i,
                    p.end_frame
                ));
            }
        }
        t.push(r.end_frame - r.start_frame);
    }
    if t.is_empty() {
        return Err(anyhow!("{}: the description has no repetitions", path.display()));
    }
    Ok(t)
}

/// Mean frames of one repetition of `concept` at `fps` (the longest of its groups; each
/// primitive lasts at least a frame, as in synthesis).
pub fn mean_repetition_frames(lib: &pmc_concepts::ConceptLibrary, concept: &str, fps: f64) -> Result<f64> {
    let c = lib.get(concept)?;
    let scale = fps / lib.fps;
    let frames = |prims: &[pmc_concepts::library::Gaussian]| -> f64 {
        prims.iter().map(|g| (g.mean.last().copied().unwrap_or(0.0) * scale).max(1.0)).sum()
    };
    Ok(c.modes.iter().map(|m| frames(&m.primitives)).fold(frames(&c.primitives), f64::max))
}

/// About how many frames `program` makes: the held first and last poses, and every repetition
/// at its `timing` length or its concept's mean.
pub fn estimated_frames(lib: &pmc_concepts::ConceptLibrary, program: &Program, fps: f64, hold: usize, timing: Option<&[usize]>) -> Result<f64> {
    let mut frames = 2.0 * hold as f64;
    let mut k = 0usize;
    for b in &program.blocks {
        match timing {
            Some(t) if !t.is_empty() => {
                // Repetition k takes t[k % len]; a whole cycle at a time for huge counts.
                let (cycles, rest) = (b.count / t.len(), b.count % t.len());
                frames += cycles as f64 * t.iter().sum::<usize>() as f64;
                frames += (0..rest).map(|i| t[(k + i) % t.len()] as f64).sum::<f64>();
            }
            _ => frames += b.count as f64 * mean_repetition_frames(lib, &b.concept, fps)?,
        }
        k += b.count;
    }
    Ok(frames)
}

/// The program argument: text, JSON, or a file holding either.
pub fn read_program(arg: &str, known: &[String]) -> Result<Program> {
    let p = Path::new(arg);
    let text = if p.is_file() { std::fs::read_to_string(p).with_context(|| format!("reading {arg}"))? } else { arg.to_string() };
    Ok(Program::parse(&text, known)?)
}

/// Renders a sequence with one timeline segment per repetition (coloured by label).
pub fn render_gif(
    seq: &Sequence,
    lib: &pmc_concepts::ConceptLibrary,
    reps: &[OutRepetition],
    label: impl Fn(&OutRepetition) -> String,
    path: &Path,
) -> Result<()> {
    let spans: Vec<(usize, usize)> = reps.iter().map(|r| (r.start_frame, r.end_frame)).collect();
    let labels: Vec<String> = reps.iter().map(label).collect();
    // Per-frame-normalised concepts are drawn with each frame's aspect ratio re-estimated.
    let shown = pmc_concepts::display::for_drawing(seq, lib, reps);
    let scene = Scene::new(&shown).with_segments(segments_by_label(&spans, &labels));
    let opts = RenderOptions { width: 360, height: 360, ..RenderOptions::default() };
    let bar = super::progress::bar("gif", seq.num_frames() as u64, "frames");
    let res = write_gif_with_progress(&scene, &opts, path, &mut |done, _| bar.set_position(done as u64));
    bar.finish_and_clear();
    res.map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// The plan of a command that writes a sequence (`-o`) and optionally a GIF (`--gif`).
pub fn sequence_and_gif_outputs<'a>(
    inputs: impl IntoIterator<Item = &'a Path>,
    output: &Path,
    gif: Option<&Path>,
) -> Result<pmc_io::Outputs> {
    let mut plan = pmc_io::OutputPlan::new().inputs(inputs).file(output, pmc_io::OutputKind::EXTENSIONS);
    if let Some(g) = gif {
        plan = plan.file(g, &["gif"]);
    }
    Ok(plan.prepare()?)
}

pub fn run(a: Args) -> Result<()> {
    let program_file = Path::new(&a.program);
    let model_lib = a.model.as_ref().map(|d| d.join("concepts.json"));
    if let (Some(dir), Some(p)) = (&a.model, &model_lib) {
        if !p.is_file() {
            return Err(anyhow!("{}: no concepts.json in this model directory (give the library with --concepts)", dir.display()));
        }
    }
    let inputs = [a.concepts.as_deref(), model_lib.as_deref(), a.timing_from.as_deref(), program_file.is_file().then_some(program_file)];
    let outputs = sequence_and_gif_outputs(inputs.into_iter().flatten(), &a.output, a.gif.as_deref())?;
    let lib = library_for(&a.concepts, &a.model)?;
    let program = read_program(&a.program, &lib.names())?;
    let timing = a.timing_from.as_deref().map(read_timing).transpose()?;
    // Refused before any sampling: an estimate from the mean durations, then (below) the exact
    // count of the sampled program before its frames are made.
    a.limit.check("the program makes", estimated_frames(&lib, &program, a.fps, a.hold, timing.as_deref())?, true)?;
    let opts = SynthOptions { cov_f: a.cov_f, seed: a.seed, fps: a.fps, timing, hold: a.hold, start: a.start, ..SynthOptions::default() };
    let s = synthesize(&lib, &program, &opts)?;
    a.limit.check("the program makes", s.program.num_frames as f64, false)?;
    let mut seq = s.sequence()?;
    seq.source.name = program.to_string();
    let kind = pmc_io::OutputKind::of(&a.output)?;
    pmc_io::write_output_as(&seq, kind, outputs.temp(&a.output)).map_err(|e| anyhow!(outputs.message(e)))?;
    if let Some(g) = &a.gif {
        render_gif(&seq, &lib, &s.repetitions, |r| r.concept.clone(), outputs.temp(g)).map_err(|e| anyhow!(outputs.message(e)))?;
    }
    outputs.commit()?;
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
        println!("wrote {}", g.display());
    }
    Ok(())
}
