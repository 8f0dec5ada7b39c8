//! `pmc render`: draw a sequence as a stick figure (GIF, PNG contact sheet or single frame, MP4).

use super::common;
use anyhow::{anyhow, bail, Context, Result};
use pmc_io::Format;
use pmc_motion::{Dataset, Item};
use pmc_render::{OutputKind, RenderOptions, Scene, Segment, SheetOptions};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
#[command(after_help = "Output (from the extension of -o, or --to):\n  \
.gif  animated, looping; frame delay from --fps (default: the sequence's, else 30) and --stride\n  \
.png  a contact sheet of every --every-th frame (auto: at most --max-cells cells, default 24; with\n        \
--every at most 400 unless --max-cells says otherwise); a single frame when --frames selects one\n        \
frame (--frames 40)\n  \
.mp4  H.264 through ffmpeg (must be installed: apt-get install ffmpeg)\n\n\
--over VIDEO draws the skeleton over the video's frames, in its pixel coordinates (keypoints from\n  \
`pmc pose`, or INPUT the video itself, tracked with --model/--roi); sequence frame t lies on video\n  \
frame first_frame + t. The canvas keeps the video's aspect (default width: the video's, at most 960).\n\n\
Colours: the person's left side orange, right side blue. With --segments-from-labels each labelled\n  \
repetition gets its own palette colour (--colour-by exercise: one colour per exercise), and a\n  \
timeline bar under the figure shows the segments and the current frame. --segments FILE reads a\n  \
JSON with primitives[].start_frame/end_frame (or segments[].start/end, or a list of [start, end]).\n\n\
--primitives FILE (from `pmc primitives`) draws the executed program coloured by primitive, the input\n  \
in dark grey over it, both in canonical coordinates; with JSON Lines the sequence's name picks the\n  \
program.\n\n\
Examples:\n  \
pmc simulate --program \"squat x4, jump_jack x6\" -o demo.json && pmc render demo.json -o demo.gif --segments-from-labels\n  \
pmc render ../shared/data/repcount_dev --sequence 3 -o rc3.png --segments-from-labels --every 10\n  \
pmc edit demo.json --ops 'speed 1 1.5' -o edited.json && pmc render demo.json --over edited.json -o compare.mp4 --fps 30\n  \
pmc render demo.json -o frame.png --frames 40 --size 640x480\n  \
pmc render demo.json -o primitives.gif --segments primitives.json --stride 2 --fit canonical\n  \
pmc primitives demo.json -o prog.json && pmc render demo.json --primitives prog.json -o recon.gif\n  \
pmc render ../shared/data/repcount_dev --sequence stu8_42.mp4 --primitives p.jsonl -o rc.png --frames 0-120")]
pub struct Args {
    /// A keypoint file, a folder of per-frame files, or a dataset directory.
    pub input: PathBuf,
    /// Output file: .gif, .png or .mp4.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Input format (auto detects it from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Output kind when the extension does not say: gif, png or mp4.
    #[arg(long)]
    pub to: Option<String>,
    /// Which sequence of a dataset: an index (0-based) or a name (default 0).
    #[arg(long)]
    pub sequence: Option<String>,
    /// A second input drawn over the first (e.g. a reconstruction), same frame numbering; or a
    /// video (.mp4, ...): the skeleton is drawn over its frames.
    #[arg(long)]
    pub over: Option<PathBuf>,
    /// Video INPUT: landmark model (lite, full, heavy).
    #[arg(long, default_value = "full", value_parser = parse_model)]
    pub model: pmc_pose::ModelKind,
    /// Video INPUT: only look inside this pixel rectangle x,y,w,h.
    #[arg(long, value_parser = parse_roi)]
    pub roi: Option<pmc_pose::Roi>,
    /// Colour each labelled repetition (Labels.cycles) and show the timeline.
    #[arg(long)]
    pub segments_from_labels: bool,
    /// Colour segments from a JSON file (primitives[].start_frame/end_frame).
    #[arg(long, conflicts_with = "segments_from_labels")]
    pub segments: Option<PathBuf>,
    /// A concrete program (the output of `pmc primitives`: a JSON object, or JSON Lines where the
    /// program is picked by the sequence's name): draws its reconstruction coloured by primitive,
    /// with the input in grey over it, both in canonical coordinates, and the primitives as the
    /// timeline's segments (unless --segments or --segments-from-labels say otherwise).
    #[arg(long, conflicts_with = "over")]
    pub primitives: Option<PathBuf>,
    /// With --segments-from-labels: one colour per repetition or per exercise.
    #[arg(long, default_value = "repetition", value_parser = ["repetition", "exercise"])]
    pub colour_by: String,
    /// Playback frames per second (default: the sequence's fps, else 30).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Draw every N-th frame (GIF, MP4).
    #[arg(long, default_value_t = 1)]
    pub stride: usize,
    /// Frame range a-b (inclusive, as in pose and describe: 0-299 is 300 frames), a- (to the
    /// end) or a (one frame).
    #[arg(long, value_parser = pmc_pose::parse_frame_range)]
    pub frames: Option<(usize, usize)>,
    /// Canvas size WxH (GIF, MP4, single PNG frame; default 480x480, over a video its aspect).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// auto: fit the figure over the drawn frames; canonical: the 512 x 512 canonical frame.
    #[arg(long, default_value = "auto", value_parser = ["auto", "canonical"])]
    pub fit: String,
    /// Contact sheet: every K-th frame (default: chosen so at most --max-cells are drawn).
    #[arg(long)]
    pub every: Option<usize>,
    /// Contact sheet columns (default: about square).
    #[arg(long)]
    pub cols: Option<usize>,
    /// Contact sheet cell size WxH.
    #[arg(long, default_value = "200x220", value_parser = parse_size)]
    pub cell: (u32, u32),
    /// Contact sheet: most cells (default 24; with --every, 400).
    #[arg(long)]
    pub max_cells: Option<usize>,
    /// No timeline bar.
    #[arg(long)]
    pub no_timeline: bool,
    /// No frame numbers.
    #[arg(long)]
    pub no_frame_numbers: bool,
    /// The ffmpeg program for .mp4.
    #[arg(long, default_value = "ffmpeg")]
    pub ffmpeg: PathBuf,
}

