//! Committees: every member describes the sequence and the medoid description (smallest summed
//! token edit distance to the others; the rule itself is unit-tested in `describer.rs`) is kept; members are saved in one file under `voter{k}.`
//! prefixes and load back identically; a committee's first member is exactly the model a
//! one-member recipe trains.

use pmc_describe::features::{self, fixed_units, FeatureNorm, DIM};
use pmc_describe::model::{Context, InputKind, Model, ModelConfig};
use pmc_describe::recipe::{train_recipe, Augment, RecipeParams};
use pmc_describe::Describer;
use pmc_describe::train::TrainParams;
use pmc_sim::{simulate_dataset, SimConfig};

fn cfg(concepts: &[&str]) -> ModelConfig {
    let norm = FeatureNorm { mean: vec![0.0; DIM], std: vec![1.0; DIM] };
    ModelConfig::new(concepts.iter().map(|c| c.to_string()).collect(), 3, 12, Context::Conv, InputKind::Primitives, norm)
        .with_extract(&pmc_primitives::ExtractParams::default())
}

fn sim(n: usize, seed: u64) -> Vec<(pmc_motion::Sequence, pmc_motion::Labels)> {
    let c = SimConfig { exercises: vec!["jump_jack".into(), "squat".into()], reps: [2, 5], ..SimConfig::default() };
    let ds = simulate_dataset(n, &c, seed).unwrap();
    ds.items.iter().map(|it| (features::prepare(&it.sequence).unwrap(), it.labels.clone().unwrap())).collect()
}

#[test]
fn committee_keeps_the_medoid_of_its_members_descriptions_and_round_trips() {
    let members: Vec<Model> = (0..3).map(|s| Model::init(cfg(&["a", "b", "c"]), 10 + s).unwrap()).collect();
    let (seq, _) = sim(1, 3).remove(0);
    let units = fixed_units(&seq, 8);
    let each: Vec<_> = members.iter().map(|m| Describer::new(m).describe_units(&seq, &units).unwrap()).collect();
    let toks: Vec<Vec<String>> = each.iter().map(|d| d.tokens()).collect();
    assert!(toks.iter().any(|t| t != &toks[0]), "the members should disagree somewhere: {toks:?}");
    // The medoid by brute force.
    let dist = |i: usize| -> usize { toks.iter().map(|b| pmc_describe::metrics::edit_distance(&toks[i], b)).sum() };
    let want = (0..3).min_by_key(|&i| (dist(i), i)).unwrap();
    let mut it = members.into_iter();
    let first = it.next().unwrap();
    let com = Model::committee(first, it.collect()).unwrap();
    assert_eq!(com.num_voters(), 3);
    assert_eq!(com.config.voters.len(), 2);
    let d = Describer::new(&com).describe_units(&seq, &units).unwrap();
    assert_eq!(d, each[want]);
    // The first member alone is the first model's description.
    let single = com.without_voters().unwrap();
    assert_eq!(single.num_voters(), 1);
    assert!(single.config.voters.is_empty());
    assert_eq!(Describer::new(&single).describe_units(&seq, &units).unwrap(), each[0]);
    // Saved in one file; loaded back, every member and the committee's choice are identical.
    let dir = std::env::temp_dir().join(format!("pmc-committee-test-{}", std::process::id()));
    com.save_dir(&dir).unwrap();
    let back = Model::load_dir(&dir).unwrap();
    assert_eq!(back.num_voters(), 3);
    assert_eq!(Describer::new(&back).describe_units(&seq, &units).unwrap(), d);
    for (a, b) in back.voters().iter().zip(com.voters()) {
        let f = vec![0.25f32; 5 * DIM];
        assert_eq!(a.logits(&f).unwrap(), b.logits(&f).unwrap());
    }
    // A config that promises a voter whose tensors are missing is refused, naming it.
    let text = std::fs::read_to_string(dir.join("config.json")).unwrap();
    let weights = std::fs::read(dir.join("model.safetensors")).unwrap();
    let one = Model::init(cfg(&["a", "b", "c"]), 1).unwrap();
    one.save_dir(&dir).unwrap();
    let single_text = std::fs::read_to_string(dir.join("config.json")).unwrap();
    assert!(!single_text.contains("voters"), "a single model's config has no voters field");
    std::fs::write(dir.join("config.json"), &text).unwrap();
    let err = Model::load_dir(&dir).err().expect("missing voter tensors");
    assert!(err.to_string().contains("voter 1"), "{err}");
    // And the committee's own file pair loads.
    assert!(Model::from_bytes(&text, &weights).is_ok());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn mismatched_voters_are_refused() {
    let a = Model::init(cfg(&["a", "b", "c"]), 0).unwrap();
    let b = Model::init(cfg(&["a", "b"]), 1).unwrap();
    assert!(Model::committee(a, vec![b]).is_err(), "different concepts");
    let a = Model::init(cfg(&["a", "b"]), 0).unwrap();
    let c = cfg(&["a", "b"]).with_extract(&pmc_primitives::ExtractParams::without_period_prior());
    let b = Model::init(c, 1).unwrap();
    assert!(Model::committee(a, vec![b]).is_err(), "different extraction");
    // A voter that is itself a committee.
    let inner = Model::committee(Model::init(cfg(&["a", "b"]), 2).unwrap(), vec![Model::init(cfg(&["a", "b"]), 3).unwrap()]).unwrap();
    assert!(Model::committee(Model::init(cfg(&["a", "b"]), 4).unwrap(), vec![inner]).is_err());
}

#[test]
fn a_committees_first_member_is_the_one_member_recipes_model() {
    let train = sim(8, 5);
    let concepts = vec!["jump_jack".to_string(), "squat".to_string()];
    let p = RecipeParams {
        ws: 3,
        hidden: 12,
        augment: Augment { stretches: vec![1.0], mirror: false, crops_per_video: 1, mixes: 2, ..Augment::default() },
        train: TrainParams { max_epochs: 2, patience: 1, ..TrainParams::default() },
        phase: Some(pmc_describe::phase::PhaseConfig { epochs: 1, ..Default::default() }),
        seed: 7,
        ..RecipeParams::default()
    };
    let (one, _) = train_recipe(&train, None, &concepts, &p, &mut |_, _| {}).unwrap();
    let (com, rep) = train_recipe(&train, None, &concepts, &RecipeParams { committee: 2, ..p.clone() }, &mut |_, _| {}).unwrap();
    assert_eq!(com.num_voters(), 2);
    assert_eq!(rep.best_epochs.len(), 2, "one training per member");
    let f = vec![0.1f32; 6 * DIM];
    assert_eq!(com.logits(&f).unwrap(), one.logits(&f).unwrap(), "member 0 is the one-member model");
    assert_eq!(com.config.norm, one.config.norm);
    // The second member has its own seed, so its own network.
    assert_ne!(com.voters()[0].logits(&f).unwrap(), one.logits(&f).unwrap());
    let (seq, _) = &train[0];
    let ph = |m: &Model| m.phase().unwrap().predict(seq).unwrap();
    assert_eq!(ph(&com), ph(&one));
}
