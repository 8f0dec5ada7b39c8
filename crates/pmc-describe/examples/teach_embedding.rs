//! Does the network's own representation of a video let one clip teach a new exercise, where
//! the vocabulary's phase-free span features do not? Leave one concept out on a dataset of
//! one-exercise videos:
//! `RAYON_NUM_THREADS=1 cargo run --release -p pmc-describe --example teach_embedding -- DATASET [SEED]`.
//!
//! For each concept c: the other concepts' videos are split (a third of each held out, as
//! `pmc eval open` does); a network is trained with the recipe (committee 1, no classifier or
//! vocabulary) on the rest. Every video and its mirror image is then summarised whole, in each
//! representation below; a concept's prototype is the mean of its training videos' summaries (a
//! taught one: of its k examples'); a video is named by the nearest prototype. Reported per
//! representation: the known held-out videos named right by the known prototypes, the taught
//! concept named right on its other videos (k = 1, 3; 5 draws each), the known accuracy after
//! teaching, the taught concept named right when taught from every other video of it (the
//! most examples can do in that representation), and the AUROC of "unknown" (c's videos) against known held-out videos by the
//! distance to the nearest known prototype.
//!
//! Representations: `span` (the vocabulary's whitened phase-free span features, Euclidean),
//! `hidden` (the mean over units of the network's hidden state after the temporal context,
//! centred on the training mean, cosine), `hidden+sd` (with each dimension's spread over units),
//! `posterior` (the mean over units of the network's softmax over the known concepts, cosine).

use pmc_describe::features::{mirror, prepare};
use pmc_describe::recipe::{train_recipe, RecipeParams};
use pmc_describe::vocab::{auroc, Vocabulary};
use pmc_describe::Model;
use pmc_motion::{Labels, Sequence};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const REPS: [&str; 4] = ["span", "hidden", "hidden+sd", "posterior"];

/// One video's summary in every representation (before centring).
fn summaries(model: &Model, vocab: &Vocabulary, p: &Sequence) -> Result<Vec<Vec<f64>>, Box<dyn std::error::Error>> {
    let n = p.num_frames();
    let span = vocab.embed(&Vocabulary::features(p, 0, n)?)?;
    let feats = model.features(&model.units(p)?)?;
    let (hs, k, h) = model.hidden_states(&feats)?;
    let mean: Vec<f64> = (0..h).map(|j| (0..k).map(|i| hs[i * h + j] as f64).sum::<f64>() / k as f64).collect();
    let sd: Vec<f64> = (0..h).map(|j| ((0..k).map(|i| (hs[i * h + j] as f64 - mean[j]).powi(2)).sum::<f64>() / k as f64).sqrt()).collect();
    let (lg, t, v) = model.logits(&feats)?;
    let mut post = vec![0.0; v - 1];
    let mut units = 0.0;
    for r in (0..t).step_by(2) {
        let row = &lg[r * v..(r + 1) * v];
        let m = row[1..].iter().cloned().fold(f32::NEG_INFINITY, f32::max) as f64;
        let z: f64 = row[1..].iter().map(|x| (*x as f64 - m).exp()).sum();
        for (j, x) in row[1..].iter().enumerate() {
            post[j] += (*x as f64 - m).exp() / z;
        }
        units += 1.0;
    }
    post.iter_mut().for_each(|x| *x /= units);
    let mut both = mean.clone();
    both.extend(sd);
    Ok(vec![span, mean, both, post])
}

fn dist(rep: usize, a: &[f64], b: &[f64]) -> f64 {
    if rep == 0 {
        return a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    }
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na = a.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
    let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
    1.0 - dot / (na * nb)
}

fn mean_of(rows: &[&Vec<f64>]) -> Vec<f64> {
    let d = rows[0].len();
    (0..d).map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / rows.len() as f64).collect()
}

