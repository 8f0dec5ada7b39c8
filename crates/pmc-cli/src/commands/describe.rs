//! `pmc describe`: the program of a sequence (`jump_jack x5 (0.0-6.1 s); squat x3 (6.4-11.0 s)`),
//! or JSON Lines with every repetition's frame span and score.

use super::common;
use anyhow::{Context as _, Result};
use pmc_describe::{Describer, Description, Model};
use pmc_io::Format;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc describe ../shared/data/sports2d_demo/reference_keypoints_mediapipe_box_person.json\n  pmc describe ../shared/data/repcount_dev --json > programs.jsonl\n  pmc describe clip.json --model models/mine\n  pmc describe ../shared/data/sports2d_demo/sports2d_demo.mp4 --roi 360,0,640,600 --frames 0-119 --json")]
pub struct Args {
    /// Keypoint file or dataset, video file; with --live also `-` (a JSON Lines keypoint stream
    /// on stdin) or a capture device (`/dev/video0`).
    pub input: PathBuf,
    /// Input format (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Model directory (config.json + model.safetensors); default: the bundled models/default.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// JSON Lines, one object per sequence.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub describe: DescribeFlags,
    /// With a committee model (the bundled one has 3 members): describe with its first model
    /// alone instead of keeping the medoid of the members' descriptions (faster, less accurate).
    #[arg(long)]
    pub single: bool,
    /// Video input: only look inside this pixel rectangle x,y,w,h.
    #[arg(long, value_parser = super::pose::parse_roi, help_heading = "Video input")]
    pub roi: Option<pmc_pose::Roi>,
    /// Video input: frame range a-b (inclusive), in the video's frame numbers.
    #[arg(long, value_parser = pmc_pose::parse_frame_range, help_heading = "Video input")]
    pub frames: Option<(usize, usize)>,
    /// Video input: BlazePose landmark model, lite, full or heavy.
    #[arg(long, default_value = "full", value_parser = super::pose::parse_model, help_heading = "Video input")]
    pub pose_model: pmc_pose::ModelKind,
    /// Describe as the frames come: one line per event (a repetition completed, a block started
    /// or ended, a revision of what was reported) as it happens, then the program. A file is
    /// read at full speed and gives the program the live path gives (README: Live description).
    #[arg(long, help_heading = "Live")]
    pub live: bool,
    /// With --live and a video file: play it at its own frame rate, as a camera would deliver it
    /// (frames the pose front end has no time for are dropped, and counted on stderr).
    #[arg(long, requires = "live", help_heading = "Live")]
    pub realtime: bool,
    /// Describe only shard K of N (1 <= K <= N) of a dataset's sequences: those whose name's
    /// FNV-1a 64-bit hash mod N is K - 1 (README: Large corpora).
    #[arg(long, value_name = "K/N", value_parser = common::Shard::parse)]
    pub shard: Option<common::Shard>,
}

/// Frames above which a single sequence's description shows a bar of its frames.
const LONG_SEQUENCE: usize = 3000;

/// The bundled default model, compiled into the binary (so `pmc describe` works from any
/// directory of a fresh clone, and from an installed binary).
const DEFAULT_CONFIG: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/default/config.json"));
const DEFAULT_WEIGHTS: &[u8] = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/default/model.safetensors"));

/// The model of `--model DIR`, or the bundled default.
pub fn load_model(m: &Option<PathBuf>) -> Result<Model> {
    match m {
        Some(dir) => Model::load_dir(dir).with_context(|| format!("loading model {}", dir.display())),
        None => Model::from_bytes(DEFAULT_CONFIG, DEFAULT_WEIGHTS).context("loading the bundled default model"),
    }
}

