//! Cross-validated evaluation of the description recipe (used by `pmc eval describe`):
//! class-agnostic counting MAE / OBO and exercise accuracy on held-out videos; SeqAcc, NormED and
//! localisation mAP@0.3/0.5/0.7 on mixes built from each validation fold; the raw-frame network,
//! the learnt phase counter alone and the training-free periodicity counter as baselines.
//!
//! Counting rule: a video's count is the number of repetitions of its program after the count
//! refinement ([`crate::refine`]; `model_ctc_only` in the report: the decoded tokens alone) and its
//! exercise the majority token; nothing is chosen with the ground truth, nothing is tuned on a
//! validation fold.

use crate::metrics::{edit_distance, map_per_concept, Detection};
use crate::model::{InputKind, Model};
use crate::recipe::{build_cache, train_recipe, Cached, RecipeParams};
use crate::signal::{flat_frames, periodicity_count};
use crate::train::{annotated_cycles, make_mix, Video};
use crate::metrics::majority;
use crate::{DescribeError, Describer};
use pmc_motion::{Labels, Sequence};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// Extra training videos made from a fold's training videos (e.g. sequences synthesised from a
/// concept library learnt on them): `(training videos, seed) -> prepared, labelled videos`.
pub type ExtraVideos = std::sync::Arc<dyn Fn(&[(Sequence, Labels)], u64) -> Result<Vec<(Sequence, Labels)>, DescribeError> + Send + Sync>;

/// Options of [`cross_validate`].
#[derive(Clone)]
pub struct CvOptions {
    pub folds: usize,
    /// Mixes built from each validation fold.
    pub eval_mixes: usize,
    /// Also the periodicity counter and the phase counter alone (and, with `raw_frames`, the
    /// raw-frame network).
    pub baselines: bool,
    /// The raw-frame network as a baseline (only with `baselines`).
    pub raw_frames: bool,
    /// Seed of the fold split (the recipe's seed + fold seeds each fold's training).
    pub seed: u64,
    /// Log one line per training epoch.
    pub verbose: bool,
    /// Extra training videos per fold, built from that fold's training videos only (the model
    /// variant only; the raw-frame baseline trains on the real videos). The last
    /// `RecipeParams::val_extra` of them are early-stopping videos.
    pub extra: Option<ExtraVideos>,
}

impl std::fmt::Debug for CvOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CvOptions")
            .field("folds", &self.folds)
            .field("eval_mixes", &self.eval_mixes)
            .field("baselines", &self.baselines)
            .field("raw_frames", &self.raw_frames)
            .field("seed", &self.seed)
            .field("verbose", &self.verbose)
            .field("extra", &self.extra.is_some())
            .finish()
    }
}

#[derive(Default)]
struct Acc {
    // per video: (gt type, gt count, pred exercise, pred count, transcript exactly right)
    videos: Vec<(String, usize, String, usize, bool)>,
    // per video: its name (the network variants only)
    names: Vec<String>,
    dets: Vec<Detection>,
    gts: Vec<Detection>,
    // mixes: (gt tokens, pred tokens)
    mixes: Vec<(Vec<String>, Vec<String>)>,
    mix_dets: Vec<Detection>,
    mix_gts: Vec<Detection>,
}

fn gt_dets(seq: usize, l: &Labels) -> Vec<Detection> {
    l.cycles
        .iter()
        .zip(&l.cycle_types)
        .map(|(&s, c)| Detection { seq, span: s, concept: c.clone(), score: 1.0 })
        .collect()
}

fn eval_model(describer: &Describer, held: &[Video], mixes: &[(Sequence, Labels)], acc: &mut Acc) -> Result<(), DescribeError> {
    for v in held {
        let d = describer.describe_prepared(v.seq)?;
        let toks = d.tokens();
        let id = acc.videos.len();
        let exact = toks == v.labels.cycle_types;
        acc.videos.push((v.labels.exercise.clone(), v.labels.count, majority(&toks).unwrap_or_default(), toks.len(), exact));
        acc.names.push(v.seq.source.name.clone());
        for b in &d.program {
            for r in &b.repetitions {
                acc.dets.push(Detection { seq: id, span: (r.start_frame, r.end_frame), concept: b.concept.clone(), score: r.score });
            }
        }
        acc.gts.extend(gt_dets(id, v.labels));
    }
    for (s, l) in mixes {
        let d = describer.describe_prepared(s)?;
        let id = acc.mixes.len();
        for b in &d.program {
            for r in &b.repetitions {
                acc.mix_dets.push(Detection { seq: id, span: (r.start_frame, r.end_frame), concept: b.concept.clone(), score: r.score });
            }
        }
        acc.mix_gts.extend(gt_dets(id, l));
        acc.mixes.push((l.cycle_types.clone(), d.tokens()));
    }
    Ok(())
}

