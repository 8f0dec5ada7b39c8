//! Concepts learnt from real bodies (keypoints in pixels) keep their proportions and vertical
//! travel; clips labelled with an action only are learnt from the model's descriptions.

use pmc_concepts::describe::{active_span, has_real_body, learn_with, prepare_body, LearnOptions};
use pmc_concepts::{synthesize, ConceptSpace, Fallback, LearnParams, Program, SynthOptions};
use pmc_motion::{Dataset, Item, Labels, Sequence};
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

fn opts(body_space: bool) -> LearnOptions {
    LearnOptions { params: LearnParams { min_kept: 6, fallback: Fallback::Medoid, groups: 1, ..LearnParams::default() }, body_space, ..LearnOptions::default() }
}

/// Vertical travel of the mid-hip over the median nose-to-mid-ankle distance.
fn hip_travel(s: &Sequence) -> f64 {
    let mid = |a: [f64; 2], b: [f64; 2]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    let hips: Vec<f64> = (0..s.num_frames()).map(|t| mid(s.get(t, 7), s.get(t, 8))[1]).collect();
    let mut h: Vec<f64> = (0..s.num_frames())
        .map(|t| {
            let (n, a) = (s.get(t, 0), mid(s.get(t, 11), s.get(t, 12)));
            ((n[0] - a[0]).powi(2) + (n[1] - a[1]).powi(2)).sqrt()
        })
        .collect();
    h.sort_by(|a, b| a.total_cmp(b));
    (hips.iter().cloned().fold(f64::MIN, f64::max) - hips.iter().cloned().fold(f64::MAX, f64::min)) / h[h.len() / 2]
}

fn squat_travel(lib: &pmc_concepts::ConceptLibrary) -> f64 {
    let p = Program::parse("squat x2", &lib.names()).unwrap();
    let s = synthesize(lib, &p, &SynthOptions { cov_f: 0.0, ..SynthOptions::default() }).unwrap();
    hip_travel(&s.sequence().unwrap())
}

#[test]
fn real_bodies_keep_the_squat_depth() {
    assert!(has_real_body(&data().items[0].sequence));
    let real: Vec<f64> = data()
        .items
        .iter()
        .filter(|it| it.labels.as_ref().is_some_and(|l| l.exercise == "squat"))
        .map(|it| hip_travel(&prepare_body(&it.sequence).unwrap()))
        .collect();
    let norm = learn_with(data(), None, &opts(false), "test").unwrap().0;
    let body = learn_with(data(), None, &opts(true), "test").unwrap().0;
    assert!(norm.concepts.iter().all(|c| c.space == ConceptSpace::Normalised));
    assert!(body.concepts.iter().all(|c| c.space == ConceptSpace::Body));
    assert_eq!(norm.names(), body.names());
    let (tn, tb) = (squat_travel(&norm), squat_travel(&body));
    let lo = real.iter().cloned().fold(f64::MAX, f64::min);
    let hi = real.iter().cloned().fold(f64::MIN, f64::max);
    eprintln!("squat hip travel: real {lo:.3}-{hi:.3}, body-space library {tb:.3}, normalised {tn:.3}");
    assert!(tb >= 0.8 * lo && tb <= 1.2 * hi, "body-space squat travel {tb} outside the real {lo}-{hi}");
    assert!((tb - tn).abs() > 0.01, "the spaces should differ: {tb} vs {tn}");
    // The library round-trips through JSON with its space.
    let back = pmc_concepts::ConceptLibrary::from_json(&body.to_json()).unwrap();
    assert!(back.concepts.iter().all(|c| c.space == ConceptSpace::Body));
}

#[test]
fn movement_follows_the_start_pose_in_the_body_space_only() {
    let o = |body_space| LearnOptions {
        params: LearnParams { min_kept: 10, fallback: Fallback::Medoid, groups: 1, ..LearnParams::default() },
        body_space,
        ..LearnOptions::default()
    };
    let norm = learn_with(data(), None, &o(false), "test").unwrap().0;
    let body = learn_with(data(), None, &o(true), "test").unwrap().0;
    assert!(norm.concepts.iter().all(|c| c.follow.is_none()));
    assert!(body.concepts.iter().all(|c| c.follow.is_some()), "{:?}", body.concepts.iter().map(|c| c.report.after_similarity).collect::<Vec<_>>());
    // With no stored start poses there is nothing to follow.
    let none = LearnOptions { params: LearnParams { start_poses: pmc_concepts::StartPoses::None, ..o(true).params }, ..o(true) };
    assert!(learn_with(data(), None, &none, "test").unwrap().0.concepts.iter().all(|c| c.follow.is_none()));
    // Synthesis uses the lines: a block started on a real body moves otherwise than the group's
    // mean movement would take it (same seeds, the lines removed).
    let back = pmc_concepts::ConceptLibrary::from_json(&body.to_json()).unwrap();
    assert_eq!(back, body);
    let mut plain = body.clone();
    plain.concepts.iter_mut().for_each(|c| c.follow = None);
    let p = Program::parse("squat x1", &body.names()).unwrap();
    let frames = |lib: &pmc_concepts::ConceptLibrary, seed: u64| {
        synthesize(lib, &p, &SynthOptions { cov_f: 0.0, seed, ..SynthOptions::default() }).unwrap().sequence().unwrap().positions().to_vec()
    };
    let differ = (0..6).filter(|&seed| frames(&body, seed) != frames(&plain, seed)).count();
    assert!(differ >= 3, "the lines changed {differ} of 6 blocks");
}