/// Most contact-sheet cells without --max-cells: the automatic choice of --every aims at
/// `AUTO_MAX_CELLS`; an explicit --every may draw up to `EVERY_MAX_CELLS`.
const AUTO_MAX_CELLS: usize = 24;
const EVERY_MAX_CELLS: usize = 400;

/// Ignores SIGPIPE while it lives and then restores the previous action.
///
/// `main` restores the default action of SIGPIPE (terminate), so a write into the stdin of an
/// ffmpeg that already exited (no encoder, unwritable output) would kill pmc silently (exit 141)
/// before `write` could return EPIPE. Polling `try_wait` before each write is racy (ffmpeg may exit
/// between the check and the write), and a writer thread does not help (the default action ends
/// the whole process). With SIGPIPE ignored for the duration of the encoding the write returns
/// EPIPE, `pmc_render::write_mp4` reports it with ffmpeg's stderr and removes its temporary file.
/// The disposition is process-wide, which is fine here: the command does nothing else meanwhile,
/// and children are unaffected (std resets SIGPIPE to the default in every spawned child).
#[cfg(unix)]
struct SigpipeIgnored(Option<libc::sighandler_t>);

#[cfg(unix)]
impl SigpipeIgnored {
    fn new() -> SigpipeIgnored {
        // SAFETY: `signal` only changes this process's disposition of SIGPIPE; no Rust memory.
        let old = unsafe { libc::signal(libc::SIGPIPE, libc::SIG_IGN) };
        SigpipeIgnored(if old == libc::SIG_ERR { None } else { Some(old) })
    }
}

#[cfg(unix)]
impl Drop for SigpipeIgnored {
    fn drop(&mut self) {
        if let Some(old) = self.0 {
            // SAFETY: as in `new`, restoring the action that was in place before.
            unsafe {
                libc::signal(libc::SIGPIPE, old);
            }
        }
    }
}

