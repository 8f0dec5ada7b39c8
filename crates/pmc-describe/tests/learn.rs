//! A tiny model trained on synthetic primitive sequences learns to count and to name concepts;
//! model files round-trip; missing or corrupt model files are errors.

use pmc_describe::features::{Unit, J};
use pmc_describe::model::{Context, InputKind, Model, ModelConfig};
use pmc_describe::Describer;
use pmc_describe::train::{example, fit_norm, train, TrainParams};
use pmc_primitives::ExtractParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A unit whose joints move along a concept- and phase-specific pattern.
fn unit(concept: usize, phase: usize, start: usize, rng: &mut ChaCha8Rng) -> Unit {
    let len = rng.random_range(6..10);
    let curves = (0..J)
        .map(|j| {
            let base = [100.0 + 20.0 * j as f64, 100.0 + 25.0 * j as f64];
            let amp = 40.0 * ((concept * 7 + phase * 3 + j) % 5) as f64 / 4.0;
            let dir = if (j + concept) % 2 == 0 { 1.0 } else { -1.0 };
            let mut c = [[0.0; 2]; 4];
            for (k, p) in c.iter_mut().enumerate() {
                let u = k as f64 / 3.0;
                p[0] = base[0] + dir * amp * (u + phase as f64) + rng.random_range(-4.0..4.0);
                p[1] = base[1] + amp * (1.0 - u) * concept as f64 + rng.random_range(-4.0..4.0);
            }
            c
        })
        .collect();
    Unit { start_frame: start, end_frame: start + len, curves }
}

/// A sequence of `reps` repetitions per block; concept c has c + 2 units per repetition.
fn sequence(blocks: &[(usize, usize)], rng: &mut ChaCha8Rng) -> (Vec<Unit>, Vec<String>) {
    let mut units = Vec::new();
    let mut tokens = Vec::new();
    let mut t = 0;
    let idle = |t: &mut usize, units: &mut Vec<Unit>, rng: &mut ChaCha8Rng| {
        let u = unit(9, 0, *t, rng);
        *t = u.end_frame;
        units.push(u);
    };
    idle(&mut t, &mut units, rng);
    for &(c, n) in blocks {
        for _ in 0..n {
            for ph in 0..c + 2 {
                let u = unit(c, ph, t, rng);
                t = u.end_frame;
                units.push(u);
            }
            tokens.push(format!("c{c}"));
        }
    }
    idle(&mut t, &mut units, rng);
    (units, tokens)
}

fn concepts() -> Vec<String> {
    vec!["c0".into(), "c1".into()]
}

fn random_blocks(rng: &mut ChaCha8Rng) -> Vec<(usize, usize)> {
    let first = rng.random_range(0..2);
    let mut b = vec![(first, rng.random_range(1..7))];
    if rng.random_bool(0.5) {
        b.push((1 - first, rng.random_range(1..7)));
    }
    b
}

