//! Synthesis and editing on a library learnt from simulated exercise data (exact labels), and, when
//! `../shared/data` is present, on the real RepCount sequences.

use pmc_concepts::describe::{description_from_labels, learn_with, prepare, primitives, LearnOptions};
use pmc_concepts::edit::{parse_ops, EditOp, Item, Timeline};
use pmc_concepts::{max_frame_step, synthesize, ConceptLibrary, Program, SynthOptions};
use pmc_motion::{Dataset, Labels, Sequence};
use pmc_primitives::ConcreteProgram;
use std::path::PathBuf;
use std::sync::OnceLock;

const MAX_STEP: f64 = 40.0;

fn sim_data() -> &'static Dataset {
    static D: OnceLock<Dataset> = OnceLock::new();
    D.get_or_init(|| {
        let cfg = pmc_sim::SimConfig {
            exercises: vec!["squat".into(), "jump_jack".into(), "push_up".into()],
            multi_fraction: 0.0,
            ..pmc_sim::SimConfig::default()
        };
        pmc_sim::simulate_dataset(12, &cfg, 3).expect("simulate")
    })
}

fn sim_lib() -> &'static ConceptLibrary {
    static L: OnceLock<ConceptLibrary> = OnceLock::new();
    L.get_or_init(|| learn_with(sim_data(), None, &LearnOptions::default(), "test").expect("learn").0)
}

/// One group per concept storing its kept occurrences' start poses (the supplementary's model,
/// plus the poses): what the start-pose tests look at.
fn kept_lib() -> &'static ConceptLibrary {
    static L: OnceLock<ConceptLibrary> = OnceLock::new();
    L.get_or_init(|| learn_with(sim_data(), None, &kept_opts(pmc_concepts::StartPoses::Kept), "test").expect("learn").0)
}

fn kept_opts(start_poses: pmc_concepts::StartPoses) -> LearnOptions {
    LearnOptions { params: pmc_concepts::LearnParams { start_poses, groups: 1, ..LearnOptions::default().params }, ..LearnOptions::default() }
}

fn opts(seed: u64) -> SynthOptions {
    SynthOptions { seed, ..SynthOptions::default() }
}

#[test]
fn library_learns_every_simulated_concept() {
    let lib = sim_lib();
    assert_eq!(lib.names(), vec!["jump_jack", "push_up", "squat"]);
    for c in &lib.concepts {
        let r = &c.report;
        assert!(r.found >= r.after_length && r.after_length >= r.after_similarity && r.after_similarity >= 1, "{r:?}");
        assert_eq!(r.lengths.values().sum::<usize>(), r.found);
        assert_eq!(r.lengths.iter().max_by_key(|(_, n)| **n).map(|(l, _)| *l), Some(c.length));
    }
    let back = ConceptLibrary::from_json(&lib.to_json()).unwrap();
    assert_eq!(&back, lib);
}

#[test]
fn synthesis_is_deterministic_per_seed() {
    let lib = sim_lib();
    let p = Program::parse("jump_jack x3; squat x2", &lib.names()).unwrap();
    let a = synthesize(lib, &p, &opts(5)).unwrap().sequence().unwrap();
    let b = synthesize(lib, &p, &opts(5)).unwrap().sequence().unwrap();
    let c = synthesize(lib, &p, &opts(6)).unwrap().sequence().unwrap();
    assert_eq!(a.positions(), b.positions());
    assert_ne!(a.positions(), c.positions());
}

#[test]
fn sampled_repetitions_have_modal_length_and_are_continuous() {
    let lib = sim_lib();
    for (seed, text) in [(0, "squat x4"), (1, "jump_jack x2; push_up x2; squat x3"), (2, "push_up; jump_jack x5; push_up")] {
        let p = Program::parse(text, &lib.names()).unwrap();
        for cov_f in [0.01, 0.1, 1.0] {
            let s = synthesize(lib, &p, &SynthOptions { cov_f, ..opts(seed) }).unwrap();
            assert_eq!(s.repetitions.len(), p.num_repetitions());
            for r in &s.repetitions {
                let c = lib.get(&r.concept).unwrap();
                assert_eq!(r.primitives.1 - r.primitives.0, c.length, "{text} {r:?}");
            }
            let seq = s.sequence().unwrap();
            let step = max_frame_step(&seq);
            assert!(step <= MAX_STEP, "{text} cov_f {cov_f}: step {step}");
            assert!(seq.positions().iter().all(|p| p[0].is_finite() && p[1].is_finite()));
        }
    }
}

