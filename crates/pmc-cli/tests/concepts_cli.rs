//! End-to-end checks of synthesis with the bundled concept library: `pmc synthesize` works from any
//! directory with no `--concepts`, its output reads back through `pmc describe`, the round trip
//! command reports its rates, and bad input is one line with exit code 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn pmc_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pmc")).args(args).current_dir(dir).output().expect("run pmc")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmc-concepts-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stdout(o: &Output) -> String {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

#[test]
fn bundled_library_synthesises_from_any_directory_and_describes_back() {
    let d = scratch("synth");
    let out = stdout(&pmc_in(&d, &["synthesize", "jump_jack x3; squat x2", "--seed", "1", "-o", "a.npy"]));
    assert!(out.contains("5 repetitions"), "{out}");
    // Largest joint step is printed; it must respect the continuity bound.
    let step: f64 = out.split("largest joint step ").nth(1).unwrap().split(';').next().unwrap().trim().parse().unwrap();
    assert!(step <= 40.0, "{out}");
    let again = stdout(&pmc_in(&d, &["synthesize", "jump_jack x3; squat x2", "--seed", "1", "-o", "b.npy"]));
    assert!(again.contains("5 repetitions"));
    assert_eq!(std::fs::read(d.join("a.npy")).unwrap(), std::fs::read(d.join("b.npy")).unwrap(), "same seed, same bytes");
    let desc = stdout(&pmc_in(&d, &["describe", "a.npy"]));
    let concepts: Vec<&str> = desc.split(';').map(|b| b.split_whitespace().next().unwrap_or("")).collect();
    assert_eq!(concepts, vec!["jump_jack", "squat"], "described as {desc}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn round_trip_command_reports_rates_and_continuity() {
    let d = scratch("rt");
    let out = stdout(&pmc_in(&d, &["eval", "roundtrip", "--programs", "6", "--seed", "11", "--json"]));
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON report");
    assert_eq!(v["programs"], 6);
    assert_eq!(v["cases"].as_array().unwrap().len(), 6);
    assert_eq!(v["continuous"], 6, "{out}");
    assert!(v["worst_step"].as_f64().unwrap() <= 40.0);
    // On a handful of programs the concepts come back for most (the full 100 are in the README).
    assert!(v["concepts_right"].as_u64().unwrap() >= 4, "{out}");
    let exact = v["exact"].as_u64().unwrap();
    assert!(exact <= v["concepts_right"].as_u64().unwrap());
    // The same seed gives the same report.
    let again = stdout(&pmc_in(&d, &["eval", "roundtrip", "--programs", "6", "--seed", "11", "--json"]));
    assert_eq!(out, again);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_programs_and_libraries_are_one_line_errors() {
    let d = scratch("bad");
    let check = |args: &[&str], needle: &str| {
        let o = pmc_in(&d, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    };
    check(&["synthesize", "jump_jack x3; sqat x2", "-o", "x.npy"], "known:");
    check(&["synthesize", "squat x0", "-o", "x.npy"], "squat");
    std::fs::write(d.join("broken.json"), "{\"format\": \"pmc-concepts/1\", \"concepts\": 3}").unwrap();
    check(&["synthesize", "squat", "--concepts", "broken.json", "-o", "x.npy"], "broken.json");
    check(&["eval", "roundtrip", "--concepts", "missing.json"], "missing.json");
    assert!(!d.join("x.npy").exists(), "no output on error");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bundled_round_trip_meets_its_targets() {
    // The round trip with the bundled model and library (no shared data needed):
    // >= 80% exact transcripts, >= 95% right concepts, continuity on every program.
    let out = Command::new(env!("CARGO_BIN_EXE_pmc"))
        .args(["eval", "roundtrip", "--json"])
        .current_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.."))
        .output()
        .expect("run pmc");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(r["programs"], 100);
    assert!(r["exact"].as_u64().unwrap() >= 80, "exact {}", r["exact"]);
    assert!(r["concepts_right"].as_u64().unwrap() >= 95, "concepts {}", r["concepts_right"]);
    assert_eq!(r["continuous"], 100);
}
