//! Concepts from labelled data: the common preprocessing and primitive extraction in that space,
//! occurrences from annotated spans or from `pmc-describe`'s forced alignment of each transcript,
//! and learning a library from a labelled dataset.

use crate::library::{ConceptLibrary, ConceptMode, ConceptModel, LearnParams, Occurrence};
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

/// The body-space preparation: common-13 layout, missing joints interpolated, then one similarity
/// transform for the whole clip (no per-frame normalisation), so proportions, aspect ratio and
/// vertical travel are kept ([`crate::ConceptSpace::Body`]). The clip is scaled so that its
/// skeletal height, the median over frames of nose to mid-shoulder + mid-shoulder to mid-hip +
/// thigh + shank (each side's mean), is 400 canonical units (the canonical frame's body height),
/// whatever the pose: a lying push-up is as tall as a standing squat, where a vertical extent
/// would blow it up; and the median over frames of its bounding-box centre goes to (256, 256). A
/// per-frame-normalised source comes out as [`prepare`] gives it.
pub fn prepare_body(seq: &Sequence) -> Result<Sequence> {
    if seq.is_empty() {
        return Err(Error::Learn("empty sequence (no frames)".into()));
    }
    let s = seq.to_layout(pmc_describe::features::LAYOUT).map_err(|e| Error::Learn(e.to_string()))?;
    let s = pmc_motion::preprocess::interpolate_missing(&s).map_err(|e| Error::Learn(e.to_string()))?;
    if s.space == pmc_motion::CoordSpace::UnitPerFrame {
        return prepare(seq);
    }
    let d = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let mid = |a: [f64; 2], b: [f64; 2]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    let mut heights = Vec::with_capacity(s.num_frames());
    let (mut cx, mut cy) = (Vec::new(), Vec::new());
    for t in 0..s.num_frames() {
        let f = s.frame(t);
        let (sh, hp) = (mid(f[1], f[2]), mid(f[7], f[8]));
        let legs = 0.5 * (d(f[7], f[9]) + d(f[9], f[11]) + d(f[8], f[10]) + d(f[10], f[12]));
        heights.push(d(f[0], sh) + d(sh, hp) + legs);
        let xs = f.iter().map(|p| p[0]);
        let ys = f.iter().map(|p| p[1]);
        cx.push(0.5 * (xs.clone().fold(f64::MAX, f64::min) + xs.fold(f64::MIN, f64::max)));
        cy.push(0.5 * (ys.clone().fold(f64::MAX, f64::min) + ys.fold(f64::MIN, f64::max)));
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let h = median(&mut heights);
    if !(h.is_finite() && h > 1e-9) {
        return Err(Error::Learn(format!("{}: no measurable body height (joints coincide)", seq.source.name)));
    }
    let scale = pmc_motion::preprocess::BODY_HEIGHT / h;
    let (mx, my) = (median(&mut cx), median(&mut cy));
    let half = pmc_motion::preprocess::CANVAS / 2.0;
    let mut out = s.map_positions(|_, _, p| [half + (p[0] - mx) * scale, half + (p[1] - my) * scale]);
    out.space = pmc_motion::CoordSpace::Canonical;
    Ok(out)
}

/// Whether a sequence comes with real body proportions: keypoints in pixels or in world units
/// (not per-frame normalised, not a unit square of unknown aspect, not already canonical).
pub fn has_real_body(seq: &Sequence) -> bool {
    matches!(seq.space, pmc_motion::CoordSpace::Pixels | pmc_motion::CoordSpace::World)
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
            _ => program.push(Block { concept: c.clone(), count: 1, start_frame: s, end_frame: e, repetitions: vec![r], confidence: None }),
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
    /// Learn a concept from the sequences with real bodies (unnormalised keypoints, in
    /// [`prepare_body`]'s space) wherever it has occurrences there; other concepts are learnt
    /// from the per-frame-normalised ones. Off (the default): every sequence is per-frame
    /// normalised, the space the description model reads (`pmc concepts learn` turns it on).
    pub body_space: bool,
}

impl Default for LearnOptions {
    fn default() -> LearnOptions {
        LearnOptions {
            source: OccurrenceSource::Annotated,
            params: LearnParams::default(),
            fps: 30.0,
            extract: ExtractParams::default(),
            one_facing: true,
            body_space: false,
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

/// The frames [first, last + 1) where a prepared sequence moves: its per-frame speed (the summed
/// joint displacement to the next frame, smoothed over 5 frames) at least a tenth of its 90th
/// percentile. The whole sequence when it never moves.
pub fn active_span(prep: &Sequence) -> (usize, usize) {
    let t_n = prep.num_frames();
    if t_n < 3 {
        return (0, t_n);
    }
    let raw: Vec<f64> = (0..t_n - 1)
        .map(|t| prep.frame(t).iter().zip(prep.frame(t + 1)).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).sum())
        .collect();
    let speed: Vec<f64> = (0..raw.len())
        .map(|t| {
            let w = &raw[t.saturating_sub(2)..(t + 3).min(raw.len())];
            w.iter().sum::<f64>() / w.len() as f64
        })
        .collect();
    let mut sorted = speed.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let p90 = sorted[((0.9 * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)];
    let on: Vec<usize> = (0..speed.len()).filter(|&t| p90 > 0.0 && speed[t] >= 0.1 * p90).collect();
    match (on.first(), on.last()) {
        (Some(&a), Some(&b)) => (a, (b + 2).min(t_n)),
        _ => (0, t_n),
    }
}

/// The preparation concept learning gives a sequence: [`prepare_body`] where `body` (the caller
/// decides: [`LearnOptions::body_space`] and [`has_real_body`]), [`prepare`] otherwise, then
/// mirrored to face right where `one_facing` and it faces left ([`faces_left`]). Returns the
/// prepared sequence and whether it was mirrored (mirroring keeps frame numbers).
pub fn prepare_for_learning(seq: &Sequence, body: bool, one_facing: bool) -> Result<(Sequence, bool)> {
    let prep = if body { prepare_body(seq)? } else { prepare(seq)? };
    if one_facing && faces_left(&prep) {
        Ok((pmc_describe::features::mirror(&prep), true))
    } else {
        Ok((prep, false))
    }
}

/// The repetition spans `(start, end, action)` of a clip labelled with an action only (Penn
/// Action's, the action as a concept name): the repetitions the model's description of `seq`
/// names `action`. A lone repetition is replaced by the clip's [`active_span`] of `prep` (the
/// description keeps only the units its token was emitted on, a fraction of the movement). Empty
/// when the model does not describe the clip as its action. `prep` is the clip's preparation
/// ([`prepare_for_learning`]; mirroring keeps frame numbers, so the spans serve it). The one front
/// door of a clip's occurrences: concept learning ([`learn_with`]) and the evaluation's real clip
/// repetitions (`pmc-eval`) both call it.
pub fn clip_spans(model: &Model, seq: &Sequence, prep: &Sequence, action: &str) -> std::result::Result<Vec<(usize, usize, String)>, pmc_describe::DescribeError> {
    // The clip's label says what it is: no block is called `unknown` (an open vocabulary's
    // threshold is for inputs whose concept nobody gave).
    let d = Describer::new(model).min_confidence(0.0).describe(seq)?;
    let mut sp: Vec<(usize, usize, String)> = spans(&d).into_iter().filter(|x| x.2 == action).collect();
    if sp.len() == 1 {
        let (a, b) = active_span(prep);
        sp[0].0 = a;
        sp[0].1 = b;
    }
    Ok(sp)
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
    /// Clip occurrences left out for a camera view of their concept with fewer than
    /// [`MIN_VIEW_OCCURRENCES`] occurrences (each other view is learnt as further groups).
    pub other_views: usize,
}

/// A camera view label as one of `side` (left or right: sequences are mirrored to one facing),
/// `front`, `back`, or `other`.
pub fn view_class(v: &str) -> &'static str {
    match v.to_ascii_lowercase().as_str() {
        "left" | "right" => "side",
        "front" => "front",
        "back" => "back",
        _ => "other",
    }
}

/// A camera view other than a concept's commonest is learnt under the concept's name, this tag
/// and the view (a valid concept name, so the library's checks hold until [`merge_views`]).
const VIEW_TAG: &str = "--view-";

/// Occurrences a further camera view of a concept needs to be learnt (fewer are left out).
pub const MIN_VIEW_OCCURRENCES: usize = 5;

/// A concept name without its view tag.
fn base_name(name: &str) -> &str {
    name.split_once(VIEW_TAG).map_or(name, |(b, _)| b)
}

/// Folds every view-tagged concept of `lib` into its concept as further groups, each marked with
/// its view and, where it differs, its own primitives per repetition; a view whose concept's
/// commonest view was filtered out entirely becomes the concept itself.
fn merge_views(lib: &mut ConceptLibrary) {
    let (tagged, plain): (Vec<ConceptModel>, Vec<ConceptModel>) = lib.concepts.drain(..).partition(|c| c.name.contains(VIEW_TAG));
    lib.concepts = plain;
    for t in tagged {
        let (base, view) = t.name.split_once(VIEW_TAG).map(|(b, v)| (b.to_string(), v.to_string())).unwrap_or_default();
        match lib.concepts.iter_mut().find(|c| c.name == base) {
            Some(c) => {
                for (mut g, n) in t.groups() {
                    g.view = Some(view.clone());
                    let g = ConceptMode::of_group(g, n.max(1), c);
                    c.report.group_sizes.push(g.occurrences);
                    c.modes.push(g);
                }
            }
            None => {
                let mut c = t.clone();
                c.name = base;
                c.view = Some(view);
                lib.concepts.push(c);
            }
        }
    }
    lib.concepts.sort_by(|a, b| a.name.cmp(&b.name));
    lib.excluded.retain(|r| !r.name.contains(VIEW_TAG));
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
    // The camera view of each clip that has one, by its name (left and right as one: mirrored).
    let mut clip_views: std::collections::HashMap<String, &'static str> = std::collections::HashMap::new();
    // The view each concept's clip occurrences keep.
    let mut kept_view: std::collections::BTreeMap<String, &'static str> = std::collections::BTreeMap::new();
    // Occurrences per space: [normalised, body].
    let mut annotated: [Vec<Occurrence>; 2] = [Vec::new(), Vec::new()];
    let mut aligned: [Vec<Occurrence>; 2] = [Vec::new(), Vec::new()];
    for it in &ds.items {
        let Some(labels) = &it.labels else { continue };
        // A clip with an action label and no repetitions (Penn Action's, as concept names): its
        // occurrences are the repetitions of the blocks the model describes as that action.
        let clip_action = (labels.cycles.is_empty() && !labels.exercise.is_empty()).then(|| labels.exercise.clone());
        let name = it.sequence.source.name.clone();
        let body = opts.body_space && has_real_body(&it.sequence);
        let (prep, flip) = match prepare_for_learning(&it.sequence, body, opts.one_facing) {
            Ok(p) => p,
            Err(e) => {
                log.skipped.push(format!("{name}: {e}"));
                continue;
            }
        };
        log.mirrored += usize::from(flip);
        log.sequences += 1;
        let k = usize::from(body);
        if let Some(action) = clip_action {
            let Some(m) = model else {
                log.skipped.push(format!("{name}: labelled {action} without repetitions, and no description model to find them"));
                continue;
            };
            match clip_spans(m, &it.sequence, &prep, &action) {
                Ok(sp) => {
                    if sp.is_empty() {
                        log.skipped.push(format!("{name}: not described as {action}"));
                    }
                    if let Some(v) = it.sequence.annotation.view.as_deref() {
                        clip_views.insert(name.clone(), view_class(v));
                    }
                    aligned[k].extend(occurrences_in_spans(&prep, &name, &sp, &opts.extract, false));
                }
                Err(e) => log.skipped.push(format!("{name}: description: {e}")),
            }
            continue;
        }
        let d = description_from_labels(labels, &name, it.sequence.num_frames());
        annotated[k].extend(occurrences_in_spans(&prep, &name, &spans(&d), &opts.extract, true));
        if let (OccurrenceSource::Aligned, Some(m)) = (opts.source, model) {
            let toks: Vec<String> = labels.cycle_types.clone();
            match Describer::new(m).align(&it.sequence, &toks) {
                Ok(a) => aligned[k].extend(occurrences_in_spans(&prep, &name, &spans(&a), &opts.extract, false)),
                Err(e) => log.skipped.push(format!("{name}: alignment: {e}")),
            }
        }
    }
    // A concept's clip occurrences are learnt per camera view (averaging a golf swing seen from
    // behind with one seen from the side gives neither): the commonest view under the concept's
    // name, every other view with at least MIN_VIEW_OCCURRENCES under a tagged name that
    // [`merge_views`] turns into further groups of the concept; rarer views are left out.
    if !clip_views.is_empty() {
        for set in aligned.iter_mut() {
            let mut counts: std::collections::BTreeMap<(String, &'static str), usize> = std::collections::BTreeMap::new();
            for o in set.iter() {
                if let Some(v) = clip_views.get(&o.source) {
                    *counts.entry((o.concept.clone(), *v)).or_default() += 1;
                }
            }
            let mut best: std::collections::BTreeMap<String, (&'static str, usize)> = std::collections::BTreeMap::new();
            for ((c, v), n) in &counts {
                let e = best.entry(c.clone()).or_insert((v, 0));
                if *n > e.1 {
                    *e = (v, *n);
                }
            }
            let before = set.len();
            set.retain(|o| match (clip_views.get(&o.source), best.get(&o.concept)) {
                (Some(v), Some((keep, _))) => v == keep || counts[&(o.concept.clone(), *v)] >= MIN_VIEW_OCCURRENCES,
                _ => true,
            });
            log.other_views += before - set.len();
            for o in set.iter_mut() {
                if let (Some(v), Some((keep, _))) = (clip_views.get(&o.source), best.get(&o.concept)) {
                    if v != keep {
                        o.concept = format!("{}{VIEW_TAG}{v}", o.concept);
                    }
                }
            }
            kept_view.extend(best.into_iter().map(|(c, (v, _))| (c, v)));
        }
    }
    log.annotated = annotated.iter().map(Vec::len).sum();
    log.aligned = aligned.iter().map(Vec::len).sum();
    if log.annotated + log.aligned == 0 {
        return Err(Error::Learn("no labelled sequence with repetitions in the dataset".into()));
    }
    // Per space: the occurrences (annotated ones, or with `Aligned` the aligned ones; clips only
    // ever have aligned ones) and the similarity filter's references (the annotated ones, or the
    // occurrences themselves where a concept has none).
    let sets: Vec<(Vec<Occurrence>, Vec<Occurrence>)> = (0..2)
        .map(|k| {
            let clip_concepts: std::collections::BTreeSet<&str> = aligned[k].iter().map(|o| o.concept.as_str()).collect();
            let annotated_concepts: std::collections::BTreeSet<&str> = annotated[k].iter().map(|o| o.concept.as_str()).collect();
            let mut occ: Vec<Occurrence> =
                if opts.source == OccurrenceSource::Aligned { aligned[k].clone() } else { annotated[k].clone() };
            // Concepts seen only in clips come from their aligned occurrences in either mode.
            if opts.source == OccurrenceSource::Annotated {
                occ.extend(aligned[k].iter().filter(|o| !annotated_concepts.contains(o.concept.as_str())).cloned());
            }
            let mut refs = annotated[k].clone();
            refs.extend(aligned[k].iter().filter(|o| clip_concepts.contains(o.concept.as_str()) && !annotated_concepts.contains(o.concept.as_str())).cloned());
            (occ, refs)
        })
        .collect();
    let body_names: std::collections::BTreeSet<String> = sets[1].0.iter().map(|o| base_name(&o.concept).to_string()).collect();
    let mut parts: Vec<ConceptLibrary> = Vec::new();
    for (k, (occ, refs)) in sets.iter().enumerate() {
        // A concept with real-body occurrences is learnt from those alone.
        let occ: Vec<Occurrence> = occ.iter().filter(|o| k == 1 || !body_names.contains(base_name(&o.concept))).cloned().collect();
        if occ.is_empty() {
            continue;
        }
        let space = if k == 1 { crate::ConceptSpace::Body } else { crate::ConceptSpace::Normalised };
        let mut lib = ConceptLibrary::learn(&occ, refs, pmc_describe::features::LAYOUT, opts.fps, &opts.params, space, provenance)?;
        if k == 1 {
            for c in &mut lib.concepts {
                c.view = kept_view.get(&c.name).map(|v| v.to_string());
            }
        }
        merge_views(&mut lib);
        parts.push(lib);
    }
    let mut lib = parts.remove(0);
    for p in parts {
        lib.concepts.extend(p.concepts);
        lib.excluded.extend(p.excluded.into_iter().filter(|r| !body_names.contains(&r.name)));
    }
    lib.concepts.sort_by(|a, b| a.name.cmp(&b.name));
    let learnt: std::collections::BTreeSet<String> = lib.concepts.iter().map(|c| c.name.clone()).collect();
    lib.excluded.retain(|r| !learnt.contains(&r.name));
    lib.validate()?;
    Ok((lib, log))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::library::{ConceptReport, Gaussian};

    /// A concept of `length` primitives that moves every joint right by `dx` per primitive.
    fn concept(name: &str, length: usize, dx: f64, occurrences: usize) -> ConceptModel {
        let g = |mean: Vec<f64>| Gaussian { var: vec![1.0; mean.len()], mean };
        let prim = || {
            let mut m: Vec<f64> = (0..13).flat_map(|_| [dx / 3.0, 0.0, 2.0 * dx / 3.0, 0.0, dx, 0.0]).collect();
            m.push(10.0);
            g(m)
        };
        let pose: Vec<f64> = (0..13).flat_map(|k| [200.0 + dx, 100.0 + 25.0 * k as f64]).collect();
        ConceptModel {
            name: name.into(),
            length,
            start_pose: g(pose.clone()),
            start_poses: vec![pose],
            primitives: (0..length).map(|_| prim()).collect(),
            follow: None,
            report: ConceptReport { after_similarity: occurrences, ..ConceptReport::default() },
            modes: Vec::new(),
            space: crate::ConceptSpace::Body,
            view: None,
        }
    }

    fn library(concepts: Vec<ConceptModel>) -> ConceptLibrary {
        ConceptLibrary {
            format: crate::library::FORMAT.into(),
            layout: pmc_motion::Layout::Common13,
            fps: 30.0,
            provenance: String::new(),
            params: LearnParams::default(),
            concepts,
            excluded: Vec::new(),
        }
    }

    #[test]
    fn camera_views_become_groups_and_split_back() {
        let mut side = concept("golf_swing", 3, 10.0, 12);
        side.view = Some("side".into());
        let back = concept(&format!("golf_swing{VIEW_TAG}back"), 2, -10.0, 6);
        // A concept whose commonest view was filtered out: its other view stands for it.
        let front_only = concept(&format!("bowl{VIEW_TAG}front"), 2, 5.0, 7);
        let mut lib = library(vec![back, side, front_only]);
        merge_views(&mut lib);
        lib.validate().unwrap();
        assert_eq!(lib.names(), vec!["bowl", "golf_swing"]);
        let golf = lib.get("golf_swing").unwrap();
        assert_eq!((golf.length, golf.view.as_deref(), golf.modes.len()), (3, Some("side"), 1));
        assert_eq!((golf.modes[0].length, golf.modes[0].view.as_deref(), golf.modes[0].occurrences), (Some(2), Some("back"), 6));
        assert_eq!(golf.report.group_sizes, vec![6]);
        let back = golf.mode(1).unwrap();
        assert_eq!((back.length, back.primitives.len(), back.view.as_deref()), (2, 2, Some("back")));
        assert_eq!(lib.get("bowl").unwrap().view.as_deref(), Some("front"));
        // Synthesis reads either group: a back-view block has two primitives per repetition.
        let program = crate::Program { blocks: vec![crate::BlockSpec { concept: "golf_swing".into(), count: 2 }] };
        let lengths: std::collections::BTreeSet<usize> = (0..16)
            .map(|seed| {
                let s = crate::synthesize(&lib, &program, &crate::SynthOptions { seed, ..crate::SynthOptions::default() }).unwrap();
                s.repetitions[0].primitives.1 - s.repetitions[0].primitives.0
            })
            .collect();
        assert!(lengths.contains(&3) && lengths.iter().any(|&l| l < 3), "{lengths:?}");
        // One view at a time again.
        let views = golf.split_views();
        assert_eq!(views.len(), 2);
        assert_eq!((views[0].view.as_deref(), views[0].length, views[0].modes.len()), (Some("side"), 3, 0));
        assert_eq!((views[1].view.as_deref(), views[1].length, views[1].report.after_similarity), (Some("back"), 2, 6));
        assert_eq!(lib.get("bowl").unwrap().split_views().len(), 1);
        // A group whose length disagrees with its primitive models is refused on load.
        let mut bad = lib.clone();
        bad.concepts[1].modes[0].length = Some(3);
        assert!(bad.validate().unwrap_err().to_string().contains("golf_swing (group 2)"));
    }
}
