//! Clip labels without counts (release mode): a tiny model trained on a few real Penn Action
//! clips, from their action labels alone ("one or more repetitions of c"), names two actions of
//! held-out clips. Skipped with a printed reason where `../shared/data/penn_action` is absent.

use pmc_describe::metrics::majority;
use pmc_describe::model::Context;
use pmc_describe::recipe::{train_recipe, Augment, RecipeParams};
use pmc_describe::train::TrainParams;
use pmc_describe::{features, Describer};
use pmc_motion::{Labels, Sequence};
use std::path::PathBuf;

fn penn() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/penn_action");
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipped: {} not found (../shared/data is absent in this checkout)", p.display());
        None
    }
}

/// The first `n` clips of `action` after skipping `skip`, prepared and clip-labelled.
fn clips(all: &pmc_motion::Dataset, action: &str, skip: usize, n: usize) -> Vec<(Sequence, Labels)> {
    all.items
        .iter()
        .filter(|it| it.sequence.annotation.action.as_deref() == Some(action))
        .skip(skip)
        .take(n)
        .map(|it| (features::prepare(&it.sequence).unwrap(), Labels { exercise: action.into(), ..Default::default() }))
        .collect()
}

#[test]
fn a_tiny_model_learns_two_actions_from_clip_labels_alone() {
    let Some(root) = penn() else { return };
    let all = pmc_io::read_pennaction_dir(&root).unwrap();
    let actions = ["golf_swing", "jumping_jacks"];
    let mut train: Vec<(Sequence, Labels)> = Vec::new();
    let mut test: Vec<(Sequence, Labels)> = Vec::new();
    for a in actions {
        train.extend(clips(&all, a, 0, 14));
        test.extend(clips(&all, a, 14, 10));
    }
    let concepts: Vec<String> = actions.iter().map(|s| s.to_string()).collect();
    let p = RecipeParams {
        ws: 5,
        hidden: 24,
        context: Context::Conv,
        augment: Augment { stretches: vec![0.8, 1.25], mirror: true, crops_per_video: 1, mixes: 0, ..Augment::default() },
        train: TrainParams { max_epochs: 30, patience: 10, lr: 3e-3, dropout: 0.1, feature_noise: 0.05, select_by_ned: true, ..TrainParams::default() },
        // Every training video is clip-labelled: no annotated repetition at all.
        clip_labelled: train.len(),
        ..RecipeParams::default()
    };
    let (model, rep) = train_recipe(&train, None, &concepts, &p, &mut |_, _| {}).unwrap();
    assert_eq!(rep.train_videos, 0);
    assert!(rep.clip_videos > 0 && rep.clip_val_videos > 0, "{rep:?}");
    assert!(model.phase().is_none(), "no repetition spans, so no phase counter");
    assert!(model.classifier().is_some(), "the recipe fits the span classifier by default");
    // The network alone, and the network with the span classifier, both name the actions.
    for describer in [Describer::new(&model).without_classifier(), Describer::new(&model)] {
        let mut right = 0;
        for (s, l) in &test {
            let d = describer.describe_prepared(s).unwrap();
            right += usize::from(majority(&d.tokens()).as_deref() == Some(l.exercise.as_str()));
        }
        assert!(right >= 17, "top-1 right on {right} of {} held-out clips", test.len());
    }
    // Saved and loaded, the model (its classifier included) describes alike, bit for bit.
    let dir = std::env::temp_dir().join(format!("pmc_clip_labels_{}", std::process::id()));
    model.save_dir(&dir).unwrap();
    let back = pmc_describe::Model::load_dir(&dir).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(back.classifier(), model.classifier());
    for (s, _) in &test {
        assert_eq!(Describer::new(&back).describe_prepared(s).unwrap(), Describer::new(&model).describe_prepared(s).unwrap());
    }
    // A classifier of other concepts is refused.
    let mut other = model.classifier().unwrap().clone();
    other.concepts.reverse();
    let e = back.with_classifier(other).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("span classifier's concepts"), "{e}");
}

