//! Which features and space separate a concept the vocabulary was fitted without from the ones it
//! was fitted with? The open vocabulary's own cross-fitted calibration AUROC
//! ([`pmc_describe::vocab::FitSummary::auroc`]: known samples' distances with their fold of
//! videos left out, against each concept's distances to a space fitted without it) for feature
//! sets x dimensions x shrinkage, on a dataset's videos (span: first to last labelled repetition,
//! or the whole clip for Penn Action; each with its mirror, one group per video):
//! `cargo run --release -p pmc-describe --example vocab_sweep -- DATASET...` (`QUICK=1`: 24
//! dimensions, shrinkage 0.1 and 0.5 only).

use pmc_describe::classify::{restored_span_features, span_features, span_features_with};
use pmc_describe::features::{mirror, prepare};
use pmc_describe::vocab::{FitParams, Vocabulary, FEATURES};
use pmc_motion::Sequence;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    let mut seqs: Vec<(Sequence, usize, usize, String)> = Vec::new();
    for path in &paths {
        let ds = pmc_io::read_input(std::path::Path::new(path), pmc_io::Format::Auto)?;
        for it in &ds.items {
            let (a, b, name) = match (it.labels.as_ref(), &it.sequence.annotation.action) {
                (Some(l), _) if l.exercise != "mixed" && !l.cycles.is_empty() => (l.cycles[0].0, l.cycles[l.cycles.len() - 1].1, l.exercise.clone()),
                (None, Some(action)) => (0, it.sequence.num_frames(), pmc_io::pennaction::concept_name(action).to_string()),
                _ => continue,
            };
            let Ok(p) = prepare(&it.sequence) else { continue };
            let (a, b) = (a.min(p.num_frames() - 1), b.min(p.num_frames()).max(a + 1));
            seqs.push((p, a, b, name));
        }
    }
    let mut concepts: Vec<String> = seqs.iter().map(|s| s.3.clone()).collect();
    concepts.sort();
    concepts.dedup();
    eprintln!("{} videos, {} concepts", seqs.len(), concepts.len());
    type F = fn(&Sequence, usize, usize) -> Result<Vec<f32>, pmc_describe::DescribeError>;
    let sets: [(&str, F); 4] = [
        ("phase-free restored", Vocabulary::features),
        ("phase-free", |p, a, b| span_features_with(p, a, b, FEATURES)),
        ("classifier's restored", restored_span_features),
        ("classifier's", span_features),
    ];
    for (name, f) in sets {
        let mut samples = Vec::new();
        for (g, (p, a, b, c)) in seqs.iter().enumerate() {
            let k = concepts.iter().position(|x| x == c).unwrap_or(0);
            samples.push((f(p, *a, *b)?, k, g));
            samples.push((f(&mirror(p), *a, *b)?, k, g));
        }
        let quick = std::env::var("QUICK").is_ok();
        let dims_set: &[usize] = if quick { &[24] } else { &[8, 16, 24, 48] };
        for &dims in dims_set {
            for shrink in [0.1, 0.5] {
                let (_, s) = Vocabulary::fit_with(&samples, &concepts, FitParams { dims, shrink })?;
                println!("{name:24} dims {dims:2} shrink {shrink:.1}: AUROC {:.3}  known median {:.2} p95 {:.2}  other median {:.2} p05 {:.2}", s.auroc, s.known_median, s.known_p95, s.other_median, s.other_p05);
                if std::env::var("KNN").is_ok() {
                    println!("{:60} nearest-sample AUROC {:.3}", "", knn_auroc(&samples, &concepts, FitParams { dims, shrink })?);
                }
            }
        }
    }
    Ok(())
}

/// Leave one concept out, 5 folds over videos: the distance of a held-out sample to the nearest
/// training sample in the space fitted on the training samples; AUROC of known (its concept in
/// training) against unknown (its concept left out) held-out samples, lower distance = known.
fn knn_auroc(samples: &[pmc_describe::vocab::Sample], concepts: &[String], fp: FitParams) -> Result<f64, Box<dyn std::error::Error>> {
    let (mut pos, mut neg) = (Vec::new(), Vec::new());
    for c in 0..concepts.len() {
        for fold in 0..5 {
            let train: Vec<pmc_describe::vocab::Sample> = samples
                .iter()
                .filter(|s| s.1 != c && s.2 % 5 != fold)
                .map(|s| (s.0.clone(), if s.1 > c { s.1 - 1 } else { s.1 }, s.2))
                .collect();
            let names: Vec<String> = concepts.iter().enumerate().filter(|(k, _)| *k != c).map(|(_, n)| n.clone()).collect();
            let Ok((v, _)) = Vocabulary::fit_with(&train, &names, fp) else { continue };
            let bank: Vec<Vec<f64>> = train.iter().map(|s| v.embed(&s.0)).collect::<Result<_, _>>()?;
            for s in samples.iter().filter(|s| s.2 % 5 == fold) {
                let e = v.embed(&s.0)?;
                let d = bank.iter().map(|b| b.iter().zip(&e).map(|(x, y)| (x - y).powi(2)).sum::<f64>()).fold(f64::INFINITY, f64::min);
                if s.1 == c { neg.push(-d) } else { pos.push(-d) }
            }
        }
    }
    Ok(pmc_describe::vocab::auroc(&pos, &neg))
}
