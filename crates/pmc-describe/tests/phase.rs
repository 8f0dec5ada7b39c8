//! The learnt phase counter (release mode): it learns to count simulated repetitions of two
//! exercises it is never told apart, is deterministic per seed, and survives a save / load.

use pmc_describe::features;
use pmc_describe::model::{Context, InputKind, Model, ModelConfig};
use pmc_describe::phase::{phase_count, train_phase, PhaseConfig};
use pmc_sim::{simulate_dataset, SimConfig};

fn prepared(n: usize, seed: u64) -> Vec<(pmc_motion::Sequence, pmc_motion::Labels)> {
    let cfg = SimConfig {
        exercises: vec!["jump_jack".into(), "squat".into()],
        reps: [2, 8],
        rep_seconds: [0.8, 1.6],
        multi_fraction: 0.0,
        ..SimConfig::default()
    };
    let ds = simulate_dataset(n, &cfg, seed).unwrap();
    ds.items.iter().map(|it| (features::prepare(&it.sequence).unwrap(), it.labels.clone().unwrap())).collect()
}

fn small() -> PhaseConfig {
    PhaseConfig { hidden: 32, epochs: 15, ..PhaseConfig::default() }
}

#[test]
fn phase_counter_learns_to_count_and_round_trips_through_a_saved_model() {
    let train = prepared(16, 11);
    let test = prepared(8, 12);
    let data: Vec<(&pmc_motion::Sequence, &[(usize, usize)])> = train.iter().map(|(s, l)| (s, l.cycles.as_slice())).collect();
    let ph = train_phase(&data, &small(), &mut |_, _| {}).unwrap();
    let mut err = 0.0;
    for (s, l) in &test {
        let p = ph.predict(s).unwrap();
        assert_eq!(p.len(), s.num_frames());
        let (_, _, total) = phase_count(&p, 0, p.len(), ph.config.threshold);
        err += (total.round() - l.count as f64).abs() / l.count as f64;
    }
    let mae = err / test.len() as f64;
    assert!(mae <= 0.2, "simulated phase-count MAE {mae:.3}");

    // Same seed, same weights: identical predictions.
    let again = train_phase(&data, &small(), &mut |_, _| {}).unwrap();
    assert_eq!(again.predict(&test[0].0).unwrap(), ph.predict(&test[0].0).unwrap());

    // Attached to a description model, saved and loaded back: the same predictions.
    let norm = features::FeatureNorm { mean: vec![0.0; features::DIM], std: vec![1.0; features::DIM] };
    let cfg = ModelConfig::new(vec!["jump_jack".into(), "squat".into()], 3, 8, Context::Conv, InputKind::Primitives, norm)
        .with_extract(&pmc_primitives::ExtractParams::default());
    let model = Model::init(cfg, 0).unwrap().with_phase(ph);
    let dir = std::env::temp_dir().join(format!("pmc_phase_test_{}", std::process::id()));
    model.save_dir(&dir).unwrap();
    let back = Model::load_dir(&dir).unwrap();
    let a = model.phase().unwrap().predict(&test[1].0).unwrap();
    let b = back.phase().unwrap().predict(&test[1].0).unwrap();
    assert_eq!(a, b);
    // A config that promises a phase counter its weights lack is refused with a clear error.
    let cfg_text = std::fs::read_to_string(dir.join("config.json")).unwrap();
    let plain = Model::init(back.config.clone().tap_no_phase(), 0).unwrap();
    plain.save_dir(&dir).unwrap();
    let e = Model::from_bytes(&cfg_text, &std::fs::read(dir.join("model.safetensors")).unwrap()).err().unwrap();
    assert!(e.to_string().contains("phase."), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

trait NoPhase {
    fn tap_no_phase(self) -> Self;
}

impl NoPhase for ModelConfig {
    fn tap_no_phase(mut self) -> Self {
        self.phase = None;
        self
    }
}