#[test]
fn clip_labelled_videos_must_fit_the_declared_counts() {
    let Some(root) = penn() else { return };
    let all = pmc_io::read_pennaction_dir(&root).unwrap();
    let train = clips(&all, "golf_swing", 0, 3);
    let concepts = vec!["golf_swing".to_string()];
    let p = RecipeParams { clip_labelled: 5, ..RecipeParams::default() };
    let e = train_recipe(&train, None, &concepts, &p, &mut |_, _| {}).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("5 clip-labelled"), "{e}");
    // An action outside the vocabulary is an error naming it.
    let p = RecipeParams { clip_labelled: 3, train: TrainParams { max_epochs: 1, ..TrainParams::default() }, ..RecipeParams::default() };
    let e = train_recipe(&train, None, &["squat".to_string()], &p, &mut |_, _| {}).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("golf_swing"), "{e}");
}

/// A moving clip in which the network and the count refinement find no repetition is named as
/// a whole: one repetition of the concept the network's posteriors and the span classifier
/// agree on, when its score is at least `MIN_WHOLE_SCORE`; the rest stay empty. The bundled
/// model's networks (RepCount only) with a span classifier fitted here on half of Penn's clips
/// of the RepCount exercises in place of its own, read on the other half.
#[test]
fn a_moving_clip_the_network_leaves_blank_is_named_as_a_whole() {
    let Some(p) = penn() else { return };
    let ds = pmc_io::read_input(&p, pmc_io::Format::Auto).unwrap();
    let bundled = pmc_describe::Model::load_dir(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/default")).unwrap();
    let concepts = bundled.config.concepts.clone();
    let shared: Vec<(&str, &str)> = pmc_io::pennaction::SHARED_WITH_REPCOUNT.to_vec();
    let labelled: Vec<(Sequence, usize)> = ds
        .items
        .iter()
        .filter_map(|it| {
            let (_, c) = shared.iter().find(|(a, _)| Some(*a) == it.sequence.annotation.action.as_deref())?;
            Some((features::prepare(&it.sequence).unwrap(), concepts.iter().position(|k| k == c).unwrap()))
        })
        .collect();
    let samples: Vec<(Vec<f32>, usize)> =
        labelled.iter().step_by(2).map(|(s, c)| (pmc_describe::classify::span_features(s, 0, s.num_frames()).unwrap(), *c)).collect();
    let cls = pmc_describe::classify::SpanClassifier::fit(&samples, concepts.clone(), pmc_describe::classify::DEFAULT_LAMBDA).unwrap();
    let m = bundled.with_classifier(cls).unwrap();
    let (full, net) = (Describer::new(&m), Describer::new(&m).without_classifier());
    let (mut blank, mut named, mut right) = (0, 0, 0);
    for (prep, c) in labelled.iter().skip(1).step_by(2) {
        let name = &prep.source.name;
        if features::not_a_moving_body(prep).is_some() || !net.describe_prepared(prep).unwrap().program.is_empty() {
            continue;
        }
        blank += 1;
        let d = full.describe_prepared(prep).unwrap();
        if d.program.is_empty() {
            continue;
        }
        assert_eq!(d.program.len(), 1, "{name}: {}", d.program_text(None));
        let b = &d.program[0];
        assert_eq!((b.count, b.repetitions.len()), (1, 1), "{name}");
        let score = b.repetitions[0].score;
        assert!((pmc_describe::MIN_WHOLE_SCORE..=1.0).contains(&score), "{name}: score {score}");
        assert!(b.start_frame < b.end_frame && b.end_frame <= prep.num_frames(), "{name}");
        named += 1;
        right += usize::from(b.concept == concepts[*c]);
    }
    eprintln!("held-out clips blank to the network: {blank}; named as a whole: {named}, {right} of them right");
    // Measured: 59 blank, 58 named, 58 right.
    assert!(2 * named >= blank && 10 * right >= 9 * named && named >= 1, "blank {blank}, named {named}, right {right}");
}