fn counting(v: &[(String, usize, String, usize, bool)]) -> serde_json::Value {
    let with_gt: Vec<_> = v.iter().filter(|x| x.1 > 0).collect();
    let mae = with_gt.iter().map(|x| (x.3 as f64 - x.1 as f64).abs() / x.1 as f64).sum::<f64>() / with_gt.len().max(1) as f64;
    let obo = v.iter().filter(|x| (x.3 as i64 - x.1 as i64).abs() <= 1).count() as f64 / v.len().max(1) as f64;
    let accu = v.iter().filter(|x| x.0 == x.2).count() as f64 / v.len().max(1) as f64;
    let exact = v.iter().filter(|x| x.4).count() as f64 / v.len().max(1) as f64;
    serde_json::json!({"videos": v.len(), "skipped_gt0": v.len() - with_gt.len(), "mae": mae, "obo": obo,
        "exercise_accuracy": accu, "video_seqacc": exact})
}

fn per_type(v: &[(String, usize, String, usize, bool)]) -> BTreeMap<String, serde_json::Value> {
    let mut per = BTreeMap::new();
    let mut types: Vec<&String> = v.iter().map(|x| &x.0).collect();
    types.sort();
    types.dedup();
    for t in types {
        let sub: Vec<_> = v.iter().filter(|x| &x.0 == t).cloned().collect();
        per.insert(t.clone(), counting(&sub));
    }
    per
}

fn summarise(acc: &Acc) -> serde_json::Value {
    let thr = [0.3, 0.5, 0.7];
    let per = per_type(&acc.videos);
    let ap = |d: &[Detection], g: &[Detection]| {
        let m = map_per_concept(d, g, &thr);
        let mean: Vec<f64> = (0..thr.len()).map(|i| m.values().map(|v| v[i]).sum::<f64>() / m.len().max(1) as f64).collect();
        serde_json::json!({"map@0.3": mean[0], "map@0.5": mean[1], "map@0.7": mean[2],
            "map_avg": mean.iter().sum::<f64>() / 3.0, "per_concept": m})
    };
    let per_video: Vec<serde_json::Value> = acc
        .videos
        .iter()
        .enumerate()
        .map(|(i, x)| serde_json::json!({"name": acc.names.get(i), "exercise": x.0, "count": x.1, "pred_exercise": x.2, "pred_count": x.3}))
        .collect();
    let mut out = serde_json::json!({"overall": counting(&acc.videos), "per_concept": per,
        "localisation_videos": ap(&acc.dets, &acc.gts), "per_video": per_video});
    if !acc.mixes.is_empty() {
        let seqacc = acc.mixes.iter().filter(|(g, p)| g == p).count() as f64 / acc.mixes.len() as f64;
        let ned = acc.mixes.iter().map(|(g, p)| edit_distance(g, p) as f64 / g.len().max(1) as f64).sum::<f64>() / acc.mixes.len() as f64;
        // Per concept: SeqAcc over the mixes that contain it.
        let mut cs: Vec<&String> = acc.mixes.iter().flat_map(|(g, _)| g.iter()).collect();
        cs.sort();
        cs.dedup();
        let per_c: BTreeMap<String, f64> = cs
            .into_iter()
            .map(|c| {
                let with: Vec<_> = acc.mixes.iter().filter(|(g, _)| g.contains(c)).collect();
                (c.clone(), with.iter().filter(|(g, p)| g == p).count() as f64 / with.len().max(1) as f64)
            })
            .collect();
        out["mixes"] = serde_json::json!({"n": acc.mixes.len(), "seqacc": seqacc, "normed": ned,
            "seqacc_per_concept": per_c, "localisation": ap(&acc.mix_dets, &acc.mix_gts)});
    }
    out
}

