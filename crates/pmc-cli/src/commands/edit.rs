//! `pmc edit`: edit real motion through its program. The input is described (or its annotated
//! labels are used), the edit applied, unedited repetitions keep their real primitives, only what
//! changed is synthesised.

use super::common;
use super::concepts::{library_for, load_model};
use super::synthesize::read_program;
use anyhow::{anyhow, Context as _, Result};
use pmc_concepts::describe::description_from_labels;
use pmc_concepts::edit::{Editor, Item, Timeline};
use pmc_concepts::{max_frame_step, SynthOptions};
use pmc_io::Format;
use pmc_motion::{CoordSpace, Sequence};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc edit clip.json --ops 'count 1 8' -o longer.npy\n  pmc edit ../shared/data/repcount_dev --sequence stu8_42.mp4 --use-labels --ops 'count 1 3; insert 2 squat x2' -o e.json --gif before_after.gif\n  pmc edit clip.json --program 'squat x2; jump_jack x5' -o e.npy\n\nOperations (blocks numbered from 1, applied in order): count K N; delete K; insert K CONCEPT xN (before block K; K = blocks + 1 appends); replace K CONCEPT; speed K F.")]
pub struct Args {
    pub input: PathBuf,
    /// Input format (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Which sequence of a dataset (its name); default: the only one.
    #[arg(long)]
    pub sequence: Option<String>,
    /// The new program (text, JSON or a file).
    #[arg(long, conflicts_with = "ops", required_unless_present = "ops")]
    pub program: Option<String>,
    /// Edit operations: `count 1 8; delete 2; insert 1 squat x2; replace 1 squat; speed 1 1.5`.
    #[arg(long)]
    pub ops: Option<String>,
    /// Use the input's annotated repetitions instead of describing it.
    #[arg(long)]
    pub use_labels: bool,
    /// Concept library; default: DIR/concepts.json of --model DIR where it has one (as
    /// `pmc concepts add` writes), else the bundled models/default/concepts.json.
    #[arg(long)]
    pub concepts: Option<PathBuf>,
    /// Description model directory; default: the bundled model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Seed of the sampled repetitions (same seed, same output).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Covariance factor of sampled repetitions (0 = the concept means, 1 = the learnt spread).
    #[arg(long = "cov-f", default_value_t = 0.01)]
    pub cov_f: f64,
    /// Start pose of each inserted block of sampled repetitions: `real` (the stored start pose,
    /// over every group of the concept, nearest to the pose the edit is at; the block then moves
    /// like that pose's group), `gaussian` (drawn around the first group's mean start pose) or
    /// `auto` (the default: `real` where the library stores start poses, `gaussian` where it does
    /// not, as with the bundled library).
    #[arg(long, default_value_t = pmc_concepts::synth::DEFAULT_START)]
    pub start: pmc_concepts::StartPose,
    #[command(flatten)]
    pub describe: super::describe::DescribeFlags,
    /// Output keypoints (.json, .csv or .npy).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Render before (left) and after (right) side by side.
    #[arg(long)]
    pub gif: Option<PathBuf>,
    #[command(flatten)]
    pub limit: common::FrameLimit,
}

/// About how many frames the edited timeline makes: kept motion at its speed, every repetition
/// to be synthesised at its concept's mean duration.
fn estimated_frames(tl: &Timeline, lib: &pmc_concepts::ConceptLibrary, fps: f64) -> Result<f64> {
    let mut frames = 0.0;
    for it in &tl.items {
        frames += match it {
            Item::Filler { prims, speed } | Item::Rep { prims: Some(prims), speed, .. } => {
                prims.iter().map(|p| p.duration()).sum::<usize>() as f64 / speed
            }
            Item::Rep { concept, prims: None, speed, .. } => super::synthesize::mean_repetition_frames(lib, concept, fps)? / speed,
        };
    }
    Ok(frames)
}

/// The sequence padded to `t` frames (holding its last frame) and shifted right by `dx`.
fn pad(s: &Sequence, t: usize, dx: f64) -> Result<Sequence> {
    let j = s.num_joints();
    let mut xy = Vec::with_capacity(t * j);
    for f in 0..t {
        let k = f.min(s.num_frames() - 1);
        xy.extend(s.frame(k).iter().map(|p| [p[0] + dx, p[1]]));
    }
    Ok(Sequence::from_positions(s.layout(), xy, CoordSpace::Canonical)?.with_fps(s.fps))
}

