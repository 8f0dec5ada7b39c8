//! End-to-end checks of the `pmc` binary: the README's main job, and video -> keypoints -> program.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn pmc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pmc")).args(args).current_dir(repo()).output().expect("run pmc")
}

#[test]
fn readme_main_job_describes_two_jumping_jacks() {
    let out = pmc(&["describe", "samples/sports2d/reference_keypoints_mediapipe_box_person.json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.trim_start().starts_with("jump_jack x2 ("), "{text}");
}

#[test]
fn a_closed_output_pipe_ends_quietly_without_a_panic() {
    // As in `pmc describe ... | head -c 0`: the reader is gone before pmc prints.
    let mut child = Command::new(env!("CARGO_BIN_EXE_pmc"))
        .args(["describe", "samples/sports2d/reference_keypoints_mediapipe_box_person.json", "--json"])
        .current_dir(repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run pmc");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait for pmc");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.trim().is_empty(), "{err}");
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let out = pmc(&["describe", "no/such/file.json"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("no/such/file.json"), "{err}");
    let out = pmc(&["describe", "README.md", "--roi", "0,0,10,10"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn video_to_program_reports_two_jumping_jacks() {
    let video = repo().join("../shared/data/sports2d_demo/sports2d_demo.mp4");
    if !video.exists() {
        eprintln!("skipped: {} not found (../shared/data is absent)", video.display());
        return;
    }
    if Command::new("ffmpeg").arg("-version").output().is_err() {
        eprintln!("skipped: ffmpeg is not installed (apt-get install -y ffmpeg)");
        return;
    }
    let v = video.to_string_lossy().to_string();
    let out = pmc(&["describe", &v, "--roi", "360,0,640,600", "--frames", "0-119", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let line = String::from_utf8_lossy(&out.stdout);
    let d: serde_json::Value = serde_json::from_str(line.trim()).expect("one JSON object");
    let program = d["program"].as_array().unwrap();
    let jj: u64 = program.iter().filter(|b| b["concept"] == "jump_jack").map(|b| b["count"].as_u64().unwrap()).sum();
    assert_eq!(jj, 2, "{line}");
    let others = program.iter().filter(|b| b["concept"] != "jump_jack").count();
    assert_eq!(others, 0, "{line}");
    assert!(Path::new(&v).exists());
}

#[test]
fn a_dataset_is_described_whole_skipping_a_video_without_detections() {
    let ds = repo().join("../shared/data/repcount_dev");
    if !ds.exists() {
        eprintln!("skipped: {} not found (../shared/data is absent)", ds.display());
        return;
    }
    let out = pmc(&["describe", "../shared/data/repcount_dev", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).expect("JSON line")).collect();
    // 74 videos, one of which (test534.mp4) has no detected person.
    assert_eq!(lines.len(), 73);
    assert!(lines.iter().all(|d| d["name"].as_str().is_some_and(|n| n != "test534.mp4")));
    assert!(String::from_utf8_lossy(&out.stderr).contains("skipped test534.mp4"));
}

#[test]
fn eval_describe_over_several_seeds_reports_mean_and_std() {
    let ds = repo().join("../shared/data/repcount_dev");
    if !ds.exists() {
        eprintln!("skipped: {} not found (../shared/data is absent)", ds.display());
        return;
    }
    let out = pmc(&["eval", "describe", "../shared/data/repcount_dev", "--folds", "2", "--epochs", "1", "--eval-mixes", "2", "--seeds", "2", "--no-augment", "--mixes", "4", "--synthetic", "3", "--synthetic-val", "1", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(r["seeds"], 2);
    let runs = r["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[0]["options"]["seed"], 0);
    assert_eq!(runs[1]["options"]["seed"], 1);
    assert_eq!(runs[0]["options"]["extra_training_videos"], true);
    let m = &r["summary"]["model"]["mae"];
    let vals: Vec<f64> = m["values"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(vals, vec![runs[0]["model"]["overall"]["mae"].as_f64().unwrap(), runs[1]["model"]["overall"]["mae"].as_f64().unwrap()]);
    assert!((m["mean"].as_f64().unwrap() - (vals[0] + vals[1]) / 2.0).abs() < 1e-12);
    assert!((m["std"].as_f64().unwrap() - (vals[0] - vals[1]).abs() / 2.0).abs() < 1e-12);
}

#[test]
fn train_adds_synthesised_videos_and_refuses_them_with_singles() {
    let dir = std::env::temp_dir().join(format!("pmc_train_synth_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let ds = dir.join("sim");
    let (d, m) = (ds.to_string_lossy().to_string(), dir.join("model").to_string_lossy().to_string());
    let out = pmc(&["simulate", "-o", &d, "--sequences", "6", "--exercises", "squat,jump_jack", "--multi-fraction", "0", "--seed", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = pmc(&["train", &d, "-o", &m, "--synthetic", "4", "--epochs", "2", "--hidden", "8", "--no-augment"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("and 4 synthesised videos"), "{text}");
    let cfg: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("model/config.json")).unwrap()).unwrap();
    assert_eq!(cfg["notes"]["synthetic_videos"], 4, "{}", cfg["notes"]);
    assert_eq!(cfg["notes"]["synthetic_early_stopping_videos"], 10, "{}", cfg["notes"]);
    assert_eq!(cfg["notes"]["videos"], 6);
    let out = pmc(&["train", &d, "-o", &m, "--synthetic", "4", "--singles-per-concept", "1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--singles-per-concept"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_committee_describes_by_the_medoid_and_single_uses_its_first_model() {
    let dir = std::env::temp_dir().join(format!("pmc_train_committee_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let ds = dir.join("sim");
    let d = ds.to_string_lossy().to_string();
    let path = |n: &str| dir.join(n).to_string_lossy().to_string();
    let out = pmc(&["simulate", "-o", &d, "--sequences", "6", "--exercises", "squat,jump_jack", "--multi-fraction", "0", "--seed", "3"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let train = |m: &str, n: &str| {
        let out = pmc(&["train", &d, "-o", m, "--synthetic", "0", "--epochs", "2", "--hidden", "8", "--no-augment", "--seed", "4", "--committee", n]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let text = train(&path("com"), "3");
    assert!(text.contains("a committee of 3 models"), "{text}");
    train(&path("one"), "1");
    let cfg: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("com/config.json")).unwrap()).unwrap();
    assert_eq!(cfg["voters"].as_array().map(|v| v.len()), Some(2), "two further voters");
    assert_eq!(cfg["notes"]["committee"], 3);
    let one: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("one/config.json")).unwrap()).unwrap();
    assert!(one.get("voters").is_none());
    let describe = |m: &str, extra: &[&str]| {
        let mut args = vec!["describe", d.as_str(), "--model", m, "--json"];
        args.extend_from_slice(extra);
        let out = pmc(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    // --single describes with the committee's first model: exactly the one-model recipe's.
    assert_eq!(describe(&path("com"), &["--single"]), describe(&path("one"), &[]));
    // The committee's output is one valid description per sequence.
    let com = describe(&path("com"), &[]);
    assert_eq!(com.lines().count(), 6);
    for l in com.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        assert!(v["program"].is_array());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
