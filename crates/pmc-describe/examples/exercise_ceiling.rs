//! How well can a whole-video classifier of a different kind tell the exercise? An experiment
//! for issue 4's exercise-accuracy target, independent of the CTC model:
//! `cargo run --release -p pmc-describe --example exercise_ceiling -- ../shared/data/repcount_dev [CV.json ...]`
//!
//! Every video is prepared exactly as the model's input ([`pmc_describe::features::prepare`]) and
//! summarised by per-joint statistics: mean and standard deviation of each coordinate, the
//! magnitude of each coordinate in the first principal direction of the motion (scaled by its
//! standard deviation) and the mean absolute frame-to-frame velocity (13 joints x 2 x 4 = 104
//! numbers). Training videos are used as they are and left-right mirrored. The classifiers,
//! standardised on the training fold: nearest centroid, 1-nearest neighbour, and one-vs-rest
//! ridge regression (lambda 10 and 100). The folds are the ones `pmc eval describe --folds 5
//! --seed S` uses (same shuffle), for S = 0..9.
//!
//! The optional CV.json files (from `pmc eval describe --json`) add, for each file, the videos its
//! committee misread and how many of them the ridge classifier (lambda 100, same seed's folds)
//! also misreads.

use pmc_describe::features::{mirror, prepare, J};
use pmc_motion::Sequence;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

const F: usize = J * 2 * 4;

/// Per-joint statistics of a prepared sequence (see the module note).
fn stats(seq: &Sequence) -> Vec<f64> {
    let t_n = seq.num_frames();
    let d = J * 2;
    let x: Vec<f64> = (0..t_n).flat_map(|t| seq.frame(t).iter().flat_map(|p| [p[0], p[1]]).collect::<Vec<_>>()).collect();
    let mut mean = vec![0.0; d];
    for row in x.chunks(d) {
        for (m, v) in mean.iter_mut().zip(row) {
            *m += v / t_n as f64;
        }
    }
    let mut cov = vec![0.0; d * d];
    for row in x.chunks(d) {
        for i in 0..d {
            for j in 0..d {
                cov[i * d + j] += (row[i] - mean[i]) * (row[j] - mean[j]) / t_n as f64;
            }
        }
    }
    let sd: Vec<f64> = (0..d).map(|i| cov[i * d + i].sqrt()).collect();
    // First principal direction by power iteration from a fixed start.
    let mut v = vec![1.0 / (d as f64).sqrt(); d];
    let mut lambda = 0.0;
    for _ in 0..200 {
        let w: Vec<f64> = (0..d).map(|i| (0..d).map(|j| cov[i * d + j] * v[j]).sum()).collect();
        let n = w.iter().map(|a| a * a).sum::<f64>().sqrt();
        if n <= 1e-12 {
            break;
        }
        lambda = n;
        v = w.into_iter().map(|a| a / n).collect();
    }
    let mut vel = vec![0.0; d];
    for t in 1..t_n {
        for i in 0..d {
            vel[i] += (x[t * d + i] - x[(t - 1) * d + i]).abs() / (t_n - 1).max(1) as f64;
        }
    }
    let mut f = Vec::with_capacity(F);
    f.extend(&mean);
    f.extend(&sd);
    f.extend(v.iter().map(|a| a.abs() * lambda.sqrt()));
    f.extend(&vel);
    f
}

#[derive(Clone, Copy)]
enum Method {
    Centroid,
    Nn1,
    Ridge(f64),
}

/// Solves the symmetric positive definite system `a x = b` (n x n, b is n x m) by Cholesky.
fn spd_solve(a: &[f64], b: &[f64], n: usize, m: usize) -> Vec<f64> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = a[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            l[i * n + j] = if i == j { s.max(1e-12).sqrt() } else { s / l[j * n + j] };
        }
    }
    let mut x = b.to_vec();
    for c in 0..m {
        for i in 0..n {
            let s: f64 = x[i * m + c] - (0..i).map(|k| l[i * n + k] * x[k * m + c]).sum::<f64>();
            x[i * m + c] = s / l[i * n + i];
        }
        for i in (0..n).rev() {
            let s: f64 = x[i * m + c] - (i + 1..n).map(|k| l[k * n + i] * x[k * m + c]).sum::<f64>();
            x[i * m + c] = s / l[i * n + i];
        }
    }
    x
}

