//! A reproducible supervised baseline for Penn Action clip classification, to report beside the
//! describer: multinomial logistic regression on resampled 2D keypoints.
//!
//! Features: each clip's 13 Penn joints (an unannotated point is filled from the same joint's
//! nearest annotated frames) resampled to 32 frames by linear interpolation in time, in one of two
//! normalisations: `bbox` (positions relative to the clip's bounding box over all frames, divided
//! by the box's larger side, so aspect ratio is kept) or `per-frame` (x and y each min-max mapped
//! to [0, 1] in every frame independently, as RepCount's upstream pipeline did). The 32 x 13 x 2
//! values are standardised per dimension with the training fold's mean and std.
//! Classifier: `pmc_describe::classify::SpanClassifier`, the describer's own softmax regression
//! (mean cross-entropy + (lambda/2)|W|^2, bias not penalised, on features standardised with the
//! training fold's mean and std), lambda = 1e-3, fitted by its L-BFGS (memory 10) for at most 500
//! iterations (the table's `iters` is the most any fold used).
//! Nothing is tuned on the test folds.
//! Protocol: 5-fold cross-validation over clips, stratified by action (each class's clips, classes
//! in name order, shuffled with ChaCha8 seeded by `--seed` and dealt to the folds in turn, the
//! turn carrying over from class to class). Tasks: the six exercises shared with RepCount, and all
//! 15 actions. Prints top-1 accuracy over all held-out clips per variant x task, and per-class
//! accuracy for the 15-action task of the variant that scores better there (bbox on a tie).
//!
//! Run (from the workspace root):
//! `cargo run --release -p pmc-eval --example penn_baseline -- ../shared/data/penn_action [--seed 0] [--json FILE]`

use pmc_describe::classify::{argmax, SpanClassifier};
use pmc_io::pennaction::{concept_name, SHARED_WITH_REPCOUNT};
use pmc_motion::Sequence;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

const FRAMES: usize = 32;
const JOINTS: usize = 13;
const FOLDS: usize = 5;
const LAMBDA: f64 = 1e-3;
const MAX_ITER: usize = 500;
const VARIANTS: [&str; 2] = ["bbox", "per-frame"];

/// Per-class (name, correct, clips).
type PerClass = Vec<(String, usize, usize)>;

/// Positions (frame-major, T x 13) with each missing point taken from the same joint's annotated
/// frames (linear between the nearest before and after, the nearest one at the ends); a joint never
/// annotated takes its frame's mean of the others.
fn filled(seq: &Sequence) -> Vec<[f64; 2]> {
    let t_n = seq.num_frames();
    let mut xy: Vec<[f64; 2]> = seq.positions().to_vec();
    for j in 0..JOINTS {
        let ok: Vec<usize> = (0..t_n).filter(|&t| !seq.is_missing(t, j)).collect();
        if ok.is_empty() {
            continue;
        }
        for t in 0..t_n {
            if !seq.is_missing(t, j) {
                continue;
            }
            let after = ok.partition_point(|&u| u < t);
            xy[t * JOINTS + j] = match (after.checked_sub(1).map(|i| ok[i]), ok.get(after)) {
                (Some(a), Some(&b)) => {
                    let (pa, pb, f) = (seq.get(a, j), seq.get(b, j), (t - a) as f64 / (b - a) as f64);
                    [pa[0] + f * (pb[0] - pa[0]), pa[1] + f * (pb[1] - pa[1])]
                }
                (Some(a), None) => seq.get(a, j),
                (None, Some(&b)) => seq.get(b, j),
                (None, None) => unreachable!(),
            };
        }
    }
    for t in 0..t_n {
        let frame = &xy[t * JOINTS..(t + 1) * JOINTS];
        let ok: Vec<[f64; 2]> = frame.iter().copied().filter(|p| !p[0].is_nan()).collect();
        let n = ok.len().max(1) as f64;
        let mean = [ok.iter().map(|p| p[0]).sum::<f64>() / n, ok.iter().map(|p| p[1]).sum::<f64>() / n];
        for p in &mut xy[t * JOINTS..(t + 1) * JOINTS] {
            if p[0].is_nan() {
                *p = mean;
            }
        }
    }
    xy
}