/// Mean and std of each coordinate over frames (the nearest-centroid classifier's feature).
fn pose_stats(s: &Sequence) -> Vec<f64> {
    let d = s.num_joints() * 2;
    let t = s.num_frames().max(1) as f64;
    let mut m = vec![0.0; d];
    let mut q = vec![0.0; d];
    for f in 0..s.num_frames() {
        for (j, p) in s.frame(f).iter().enumerate() {
            for ax in 0..2 {
                m[j * 2 + ax] += p[ax] / t;
                q[j * 2 + ax] += p[ax] * p[ax] / t;
            }
        }
    }
    let sd: Vec<f64> = m.iter().zip(&q).map(|(m, q)| (q - m * m).max(0.0).sqrt()).collect();
    m.into_iter().chain(sd).collect()
}


/// Per held-out clip-labelled video: (its clip label, the description's top-1 concept: the one
/// with most repetitions, `nothing` for an empty program).
#[derive(Default)]
struct ClipAcc {
    pairs: Vec<(String, String)>,
    /// Per pair: the clip's name and its program.
    names: Vec<(String, String)>,
}

/// The label given to a clip whose program is empty.
pub const NOTHING: &str = "nothing";

fn eval_clips(describer: &Describer, held: &[&(Sequence, Labels)], acc: &mut ClipAcc) -> Result<(), DescribeError> {
    for (s, l) in held {
        let d = describer.describe_prepared(s)?;
        acc.pairs.push((l.exercise.clone(), majority(&d.tokens()).unwrap_or_else(|| NOTHING.into())));
        acc.names.push((s.source.name.clone(), d.program_text(s.fps)));
    }
    Ok(())
}

/// Top-1 accuracy overall, per class, on the classes named in `subset`, and the confusion matrix
/// (rows: true classes, sorted; columns: the same classes, then any other predicted name, sorted).
fn clip_summary(acc: &ClipAcc, subset: &[&str]) -> serde_json::Value {
    let mut rows: Vec<String> = acc.pairs.iter().map(|p| p.0.clone()).collect();
    rows.sort();
    rows.dedup();
    let mut cols = rows.clone();
    let mut extra: Vec<String> = acc.pairs.iter().map(|p| p.1.clone()).filter(|c| !rows.contains(c)).collect();
    extra.sort();
    extra.dedup();
    cols.extend(extra);
    let mut m = vec![vec![0usize; cols.len()]; rows.len()];
    for (t, pr) in &acc.pairs {
        let (i, j) = (rows.iter().position(|r| r == t), cols.iter().position(|c| c == pr));
        if let (Some(i), Some(j)) = (i, j) {
            m[i][j] += 1;
        }
    }
    let acc_of = |f: &dyn Fn(&str) -> bool| {
        let sel: Vec<_> = acc.pairs.iter().filter(|p| f(&p.0)).collect();
        (sel.iter().filter(|p| p.0 == p.1).count() as f64 / sel.len().max(1) as f64, sel.len())
    };
    let per: BTreeMap<String, serde_json::Value> = rows
        .iter()
        .map(|r| {
            let (a, n) = acc_of(&|c| c == r);
            (r.clone(), serde_json::json!({"clips": n, "top1": a}))
        })
        .collect();
    let (all, n) = acc_of(&|_| true);
    let (sub, n_sub) = acc_of(&|c| subset.contains(&c));
    let misread: Vec<serde_json::Value> = acc
        .pairs
        .iter()
        .zip(&acc.names)
        .filter(|(p, _)| p.0 != p.1)
        .map(|((t, r), (name, program))| serde_json::json!({"name": name, "action": t, "read_as": r, "program": program}))
        .collect();
    serde_json::json!({"clips": n, "top1": all, "subset": subset, "subset_clips": n_sub, "subset_top1": sub,
        "empty_programs": acc.pairs.iter().filter(|p| p.1 == NOTHING).count(),
        "per_class": per, "confusion": {"rows": rows, "columns": cols, "counts": m}, "misread": misread})
}