/// How a command describes sequences (`pmc describe`, `pmc edit`, `pmc eval roundtrip`).
#[derive(clap::Args, Clone)]
pub struct DescribeFlags {
    /// Prefix-beam width of the CTC decoding (1 = best path).
    #[arg(long, default_value_t = pmc_describe::DEFAULT_BEAM)]
    pub beam: usize,
    /// The network's counts only, without the count refinement from the pose signal.
    #[arg(long)]
    pub no_refine: bool,
    /// The count refinement without its phase step (the learnt phase counter raising counts).
    #[arg(long)]
    pub no_phase: bool,
    /// Blocks whose confidence (the calibrated probability, 0-1, that their movement is a concept
    /// the model knows; `confidence` in --json) is under X are named `unknown` and still counted;
    /// 0 never says unknown. Blocks a taught concept (`pmc concepts add`) matches keep its name.
    /// Default: the model's own threshold (about 5% of known blocks fall under it on RepCount).
    /// No effect on a model without an open vocabulary.
    #[arg(long, value_name = "X", value_parser = common::unit_interval)]
    pub min_confidence: Option<f64>,
}

impl DescribeFlags {
    /// The describer these flags ask for.
    pub fn describer<'m>(&self, model: &'m Model) -> Describer<'m> {
        let mut d = Describer::new(model).beam(self.beam);
        if let Some(x) = self.min_confidence {
            d = d.min_confidence(x);
        }
        if self.no_refine {
            d.refinement(None)
        } else if self.no_phase {
            d.without_phase()
        } else {
            d
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    let mut model = load_model(&a.model)?;
    if a.single {
        model = model.without_voters()?;
    }
    let is_video = a.format == Format::Auto && (pmc_pose::is_video_path(&a.input) || pmc_pose::video::is_capture_device(&a.input));
    if a.live {
        if a.shard.is_some() || (a.frames.is_some() && is_video) {
            anyhow::bail!("--shard and --frames do not apply to --live (a live source is read from its start)");
        }
        let source = if a.input.as_os_str() == "-" {
            super::live::Source::Stdin
        } else if is_video {
            let opts = pmc_pose::PoseOptions { model: a.pose_model, roi: a.roi, frames: a.frames, ..pmc_pose::PoseOptions::default() };
            super::live::Source::Video { path: &a.input, opts, realtime: a.realtime }
        } else {
            if a.realtime {
                anyhow::bail!("{}: --realtime applies to video input only (a keypoint file is read at full speed)", a.input.display());
            }
            super::live::Source::File { path: &a.input, format: a.format }
        };
        if !matches!(source, super::live::Source::Video { .. }) && (a.roi.is_some() || a.frames.is_some()) {
            anyhow::bail!("{}: --roi and --frames apply to video input only", a.input.display());
        }
        return super::live::run(source, &a.describe.describer(&model), a.json);
    }
    let ds = if is_video {
        let opts = pmc_pose::PoseOptions {
            model: a.pose_model,
            roi: a.roi,
            frames: a.frames,
            ..pmc_pose::PoseOptions::default()
        };
        common::read_video(&a.input, &opts)?
    } else {
        if a.roi.is_some() || a.frames.is_some() {
            anyhow::bail!("{}: --roi and --frames apply to video input only", a.input.display());
        }
        common::read(&a.input, a.format)?
    };
    // Named lines whenever the input holds several sequences, even if this shard keeps one.
    let several = ds.len() > 1;
    let ds = common::shard_dataset(ds, a.shard, &a.input);
    let describer = a.describe.describer(&model);
    let bar = super::progress::sequences("describe", ds.len());
    for it in &ds.items {
        bar.inc(1);
        let s = &it.sequence;
        let name = s.source.name.clone();
        if several && (0..s.num_frames()).all(|t| !s.frame_detected(t)) {
            // A dataset may hold a video in which nobody was found; the others are still described.
            eprintln!("pmc: skipped {name}: no joint is detected in any of the {} frames", s.num_frames());
            continue;
        }
        // One long sequence gets a bar of its frames (a dataset's bar counts sequences).
        let frames_bar = if ds.len() == 1 && s.num_frames() > LONG_SEQUENCE { super::progress::bar("describe", s.num_frames() as u64, "frames") } else { indicatif::ProgressBar::hidden() };
        let d = describer
            .describe_with_progress(s, &mut |done, total| {
                frames_bar.set_length(total as u64);
                frames_bar.set_position(done as u64);
            })
            .with_context(|| name.clone());
        frames_bar.finish_and_clear();
        let d = d?;
        if let Some(why) = &d.reason {
            eprintln!("pmc: {name}: described as nothing: {why}");
        }
        let line = if a.json {
            serde_json::to_string(&d)?
        } else if !several {
            d.program_text(s.fps)
        } else {
            format!("{name}: {}", d.program_text(s.fps))
        };
        bar.suspend(|| println!("{line}"));
    }
    bar.finish_and_clear();
    Ok(())
}

