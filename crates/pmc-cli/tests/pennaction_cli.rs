//! `pmc info` and `pmc convert` on Penn Action's real annotation files (skipped with a printed
//! reason where `../shared/data/penn_action` is absent).

use std::path::PathBuf;
use std::process::Command;

fn penn() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/penn_action");
    if d.join("labels").is_dir() {
        Some(d)
    } else {
        eprintln!("skipped: {} not found", d.display());
        None
    }
}

fn pmc(args: &[&str]) -> (bool, String, String) {
    let bin = std::env::var_os("PMC_TEST_BIN").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmc")));
    let o = Command::new(bin).args(args).output().unwrap();
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn info_lists_the_clips_per_action_and_each_clips_view() {
    let Some(d) = penn() else { return };
    let (ok, out, err) = pmc(&["info", d.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("sequences   1258"), "{out}");
    assert!(out.contains("layout      Penn Action (13 joints)"), "{out}");
    assert!(out.contains("actions     1258 clips: baseball_pitch 104, baseball_swing 115, bench_press 69,"), "{out}");
    let one = d.join("labels/0002.mat");
    let (ok, out, err) = pmc(&["info", one.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("80 frames") && out.contains("baseball_pitch (back view)"), "{out}");
    let (ok, out, err) = pmc(&["info", one.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["per_sequence"][0]["action"], "baseball_pitch");
    assert_eq!(v["per_sequence"][0]["view"], "back");
    assert_eq!(v["actions"]["baseball_pitch"], 1);
}

#[test]
fn convert_keeps_the_action_and_view_in_pmc_json() {
    let Some(d) = penn() else { return };
    let out = std::env::temp_dir().join(format!("pmc-penn-cli-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let json = out.join("0002.json");
    let (ok, _, err) = pmc(&["convert", d.join("labels/0002.mat").to_str().unwrap(), "-o", json.to_str().unwrap()]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["layout"], "penn13");
    assert_eq!(v["action"], "baseball_pitch");
    assert_eq!(v["view"], "back");
    let (ok, out_info, err) = pmc(&["info", json.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out_info.contains("baseball_pitch (back view)"), "{out_info}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn describe_gives_one_program_per_clip_and_training_needs_annotated_repetitions() {
    let Some(d) = penn() else { return };
    let (ok, out, err) = pmc(&["describe", d.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert_eq!(out.lines().count(), 1258, "{}", out.lines().take(3).collect::<Vec<_>>().join("\n"));
    assert!(out.starts_with("0002: "), "{}", &out[..out.len().min(200)]);
    let tmp = std::env::temp_dir().join(format!("pmc_penn_cli_{}", std::process::id()));
    // Clip labels alone cannot train `pmc train` (it needs a dataset with annotated repetitions).
    let m = tmp.join("m");
    let (ok, _, err) = pmc(&["train", d.to_str().unwrap(), "-o", m.to_str().unwrap()]);
    assert!(!ok && err.trim().lines().count() == 1 && err.contains("annotated repetitions"), "{err}");
    assert!(!m.exists(), "no model directory on error");
    // --confusion without clip-labelled data is refused before any work, and writes nothing.
    let rc = d.join("../repcount_dev");
    if rc.is_dir() {
        let png = tmp.join("c.png");
        let (ok, _, err) = pmc(&["eval", "describe", rc.to_str().unwrap(), "--confusion", png.to_str().unwrap()]);
        assert!(!ok && err.contains("--confusion: no clip-labelled dataset"), "{err}");
        assert!(!png.exists());
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn plausibility_compares_synthesis_with_real_clips() {
    // Keypoints without action labels (the bundled sample) have nothing to compare with.
    let sample = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../samples/sports2d/reference_keypoints_mediapipe_box_person.json");
    let (ok, _, err) = pmc(&["eval", "plausibility", sample.to_str().unwrap()]);
    assert!(!ok && err.contains("no clips with an action label"), "{err}");
    let Some(d) = penn() else { return };
    let (ok, _, err) = pmc(&["eval", "plausibility", d.to_str().unwrap(), "--runs", "0"]);
    assert!(!ok && err.contains("--runs"), "{err}");
    // The bundled library's six concepts that Penn Action has, two runs each.
    let (ok, out, err) = pmc(&["eval", "plausibility", d.to_str().unwrap(), "--runs", "2", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v.as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["concept"].as_str().unwrap()).collect();
    assert_eq!(names, ["bench_pressing", "jump_jack", "pull_up", "push_up", "situp", "squat"]);
    let squat = &rows[5];
    assert_eq!(squat["space"], "normalised");
    assert_eq!(squat["reference"]["clips"], 114);
    assert_eq!(squat["runs"], 2);
    // Real squats drop the hips by a fifth to a half of the body's height.
    let real = &squat["reference"]["hip_travel"];
    assert!(real[0].as_f64().unwrap() > 0.15 && real[1].as_f64().unwrap() < 0.55, "{real}");
    for r in rows {
        let l = r["limbs_ok"].as_f64().unwrap();
        assert!((0.0..=8.0).contains(&l), "{r}");
    }
}