fn predict(tr: &[(Vec<f64>, usize)], te: &[Vec<f64>], k: usize, method: Method) -> Vec<usize> {
    let n = tr.len() as f64;
    let mu: Vec<f64> = (0..F).map(|i| tr.iter().map(|(f, _)| f[i]).sum::<f64>() / n).collect();
    let sd: Vec<f64> = (0..F).map(|i| (tr.iter().map(|(f, _)| (f[i] - mu[i]).powi(2)).sum::<f64>() / n).sqrt() + 1e-6).collect();
    let z = |f: &Vec<f64>| -> Vec<f64> { (0..F).map(|i| (f[i] - mu[i]) / sd[i]).collect() };
    let a: Vec<(Vec<f64>, usize)> = tr.iter().map(|(f, y)| (z(f), *y)).collect();
    let b: Vec<Vec<f64>> = te.iter().map(z).collect();
    let dist = |p: &[f64], q: &[f64]| -> f64 { p.iter().zip(q).map(|(x, y)| (x - y).powi(2)).sum() };
    match method {
        Method::Centroid => {
            let cent: Vec<Vec<f64>> = (0..k)
                .map(|c| {
                    let m: Vec<&Vec<f64>> = a.iter().filter(|(_, y)| *y == c).map(|(f, _)| f).collect();
                    (0..F).map(|i| m.iter().map(|f| f[i]).sum::<f64>() / m.len().max(1) as f64).collect()
                })
                .collect();
            b.iter().map(|q| (0..k).min_by(|&i, &j| dist(q, &cent[i]).total_cmp(&dist(q, &cent[j]))).unwrap_or(0)).collect()
        }
        Method::Nn1 => b.iter().map(|q| a.iter().min_by(|x, y| dist(q, &x.0).total_cmp(&dist(q, &y.0))).map_or(0, |x| x.1)).collect(),
        Method::Ridge(lambda) => {
            let d = F + 1;
            let mut ata = vec![0.0; d * d];
            let mut aty = vec![0.0; d * k];
            for (f, y) in &a {
                let row: Vec<f64> = f.iter().copied().chain(std::iter::once(1.0)).collect();
                for i in 0..d {
                    for j in 0..d {
                        ata[i * d + j] += row[i] * row[j];
                    }
                    aty[i * k + y] += row[i];
                }
            }
            for i in 0..d {
                ata[i * d + i] += lambda;
            }
            let w = spd_solve(&ata, &aty, d, k);
            b.iter()
                .map(|q| {
                    let score = |c: usize| -> f64 { (0..F).map(|i| q[i] * w[i * k + c]).sum::<f64>() + w[F * k + c] };
                    (0..k).max_by(|&i, &j| score(i).total_cmp(&score(j))).unwrap_or(0)
                })
                .collect()
        }
    }
}

/// The fold of every video, as `pmc eval describe` assigns them.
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