/// `pmc bench describe`: one 1800-frame sequence (RepCount videos concatenated, or simulated when
/// the dataset is absent) written to a sequence JSON file, then, on this one thread, the best of
/// `repeat` runs of: load the model, read the file, preprocess, extract primitives, network,
/// prefix-beam decoding, forced alignment, the default count refinement (its phase step runs the
/// phase counter on every block).
pub fn bench(dataset: Option<PathBuf>, model: Option<PathBuf>, repeat: usize) -> Result<()> {
    const FRAMES: usize = 1800;
    let (mut seq, from) = super::bench_long::bench_sequence(FRAMES, &dataset)?;
    let what = match from {
        Some(dir) => format!("{} videos concatenated", dir.display()),
        None => "simulated (dataset not found)".to_string(),
    };
    seq.source.name = "bench1800".into();
    let path = std::env::temp_dir().join(format!("pmc-bench-describe-{}.npy", std::process::id()));
    pmc_io::write_npy(&seq, &path)?;
    // One run on a loaded model: the seconds of read + preprocessing, primitives and the rest,
    // the description and the number of units.
    let run = |m: &Model| -> Result<([f64; 3], Description, usize)> {
        let describer = Describer::new(m);
        let t1 = Instant::now();
        let ds = pmc_io::read_input(&path, Format::Auto)?;
        let s = &ds.items.first().context("benchmark file holds no sequence")?.sequence;
        anyhow::ensure!(s.num_frames() == FRAMES, "benchmark file read back {} frames", s.num_frames());
        let prep = pmc_describe::features::prepare(s)?;
        let t2 = Instant::now();
        let units = m.units(&prep)?;
        let t3 = Instant::now();
        let d = describer.describe_units(&prep, &units)?;
        let t4 = Instant::now();
        Ok(([(t2 - t1).as_secs_f64(), (t3 - t2).as_secs_f64(), (t4 - t3).as_secs_f64()], d, units.len()))
    };
    let mut best = (f64::INFINITY, 0.0, [0.0; 3]);
    let mut last = None;
    for _ in 0..repeat.max(1) {
        let t0 = Instant::now();
        let m = load_model(&model)?;
        let load = t0.elapsed().as_secs_f64();
        let (times, d, k) = run(&m)?;
        let total = load + times.iter().sum::<f64>();
        if total < best.0 {
            best = (total, load, times);
        }
        last = Some((d, k, m));
    }
    let (d, k, m) = last.context("no run")?;
    println!("bench describe: {FRAMES} frames ({what}), one thread, best of {}", repeat.max(1));
    println!("  total       {:.1} ms  (target <= 50 ms)", best.0 * 1e3);
    println!("  model load  {:.1} ms", best.1 * 1e3);
    println!("  read+prep   {:.1} ms  (NPY file, common preprocessing)", best.2[0] * 1e3);
    println!("  primitives  {:.1} ms  ({k} units)", best.2[1] * 1e3);
    let members = match m.num_voters() {
        1 => String::new(),
        n => format!(", {n} committee models"),
    };
    println!("  net+decode+align+refine {:.1} ms  (phase step on every block{members})", best.2[2] * 1e3);
    println!("  program     {}", d.program_text(seq.fps));
    if m.num_voters() > 1 {
        // The same with the committee's first model alone (`pmc describe --single`).
        let single = m.without_voters()?;
        let mut best1 = f64::INFINITY;
        for _ in 0..repeat.max(1) {
            best1 = best1.min(run(&single)?.0.iter().sum::<f64>());
        }
        println!("  --single    {:.1} ms  (the committee's first model alone, without model load)", best1 * 1e3);
    }
    let _ = std::fs::remove_file(&path);
    Ok(())
}
