//! Concepts from labelled data: the common preprocessing and primitive extraction in that space,
//! occurrences from annotated spans or from `pmc-describe`'s forced alignment of each transcript,
//! and learning a library from a labelled dataset.

use crate::library::{ConceptLibrary, LearnParams, Occurrence};
use crate::{Error, Result};
use pmc_describe::{Block, Describer, Description, Model, Repetition};
use pmc_motion::{Dataset, Labels, Sequence};
use pmc_primitives::{ConcreteProgram, ExtractParams};

/// The description model's preprocessing (common-13 layout, missing joints interpolated, per-frame
/// normalisation, canonical frame): concepts live in the same space, so what is synthesised reads
/// back through `pmc describe` unchanged.
pub fn prepare(seq: &Sequence) -> Result<Sequence> {
    Ok(pmc_describe::features::prepare(seq)?)
}

/// Primitives of a prepared sequence (default extraction parameters).
pub fn primitives(prepared: &Sequence) -> Result<ConcreteProgram> {
    Ok(pmc_primitives::extract(prepared, &ExtractParams::default())?)
}

/// A description from annotated labels (score 1 per repetition).
pub fn description_from_labels(labels: &Labels, name: &str, num_frames: usize) -> Description {
    let mut program: Vec<Block> = Vec::new();
    for (&(s, e), c) in labels.cycles.iter().zip(&labels.cycle_types) {
        let (s, e) = (s.min(num_frames), e.min(num_frames));
        if e <= s {
            continue;
        }
        let r = Repetition { start_frame: s, end_frame: e, score: 1.0 };
        match program.last_mut() {
            Some(b) if &b.concept == c => {
                b.count += 1;
                b.end_frame = e;
                b.repetitions.push(r);
            }
            _ => program.push(Block { concept: c.clone(), count: 1, start_frame: s, end_frame: e, repetitions: vec![r] }),
        }
    }
    Description { name: name.into(), num_frames, program, reason: None }
}

/// Spans `(start, end, concept)` of every repetition of a description.
pub fn spans(d: &Description) -> Vec<(usize, usize, String)> {
    d.program
        .iter()
        .flat_map(|b| b.repetitions.iter().map(move |r| (r.start_frame, r.end_frame, b.concept.clone())))
        .collect()
}

/// Where occurrences come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OccurrenceSource {
    /// The annotated repetition spans (every repetition of RepCount is annotated).
    Annotated,
    /// Forced alignment of each sequence's transcript with the description model.
    Aligned,
}

/// Options of [`learn_with`].
#[derive(Clone, Debug, PartialEq)]
pub struct LearnOptions {
    pub source: OccurrenceSource,
    pub params: LearnParams,
    /// Frame rate the dataset's durations are taken to be in.
    pub fps: f64,
    /// Primitive extraction inside each span (use the description model's, so synthesised
    /// repetitions are cut the way `pmc describe` cuts real ones).
    pub extract: ExtractParams,
    /// Mirror every sequence whose head points left (see [`faces_left`]) so that all occurrences of
    /// a concept face the same way: a per-index mean over left- and right-facing side views would
    /// be neither.
    pub one_facing: bool,
}

impl Default for LearnOptions {
    fn default() -> LearnOptions {
        LearnOptions {
            source: OccurrenceSource::Annotated,
            params: LearnParams::default(),
            fps: 30.0,
            extract: ExtractParams::default(),
            one_facing: true,
        }
    }
}

/// Whether a prepared common-13 sequence faces left: the mean over frames of (nose x - mid-shoulder
/// x) + (nose x - mid-hip x) is negative. Side views (push-ups, sit-ups, side squats) give a
/// clear sign; frontal views give nearly 0 either way, and mirroring them changes little.
pub fn faces_left(prep: &Sequence) -> bool {
    let lay = prep.layout();
    let idx = |n: &str| lay.joint_index(n);
    let (Some(nose), Some(ls), Some(rs), Some(lh), Some(rh)) =
        (idx("nose"), idx("left_shoulder"), idx("right_shoulder"), idx("left_hip"), idx("right_hip"))
    else {
        return false;
    };
    let mut s = 0.0;
    for t in 0..prep.num_frames() {
        let f = prep.frame(t);
        let n = f[nose][0];
        let sh = 0.5 * (f[ls][0] + f[rs][0]);
        let hp = 0.5 * (f[lh][0] + f[rh][0]);
        if n.is_finite() && sh.is_finite() && hp.is_finite() {
            s += (n - sh) + (n - hp);
        }
    }
    s < 0.0
}