/// Writes the MP4 with SIGPIPE ignored (see [`SigpipeIgnored`]).
fn write_mp4(
    scene: &Scene,
    opts: &RenderOptions,
    output: &Path,
    ffmpeg: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> pmc_render::Result<pmc_render::AnimationInfo> {
    #[cfg(unix)]
    let _ignored = SigpipeIgnored::new();
    pmc_render::write_mp4_with_progress(scene, opts, output, ffmpeg, progress)
}

/// The colour of the input drawn over a reconstruction (`--primitives`).
const INPUT_OVER_RECONSTRUCTION: [u8; 3] = [45, 45, 45];

fn parse_model(s: &str) -> Result<pmc_pose::ModelKind, String> {
    pmc_pose::ModelKind::from_name(s).ok_or_else(|| format!("unknown model '{s}' (known: {})", pmc_pose::ModelKind::NAMES.join(", ")))
}

fn parse_roi(s: &str) -> Result<pmc_pose::Roi, String> {
    s.parse()
}

/// Video frames under the skeleton: sequence frame t is video frame `first + t`, read forward.
struct VideoBackdrop {
    path: PathBuf,
    size: (u32, u32),
    first: usize,
    reader: std::cell::RefCell<pmc_pose::FrameReader>,
}

impl VideoBackdrop {
    fn open(path: &Path, first: usize) -> Result<VideoBackdrop> {
        let info = pmc_pose::video::probe(path)?;
        let reader = pmc_pose::FrameReader::open(path, &info, None)?;
        Ok(VideoBackdrop { path: path.to_path_buf(), size: (info.width as u32, info.height as u32), first, reader: reader.into() })
    }
}

impl pmc_render::Backdrop for VideoBackdrop {
    fn size(&self) -> (u32, u32) {
        self.size
    }
    fn frame(&self, t: usize) -> pmc_render::Result<Option<pmc_render::Background>> {
        let want = self.first + t;
        let mut r = self.reader.borrow_mut();
        loop {
            match r.next_frame() {
                Ok(Some((i, img))) if i == want => {
                    return Ok(Some(pmc_render::Background { width: img.width as u32, height: img.height as u32, rgb: img.data }));
                }
                Ok(Some((i, _))) if i < want => continue,
                // Past the wanted frame (asked out of order) or the video ended: no image.
                Ok(_) => return Ok(None),
                Err(e) => return Err(pmc_render::RenderError::Io { path: self.path.clone(), msg: e.to_string() }),
            }
        }
    }
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.to_ascii_lowercase().split_once('x').map(|(a, b)| (a.to_string(), b.to_string())).ok_or_else(|| format!("'{s}': expected WxH, e.g. 480x480"))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("'{s}': bad width"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("'{s}': bad height"))?;
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        return Err(format!("'{s}': each side must be 16-8192 pixels"));
    }
    Ok((w, h))
}

/// Picks a sequence by index or name.
fn pick<'a>(ds: &'a Dataset, sel: Option<&str>, path: &Path) -> Result<(usize, &'a Item)> {
    match sel {
        None => Ok((0, &ds.items[0])),
        Some(s) => {
            if let Some(k) = ds.items.iter().position(|i| i.sequence.source.name == s) {
                return Ok((k, &ds.items[k]));
            }
            if let Ok(k) = s.parse::<usize>() {
                return ds.items.get(k).map(|i| (k, i)).ok_or_else(|| {
                    anyhow!("{}: sequence {k} does not exist (it has {} sequences, 0-{})", path.display(), ds.len(), ds.len() - 1)
                });
            }
            bail!("{}: no sequence named '{s}'", path.display())
        }
    }
}

/// Reads the concrete program of `seq` from FILE (`pmc primitives` output): a JSON object, or JSON
/// Lines with one program per sequence, picked by name (a file with one program gives that one).
/// The program must have the sequence's frame count and layout.
pub fn read_program(path: &Path, seq: &pmc_motion::Sequence) -> Result<pmc_primitives::ConcreteProgram> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let whole = text.trim();
    let mut programs = Vec::new();
    // A pretty-printed single object spans many lines; JSON Lines has one object per line.
    match pmc_primitives::ConcreteProgram::from_json(whole) {
        Ok(p) => programs.push(p),
        Err(first) => {
            for (n, line) in whole.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
                let p = pmc_primitives::ConcreteProgram::from_json(line.trim()).map_err(|e| {
                    if n == 0 { anyhow!("{}: not a concrete program ({first})", path.display()) } else { anyhow!("{}: line {}: {e}", path.display(), n + 1) }
                })?;
                programs.push(p);
            }
        }
    }
    let name = &seq.source.name;
    let pos = programs.iter().position(|p| !name.is_empty() && &p.name == name);
    let program = match (pos, programs.len()) {
        (Some(k), _) => programs.swap_remove(k),
        (None, 1) => programs.pop().expect("one program"),
        (None, n) => bail!("{}: none of its {n} programs is named '{name}' (the sequence drawn)", path.display()),
    };
    if program.num_frames != seq.num_frames() || program.layout != seq.layout() {
        bail!(
            "{}: program '{}' has {} frames of {} but sequence '{name}' has {} frames of {}",
            path.display(),
            program.name,
            program.num_frames,
            program.layout.name(),
            seq.num_frames(),
            seq.layout().name()
        );
    }
    program.validate().with_context(|| format!("{}: program '{}'", path.display(), program.name))?;
    Ok(program)
}

