//! The classifier learns (overfits) a tiny set, round-trips through its files, and rejects bad input.
//! Run in release mode (`cargo test --release -p pmc-eval`) to keep it fast.

use pmc_eval::classifier::{train, Classifier, ClassifierConfig, TrainOptions};
use pmc_eval::data::Repetition;
use pmc_eval::metrics::Poses;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Class 0: joint 0 moves right and back; class 1: joint 1 moves down and back; class 2: joints 2
/// and 3 circle. 4 noisy repetitions of each, 20-40 frames, 13 joints.
fn tiny_set() -> Vec<Repetition> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut out = Vec::new();
    for class in 0..3 {
        for k in 0..4 {
            let n = rng.random_range(20..40);
            let poses: Poses = (0..n)
                .map(|t| {
                    let ph = t as f64 / (n - 1) as f64 * std::f64::consts::PI;
                    (0..13)
                        .map(|j| {
                            let mut p = [100.0 + 25.0 * j as f64, 150.0 + 20.0 * j as f64];
                            match (class, j) {
                                (0, 0) => p[0] += 120.0 * ph.sin(),
                                (1, 1) => p[1] += 120.0 * ph.sin(),
                                (2, 2) | (2, 3) => {
                                    p[0] += 60.0 * (2.0 * ph).cos();
                                    p[1] += 60.0 * (2.0 * ph).sin();
                                }
                                _ => {}
                            }
                            [p[0] + rng.random_range(-3.0..3.0), p[1] + rng.random_range(-3.0..3.0)]
                        })
                        .collect()
                })
                .collect();
            out.push(Repetition { video: k, class, start: 0, end: n, poses });
        }
    }
    out
}

fn config() -> ClassifierConfig {
    ClassifierConfig::new(vec!["a".into(), "b".into(), "c".into()], 13)
}

#[test]
fn overfits_a_tiny_set_and_round_trips() {
    let reps = tiny_set();
    let opts = TrainOptions { epochs: 60, batch: 12, lr: 3e-3, weight_decay: 0.0, seed: 1, crop: 0.0 };
    let mut losses = Vec::new();
    let (model, rep) = train(config(), &reps, &opts, &mut |_, l| losses.push(l)).unwrap();
    assert_eq!(losses.len(), 60);
    assert!(losses[0] > 0.5, "first loss {}", losses[0]);
    assert!(rep.final_train_loss < 0.1, "final loss {} (losses {:?})", rep.final_train_loss, losses);
    assert_eq!(rep.train_accuracy, 1.0);
    // Architecture of the protocol: the feature is 30-dimensional.
    let refs: Vec<&Poses> = reps.iter().map(|r| &r.poses).collect();
    let (f, p) = model.features(&refs).unwrap();
    assert_eq!(f[0].len(), 30);
    assert!(f.iter().flatten().all(|v| v.abs() <= 1.0));
    assert_eq!(p, reps.iter().map(|r| r.class).collect::<Vec<_>>());
    // Same seed, same model; files round-trip to the same features.
    let (model2, _) = train(config(), &reps, &opts, &mut |_, _| {}).unwrap();
    assert_eq!(model2.features(&refs).unwrap().0, f);
    let dir = tempfile::tempdir().unwrap();
    model.save_dir(dir.path()).unwrap();
    let back = Classifier::load_dir(dir.path()).unwrap();
    assert_eq!(back.features(&refs).unwrap().0, f);
}

#[test]
fn bad_inputs_are_errors() {
    let model = Classifier::init(config(), 0).unwrap();
    let bad: Poses = vec![vec![[0.0, 0.0]; 5]; 3];
    assert!(model.features(&[&bad]).is_err());
    let nan: Poses = vec![vec![[f64::NAN, 0.0]; 13]; 3];
    assert!(model.features(&[&nan]).is_err());
    assert!(Classifier::from_bytes("{}", &[]).is_err());
    let mut c = config();
    c.hidden = 0;
    assert!(Classifier::init(c, 0).is_err());
    assert!(train(config(), &[], &TrainOptions::default(), &mut |_, _| {}).is_err());
}

#[test]
fn log_probabilities_and_clip_accuracy() {
    // Two units per clip: clip id = class * 2 + k / 2.
    let reps: Vec<Repetition> = tiny_set().into_iter().map(|mut r| { r.video = r.class * 2 + r.video / 2; r }).collect();
    let opts = TrainOptions { epochs: 60, batch: 4, lr: 3e-3, ..TrainOptions::default() };
    let (m, _) = train(config(), &reps, &opts, &mut |_, _| {}).unwrap();
    let poses: Vec<&Poses> = reps.iter().map(|r| &r.poses).collect();
    let lp = m.log_probs(&poses).unwrap();
    assert_eq!(lp.len(), reps.len());
    for row in &lp {
        assert_eq!(row.len(), 3);
        let total: f64 = row.iter().map(|v| v.exp()).sum();
        assert!((total - 1.0).abs() < 1e-4, "probabilities sum to {total}");
    }
    let (unit_acc, _) = m.accuracy(&reps).unwrap();
    let (clip_acc, per, n) = m.clip_accuracy(&reps).unwrap();
    assert_eq!(n, 6);
    assert_eq!(per.len(), 3);
    // A clip's prediction is the argmax of its summed log-probabilities.
    let mut hits = 0;
    for clip in 0..6 {
        let rows: Vec<&Vec<f64>> = reps.iter().zip(&lp).filter(|(r, _)| r.video == clip).map(|(_, l)| l).collect();
        let sum: Vec<f64> = (0..3).map(|c| rows.iter().map(|r| r[c]).sum()).collect();
        let pred = (0..3).max_by(|&a, &b| sum[a].total_cmp(&sum[b])).unwrap();
        hits += usize::from(pred == clip / 2);
    }
    assert!((clip_acc - hits as f64 / 6.0).abs() < 1e-12);
    assert!(unit_acc > 0.9 && clip_acc > 0.9, "unit {unit_acc}, clip {clip_acc}");
    assert!(m.clip_accuracy(&[]).is_err());
}