/// Occurrences of labelled spans `(start, end, concept)` of a prepared sequence, each span cut into
/// primitives on its own (the segmentation DP run on frames [start, end) only), so every occurrence
/// starts at its repetition's first frame: occurrences are phase-aligned and their per-index means
/// keep the repetition's amplitude. Frame numbers are those of the whole sequence. Spans shorter
/// than `extract.min_len` frames, or whose extraction fails, are dropped.
pub fn occurrences_in_spans(
    prep: &Sequence,
    name: &str,
    spans: &[(usize, usize, String)],
    extract: &ExtractParams,
    annotated: bool,
) -> Vec<Occurrence> {
    let mut out = Vec::new();
    for (s, e, c) in spans {
        let (s, e) = (*s, (*e).min(prep.num_frames()));
        if e < s + extract.min_len {
            continue;
        }
        let Ok(mut p) = pmc_primitives::extract(&prep.slice(s, e), extract) else { continue };
        for q in &mut p.primitives {
            q.start_frame += s;
            q.end_frame += s;
        }
        out.push(Occurrence { concept: c.clone(), source: name.into(), frames: (s, e), primitives: p.primitives, annotated });
    }
    out
}

/// [`learn_with`] at the default options: occurrences from forced alignment when a model is given
/// (with its extraction parameters), from the annotated spans otherwise.
pub fn learn_from_dataset(
    ds: &Dataset,
    model: Option<&Model>,
    params: &LearnParams,
    fps: f64,
    provenance: &str,
) -> Result<(ConceptLibrary, LearnLog)> {
    let mut opts = LearnOptions { params: params.clone(), fps, ..LearnOptions::default() };
    if let Some(m) = model {
        opts.source = OccurrenceSource::Aligned;
        opts.extract = m.config.extract_params()?;
    }
    learn_with(ds, model, &opts, provenance)
}

/// Per-sequence notes of [`learn_with`].
#[derive(Clone, Debug, Default)]
pub struct LearnLog {
    pub sequences: usize,
    pub skipped: Vec<String>,
    pub annotated: usize,
    pub aligned: usize,
    /// Sequences mirrored to face right.
    pub mirrored: usize,
}

/// Learns a library from a labelled dataset. The annotated repetitions are the references of the
/// similarity filter, and the occurrences too with [`OccurrenceSource::Annotated`]; with
/// [`OccurrenceSource::Aligned`] the occurrences are the spans the model's forced alignment of each
/// transcript gives. Either way every span is cut into primitives on its own
/// ([`occurrences_in_spans`]).
pub fn learn_with(
    ds: &Dataset,
    model: Option<&Model>,
    opts: &LearnOptions,
    provenance: &str,
) -> Result<(ConceptLibrary, LearnLog)> {
    if opts.source == OccurrenceSource::Aligned && model.is_none() {
        return Err(Error::Learn("occurrences from alignments need a description model".into()));
    }
    let mut log = LearnLog::default();
    let mut annotated: Vec<Occurrence> = Vec::new();
    let mut aligned: Vec<Occurrence> = Vec::new();
    for it in &ds.items {
        let Some(labels) = &it.labels else { continue };
        let name = it.sequence.source.name.clone();
        let prep = match prepare(&it.sequence) {
            Ok(p) => p,
            Err(e) => {
                log.skipped.push(format!("{name}: {e}"));
                continue;
            }
        };
        let prep = if opts.one_facing && faces_left(&prep) {
            log.mirrored += 1;
            pmc_describe::features::mirror(&prep)
        } else {
            prep
        };
        log.sequences += 1;
        let d = description_from_labels(labels, &name, it.sequence.num_frames());
        annotated.extend(occurrences_in_spans(&prep, &name, &spans(&d), &opts.extract, true));
        if let (OccurrenceSource::Aligned, Some(m)) = (opts.source, model) {
            let toks: Vec<String> = labels.cycle_types.clone();
            match Describer::new(m).align(&it.sequence, &toks) {
                Ok(a) => aligned.extend(occurrences_in_spans(&prep, &name, &spans(&a), &opts.extract, false)),
                Err(e) => log.skipped.push(format!("{name}: alignment: {e}")),
            }
        }
    }
    log.annotated = annotated.len();
    log.aligned = aligned.len();
    if annotated.is_empty() && aligned.is_empty() {
        return Err(Error::Learn("no labelled sequence with repetitions in the dataset".into()));
    }
    let occ = if opts.source == OccurrenceSource::Aligned { &aligned } else { &annotated };
    let lib = ConceptLibrary::learn(occ, &annotated, pmc_describe::features::LAYOUT, opts.fps, &opts.params, provenance)?;
    Ok((lib, log))
}
