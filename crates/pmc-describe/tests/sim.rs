//! End to end on simulated data (release mode): the recipe (real primitive extraction,
//! augmentation, CTC training) learns to count and name two exercises from simulated videos, and
//! describes held-out single- and multi-exercise sequences.

use pmc_describe::model::Context;
use pmc_describe::recipe::{train_recipe, Augment, RecipeParams};
use pmc_describe::train::TrainParams;
use pmc_describe::metrics::majority;
use pmc_describe::{features, Describer};
use pmc_sim::{simulate_dataset, SimConfig};

fn prepared(n: usize, multi: f64, seed: u64) -> Vec<(pmc_motion::Sequence, pmc_motion::Labels)> {
    let cfg = SimConfig {
        exercises: vec!["jump_jack".into(), "squat".into()],
        reps: [2, 6],
        rep_seconds: [0.8, 1.6],
        multi_fraction: multi,
        blocks: [2, 2],
        ..SimConfig::default()
    };
    let ds = simulate_dataset(n, &cfg, seed).unwrap();
    ds.items.iter().map(|it| (features::prepare(&it.sequence).unwrap(), it.labels.clone().unwrap())).collect()
}

#[test]
fn recipe_learns_to_count_simulated_exercises() {
    let train = prepared(24, 0.0, 1);
    let test = prepared(12, 0.5, 2);
    let concepts = vec!["jump_jack".to_string(), "squat".to_string()];
    let p = RecipeParams {
        ws: 5,
        hidden: 32,
        context: Context::Attention,
        augment: Augment { stretches: vec![0.8, 1.25], mirror: true, crops_per_video: 3, mixes: 20, ..Augment::default() },
        train: TrainParams { max_epochs: 25, patience: 8, lr: 3e-3, dropout: 0.1, feature_noise: 0.05, select_by_ned: true, ..TrainParams::default() },
        ..RecipeParams::default()
    };
    let (model, _) = train_recipe(&train, None, &concepts, &p, &mut |_, _| {}).unwrap();
    // The model carries the extraction parameters it was trained with.
    assert_eq!(model.config.extract_params().unwrap(), p.extract);
    let (mut err, mut exact, mut right_ex) = (0.0, 0, 0);
    for (s, l) in &test {
        let d = Describer::new(&model).decode(&model.units(s).unwrap(), "t", s.num_frames()).unwrap();
        let toks = d.tokens();
        err += (toks.len() as f64 - l.count as f64).abs() / l.count as f64;
        exact += usize::from(toks == l.cycle_types);
        right_ex += usize::from(majority(&toks) == majority(&l.cycle_types));
        for b in &d.program {
            assert!(b.start_frame < b.end_frame && b.end_frame <= s.num_frames());
        }
    }
    let mae = err / test.len() as f64;
    assert!(mae <= 0.25, "simulated counting MAE {mae:.3}");
    assert!(right_ex >= 10, "majority exercise right on {right_ex}/12");
    assert!(exact >= 5, "exact transcripts {exact}/12");
}

#[test]
fn extra_training_videos_are_fitted_on_but_never_validated_or_normalised_on() {
    let real = prepared(8, 0.0, 4);
    let concepts = vec!["jump_jack".to_string(), "squat".to_string()];
    let p = RecipeParams {
        ws: 3,
        hidden: 8,
        augment: Augment::none(),
        phase: None,
        train: TrainParams { max_epochs: 2, patience: 2, ..TrainParams::default() },
        ..RecipeParams::default()
    };
    let (plain, rep0) = train_recipe(&real, None, &concepts, &p, &mut |_, _| {}).unwrap();
    // Extra videos (other simulated ones): fitted on, but the normalisation must not move.
    let mut extra = prepared(3, 0.0, 5);
    for (s, _) in &mut extra {
        s.source.name = format!("extra {}", s.source.name);
    }
    let mut all = real.clone();
    all.extend(extra.iter().cloned());
    let pe = RecipeParams { train_only: extra.len(), ..p.clone() };
    let (with, rep) = train_recipe(&all, None, &concepts, &pe, &mut |_, _| {}).unwrap();
    assert_eq!((rep.extra_videos, rep.train_videos, rep.val_videos), (3, rep0.train_videos, rep0.val_videos));
    assert_eq!(with.config.norm, plain.config.norm, "normalisation from the real fitting videos only");
    // The last extra video for early stopping instead: one fewer fitted on, same real split.
    let pv = RecipeParams { train_only: extra.len(), val_extra: 1, ..p.clone() };
    let (_, rep) = train_recipe(&all, None, &concepts, &pv, &mut |_, _| {}).unwrap();
    assert_eq!((rep.extra_videos, rep.extra_val_videos, rep.val_videos), (2, 1, rep0.val_videos));
    let pv = RecipeParams { train_only: 1, val_extra: 2, ..p.clone() };
    assert!(train_recipe(&all, None, &concepts, &pv, &mut |_, _| {}).is_err());
    // Fewer than 2 real videos is an error, whatever the extras.
    let pe = RecipeParams { train_only: all.len() - 1, ..p };
    let e = train_recipe(&all, None, &concepts, &pe, &mut |_, _| {}).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("2 labelled real videos"), "{e}");
}
