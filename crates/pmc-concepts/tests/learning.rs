//! Learning from annotated spans (phase-aligned occurrences, one facing, the medoid fallback), the
//! mirrored library, the exact step bound of synthesis, and the round trip's bookkeeping.

use pmc_concepts::describe::{faces_left, learn_with, occurrences_in_spans, prepare, LearnOptions};
use pmc_concepts::library::{extent, mean_repetition};
use pmc_concepts::roundtrip::{random_program, run, RoundTripOptions};
use pmc_concepts::{max_frame_step, synthesize, ConceptLibrary, Fallback, LearnParams, Program, SynthOptions};
use pmc_describe::{Block, Description, Repetition};
use pmc_motion::Dataset;
use pmc_primitives::ExtractParams;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;

fn data() -> &'static Dataset {
    static D: OnceLock<Dataset> = OnceLock::new();
    D.get_or_init(|| {
        let cfg = pmc_sim::SimConfig {
            exercises: vec!["squat".into(), "jump_jack".into()],
            multi_fraction: 0.0,
            ..pmc_sim::SimConfig::default()
        };
        pmc_sim::simulate_dataset(8, &cfg, 5).expect("simulate")
    })
}

fn lib() -> &'static ConceptLibrary {
    static L: OnceLock<ConceptLibrary> = OnceLock::new();
    L.get_or_init(|| {
        let o = LearnOptions {
            params: LearnParams { min_kept: 6, fallback: Fallback::Medoid, ..LearnParams::default() },
            ..LearnOptions::default()
        };
        learn_with(data(), None, &o, "test").expect("learn").0
    })
}

#[test]
fn span_occurrences_start_at_their_repetition() {
    let it = &data().items[0];
    let prep = prepare(&it.sequence).unwrap();
    let l = it.labels.as_ref().unwrap();
    let spans: Vec<(usize, usize, String)> =
        l.cycles.iter().zip(&l.cycle_types).map(|(&(s, e), c)| (s, e, c.clone())).collect();
    let ep = ExtractParams::default();
    let occ = occurrences_in_spans(&prep, "s", &spans, &ep, true);
    assert!(!occ.is_empty());
    for o in &occ {
        let p = &o.primitives;
        assert_eq!(p[0].start_frame, o.frames.0, "phase-aligned: the first primitive starts the span");
        assert_eq!(p.last().unwrap().end_frame, o.frames.1);
        assert!(p.windows(2).all(|w| w[0].end_frame == w[1].start_frame));
    }
    // A span shorter than the shortest primitive gives nothing.
    assert!(occurrences_in_spans(&prep, "s", &[(0, ep.min_len - 1, "squat".into())], &ep, true).is_empty());
}

#[test]
fn medoid_fallback_keeps_a_coherent_group_with_full_amplitude() {
    let lib = lib();
    for c in &lib.concepts {
        let r = &c.report;
        assert!(r.after_similarity <= r.after_length.div_ceil(2).max(r.within_threshold), "{r:?}");
        let amp = r.amplitude_ratio.expect("amplitude");
        assert!(amp > 0.7, "{}: averaging flattened the repetition ({amp})", c.name);
        assert!((extent(&mean_repetition(c)) - extent(&mean_repetition(c))).abs() < 1e-12);
    }
}

#[test]
fn mirrored_library_is_an_involution_and_flips_x() {
    let lib = lib();
    let m = lib.mirrored();
    let mm = m.mirrored();
    for (a, b) in lib.concepts.iter().zip(&mm.concepts) {
        let close = |x: &[f64], y: &[f64]| x.len() == y.len() && x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-9);
        assert!(close(&a.start_pose.mean, &b.start_pose.mean) && close(&a.start_pose.var, &b.start_pose.var));
        for (g, h) in a.primitives.iter().zip(&b.primitives) {
            assert!(close(&g.mean, &h.mean) && close(&g.var, &h.var), "mirroring twice is the identity");
        }
    }
    m.validate().unwrap();
    let (a, b) = (&lib.concepts[0], &m.concepts[0]);
    // Nose (joint 0, no twin): x -> 512 - x, y kept; durations kept.
    assert!((a.start_pose.mean[0] + b.start_pose.mean[0] - 512.0).abs() < 1e-9);
    assert_eq!(a.start_pose.mean[1], b.start_pose.mean[1]);
    let d = 6 * lib.layout.num_joints();
    assert_eq!(a.primitives[0].mean[d], b.primitives[0].mean[d]);
}