fn nearest(rep: usize, x: &[f64], protos: &[(usize, Vec<f64>)]) -> (usize, f64) {
    protos
        .iter()
        .map(|(c, p)| (*c, dist(rep, x, p)))
        .fold((usize::MAX, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().ok_or("usage: teach_embedding DATASET [SEED]")?;
    let seed: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let ds = pmc_io::read_input(std::path::Path::new(path), pmc_io::Format::Auto)?;
    let mut videos: Vec<(Sequence, Labels)> = Vec::new();
    for it in &ds.items {
        let Some(l) = it.labels.as_ref() else { continue };
        if l.exercise == "mixed" || l.cycles.is_empty() {
            continue;
        }
        let Ok(p) = prepare(&it.sequence) else { continue };
        videos.push((p, l.clone()));
    }
    let mut concepts: Vec<String> = videos.iter().map(|v| v.1.exercise.clone()).collect();
    concepts.sort();
    concepts.dedup();
    eprintln!("{} videos, {} concepts", videos.len(), concepts.len());
    let of = |c: &str| -> Vec<usize> { (0..videos.len()).filter(|&i| videos[i].1.exercise == c).collect() };
    // Per representation: known right / total, taught right / total per k, known after per k,
    // unknown and known nearest distances.
    let r = REPS.len();
    let mut known = vec![(0usize, 0usize); r];
    let mut taught = vec![[(0usize, 0usize); 2]; r];
    // Teaching from every other video of the concept (leave that one out): the most examples
    // can do in this representation.
    let mut ceiling = vec![(0usize, 0usize); r];
    let mut after = vec![[(0usize, 0usize); 2]; r];
    let mut d_known = vec![Vec::new(); r];
    let mut d_unknown = vec![Vec::new(); r];
    for (ci, c) in concepts.iter().enumerate() {
        let held = of(c);
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9).wrapping_add(ci as u64));
        let (mut train, mut test) = (Vec::new(), Vec::new());
        for k in concepts.iter().filter(|k| *k != c) {
            let mut idx = of(k);
            idx.shuffle(&mut rng);
            let n_test = ((idx.len() as f64 / 3.0).round() as usize).min(idx.len().saturating_sub(1));
            test.extend_from_slice(&idx[..n_test]);
            train.extend_from_slice(&idx[n_test..]);
        }
        let known_concepts: Vec<String> = concepts.iter().filter(|k| *k != c).cloned().collect();
        let tr: Vec<(Sequence, Labels)> = train.iter().map(|&i| videos[i].clone()).collect();
        let t0 = std::time::Instant::now();
        let p = RecipeParams { committee: 1, classifier: false, vocabulary: true, seed, ..RecipeParams::default() };
        let (model, _) = train_recipe(&tr, None, &known_concepts, &p, &mut |_, _| {})?;
        let vocab = model.vocabulary().ok_or("no vocabulary")?.clone();
        eprintln!("without {c}: trained on {} videos in {:.0} s", tr.len(), t0.elapsed().as_secs_f64());
        // Summaries of every video and its mirror.
        let mut s: Vec<[Vec<Vec<f64>>; 2]> = Vec::with_capacity(videos.len());
        for (v, _) in &videos {
            s.push([summaries(&model, &vocab, v)?, summaries(&model, &vocab, &mirror(v))?]);
        }
        for rep in 0..r {
            // Centre the network representations on the training mean.
            let centre: Vec<f64> = if rep == 0 {
                vec![0.0; s[0][0][rep].len()]
            } else {
                mean_of(&train.iter().flat_map(|&i| [&s[i][0][rep], &s[i][1][rep]]).collect::<Vec<_>>())
            };
            let x = |i: usize, m: usize| -> Vec<f64> { s[i][m][rep].iter().zip(&centre).map(|(a, b)| a - b).collect() };
            let mut protos: Vec<(usize, Vec<f64>)> = Vec::new();
            for k in &known_concepts {
                let kc = concepts.iter().position(|x| x == k).unwrap();
                let rows: Vec<Vec<f64>> = train.iter().filter(|&&i| videos[i].1.exercise == *k).flat_map(|&i| [x(i, 0), x(i, 1)]).collect();
                protos.push((kc, mean_of(&rows.iter().collect::<Vec<_>>())));
            }
            let name_of = |i: usize, protos: &[(usize, Vec<f64>)]| nearest(rep, &x(i, 0), protos);
            for &i in &test {
                let (n, d) = name_of(i, &protos);
                known[rep].1 += 1;
                known[rep].0 += (concepts[n] == videos[i].1.exercise) as usize;
                d_known[rep].push(d);
            }
            for &i in &held {
                d_unknown[rep].push(name_of(i, &protos).1);
            }
            for &i in &held {
                let rows: Vec<Vec<f64>> = held.iter().filter(|&&j| j != i).flat_map(|&j| [x(j, 0), x(j, 1)]).collect();
                let mut with = protos.clone();
                with.push((ci, mean_of(&rows.iter().collect::<Vec<_>>())));
                ceiling[rep].1 += 1;
                ceiling[rep].0 += (name_of(i, &with).0 == ci) as usize;
            }
            let mut order = held.clone();
            order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed.wrapping_add(ci as u64)));
            for (ki, &kk) in [1usize, 3].iter().enumerate() {
                if order.len() <= kk {
                    continue;
                }
                for draw in 0..5.min(order.len()) {
                    let ex: Vec<usize> = (0..kk).map(|j| order[(draw * kk + j) % order.len()]).collect();
                    let rows: Vec<Vec<f64>> = ex.iter().flat_map(|&i| [x(i, 0), x(i, 1)]).collect();
                    let mut with = protos.clone();
                    with.push((ci, mean_of(&rows.iter().collect::<Vec<_>>())));
                    for &i in held.iter().filter(|i| !ex.contains(i)) {
                        taught[rep][ki].1 += 1;
                        taught[rep][ki].0 += (name_of(i, &with).0 == ci) as usize;
                    }
                    for &i in &test {
                        after[rep][ki].1 += 1;
                        after[rep][ki].0 += (concepts[name_of(i, &with).0] == videos[i].1.exercise) as usize;
                    }
                }
            }
        }
    }
    let f = |(a, b): (usize, usize)| a as f64 / b.max(1) as f64;
    for rep in 0..r {
        println!(
            "{:10} known {:.3}  teach k=1 {:.3} (known after {:.3})  k=3 {:.3} (known after {:.3})  all others {:.3}  unknown AUROC {:.3}",
            REPS[rep],
            f(known[rep]),
            f(taught[rep][0]),
            f(after[rep][0]),
            f(taught[rep][1]),
            f(after[rep][1]),
            f(ceiling[rep]),
            auroc(&d_unknown[rep], &d_known[rep])
        );
    }
    Ok(())
}
