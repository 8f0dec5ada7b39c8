//! The output discipline of every writing command (issue 22, items 3, 6 and 7): an output that is
//! also an input, two outputs that are the same path and unknown extensions are refused before
//! anything is written; missing parents are created by every command alike; a failure of a later
//! output leaves no earlier one written; directories are swapped in whole; SIGTERM leaves no
//! temporary and stale temporaries of dead processes are removed.
//!
//! `PMC_TEST_BIN=/path/to/pmc` runs the checks against another binary (to show they fail on an
//! older one).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> PathBuf {
    std::env::var_os("PMC_TEST_BIN").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmc")))
}

fn pmc_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(bin()).args(args).current_dir(dir).output().expect("run pmc")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmc-output-discipline-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ok(o: &Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), String::from_utf8_lossy(&o.stderr));
}

/// Exit code 2 with one `pmc: error:` line that contains every one of `words`.
fn refused(o: &Output, words: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "expected a refusal, got {:?}: {err}", o.status.code());
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("pmc: error: "), "{err}");
    for w in words {
        assert!(err.contains(w), "'{w}' not in: {err}");
    }
}

/// Every name in `dir` (hidden ones included), sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().to_string()).collect();
    v.sort();
    v
}

/// A small labelled sequence `s.json` in `d`.
fn sequence(d: &Path) -> PathBuf {
    ok(&pmc_in(d, &["simulate", "--program", "squat x2", "--clean", "-o", "s.json"]));
    d.join("s.json")
}

#[test]
fn an_output_that_is_an_input_is_refused_and_the_input_kept() {
    let d = scratch("same");
    let s = sequence(&d);
    let before = std::fs::read(&s).unwrap();
    refused(&pmc_in(&d, &["primitives", "s.json", "-o", "s.json"]), &["s.json", "input"]);
    refused(&pmc_in(&d, &["render", "s.json", "-o", "s.json", "--to", "gif"]), &["s.json", "input"]);
    refused(&pmc_in(&d, &["convert", "s.json", "-o", "./s.json"]), &["s.json", "input"]);
    // The same file under another name (a hard link): same device and inode.
    std::fs::hard_link(&s, d.join("link.json")).unwrap();
    refused(&pmc_in(&d, &["convert", "s.json", "-o", "link.json"]), &["link.json", "input"]);
    assert_eq!(std::fs::read(&s).unwrap(), before, "the input must be untouched");
    assert_eq!(names(&d), ["link.json", "s.json"]);
}

#[test]
fn two_outputs_at_the_same_path_are_refused_before_anything_is_written() {
    let d = scratch("twice");
    sequence(&d);
    refused(&pmc_in(&d, &["primitives", "s.json", "-o", "p.json", "--stats-json", "sub/../p.json"]), &["p.json", "twice"]);
    refused(&pmc_in(&d, &["synthesize", "squat x2", "-o", "a.npy", "--gif", "a.npy"]), &["a.npy"]);
    refused(&pmc_in(&d, &["synthesize", "squat x2", "-o", "a.gif", "--gif", "a.gif"]), &["a.gif"]);
    assert_eq!(names(&d), ["s.json"], "nothing written, no directory created");
}

#[test]
fn an_unknown_extension_is_refused_and_nothing_created() {
    let d = scratch("ext");
    sequence(&d);
    refused(&pmc_in(&d, &["convert", "s.json", "-o", "out.gif"]), &["out.gif", ".gif", ".json", ".csv", ".npy"]);
    refused(&pmc_in(&d, &["simulate", "--program", "squat x1", "-o", "sim.txt"]), &["sim.txt", ".txt", ".json"]);
    refused(&pmc_in(&d, &["render", "s.json", "-o", "r.txt"]), &["r.txt", ".gif", ".png", ".mp4"]);
    refused(&pmc_in(&d, &["synthesize", "squat x1", "-o", "a.gif"]), &["a.gif", ".npy"]);
    refused(&pmc_in(&d, &["primitives", "s.json", "-o", "p.npy"]), &["p.npy", ".json"]);
    assert_eq!(names(&d), ["s.json"]);
}

