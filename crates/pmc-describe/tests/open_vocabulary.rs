//! The open vocabulary end to end on simulated data (release mode): a tiny model trained on three
//! exercises calls a fourth it never saw `unknown` and still counts it; taught from one clip of
//! it, it names the others; bad examples are refused.

use pmc_describe::metrics::majority;
use pmc_describe::model::Context;
use pmc_describe::open::teach;
use pmc_describe::recipe::{train_recipe, Augment, RecipeParams};
use pmc_describe::train::TrainParams;
use pmc_describe::vocab::UNKNOWN;
use pmc_describe::{features, Describer};
use pmc_motion::{Labels, Sequence};
use pmc_sim::{simulate_dataset, SimConfig};

fn prepared(exercises: &[&str], n: usize, seed: u64) -> Vec<(Sequence, Labels)> {
    let cfg = SimConfig {
        exercises: exercises.iter().map(|s| s.to_string()).collect(),
        reps: [3, 7],
        rep_seconds: [0.8, 1.6],
        multi_fraction: 0.0,
        ..SimConfig::default()
    };
    let ds = simulate_dataset(n, &cfg, seed).unwrap();
    ds.items
        .iter()
        .map(|it| {
            let mut l = it.labels.clone().unwrap();
            l.exercise = l.cycle_types[0].clone();
            (features::prepare(&it.sequence).unwrap(), l)
        })
        .collect()
}

#[test]
fn an_exercise_the_model_never_saw_is_unknown_counted_and_can_be_taught_from_one_clip() {
    let known = ["jump_jack", "squat", "front_raise"];
    let train = prepared(&known, 30, 11);
    let test = prepared(&known, 12, 12);
    let lunges = prepared(&["lunge"], 8, 13);
    let concepts: Vec<String> = known.iter().map(|s| s.to_string()).collect();
    let p = RecipeParams {
        ws: 5,
        hidden: 32,
        context: Context::Attention,
        augment: Augment { stretches: vec![0.8, 1.25], mirror: true, crops_per_video: 3, mixes: 20, ..Augment::default() },
        train: TrainParams { max_epochs: 25, patience: 8, lr: 3e-3, dropout: 0.1, feature_noise: 0.05, select_by_ned: true, ..TrainParams::default() },
        ..RecipeParams::default()
    };
    let (mut model, _) = train_recipe(&train, None, &concepts, &p, &mut |_, _| {}).unwrap();
    let vocab = model.vocabulary().expect("the recipe fits a vocabulary").clone();
    assert_eq!(vocab.prototypes.iter().map(|p| p.concept.as_str()).collect::<Vec<_>>(), known);
    // The default threshold was measured on RepCount, whose known exercises the network names
    // with far less confidence than these clean simulations: a user's trade-off for such data.
    let d = Describer::new(&model).min_confidence(0.85);
    // Known exercises keep their names.
    let named = test.iter().filter(|(s, l)| majority(&d.describe_prepared(s).unwrap().tokens()) == Some(l.exercise.clone())).count();
    assert!(named >= 10, "known exercises named right on {named}/12");
    // Lunges are unknown, and counted.
    let (mut unknown, mut err) = (0, 0.0);
    for (s, l) in &lunges {
        let desc = d.describe_prepared(s).unwrap();
        assert!(desc.program.iter().all(|b| b.confidence.is_some_and(|c| (0.0..=1.0).contains(&c))));
        unknown += usize::from(majority(&desc.tokens()).as_deref() == Some(UNKNOWN));
        assert!(!desc.program.is_empty(), "a lunge left without repetitions");
        err += (desc.tokens().len() as f64 - l.count as f64).abs() / l.count as f64;
    }
    assert!(unknown >= 6, "lunges called unknown: {unknown}/8");
    assert!(err / 8.0 <= 0.5, "lunges' counting MAE {:.3}", err / 8.0);
    // Known blocks are more confident than most unknown ones.
    let conf = |s: &Sequence| d.describe_prepared(s).unwrap().program.iter().map(|b| b.confidence.unwrap()).fold(0.0, f64::max);
    let low_known = test.iter().map(|(s, _)| conf(s)).fold(1.0, f64::min);
    let mut lunge_conf: Vec<f64> = lunges.iter().map(|(s, _)| conf(s)).collect();
    lunge_conf.sort_by(|a, b| a.total_cmp(b));
    assert!(low_known > lunge_conf[4], "least confident known {low_known:.3} vs median lunge {:.3}", lunge_conf[4]);
    // With no threshold nothing is unknown.
    let d0 = Describer::new(&model).min_confidence(0.0);
    assert!(lunges.iter().all(|(s, _)| !d0.describe_prepared(s).unwrap().tokens().iter().any(|t| t == UNKNOWN)));
    // Taught from one lunge, the other lunges are named lunge and the known ones keep their names.
    let (taught, descs) = teach(&Describer::new(&model), "lunge", &[&lunges[0].0]).unwrap();
    assert!(!descs[0].program.is_empty());
    model.config.vocabulary = Some(taught);
    let d = Describer::new(&model).min_confidence(0.85);
    let right = lunges[1..].iter().filter(|(s, _)| majority(&d.describe_prepared(s).unwrap().tokens()).as_deref() == Some("lunge")).count();
    assert!(right >= 6, "taught lunges named on {right}/7");
    let still_named = test.iter().filter(|(s, l)| majority(&d.describe_prepared(s).unwrap().tokens()) == Some(l.exercise.clone())).count();
    assert!(still_named + 1 >= named, "known named {still_named}/12 after teaching, {named} before");
    // The taught concept survives saving.
    let dir = std::env::temp_dir().join(format!("pmc-open-{}", std::process::id()));
    model.save_dir(&dir).unwrap();
    let back = pmc_describe::Model::load_dir(&dir).unwrap();
    assert!(back.vocabulary().unwrap().prototype("lunge").is_some_and(|p| p.taught));
    std::fs::remove_dir_all(&dir).ok();
    // Bad examples: a name it knows, a reserved or invalid name, too short, no repetition.
    let d = Describer::new(&model);
    let e = |r: Result<_, pmc_describe::DescribeError>| r.map(|_: (pmc_describe::vocab::Vocabulary, Vec<pmc_describe::Description>)| ()).unwrap_err().to_string();
    assert!(e(teach(&d, "lunge", &[&lunges[1].0])).contains("already knows"));
    assert!(e(teach(&d, "squat", &[&lunges[1].0])).contains("already knows"));
    assert!(e(teach(&d, UNKNOWN, &[&lunges[1].0])).contains("reserved"));
    assert!(e(teach(&d, "Side-Lunge", &[&lunges[1].0])).contains("not a valid concept name"));
    let short = lunges[1].0.slice(0, 20);
    assert!(e(teach(&d, "side_lunge", &[&short])).contains("too short"));
    let still = Sequence::new(
        short.layout(),
        (0..90).flat_map(|_| (0..short.num_joints()).map(|j| short.get(0, j))).collect(),
        vec![1.0; 90 * short.num_joints()],
        short.space,
    )
    .unwrap();
    let msg = e(teach(&d, "side_lunge", &[&still]));
    assert!(msg.contains("no repetition found"), "{msg}");
}