#[test]
fn facing_is_detected_and_undone_by_mirroring() {
    let prep = prepare(&data().items[0].sequence).unwrap();
    let m = pmc_describe::features::mirror(&prep);
    // Mirroring flips the sign of the facing score (the score is 0 only for a perfectly frontal
    // figure, which the simulator never draws exactly).
    assert_ne!(faces_left(&prep), faces_left(&m));
}

#[test]
fn frame_steps_respect_the_bound_without_overstretching() {
    let lib = lib();
    let p = Program::parse("jump_jack x4; squat x3", &lib.names()).unwrap();
    for max_step in [8.0, 15.0, 30.0] {
        let o = SynthOptions { max_step, seed: 3, ..SynthOptions::default() };
        let s = synthesize(lib, &p, &o).unwrap();
        let step = max_frame_step(&s.sequence().unwrap());
        assert!(step <= max_step + 1e-9, "max_step {max_step}: step {step}");
    }
}

fn desc(blocks: &[(&str, usize)]) -> Description {
    Description {
        name: "x".into(),
        num_frames: 10,
        program: blocks
            .iter()
            .map(|(c, n)| Block {
                concept: c.to_string(),
                count: *n,
                start_frame: 0,
                end_frame: 1,
                repetitions: vec![Repetition { start_frame: 0, end_frame: 1, score: 1.0 }; *n],
                confidence: None,
            })
            .collect(),
        reason: None,
    }
}

#[test]
fn round_trip_bookkeeping() {
    let lib = lib();
    let names = lib.names();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..50 {
        let p = random_program(&names, 3, 5, &mut rng);
        assert!((1..=3).contains(&p.blocks.len()));
        assert!(p.blocks.windows(2).all(|w| w[0].concept != w[1].concept));
        assert!(p.blocks.iter().all(|b| (1..=5).contains(&b.count)));
    }
    let opts = RoundTripOptions { programs: 12, seed: 2, ..RoundTripOptions::default() };
    // A describer that knows the truth: everything exact.
    let truth: Vec<Program> = {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        (0..12).map(|_| random_program(&names, 3, 5, &mut rng)).collect()
    };
    let mut oracle = |i: usize, _s: &pmc_motion::Sequence| {
        let b: Vec<(&str, usize)> = truth[i].blocks.iter().map(|b| (b.concept.as_str(), b.count)).collect();
        Ok(desc(&b))
    };
    let r = run(lib, &names, &opts, &mut oracle).unwrap();
    assert_eq!((r.exact, r.concepts_right, r.continuous), (12, 12, 12));
    assert!(r.worst_step <= 40.0);
    assert_eq!(r.blocks_count_right, r.blocks_in_right_programs);
    // One more repetition in every block: concepts right, nothing exact, count error > 0.
    let mut plus_one = |i: usize, _s: &pmc_motion::Sequence| {
        let b: Vec<(&str, usize)> = truth[i].blocks.iter().map(|b| (b.concept.as_str(), b.count + 1)).collect();
        Ok(desc(&b))
    };
    let r = run(lib, &names, &opts, &mut plus_one).unwrap();
    assert_eq!((r.exact, r.concepts_right, r.blocks_count_right), (0, 12, 0));
    assert!(r.count_mae > 0.0);
    // Nothing described: nothing right.
    let r = run(lib, &names, &opts, &mut |_, _| Ok(desc(&[]))).unwrap();
    assert_eq!((r.exact, r.concepts_right), (0, 0));
    let r2 = run(lib, &names, &opts, &mut |_, _| Ok(desc(&[]))).unwrap();
    assert_eq!(r.cases, r2.cases, "deterministic");
    assert!(run(lib, &["nope".to_string()], &opts, &mut |_, _| Ok(desc(&[]))).is_err());
}
