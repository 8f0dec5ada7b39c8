//! `pmc concepts`: learn a concept library from a labelled dataset, and show one (the round trip
//! is `pmc eval roundtrip`).

use super::common;
use pmc_io::Format;
use anyhow::{Context as _, Result};
use pmc_concepts::describe::{learn_with, LearnOptions, OccurrenceSource};
use pmc_concepts::{Align, ConceptLibrary, Fallback, LearnParams};
use pmc_describe::model::Model;
use std::path::PathBuf;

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

/// Loads a description model: the given directory, or the bundled one (compiled into the binary).
pub fn load_model(m: &Option<PathBuf>) -> Result<Option<Model>> {
    Ok(Some(super::describe::load_model(m)?))
}

pub fn run(a: Args) -> Result<()> {
    match a.command {
        Sub::Learn(l) => learn(l),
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
        for it in &mut d.items {
            if let (None, Some(act)) = (&it.labels, &it.sequence.annotation.action) {
                it.labels = Some(pmc_motion::Labels { exercise: pmc_io::pennaction::concept_name(act).to_string(), ..Default::default() });
                clips += 1;
            }
        }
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
    let views = if log.other_views > 0 { format!(" ({} more in other camera views left out)", log.other_views) } else { String::new() };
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