/// What `--primitives` draws: the executed program (canonical), the input mapped into the
/// canonical frame (missing points stay missing), and the primitives' spans.
pub struct Reconstruction {
    pub executed: pmc_motion::Sequence,
    pub input: pmc_motion::Sequence,
    pub spans: Vec<(usize, usize)>,
}

impl Reconstruction {
    /// Reads `seq`'s program from `path` ([`read_program`]) and executes it.
    pub fn read(path: &Path, seq: &pmc_motion::Sequence) -> Result<Reconstruction> {
        let program = read_program(path, seq)?;
        let executed = program.execute().with_context(|| format!("{}: program '{}'", path.display(), program.name))?;
        let (input, _) = pmc_motion::to_canonical(seq).with_context(|| format!("sequence '{}'", seq.source.name))?;
        let spans = program.primitives.iter().map(|p| (p.start_frame, p.end_frame)).collect();
        Ok(Reconstruction { executed, input, spans })
    }

    /// The input is drawn in thin dark grey lines over the coloured reconstruction.
    pub fn style(style: &mut pmc_render::Style) {
        style.overlay = INPUT_OVER_RECONSTRUCTION;
        style.overlay_alpha = 0.85;
    }
}

/// Reads segment spans from JSON: `primitives[].start_frame/end_frame`, `segments[].start/end`,
/// or a list of `[start, end]` pairs or objects.
pub fn read_segments(path: &Path) -> Result<Vec<(usize, usize)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let list = v
        .get("primitives")
        .or_else(|| v.get("segments"))
        .or(if v.is_array() { Some(&v) } else { None })
        .and_then(|l| l.as_array())
        .ok_or_else(|| anyhow!("{}: expected a `primitives` or `segments` list", path.display()))?;
    let mut out = Vec::with_capacity(list.len());
    for (k, e) in list.iter().enumerate() {
        let num = |keys: &[&str], idx: usize| -> Option<usize> {
            if let Some(a) = e.as_array() {
                return a.get(idx).and_then(|x| x.as_u64()).map(|x| x as usize);
            }
            keys.iter().find_map(|key| e.get(*key)).and_then(|x| x.as_u64()).map(|x| x as usize)
        };
        let (Some(a), Some(b)) = (num(&["start_frame", "start"], 0), num(&["end_frame", "end"], 1)) else {
            bail!("{}: entry {k} has no start_frame/end_frame (non-negative integers)", path.display());
        };
        if b < a {
            bail!("{}: entry {k} ends ({b}) before it starts ({a})", path.display());
        }
        out.push((a, b));
    }
    Ok(out)
}