/// Metrics of one trained model on labelled, prepared videos it was not trained on.
pub fn evaluate_model(model: &Model, videos: &[(Sequence, Labels)]) -> Result<serde_json::Value, DescribeError> {
    let held: Vec<Video> = videos.iter().map(|(s, l)| Video { seq: s, labels: l }).collect();
    let mut acc = Acc::default();
    eval_model(&Describer::new(model), &held, &[], &mut acc)?;
    Ok(summarise(&acc))
}

/// Top-1 clip accuracy of one trained model on clip-labelled, prepared videos it was not trained
/// on (the `clips` part of [`cross_validate`]'s report; `subset`: classes also reported apart).
pub fn evaluate_clips(model: &Model, clips: &[(Sequence, Labels)], subset: &[&str]) -> Result<serde_json::Value, DescribeError> {
    let mut acc = ClipAcc::default();
    eval_clips(&Describer::new(model), &clips.iter().collect::<Vec<_>>(), &mut acc)?;
    Ok(clip_summary(&acc, subset))
}

/// Fold of each clip-labelled video: clips shuffled within each class (seeded), then dealt to
/// the folds in turn, class after class, so every fold holds each class's share.
fn stratified_folds(clips: &[(Sequence, Labels)], folds: usize, seed: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x57a7);
    let mut classes: Vec<&str> = clips.iter().map(|c| c.1.exercise.as_str()).collect();
    classes.sort();
    classes.dedup();
    let mut fold_of = vec![0; clips.len()];
    let mut next = 0;
    for c in classes {
        let mut idx: Vec<usize> = (0..clips.len()).filter(|&i| clips[i].1.exercise == c).collect();
        idx.shuffle(&mut rng);
        for i in idx {
            fold_of[i] = next % folds;
            next += 1;
        }
    }
    fold_of
}