#[test]
fn every_command_creates_missing_parent_directories() {
    let d = scratch("parents");
    sequence(&d);
    let runs: [&[&str]; 6] = [
        &["convert", "s.json", "-o", "a/1/c.csv"],
        &["simulate", "--program", "squat x1", "-o", "a/2/s.npy"],
        &["render", "s.json", "-o", "a/3/r.png", "--frames", "0-1", "--size", "64x64"],
        &["primitives", "s.json", "-o", "a/4/p.json", "--stats-json", "a/5/stats.json"],
        &["synthesize", "squat x1", "-o", "a/6/a.npy", "--gif", "a/7/a.gif"],
        &["simulate", "--program", "squat x1", "--sequences", "2", "-o", "a/8/rc"],
    ];
    for args in runs {
        ok(&pmc_in(&d, args));
    }
    for p in ["a/1/c.csv", "a/2/s.npy", "a/3/r.png", "a/4/p.json", "a/5/stats.json", "a/6/a.npy", "a/7/a.gif", "a/8/rc/index.csv"] {
        assert!(d.join(p).is_file(), "{p} not written");
    }
    // A parent that cannot be created (a file is in the way) is refused alike, naming it.
    std::fs::write(d.join("f"), b"").unwrap();
    for args in [
        &["convert", "s.json", "-o", "f/c.csv"][..],
        &["simulate", "--program", "squat x1", "-o", "f/s.npy"],
        &["render", "s.json", "-o", "f/r.png", "--frames", "0-1"],
        &["primitives", "s.json", "-o", "f/p.json"],
        &["synthesize", "squat x1", "-o", "f/a.npy"],
    ] {
        refused(&pmc_in(&d, args), &["f"]);
    }
}

#[test]
fn a_failing_gif_leaves_the_sequence_unwritten() {
    let d = scratch("gif");
    std::fs::write(d.join("f"), b"").unwrap();
    refused(&pmc_in(&d, &["synthesize", "squat x2", "-o", "a.npy", "--gif", "f/a.gif"]), &["f"]);
    assert_eq!(names(&d), ["f"], "a.npy must not be written when --gif fails");
}

#[test]
fn a_dataset_directory_is_replaced_whole() {
    let d = scratch("dirswap");
    ok(&pmc_in(&d, &["simulate", "--program", "squat x1", "--sequences", "4", "--seed", "1", "-o", "rc"]));
    ok(&pmc_in(&d, &["convert", "rc", "-o", "js", "--to", "json"]));
    assert_eq!(names(&d.join("js")).len(), 4);
    ok(&pmc_in(&d, &["simulate", "--program", "squat x1", "--sequences", "2", "--seed", "2", "-o", "rc2"]));
    ok(&pmc_in(&d, &["convert", "rc2", "-o", "js", "--to", "json"]));
    assert_eq!(names(&d.join("js")).len(), 2, "the old dataset's extra files must not stay beside the new ones");
    assert_eq!(names(&d), ["js", "rc", "rc2"], "no temporary left");
}

#[test]
fn a_failed_dataset_write_keeps_the_old_dataset_intact() {
    let d = scratch("dirfail");
    ok(&pmc_in(&d, &["simulate", "--sequences", "3", "--seed", "1", "-o", "rc"]));
    let rc = d.join("rc");
    // An index.csv that cannot be replaced (a directory): the old pmc wrote the new arrays, then
    // failed on the index, leaving new arrays beside an old index.
    std::fs::remove_file(rc.join("index.csv")).unwrap();
    std::fs::create_dir(rc.join("index.csv")).unwrap();
    let kp = std::fs::read(rc.join("keypoints_xy_u16.npy")).unwrap();
    refused(&pmc_in(&d, &["simulate", "--sequences", "5", "--seed", "2", "-o", "rc"]), &["rc"]);
    assert!(std::fs::read(rc.join("keypoints_xy_u16.npy")).unwrap() == kp, "the old arrays must be kept");
    // A directory holding files pmc did not write is not replaced.
    std::fs::remove_dir(rc.join("index.csv")).unwrap();
    std::fs::write(rc.join("notes.txt"), b"mine").unwrap();
    refused(&pmc_in(&d, &["simulate", "--sequences", "5", "--seed", "2", "-o", "rc"]), &["rc", "notes.txt"]);
    assert_eq!(std::fs::read(rc.join("notes.txt")).unwrap(), b"mine");
    assert!(std::fs::read(rc.join("keypoints_xy_u16.npy")).unwrap() == kp, "the old arrays must be kept");
    assert_eq!(names(&d), ["rc"]);
}

