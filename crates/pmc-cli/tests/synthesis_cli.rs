//! End-to-end checks of the start pose of synthesis (`--start real | gaussian`) and of `pmc eval
//! synthesis`'s rows.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn pmc_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pmc")).args(args).current_dir(dir).output().expect("run pmc")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmc-synthesis-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stdout(o: &Output) -> String {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// `../shared/data/repcount_dev`, or `None` after printing why the calling test is skipped.
fn repcount_dev() -> Option<PathBuf> {
    let ds = repo().join("../shared/data/repcount_dev");
    if ds.exists() {
        return Some(ds);
    }
    eprintln!("skipped: {} not found (../shared/data is absent)", ds.display());
    None
}

/// First frame of a float32 T x J x 2 .npy written by `pmc synthesize`.
fn first_frame(path: &Path, joints: usize) -> Vec<f32> {
    let b = std::fs::read(path).unwrap();
    let header = 10 + u16::from_le_bytes([b[8], b[9]]) as usize;
    b[header..header + 8 * joints].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

#[test]
fn bundled_library_stores_no_frames_and_says_so_for_a_real_start() {
    let d = scratch("bundled");
    let lib: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(repo().join("models/default/concepts.json")).unwrap()).unwrap();
    assert_eq!(lib["params"]["start_poses"], "none");
    assert_eq!(lib["params"]["groups"], 1);
    let no_frames = |c: &serde_json::Value| {
        c.get("start_poses").is_none() && c.get("modes").and_then(|m| m.as_array()).is_none_or(|m| m.iter().all(|g| g.get("start_poses").is_none()))
    };
    assert!(lib["concepts"].as_array().unwrap().iter().all(no_frames), "the bundled library must hold no RepCount frame");
    // The default (auto) synthesises from the mean start pose there; real is a one-line error.
    let out = stdout(&pmc_in(&d, &["synthesize", "squat x2", "-o", "a.npy"]));
    assert!(out.contains("2 repetitions"), "{out}");
    let bad = pmc_in(&d, &["synthesize", "squat x2", "--start", "real", "-o", "b.npy"]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("no real start poses") && err.contains("--start gaussian"), "{err}");
    assert!(!d.join("b.npy").exists());
    let bad = pmc_in(&d, &["synthesize", "squat x2", "--start", "mean", "-o", "x.npy"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("auto, gaussian or real"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_learnt_library_starts_on_its_stored_start_poses() {
    if repcount_dev().is_none() {
        return;
    }
    let d = scratch("start");
    let lib_path = d.join("lib.json");
    stdout(&pmc_in(&repo(), &["concepts", "learn", "../shared/data/repcount_dev", "-o", lib_path.to_str().unwrap()]));
    let lib: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&lib_path).unwrap()).unwrap();
    let squat = lib["concepts"].as_array().unwrap().iter().find(|c| c["name"] == "squat").expect("squat");
    // The defaults: three groups, and every occurrence's start pose stored in the group with the
    // nearest mean body.
    let groups: Vec<&serde_json::Value> = std::iter::once(squat).chain(squat["modes"].as_array().expect("further groups").iter()).collect();
    assert_eq!(groups.len(), 3);
    let poses: Vec<Vec<f64>> = groups
        .iter()
        .flat_map(|g| g["start_poses"].as_array().expect("a library learnt with the defaults stores real start poses").iter())
        .map(|p| p.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect())
        .collect();
    assert_eq!(poses.len() as u64, squat["report"]["found"].as_u64().unwrap());
    let joints = poses[0].len() / 2;
    // auto (the default) and real start on a stored pose; gaussian does not.
    for (seed, start) in [("1", "real"), ("2", "real"), ("1", "gaussian"), ("3", "auto"), ("4", "")] {
        let f = format!("{start}{seed}.npy");
        let mut args = vec!["synthesize", "squat x2", "--concepts", "lib.json", "--seed", seed, "-o", &f];
        if !start.is_empty() {
            args.extend(["--start", start]);
        }
        let out = stdout(&pmc_in(&d, &args));
        assert!(out.contains("2 repetitions"), "{out}");
        let x = first_frame(&d.join(&f), joints);
        let on_stored = poses.iter().any(|p| p.iter().zip(&x).all(|(a, b)| (a - *b as f64).abs() < 1e-3));
        assert_eq!(on_stored, start != "gaussian", "{start} seed {seed}: first frame on a stored pose = {on_stored}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn eval_synthesis_reports_both_start_poses() {
    if repcount_dev().is_none() {
        return;
    }
    let out = stdout(&pmc_in(&repo(), &["eval", "synthesis", "../shared/data/repcount_dev", "--runs", "1", "--no-controlled", "--json"]));
    let v: serde_json::Value = serde_json::from_str(&out).expect("one JSON object");
    let rows = v["action_conditioned"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "real",
            "pmc cov_f=0.001",
            "pmc cov_f=0.01",
            "pmc cov_f=0.1",
            "pmc cov_f=1",
            "pmc cov_f=0.01 start=gaussian",
            "nearest-copy",
            "training repetitions",
            "whole-rep gaussian cov_f=0.01",
            "whole-rep gaussian cov_f=1",
            "whole-rep gaussian cov_f=0.01 start=real"
        ]
    );
    let mm = |name: &str| rows.iter().find(|r| r["name"] == name).unwrap()["mm"]["mean"].as_f64().unwrap();
    // Real bodies add within-class variety that the mean start pose does not have: with every
    // occurrence's start pose (the library default) PMC's MM is within 25% of the real row's.
    assert!(mm("pmc cov_f=0.01") > 2.0 * mm("pmc cov_f=0.01 start=gaussian"), "{out}");
    assert!((mm("pmc cov_f=0.01") / mm("real") - 1.0).abs() <= 0.25, "{out}");
    assert!(mm("whole-rep gaussian cov_f=0.01 start=real") > 3.0 * mm("whole-rep gaussian cov_f=0.01"), "{out}");
    // Training repetitions are real motion: recognised about as well as the held-out ones.
    let acc = |name: &str| rows.iter().find(|r| r["name"] == name).unwrap()["acc"]["mean"].as_f64().unwrap();
    assert!(acc("training repetitions") >= acc("real") - 0.05, "{out}");
    assert!(v["controlled"].as_array().unwrap().is_empty());
}

/// `../shared/data/penn_action`, or `None` after printing why the calling test is skipped.
fn penn_action() -> Option<PathBuf> {
    let ds = repo().join("../shared/data/penn_action");
    if ds.join("labels").is_dir() {
        return Some(ds);
    }
    eprintln!("skipped: {} not found (../shared/data is absent)", ds.display());
    None
}

/// A small Penn Action folder in `dir`: the first `per` clips of each action (copied, outside
/// the repository).
fn penn_subset(dir: &Path, actions: &[&str], per: usize) -> PathBuf {
    let src = penn_action().unwrap();
    let index = std::fs::read_to_string(src.join("index.csv")).unwrap();
    let out = dir.join("penn_small");
    std::fs::create_dir_all(out.join("labels")).unwrap();
    for a in actions {
        for line in index.lines().skip(1).filter(|l| l.split(',').nth(1) == Some(*a)).take(per) {
            let id = line.split(',').next().unwrap();
            std::fs::copy(src.join("labels").join(format!("{id}.mat")), out.join("labels").join(format!("{id}.mat"))).unwrap();
        }
    }
    out
}

#[test]
fn train_classifier_on_both_sources_and_the_penn_suite() {
    if repcount_dev().is_none() || penn_action().is_none() {
        return;
    }
    let d = scratch("penn");
    // Three exercises the bundled model knows, 8 clips each: 2 held out per action.
    let penn = penn_subset(&d, &["squat", "pushup", "jumping_jacks"], 8);
    let cls = d.join("cls");
    let o = pmc_in(
        &repo(),
        &["eval", "train-classifier", "../shared/data/repcount_dev", penn.to_str().unwrap(), "--epochs", "2", "--hidden", "16", "-o", cls.to_str().unwrap()],
    );
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    for want in ["repcount_dev: held-out accuracy", "penn_small: held-out accuracy", "penn_small: held-out clip accuracy", "on 6 clips", "held-out accuracy per class"] {
        assert!(err.contains(want), "no '{want}' in: {err}");
    }
    let cfg: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(cls.join("config.json")).unwrap()).unwrap();
    assert_eq!(cfg["classes"].as_array().unwrap().len(), 8, "the union of RepCount's 8 and the 3 shared");
    let srcs = cfg["training"]["sources"].as_array().unwrap();
    assert_eq!(srcs.len(), 2);
    assert_eq!(srcs[1]["clip_labelled"], true);
    assert_eq!(srcs[1]["heldout_clips"], 6);
    assert!(srcs[1]["heldout_clip_accuracy"].as_f64().is_some());
    assert!(srcs[0]["heldout_accuracy"].as_f64().is_some());
    // The suite on those clips, in the body space, one run.
    let out = stdout(&pmc_in(&repo(), &["eval", "synthesis", penn.to_str().unwrap(), "--classifier", cls.to_str().unwrap(), "--runs", "1", "--json"]));
    let v: serde_json::Value = serde_json::from_str(&out).expect("one JSON object");
    let rows = v["action_conditioned"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names[0], "real");
    assert!(names.contains(&"nearest-copy") && names.contains(&"whole-rep gaussian cov_f=0.01"), "{names:?}");
    assert!(rows.iter().all(|r| r["fid"]["mean"].as_f64().is_some_and(f64::is_finite)), "{out}");
    assert!(!v["controlled"].as_array().unwrap().is_empty(), "controlled rows from the held-out clips the model describes");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn penn_clips_need_a_model_that_knows_their_actions() {
    if penn_action().is_none() {
        return;
    }
    let d = scratch("penn-bad");
    // golf_swing: the bundled model (RepCount's 8) does not know it.
    let penn = penn_subset(&d, &["squat", "golf_swing"], 4);
    let one_line = |o: &Output, want: &[&str]| {
        assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
        let all = String::from_utf8_lossy(&o.stderr);
        // One line of error, the last (notes may come before it).
        let e = all.trim().lines().last().unwrap_or_default().to_string();
        assert!(e.starts_with("pmc: error") && all.lines().filter(|l| l.starts_with("pmc: error")).count() == 1, "{all}");
        for w in want {
            assert!(e.contains(w), "no '{w}' in: {e}");
        }
    };
    let p = penn.to_str().unwrap();
    one_line(&pmc_in(&d, &["eval", "train-classifier", p, "-o", "cls"]), &["does not know its actions golf_swing", "--model"]);
    assert!(!d.join("cls").exists());
    // The suite evaluates the classes the classifier knows (the bundled one knows both); the
    // model must know them.
    let cls = repo().join("models/classifier");
    let o = pmc_in(&d, &["eval", "synthesis", p, "--classifier", cls.to_str().unwrap(), "--model", "nowhere", "--runs", "1"]);
    one_line(&o, &["nowhere"]);
    // A classifier that knows none of the dataset's classes (simulated lunges).
    assert!(pmc_in(&d, &["simulate", "-o", "lunges", "--sequences", "4", "--exercises", "lunge", "--multi-fraction", "0", "--quiet"]).status.success());
    let o = pmc_in(&d, &["eval", "synthesis", "lunges", "--classifier", cls.to_str().unwrap(), "--runs", "1"]);
    one_line(&o, &["classifier knows none", "lunge"]);
    let _ = std::fs::remove_dir_all(&d);
}