/// k-fold cross-validation over videos of the recipe `p` on prepared, labelled videos, and, where
/// `clips` (clip-labelled videos: `Labels::exercise` only, see
/// [`RecipeParams::clip_labelled`]) are given, over them too: fold k trains on the other folds
/// of both (clips split by clip, stratified by class) and is measured on fold k of both; the
/// clips' top-1 accuracy (the concept with most repetitions in the program) is the report's
/// `clips` part, with `clip_subset` reported apart.
pub fn cross_validate(
    videos: &[(Sequence, Labels)],
    clips: &[(Sequence, Labels)],
    clip_subset: &[&str],
    concepts: &[String],
    p: &RecipeParams,
    o: &CvOptions,
    log: &mut dyn FnMut(&str),
) -> Result<serde_json::Value, DescribeError> {
    if o.folds < 2 || o.folds > videos.len() {
        return Err(DescribeError::Input(format!("folds must be in 2..={}", videos.len())));
    }
    let mut report = serde_json::json!({"class_agnostic": true,
        "counting_rule": "count = number of repetitions of the refined program (decoded tokens; a block takes the pose signal's peak count when that is >= 2x its tokens, then the mean of its count and the learnt phase counter's count (of the whole sequence for a one-block program, else of the block's territory) when that is >= 1.5x larger, see refine); exercise = majority token; model_single = a committee's first model alone (pmc describe --single); model_no_phase = without the phase step (--no-phase); model_ctc_only = without the refinement (--no-refine); phase_only = the phase counter alone on the whole video, exercise from the network"});
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed ^ 0xf01d);
    let mut idx: Vec<usize> = (0..videos.len()).collect();
    idx.shuffle(&mut rng);
    let fold_of: Vec<usize> = {
        let mut f = vec![0; videos.len()];
        for (r, &i) in idx.iter().enumerate() {
            f[i] = r % o.folds;
        }
        f
    };
    let mut variants: Vec<(&str, InputKind)> = vec![("model", p.input)];
    if o.baselines && o.raw_frames {
        variants.push(("raw_frames", InputKind::Frames));
    }
    let mut accs: BTreeMap<String, Acc> = BTreeMap::new();
    let mut clip_acc = ClipAcc::default();
    let mut clip_plain = ClipAcc::default();
    let clip_fold = stratified_folds(clips, o.folds, o.seed);
    let clip_cache = if clips.is_empty() {
        Vec::new()
    } else {
        let t0 = std::time::Instant::now();
        let c = build_cache(clips, p.input, &p.extract, &p.augment)?;
        log(&format!("clips: units of {} clips in {:.1} s", clips.len(), t0.elapsed().as_secs_f64()));
        c
    };
    let mut period = Acc::default();
    let mut train_s = Vec::new();
    // Units of every video under every augmentation variant, extracted once (a fold's training
    // uses only its own training videos' entries).
    let base = p;
    let mut caches: Vec<Vec<Cached>> = Vec::new();
    for (name, kind) in &variants {
        let t0 = std::time::Instant::now();
        caches.push(build_cache(&videos, *kind, &base.extract, &base.augment)?);
        log(&format!("{name}: units of {} videos x {} variants in {:.1} s", videos.len(), caches.last().map_or(0, |c| c[0].variants.len()), t0.elapsed().as_secs_f64()));
    }
    for fold in 0..o.folds {
        let tr_idx: Vec<usize> = (0..videos.len()).filter(|&i| fold_of[i] != fold).collect();
        let tr: Vec<(Sequence, Labels)> = tr_idx.iter().map(|&i| videos[i].clone()).collect();
        let held: Vec<Video> =
            (0..videos.len()).filter(|&i| fold_of[i] == fold).map(|i| Video { seq: &videos[i].0, labels: &videos[i].1 }).collect();
        let cycles: Vec<_> = held.iter().map(|v| annotated_cycles(v.labels)).collect();
        let mut mrng = ChaCha8Rng::seed_from_u64(1000 + fold as u64);
        let mixes: Vec<(Sequence, Labels)> = (0..o.eval_mixes).filter_map(|_| make_mix(&held, &cycles, &mut mrng)).collect();
        for (vi, (name, kind)) in variants.iter().enumerate() {
            let mut p = base.clone();
            p.input = *kind;
            p.seed = base.seed + fold as u64;
            p.train.seed = p.seed;
            if *kind != base.input {
                // The baselines are the network alone: no phase counter.
                p.phase = None;
            }
            // Extra videos (and so early-stopping extras) only where `o.extra` makes them.
            p.val_extra = 0;
            let mut cache: Vec<Cached> = tr_idx.iter().map(|&i| caches[vi][i].clone()).collect();
            let mut tr_ext;
            let mut tr_fit = &tr;
            let clips_tr: Vec<usize> = if vi == 0 { (0..clips.len()).filter(|&i| clip_fold[i] != fold).collect() } else { Vec::new() };
            p.clip_labelled = clips_tr.len();
            if !clips_tr.is_empty() {
                cache.extend(clips_tr.iter().map(|&i| clip_cache[i].clone()));
                tr_ext = tr.clone();
                tr_ext.extend(clips_tr.iter().map(|&i| clips[i].clone()));
                tr_fit = &tr_ext;
            }
            if let (Some(f), 0) = (&o.extra, vi) {
                let t0 = std::time::Instant::now();
                let extra = f(&tr, p.seed)?;
                cache.extend(build_cache(&extra, *kind, &p.extract, &p.augment)?);
                p.train_only = extra.len();
                p.val_extra = base.val_extra.min(extra.len());
                let mut all = tr_fit.clone();
                all.extend(extra);
                tr_ext = all;
                tr_fit = &tr_ext;
                log(&format!("fold {fold} {name}: {} extra training videos in {:.1} s", p.train_only, t0.elapsed().as_secs_f64()));
            }
            let (model, rep) = train_recipe(tr_fit, Some(&cache), concepts, &p, &mut |tag, l| {
                if o.verbose {
                    log(&format!("  {tag} epoch {:>3} train {:.4} val {:.4} ned {:.3} {:.1}s", l.epoch, l.train_loss, l.val_loss, l.val_ned, l.seconds));
                }
            })?;
            train_s.push(serde_json::json!({"variant": name, "fold": fold, "seconds": rep.seconds, "rounds": rep.rounds, "best_epochs": rep.best_epochs}));
            log(&format!("fold {fold} {name}: trained in {:.1} s, rounds {:?}, best epochs {:?}", rep.seconds, rep.rounds, rep.best_epochs));
            let describer = Describer::new(&model);
            eval_model(&describer, &held, &mixes, accs.entry(name.to_string()).or_default())?;
            // This fold's held-out clips (the model variant only trains on clips).
            let held_clips: Vec<&(Sequence, Labels)> =
                if clips_tr.is_empty() { Vec::new() } else { (0..clips.len()).filter(|&i| clip_fold[i] == fold).map(|i| &clips[i]).collect() };
            if !held_clips.is_empty() {
                eval_clips(&describer, &held_clips, &mut clip_acc)?;
                log(&format!("fold {fold} {name}: {} held-out clips described", held_clips.len()));
            }
            if vi == 0 && model.num_voters() > 1 {
                // A committee's first member alone (the model `committee = 1` would train).
                let single = model.without_voters()?;
                eval_model(&Describer::new(&single), &held, &mixes, accs.entry("model_single".to_string()).or_default())?;
            }
            if vi == 0 {
                // The network's own counts, without the refinement, and the refinement without
                // its phase step.
                let ctc = accs.entry("model_ctc_only".to_string()).or_default();
                eval_model(&describer.clone().refinement(None), &held, &mixes, ctc)?;
                // The network's exercise per held-out video, in `held` order (for `phase_only`).
                let exercises: Vec<String> = ctc.videos[ctc.videos.len() - held.len()..].iter().map(|x| x.2.clone()).collect();
                if model.phase().is_some() {
                    eval_model(&describer.clone().without_phase(), &held, &mixes, accs.entry("model_no_phase".to_string()).or_default())?;
                }
                if model.classifier().is_some() {
                    let plain = describer.clone().without_classifier();
                    eval_model(&plain, &held, &mixes, accs.entry("model_no_classifier".to_string()).or_default())?;
                    if !held_clips.is_empty() {
                        eval_clips(&plain, &held_clips, &mut clip_plain)?;
                    }
                }
                // The phase counter alone on each whole video (exercise from the network).
                if let (Some(ph), true) = (model.phase(), o.baselines) {
                    let a = accs.entry("phase_only".to_string()).or_default();
                    for (v, ex) in held.iter().zip(exercises) {
                        let pred = ph.predict(v.seq)?;
                        let (_, _, total) = crate::phase::phase_count(&pred, 0, pred.len(), ph.config.threshold);
                        a.videos.push((v.labels.exercise.clone(), v.labels.count, ex, total.round() as usize, false));
                        a.names.push(v.seq.source.name.clone());
                    }
                }
            }
        }
        if o.baselines {
            // Nearest centroid over pose statistics of the training videos.
            let mut cent: BTreeMap<String, (Vec<f64>, f64)> = BTreeMap::new();
            for (s, l) in &tr {
                let f = pose_stats(s);
                let e = cent.entry(l.exercise.clone()).or_insert((vec![0.0; f.len()], 0.0));
                e.0.iter_mut().zip(&f).for_each(|(a, b)| *a += b);
                e.1 += 1.0;
            }
            for v in &held {
                let f = pose_stats(v.seq);
                let pred = cent
                    .iter()
                    .map(|(c, (sum, n))| (c, sum.iter().zip(&f).map(|(s, x)| (s / n - x).powi(2)).sum::<f64>()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|x| x.0.clone())
                    .unwrap_or_default();
                let cnt = periodicity_count(&flat_frames(v.seq, 0, v.seq.num_frames()), v.seq.num_joints() * 2, 8);
                let exact = pred == v.labels.exercise && cnt == v.labels.count;
                period.videos.push((v.labels.exercise.clone(), v.labels.count, pred, cnt, exact));
            }
        }
    }
    for (name, acc) in &accs {
        report[name.as_str()] = summarise(acc);
    }
    if !clip_acc.pairs.is_empty() {
        report["clips"] = clip_summary(&clip_acc, clip_subset);
    }
    if !clip_plain.pairs.is_empty() {
        report["clips_no_classifier"] = clip_summary(&clip_plain, clip_subset);
    }
    if o.baselines {
        report["periodicity"] = serde_json::json!({"overall": counting(&period.videos), "per_concept": per_type(&period.videos)});
    }
    report["training"] = serde_json::json!(train_s);
    report["options"] = serde_json::json!({"folds": o.folds, "ws": p.ws, "hidden": p.hidden,
        "context": format!("{:?}", p.context), "units": format!("{:?}", p.input),
        "singles_per_concept": p.singles_per_concept, "extra_training_videos": o.extra.is_some(), "self_train_rounds": p.self_train_rounds, "seed": p.seed,
        "augment": format!("{:?}", p.augment), "train": format!("{:?}", p.train), "extract": serde_json::to_value(p.extract).ok()});
    Ok(report)
}

