//! Does the per-frame width/height ratio that RepCount's min-max normalisation removed, re-estimated
//! from limb-length constancy, help tell the exercise? An experiment for issue 18:
//! `cargo run --release -p pmc-describe --example aspect_ceiling -- DATASET [SEEDS [check]]` (DATASET:
//! `../shared/data/repcount_dev`, or `../shared/data/penn_action`, whose clips are classified by
//! their action label)
//!
//! Every labelled video is prepared as the model's input ([`prepare`]) and classified whole by
//! the span classifier (softmax regression over [`span_features`], fitted on the training folds'
//! whole videos and their mirrors, the recipe's lambda), in the folds `pmc eval describe --seed S`
//! uses for annotated videos (unstratified: for Penn Action these are not its stratified folds). Feature sets: the span features as the describer computes them; the same plus
//! statistics of the re-estimated log ratio (mean, standard deviation, 10th / 50th / 90th
//! percentiles, and its correlation with each of the 26 coordinate series); and the span features
//! of the sequence with each frame's x rescaled by its ratio (as the drawing does).
//!
//! With `check` (for a dataset of unnormalised keypoints, such as Penn Action) it only compares
//! the ratio re-estimated after per-frame normalisation with each frame's true width/height
//! ratio (of the same 13 joints in the source's pixels).

use pmc_describe::classify::{argmax, span_features, SpanClassifier, DEFAULT_LAMBDA};
use pmc_describe::features::{mirror, prepare, J};
use pmc_motion::Sequence;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn folds(n: usize, folds: usize, seed: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xf01d);
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut rng);
    let mut f = vec![0; n];
    for (r, &i) in idx.iter().enumerate() {
        f[i] = r % folds;
    }
    f
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first() else {
        eprintln!("usage: aspect_ceiling REPCOUNT_DIR [SEEDS]");
        std::process::exit(2);
    };
    let n_seeds: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let check_only = args.get(2).is_some_and(|a| a == "check");
    let ds = match pmc_io::read_input(std::path::Path::new(dir), pmc_io::Format::Auto) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("{dir}: {e}");
            std::process::exit(1);
        }
    };
    if check_only {
        check_estimate(&ds);
        return;
    }
    let mut types = Vec::new();
    let mut names = Vec::new();
    // Per video: (base, +ratio stats, restored), each (as is, mirrored).
    let mut feats: Vec<Vec<(Vec<f32>, Vec<f32>)>> = Vec::new();
    for it in &ds.items {
        // Annotated videos with repetitions, or clips with an action label (Penn Action).
        let Some(label) = label(it) else { continue };
        let Ok(s) = prepare(&it.sequence) else { continue };
        let m = mirror(&s);
        let one = |s: &Sequence| -> Vec<Vec<f32>> {
            let t = s.num_frames();
            let base = span_features(s, 0, t).expect("span features");
            let r = pmc_motion::preprocess::aspect_ratios(s).expect("common-13");
            let stats = ratio_stats(s, &r);
            let restored = pmc_motion::preprocess::rescale_width(s, &r);
            let rf = span_features(&restored, 0, t).expect("span features");
            let cat = |a: &[f32], b: &[f32]| -> Vec<f32> { a.iter().chain(b).copied().collect() };
            vec![base.clone(), cat(&base, &stats), rf.clone(), cat(&rf, &stats), cat(&base, &rf)]
        };
        let a = one(&s);
        let ma = one(&m);
        feats.push(a.into_iter().zip(ma).collect());
        types.push(label);
        names.push(it.sequence.source.name.clone());
    }
    let mut classes = types.clone();
    classes.sort();
    classes.dedup();
    let ys: Vec<usize> = types.iter().map(|t| classes.iter().position(|c| c == t).unwrap_or(0)).collect();
    println!("{} videos, {} exercises; whole-video span classifier, 5-fold CV (folds of pmc eval describe --seed S)", ys.len(), classes.len());
    for (k, label) in ["span features", "+ ratio statistics", "ratio-restored frames", "restored + ratio stats", "both frames"].iter().enumerate() {
        let mut accs = Vec::new();
        let mut per_class = vec![(0usize, 0usize); classes.len()];
        for seed in 0..n_seeds {
            let fold_of = folds(ys.len(), 5, seed);
            let mut right = 0;
            for fold in 0..5 {
                let mut tr = Vec::new();
                for i in (0..ys.len()).filter(|&i| fold_of[i] != fold) {
                    tr.push((feats[i][k].0.clone(), ys[i]));
                    tr.push((feats[i][k].1.clone(), ys[i]));
                }
                let cls = SpanClassifier::fit(&tr, classes.clone(), DEFAULT_LAMBDA).expect("fit");
                for i in (0..ys.len()).filter(|&i| fold_of[i] == fold) {
                    let p = argmax(&cls.probs(&feats[i][k].0).expect("probs"));
                    per_class[ys[i]].1 += 1;
                    if p == ys[i] {
                        right += 1;
                        per_class[ys[i]].0 += 1;
                    }
                }
            }
            accs.push(right as f64 / ys.len() as f64);
        }
        let mean = accs.iter().sum::<f64>() / accs.len() as f64;
        let pc: Vec<String> = classes.iter().zip(&per_class).map(|(c, (r, n))| format!("{c} {:.2}", *r as f64 / *n as f64)).collect();
        println!("{label:<24} mean {mean:.3} (seeds {:?})  {}", accs.iter().map(|a| format!("{a:.3}")).collect::<Vec<_>>(), pc.join(", "));
    }
    let _ = names;
}