#[test]
fn clips_without_repetitions_are_learnt_from_the_models_descriptions() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default");
    let model = pmc_describe::Model::load_dir(&root).unwrap();
    // The simulated videos as clips: an action label and no repetitions.
    let clips = Dataset {
        items: data()
            .items
            .iter()
            .map(|it| Item { sequence: it.sequence.clone(), labels: Some(Labels { exercise: it.labels.as_ref().unwrap().exercise.clone(), ..Default::default() }) })
            .collect(),
    };
    let o = LearnOptions { extract: model.config.extract_params().unwrap(), ..opts(true) };
    let (lib, log) = learn_with(&clips, Some(&model), &o, "test").unwrap();
    assert_eq!(log.annotated, 0);
    assert!(log.aligned > 0);
    // The bundled model (trained on RepCount) reads most simulated jumping jacks and few of the
    // simulated squats as such; a clip it reads as something else gives nothing, with a reason.
    assert!(lib.names().contains(&"jump_jack".to_string()), "{:?} {:?}", lib.names(), log.skipped);
    assert!(log.skipped.iter().all(|s| s.contains("not described as")), "{:?}", log.skipped);
    assert!(lib.concepts.iter().all(|c| c.space == ConceptSpace::Body && c.report.source == "aligned"));
    // Without a model such clips are skipped, each with its reason.
    let e = learn_with(&clips, None, &o, "test").unwrap_err().to_string();
    assert!(e.contains("no labelled sequence with repetitions"), "{e}");
}

#[test]
fn the_active_span_leaves_out_still_ends() {
    let s = &data().items[0].sequence;
    let p = prepare_body(s).unwrap();
    // Hold the first and last frames for 20 frames each.
    let n = p.num_frames();
    let mut held = p.slice(0, 1);
    for _ in 1..20 {
        held.concat(&p.slice(0, 1)).unwrap();
    }
    held.concat(&p).unwrap();
    for _ in 0..20 {
        held.concat(&p.slice(n - 1, n)).unwrap();
    }
    let (a, b) = active_span(&held);
    assert!(a >= 15 && a <= 25, "start {a}");
    assert!(b + 15 <= held.num_frames() && b + 25 >= held.num_frames(), "end {b} of {}", held.num_frames());
}

#[test]
fn clip_spans_are_the_repetitions_described_as_the_action() {
    use pmc_concepts::describe::{clip_spans, faces_left, prepare_for_learning, spans};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default");
    let model = pmc_describe::Model::load_dir(&root).unwrap();
    let mut seen_lone = false;
    for it in &data().items {
        let action = &it.labels.as_ref().unwrap().exercise;
        let (prep, flipped) = prepare_for_learning(&it.sequence, true, true).unwrap();
        // Body space, facing right; mirroring is reported.
        assert_eq!(prep.space, pmc_motion::CoordSpace::Canonical);
        assert!(!faces_left(&prep));
        let (plain, never) = prepare_for_learning(&it.sequence, true, false).unwrap();
        assert!(!never);
        assert_eq!(flipped, faces_left(&plain));
        let sp = clip_spans(&model, &it.sequence, &prep, action).unwrap();
        let described: Vec<(usize, usize, String)> =
            spans(&pmc_describe::Describer::new(&model).describe(&it.sequence).unwrap()).into_iter().filter(|s| &s.2 == action).collect();
        assert!(sp.iter().all(|s| &s.2 == action));
        match described.len() {
            // A lone repetition becomes the clip's active span.
            1 => {
                seen_lone = true;
                assert_eq!(sp.len(), 1);
                assert_eq!((sp[0].0, sp[0].1), active_span(&prep));
            }
            _ => assert_eq!(sp, described),
        }
    }
    eprintln!("a lone repetition seen: {seen_lone}");
}