pub fn run(a: Args) -> Result<()> {
    let kind = match &a.to {
        Some(t) => OutputKind::from_name(t).ok_or_else(|| anyhow!("--to {t}: expected gif, png or mp4"))?,
        None => OutputKind::from_path(&a.output)
            .ok_or_else(|| anyhow!("{}: unknown output extension (known: .gif, .png, .mp4; or name the kind with --to)", a.output.display()))?,
    };
    // Checked before anything is read; written to a temporary beside it and renamed at the end.
    let inputs = [Some(a.input.as_path()), a.primitives.as_deref(), a.segments.as_deref(), a.over.as_deref()];
    let outputs = pmc_io::OutputPlan::new().inputs(inputs.into_iter().flatten()).file(&a.output, &[]).prepare()?;
    let tmp = outputs.temp(&a.output).to_path_buf();
    let named = |e: pmc_render::RenderError| anyhow!(outputs.message(e));
    let over_video = a.over.as_deref().filter(|p| pmc_pose::is_video_path(p));
    // --frames is inclusive; pmc-render draws the half-open [start, end).
    let mut frames = a.frames.map(|(s, e)| (s, e.saturating_add(1)));
    let ds = if a.format == Format::Auto && pmc_pose::is_video_path(&a.input) {
        // Track only the frames to draw; the sequence then starts at the range's first frame.
        let opts = pmc_pose::PoseOptions {
            model: a.model,
            roi: a.roi,
            frames: frames.take().and(a.frames),
            ..Default::default()
        };
        common::read_video(&a.input, &opts)?
    } else {
        common::read(&a.input, a.format)?
    };
    let (k, item) = pick(&ds, a.sequence.as_deref(), &a.input)?;
    if item.sequence.is_empty() {
        bail!("{}: sequence {k} has no frames", a.input.display());
    }
    if let (Some((s, e)), Some(_)) = (a.frames, frames) {
        let n = item.sequence.num_frames();
        if s >= n {
            let end = if e == usize::MAX { String::new() } else { e.to_string() };
            bail!("--frames {s}-{end}: {} sequence {k} has {n} frames (0-{})", a.input.display(), n - 1);
        }
    }
    // --primitives: the executed program (canonical) is the figure, the input mapped into the
    // canonical frame is drawn over it.
    let recon = match &a.primitives {
        Some(p) => Some(Reconstruction::read(p, &item.sequence)?),
        None => None,
    };
    let seq = recon.as_ref().map_or(&item.sequence, |r| &r.executed);
    let backdrop = match over_video {
        Some(v) => {
            if seq.space != pmc_motion::CoordSpace::Pixels {
                bail!("{}: keypoints are in {:?} coordinates; --over VIDEO needs image pixels (from `pmc pose`)", a.input.display(), seq.space);
            }
            let b = VideoBackdrop::open(v, seq.source.first_frame)?;
            if let Some([w, h]) = seq.source.image_size {
                if (w as u32, h as u32) != b.size {
                    bail!("{}: keypoints are for {w}x{h} images but {} is {}x{}", a.input.display(), v.display(), b.size.0, b.size.1);
                }
            }
            Some(b)
        }
        None => None,
    };
    let over_ds = match &a.over {
        Some(p) if backdrop.is_none() => Some((common::read(p, Format::Auto)?, p)),
        _ => None,
    };
    let over = match &over_ds {
        Some((ods, p)) => {
            let by_name = ods.items.iter().find(|i| i.sequence.source.name == seq.source.name && !seq.source.name.is_empty());
            let it = by_name.or_else(|| ods.items.get(if ods.len() > 1 { k } else { 0 }));
            Some(&it.ok_or_else(|| anyhow!("{}: has no sequence {k} to overlay", p.display()))?.sequence)
        }
        None => recon.as_ref().map(|r| &r.input),
    };
    let segments: Vec<Segment> = if a.segments_from_labels {
        let l = item.labels.as_ref().ok_or_else(|| anyhow!("{}: sequence {k} has no labels (--segments-from-labels)", a.input.display()))?;
        if a.colour_by == "exercise" {
            pmc_render::segments_by_label(&l.cycles, &l.cycle_types)
        } else {
            pmc_render::segments_from_labels(l)
        }
    } else if let Some(p) = &a.segments {
        pmc_render::segments_from_spans(&read_segments(p)?)
    } else if let Some(r) = &recon {
        pmc_render::segments_from_spans(&r.spans)
    } else {
        Vec::new()
    };
    let mut scene = Scene::new(seq).with_segments(segments);
    if let Some(o) = over {
        scene = scene.with_overlay(o);
    }
    if let Some(b) = &backdrop {
        scene = scene.with_backdrop(b);
    }
    let size = match (a.size, &backdrop) {
        (Some(s), _) => s,
        (None, Some(b)) => {
            let w = b.size.0.clamp(16, 960);
            let h = ((w as f64 * b.size.1 as f64 / b.size.0 as f64).round() as u32).clamp(16, 8192);
            (w, h)
        }
        (None, None) => (480, 480),
    };
    let opts = RenderOptions {
        width: size.0,
        height: size.1,
        fit: if a.fit == "canonical" { pmc_render::Fit::Canonical } else { pmc_render::Fit::Auto },
        stride: a.stride,
        frames,
        fps: a.fps,
        timeline: !a.no_timeline && !scene.segments.is_empty(),
        frame_numbers: !a.no_frame_numbers,
        ..RenderOptions::default()
    };
    let mut opts = opts;
    if recon.is_some() {
        Reconstruction::style(&mut opts.style);
    }
    let name = if seq.source.name.is_empty() { format!("#{k}") } else { seq.source.name.clone() };
    let what = format!(
        "sequence {name} ({} frames{}{})",
        seq.num_frames(),
        if scene.segments.is_empty() { String::new() } else { format!(", {} segments", scene.segments.len()) },
        if recon.is_some() {
            ", reconstruction coloured by primitive, input in grey"
        } else if over.is_some() {
            ", with overlay"
        } else if backdrop.is_some() {
            ", over the video"
        } else {
            ""
        }
    );
    match kind {
        OutputKind::Gif | OutputKind::Mp4 => {
            let bar = super::progress::bar("render", 0, "frames");
            let mut progress = |done: usize, total: usize| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            };
            let info = if kind == OutputKind::Gif {
                pmc_render::write_gif_with_progress(&scene, &opts, &tmp, &mut progress).map_err(named)?
            } else {
                write_mp4(&scene, &opts, &tmp, &a.ffmpeg, &mut progress).map_err(named)?
            };
            bar.finish_and_clear();
            outputs.commit()?;
            let bytes = std::fs::metadata(&a.output).map(|m| m.len()).unwrap_or(0);
            println!(
                "wrote {}: {} frames, {}x{}, {:.2} fps, {:.1} KiB; {what}",
                a.output.display(),
                info.frames,
                info.width,
                info.height,
                info.fps,
                bytes as f64 / 1024.0
            );
        }
        OutputKind::Png => {
            let single = matches!(a.frames, Some((s, e)) if e == s);
            if single {
                // (A video INPUT was tracked from the range's first frame: sequence frame 0.)
                let t = frames.map(|f| f.0).unwrap_or(0);
                pmc_render::write_png_frame(&scene, &opts, t, &tmp).map_err(named)?;
                outputs.commit()?;
                println!("wrote {}: frame {t}, {}x{}; {what}", a.output.display(), opts.width, opts.height);
            } else {
                let max_cells = a.max_cells.unwrap_or(if a.every.is_some_and(|e| e > 0) { EVERY_MAX_CELLS } else { AUTO_MAX_CELLS });
                if let Some(every) = a.every.filter(|e| *e > 0) {
                    // The cells an explicit --every asks for, with the options to change it.
                    let n = seq.num_frames();
                    let (s, e) = opts.frames.map_or((0, n), |(s, e)| (s, e.min(n)));
                    let cells = e.saturating_sub(s).div_ceil(every);
                    if cells > max_cells {
                        bail!(
                            "{}: a contact sheet of every {every}th frame of frames {s}-{} has {cells} cells, more than --max-cells {max_cells}; use a larger --every, a shorter --frames or a larger --max-cells",
                            a.output.display(),
                            e.saturating_sub(1)
                        );
                    }
                }
                let sheet = SheetOptions {
                    every: a.every.unwrap_or(0),
                    cols: a.cols.unwrap_or(0),
                    cell_width: a.cell.0,
                    cell_height: a.cell.1,
                    max_cells,
                };
                let frames = pmc_render::write_contact_sheet(&scene, &opts, &sheet, &tmp).map_err(named)?;
                outputs.commit()?;
                let step = if frames.len() > 1 { frames[1] - frames[0] } else { 1 };
                println!(
                    "wrote {}: contact sheet of {} frames ({}-{}, every {step}); {what}",
                    a.output.display(),
                    frames.len(),
                    frames[0],
                    frames[frames.len() - 1]
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    fn fixture() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../pmc-pose/tests/fixtures/sports2d_demo_f0-29.mp4")
    }

    fn have_ffmpeg() -> bool {
        ["ffmpeg", "ffprobe"].iter().all(|t| std::process::Command::new(t).arg("-version").output().map(|o| o.status.success()).unwrap_or(false))
    }

    fn args(v: &[&str]) -> Args {
        Cli::try_parse_from(std::iter::once("render").chain(v.iter().copied())).unwrap().args
    }

    /// `--primitives`: the executed program coloured by primitive with the input over it, from the
    /// output of `pmc primitives` (a JSON object and JSON Lines), and bad programs refused.
    #[test]
    fn reconstruction_coloured_by_primitive() {
        let dir = std::env::temp_dir().join(format!("pmc-render-prims-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ds = pmc_sim::simulate_dataset(2, &pmc_sim::SimConfig::default(), 7).unwrap();
        let input = dir.join("sim.json");
        pmc_io::write_item_json(&ds.items[0], &input).unwrap();
        let prog = dir.join("prog.json");
        #[derive(clap::Parser)]
        struct PCli {
            #[command(flatten)]
            args: super::super::primitives::Args,
        }
        let pa = |v: &[&str]| PCli::try_parse_from(std::iter::once("primitives").chain(v.iter().copied())).unwrap().args;
        super::super::primitives::run(pa(&[input.to_str().unwrap(), "-o", prog.to_str().unwrap()])).unwrap();
        let program = read_program(&prog, &ds.items[0].sequence).unwrap();
        assert!(program.len() >= 2);

        // What is drawn: the executed program, the canonical input, one segment per primitive.
        let r = Reconstruction::read(&prog, &ds.items[0].sequence).unwrap();
        assert_eq!(r.spans.len(), program.len());
        assert_eq!(r.executed.positions(), program.execute().unwrap().positions());
        let canon = pmc_motion::to_canonical(&ds.items[0].sequence).unwrap().0;
        assert_eq!(r.input.num_frames(), canon.num_frames());
        assert!(r.input.positions().iter().zip(canon.positions()).all(|(a, b)| a == b || (a[0].is_nan() && b[0].is_nan())));
        // A frame of primitive 1 holds that primitive's colour and the grey input.
        let t = program.primitives[1].start_frame + 1;
        let mut ro = RenderOptions { timeline: false, frame_numbers: false, ..RenderOptions::default() };
        Reconstruction::style(&mut ro.style);
        let pixels = |img: &pmc_render::Image| -> Vec<[u8; 4]> {
            (0..img.height).flat_map(|y| (0..img.width).map(move |x| (x, y))).map(|(x, y)| img.pixel(x, y)).collect()
        };
        let near = |p: &[u8; 4], c: [u8; 3], tol: i32| (0..3).all(|k| (p[k] as i32 - c[k] as i32).abs() <= tol);
        // The reconstruction alone is drawn in primitive 1's colour, not primitive 0's.
        let alone = Scene::new(&r.executed).with_segments(pmc_render::segments_from_spans(&r.spans));
        let px = pixels(&pmc_render::render_frame(&alone, &ro, t).unwrap());
        let want = pmc_render::palette(1);
        assert!(px.iter().any(|p| near(p, want, 3)), "no pixel of primitive 1's colour {want:?}");
        assert!(!px.iter().any(|p| near(p, pmc_render::palette(0), 3)), "primitive 0's colour in a frame of primitive 1");
        let scene = Scene::new(&r.executed).with_overlay(&r.input).with_segments(pmc_render::segments_from_spans(&r.spans));
        let px = pixels(&pmc_render::render_frame(&scene, &ro, t).unwrap());
        // The input's grey at its alpha over the background.
        let (c, bg, al) = (INPUT_OVER_RECONSTRUCTION, ro.style.background, ro.style.overlay_alpha);
        let grey: [u8; 3] = std::array::from_fn(|k| (al * c[k] as f32 + (1.0 - al) * bg[k] as f32).round() as u8);
        assert!(px.iter().any(|p| near(p, grey, 4)), "no input drawn ({grey:?})");
        // The command writes it: one PNG frame.
        let png = dir.join("frame.png");
        let range = format!("{t}");
        run(args(&[input.to_str().unwrap(), "--primitives", prog.to_str().unwrap(), "--frames", &range, "-o", png.to_str().unwrap()])).unwrap();
        assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
        // The same program among others in JSON Lines is found by name; a GIF of a range works.
        let jsonl = dir.join("progs.jsonl");
        let other = pmc_primitives::extract(&ds.items[1].sequence, &pmc_primitives::ExtractParams::default()).unwrap();
        std::fs::write(&jsonl, format!("{}\n{}\n", other.to_json().unwrap(), program.to_json().unwrap())).unwrap();
        let gif = dir.join("recon.gif");
        run(args(&[input.to_str().unwrap(), "--primitives", jsonl.to_str().unwrap(), "--frames", "0-6", "-o", gif.to_str().unwrap()])).unwrap();
        assert_eq!(&std::fs::read(&gif).unwrap()[..6], b"GIF89a");

        // A program of another sequence, a file without one, and --over with it: clear errors.
        let only_other = dir.join("other.json");
        std::fs::write(&only_other, other.to_json().unwrap()).unwrap();
        let e = format!("{:#}", run(args(&[input.to_str().unwrap(), "--primitives", only_other.to_str().unwrap(), "-o", png.to_str().unwrap()])).unwrap_err());
        assert!(e.contains("other.json") && e.contains("frames") && !e.contains('\n'), "{e}");
        let not_prog = dir.join("not.json");
        std::fs::write(&not_prog, "{\"segments\": []}").unwrap();
        let e = format!("{:#}", run(args(&[input.to_str().unwrap(), "--primitives", not_prog.to_str().unwrap(), "-o", png.to_str().unwrap()])).unwrap_err());
        assert!(e.contains("not.json") && e.contains("not a concrete program"), "{e}");
        let both = Cli::try_parse_from(["render", input.to_str().unwrap(), "--primitives", "a.json", "--over", "b.json", "-o", "x.png"]);
        assert!(both.is_err(), "--primitives and --over conflict");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn skeleton_over_video_frames() {
        if !have_ffmpeg() {
            eprintln!("skipping: ffmpeg/ffprobe not on PATH");
            return;
        }
        let dir = std::env::temp_dir().join(format!("pmc-render-over-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let video = fixture();
        let v = video.to_str().unwrap();
        // GIF of video frames 2-4, the canvas keeps the 1768x994 aspect at width 960.
        let gif = dir.join("over.gif");
        run(args(&[v, "--over", v, "--model", "lite", "--roi", "360,0,640,600", "--frames", "2-4", "-o", gif.to_str().unwrap()])).unwrap();
        let bytes = std::fs::read(&gif).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        assert_eq!((u16::from_le_bytes([bytes[6], bytes[7]]), u16::from_le_bytes([bytes[8], bytes[9]])), (960, 540));
        let probe = |p: &Path| {
            let o = std::process::Command::new("ffprobe")
                .args(["-v", "error", "-count_frames", "-show_entries", "stream=width,height,nb_read_frames", "-of", "csv=p=0"])
                .arg(p)
                .output()
                .unwrap();
            String::from_utf8_lossy(&o.stdout).trim().to_string()
        };
        assert_eq!(probe(&gif), "960,540,3", "GIF: one frame per drawn frame");
        // MP4 through ffmpeg, explicit size.
        let mp4 = dir.join("over.mp4");
        run(args(&[v, "--over", v, "--model", "lite", "--roi", "360,0,640,600", "--frames", "0-2", "--size", "320x180", "-o", mp4.to_str().unwrap()])).unwrap();
        assert_eq!(probe(&mp4), "320,180,3");

        // The canvas shows the video frame under the figure, in the video's pixel coordinates.
        let opts = pmc_pose::PoseOptions { model: pmc_pose::ModelKind::Lite, roi: Some("360,0,640,600".parse().unwrap()), frames: Some((3, 3)), ..Default::default() };
        let seq = pmc_pose::read_video_keypoints(&video, &opts).unwrap();
        let b = VideoBackdrop::open(&video, seq.source.first_frame).unwrap();
        let (w, h) = (884u32, 497u32); // half the video's size
        let ro = RenderOptions { width: w, height: h, frame_numbers: false, timeline: false, ..RenderOptions::default() };
        let img = pmc_render::render_frame(&Scene::new(&seq).with_backdrop(&b), &ro, 0).unwrap();
        let info = pmc_pose::video::probe(&video).unwrap();
        let mut r = pmc_pose::FrameReader::open(&video, &info, None).unwrap();
        let frame = std::iter::from_fn(|| r.next_frame().unwrap()).find(|(i, _)| *i == 3).unwrap().1;
        // A corner far from the person: the canvas pixel is the (bilinear) video pixel.
        for (x, y) in [(20u32, 470u32), (850, 30)] {
            let p = img.pixel(x, y);
            let q = &frame.data[((2 * y as usize + 1) * frame.width + 2 * x as usize + 1) * 3..][..3];
            assert!((0..3).all(|c| (p[c] as i32 - q[c] as i32).abs() <= 12), "({x}, {y}): {p:?} vs {q:?}");
        }
        // The nose is drawn (a joint dot) at half its image coordinates.
        let nose = seq.get(0, 0);
        let p = img.pixel((nose[0] / 2.0) as u32, (nose[1] / 2.0) as u32);
        let q = &frame.data[((nose[1] as usize) * frame.width + nose[0] as usize) * 3..][..3];
        assert!((0..3).any(|c| (p[c] as i32 - q[c] as i32).abs() > 30), "no figure at the nose: {p:?} vs video {q:?}");

        // A missing video is a one-line error naming it.
        let e = run(args(&[v, "--over", "/nonexistent/clip.mp4", "--frames", "0-2", "-o", gif.to_str().unwrap()])).unwrap_err();
        let e = format!("{e:#}");
        assert!(e.contains("clip.mp4") && !e.contains('\n'), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
