//! Which input representation the describer should read Penn Action's real bodies in, measured:
//! the describer's recipe (one model, clip labels only: "one or more repetitions of c") trained
//! and cross-validated on Penn Action's training clips (5 folds by clip, stratified by action),
//! its top-1 action (the concept with most repetitions in a clip's program) over the 15 actions
//! and over the six RepCount exercises, with two preparations of the keypoints:
//!
//! * `per_frame`: the common preprocessing ([`features::prepare`]: every frame min-max normalised
//!   per axis, as RepCount's keypoints were upstream, then the canonical frame);
//! * `body`: the same without the per-frame normalisation (the canonical frame alone: one scale
//!   and offset per clip, so true proportions and vertical travel).
//!
//! ```sh
//! RAYON_NUM_THREADS=1 cargo run --release -p pmc-describe --example penn_representation -- ../shared/data/penn_action [SEED [HIDDEN [WS [PREPS]]]]
//! ```
//!
//! HIDDEN and WS default to the recipe's (48, 9); PREPS is `per_frame,body` by default.

use pmc_describe::metrics::majority;
use pmc_describe::recipe::{train_recipe, RecipeParams};
use pmc_describe::train::TrainParams;
use pmc_describe::{features, Describer};
use pmc_motion::{preprocess, Labels, Sequence};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn body_space(s: &Sequence) -> Sequence {
    let s = s.to_layout(features::LAYOUT).unwrap();
    let s = preprocess::interpolate_missing(&s).unwrap();
    preprocess::to_canonical(&s).unwrap().0
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let root = args.get(1).expect("usage: penn_representation PENN_DIR [SEED]");
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let hidden: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(RecipeParams::default().hidden);
    let ws: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(RecipeParams::default().ws);
    let preps: Vec<String> = args.get(5).map_or(vec!["per_frame".into(), "body".into()], |s| s.split(',').map(String::from).collect());
    let ds = pmc_io::read_pennaction_dir(std::path::Path::new(root)).unwrap();
    let shared: Vec<&str> = pmc_io::pennaction::SHARED_WITH_REPCOUNT.iter().map(|(_, c)| *c).collect();
    let raw: Vec<(&Sequence, String)> = ds
        .items
        .iter()
        .map(|it| (&it.sequence, pmc_io::pennaction::concept_name(it.sequence.annotation.action.as_deref().unwrap()).to_string()))
        .collect();
    let mut concepts: Vec<String> = raw.iter().map(|r| r.1.clone()).collect();
    concepts.sort();
    concepts.dedup();
    // Folds: each action's clips shuffled, dealt in turn.
    let folds = 5;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x57a7);
    let mut fold_of = vec![0usize; raw.len()];
    let mut next = 0;
    for c in &concepts {
        let mut idx: Vec<usize> = (0..raw.len()).filter(|&i| &raw[i].1 == c).collect();
        idx.shuffle(&mut rng);
        for i in idx {
            fold_of[i] = next % folds;
            next += 1;
        }
    }
    println!("{} clips, {} actions, {folds} folds, seed {seed}, hidden {hidden}, ws {ws}", raw.len(), concepts.len());
    let all_preps = [("per_frame", features::prepare as fn(&Sequence) -> _), ("body", |s: &Sequence| Ok(body_space(s)))];
    for (name, prep) in all_preps.into_iter().filter(|(n, _)| preps.iter().any(|p| p == n)) {
        let t0 = std::time::Instant::now();
        let videos: Vec<(Sequence, Labels)> =
            raw.iter().map(|(s, c)| (prep(s).unwrap(), Labels { exercise: c.clone(), ..Default::default() })).collect();
        let mut pairs: Vec<(String, String)> = Vec::new();
        for fold in 0..folds {
            let tr: Vec<(Sequence, Labels)> = (0..videos.len()).filter(|&i| fold_of[i] != fold).map(|i| videos[i].clone()).collect();
            let p = RecipeParams {
                hidden,
                ws,
                clip_labelled: tr.len(),
                seed: seed + fold as u64,
                train: TrainParams { seed: seed + fold as u64, dropout: 0.2, weight_decay: 0.05, feature_noise: 0.05, select_by_ned: true, patience: 10, ..TrainParams::default() },
                ..RecipeParams::default()
            };
            let (model, _) = train_recipe(&tr, None, &concepts, &p, &mut |_, _| {}).unwrap();
            let d = Describer::new(&model);
            for i in (0..videos.len()).filter(|&i| fold_of[i] == fold) {
                let desc = d.describe_prepared(&videos[i].0).unwrap();
                pairs.push((videos[i].1.exercise.clone(), majority(&desc.tokens()).unwrap_or_else(|| "nothing".into())));
            }
            eprintln!("{name} fold {fold} done, {:.0} s", t0.elapsed().as_secs_f64());
        }
        let acc = |f: &dyn Fn(&str) -> bool| {
            let sel: Vec<_> = pairs.iter().filter(|p| f(&p.0)).collect();
            sel.iter().filter(|p| p.0 == p.1).count() as f64 / sel.len().max(1) as f64
        };
        println!(
            "{name:<10} top-1 15 actions {:.3}  six RepCount exercises {:.3}  empty {}  ({:.0} s)",
            acc(&|_| true),
            acc(&|c| shared.contains(&c)),
            pairs.iter().filter(|p| p.1 == "nothing").count(),
            t0.elapsed().as_secs_f64()
        );
        for c in &concepts {
            print!("  {c} {:.2}", acc(&|x| x == c));
        }
        println!();
    }
}