/// The clip's feature vector (32 x 13 x 2, frame-major) for a variant.
fn features(seq: &Sequence, variant: &str) -> Vec<f64> {
    let (xy, t_n) = (filled(seq), seq.num_frames());
    let mut out = vec![[0.0; 2]; FRAMES * JOINTS];
    for i in 0..FRAMES {
        let s = if t_n > 1 { i as f64 * (t_n - 1) as f64 / (FRAMES - 1) as f64 } else { 0.0 };
        let lo = (s.floor() as usize).min(t_n - 1);
        let (hi, f) = ((lo + 1).min(t_n - 1), s - lo as f64);
        for j in 0..JOINTS {
            let (a, b) = (xy[lo * JOINTS + j], xy[hi * JOINTS + j]);
            out[i * JOINTS + j] = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
        }
    }
    let range = |pts: &[[f64; 2]], k: usize| {
        pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[k]), hi.max(p[k])))
    };
    if variant == "bbox" {
        let ((x0, x1), (y0, y1)) = (range(&out, 0), range(&out, 1));
        let side = (x1 - x0).max(y1 - y0).max(1e-9);
        out.iter_mut().for_each(|p| *p = [(p[0] - x0) / side, (p[1] - y0) / side]);
    } else {
        for frame in out.chunks_mut(JOINTS) {
            let r = [range(frame, 0), range(frame, 1)];
            for p in frame.iter_mut() {
                for k in 0..2 {
                    p[k] = (p[k] - r[k].0) / (r[k].1 - r[k].0).max(1e-9);
                }
            }
        }
    }
    out.iter().flat_map(|p| *p).collect()
}

/// The fold of each clip: stratified by label, dealt in turn after a seeded shuffle per class.
fn assign_folds(labels: &[usize], n_classes: usize, seed: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut fold, mut turn) = (vec![0; labels.len()], 0);
    for c in 0..n_classes {
        let mut idx: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == c).collect();
        idx.shuffle(&mut rng);
        for i in idx {
            fold[i] = turn % FOLDS;
            turn += 1;
        }
    }
    fold
}

