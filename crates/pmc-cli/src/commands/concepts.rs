//! `pmc concepts`: learn a concept library from a labelled dataset, show one (the round trip is
//! `pmc eval roundtrip`), and teach a description model a new concept from example clips.

use super::common;
use pmc_io::Format;
use anyhow::{Context as _, Result};
use pmc_concepts::describe::{learn_with, LearnOptions, OccurrenceSource};
use pmc_concepts::{Align, ConceptLibrary, Fallback, LearnParams};
use pmc_describe::model::Model;
use pmc_describe::{DescribeError, Describer, Description};
use pmc_motion::Sequence;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: Sub,
}

#[derive(clap::Subcommand)]
pub enum Sub {
    /// Learn a library from labelled datasets (RepCount layout, Penn Action clips): occurrences from
    /// the annotated boundaries (or forced alignment of the transcripts with the description model;
    /// a clip labelled with an action only: the repetitions the model describes as that action),
    /// length filtering to the modal primitive count, similarity filtering, one Gaussian per
    /// primitive index. A concept with occurrences in real bodies (unnormalised keypoints) is
    /// learnt from those, in the body space.
    Learn(LearnArgs),
    /// Print a library's concepts and its learning report.
    Show(ShowArgs),
    /// Teach a description model a new concept from one or a few example clips: writes a model
    /// directory that names it (`pmc describe --model DIR`) and can synthesise it
    /// (`pmc synthesize 'NAME x3' --model DIR`).
    Add(AddArgs),
}

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc concepts learn ../shared/data/repcount_dev -o models/default/concepts.json --start-poses none --groups 1\n  pmc concepts learn ../shared/data/repcount_dev ../shared/data/penn_action --model M -o lib.json   # real bodies where Penn Action has them\n  pmc concepts learn ../shared/data/repcount_dev -o lib.json   # stores real start poses: local use only\n  pmc concepts learn ../shared/data/repcount_dev --from aligned -o lib.json")]
pub struct LearnArgs {
    /// Labelled datasets: with annotated repetitions (RepCount layout) or with clip labels only
    /// (Penn Action).
    #[arg(required = true)]
    pub datasets: Vec<PathBuf>,
    /// Input format (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Description model directory (its primitive extraction parameters are used, and with
    /// `--from aligned` its forced alignments); default: the bundled model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Where occurrences come from: `annotated` (the annotated repetition spans) or `aligned`
    /// (forced alignment of each transcript with the model). Each span is cut into primitives on
    /// its own, so occurrences are phase-aligned.
    #[arg(long = "from", default_value = "annotated", value_parser = ["annotated", "aligned"])]
    pub from: String,
    /// Keep each sequence's facing direction (default: mirror left-facing sequences so every
    /// occurrence of a concept faces right before averaging).
    #[arg(long)]
    pub keep_facing: bool,
    /// Similarity threshold F (canonical units).
    #[arg(long = "similarity", default_value_t = 8.0)]
    pub similarity: f64,
    /// When fewer occurrences than this pass F, keep this many nearest ones (0: plain filter).
    #[arg(long, default_value_t = 20)]
    pub min_kept: usize,
    /// Which occurrences the fallback keeps: `nearest` (the min_kept nearest to a reference) or
    /// `medoid` (the medoid of the length-filtered occurrences and its min_kept - 1 nearest).
    #[arg(long, default_value = "medoid", value_parser = ["nearest", "medoid"])]
    pub fallback: String,
    /// Phase alignment before the per-index Gaussians are fitted: `dtw` (each kept occurrence is
    /// aligned to the medoid by DTW and refitted at the medoid's primitive boundaries, so primitive
    /// l covers the same phase in all of them) or `none` (the supplementary: the primitives as
    /// extracted).
    #[arg(long, default_value = "none", value_parser = ["none", "dtw"])]
    pub align: String,
    /// Whose start poses each concept stores for real-start synthesis (`pmc synthesize --start`):
    /// `kept` (each group's own occurrences, those its movement is fitted on), `all` (every occurrence found,
    /// before filtering, all in the first group), `nearest` (every occurrence found, each in the
    /// group whose mean start pose is nearest) or `none` (fitted parameters only; the bundled
    /// library, which must not hold frames of RepCount).
    #[arg(long, default_value_t = pmc_concepts::library::DEFAULT_START_POSES)]
    pub start_poses: pmc_concepts::StartPoses,
    /// Groups of occurrences per concept from the medoid fallback (the medoid group, then the
    /// medoid group of the rest, ...), each with its own start poses and Gaussians; synthesis
    /// picks one per block. 1 = one model per concept, as in the supplementary.
    #[arg(long, default_value_t = pmc_concepts::library::DEFAULT_GROUPS as u16, value_parser = clap::value_parser!(u16).range(1..=16))]
    pub groups: u16,
    /// Frame rate the dataset's durations are taken to be in (RepCount records none).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Learn every concept per-frame normalised, as the description model reads motion (default:
    /// a concept with occurrences in real bodies is learnt from those, keeping their proportions
    /// and vertical travel).
    #[arg(long)]
    pub normalised_only: bool,
    /// Output library JSON.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

#[derive(clap::Args)]
pub struct ShowArgs {
    /// Library file; default: the bundled models/default/concepts.json.
    pub library: Option<PathBuf>,
}

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc concepts add lateral_raise raise1.json raise2.json --model models/mine -o models/mine_raise\n  pmc concepts add lunge clip.mp4 --frames 30-300 --model models/mine -o models/mine_lunge\n  pmc concepts add step_up steps.json --model models/mine_lunge -o models/mine_lunge_step   # adds chain\n  pmc describe new_clip.json --model models/mine_raise\n  pmc synthesize 'lateral_raise x3' --model models/mine_raise -o raises.npy\n\n\
The base model describes each example (with no confidence threshold); every repetition it finds, whatever it calls it,\n\
is an occurrence of NAME. The model's open vocabulary gets a prototype of NAME (the mean features of the examples and\n\
their mirror images; the network's weights are unchanged), and DIR/concepts.json is the base model's concept library\n\
(DIR/concepts.json of --model DIR if it has one; the bundled library for the bundled model) with NAME learnt from those\n\
occurrences. The model's config records what was taught from which files (notes.taught).\n\n\
Nothing is written on an error. DIR must be new, empty, or hold only the files of a model directory (config.json,\n\
model.safetensors, concepts.json, PROVENANCE.md), which are then replaced whole; it cannot be the base model's directory.")]
pub struct AddArgs {
    /// The new concept's name: 1-40 characters of a-z, 0-9 and _, starting with a letter; not
    /// `unknown`, nor a concept the base model or its library already has.
    pub name: String,
    /// Example clips of it (keypoint files or datasets in any format pmc reads, or videos, tracked
    /// with the full BlazePose model); every sequence of each is an example. Each must be at least
    /// 30 frames long and show at least one repetition.
    #[arg(required = true)]
    pub examples: Vec<PathBuf>,
    /// Input format (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Only frames a-b (inclusive; `a-` to the end) of every example, in its own frame numbers.
    #[arg(long, value_parser = pmc_pose::parse_frame_range)]
    pub frames: Option<(usize, usize)>,
    /// The model to teach (a directory with config.json and model.safetensors and an open
    /// vocabulary, e.g. one `pmc train` or `pmc concepts add` wrote); default: the bundled model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output model directory (config.json, model.safetensors, concepts.json).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// What `pmc concepts add` may replace: a directory holding only a model directory's files
/// (config.json, model.safetensors, concepts.json, PROVENANCE.md). It is replaced whole, so no
/// library or provenance of an older model is left beside the new one.
const TAUGHT_MODEL_DIR: pmc_io::DirKind = pmc_io::DirKind {
    what: "model directory",
    may_hold: |n| matches!(n, "config.json" | "model.safetensors" | "concepts.json" | "PROVENANCE.md"),
    carry_others: false,
};

/// The bundled library (models/default/concepts.json), compiled into the binary so that
/// `pmc synthesize` and `pmc edit` work from any directory of a fresh clone.
const DEFAULT_LIBRARY: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/default/concepts.json"));

/// Loads a library file, or the bundled one.
pub fn load_library(p: &Option<PathBuf>) -> Result<ConceptLibrary> {
    match p {
        Some(path) => Ok(ConceptLibrary::load(path)?),
        None => ConceptLibrary::from_json(DEFAULT_LIBRARY).context("the bundled concept library models/default/concepts.json"),
    }
}

/// The concept library of a command with `--concepts` and `--model`: the `--concepts` file, else
/// `DIR/concepts.json` of `--model DIR` where it exists (the library `pmc concepts add` writes
/// beside a taught model), else the bundled one.
pub fn library_for(concepts: &Option<PathBuf>, model: &Option<PathBuf>) -> Result<ConceptLibrary> {
    match (concepts, model) {
        (None, Some(dir)) if dir.join("concepts.json").is_file() => Ok(ConceptLibrary::load(&dir.join("concepts.json"))?),
        _ => load_library(concepts),
    }
}

/// Loads a description model: the given directory, or the bundled one (compiled into the binary).
pub fn load_model(m: &Option<PathBuf>) -> Result<Option<Model>> {
    Ok(Some(super::describe::load_model(m)?))
}

pub fn run(a: Args) -> Result<()> {
    match a.command {
        Sub::Learn(l) => learn(l),
        Sub::Add(a) => add(a),
        Sub::Show(s) => {
            let lib = load_library(&s.library)?;
            println!("{} concepts ({}), {} fps; {}", lib.concepts.len(), lib.layout, lib.fps, lib.provenance);
            print!("{}", lib.report_table());
            Ok(())
        }
    }
}

fn learn(a: LearnArgs) -> Result<()> {
    let outputs = pmc_io::OutputPlan::new().inputs(a.datasets.iter().map(|p| p.as_path())).inputs(a.model.as_deref()).file(&a.output, &["json"]).prepare()?;
    let mut ds = pmc_motion::Dataset::default();
    let mut names = Vec::new();
    let mut clips = 0;
    for path in &a.datasets {
        let mut d = common::read(path, a.format)?;
        // Clips with an action label only (Penn Action) become clip-labelled items.
        clips += pmc_io::pennaction::label_clips(&mut d);
        names.push(path.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default());
        ds.items.extend(d.items);
    }
    let model = super::describe::load_model(&a.model)?;
    let source = if a.from == "aligned" { OccurrenceSource::Aligned } else { OccurrenceSource::Annotated };
    let fallback = if a.fallback == "medoid" { Fallback::Medoid } else { Fallback::Nearest };
    let align = if a.align == "dtw" { Align::Dtw } else { Align::None };
    let params = LearnParams { similarity_threshold: a.similarity, min_kept: a.min_kept, fallback, align, start_poses: a.start_poses, groups: a.groups as usize };
    let opts = LearnOptions { source, params, fps: a.fps, extract: model.config.extract_params()?, one_facing: !a.keep_facing, body_space: !a.normalised_only };
    let name = names.join(" + ");
    let how = match source {
        OccurrenceSource::Aligned => "forced alignment of the transcripts with the description model",
        OccurrenceSource::Annotated => "the annotated repetition spans",
    };
    let clip_note = if clips > 0 {
        format!("; {clips} clips labelled with an action only: the repetitions the description model describes as that action")
    } else {
        String::new()
    };
    let space_note = if a.normalised_only {
        "every concept per-frame normalised"
    } else {
        "a concept with occurrences in real bodies learnt from those in the body space (canonical frame per clip, no per-frame normalisation), others per-frame normalised"
    };
    let mut cite = String::from("RepCount-A (TransRAC, Hu et al. CVPR 2022) with pose and annotations from PoseRAC (Yao et al. 2023)");
    if clips > 0 {
        cite.push_str("; Penn Action (Zhang, Zhu, Derpanis, ICCV 2013)");
    }
    let provenance = format!(
        "learnt from {name} ({} sequences; occurrences from {how}{clip_note}, each span cut into primitives on its own with the \
         description model's extraction parameters; {space_note}; {}; references: annotated repetitions (for concepts only in clips: their own occurrences); F = {}, min_kept = {}, fallback {}, phase alignment {}, start poses stored: {}, groups {}, fps {}). \
         {cite}; research use.",
        ds.len(),
        if a.keep_facing { "facing kept" } else { "left-facing sequences mirrored" },
        a.similarity,
        a.min_kept,
        a.fallback,
        a.align,
        a.start_poses,
        a.groups,
        a.fps
    );
    let spin = super::progress::spinner(&format!("concepts learn: {} sequences", ds.len()));
    let learnt = learn_with(&ds, Some(&model), &opts, &provenance);
    spin.finish_and_clear();
    let (lib, log) = learnt?;
    for s in &log.skipped {
        eprintln!("skipped {s}");
    }
    let views = if log.other_views > 0 { format!(" ({} more in camera views with fewer than {} occurrences left out)", log.other_views, pmc_concepts::describe::MIN_VIEW_OCCURRENCES) } else { String::new() };
    println!(
        "{} sequences ({} mirrored): {} annotated occurrences, {} aligned occurrences{views}",
        log.sequences, log.mirrored, log.annotated, log.aligned
    );
    print!("{}", lib.report_table());
    pmc_io::atomic_write(outputs.temp(&a.output), lib.to_json().as_bytes()).map_err(|e| anyhow::anyhow!(outputs.message(e)))?;
    outputs.commit()?;
    println!("wrote {}", a.output.display());
    Ok(())
}

/// A description error as its message alone (`bad input: ` is noise on a command's one line).
fn plain(e: DescribeError) -> anyhow::Error {
    match e {
        DescribeError::Input(m) => anyhow::anyhow!(m),
        e => anyhow::anyhow!(e),
    }
}

/// A frame range as `a-b` (`a-` when it runs to the end).
fn range_text((a, b): (usize, usize)) -> String {
    if b == usize::MAX {
        format!("{a}-")
    } else {
        format!("{a}-{b}")
    }
}

/// The example sequences of one EXAMPLE path, cut to `frames`, each named by its file (and its own
/// name when the file holds several) so that every later error names where it comes from.
fn read_example(path: &Path, format: Format, frames: Option<(usize, usize)>) -> Result<Vec<Sequence>> {
    let video = format == Format::Auto && pmc_pose::is_video_path(path);
    let ds = if video {
        // The tracker reads only the range (as `pmc describe --frames` does).
        common::read_video(path, &pmc_pose::PoseOptions { frames, ..pmc_pose::PoseOptions::default() })?
    } else {
        common::read(path, format)?
    };
    let several = ds.len() > 1;
    let mut out = Vec::with_capacity(ds.len());
    for it in ds.items {
        let mut s = it.sequence;
        let label = if several { format!("{}: {}", path.display(), s.source.name) } else { path.display().to_string() };
        if let Some((a, b)) = frames {
            let n = s.num_frames();
            if video {
                if b != usize::MAX && n < b - a + 1 {
                    anyhow::bail!("{label}: frames {} are outside the video, which ends at frame {}", range_text((a, b)), a + n.max(1) - 1);
                }
            } else {
                if a >= n || (b != usize::MAX && b >= n) {
                    anyhow::bail!("{label}: frames {} are outside its {n} frames (0-{})", range_text((a, b)), n.saturating_sub(1));
                }
                s = s.slice(a, b.saturating_add(1));
            }
        }
        s.source.name = label;
        out.push(s);
    }
    Ok(out)
}

/// Scales a concept's repetition durations (the last parameter of each primitive's Gaussian) by
/// `s`: frames at the examples' rate to frames at the library's.
fn rescale_durations(c: &mut pmc_concepts::ConceptModel, s: f64) {
    if (s - 1.0).abs() < 1e-12 {
        return;
    }
    let scale = |g: &mut pmc_concepts::library::Gaussian| {
        if let (Some(m), Some(v)) = (g.mean.last_mut(), g.var.last_mut()) {
            *m = (*m * s).max(1.0);
            *v *= s * s;
        }
    };
    c.primitives.iter_mut().for_each(scale);
    c.modes.iter_mut().for_each(|m| m.primitives.iter_mut().for_each(scale));
}

/// A confidence with two decimals, or four where two would round a value short of 0 or 1 to it.
fn confidence_text(c: f64) -> String {
    let two = format!("{c:.2}");
    if (two == "1.00" && c < 1.0) || (two == "0.00" && c > 0.0) {
        format!("{c:.4}")
    } else {
        two
    }
}

/// What the base model called the examples' repetitions: `front_raise x7` (counts per name, in
/// order of first appearance over all examples).
fn read_as(descs: &[Description]) -> String {
    let mut counts: Vec<(String, usize)> = Vec::new();
    for b in descs.iter().flat_map(|d| &d.program) {
        match counts.iter_mut().find(|(c, _)| *c == b.concept) {
            Some((_, n)) => *n += b.count,
            None => counts.push((b.concept.clone(), b.count)),
        }
    }
    counts.iter().map(|(c, n)| format!("{c} x{n}")).collect::<Vec<_>>().join(", ")
}

/// `pmc concepts add`: see [`AddArgs`].
fn add(a: AddArgs) -> Result<()> {
    let name = a.name.as_str();
    pmc_describe::open::check_name(name).map_err(plain)?;
    let outputs = pmc_io::OutputPlan::new()
        .inputs(a.examples.iter().map(|p| p.as_path()))
        .inputs(a.model.as_deref())
        .dir(&a.output, TAUGHT_MODEL_DIR)
        .prepare()?;
    let base = match &a.model {
        Some(d) => d.display().to_string(),
        None => "the bundled model".to_string(),
    };
    // Everything that can be refused without reading the examples is refused first.
    let mut model = super::describe::load_model(&a.model)?;
    let Some(vocab) = model.vocabulary() else {
        anyhow::bail!("{base} has no open vocabulary to teach a concept to (models trained by this version of `pmc train` have one)");
    };
    if model.config.concepts.iter().any(|c| c == name) {
        anyhow::bail!("{base} already knows a concept named '{name}'");
    }
    if vocab.prototype(name).is_some() {
        anyhow::bail!("{base} was already taught a concept named '{name}'");
    }
    let threshold = vocab.min_confidence;
    let base_lib = match &a.model {
        None => Some(load_library(&None)?),
        Some(dir) => {
            let p = dir.join("concepts.json");
            if p.is_file() {
                Some(ConceptLibrary::load(&p)?)
            } else {
                None
            }
        }
    };
    if base_lib.as_ref().is_some_and(|l| l.get(name).is_ok()) {
        anyhow::bail!("the concept library of {base} already has a concept named '{name}'");
    }
    let mut raw: Vec<Sequence> = Vec::new();
    for p in &a.examples {
        raw.extend(read_example(p, a.format, a.frames)?);
    }
    // Durations are learnt in the examples' frames, then converted to the library's.
    let fps_of = |s: &Sequence| s.fps.unwrap_or(30.0);
    let fps = fps_of(&raw[0]);
    if let Some(s) = raw.iter().find(|s| (fps_of(s) - fps).abs() > 1e-6) {
        anyhow::bail!("{}: {} fps, but {} is at {fps} fps: give examples of one frame rate", s.source.name, fps_of(s), raw[0].source.name);
    }
    let mut preps = Vec::with_capacity(raw.len());
    for s in &raw {
        let mut p = pmc_describe::features::prepare(s).map_err(|e| anyhow::anyhow!("{}: {}", s.source.name, plain(e)))?;
        p.source.name = s.source.name.clone();
        preps.push(p);
    }
    let (taught, descs) = {
        let spin = super::progress::spinner(&format!("concepts add: describing {} example{}", preps.len(), if preps.len() == 1 { "" } else { "s" }));
        let res = pmc_describe::open::teach(&Describer::new(&model), name, &preps.iter().collect::<Vec<_>>());
        spin.finish_and_clear();
        res.map_err(plain)?
    };
    // The examples as labelled sequences: every repetition the base model found, whatever it
    // called it, is an occurrence of NAME.
    let mut ds = pmc_motion::Dataset::default();
    let mut found = 0;
    for ((s, p), d) in raw.iter().zip(&preps).zip(&descs) {
        let mut cycles: Vec<(usize, usize)> = d.program.iter().flat_map(|b| b.repetitions.iter().map(|r| (r.start_frame, r.end_frame))).collect();
        found += cycles.len();
        // One repetition: a description keeps only the units its token was emitted on (a fraction
        // of the movement), so the occurrence is the clip's active span (as `concepts learn` does
        // for a clip-labelled clip).
        if cycles.len() == 1 {
            cycles[0] = pmc_concepts::describe::active_span(p);
        }
        let n = cycles.len();
        let labels = pmc_motion::Labels { exercise: name.into(), count: n, cycles, cycle_types: vec![name.to_string(); n], transcript: format!("{name} x{n}") };
        ds.items.push(pmc_motion::Item { sequence: s.clone(), labels: Some(labels) });
    }
    let files: Vec<String> = a.examples.iter().map(|p| p.display().to_string()).collect();
    let frames_note = a.frames.map(|r| format!(", frames {}", range_text(r))).unwrap_or_default();
    let provenance = format!(
        "'{name}' taught by `pmc concepts add` from {}{frames_note} ({found} repetitions found by {base}, each an occurrence; {})",
        files.join(", "),
        if base_lib.is_some() { "added to the base model's library with its learning parameters" } else { "default learning parameters" }
    );
    let params = base_lib.as_ref().map_or_else(LearnParams::default, |l| l.params.clone());
    let extract = model.config.extract_params().unwrap_or_default();
    let opts = LearnOptions { source: OccurrenceSource::Annotated, params, fps, extract, one_facing: true, body_space: true };
    let learnt = learn_with(&ds, None, &opts, &provenance).and_then(|(lib, log)| {
        for s in &log.skipped {
            eprintln!("pmc: warning: skipped {s}");
        }
        let c = lib.get(name)?.clone();
        Ok((lib, c))
    });
    let (library, concept) = match learnt {
        Ok((lib, mut concept)) => {
            let merged = match base_lib {
                Some(mut b) => {
                    rescale_durations(&mut concept, b.fps / fps);
                    b.concepts.push(concept.clone());
                    b.concepts.sort_by(|x, y| x.name.cmp(&y.name));
                    b.excluded.retain(|r| r.name != name);
                    let sep = if b.provenance.trim_end().ends_with('.') { " " } else { "; " };
                    b.provenance = format!("{}{sep}{provenance}.", b.provenance.trim_end());
                    b
                }
                None => lib,
            };
            merged.validate()?;
            (Some(merged), Some(concept))
        }
        Err(e) => {
            eprintln!(
                "pmc: warning: the concept library cannot learn '{name}' from the examples' repetitions ({e}); the model names it, but {} and `pmc synthesize` cannot make it",
                if base_lib.is_some() { "its concepts.json is the base model's library without it" } else { "no concepts.json is written" }
            );
            (base_lib, None)
        }
    };
    // The nearest other prototype, for the summary: how distinct the new concept is.
    let nearest = taught.prototype(name).and_then(|p| {
        let e: Vec<f64> = p.mean.iter().map(|&v| v as f64).collect();
        taught.prototypes.iter().zip(taught.distances(&e)).filter(|(q, _)| q.concept != name).min_by(|x, y| x.1.total_cmp(&y.1)).map(|(q, d)| (q.concept.clone(), d))
    });
    let (mut wsum, mut n_conf) = (0.0, 0usize);
    for b in descs.iter().flat_map(|d| &d.program) {
        if let Some(c) = b.confidence {
            wsum += c * b.count as f64;
            n_conf += b.count;
        }
    }
    let reading = read_as(&descs);
    model.config.vocabulary = Some(taught);
    let entry = serde_json::json!({
        "concept": name,
        "examples": files,
        "frames": a.frames.map(range_text),
        "base": base,
        "repetitions": found,
        "read_as": reading,
        "library": concept.is_some(),
    });
    match model.config.notes.get_mut("taught").and_then(|v| v.as_array_mut()) {
        Some(list) => list.push(entry),
        None => {
            model.config.notes.insert("taught".into(), serde_json::Value::Array(vec![entry]));
        }
    }
    model.config.validate()?;
    let tmp = outputs.temp(&a.output);
    model.save_dir(tmp).map_err(|e| anyhow::anyhow!(outputs.message(e)))?;
    if let Some(lib) = &library {
        pmc_io::atomic_write(&tmp.join("concepts.json"), lib.to_json().as_bytes()).map_err(|e| anyhow::anyhow!(outputs.message(e)))?;
    }
    outputs.commit()?;
    let k = raw.len();
    println!(
        "taught '{name}' from {k} example{} ({found} repetition{} found; read by the base model as {reading}) -> {}",
        if k == 1 { "" } else { "s" },
        if found == 1 { "" } else { "s" },
        a.output.display()
    );
    let mut vline = String::from("  vocabulary:");
    if let Some((c, d)) = &nearest {
        vline.push_str(&format!(" nearest other concept {c} at distance {d:.1} (a concept's own movement lies about 1 from it);"));
    }
    if n_conf > 0 {
        vline.push_str(&format!(" the base model's confidence in its reading {} (threshold {})", confidence_text(wsum / n_conf as f64), confidence_text(threshold)));
    }
    println!("{}", vline.trim_end_matches(';'));
    match (&library, &concept) {
        (Some(lib), Some(c)) => println!(
            "  library: '{name}' learnt from {} of {} occurrences, {} primitive{} per repetition -> {} ({} concept{})",
            c.report.after_similarity,
            c.report.found,
            c.length,
            if c.length == 1 { "" } else { "s" },
            a.output.join("concepts.json").display(),
            lib.concepts.len(),
            if lib.concepts.len() == 1 { "" } else { "s" }
        ),
        (Some(_), None) => println!("  library: the base model's, without '{name}' -> {}", a.output.join("concepts.json").display()),
        _ => println!("  library: none"),
    }
    Ok(())
}
