//! Ensembles: probabilities averaged over members, saved in one safetensors file with prefixed
//! member tensors, loaded back identically; members of different configs are refused.

use pmc_describe::ctc::log_softmax;
use pmc_describe::features::{FeatureNorm, DIM};
use pmc_describe::model::{Context, InputKind, Model, ModelConfig};

fn cfg(ws: usize) -> ModelConfig {
    let norm = FeatureNorm { mean: vec![0.0; DIM], std: vec![1.0; DIM] };
    ModelConfig::new(vec!["a".into(), "b".into(), "c".into()], ws, 12, Context::Conv, InputKind::Primitives, norm)
        .with_extract(&pmc_primitives::ExtractParams::default())
}

fn feats(k: usize) -> Vec<f32> {
    (0..k * DIM).map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0).collect()
}

#[test]
fn ensemble_averages_probabilities_and_round_trips_through_files() {
    let members: Vec<Model> = (0..3).map(|s| Model::init(cfg(3), s).unwrap()).collect();
    let f = feats(7);
    let singles: Vec<Vec<f64>> = members
        .iter()
        .map(|m| {
            let (z, t, v) = m.logits(&f).unwrap();
            log_softmax(&z, t, v).into_iter().map(f64::exp).collect()
        })
        .collect();
    let mut it = members.into_iter();
    let first = it.next().unwrap();
    let ens = Model::ensemble(first, it.collect()).unwrap();
    assert_eq!(ens.num_members(), 3);
    assert_eq!(ens.config.members, 3);
    let (z, t, v) = ens.logits(&f).unwrap();
    assert_eq!((t, v), (13, 4));
    let p: Vec<f64> = log_softmax(&z, t, v).into_iter().map(f64::exp).collect();
    for i in 0..p.len() {
        let mean = (singles[0][i] + singles[1][i] + singles[2][i]) / 3.0;
        assert!((p[i] - mean).abs() < 1e-5, "position {i}: {} vs {mean}", p[i]);
    }
    // The ensemble differs from its first member (else averaging did nothing).
    assert!(p.iter().zip(&singles[0]).any(|(a, b)| (a - b).abs() > 1e-4));
    let dir = std::env::temp_dir().join(format!("pmc-ensemble-test-{}", std::process::id()));
    ens.save_dir(&dir).unwrap();
    let back = Model::load_dir(&dir).unwrap();
    assert_eq!(back.num_members(), 3);
    assert_eq!(back.logits(&f).unwrap().0, z);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn mismatched_members_and_bad_member_counts_are_errors() {
    let a = Model::init(cfg(3), 0).unwrap();
    let b = Model::init(cfg(5), 1).unwrap();
    assert!(Model::ensemble(a, vec![b]).is_err());
    let mut c = cfg(3);
    c.members = 2;
    assert!(Model::init(c.clone(), 0).is_err(), "init builds one network");
    c.members = 0;
    assert!(Model::init(c, 0).is_err());
    // A config that announces 2 members with weights for one is refused when loading.
    let one = Model::init(cfg(3), 0).unwrap();
    let dir = std::env::temp_dir().join(format!("pmc-ensemble-bad-{}", std::process::id()));
    one.save_dir(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("config.json")).unwrap().replace("\"members\": 1", "\"members\": 2");
    std::fs::write(dir.join("config.json"), text).unwrap();
    let err = Model::load_dir(&dir).err().expect("missing member tensors");
    assert!(err.to_string().contains("member1."), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