/// The report as a table (overall and per concept).
pub fn table(report: &serde_json::Value) -> String {
    let mut s = String::new();
    s += &format!("{:<22} {:>6} {:>6} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}\n", "variant", "MAE", "OBO", "ExAcc", "SeqAcc", "NormED", "mAP.3", "mAP.5", "mAP.7");
    let fixed = ["model", "model_single", "model_no_classifier", "model_no_phase", "phase_only", "model_ctc_only", "raw_frames", "periodicity"];
    let mut names: Vec<&str> = fixed.to_vec();
    if let Some(o) = report.as_object() {
        names.extend(o.iter().filter(|(k, v)| !fixed.contains(&k.as_str()) && v.get("overall").is_some()).map(|(k, _)| k.as_str()));
    }
    for name in names {
        let Some(r) = report.get(name) else { continue };
        let o = &r["overall"];
        let f = |v: &serde_json::Value| v.as_f64().map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into());
        let mx = &r["mixes"];
        let loc = &mx["localisation"];
        s += &format!(
            "{:<22} {:>6} {:>6} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}\n",
            name, f(&o["mae"]), f(&o["obo"]), f(&o["exercise_accuracy"]), f(&mx["seqacc"]), f(&mx["normed"]),
            f(&loc["map@0.3"]), f(&loc["map@0.5"]), f(&loc["map@0.7"])
        );
        if let Some(per) = r["per_concept"].as_object() {
            for (c, v) in per {
                s += &format!("  {:<20} {:>6} {:>6} {:>7}  ({} videos)\n", c, f(&v["mae"]), f(&v["obo"]), f(&v["exercise_accuracy"]), v["videos"]);
            }
        }
    }
    s += &clip_table(&report["clips"]);
    if report["clips_no_classifier"].is_object() {
        s += "without the span classifier:\n";
        s += &clip_table(&report["clips_no_classifier"]);
    }
    s
}