#[test]
fn timing_is_followed() {
    let lib = sim_lib();
    let p = Program::parse("squat x3", &lib.names()).unwrap();
    let s = synthesize(lib, &p, &SynthOptions { timing: Some(vec![40, 55, 70]), ..opts(1) }).unwrap();
    let d: Vec<usize> = s.repetitions.iter().map(|r| r.end_frame - r.start_frame).collect();
    for (got, want) in d.iter().zip([40, 55, 70]) {
        // Durations are only stretched where a primitive would move faster than the step limit.
        assert!(*got >= want && *got <= want + 5, "{d:?}");
    }
    assert!(max_frame_step(&s.sequence().unwrap()) <= MAX_STEP);
}

#[test]
fn bad_inputs_are_errors() {
    let lib = sim_lib();
    let e = Program::parse("squat x2; dance x3", &lib.names()).unwrap_err().to_string();
    assert!(e.contains("column 11") && e.contains("dance") && e.contains("jump_jack, push_up, squat"), "{e}");
    let p = Program::parse("squat", &lib.names()).unwrap();
    assert!(synthesize(lib, &p, &SynthOptions { cov_f: -1.0, ..opts(0) }).is_err());
    assert!(synthesize(lib, &p, &SynthOptions { fps: 0.0, ..opts(0) }).is_err());
    assert!(synthesize(lib, &Program::default(), &opts(0)).is_err());
    let unknown = Program { blocks: vec![pmc_concepts::BlockSpec { concept: "dance".into(), count: 1 }] };
    assert!(synthesize(lib, &unknown, &opts(0)).unwrap_err().to_string().contains("known:"));
    for bad in ["", "count 1", "count x 2", "delete", "insert 1 dance x2", "speed 1 0", "frobnicate 2", "count 1 2 3"] {
        assert!(parse_ops(bad, &lib.names()).is_err(), "{bad}");
    }
    let e = parse_ops("count 1 8; delete two", &lib.names()).unwrap_err().to_string();
    assert!(e.contains("operation 2") && e.contains("whole number"), "{e}");
    let dir = std::env::temp_dir().join(format!("pmc-concepts-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("corrupt.json");
    std::fs::write(&f, &lib.to_json()[..100]).unwrap();
    let e = ConceptLibrary::load(&f).unwrap_err().to_string();
    assert!(e.contains("corrupt.json") && !e.contains('\n'), "{e}");
    assert!(ConceptLibrary::load(&dir.join("missing.json")).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A simulated sequence with two blocks, its prepared keypoints, primitives and timeline.
fn sim_edit_case() -> (Sequence, Labels, ConcreteProgram, Timeline) {
    let cfg = pmc_sim::SimConfig {
        exercises: vec!["squat".into(), "jump_jack".into(), "push_up".into()],
        ..pmc_sim::SimConfig::default()
    };
    let prog = vec![("squat".to_string(), 3), ("jump_jack".to_string(), 4)];
    use rand::SeedableRng;
    let (seq, labels) = pmc_sim::simulate_sequence(&prog, &cfg, &mut rand_chacha::ChaCha8Rng::seed_from_u64(11)).unwrap();
    let prep = prepare(&seq).unwrap();
    let cp = primitives(&prep).unwrap();
    let desc = description_from_labels(&labels, "sim", seq.num_frames());
    let tl = Timeline::new(&cp, &desc);
    (seq, labels, cp, tl)
}

#[test]
fn an_edit_that_changes_nothing_reproduces_the_reconstruction() {
    let lib = sim_lib();
    let (_, _, cp, mut tl) = sim_edit_case();
    assert_eq!(tl.program().to_string(), "squat x3; jump_jack x4");
    let ops = tl.apply_program(&Program::parse("squat x3; jump_jack x4", &lib.names()).unwrap(), &lib.names()).unwrap();
    assert!(ops.is_empty());
    tl.apply(&EditOp::Speed { block: 1, factor: 1.0 }, &lib.names()).unwrap();
    let out = tl.render(lib, &opts(0)).unwrap();
    let a = out.sequence().unwrap();
    let b = cp.execute().unwrap();
    assert_eq!(a.num_frames(), b.num_frames());
    assert_eq!(a.positions(), b.positions());
    assert!(out.repetitions.iter().all(|r| r.real));
}

fn frames(seq: &Sequence, a: usize, b: usize) -> Vec<[f64; 2]> {
    seq.slice(a, b).positions().to_vec()
}

#[test]
fn unedited_repetitions_are_unchanged_frame_for_frame() {
    let lib = sim_lib();
    let names = lib.names();
    let (_, _, cp, tl) = sim_edit_case();
    let orig = tl.render(lib, &opts(0)).unwrap();
    let orig_seq = orig.sequence().unwrap();
    let all_ops = ["count 1 5", "count 2 2", "insert 2 push_up x2", "delete 1", "speed 2 1.5", "replace 1 push_up", "count 1 6; delete 2; insert 1 jump_jack x2"];
    for (ops, start) in all_ops.iter().flat_map(|o| [(*o, pmc_concepts::StartPose::Gaussian), (*o, pmc_concepts::StartPose::Real)]) {
        let mut t = tl.clone();
        for op in parse_ops(ops, &names).unwrap() {
            t.apply(&op, &names).unwrap();
        }
        let out = t.render(lib, &SynthOptions { start, ..opts(3) }).unwrap();
        let seq = out.sequence().unwrap();
        let step = max_frame_step(&seq);
        let orig_step = max_frame_step(&orig_seq);
        assert!(step <= MAX_STEP.max(orig_step), "{ops}: step {step} (input {orig_step})");
        // Every real repetition of the output equals some original repetition frame for frame.
        let real: Vec<_> = out.repetitions.iter().filter(|r| r.real).collect();
        let speed_edit = ops.starts_with("speed");
        for r in &real {
            let got = frames(&seq, r.start_frame, r.end_frame);
            let found = orig.repetitions.iter().any(|o| frames(&orig_seq, o.start_frame, o.end_frame) == got);
            if !(speed_edit && r.concept == "jump_jack") {
                assert!(found, "{ops}: real repetition {r:?} differs from every input repetition");
            }
        }
        let prog = t.program().to_string();
        match ops {
            "count 1 5" => assert_eq!(prog, "squat x5; jump_jack x4"),
            "count 2 2" => assert_eq!(prog, "squat x3; jump_jack x2"),
            "insert 2 push_up x2" => assert_eq!(prog, "squat x3; push_up x2; jump_jack x4"),
            "delete 1" => assert_eq!(prog, "jump_jack x4"),
            "replace 1 push_up" => assert_eq!(prog, "push_up x3; jump_jack x4"),
            "count 1 6; delete 2; insert 1 jump_jack x2" => assert_eq!(prog, "jump_jack x2; squat x6"),
            _ => {}
        }
        assert_eq!(out.repetitions.len(), t.program().num_repetitions(), "{ops}");
        let synth = out.repetitions.iter().filter(|r| !r.real).count();
        let expect_synth = match ops {
            "count 1 5" => 2,
            "insert 2 push_up x2" => 2,
            "replace 1 push_up" => 3,
            "count 1 6; delete 2; insert 1 jump_jack x2" => 5,
            _ => 0,
        };
        assert_eq!(synth, expect_synth, "{ops}");
    }
    // Repetitions before an edit point keep their frame numbers too.
    let mut t = tl.clone();
    t.apply(&EditOp::Count { block: 2, count: 6 }, &names).unwrap();
    let out = t.render(lib, &opts(0)).unwrap();
    let seq = out.sequence().unwrap();
    let n_keep = orig.repetitions.len();
    for (a, b) in orig.repetitions.iter().zip(&out.repetitions).take(n_keep) {
        assert_eq!((a.start_frame, a.end_frame), (b.start_frame, b.end_frame));
        assert_eq!(frames(&orig_seq, a.start_frame, a.end_frame), frames(&seq, b.start_frame, b.end_frame));
    }
    let _ = cp;
    // Bad block numbers are errors, not panics.
    let mut t = tl.clone();
    assert!(t.apply(&EditOp::Delete { block: 9 }, &names).unwrap_err().to_string().contains("block 9"));
    assert!(t.apply(&EditOp::Count { block: 0, count: 1 }, &names).is_err());
    assert!(matches!(t.items[0], Item::Filler { .. } | Item::Rep { .. }));
}

fn shared_data() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/repcount_dev");
    if p.join("index.csv").is_file() {
        Some(p)
    } else {
        println!("skipped: {} not found", p.display());
        None
    }
}

#[test]
fn repcount_library_synthesises_continuous_motion() {
    let Some(dir) = shared_data() else { return };
    let ds = pmc_io::read_repcount(&dir).unwrap();
    let (lib, log) = learn_with(&ds, None, &LearnOptions::default(), "test").unwrap();
    println!("{} sequences, {} annotated occurrences\n{}", log.sequences, log.annotated, lib.report_table());
    assert_eq!(lib.concepts.len(), 8, "{}", lib.report_table());
    for c in &lib.concepts {
        let p = Program::parse(&format!("{} x4", c.name), &lib.names()).unwrap();
        for seed in 0..3 {
            let s = synthesize(&lib, &p, &opts(seed)).unwrap();
            for r in &s.repetitions {
                assert_eq!(r.primitives.1 - r.primitives.0, c.length);
            }
            let step = max_frame_step(&s.sequence().unwrap());
            assert!(step <= MAX_STEP, "{}: step {step}", c.name);
        }
    }
    let p = Program::parse("jump_jack x3; squat x2; push_up x2; pull_up", &lib.names()).unwrap();
    let s = synthesize(&lib, &p, &opts(9)).unwrap();
    assert!(max_frame_step(&s.sequence().unwrap()) <= MAX_STEP);
    // Editing a real sequence: no-op is exact, a count change keeps the real repetitions.
    let it = ds.items.iter().find(|i| i.labels.as_ref().is_some_and(|l| l.count >= 4)).unwrap();
    let prep = prepare(&it.sequence).unwrap();
    let cp = primitives(&prep).unwrap();
    let desc = description_from_labels(it.labels.as_ref().unwrap(), "real", it.sequence.num_frames());
    let tl = Timeline::new(&cp, &desc);
    assert_eq!(tl.render(&lib, &opts(0)).unwrap().sequence().unwrap().positions(), cp.execute().unwrap().positions());
    let mut t = tl.clone();
    t.apply(&EditOp::Count { block: 1, count: tl.program().num_repetitions() + 2 }, &lib.names()).unwrap();
    let out = t.render(&lib, &opts(0)).unwrap();
    assert_eq!(out.repetitions.iter().filter(|r| !r.real).count(), 2);
}

#[test]
fn real_start_poses_are_kept_occurrences_and_blocks_close_onto_them() {
    use pmc_concepts::StartPose;
    let lib = kept_lib();
    for c in &lib.concepts {
        // One stored start pose per kept occurrence, each 2J numbers; their mean is the Gaussian's.
        assert_eq!(c.start_poses.len(), c.report.after_similarity, "{}", c.name);
        let j2 = 2 * lib.layout.num_joints();
        assert!(c.start_poses.iter().all(|p| p.len() == j2));
        for d in 0..j2 {
            let m = c.start_poses.iter().map(|p| p[d]).sum::<f64>() / c.start_poses.len() as f64;
            assert!((m - c.start_pose.mean[d]).abs() < 1e-9);
        }
    }
    let p = Program::parse("squat x3; jump_jack x2", &lib.names()).unwrap();
    let o = SynthOptions { start: StartPose::Real, ..opts(4) };
    let s = synthesize(lib, &p, &o).unwrap();
    let seq = s.sequence().unwrap();
    assert!(max_frame_step(&seq) <= MAX_STEP);
    let pose_at = |t: usize| -> Vec<f64> { seq.frame(t).iter().flat_map(|q| [q[0], q[1]]).collect() };
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
    // The first repetition starts on one of squat's stored start poses, and every squat
    // repetition ends where the block started (the end point is the next frame's pose: spans are
    // half-open and a jump_jack block follows).
    let squat = lib.get("squat").unwrap();
    let first = pose_at(s.repetitions[0].start_frame);
    assert!(squat.start_poses.iter().any(|q| close(q, &first)), "the first frame is no stored start pose");
    for r in s.repetitions.iter().filter(|r| r.concept == "squat") {
        assert!(close(&pose_at(r.end_frame), &first), "repetition ending at {} does not close onto the start", r.end_frame);
    }
    // Deterministic; and a different start than the Gaussian one.
    assert_eq!(synthesize(lib, &p, &o).unwrap().sequence().unwrap().positions(), seq.positions());
    let g = SynthOptions { start: StartPose::Gaussian, ..opts(4) };
    assert_ne!(synthesize(lib, &p, &g).unwrap().sequence().unwrap().positions(), seq.positions());
    // The default, auto, is real for a library that stores start poses.
    assert_eq!(synthesize(lib, &p, &opts(4)).unwrap().sequence().unwrap().positions(), seq.positions());
    // `StartPoses::All` stores every occurrence's start pose; the movement model is the same.
    let all = learn_with(sim_data(), None, &kept_opts(pmc_concepts::StartPoses::All), "test").unwrap().0;
    for (a, k) in all.concepts.iter().zip(&lib.concepts) {
        assert_eq!(a.start_poses.len(), a.report.found);
        assert_eq!((&a.primitives, &a.start_pose), (&k.primitives, &k.start_pose));
    }
    let none = learn_with(sim_data(), None, &kept_opts(pmc_concepts::StartPoses::None), "test").unwrap().0;
    assert!(none.concepts.iter().all(|c| c.start_poses.is_empty()));
    // The mirrored library mirrors the stored poses too.
    let m = lib.mirrored();
    let (a, b) = (&lib.concepts[0].start_poses[0], &m.concepts[0].start_poses[0]);
    let twins = lib.layout.mirror_twins();
    for (jj, &t) in twins.iter().enumerate() {
        assert!((b[2 * jj] - (512.0 - a[2 * t])).abs() < 1e-12 && (b[2 * jj + 1] - a[2 * t + 1]).abs() < 1e-12);
    }
    m.validate().unwrap();
}

#[test]
fn real_start_needs_stored_poses_and_a_bad_one_is_refused() {
    use pmc_concepts::StartPose;
    let mut old = sim_lib().clone();
    for c in &mut old.concepts {
        c.start_poses.clear();
    }
    // A library written before the poses were stored still loads, synthesises from the
    // Gaussian start, and says what to do for a real one.
    let back = ConceptLibrary::from_json(&old.to_json()).unwrap();
    let v: serde_json::Value = serde_json::from_str(&back.to_json()).unwrap();
    assert!(v["concepts"][0].get("start_poses").is_none() && v["concepts"][0].get("start_pose").is_some());
    let p = Program::parse("squat x2", &back.names()).unwrap();
    // The default, auto, is the Gaussian start there (bit for bit); real is an error.
    let g = synthesize(&back, &p, &SynthOptions { start: StartPose::Gaussian, ..opts(0) }).unwrap().sequence().unwrap();
    assert_eq!(synthesize(&back, &p, &opts(0)).unwrap().sequence().unwrap().positions(), g.positions());
    let e = synthesize(&back, &p, &SynthOptions { start: StartPose::Real, ..opts(0) }).unwrap_err().to_string();
    assert!(e.contains("no real start poses") && e.contains("squat") && e.contains("--start gaussian"), "{e}");
    let mut bad = sim_lib().clone();
    bad.concepts[0].start_poses[0].pop();
    let e = ConceptLibrary::from_json(&bad.to_json()).unwrap_err().to_string();
    assert!(e.contains("real start pose 0"), "{e}");
    assert_eq!("real".parse::<StartPose>(), Ok(StartPose::Real));
    assert!("mean".parse::<StartPose>().unwrap_err().contains("auto, gaussian or real"));
    assert_eq!("auto".parse::<StartPose>(), Ok(StartPose::Auto));
}

#[test]
fn groups_fit_further_medoid_groups_and_synthesis_samples_them() {
    // The simulated occurrences are few per concept; min_kept 4 forces the medoid fallback.
    let params = |groups: usize| pmc_concepts::LearnParams {
        min_kept: 4,
        similarity_threshold: 1e-6,
        groups,
        start_poses: pmc_concepts::StartPoses::Kept,
        ..pmc_concepts::LearnParams::default()
    };
    let one = learn_with(sim_data(), None, &LearnOptions { params: params(1), ..LearnOptions::default() }, "test").unwrap().0;
    let three = learn_with(sim_data(), None, &LearnOptions { params: params(3), ..LearnOptions::default() }, "test").unwrap().0;
    assert!(one.concepts.iter().all(|c| c.modes.is_empty() && c.report.group_sizes.is_empty()));
    let mut any = false;
    for (a, b) in one.concepts.iter().zip(&three.concepts) {
        // The first group is the one-group model, unchanged.
        assert_eq!((&a.primitives, &a.start_pose, &a.start_poses), (&b.primitives, &b.start_pose, &b.start_poses), "{}", a.name);
        assert!(b.modes.len() <= 2);
        assert_eq!(b.report.group_sizes, b.modes.iter().map(|m| m.occurrences).collect::<Vec<_>>());
        for m in &b.modes {
            assert!(m.occurrences >= 3 && m.start_poses.len() == m.occurrences && m.primitives.len() == b.length);
            assert_ne!(m.primitives, b.primitives, "a further group repeats the first");
            any = true;
        }
    }
    assert!(any, "no concept got a further group");
    // JSON round trip, validation, mirroring; a one-group library synthesises as before.
    let back = ConceptLibrary::from_json(&three.to_json()).unwrap();
    assert_eq!(back, three);
    three.mirrored().validate().unwrap();
    let p = Program::parse("jump_jack x2; squat x2; push_up x1", &three.names()).unwrap();
    let plain = ConceptLibrary::from_json(&one.to_json()).unwrap();
    let a = synthesize(&plain, &p, &opts(2)).unwrap().sequence().unwrap();
    assert_eq!(a.positions(), synthesize(&one, &p, &opts(2)).unwrap().sequence().unwrap().positions());
    // With groups, every block starts on a stored pose of one of its concept's groups; over seeds
    // more than one group is used.
    let c = three.concepts.iter().find(|c| !c.modes.is_empty()).unwrap();
    let prog = Program::parse(&format!("{} x1", c.name), &three.names()).unwrap();
    let mut used = std::collections::BTreeSet::new();
    for seed in 0..40 {
        let s = synthesize(&three, &prog, &opts(seed)).unwrap().sequence().unwrap();
        let first: Vec<f64> = s.frame(0).iter().flat_map(|q| [q[0], q[1]]).collect();
        let close = |p: &Vec<f64>| p.iter().zip(&first).all(|(x, y)| (x - y).abs() < 1e-6);
        let g = std::iter::once(&c.start_poses).chain(c.modes.iter().map(|m| &m.start_poses)).position(|ps| ps.iter().any(close));
        used.insert(g.expect("the first frame is a stored start pose of some group"));
        assert!(max_frame_step(&s) <= MAX_STEP);
    }
    assert!(used.len() >= 2, "only group {used:?} was sampled");
    // A group with no occurrences is refused on load.
    let mut bad = three.clone();
    let k = bad.concepts.iter().position(|c| !c.modes.is_empty()).unwrap();
    bad.concepts[k].modes[0].occurrences = 0;
    assert!(ConceptLibrary::from_json(&bad.to_json()).unwrap_err().to_string().contains("group of 0"));
    let mut bad = three.clone();
    bad.concepts[k].modes[0].primitives.pop();
    assert!(ConceptLibrary::from_json(&bad.to_json()).unwrap_err().to_string().contains("group 2"));
}

#[test]
fn nearest_start_poses_give_every_occurrence_to_the_group_with_the_nearest_mean_body() {
    use pmc_concepts::StartPoses;
    let params = |groups: usize, start_poses: StartPoses| pmc_concepts::LearnParams {
        min_kept: 4,
        similarity_threshold: 1e-6,
        groups,
        start_poses,
        ..pmc_concepts::LearnParams::default()
    };
    let learn = |p| learn_with(sim_data(), None, &LearnOptions { params: p, ..LearnOptions::default() }, "test").unwrap().0;
    let kept = learn(params(3, StartPoses::Kept));
    let near = learn(params(3, StartPoses::Nearest));
    let all1 = learn(params(1, StartPoses::All));
    let near1 = learn(params(1, StartPoses::Nearest));
    let sq = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
    let mut added = 0;
    for ((k, n), (a1, n1)) in kept.concepts.iter().zip(&near.concepts).zip(all1.concepts.iter().zip(&near1.concepts)) {
        // The movement models are those of `kept`; only the stored poses differ.
        assert_eq!((&k.primitives, &k.start_pose), (&n.primitives, &n.start_pose), "{}", k.name);
        // With one group, the same poses as `all` (as a set: every occurrence found).
        let mut x = a1.start_poses.clone();
        let mut y = n1.start_poses.clone();
        x.sort_by(|p, q| p.partial_cmp(q).unwrap());
        y.sort_by(|p, q| p.partial_cmp(q).unwrap());
        assert_eq!(x, y, "{}", k.name);
        // Every occurrence found is stored once, in some group; each group keeps its own.
        let groups: Vec<(&Vec<Vec<f64>>, &Vec<Vec<f64>>, &pmc_concepts::library::Gaussian)> = std::iter::once((&k.start_poses, &n.start_poses, &n.start_pose))
            .chain(k.modes.iter().zip(&n.modes).map(|(a, b)| (&a.start_poses, &b.start_poses, &b.start_pose)))
            .collect();
        assert_eq!(groups.iter().map(|g| g.1.len()).sum::<usize>(), n.report.found, "{}", k.name);
        for (gi, (own, stored, _)) in groups.iter().enumerate() {
            assert_eq!(&stored[..own.len()], &own[..], "{} group {gi} lost its own poses", k.name);
            // A pose added to a group is no nearer to another group's mean body.
            added += stored.len() - own.len();
            for p in &stored[own.len()..] {
                let d = sq(p, &groups[gi].2.mean);
                assert!(groups.iter().all(|g| sq(p, &g.2.mean) >= d), "{} group {gi}", k.name);
            }
        }
    }
    assert!(added > 0, "no occurrence outside the groups: the test shows nothing");
    let back = ConceptLibrary::from_json(&near.to_json()).unwrap();
    assert_eq!(back, near);
    near.mirrored().validate().unwrap();
    assert_eq!("nearest".parse::<StartPoses>().unwrap(), StartPoses::Nearest);
    // The defaults: three groups, nearest start poses; a file written before these options
    // existed reads as what it was learnt with (one group, kept start poses).
    let d = pmc_concepts::LearnParams::default();
    assert_eq!((d.groups, d.start_poses), (3, StartPoses::Nearest));
    let mut v: serde_json::Value = serde_json::to_value(&d).unwrap();
    v.as_object_mut().unwrap().retain(|k, _| k != "groups" && k != "start_poses");
    let old: pmc_concepts::LearnParams = serde_json::from_value(v).unwrap();
    assert_eq!((old.groups, old.start_poses), (1, StartPoses::Kept));
    assert!("closest".parse::<StartPoses>().unwrap_err().contains("kept, all, nearest or none"));
}
