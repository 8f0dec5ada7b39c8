//! Real single repetitions for evaluation: the video split, preparation into the space synthesis
//! outputs (common-13 layout, missing joints interpolated, per-frame normalised, canonical 512
//! frame), cutting by the annotated half-open cycles, and fixed-length resampling.

use crate::metrics::Poses;
use crate::{Error, Result};
use pmc_motion::{preprocess, Dataset, Labels, Sequence};
use serde::{Deserialize, Serialize};

/// One real repetition: prepared canonical poses of frames [start, end) of its video.
#[derive(Clone, Debug)]
pub struct Repetition {
    pub video: usize,
    pub class: usize,
    pub start: usize,
    pub end: usize,
    pub poses: Poses,
}

/// The video split: per exercise (in index order) every `every`-th video, starting at the
/// `every - 1`-th, is held out; the rest train. Deterministic, stratified, no randomness.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Split {
    pub every: usize,
    pub train: Vec<String>,
    pub test: Vec<String>,
}

/// Exercises of a RepCount dataset that label single-exercise videos (sorted; `mixed` and `others`
/// are left out: they are not one concept).
pub fn classes_of(ds: &Dataset) -> Vec<String> {
    let mut c: Vec<String> = ds
        .items
        .iter()
        .filter_map(|it| it.labels.as_ref())
        .map(|l| l.exercise.clone())
        .filter(|e| e != "mixed" && e != "others" && !e.is_empty())
        .collect();
    c.sort();
    c.dedup();
    c
}

/// The split of `ds` (see [`Split`]); `every >= 2`.
pub fn split(ds: &Dataset, classes: &[String], every: usize) -> Result<(Split, Vec<bool>)> {
    if every < 2 {
        return Err(Error::Input(format!("split: every must be >= 2, got {every}")));
    }
    let mut counter = vec![0usize; classes.len()];
    let mut is_test = vec![false; ds.items.len()];
    let mut s = Split { every, train: Vec::new(), test: Vec::new() };
    for (i, it) in ds.items.iter().enumerate() {
        let Some(l) = &it.labels else { continue };
        let Some(c) = classes.iter().position(|c| c == &l.exercise) else { continue };
        let k = counter[c];
        counter[c] += 1;
        let name = it.sequence.source.name.clone();
        if k % every == every - 1 {
            is_test[i] = true;
            s.test.push(name);
        } else {
            s.train.push(name);
        }
    }
    if s.test.is_empty() || s.train.is_empty() {
        return Err(Error::Input("split: needs videos on both sides (too few videos per exercise?)".into()));
    }
    Ok((s, is_test))
}

/// Positions of a sequence as poses.
pub fn poses_of(seq: &Sequence) -> Poses {
    (0..seq.num_frames()).map(|t| seq.frame(t).to_vec()).collect()
}

/// The synthesis/description preprocessing of a real sequence.
pub fn prepare(seq: &Sequence) -> Result<Sequence> {
    pmc_describe::features::prepare(seq).map_err(|e| Error::Input(e.to_string()))
}

/// The same space for a sequence that is already complete (synthesised): per-frame normalised,
/// then canonical. Real prepared sequences are fixed points of this map.
pub fn renormalise(seq: &Sequence) -> Result<Sequence> {
    let s = preprocess::per_frame_normalise(seq);
    let (s, _) = preprocess::to_canonical(&s).map_err(|e| Error::Input(e.to_string()))?;
    Ok(s)
}

/// Per-frame normalisation + canonical mapping of raw poses (the generated side of every metric).
pub fn renormalise_poses(p: &Poses) -> Poses {
    p.iter()
        .map(|f| {
            let mut out = f.clone();
            for axis in 0..2 {
                let lo = f.iter().map(|q| q[axis]).fold(f64::INFINITY, f64::min);
                let hi = f.iter().map(|q| q[axis]).fold(f64::NEG_INFINITY, f64::max);
                let span = hi - lo;
                for (o, q) in out.iter_mut().zip(f) {
                    let u = if span > 0.0 { (q[axis] - lo) / span } else { 0.5 };
                    o[axis] = u * 400.0 + 56.0;
                }
            }
            out
        })
        .collect()
}