#[test]
fn sigterm_during_a_long_write_leaves_no_temporary() {
    let d = scratch("sigterm");
    ok(&pmc_in(&d, &["simulate", "--program", "squat x20", "-o", "long.json"]));
    let mut child = Command::new(bin())
        .args(["render", "long.json", "-o", "long.gif", "--size", "1200x1200"])
        .current_dir(&d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait for the temporary to appear, then terminate.
    let t0 = std::time::Instant::now();
    while !names(&d).iter().any(|n| n.ends_with(".tmp")) {
        assert!(t0.elapsed().as_secs() < 60, "no temporary appeared");
        assert!(child.try_wait().unwrap().is_none(), "render ended before it could be terminated");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(100));
    // SAFETY: signals the child process this test started.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143), "exit 128 + SIGTERM, got {status:?}");
    assert_eq!(names(&d), ["long.json"], "no temporary and no output");
}

#[test]
fn stale_temporaries_of_dead_processes_are_removed() {
    let d = scratch("stale");
    sequence(&d);
    // The pid of a process that has ended, and this (live) process's.
    let mut c = Command::new("true").spawn().unwrap();
    let dead = c.id();
    c.wait().unwrap();
    let stale = format!(".c.csv.{dead}.tmp");
    let live = format!(".c.csv.{}.tmp", std::process::id());
    let other = format!(".other.csv.{dead}.tmp");
    for n in [&stale, &live, &other] {
        std::fs::write(d.join(n), b"partial").unwrap();
    }
    std::fs::create_dir(d.join(format!(".rc.{dead}.tmp"))).unwrap();
    std::fs::write(d.join(format!(".rc.{dead}.tmp/index.csv")), b"partial").unwrap();
    ok(&pmc_in(&d, &["convert", "s.json", "-o", "c.csv"]));
    ok(&pmc_in(&d, &["simulate", "--sequences", "2", "-o", "rc"]));
    let left = names(&d);
    assert!(!left.contains(&stale), "{left:?}");
    assert!(!left.iter().any(|n| n.starts_with(".rc.")), "{left:?}");
    assert!(left.contains(&live), "a live process's temporary must stay: {left:?}");
    assert!(left.contains(&other), "another output's temporary is not this run's business: {left:?}");
}

#[test]
fn a_model_directory_is_swapped_in_keeping_its_other_files() {
    let d = scratch("model");
    ok(&pmc_in(&d, &["simulate", "--sequences", "8", "--seed", "1", "--exercises", "squat,jump_jack", "-o", "a"]));
    let train = ["train", "a", "-o", "m", "--epochs", "1", "--synthetic", "0", "--committee", "1", "--no-augment", "--self-train-rounds", "0", "--hidden", "8"];
    ok(&pmc_in(&d, &train));
    std::fs::write(d.join("m/PROVENANCE.md"), b"how it was made").unwrap();
    let cfg = std::fs::read(d.join("m/config.json")).unwrap();
    let mut again = train.to_vec();
    again.extend(["--seed", "5"]);
    ok(&pmc_in(&d, &again));
    assert_eq!(names(&d.join("m")), ["PROVENANCE.md", "config.json", "model.safetensors"]);
    assert_eq!(std::fs::read(d.join("m/PROVENANCE.md")).unwrap(), b"how it was made");
    assert!(std::fs::read(d.join("m/config.json")).unwrap() != cfg, "the new model's config");
    assert_eq!(names(&d), ["a", "m"], "no temporary left");
    // A model directory that is also the input is refused.
    refused(&pmc_in(&d, &["train", "a", "-o", "a"]), &["a", "input"]);
}
