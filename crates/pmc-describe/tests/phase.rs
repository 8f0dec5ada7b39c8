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

    // The phase step of the refinement: a one-block description that found 1 repetition of a
    // many-repetition sequence takes the mean of its count and the phase count of the whole
    // sequence; with the step off (weight 0) it keeps its count.
    let (s, l) = test.iter().max_by_key(|(_, l)| l.count).unwrap();
    assert!(l.count >= 4, "test sequence with {} repetitions", l.count);
    let p = ph.predict(s).unwrap();
    let (_, _, total) = phase_count(&p, 0, p.len(), ph.config.threshold);
    let rep = pmc_describe::pipeline::Repetition { start_frame: 0, end_frame: s.num_frames() / 3, score: 0.9 };
    let block = pmc_describe::pipeline::Block { concept: "squat".into(), count: 1, start_frame: 0, end_frame: s.num_frames() / 3, repetitions: vec![rep] };
    let desc = pmc_describe::pipeline::Description { name: "t".into(), num_frames: s.num_frames(), program: vec![block] };
    let norm0 = features::FeatureNorm { mean: vec![0.0; features::DIM], std: vec![1.0; features::DIM] };
    let cfg0 = ModelConfig::new(vec!["jump_jack".into(), "squat".into()], 3, 8, Context::Conv, InputKind::Primitives, norm0)
        .with_extract(&pmc_primitives::ExtractParams::default());
    let with_phase = Model::init(cfg0, 0).unwrap().with_phase(ph.snapshot().unwrap());
    // Peak replacement and growth off, so only the phase step can change the count.
    let rp = pmc_describe::refine::RefineParams { factor: 1e9, grow_amplitude: 0.0, ..Default::default() };
    let out = pmc_describe::refine::refine_counts(&with_phase, &[], s, desc.clone(), &rp).unwrap();
    let want = ((1.0 + total) / 2.0).round() as usize;
    assert!(want >= 2, "phase total {total:.2}");
    assert_eq!(out.program[0].count, want, "phase total {total:.2}");
    assert_eq!(out.program[0].repetitions.len(), want);
    assert!(out.program[0].repetitions.windows(2).all(|w| w[0].end_frame == w[1].start_frame));
    let off = pmc_describe::refine::RefineParams { phase_weight: 0.0, ..rp.clone() };
    assert_eq!(pmc_describe::refine::refine_counts(&with_phase, &[], s, desc.clone(), &off).unwrap().program[0].count, 1);

    // Raise-only (the default): the under-count is raised either way, but an over-count (3x the
    // phase count) is lowered only without it.
    let raise = pmc_describe::refine::RefineParams { phase_raise_only: true, ..rp.clone() };
    assert_eq!(pmc_describe::refine::refine_counts(&with_phase, &[], s, desc.clone(), &raise).unwrap().program[0].count, want);
    let big = (3.0 * total).round() as usize;
    let reps: Vec<_> = (0..big).map(|k| pmc_describe::pipeline::Repetition { start_frame: k * s.num_frames() / big, end_frame: (k + 1) * s.num_frames() / big, score: 0.9 }).collect();
    let over = pmc_describe::pipeline::Description {
        program: vec![pmc_describe::pipeline::Block { concept: "squat".into(), count: big, start_frame: 0, end_frame: s.num_frames(), repetitions: reps }],
        ..desc.clone()
    };
    let lowers = pmc_describe::refine::RefineParams { phase_raise_only: false, ..rp.clone() };
    assert_eq!(pmc_describe::refine::refine_counts(&with_phase, &[], s, desc.clone(), &lowers).unwrap().program[0].count, want);
    let lowered = pmc_describe::refine::refine_counts(&with_phase, &[], s, over.clone(), &lowers).unwrap();
    assert_eq!(lowered.program[0].count, ((big as f64 + total) / 2.0).round() as usize, "phase total {total:.2}, count {big}");
    assert_eq!(pmc_describe::refine::refine_counts(&with_phase, &[], s, over.clone(), &raise).unwrap(), over);

    // An empty description of a sequence the peak check rejects (min_count out of reach) stays
    // empty, unless `phase_fill_empty`: then one block of the phase count, of a model concept.
    let units = features::primitive_units(s, &pmc_primitives::ExtractParams::default()).unwrap();
    let empty = pmc_describe::pipeline::Description { program: Vec::new(), ..desc.clone() };
    let strict = pmc_describe::refine::RefineParams { min_count: usize::MAX, ..rp.clone() };
    assert!(pmc_describe::refine::refine_counts(&with_phase, &units, s, empty.clone(), &strict).unwrap().program.is_empty());
    let fill = pmc_describe::refine::RefineParams { phase_fill_empty: true, ..strict };
    let filled = pmc_describe::refine::refine_counts(&with_phase, &units, s, empty.clone(), &fill).unwrap();
    assert_eq!(filled.program.len(), 1);
    assert_eq!(filled.program[0].count, total.round() as usize);
    assert_eq!(filled.program[0].repetitions.len(), filled.program[0].count);
    assert!(["jump_jack", "squat"].contains(&filled.program[0].concept.as_str()));
    // Without a phase counter there is nothing to fill from.
    assert!(pmc_describe::refine::refine_counts(&Model::init(with_phase.config.clone().tap_no_phase(), 0).unwrap(), &units, s, empty, &fill).unwrap().program.is_empty());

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