#[test]
fn the_leave_one_concept_out_evaluation_reports_every_figure() {
    let known = ["jump_jack", "squat", "front_raise", "push_up"];
    let videos = prepared(&known, 24, 21);
    let extra = prepared(&["lunge"], 3, 22);
    let concepts: Vec<String> = known.iter().map(|s| s.to_string()).collect();
    let p = RecipeParams {
        ws: 3,
        hidden: 16,
        augment: Augment::none(),
        phase: None,
        self_train_rounds: 0,
        train: TrainParams { max_epochs: 6, patience: 3, ..TrainParams::default() },
        ..RecipeParams::default()
    };
    let o = pmc_describe::open::OpenOptions { draws: 2, ..Default::default() };
    let mut lines = Vec::new();
    let r = pmc_describe::open::evaluate(&videos, &extra, &concepts, &p, &o, &mut |s| lines.push(s.to_string())).unwrap();
    assert_eq!(lines.len(), 4, "one model per left-out concept: {lines:?}");
    let b = &r["blocks"];
    for key in ["auroc", "known_called_unknown", "unknown_flagged", "threshold_fit", "expected_calibration_error"] {
        let v = b[key].as_f64().unwrap_or(f64::NAN);
        assert!((0.0..=1.0).contains(&v), "{key} = {v}");
    }
    // Every left-out video and every extra sequence of every round is an unknown record.
    let records = r["records"].as_array().unwrap();
    assert_eq!(records.iter().filter(|x| x["known"] == false).count(), 24 + 4 * 3);
    assert_eq!(r["reliability"].as_array().unwrap().len(), 10);
    let binned: u64 = r["reliability"].as_array().unwrap().iter().map(|x| x["blocks"].as_u64().unwrap()).sum();
    assert_eq!(binned as usize, b["known"].as_u64().unwrap() as usize + b["unknown"].as_u64().unwrap() as usize);
    for k in ["k1", "k3"] {
        let t = &r["teach"][k];
        assert!(t["draws"].as_u64().unwrap() + t["refused"].as_u64().unwrap() >= 1, "{k}: {t}");
    }
    assert!(r["unknown_counting"]["mae"].as_f64().unwrap().is_finite());
    assert!(r["blocks"]["calibration_fit"][1].as_f64().unwrap() > 0.0, "more score, more confidence");
}
