//! `pmc describe --live`: events as JSON Lines, the program line, the keypoint stream on stdin
//! (malformed lines, dropped frames), a synthesised stream with known repetitions, and the
//! errors of misused options.

use serde_json::Value;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

const SAMPLE: &str = "samples/sports2d/reference_keypoints_mediapipe_box_person.json";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn pmc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pmc")).args(args).current_dir(repo()).output().expect("run pmc")
}

fn pmc_stdin(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pmc"))
        .args(args)
        .current_dir(repo())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run pmc");
    let mut stdin = child.stdin.take().expect("stdin");
    let text = input.to_string();
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(text.as_bytes());
    });
    let out = child.wait_with_output().expect("wait for pmc");
    writer.join().expect("writer");
    out
}

/// A fresh directory for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pmc_live_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn lines(out: &Output) -> Vec<Value> {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}"))).collect()
}

/// The sample as the documented keypoint stream: a header, then one line per frame.
fn sample_stream() -> Vec<String> {
    let json = scratch("stream").join("s.json");
    let out = pmc(&["convert", SAMPLE, "-o", json.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let fps = v["fps"].as_f64().unwrap();
    let mut lines = vec![serde_json::json!({"layout": v["layout"], "fps": fps}).to_string()];
    for (i, f) in v["frames"].as_array().unwrap().iter().enumerate() {
        lines.push(serde_json::json!({"t": i as f64 / fps, "keypoints": f}).to_string());
    }
    lines
}

/// Checks the event schema; returns the events and the final program line.
fn check_events(v: &[Value], frames: u64) -> (Vec<Value>, Value) {
    let (program, events) = v.split_last().expect("some output");
    assert_eq!(program["event"], "program", "{program}");
    let mut last_at = 0;
    for e in events {
        for key in ["event", "concept", "start_frame", "end_frame", "emitted_at_frame"] {
            assert!(e.get(key).is_some(), "{key} missing in {e}");
        }
        assert!(["repetition", "block_start", "block_end", "revision"].contains(&e["event"].as_str().unwrap()), "{e}");
        let at = e["emitted_at_frame"].as_u64().unwrap();
        assert!(at >= last_at && at < frames, "{e}");
        if e["event"] == "repetition" {
            assert!(e["end_frame"].as_u64().unwrap() <= at, "a repetition reported before it ended: {e}");
        }
        last_at = at;
    }
    (events.to_vec(), program.clone())
}

#[test]
fn live_json_events_end_with_the_offline_program() {
    let live = lines(&pmc(&["describe", "--live", SAMPLE, "--json"]));
    let offline = lines(&pmc(&["describe", SAMPLE, "--json"]));
    let (events, program) = check_events(&live, 120);
    assert_eq!(program["program"], offline[0]["program"]);
    assert_eq!(program["num_frames"], 120);
    let reps: Vec<&Value> = events.iter().filter(|e| e["event"] == "repetition").collect();
    assert_eq!(reps.len(), 2, "{events:?}");
    assert!(reps.iter().all(|r| r["concept"] == "jump_jack"));
    assert_eq!((reps[0]["count"].as_u64(), reps[1]["count"].as_u64()), (Some(1), Some(2)));
    // Text: one line per event, then the program as `pmc describe` prints it.
    let text = pmc(&["describe", "--live", SAMPLE]);
    assert!(text.status.success());
    let text = String::from_utf8_lossy(&text.stdout);
    assert_eq!(text.lines().count(), events.len() + 1, "{text}");
    assert!(text.lines().last().unwrap().starts_with("program: jump_jack x2 ("), "{text}");
}

#[test]
fn the_stdin_stream_gives_the_file_program_and_survives_bad_lines_and_drops() {
    let stream = sample_stream();
    let file = lines(&pmc(&["describe", "--live", SAMPLE, "--json"]));
    let out = pmc_stdin(&["describe", "--live", "-", "--json"], &(stream.join("\n") + "\n"));
    let piped = lines(&out);
    let (_, program) = check_events(&piped, 120);
    assert_eq!(program["program"], file.last().unwrap()["program"]);
    assert_eq!(piped[..piped.len() - 1], file[..file.len() - 1], "the same events from stdin and from the file");

    // Malformed lines are reported by line number and skipped; the stream goes on.
    let mut bad = stream.clone();
    bad.insert(41, "{\"t\": 99, \"keypoints\": [[1, 2]]}".into());
    bad.insert(60, "not json".into());
    bad.insert(80, bad[79].clone()); // a repeated time stamp
    let out = pmc_stdin(&["describe", "--live", "-", "--json"], &(bad.join("\n") + "\n"));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains("stdin line 42: 1 keypoints for the 33 joints"), "{err}");
    assert!(err.contains("stdin line 61: not JSON"), "{err}");
    assert!(err.contains("stdin line 81: time stamp") && err.contains("not after"), "{err}");
    assert!(err.contains("3 malformed line(s) skipped"), "{err}");
    let v = lines(&out);
    assert_eq!(v.last().unwrap()["program"], program["program"]);

    // Dropped frames (a gap in the time stamps) and a person leaving: still 120 frames.
    let mut gappy: Vec<String> = stream.clone();
    gappy.drain(50..56);
    for l in gappy.iter_mut().skip(70).take(20) {
        let mut v: Value = serde_json::from_str(l).unwrap();
        v["keypoints"] = Value::Null;
        *l = v.to_string();
    }
    let v = lines(&pmc_stdin(&["describe", "--live", "-", "--json"], &(gappy.join("\n") + "\n")));
    let (_, program) = check_events(&v, 120);
    assert_eq!(program["num_frames"], 120);
}

#[test]
fn a_synthesised_stream_is_counted_as_it_goes() {
    let npy = scratch("synth").join("syn.npy");
    let out = pmc(&["synthesize", "jump_jack x4; squat x3", "-o", npy.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let offline = lines(&pmc(&["describe", npy.to_str().unwrap(), "--json"]));
    let frames = offline[0]["num_frames"].as_u64().unwrap();
    let v = lines(&pmc(&["describe", "--live", npy.to_str().unwrap(), "--json"]));
    let (events, program) = check_events(&v, frames);
    assert_eq!(program["program"], offline[0]["program"]);
    let blocks: Vec<(String, u64)> =
        program["program"].as_array().unwrap().iter().map(|b| (b["concept"].as_str().unwrap().to_string(), b["count"].as_u64().unwrap())).collect();
    assert_eq!(blocks, [("jump_jack".to_string(), 4), ("squat".to_string(), 3)]);
    // The jumping jacks are reported one by one while the stream runs, before the squats start.
    let jj: Vec<&Value> = events.iter().filter(|e| e["event"] == "repetition" && e["concept"] == "jump_jack").collect();
    assert!(jj.len() >= 3, "{events:?}");
    let squat_start = program["program"][1]["start_frame"].as_u64().unwrap();
    assert!(jj.iter().all(|e| e["emitted_at_frame"].as_u64().unwrap() < squat_start + 60), "{events:?}");
    let counts: Vec<u64> = jj.iter().map(|e| e["count"].as_u64().unwrap()).collect();
    assert_eq!(counts, (1..=jj.len() as u64).collect::<Vec<_>>());
    assert!(events.iter().any(|e| e["event"] == "block_start" && e["concept"] == "squat"), "{events:?}");
}

#[test]
fn misused_live_options_are_one_line_errors() {
    for (args, needle) in [
        (vec!["describe", "--realtime", SAMPLE], "--live"),
        (vec!["describe", "--live", "--realtime", SAMPLE], "--realtime applies to video input only"),
        (vec!["describe", "--live", "--shard", "1/2", SAMPLE], "do not apply to --live"),
        (vec!["describe", "--live", "/dev/video-none"], "no such capture device"),
    ] {
        let out = pmc(&args);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = pmc_stdin(&["describe", "--live", "-"], "garbage\n");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("stdin line 1: not JSON") && err.contains("no frame with keypoints"), "{err}");
    assert!(out.stdout.is_empty());
}
