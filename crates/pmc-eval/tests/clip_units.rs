//! Real units of Penn Action clips in the body space (`pmc_eval::data::clip_units`): every clip
//! counts, the spans are concept learning's, the split is per action. Needs
//! `../shared/data/penn_action` (skipped with a printed reason where it is absent). Run in
//! release mode.

use pmc_eval::data::{clip_repetitions, clip_units, classes_of, is_clip_labelled, real_units, split};
use pmc_io::pennaction::label_clips;
use pmc_motion::Dataset;
use std::path::PathBuf;

fn penn() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/penn_action");
    if d.join("labels").is_dir() {
        return Some(d);
    }
    eprintln!("skipped: {} not found (../shared/data is absent)", d.display());
    None
}

/// The first `per` clips of each of a few actions (three RepCount exercises the bundled model
/// knows, one it does not), clip-labelled.
fn few_clips(dir: &std::path::Path, per: usize) -> Dataset {
    let index = std::fs::read_to_string(dir.join("index.csv")).unwrap();
    let mut items = Vec::new();
    for action in ["squat", "jumping_jacks", "pushup", "golf_swing"] {
        for clip in index.lines().skip(1).filter(|l| l.split(',').nth(1) == Some(action)).take(per) {
            let id = clip.split(',').next().unwrap();
            let seq = pmc_io::pennaction::read_pennaction(&dir.join("labels").join(format!("{id}.mat"))).unwrap();
            items.push(pmc_motion::Item { sequence: seq, labels: None });
        }
    }
    let mut ds = Dataset { items };
    assert_eq!(label_clips(&mut ds), 4 * per);
    ds
}

fn bundled() -> pmc_describe::Model {
    pmc_describe::Model::load_dir(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/default")).unwrap()
}

#[test]
fn every_penn_clip_gives_body_space_units() {
    let Some(dir) = penn() else { return };
    let ds = few_clips(&dir, 4);
    assert!(is_clip_labelled(&ds));
    let classes = classes_of(&ds);
    // Penn's names become RepCount's for the shared exercises.
    assert_eq!(classes, ["golf_swing", "jump_jack", "push_up", "squat"]);
    let model = bundled();
    let (clips, log) = clip_units(&ds, &classes, &|_| true, &model, 4);
    assert_eq!(clips.len(), ds.len(), "every clip counts: {:?}", log.skipped);
    assert_eq!(log.clips, ds.len());
    assert_eq!(log.described + log.whole, ds.len());
    // The bundled model knows no golf swing: those clips are one active-span unit each.
    for c in clips.iter().filter(|c| classes[c.class] == "golf_swing") {
        assert!(!c.described);
        let prep = pmc_concepts::describe::prepare_for_learning(&ds.items[c.video].sequence, true, true).unwrap().0;
        assert_eq!(c.units, vec![pmc_concepts::describe::active_span(&prep)]);
    }
    for c in &clips {
        let it = &ds.items[c.video];
        assert_eq!(classes[c.class], it.labels.as_ref().unwrap().exercise);
        // The preparation concept learning gives the clip (body space, mirrored to face right).
        let (prep, _) = pmc_concepts::describe::prepare_for_learning(&it.sequence, true, true).unwrap();
        assert_eq!(c.poses.len(), prep.num_frames());
        assert!(!pmc_concepts::describe::faces_left(&prep));
        // Described clips' units are the spans concept learning uses.
        if c.described {
            let sp = pmc_concepts::describe::clip_spans(&model, &it.sequence, &prep, &classes[c.class]).unwrap();
            let sp: Vec<(usize, usize)> = sp.into_iter().map(|(a, b, _)| (a, b.min(c.poses.len()))).filter(|(a, b)| b - a >= 4).collect();
            assert_eq!(c.units, sp);
        }
        for &(a, b) in &c.units {
            assert!(b > a && b <= c.poses.len());
        }
        // Body space: not per-frame normalised (the frames' extents vary), a body about 400 high.
        let ext: Vec<f64> = c.poses.iter().map(|f| {
            let ys = f.iter().map(|p| p[1]);
            ys.clone().fold(f64::MIN, f64::max) - ys.fold(f64::MAX, f64::min)
        }).collect();
        let (lo, hi) = (ext.iter().cloned().fold(f64::MAX, f64::min), ext.iter().cloned().fold(f64::MIN, f64::max));
        assert!(hi - lo > 1.0 || c.poses.len() < 3, "{}: per-frame extents {lo}..{hi} look normalised", c.name);
        let mut sorted = ext.clone();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let med = sorted[sorted.len() / 2];
        assert!((100.0..800.0).contains(&med), "{}: median vertical extent {med}", c.name);
    }
    let reps = clip_repetitions(&clips);
    assert_eq!(reps.len(), clips.iter().map(|c| c.units.len()).sum::<usize>());
    assert!(reps.iter().all(|r| r.poses.len() == r.end - r.start && r.poses.len() >= 4));
    // The split: per action every 4th clip in index order.
    let (sp, is_test) = split(&ds, &classes, 4).unwrap();
    assert_eq!(sp.test.len(), 4);
    for (i, t) in is_test.iter().enumerate() {
        assert_eq!(*t, i % 4 == 3);
    }
    // real_units: the same units; a clip-labelled dataset without a model is an error.
    let (r2, l2) = real_units(&ds, &classes, &|_| true, Some(&model), 4).unwrap();
    assert_eq!(r2.len(), reps.len());
    assert!(l2.is_some());
    let e = real_units(&ds, &classes, &|_| true, None, 4).unwrap_err().to_string();
    assert!(e.contains("description model") && !e.contains('\n'), "{e}");
}