/// Cross-validated predictions of every clip, and the most L-BFGS iterations any fold used.
fn cross_validate(feats: &[Vec<f64>], labels: &[usize], k: usize, seed: u64) -> Result<(Vec<usize>, usize), Box<dyn std::error::Error>> {
    let fold = assign_folds(labels, k, seed);
    let (mut pred, mut iters) = (vec![0; labels.len()], 0);
    // The describer's span classifier is this softmax regression (it standardises with the
    // training fold's mean and std); the classes are only indices here.
    let classes: Vec<String> = (0..k).map(|c| c.to_string()).collect();
    let as_f32 = |i: usize| -> Vec<f32> { feats[i].iter().map(|&v| v as f32).collect() };
    for f in 0..FOLDS {
        let train: Vec<(Vec<f32>, usize)> = (0..labels.len()).filter(|&i| fold[i] != f).map(|i| (as_f32(i), labels[i])).collect();
        let (cls, report) = SpanClassifier::fit_with(&train, classes.clone(), LAMBDA, MAX_ITER)?;
        iters = iters.max(report.iterations);
        for i in (0..labels.len()).filter(|&i| fold[i] == f) {
            pred[i] = argmax(&cls.probs(&as_f32(i))?);
        }
    }
    Ok((pred, iters))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (mut dir, mut seed, mut json) = (PathBuf::from("../shared/data/penn_action"), 0u64, None);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seed" => seed = args.next().ok_or("--seed needs a value")?.parse()?,
            "--json" => json = Some(PathBuf::from(args.next().ok_or("--json needs a file")?)),
            _ if a.starts_with("--") => return Err(format!("unknown option {a}").into()),
            _ => dir = PathBuf::from(a),
        }
    }
    let start = std::time::Instant::now();
    let data = pmc_io::read_pennaction_dir(&dir)?;
    let actions: Vec<String> = data
        .items
        .iter()
        .map(|it| it.sequence.annotation.action.clone().ok_or("a clip has no action"))
        .collect::<Result<_, _>>()?;
    let mut names: Vec<String> = actions.clone();
    names.sort();
    names.dedup();
    println!("{} clips, {} actions, {}; {FOLDS}-fold CV, seed {seed}", actions.len(), names.len(), dir.display());
    let feats: Vec<Vec<Vec<f64>>> =
        VARIANTS.iter().map(|v| data.items.iter().map(|it| features(&it.sequence, v)).collect()).collect();
    let shared: Vec<&str> = SHARED_WITH_REPCOUNT.iter().map(|(p, _)| *p).collect();
    let tasks: [(&str, Vec<&str>); 2] = [("shared6", shared), ("all15", names.iter().map(|s| s.as_str()).collect())];
    let mut results = serde_json::Map::new();
    let mut table = Vec::new();
    let mut all15: Vec<(f64, PerClass)> = Vec::new();
    for (task, classes) in &tasks {
        let idx: Vec<usize> = (0..actions.len()).filter(|&i| classes.contains(&actions[i].as_str())).collect();
        let labels: Vec<usize> =
            idx.iter().map(|&i| classes.iter().position(|c| *c == actions[i]).unwrap()).collect();
        for (v, variant) in VARIANTS.iter().enumerate() {
            let f: Vec<Vec<f64>> = idx.iter().map(|&i| feats[v][i].clone()).collect();
            let (pred, iters) = cross_validate(&f, &labels, classes.len(), seed)?;
            let correct = pred.iter().zip(&labels).filter(|(p, l)| p == l).count();
            let acc = correct as f64 / labels.len() as f64;
            let per_class: PerClass = (0..classes.len())
                .map(|c| {
                    let of: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == c).collect();
                    (concept_name(classes[c]).to_string(), of.iter().filter(|&&i| pred[i] == c).count(), of.len())
                })
                .collect();
            let pc: serde_json::Map<String, serde_json::Value> =
                per_class.iter().map(|(n, k, t)| (n.clone(), serde_json::json!(*k as f64 / *t as f64))).collect();
            results.insert(format!("{variant}/{task}"), serde_json::json!({
                "variant": variant, "task": task, "clips": labels.len(), "correct": correct,
                "accuracy": acc, "lbfgs_iterations_max": iters, "per_class": pc }));
            table.push((variant.to_string(), task.to_string(), labels.len(), correct, acc, iters));
            if *task == "all15" {
                all15.push((acc, per_class));
            }
        }
    }
    println!("\n{:<10} {:<8} {:>6} {:>8} {:>9} {:>6}", "variant", "task", "clips", "correct", "top-1", "iters");
    for (v, t, n, c, a, it) in &table {
        println!("{v:<10} {t:<8} {n:>6} {c:>8} {a:>9.4} {it:>6}");
    }
    let best = if all15[1].0 > all15[0].0 { 1 } else { 0 };
    println!("\nper-class top-1, all15, {} features:", VARIANTS[best]);
    for (n, k, t) in &all15[best].1 {
        println!("  {n:<16} {k:>4}/{t:<4} {:.4}", *k as f64 / *t as f64);
    }
    let secs = start.elapsed().as_secs_f64();
    println!("\n{secs:.1} s");
    if let Some(path) = json {
        let out = serde_json::json!({
            "data": dir.display().to_string(), "seed": seed, "folds": FOLDS, "frames": FRAMES,
            "lambda": LAMBDA, "max_iterations": MAX_ITER, "results": results,
            "per_class_variant": VARIANTS[best], "seconds": secs });
        std::fs::write(&path, serde_json::to_string_pretty(&out)? + "\n")?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