#[test]
fn tiny_model_learns_to_count() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let make = |n: usize, rng: &mut ChaCha8Rng| {
        (0..n)
            .map(|_| {
                let (u, t) = sequence(&random_blocks(rng), rng);
                (u, t)
            })
            .collect::<Vec<_>>()
    };
    let tr = make(120, &mut rng);
    let va = make(20, &mut rng);
    let te = make(40, &mut rng);
    let ex = |d: &[(Vec<Unit>, Vec<String>)]| d.iter().map(|(u, t)| example(u, t, &concepts()).unwrap()).collect::<Vec<_>>();
    let (tr_ex, va_ex) = (ex(&tr), ex(&va));
    let cfg = ModelConfig::new(concepts(), 5, 32, Context::Conv, InputKind::Primitives, fit_norm(&tr_ex)).with_extract(&ExtractParams::default());
    let mut model = Model::init(cfg, 1).unwrap();
    let p = TrainParams { max_epochs: 25, patience: 25, seed: 3, ..TrainParams::default() };
    let rep = train(&mut model, &tr_ex, &va_ex, &p, &mut |_| {}).unwrap();
    assert!(rep.best_val_loss < rep.epochs[0].val_loss);
    let mut exact = 0;
    for (u, t) in &te {
        let d = Describer::new(&model).decode(u, "t", u.last().unwrap().end_frame).unwrap();
        if d.tokens() == *t {
            exact += 1;
        }
        // Repetition spans are ordered and inside the sequence.
        let reps: Vec<_> = d.program.iter().flat_map(|b| b.repetitions.iter()).collect();
        for w in reps.windows(2) {
            assert!(w[0].start_frame < w[1].start_frame);
        }
    }
    assert!(exact >= 32, "only {exact}/40 exact transcripts");
    // Determinism: same seed, same model.
    let cfg2 = model.config.clone();
    let mut m2 = Model::init(cfg2, 1).unwrap();
    train(&mut m2, &tr_ex, &va_ex, &p, &mut |_| {}).unwrap();
    let (z1, _, _) = model.logits(&model.features(&te[0].0).unwrap()).unwrap();
    let (z2, _, _) = m2.logits(&m2.features(&te[0].0).unwrap()).unwrap();
    assert_eq!(z1, z2);
    // Save / load round trip gives the same outputs.
    let dir = std::env::temp_dir().join(format!("pmc-describe-test-{}", std::process::id()));
    model.save_dir(&dir).unwrap();
    let m3 = Model::load_dir(&dir).unwrap();
    let (z3, _, _) = m3.logits(&m3.features(&te[0].0).unwrap()).unwrap();
    assert_eq!(z1, z3);
    // Corrupt weights, missing files, bad config.
    std::fs::write(dir.join("model.safetensors"), b"not a safetensors file").unwrap();
    assert!(Model::load_dir(&dir).is_err());
    std::fs::remove_file(dir.join("model.safetensors")).unwrap();
    assert!(Model::load_dir(&dir).is_err());
    assert!(Model::from_bytes("{\"format\": 3}", b"").is_err());
    assert!(Model::load_dir(std::path::Path::new("/nonexistent/pmc-model")).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn attention_context_runs_and_bad_features_are_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (u, t) = sequence(&[(0, 2)], &mut rng);
    let e = example(&u, &t, &concepts()).unwrap();
    let cfg = ModelConfig::new(concepts(), 3, 16, Context::Attention, InputKind::Primitives, fit_norm(&[e])).with_extract(&ExtractParams::default());
    let model = Model::init(cfg, 0).unwrap();
    let d = Describer::new(&model).beam(4).decode(&u, "x", 100).unwrap();
    assert_eq!(d.num_frames, 100);
    assert!(Describer::new(&model).beam(4).decode(&[], "x", 0).is_err());
    assert!(model.logits(&[1.0; 5]).is_err());
    // The hidden state after the context: one row of `hidden` values per unit.
    let f = model.features(&u).unwrap();
    let (h, k, w) = model.hidden_states(&f).unwrap();
    assert_eq!((k, w, h.len()), (u.len(), 16, u.len() * 16));
    assert!(h.iter().all(|x| x.is_finite()));
    assert!(model.hidden_states(&[1.0; 5]).is_err());
    assert!(example(&u, &["nope".to_string()], &concepts()).is_err());
    let mut bad = ModelConfig::new(concepts(), 4, 16, Context::Conv, InputKind::Primitives, model.config.norm.clone()).with_extract(&ExtractParams::default());
    assert!(Model::init(bad.clone(), 0).is_err());
    bad.ws = 3;
    // A primitive model must carry its extraction parameters, and valid ones.
    let mut no_ep = bad.clone();
    no_ep.extract = None;
    assert!(Model::init(no_ep, 0).is_err());
    let mut bad_ep = bad.clone();
    bad_ep.extract = Some(serde_json::json!({"min_len": 0}));
    assert!(Model::init(bad_ep, 0).is_err());
    // Saved parameters win over today's defaults; missing fields take the unsaved baseline, in
    // which knobs added after the first models are off (a model saved before the period prior
    // existed runs without it although today's default has it on).
    let mut partial = bad.clone();
    partial.extract = Some(serde_json::json!({"lambda": 1234.0}));
    let ep = partial.extract_params().unwrap();
    assert_eq!(ep.lambda, 1234.0);
    assert_eq!(ep.max_len, ExtractParams::default().max_len);
    assert!(ExtractParams::default().period_prior > 0.0);
    assert_eq!(ep.period_prior, 0.0);
    bad.concepts.clear();
    assert!(Model::init(bad, 0).is_err());
}