/// Linear resampling of a pose sequence to `len` frames (endpoints kept).
pub fn resample(p: &Poses, len: usize) -> Result<Poses> {
    if p.is_empty() || len == 0 {
        return Err(Error::Input(format!("resample: {} frames to {len}", p.len())));
    }
    if p.len() == 1 {
        return Ok(vec![p[0].clone(); len]);
    }
    let n = p.len();
    Ok((0..len)
        .map(|k| {
            let x = if len == 1 { 0.0 } else { k as f64 * (n - 1) as f64 / (len - 1) as f64 };
            let i = (x.floor() as usize).min(n - 2);
            let w = x - i as f64;
            p[i].iter().zip(&p[i + 1]).map(|(a, b)| [a[0] * (1.0 - w) + b[0] * w, a[1] * (1.0 - w) + b[1] * w]).collect()
        })
        .collect())
}

/// Every annotated repetition (with at least `min_frames` frames) of the videos selected by
/// `keep`, cut from the prepared video by `Labels.cycles` (half-open).
pub fn repetitions(ds: &Dataset, classes: &[String], keep: &dyn Fn(usize) -> bool, min_frames: usize) -> Result<Vec<Repetition>> {
    let mut out = Vec::new();
    for (i, it) in ds.items.iter().enumerate() {
        if !keep(i) {
            continue;
        }
        let Some(l) = &it.labels else { continue };
        let prep = match prepare(&it.sequence) {
            Ok(p) => p,
            Err(_) => continue,
        };
        let poses = poses_of(&prep);
        for (&(a, b), ty) in l.cycles.iter().zip(&l.cycle_types) {
            let Some(class) = classes.iter().position(|c| c == ty) else { continue };
            let b = b.min(poses.len());
            if b <= a || b - a < min_frames {
                continue;
            }
            out.push(Repetition { video: i, class, start: a, end: b, poses: poses[a..b].to_vec() });
        }
    }
    Ok(out)
}

/// Whether a dataset is clip-labelled: it has labelled items and none of them has annotated
/// repetitions (an action per clip, no count: Penn Action after `pmc_io::pennaction::label_clips`).
pub fn is_clip_labelled(ds: &Dataset) -> bool {
    let mut labelled = ds.items.iter().filter_map(|it| it.labels.as_ref()).peekable();
    labelled.peek().is_some() && labelled.all(|l| l.cycles.is_empty())
}

/// What [`clip_repetitions`] did with the clips it was given.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ClipLog {
    /// Clips that gave units.
    pub clips: usize,
    /// Of those, clips the model describes as their action (units = its repetition spans).
    pub described: usize,
    /// Clips the model does not describe as their action (one unit: the active span).
    pub whole: usize,
    /// Clips mirrored to face right.
    pub mirrored: usize,
    /// Clips left out: not preparable, or an action outside `classes` (name: reason).
    pub skipped: Vec<String>,
}

/// One clip's real units in the body space ([`clip_units`]).
#[derive(Clone, Debug)]
pub struct ClipUnits {
    /// The item's index in its dataset.
    pub video: usize,
    pub name: String,
    pub class: usize,
    /// The clip's prepared poses (body space where it has real bodies, mirrored to face right).
    pub poses: Poses,
    /// Its units, half-open frame spans of `poses`.
    pub units: Vec<(usize, usize)>,
    /// Whether the units are the model's repetitions (false: the active span, see [`clip_units`]).
    pub described: bool,
}

