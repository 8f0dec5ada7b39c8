//! Can whole-span pose features tell a known exercise from an unknown one, and learn a new one from
//! a few clips? A feasibility experiment for the open-vocabulary issue, before any of it is built
//! into the describer:
//! `cargo run --release -p pmc-describe --example open_set -- DATASET [SEED [FOLDS_RUN [MAX_PER_CLASS [AUGMENT]]]]`
//! (DATASET: `../shared/data/repcount_dev`, or `../shared/data/penn_action`, whose 1,258 clips make
//! 225 softmax fits of a minute or so each: `../shared/data/penn_action 0 1 40` runs fold 0 only
//! on at most 40 clips per action.)
//!
//! Every video of the dataset is one exercise; its span (first labelled repetition's start to the
//! last one's end) is summarised by the span classifier's features
//! ([`pmc_describe::classify::span_features`], the prepared sequence as the model sees it). Videos
//! are dealt into 5 folds stratified by exercise. Leave one concept out: for each exercise c in
//! turn, and each fold f, a softmax regression ([`SpanClassifier`], training videos and their
//! mirrors) is fitted on the *other* exercises' videos outside f; the videos of f are then scored:
//! known ones (should be named right and called known) and c's (should be called unknown).
//! Unknown scores compared (higher = more unknown): 1 - the largest softmax probability, and the
//! distance to the nearest class mean in the training set's standardised feature space (per
//! dimension z-scores, Euclidean, over the square root of the dimension), and that distance
//! divided by the nearest class's own median training distance.
//! Teaching: the same, with k = 1 or 3 of c's videos outside f (and their mirrors) added as an
//! eighth class (repeated so that it weighs as much as an average known class); c's videos in f
//! should be named c, known videos as before. With AUGMENT = `crops` each taught example adds
//! 8 crops of its span (0, 15 or 30% cut from either end) and those of its mirror.

use pmc_describe::classify::{span_features, SpanClassifier, DEFAULT_LAMBDA};
use pmc_describe::features::{mirror, prepare};
use pmc_describe::vocab::auroc;
use pmc_motion::Sequence;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

const FOLDS: usize = 5;

struct Standard {
    mean: Vec<f64>,
    sd: Vec<f64>,
}

