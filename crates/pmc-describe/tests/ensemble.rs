//! Configs saved by versions that had ensembles: `"members": 1` (a single network, as in the
//! bundled model) loads unchanged; `"members": N > 1`, at the top or in a committee voter, is
//! refused with a message saying what to do.

use pmc_describe::features::{FeatureNorm, DIM};
use pmc_describe::model::{Context, InputKind, ModelConfig};
use pmc_describe::Model;

fn cfg() -> ModelConfig {
    let norm = FeatureNorm { mean: vec![0.0; DIM], std: vec![1.0; DIM] };
    ModelConfig::new(vec!["a".into(), "b".into(), "c".into()], 3, 12, Context::Conv, InputKind::Primitives, norm)
        .with_extract(&pmc_primitives::ExtractParams::default())
}

#[test]
fn saved_ensembles_are_refused_and_single_networks_load() {
    let one = Model::init(cfg(), 0).unwrap();
    let dir = std::env::temp_dir().join(format!("pmc-ensemble-old-{}", std::process::id()));
    one.save_dir(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("config.json")).unwrap();
    let weights = std::fs::read(dir.join("model.safetensors")).unwrap();
    let with = |members: &str| text.replacen("\"format\"", &format!("\"members\": {members},\n  \"format\""), 1);
    let f = vec![0.25f32; 4 * DIM];
    let back = Model::from_bytes(&with("1"), &weights).unwrap();
    assert_eq!(back.logits(&f).unwrap(), one.logits(&f).unwrap());
    let err = Model::from_bytes(&with("3"), &weights).err().expect("an ensemble config");
    assert!(err.to_string().contains("ensemble of 3 networks") && err.to_string().contains("retrain"), "{err}");
    // The bundled committee's configs carry "members": 1 in every voter.
    let com = Model::committee(Model::init(cfg(), 1).unwrap(), vec![Model::init(cfg(), 2).unwrap()]).unwrap();
    com.save_dir(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("config.json")).unwrap();
    let weights = std::fs::read(dir.join("model.safetensors")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["voters"][0]["members"] = serde_json::json!(1);
    assert!(Model::from_bytes(&v.to_string(), &weights).is_ok());
    v["voters"][0]["members"] = serde_json::json!(2);
    assert!(Model::from_bytes(&v.to_string(), &weights).err().unwrap().to_string().contains("ensemble of 2"));
    std::fs::remove_dir_all(&dir).ok();
}