fn cv(feats: &[(Vec<f64>, Vec<f64>)], ys: &[usize], k: usize, seed: u64, method: Method) -> Vec<usize> {
    let fold_of = folds(ys.len(), 5, seed);
    let mut pred = vec![0; ys.len()];
    for fold in 0..5 {
        let mut tr = Vec::new();
        for i in (0..ys.len()).filter(|&i| fold_of[i] != fold) {
            tr.push((feats[i].0.clone(), ys[i]));
            tr.push((feats[i].1.clone(), ys[i]));
        }
        let te_idx: Vec<usize> = (0..ys.len()).filter(|&i| fold_of[i] == fold).collect();
        let te: Vec<Vec<f64>> = te_idx.iter().map(|&i| feats[i].0.clone()).collect();
        for (&i, p) in te_idx.iter().zip(predict(&tr, &te, k, method)) {
            pred[i] = p;
        }
    }
    pred
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first() else {
        eprintln!("usage: exercise_ceiling REPCOUNT_DIR [CV.json ...]");
        std::process::exit(2);
    };
    let ds = match pmc_io::read_input(std::path::Path::new(dir), pmc_io::Format::Auto) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("{dir}: {e}");
            std::process::exit(1);
        }
    };
    // The videos `pmc eval describe` evaluates: labelled and preparable, in index order.
    let mut names = Vec::new();
    let mut types = Vec::new();
    let mut feats = Vec::new();
    for it in &ds.items {
        let Some(l) = &it.labels else { continue };
        if l.cycle_types.is_empty() {
            continue;
        }
        let Ok(s) = prepare(&it.sequence) else { continue };
        feats.push((stats(&s), stats(&mirror(&s))));
        names.push(it.sequence.source.name.clone());
        types.push(l.exercise.clone());
    }
    let mut classes = types.clone();
    classes.sort();
    classes.dedup();
    let ys: Vec<usize> = types.iter().map(|t| classes.iter().position(|c| c == t).unwrap_or(0)).collect();
    println!("{} videos, {} exercises; 5-fold CV with the folds of pmc eval describe --seed S", ys.len(), classes.len());
    println!("{:<16} {:>6} {:>6} {:>6}   misread on all of seeds 0-2", "classifier", "mean", "min", "max");
    for (label, method) in [("nearest centroid", Method::Centroid), ("1-NN", Method::Nn1), ("ridge 10", Method::Ridge(10.0)), ("ridge 100", Method::Ridge(100.0))] {
        let mut accs = Vec::new();
        let mut wrong: BTreeMap<usize, usize> = BTreeMap::new();
        for seed in 0..10u64 {
            let pred = cv(&feats, &ys, classes.len(), seed, method);
            accs.push(pred.iter().zip(&ys).filter(|(p, y)| p == y).count() as f64 / ys.len() as f64);
            if seed < 3 {
                for i in (0..ys.len()).filter(|&i| pred[i] != ys[i]) {
                    *wrong.entry(i).or_default() += 1;
                }
            }
        }
        let always: Vec<&str> = wrong.iter().filter(|(_, &c)| c == 3).map(|(&i, _)| names[i].trim_end_matches(".mp4")).collect();
        let mean = accs.iter().sum::<f64>() / accs.len() as f64;
        let (lo, hi) = accs.iter().fold((1.0f64, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        println!("{label:<16} {mean:>6.3} {lo:>6.3} {hi:>6.3}   {} : {}", always.len(), always.join(" "));
    }
    for path in &args[1..] {
        let report: serde_json::Value = match std::fs::read_to_string(path).map_err(|e| e.to_string()).and_then(|s| serde_json::from_str(&s).map_err(|e| e.to_string())) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("{path}: {e}");
                std::process::exit(1);
            }
        };
        let seed = report["options"]["seed"].as_u64().unwrap_or(0);
        let pred = cv(&feats, &ys, classes.len(), seed, Method::Ridge(100.0));
        let Some(per_video) = report["model"]["per_video"].as_array() else {
            eprintln!("{path}: no model.per_video");
            std::process::exit(1);
        };
        let mut committee_wrong = Vec::new();
        for v in per_video {
            if v["exercise"] != v["pred_exercise"] {
                committee_wrong.push(v["name"].as_str().unwrap_or("").to_string());
            }
        }
        let both = committee_wrong.iter().filter(|n| names.iter().position(|m| m == *n).is_some_and(|i| pred[i] != ys[i])).count();
        let ridge_wrong = (0..ys.len()).filter(|&i| pred[i] != ys[i]).count();
        println!(
            "{path} (seed {seed}): committee misreads {} of {}, ridge 100 misreads {ridge_wrong}, both {both}; either right: {:.3}",
            committee_wrong.len(),
            per_video.len(),
            (per_video.len() - both) as f64 / per_video.len() as f64
        );
    }
}
