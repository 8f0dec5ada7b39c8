//! `pmc concepts add`: a tiny model trained here on simulated squats, jumping jacks and front
//! raises (`pmc simulate` + `pmc train`, a few seconds in release mode) is taught `lunge` from one
//! simulated clip; the taught model names another lunge clip, synthesises lunges from its
//! concepts.json and can be taught again; every refusal is one line, exit code 2, and writes
//! nothing. Needs no data outside the repository.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

fn pmc_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pmc")).args(args).current_dir(dir).output().expect("run pmc")
}

fn ok(o: Output) -> String {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// The directory shared by the tests: the tiny base model `tiny`, the example clips `lunge1.json`
/// (6 lunges), `lunge2.json` (5), `knees.json` (6 high knees) and `still.json` (150 frames of one
/// pose). Built once per test run.
fn fixture() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("pmc-concepts-add-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let t0 = std::time::Instant::now();
        ok(pmc_in(&d, &["simulate", "-o", "sim", "--sequences", "30", "--exercises", "squat,jump_jack,front_raise", "--multi-fraction", "0", "--seed", "2", "--quiet"]));
        ok(pmc_in(&d, &["train", "sim", "-o", "tiny", "--synthetic", "0", "--epochs", "4", "--hidden", "16", "--no-augment", "--committee", "1", "--seed", "1", "--quiet"]));
        eprintln!("tiny model trained in {:.1} s", t0.elapsed().as_secs_f64());
        for (program, seed, file) in [("lunge x6", "5", "lunge1.json"), ("lunge x5", "6", "lunge2.json"), ("high_knees x6", "11", "knees.json")] {
            ok(pmc_in(&d, &["simulate", "--program", program, "--seed", seed, "-o", file, "--quiet"]));
        }
        // A still clip: the first pose of lunge1.json held for 150 frames.
        let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("lunge1.json")).unwrap()).unwrap();
        let first = v["frames"][0].clone();
        v["frames"] = serde_json::Value::Array(vec![first; 150]);
        v.as_object_mut().unwrap().remove("labels");
        std::fs::write(d.join("still.json"), v.to_string()).unwrap();
        d
    })
}

/// Tests using the fixture; the last to finish removes it.
const FIXTURE_TESTS: usize = 2;
static FINISHED: AtomicUsize = AtomicUsize::new(0);

fn finished() {
    if FINISHED.fetch_add(1, Ordering::SeqCst) + 1 == FIXTURE_TESTS {
        let _ = std::fs::remove_dir_all(fixture());
    }
}

/// The concept names of a one-line program (`lunge x3 (4.1-9.3 s); squat x2 (...)`).
fn names(program: &str) -> Vec<String> {
    program.split(';').filter_map(|b| b.split_whitespace().next()).map(str::to_string).collect()
}

#[test]
fn a_taught_model_names_and_synthesises_the_new_concept_and_can_be_taught_again() {
    let d = fixture();
    let _ = std::fs::remove_dir_all(d.join("out"));
    let _ = std::fs::remove_dir_all(d.join("out2"));
    let t0 = std::time::Instant::now();
    let text = ok(pmc_in(d, &["concepts", "add", "lunge", "lunge1.json", "--model", "tiny", "-o", "out"]));
    eprintln!("concepts add: {:.2} s\n{text}", t0.elapsed().as_secs_f64());
    assert!(text.starts_with("taught 'lunge' from 1 example ("), "{text}");
    assert!(text.contains("read by the base model as ") && text.contains("-> out"), "{text}");
    assert!(text.contains("library: 'lunge' learnt from"), "{text}");
    for f in ["config.json", "model.safetensors", "concepts.json"] {
        assert!(d.join("out").join(f).is_file(), "{f}");
    }
    // Same network, a vocabulary with the taught prototype, and the provenance in the notes.
    assert_eq!(std::fs::read(d.join("tiny/model.safetensors")).unwrap().len(), std::fs::read(d.join("out/model.safetensors")).unwrap().len());
    let cfg: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("out/config.json")).unwrap()).unwrap();
    let protos = cfg["vocabulary"]["prototypes"].as_array().unwrap();
    assert!(protos.iter().any(|p| p["concept"] == "lunge" && p["taught"] == true), "{protos:?}");
    assert_eq!(cfg["concepts"].as_array().unwrap().len(), 3, "the network's concepts are unchanged");
    let taught = &cfg["notes"]["taught"][0];
    assert_eq!(taught["concept"], "lunge");
    assert_eq!(taught["examples"][0], "lunge1.json");
    // Another lunge clip: every block has a confidence, and where the base model cannot name it
    // the taught one names it lunge (a taught match keeps its name at any threshold; the base
    // model is judged at 0.25).
    let conf = |model: &str| -> f64 {
        let v: serde_json::Value = serde_json::from_str(&ok(pmc_in(d, &["describe", "lunge2.json", "--model", model, "--json"]))).unwrap();
        let blocks = v["program"].as_array().unwrap();
        assert!(!blocks.is_empty(), "{v}");
        blocks.iter().map(|b| b["confidence"].as_f64().expect("each block has a confidence")).fold(0.0, f64::max)
    };
    let (before, after) = (conf("tiny"), conf("out"));
    assert!((0.0..=1.0).contains(&before) && (0.0..=1.0).contains(&after), "confidence {before} before teaching, {after} after");
    let base = ok(pmc_in(d, &["describe", "lunge2.json", "--model", "tiny", "--min-confidence", "0.25"]));
    assert!(!base.contains("lunge"), "{base}");
    let taught = ok(pmc_in(d, &["describe", "lunge2.json", "--model", "out", "--min-confidence", "0.25"]));
    assert_eq!(names(&taught), vec!["lunge"], "described as {taught}");
    // --min-confidence 1 calls every block unknown, but for those a taught concept matches.
    let strict = ok(pmc_in(d, &["describe", "lunge2.json", "--model", "tiny", "--min-confidence", "1"]));
    assert_eq!(names(&strict), vec!["unknown"], "{strict}");
    let strict = ok(pmc_in(d, &["describe", "lunge2.json", "--model", "out", "--min-confidence", "1"]));
    assert_eq!(names(&strict), vec!["lunge"], "{strict}");
    // The library beside the model synthesises it.
    let syn = ok(pmc_in(d, &["synthesize", "lunge x3", "--model", "out", "-o", "lunges.json"]));
    assert!(syn.contains("3 repetitions"), "{syn}");
    // A second add on the first's output keeps both.
    let text2 = ok(pmc_in(d, &["concepts", "add", "high_knees", "knees.json", "--frames", "0-299", "--model", "out", "-o", "out2"]));
    assert!(text2.starts_with("taught 'high_knees' from 1 example"), "{text2}");
    let cfg2: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("out2/config.json")).unwrap()).unwrap();
    let t2 = cfg2["notes"]["taught"].as_array().unwrap();
    assert_eq!(t2.iter().map(|t| t["concept"].as_str().unwrap()).collect::<Vec<_>>(), vec!["lunge", "high_knees"]);
    assert_eq!(t2[1]["frames"], "0-299");
    assert_eq!(t2[1]["base"], "out");
    let both = ok(pmc_in(d, &["synthesize", "lunge x2; high_knees x2", "--model", "out2", "-o", "both.json"]));
    assert!(both.contains("4 repetitions"), "{both}");
    // A directory holding only a model's files is replaced whole.
    ok(pmc_in(d, &["concepts", "add", "lunge", "lunge1.json", "--model", "tiny", "-o", "out2"]));
    let cfg3: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("out2/config.json")).unwrap()).unwrap();
    assert_eq!(cfg3["notes"]["taught"].as_array().unwrap().len(), 1);
    finished();
}