impl Standard {
    fn fit(x: &[Vec<f32>]) -> Standard {
        let d = x[0].len();
        let n = x.len() as f64;
        let mean: Vec<f64> = (0..d).map(|j| x.iter().map(|r| r[j] as f64).sum::<f64>() / n).collect();
        let sd = (0..d).map(|j| (x.iter().map(|r| (r[j] as f64 - mean[j]).powi(2)).sum::<f64>() / n).sqrt().max(1e-6)).collect();
        Standard { mean, sd }
    }
    fn z(&self, r: &[f32]) -> Vec<f64> {
        r.iter().enumerate().map(|(j, v)| (*v as f64 - self.mean[j]) / self.sd[j]).collect()
    }
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

/// A fitted known-set model: the softmax, the standardisation, class means and each class's
/// median distance of its own training samples to its mean.
struct Fitted {
    cls: SpanClassifier,
    std: Standard,
    means: Vec<Vec<f64>>,
    spread: Vec<f64>,
}

fn fit(samples: &[(Vec<f32>, usize)], concepts: Vec<String>) -> Fitted {
    let n_c = concepts.len();
    let cls = SpanClassifier::fit(samples, concepts, DEFAULT_LAMBDA).expect("fit");
    let x: Vec<Vec<f32>> = samples.iter().map(|s| s.0.clone()).collect();
    let std = Standard::fit(&x);
    let z: Vec<(Vec<f64>, usize)> = samples.iter().map(|(f, c)| (std.z(f), *c)).collect();
    let d = z[0].0.len();
    let mut means = vec![vec![0.0; d]; n_c];
    let mut counts = vec![0usize; n_c];
    for (v, c) in &z {
        counts[*c] += 1;
        for j in 0..d {
            means[*c][j] += v[j];
        }
    }
    for c in 0..n_c {
        means[c].iter_mut().for_each(|m| *m /= counts[c].max(1) as f64);
    }
    let spread = (0..n_c)
        .map(|c| {
            let mut ds: Vec<f64> = z.iter().filter(|s| s.1 == c).map(|s| dist(&s.0, &means[c])).collect();
            ds.sort_by(|a, b| a.partial_cmp(b).unwrap());
            ds.get(ds.len() / 2).copied().unwrap_or(1.0).max(1e-6)
        })
        .collect();
    Fitted { cls, std, means, spread }
}

/// (predicted class, 1 - max prob, nearest-mean distance, that distance over the class's spread).
fn score(m: &Fitted, f: &[f32]) -> (usize, f64, f64, f64) {
    let p = m.cls.probs(f).expect("probs");
    let best = (0..p.len()).fold(0, |a, c| if p[c] > p[a] { c } else { a });
    let z = m.std.z(f);
    let (mut dmin, mut rel) = (f64::INFINITY, f64::INFINITY);
    for (c, mu) in m.means.iter().enumerate() {
        let d = dist(&z, mu);
        dmin = dmin.min(d);
        rel = rel.min(d / m.spread[c]);
    }
    (best, 1.0 - p[best], dmin, rel)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().cloned().unwrap_or_else(|| "../shared/data/repcount_dev".into());
    let seed: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let folds_run: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(FOLDS);
    let max_per_class: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(usize::MAX);
    let augment = args.get(4).is_some_and(|s| s == "crops");
    let ds = pmc_io::read_input(std::path::Path::new(&path), pmc_io::Format::Auto)?;
    // (features, features of the mirror, exercise, features of crops of both) per video.
    let mut videos: Vec<(Vec<f32>, Vec<f32>, String, Vec<Vec<f32>>)> = vec![];
    let mut per_class: BTreeMap<String, usize> = BTreeMap::new();
    for it in &ds.items {
        // A Penn Action clip has an action and no repetition spans: the whole clip.
        let (a, b, name) = match (it.labels.as_ref(), &it.sequence.annotation.action) {
            (Some(l), _) if l.exercise != "mixed" && !l.cycles.is_empty() => (l.cycles[0].0, l.cycles[l.cycles.len() - 1].1, l.exercise.clone()),
            (None, Some(action)) => (0, it.sequence.num_frames(), pmc_io::pennaction::concept_name(action).to_string()),
            _ => continue,
        };
        let seen = per_class.entry(name.clone()).or_default();
        if *seen >= max_per_class {
            continue;
        }
        *seen += 1;
        // The span, and with `crops` the span with 0, 15 or 30% cut from either end (8 crops).
        let feats = |s: &Sequence| -> Option<(Vec<f32>, Vec<Vec<f32>>)> {
            let p = prepare(s).ok()?;
            let (a, b) = (a.min(p.num_frames() - 1), b.min(p.num_frames()).max(a + 1));
            let whole = span_features(&p, a, b).ok()?;
            let mut crops = vec![];
            if augment {
                for (r1, r2) in [0.0, 0.15, 0.3].iter().flat_map(|x| [0.0, 0.15, 0.3].map(|y| (*x, y))).skip(1) {
                    let n = (b - a) as f64;
                    let (ca, cb) = (a + (r1 * n) as usize, b - (r2 * n) as usize);
                    crops.push(span_features(&p, ca, cb.max(ca + 2)).ok()?);
                }
            }
            Some((whole, crops))
        };
        let (Some((f, mut c1)), Some((g, c2))) = (feats(&it.sequence), feats(&mirror(&it.sequence))) else { continue };
        c1.extend(c2);
        videos.push((f, g, name, c1));
    }
    let concepts: Vec<String> = videos.iter().map(|v| v.2.clone()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    println!("{} videos, {} exercises: {}", videos.len(), concepts.len(), concepts.join(", "));
    // Stratified folds.
    let mut fold = vec![0usize; videos.len()];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for c in &concepts {
        let mut idx: Vec<usize> = (0..videos.len()).filter(|&i| &videos[i].2 == c).collect();
        idx.shuffle(&mut rng);
        for (k, i) in idx.into_iter().enumerate() {
            fold[i] = k % FOLDS;
        }
    }
    let (mut unk, mut kn): (Vec<[f64; 3]>, Vec<[f64; 3]>) = (vec![], vec![]);
    let mut per_concept: BTreeMap<String, (Vec<[f64; 3]>, Vec<[f64; 3]>)> = BTreeMap::new();
    let (mut known_right, mut known_n) = (0usize, 0usize);
    // Teaching: (k, right on c's held-out videos, of; known right, of).
    let mut taught: BTreeMap<usize, (usize, usize, usize, usize)> = BTreeMap::new();
    for (ci, c) in concepts.iter().enumerate() {
        let known: Vec<String> = concepts.iter().filter(|x| *x != c).cloned().collect();
        let idx_of = |name: &str| known.iter().position(|k| k == name);
        for f in 0..folds_run.min(FOLDS) {
            let mut train: Vec<(Vec<f32>, usize)> = vec![];
            for (i, v) in videos.iter().enumerate() {
                if fold[i] != f {
                    if let Some(k) = idx_of(&v.2) {
                        train.push((v.0.clone(), k));
                        train.push((v.1.clone(), k));
                    }
                }
            }
            let m = fit(&train, known.clone());
            let entry = per_concept.entry(c.clone()).or_default();
            for (i, v) in videos.iter().enumerate() {
                if fold[i] != f {
                    continue;
                }
                let (p, a, b, r) = score(&m, &v.0);
                if &v.2 == c {
                    unk.push([a, b, r]);
                    entry.0.push([a, b, r]);
                } else {
                    kn.push([a, b, r]);
                    entry.1.push([a, b, r]);
                    known_right += usize::from(known[p] == v.2);
                    known_n += 1;
                }
            }
            // Teach c from k of its videos outside f.
            let mut pool: Vec<usize> = (0..videos.len()).filter(|&i| fold[i] != f && &videos[i].2 == c).collect();
            pool.shuffle(&mut ChaCha8Rng::seed_from_u64(seed * 1000 + (ci * FOLDS + f) as u64));
            for k in [1usize, 3] {
                if pool.len() < k {
                    continue;
                }
                let mut t = train.clone();
                let new = known.len();
                // Repeated so that the new class weighs as much as an average known one.
                let per_example = 2 + videos[pool[0]].3.len();
                let copies = (train.len() / known.len() / (per_example * k)).max(1);
                for &i in &pool[..k] {
                    for _ in 0..copies {
                        t.push((videos[i].0.clone(), new));
                        t.push((videos[i].1.clone(), new));
                        t.extend(videos[i].3.iter().map(|x| (x.clone(), new)));
                    }
                }
                let mut names = known.clone();
                names.push(c.clone());
                let m = fit(&t, names.clone());
                let e = taught.entry(k).or_default();
                for (i, v) in videos.iter().enumerate() {
                    if fold[i] != f {
                        continue;
                    }
                    let (p, ..) = score(&m, &v.0);
                    if &v.2 == c {
                        e.0 += usize::from(p == new);
                        e.1 += 1;
                    } else {
                        e.2 += usize::from(names[p] == v.2);
                        e.3 += 1;
                    }
                }
            }
        }
    }
    let col = |v: &[[f64; 3]], k: usize| v.iter().map(|x| x[k]).collect::<Vec<f64>>();
    println!("known videos named right by the softmax over the other classes (CV): {known_right}/{known_n} = {:.3}", known_right as f64 / known_n as f64);
    println!("unknown detection, AUROC (unknown = {} held-out-concept videos, known = {}):", unk.len(), kn.len());
    for (k, name) in ["1 - max softmax", "nearest-mean distance", "distance / class spread"].iter().enumerate() {
        print!("  {name:<24} pooled {:.3} |", auroc(&col(&unk, k), &col(&kn, k)));
        for (c, (u, n)) in &per_concept {
            print!(" {c} {:.2}", auroc(&col(u, k), &col(n, k)));
        }
        println!();
    }
    // The threshold that calls 5% of known videos unknown, and what it catches.
    for (k, name) in ["1 - max softmax", "nearest-mean distance", "distance / class spread"].iter().enumerate() {
        let mut kk = col(&kn, k);
        kk.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let th = kk[((kk.len() as f64) * 0.95).floor() as usize - 1];
        let caught = col(&unk, k).iter().filter(|x| **x > th).count();
        println!("  {name:<24} at 5% of known called unknown (threshold {th:.3}): {caught}/{} unknown caught", unk.len());
    }
    for (k, (r, n, kr, kn_)) in &taught {
        println!(
            "teach k={k}: taught concept named right on {r}/{n} = {:.3} of its held-out videos; known {kr}/{kn_} = {:.3} (without teaching {:.3})",
            *r as f64 / *n as f64,
            *kr as f64 / *kn_ as f64,
            known_right as f64 / known_n as f64
        );
    }
    Ok(())
}