/// Statistics of the log ratio over the sequence: mean, standard deviation, 10th / 50th / 90th
/// percentiles, and its Pearson correlation with each coordinate series.
fn ratio_stats(s: &Sequence, r: &[f64]) -> Vec<f32> {
    let lr: Vec<f64> = r.iter().map(|x| x.ln()).collect();
    let n = lr.len() as f64;
    let m = lr.iter().sum::<f64>() / n;
    let sd = (lr.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
    let mut sorted = lr.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| sorted[((p * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)];
    let mut out = vec![m as f32, sd as f32, q(0.1) as f32, q(0.5) as f32, q(0.9) as f32];
    let c: Vec<f64> = lr.iter().map(|x| x - m).collect();
    let cn = c.iter().map(|x| x * x).sum::<f64>().sqrt();
    for j in 0..J {
        for a in 0..2 {
            let v: Vec<f64> = (0..s.num_frames()).map(|t| s.get(t, j)[a]).collect();
            let vm = v.iter().sum::<f64>() / n;
            let vc: Vec<f64> = v.iter().map(|x| x - vm).collect();
            let vn = vc.iter().map(|x| x * x).sum::<f64>().sqrt();
            let corr = if cn > 1e-9 && vn > 1e-9 { c.iter().zip(&vc).map(|(a, b)| a * b).sum::<f64>() / (cn * vn) } else { 0.0 };
            out.push(corr as f32);
        }
    }
    out
}

/// An annotated video's exercise, or a clip's action (its concept name).
fn label(it: &pmc_motion::Item) -> Option<String> {
    match (&it.labels, &it.sequence.annotation.action) {
        (Some(l), _) if !l.cycle_types.is_empty() => Some(l.exercise.clone()),
        (_, Some(a)) => Some(pmc_io::pennaction::concept_name(a).to_string()),
        _ => None,
    }
}

/// How close the re-estimated ratio comes to the true one, over every frame of every clip.
fn check_estimate(ds: &pmc_motion::Dataset) {
    let mut actions: Vec<String> = ds.items.iter().filter_map(label).collect();
    actions.sort();
    actions.dedup();
    actions.insert(0, String::new());
    for a in &actions {
        print!("{:<16} ", if a.is_empty() { "all" } else { a.as_str() });
        check_action(ds, a);
    }
}

/// [`check_estimate`] over the clips of one action ("": every clip).
fn check_action(ds: &pmc_motion::Dataset, action: &str) {
    let mut err: Vec<f64> = Vec::new();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for it in ds.items.iter().filter(|it| action.is_empty() || label(it).as_deref() == Some(action)) {
        let Ok(s) = it.sequence.to_layout(pmc_motion::Layout::Common13) else { continue };
        let Ok(s) = pmc_motion::preprocess::interpolate_missing(&s) else { continue };
        let Ok(p) = prepare(&it.sequence) else { continue };
        let Some(r) = pmc_motion::preprocess::aspect_ratios(&p) else { continue };
        for t in 0..s.num_frames() {
            let f = s.frame(t);
            let ext = |a: usize| f.iter().map(|q| q[a]).fold(f64::MIN, f64::max) - f.iter().map(|q| q[a]).fold(f64::MAX, f64::min);
            let (w, h) = (ext(0), ext(1));
            if w > 0.0 && h > 0.0 {
                let (lt, le) = ((w / h).ln(), r[t].ln());
                err.push((le - lt).abs());
                xs.push(lt);
                ys.push(le);
            }
        }
    }
    err.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| err[((p * (err.len() - 1) as f64).round() as usize).min(err.len() - 1)];
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let cov: f64 = xs.iter().zip(&ys).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = xs.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = ys.iter().map(|b| (b - my).powi(2)).sum();
    println!(
        "{} frames: |log(estimated / true ratio)| median {:.3}, 90th percentile {:.3}; correlation of the logs {:.3}; true log ratio sd {:.3}",
        err.len(),
        q(0.5),
        q(0.9),
        cov / (vx * vy).sqrt(),
        (vx / n).sqrt()
    );
}