/// The clips part of a report ([`evaluate_clips`]) as a table; empty when there is none.
pub fn clip_table(c: &serde_json::Value) -> String {
    let Some(top1) = c["top1"].as_f64() else { return String::new() };
    let mut s = format!(
        "clips: top-1 {top1:.3} of {} ({} empty programs); on {} of them ({}): {:.3}\n",
        c["clips"],
        c["empty_programs"],
        c["subset_clips"],
        c["subset"].as_array().map(|a| a.iter().filter_map(|x| x.as_str()).collect::<Vec<_>>().join(", ")).unwrap_or_default(),
        c["subset_top1"].as_f64().unwrap_or(f64::NAN)
    );
    if let Some(per) = c["per_class"].as_object() {
        for (k, v) in per {
            s += &format!("  {:<20} {:>6.3}  ({} clips)\n", k, v["top1"].as_f64().unwrap_or(f64::NAN), v["clips"]);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clip_summary_counts_top1_and_lists_the_misread_clips() {
        let pairs = [("squat", "squat"), ("squat", "push_up"), ("golf_swing", NOTHING), ("golf_swing", "golf_swing")];
        let acc = ClipAcc {
            pairs: pairs.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect(),
            names: (0..4).map(|i| (format!("c{i}"), format!("p{i}"))).collect(),
        };
        let s = clip_summary(&acc, &["squat"]);
        assert_eq!((s["top1"].as_f64(), s["subset_top1"].as_f64(), s["empty_programs"].as_u64()), (Some(0.5), Some(0.5), Some(1)));
        let m = s["misread"].as_array().unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m[0], serde_json::json!({"name": "c1", "action": "squat", "read_as": "push_up", "program": "p1"}));
        assert_eq!((m[1]["name"].as_str(), m[1]["read_as"].as_str()), (Some("c2"), Some(NOTHING)));
        assert_eq!(s["confusion"]["columns"], serde_json::json!(["golf_swing", "squat", "nothing", "push_up"]));
    }
}
