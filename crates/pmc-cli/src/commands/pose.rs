//! `pmc pose`: BlazePose keypoints from a video, in pure Rust (ffmpeg decodes the frames).

use anyhow::{anyhow, bail, Context, Result};
use pmc_pose::{ModelKind, PoseOptions, Roi};
use std::path::{Path, PathBuf};

pub fn parse_model(s: &str) -> Result<ModelKind, String> {
    ModelKind::from_name(s).ok_or_else(|| format!("unknown model '{s}' (known: {})", ModelKind::NAMES.join(", ")))
}

pub fn parse_roi(s: &str) -> Result<Roi, String> {
    s.parse()
}

/// Options for reading a video as keypoints; flatten into any command that accepts videos.
#[derive(clap::Args, Clone, Debug)]
#[command(next_help_heading = "Video input")]
pub struct VideoArgs {
    /// Landmark model: lite (fastest), full or heavy (heavy needs models/pose/pose_landmark_heavy.tflite).
    #[arg(long, default_value = "full", value_parser = parse_model)]
    pub model: ModelKind,
    /// Only look inside this pixel rectangle x,y,w,h (keypoints stay in full-frame pixels).
    #[arg(long, value_parser = parse_roi)]
    pub roi: Option<Roi>,
    /// Frame range a-b (inclusive), a- or a, in the video's frame numbers.
    #[arg(long, value_parser = pmc_pose::parse_frame_range)]
    pub frames: Option<(usize, usize)>,
    /// Folder with pose_detection.tflite and pose_landmark_*.tflite (default: $PMC_POSE_MODELS, else models/pose).
    #[arg(long)]
    pub model_dir: Option<PathBuf>,
    /// Do not smooth the landmarks over time.
    #[arg(long)]
    pub no_smooth: bool,
}

impl VideoArgs {
    pub fn options(&self) -> PoseOptions {
        PoseOptions {
            model: self.model,
            model_dir: self.model_dir.clone(),
            roi: self.roi,
            frames: self.frames,
            smooth: !self.no_smooth,
            ..PoseOptions::default()
        }
    }
}

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc pose ../shared/data/sports2d_demo/sports2d_demo.mp4 -o keypoints.json --roi 360,0,640,600 --frames 0-119\n  pmc pose clip.mp4 -o keypoints.csv --model lite\n  pmc pose --convert-models /tmp/converted\n\nNeeds ffmpeg and ffprobe on the PATH. The models (MediaPipe BlazePose, Apache-2.0) are in models/pose.")]
pub struct Args {
    /// The video (.mp4, .mov, .avi, .mkv, .webm, ...), or a folder of videos (-o is then a
    /// folder that receives NAME.json for each video NAME.mp4).
    #[arg(required_unless_present = "convert_models")]
    pub video: Option<PathBuf>,
    /// Output keypoints: .json (pmc sequence JSON), .csv (frame,joint,x,y,confidence in pixels) or .npy.
    #[arg(short, long, required_unless_present = "convert_models")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub video_args: VideoArgs,
    /// With a folder of videos: track only shard K of N (1 <= K <= N), the videos whose
    /// sequence name (file name without extension) has an FNV-1a 64-bit hash mod N of K - 1
    /// (README: Large corpora).
    #[arg(long, value_name = "K/N", value_parser = super::common::Shard::parse)]
    pub shard: Option<super::common::Shard>,
    /// Instead of tracking: write the models rewritten for tract (fp16/sparse constants folded,
    /// DEPTH_TO_SPACE as reshape-transpose-reshape) into this folder.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["video", "output"])]
    pub convert_models: Option<PathBuf>,
}