pub fn run(a: Args) -> Result<()> {
    let program_file = a.program.as_deref().map(Path::new).filter(|p| p.is_file());
    let inputs = [Some(a.input.as_path()), a.concepts.as_deref(), a.model.as_deref(), program_file];
    let outputs = super::synthesize::sequence_and_gif_outputs(inputs.into_iter().flatten(), &a.output, a.gif.as_deref())?;
    let named = |e: &dyn std::fmt::Display| anyhow!(outputs.message(e));
    let lib = library_for(&a.concepts, &a.model)?;
    let names = lib.names();
    let ds = common::read(&a.input, a.format)?;
    let item = match &a.sequence {
        Some(n) => ds.items.iter().find(|i| &i.sequence.source.name == n).ok_or_else(|| {
            let some: Vec<&str> = ds.items.iter().take(5).map(|i| i.sequence.source.name.as_str()).collect();
            anyhow!("no sequence named '{n}' in {} (e.g. {})", a.input.display(), some.join(", "))
        })?,
        None if ds.len() == 1 => &ds.items[0],
        None => return Err(anyhow!("{} holds {} sequences: pick one with --sequence NAME", a.input.display(), ds.len())),
    };
    let seq = &item.sequence;
    let mut ed = Editor::new_with(seq, || -> Result<_> {
        let name = &seq.source.name;
        Ok(if a.use_labels {
            let l = item.labels.as_ref().ok_or_else(|| anyhow!("{name} has no labels (drop --use-labels to describe it)"))?;
            description_from_labels(l, name, seq.num_frames())
        } else {
            let model = load_model(&a.model)?
                .ok_or_else(|| anyhow!("no description model (models/default or --model DIR); use --use-labels for labelled input"))?;
            a.describe.describer(&model).describe(seq).with_context(|| name.clone())?
        })
    })?;
    match (&a.program, &a.ops) {
        (Some(p), _) => {
            let new = read_program(p, &names)?;
            ed.apply_program(&new, &names)?;
        }
        (None, Some(o)) => {
            ed.apply_ops(o, &names)?;
        }
        (None, None) => return Err(anyhow!("give --program NEW or --ops \"...\"")),
    }
    let fps = ed.fps(&lib);
    a.limit.check("the edited program makes", estimated_frames(ed.timeline(), &lib, fps)?, true)?;
    let opts = SynthOptions { cov_f: a.cov_f, seed: a.seed, start: a.start, ..ed.options(&lib) };
    // New repetitions take the input's facing (the editor mirrors the library where it faces left).
    let out = ed.render(&lib, &opts)?;
    a.limit.check("the edited program makes", out.num_frames() as f64, false)?;
    let after = out.sequence()?;
    let kind = pmc_io::OutputKind::of(&a.output)?;
    pmc_io::write_output_as(&after, kind, outputs.temp(&a.output)).map_err(|e| named(&e))?;
    println!("old program: {}", ed.old_program());
    println!("new program: {}", ed.program());
    println!(
        "{} repetitions kept from the input, {} synthesised; {} frames (input {}); largest joint step {:.1}; wrote {}",
        out.kept(),
        out.synthesised(),
        after.num_frames(),
        seq.num_frames(),
        max_frame_step(&after),
        a.output.display()
    );
    if let Some(g) = &a.gif {
        // The input's reconstruction lives in the per-frame-normalised space: drawn with each
        // frame's aspect ratio re-estimated; the edit as `pmc synthesize --gif` draws synthesis.
        let before = pmc_concepts::display::restore_aspect(&ed.before()?);
        let after = pmc_concepts::display::for_drawing(&after, &lib, &out.synthesis.repetitions);
        let t = before.num_frames().max(after.num_frames());
        // No layout holds two people, so the edited one (shifted right) is drawn as the overlay.
        let both = (pad(&before, t, 0.0)?, pad(&after, t, 560.0)?);
        let spans: Vec<(usize, usize)> = out.synthesis.repetitions.iter().map(|r| (r.start_frame, r.end_frame)).collect();
        let labels: Vec<String> =
            out.synthesis.repetitions.iter().map(|r| if r.real { format!("{} (real)", r.concept) } else { format!("{} (new)", r.concept) }).collect();
        let scene = pmc_render::Scene::new(&both.0)
            .with_overlay(&both.1)
            .with_segments(pmc_render::segments_by_label(&spans, &labels));
        let ro = pmc_render::RenderOptions { width: 640, height: 320, ..pmc_render::RenderOptions::default() };
        let bar = super::progress::bar("gif", t as u64, "frames");
        let res = pmc_render::write_gif_with_progress(&scene, &ro, outputs.temp(g), &mut |done, _| bar.set_position(done as u64));
        bar.finish_and_clear();
        res.map_err(|e| named(&e))?;
    }
    outputs.commit()?;
    if let Some(g) = &a.gif {
        println!("wrote {} (left: input reconstruction, right: edited)", g.display());
    }
    Ok(())
}