/// Real units of clip-labelled clips (Penn Action, `pmc_io::pennaction::label_clips`) in the body space, the way
/// concept learning sees them: each clip prepared by
/// [`pmc_concepts::describe::prepare_for_learning`] (a clip with real bodies in the body space,
/// `prepare_body`: one similarity transform per clip, no per-frame normalisation; mirrored to face
/// right where it faces left), its units the spans
/// [`pmc_concepts::describe::clip_spans`] gives (the repetitions the model describes as the
/// clip's action, a lone one replaced by the active span) of at least `min_frames` frames. **Every
/// clip counts**: a clip the model does not describe as its action (or whose spans are all
/// shorter than `min_frames`, or whose description fails) contributes its active span
/// ([`pmc_concepts::describe::active_span`]) as one unit (the whole clip where that is shorter
/// than `min_frames`), so a classifier is never measured only on the clips the model already gets
/// right. Only the items `keep` selects and whose action is one of `classes` (the others are noted
/// in the log); `class` indexes `classes`.
pub fn clip_units(
    ds: &Dataset,
    classes: &[String],
    keep: &dyn Fn(usize) -> bool,
    model: &pmc_describe::Model,
    min_frames: usize,
) -> (Vec<ClipUnits>, ClipLog) {
    let mut out = Vec::new();
    let mut log = ClipLog::default();
    for (i, it) in ds.items.iter().enumerate() {
        if !keep(i) {
            continue;
        }
        let Some(l) = &it.labels else { continue };
        let name = &it.sequence.source.name;
        let Some(class) = classes.iter().position(|c| c == &l.exercise) else {
            log.skipped.push(format!("{name}: action '{}' is not an evaluated class", l.exercise));
            continue;
        };
        let body = pmc_concepts::describe::has_real_body(&it.sequence);
        let (prep, flip) = match pmc_concepts::describe::prepare_for_learning(&it.sequence, body, true) {
            Ok(p) => p,
            Err(e) => {
                log.skipped.push(format!("{name}: {e}"));
                continue;
            }
        };
        let poses = poses_of(&prep);
        let n = poses.len();
        let sp: Vec<(usize, usize)> = pmc_concepts::describe::clip_spans(model, &it.sequence, &prep, &l.exercise)
            .unwrap_or_default()
            .into_iter()
            .map(|(a, b, _)| (a, b.min(n)))
            .filter(|&(a, b)| b > a && b - a >= min_frames)
            .collect();
        let described = !sp.is_empty();
        let units = if described {
            sp
        } else {
            let (a, b) = pmc_concepts::describe::active_span(&prep);
            let b = b.min(n);
            let (a, b) = if b >= a + min_frames { (a, b) } else { (0, n) };
            if b <= a {
                log.skipped.push(format!("{name}: no frames"));
                continue;
            }
            vec![(a, b)]
        };
        log.clips += 1;
        log.described += usize::from(described);
        log.whole += usize::from(!described);
        log.mirrored += usize::from(flip);
        out.push(ClipUnits { video: i, name: name.clone(), class, poses, units, described });
    }
    (out, log)
}

/// The units of [`clip_units`] as repetitions (`Repetition::video` = the clip's item index).
pub fn clip_repetitions(clips: &[ClipUnits]) -> Vec<Repetition> {
    clips
        .iter()
        .flat_map(|c| c.units.iter().map(move |&(a, b)| Repetition { video: c.video, class: c.class, start: a, end: b, poses: c.poses[a..b].to_vec() }))
        .collect()
}

/// The real units of a dataset selected by `keep`: the annotated repetitions of a RepCount-style
/// dataset (per-frame normalised, [`repetitions`]), or for a clip-labelled one ([`is_clip_labelled`])
/// the body-space units of [`clip_units`], which need the description model. `class` indexes
/// `classes`.
pub fn real_units(
    ds: &Dataset,
    classes: &[String],
    keep: &dyn Fn(usize) -> bool,
    model: Option<&pmc_describe::Model>,
    min_frames: usize,
) -> Result<(Vec<Repetition>, Option<ClipLog>)> {
    if !is_clip_labelled(ds) {
        return Ok((repetitions(ds, classes, keep, min_frames)?, None));
    }
    let m = model.ok_or_else(|| Error::Input("clip-labelled dataset (an action per clip, no repetitions): its units need a description model".into()))?;
    let (clips, log) = clip_units(ds, classes, keep, m, min_frames);
    Ok((clip_repetitions(&clips), Some(log)))
}

/// The labels of a video restricted to known classes.
pub fn labels_of(ds: &Dataset, i: usize) -> Option<&Labels> {
    ds.items.get(i).and_then(|it| it.labels.as_ref())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resample_endpoints_and_midpoints() {
        let p: Poses = vec![vec![[0.0, 0.0]], vec![[2.0, 4.0]]];
        let r = resample(&p, 3).unwrap();
        assert_eq!(r, vec![vec![[0.0, 0.0]], vec![[1.0, 2.0]], vec![[2.0, 4.0]]]);
        assert_eq!(resample(&p, 2).unwrap(), p);
        assert!(resample(&vec![], 3).is_err());
    }

    #[test]
    fn renormalise_maps_extent_to_canvas() {
        let p: Poses = vec![vec![[10.0, 5.0], [20.0, 25.0], [15.0, 5.0]]];
        let r = renormalise_poses(&p);
        assert_eq!(r[0][0], [56.0, 56.0]);
        assert_eq!(r[0][1], [456.0, 456.0]);
        assert_eq!(r[0][2], [256.0, 56.0]);
        // Idempotent.
        assert_eq!(renormalise_poses(&r), r);
    }
}
