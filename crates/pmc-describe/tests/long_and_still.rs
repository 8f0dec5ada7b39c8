//! The describer on inputs beyond RepCount's: very long sequences (described in windows, so
//! memory stays bounded) and inputs without a moving body (described as nothing, with a reason).
//! Release mode, bundled model and sample.

use pmc_describe::{Describer, Model};
use pmc_motion::{CoordSpace, Sequence};
use rand::{Rng, SeedableRng};
use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn model() -> Model {
    Model::load_dir(&repo().join("models/default")).unwrap()
}

fn sample() -> Sequence {
    let p = repo().join("samples/sports2d/reference_keypoints_mediapipe_box_person.json");
    pmc_io::read_input(&p, pmc_io::Format::Auto).unwrap().items.remove(0).sequence
}

/// `seq`'s frames with every frame replaced by `f(frame index, joint index, position)`.
fn remap(seq: &Sequence, mut f: impl FnMut(usize, usize, [f64; 2]) -> [f64; 2]) -> Sequence {
    let j = seq.num_joints();
    let xy: Vec<[f64; 2]> = (0..seq.num_frames() * j).map(|i| f(i / j, i % j, seq.positions()[i])).collect();
    let conf = vec![1.0f32; xy.len()];
    Sequence::new(seq.layout(), xy, conf, CoordSpace::Pixels).unwrap().with_fps(seq.fps)
}

#[test]
fn a_still_or_random_input_is_described_as_nothing_with_a_reason() {
    let m = model();
    let d = Describer::new(&m);
    let s = sample();
    let moving = d.describe(&s).unwrap();
    assert_eq!(moving.program_text(s.fps), "jump_jack x2 (0.0-2.2 s)");
    assert_eq!(moving.reason, None);
    let first: Vec<[f64; 2]> = s.frame(0).to_vec();
    let still = remap(&s, |_, j, _| first[j]);
    let huge = remap(&s, |_, _, _| [1e308, 1e308]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let noise = remap(&s, |_, _, _| [rng.random_range(0.0..1768.0), rng.random_range(0.0..994.0)]);
    for (what, seq, why) in [("still", &still, "no movement"), ("1e308", &huge, "no movement"), ("noise", &noise, "not a body")] {
        let out = d.describe(seq).unwrap();
        assert!(out.program.is_empty(), "{what}: {}", out.program_text(None));
        assert!(out.reason.as_deref().unwrap_or("").starts_with(why), "{what}: {:?}", out.reason);
        // The reason is in the JSON; a moving body's JSON has no such field.
        assert!(serde_json::to_string(&out).unwrap().contains("\"reason\""));
    }
    assert!(!serde_json::to_string(&moving).unwrap().contains("\"reason\""));
}

#[test]
fn a_long_sequence_is_described_in_windows_and_joined() {
    let m = model();
    let s = sample();
    // The sample's 120 frames (two jumping jacks) ten times over: 1200 frames, 20 jumping jacks.
    let mut long = s.clone();
    for _ in 0..9 {
        long.concat(&s).unwrap();
    }
    let whole = Describer::new(&m).describe(&long).unwrap();
    let mut seen = Vec::new();
    let windowed = Describer::new(&m).window(300).describe_with_progress(&long, &mut |done, total| seen.push((done, total))).unwrap();
    // Progress after each window, growing, ending at the whole length.
    assert!(seen.len() >= 4, "{seen:?}");
    assert!(seen.windows(2).all(|p| p[1].0 > p[0].0));
    assert_eq!(*seen.last().unwrap(), (1200, 1200));
    let count = |d: &pmc_describe::Description| d.tokens().iter().filter(|t| *t == "jump_jack").count();
    assert!(count(&whole).abs_diff(20) <= 2, "whole: {}", whole.program_text(None));
    assert!(count(&windowed).abs_diff(count(&whole)) <= 2, "windowed {} vs whole {}", windowed.program_text(None), whole.program_text(None));
    // Blocks of one concept meeting at a window's border are joined; repetitions are in order,
    // do not overlap and stay inside the sequence.
    assert!(windowed.program.windows(2).all(|p| p[0].concept != p[1].concept), "{}", windowed.program_text(None));
    let reps: Vec<_> = windowed.program.iter().flat_map(|b| b.repetitions.iter()).collect();
    assert!(reps.iter().all(|r| r.start_frame < r.end_frame && r.end_frame <= 1200));
    assert!(reps.windows(2).all(|p| p[0].end_frame <= p[1].start_frame), "{:?}", reps);
    for b in &windowed.program {
        assert_eq!(b.count, b.repetitions.len());
        assert_eq!((b.start_frame, b.end_frame), (b.repetitions[0].start_frame, b.repetitions[b.count - 1].end_frame));
    }
    assert_eq!(windowed.name, long.source.name);
    assert_eq!(windowed.num_frames, 1200);
    // A sequence within the window is described whole, exactly as before.
    assert_eq!(Describer::new(&m).window(1200).describe(&long).unwrap(), whole);
    // Alignment, quadratic in length, refuses a sequence longer than the window.
    let toks = vec!["jump_jack".to_string(); 20];
    let err = Describer::new(&m).window(300).align(&long, &toks).unwrap_err().to_string();
    assert!(err.contains("too long to align"), "{err}");
}