fn convert_models(src: &Path, dst: &Path) -> Result<()> {
    std::fs::create_dir_all(dst).with_context(|| format!("{}: cannot create directory", dst.display()))?;
    let mut names = vec![pmc_pose::model::DETECTOR_FILE.to_string()];
    names.extend(ModelKind::NAMES.iter().filter_map(|n| ModelKind::from_name(n)).map(|k| k.landmark_file()));
    let mut done = 0;
    for name in names {
        let p = src.join(&name);
        if !p.exists() {
            println!("  {name:<28} skipped (not in {})", src.display());
            continue;
        }
        let bytes = std::fs::read(&p).with_context(|| format!("{}: cannot read", p.display()))?;
        let (out, r) = pmc_pose::convert::convert_tflite(&bytes).map_err(|e| anyhow!("{}: {e}", p.display()))?;
        let q = dst.join(&name);
        pmc_io::atomic_write(&q, &out)?;
        println!(
            "  {name:<28} {} -> {} bytes; {} DEQUANTIZE and {} DENSIFY folded, {} DEPTH_TO_SPACE rewritten, {} -> {} operators",
            bytes.len(),
            out.len(),
            r.dequantize_folded,
            r.densify_folded,
            r.depth_to_space_rewritten,
            r.operators_in,
            r.operators_out
        );
        done += 1;
    }
    if done == 0 {
        bail!("{}: no models found", src.display());
    }
    println!("wrote {done} converted models to {}", dst.display());
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let opts = a.video_args.options();
    if let Some(dst) = &a.convert_models {
        let src = opts.model_dir.clone().unwrap_or_else(pmc_pose::model::default_model_dir);
        return convert_models(&src, dst);
    }
    let (video, output) = match (&a.video, &a.output) {
        (Some(v), Some(o)) => (v, o),
        _ => bail!("give a video and -o OUTPUT"),
    };
    if video.is_dir() {
        return run_folder(video, output, &opts, a.shard);
    }
    if a.shard.is_some() {
        bail!("{}: --shard splits a folder of videos, and this is one video", video.display());
    }
    let outputs = pmc_io::OutputPlan::new()
        .input(video)
        .inputs(opts.model_dir.as_deref())
        .file(output, pmc_io::OutputKind::EXTENSIONS)
        .prepare()?;
    let kind = pmc_io::OutputKind::of(output)?;
    let bar = super::progress::bar("pose", 0, "frames");
    let mut progress = |done: usize, total: Option<usize>| {
        if let Some(t) = total {
            bar.set_length(t as u64);
        }
        bar.set_position(done as u64);
    };
    let res = pmc_pose::track_video(video, &opts, &mut progress);
    bar.finish_and_clear();
    let (seq, stats) = res?;
    pmc_io::write_output_as(&seq, kind, outputs.temp(output)).map_err(|e| anyhow!(outputs.message(e)))?;
    outputs.commit()?;
    let first = seq.source.first_frame;
    println!(
        "{}: {} frames ({}-{}), person found in {} ({:.1}%), detector ran {} times",
        video.display(),
        stats.frames,
        first,
        first + stats.frames - 1,
        stats.detected,
        100.0 * stats.detected as f64 / stats.frames.max(1) as f64,
        stats.detector_runs
    );
    println!(
        "  model {}, {:.1} s, {:.1} fps (decoding and model loading included); video {} fps",
        opts.model.name(),
        stats.seconds,
        stats.frames as f64 / stats.seconds.max(1e-9),
        seq.fps.map(|f| format!("{f:.3}")).unwrap_or_else(|| "unknown".into())
    );
    println!("  wrote {}", output.display());
    Ok(())
}

/// `pmc pose FOLDER -o OUT_FOLDER [--shard K/N]`: every video of the folder (of the shard), in
/// name order, tracked into `OUT_FOLDER/NAME.json` (pmc sequence JSON named NAME), one JSON line
/// per video on stdout (`{"name", "video", "output", "frames", "detected"}`).
fn run_folder(dir: &Path, out: &Path, opts: &PoseOptions, shard: Option<super::common::Shard>) -> Result<()> {
    let rd = std::fs::read_dir(dir).with_context(|| format!("{}: cannot read the folder", dir.display()))?;
    let mut videos: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file() && pmc_pose::is_video_path(p)).collect();
    videos.sort();
    if videos.is_empty() {
        bail!("{}: no videos in the folder (.mp4, .mov, .avi, .mkv, .webm, ...)", dir.display());
    }
    let name_of = |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    // Two videos of one name would write one output file: refused whatever the shard.
    for w in videos.windows(2) {
        if name_of(&w[0]) == name_of(&w[1]) {
            bail!("{}: {} and {} have the same name; rename one", dir.display(), w[0].display(), w[1].display());
        }
    }
    if out.exists() && !out.is_dir() {
        bail!("{}: with a folder of videos, -o names a folder (it is a file)", out.display());
    }
    let all = videos.len();
    if let Some(s) = shard {
        videos.retain(|v| s.contains(&name_of(v)));
        eprintln!("pmc: shard {}/{} of {}: {} of {all} videos", s.k, s.n, dir.display(), videos.len());
    }
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create directory", out.display()))?;
    let videos_bar = super::progress::sequences("pose", videos.len());
    for v in &videos {
        let bar = super::progress::bar(&format!("pose {}", name_of(v)), 0, "frames");
        let mut progress = |done: usize, total: Option<usize>| {
            if let Some(t) = total {
                bar.set_length(t as u64);
            }
            bar.set_position(done as u64);
        };
        let res = pmc_pose::track_video(v, opts, &mut progress);
        bar.finish_and_clear();
        let (mut seq, stats) = res?;
        seq.source.name = name_of(v);
        let o = out.join(format!("{}.json", seq.source.name));
        pmc_io::write_output(&seq, &o)?;
        let line = serde_json::json!({
            "name": seq.source.name,
            "video": v.display().to_string(),
            "output": o.display().to_string(),
            "frames": stats.frames,
            "detected": stats.detected,
        });
        videos_bar.inc(1);
        videos_bar.suspend(|| println!("{line}"));
    }
    videos_bar.finish_and_clear();
    Ok(())
}