#[test]
fn refusals_are_one_line_and_write_nothing() {
    let d = fixture();
    // A base model without a vocabulary, and one whose library knows a concept its network does not.
    let copy = |to: &str| {
        std::fs::create_dir_all(d.join(to)).unwrap();
        for f in ["config.json", "model.safetensors"] {
            std::fs::copy(d.join("tiny").join(f), d.join(to).join(f)).unwrap();
        }
    };
    copy("novocab");
    let mut cfg: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("novocab/config.json")).unwrap()).unwrap();
    cfg.as_object_mut().unwrap().remove("vocabulary");
    std::fs::write(d.join("novocab/config.json"), cfg.to_string()).unwrap();
    copy("withlib");
    let lib = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/default/concepts.json");
    std::fs::copy(lib, d.join("withlib/concepts.json")).unwrap();
    std::fs::write(d.join("garbage.json"), "not keypoints").unwrap();
    let cases: [(&[&str], &str); 11] = [
        (&["lunge", "lunge1.json", "--frames", "0-19"], "lunge1.json: too short to teach from (20 frames"),
        (&["lunge", "still.json"], "still.json: no repetition found"),
        (&["squat", "lunge1.json"], "already knows a concept named 'squat'"),
        (&["Bad-Name", "lunge1.json"], "'Bad-Name' is not a valid concept name"),
        (&["unknown", "lunge1.json"], "'unknown' is reserved"),
        (&["lunge", "missing.json"], "missing.json"),
        (&["lunge", "garbage.json"], "garbage.json"),
        (&["lunge", "lunge1.json", "--frames", "100-5000"], "lunge1.json: frames 100-5000 are outside its 352 frames"),
        (&["lunge", "lunge1.json", "--model", "novocab"], "novocab has no open vocabulary"),
        (&["push_up", "lunge1.json", "--model", "withlib"], "the concept library of withlib already has a concept named 'push_up'"),
        (&["lunge", "lunge1.json", "--model", "tiny", "-o", "tiny"], "is also an input"),
    ];
    for (args, want) in cases {
        let _ = std::fs::remove_dir_all(d.join("bad"));
        let mut all = vec!["concepts", "add"];
        all.extend_from_slice(args);
        if !args.contains(&"--model") {
            all.extend_from_slice(&["--model", "tiny"]);
        }
        if !args.contains(&"-o") {
            all.extend_from_slice(&["-o", "bad"]);
        }
        let o = pmc_in(d, &all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{all:?}: {err}");
        assert!(err.contains(want), "{all:?}: {err}");
        assert!(!d.join("bad").exists(), "{all:?} wrote its output");
    }
    // A name the model was taught: taught first, then refused.
    let _ = std::fs::remove_dir_all(d.join("taught"));
    ok(pmc_in(d, &["concepts", "add", "lunge", "lunge1.json", "--model", "tiny", "-o", "taught"]));
    let o = pmc_in(d, &["concepts", "add", "lunge", "lunge2.json", "--model", "taught", "-o", "bad"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("taught was already taught a concept named 'lunge'"), "{err}");
    assert!(!d.join("bad").exists());
    // A directory with other files is not replaced, and keeps them.
    std::fs::create_dir_all(d.join("mine")).unwrap();
    std::fs::write(d.join("mine/notes.txt"), "keep").unwrap();
    let o = pmc_in(d, &["concepts", "add", "lunge", "lunge1.json", "--model", "tiny", "-o", "mine"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds 'notes.txt'"));
    assert_eq!(std::fs::read_dir(d.join("mine")).unwrap().count(), 1);
    // No temporaries of these outputs are left (the other test's may be in flight).
    let stray: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".tmp") && [".bad.", ".mine.", ".tiny.", ".taught."].iter().any(|p| n.starts_with(p)))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
    finished();
}
