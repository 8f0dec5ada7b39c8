//! The targets on all of repcount_dev at default settings (skipped, with a printed reason,
//! when the shared data is absent). Run in release: `cargo test --release -p pmc-primitives`.

use pmc_primitives::{extract_detailed, DatasetStats, Error, ExtractParams, StatsAccumulator};
use std::path::PathBuf;

fn measure() -> Option<DatasetStats> {
    measure_with(&ExtractParams::default())
}

fn measure_with(params: &ExtractParams) -> Option<DatasetStats> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/repcount_dev");
    if !dir.join("index.csv").is_file() {
        println!("skipped: {} not found", dir.display());
        return None;
    }
    let ds = pmc_io::read_repcount(&dir).expect("read repcount_dev");
    let mut acc = StatsAccumulator::new();
    let mut skipped = 0;
    for it in &ds.items {
        match extract_detailed(&it.sequence, params) {
            Ok(ex) => {
                ex.program.validate().unwrap();
                assert_eq!(ex.program.max_boundary_gap(), 0.0);
                acc.add(&ex, it.labels.as_ref());
            }
            // test534.mp4 has no detected frame at all: nothing to extract or to measure against.
            Err(Error::NoDetections { .. }) => skipped += 1,
            Err(e) => panic!("{}: {e}", it.sequence.source.name),
        }
    }
    assert!(skipped <= 1, "{skipped} sequences without detections");
    let d = acc.finish();
    println!("{d:#?}");
    Some(d)
}

#[test]
fn repcount_dev_error_and_count_targets() {
    let Some(d) = measure() else { return };
    assert!(d.error_raw_mean <= 5.5, "mean error vs raw {}", d.error_raw_mean);
    assert!(d.error_raw_median <= 3.5, "median error vs raw {}", d.error_raw_median);
    assert!(d.error_clean_mean <= d.error_raw_mean, "cleaned {} raw {}", d.error_clean_mean, d.error_raw_mean);
    let m = d.primitives_per_repetition_median;
    assert!((2.0..=4.0).contains(&m), "median primitives per repetition {m}");
}

/// The consistency target at the defaults (lambda 17000, anchored period prior 32): at least 60%
/// of the labelled repetitions have their sequence's most frequent primitive count. Together with
/// the test above, every target of the issue holds at once at the defaults.
#[test]
fn repcount_dev_mode_consistency_target() {
    let Some(d) = measure() else { return };
    assert!(d.repetitions_at_mode_fraction >= 0.6, "at-mode fraction {}", d.repetitions_at_mode_fraction);
}

/// Without the period prior ([`ExtractParams::without_period_prior`]) fewer repetitions are at
/// their sequence's mode than with it: the prior is what the consistency target relies on.
#[test]
fn repcount_dev_without_prior_is_less_consistent() {
    let Some(old) = measure_with(&ExtractParams::without_period_prior()) else { return };
    let Some(new) = measure() else { return };
    assert!(old.repetitions_at_mode_fraction < new.repetitions_at_mode_fraction, "{} vs {}", old.repetitions_at_mode_fraction, new.repetitions_at_mode_fraction);
}
