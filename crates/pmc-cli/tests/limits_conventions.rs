//! The `pmc` binary end to end (issue 22, items 2, 7 and 9, and corpus scale): limits on the sizes
//! a user can ask for, checked before any work; `--frames a-b` inclusive everywhere; `--timing-from`
//! refusing repetitions out of order; progress bars only on a terminal and a global `--quiet`;
//! `--shard K/N` on describe, primitives and pose.
//!
//! `PMC_TEST_BIN` points these tests at another build (e.g. an older one).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn pmc_bin() -> PathBuf {
    std::env::var_os("PMC_TEST_BIN").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmc")))
}

/// What one run gave: the exit code (`None`: killed after the time allowed), stdout, stderr.
struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

/// Runs pmc in `dir`, killed after `secs` seconds (a limit that is not checked would run on, or
/// allocate for minutes, instead of failing the test).
fn pmc_for(dir: &Path, args: &[&str], secs: u64) -> Run {
    let (o, e) = (dir.join(".stdout"), dir.join(".stderr"));
    let mut child = Command::new(pmc_bin())
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&o).unwrap())
        .stderr(std::fs::File::create(&e).unwrap())
        .spawn()
        .expect("run pmc");
    let t0 = Instant::now();
    let code = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s.code();
        }
        if t0.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let read = |p: &Path| String::from_utf8_lossy(&std::fs::read(p).unwrap_or_default()).into_owned();
    Run { code, stdout: read(&o), stderr: read(&e) }
}

fn pmc(dir: &Path, args: &[&str]) -> Run {
    pmc_for(dir, args, 120)
}

/// Exit code 2 and one line on stderr, `pmc: error: ...`; returns that line.
fn one_line_error(r: &Run) -> String {
    assert_eq!(r.code, Some(2), "exit {:?} (None: still running when killed; 134: aborted), stderr: {}", r.code, r.stderr);
    let lines: Vec<&str> = r.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected: {}", r.stderr);
    assert!(lines[0].starts_with("pmc: error: "), "{}", lines[0]);
    lines[0].to_string()
}

fn ok(r: &Run) -> &str {
    assert_eq!(r.code, Some(0), "exit {:?}, stderr: {}", r.code, r.stderr);
    &r.stdout
}

/// A fresh scratch directory, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> TempDir {
        let d = std::env::temp_dir().join(format!("pmc-limits-cli-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
    fn path(&self) -> &Path {
        &self.0
    }
    fn file(&self, name: &str) -> String {
        self.0.join(name).to_str().unwrap().to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The limit message: names the size, the limit and the option that raises it.
fn assert_frame_limit(line: &str) {
    assert!(line.contains("frames") && line.contains("1,000,000") && line.contains("--max-frames"), "{line}");
}

// ---- Item 2: limits on every size a user can ask for, checked before any work -------------------

#[test]
fn synthesize_hold_beyond_the_frame_limit_is_refused_before_work() {
    let d = TempDir::new("hold");
    let t0 = Instant::now();
    let r = pmc_for(d.path(), &["synthesize", "squat x2", "--hold", "100000000", "-o", "a.npy"], 60);
    let e = one_line_error(&r);
    assert_frame_limit(&e);
    assert!(e.contains("200,000,"), "the hold's frames counted: {e}");
    assert!(t0.elapsed() < Duration::from_secs(20), "refused before the work, took {:?}", t0.elapsed());
    assert!(!d.path().join("a.npy").exists());
}

#[test]
fn synthesize_many_long_blocks_are_refused_before_work() {
    let d = TempDir::new("blocks");
    let program = vec!["squat x1000"; 200].join("; ");
    let t0 = Instant::now();
    let r = pmc_for(d.path(), &["synthesize", &program, "-o", "a.npy"], 60);
    assert_frame_limit(&one_line_error(&r));
    assert!(t0.elapsed() < Duration::from_secs(20), "refused before the work, took {:?}", t0.elapsed());
}

#[test]
fn max_frames_raises_and_lowers_the_limit() {
    let d = TempDir::new("maxframes");
    let r = pmc(d.path(), &["synthesize", "squat x2", "--hold", "3000", "--max-frames", "5000", "-o", "a.npy"]);
    let e = one_line_error(&r);
    assert!(e.contains("5,000") && e.contains("--max-frames"), "{e}");
    let out = ok(&pmc(d.path(), &["synthesize", "squat x2", "--hold", "3000", "--max-frames", "10000", "-o", "a.npy"])).to_string();
    assert!(out.contains("frames"), "{out}");
}

#[test]
fn roundtrip_with_huge_counts_is_refused_before_work() {
    let d = TempDir::new("roundtrip");
    let r = pmc_for(d.path(), &["eval", "roundtrip", "--max-count", "100000"], 60);
    let e = one_line_error(&r);
    assert_frame_limit(&e);
    assert!(e.contains("--max-frames"), "{e}");
    // Many programs: the same limit, all programs together.
    let r = pmc_for(d.path(), &["eval", "roundtrip", "--programs", "1000000"], 60);
    assert_frame_limit(&one_line_error(&r));
}

#[test]
fn simulate_beyond_the_frame_limit_is_refused_before_work() {
    let d = TempDir::new("simulate");
    let r = pmc_for(d.path(), &["simulate", "--sequences", "100000", "-o", "sim"], 60);
    assert_frame_limit(&one_line_error(&r));
    assert!(!d.path().join("sim").exists());
    let r = pmc_for(d.path(), &["simulate", "--program", "squat x100000", "-o", "s.json"], 60);
    assert_frame_limit(&one_line_error(&r));
}

#[test]
fn edit_beyond_the_frame_limit_is_refused() {
    let d = TempDir::new("edit");
    ok(&pmc(d.path(), &["simulate", "--program", "squat x3", "-o", "s.json", "--seed", "1"]));
    let r = pmc(d.path(), &["edit", "s.json", "--use-labels", "--ops", "count 1 1000", "--max-frames", "5000", "-o", "e.npy"]);
    let e = one_line_error(&r);
    assert!(e.contains("5,000") && e.contains("--max-frames"), "{e}");
    assert!(!d.path().join("e.npy").exists());
}

#[test]
fn training_counts_have_limits() {
    let d = TempDir::new("train");
    // Refused while parsing, before the (here missing) dataset is read.
    for (opt, v) in [("--synthetic", "1000000"), ("--mixes", "100000000"), ("--epochs", "1000000")] {
        let r = pmc(d.path(), &["train", "nothing_here", "-o", "m", opt, v]);
        assert_eq!(r.code, Some(2), "{opt}: {}", r.stderr);
        assert!(r.stderr.contains("more than the limit of") && r.stderr.contains(opt), "{opt}: {}", r.stderr);
    }
    let r = pmc(d.path(), &["eval", "synthesis", "nothing_here", "--runs", "100000000"]);
    assert!(r.code == Some(2) && r.stderr.contains("more than the limit of"), "{}", r.stderr);
    for v in ["1.5", "-0.1", "x"] {
        let r = pmc(d.path(), &["train", "nothing_here", "-o", "m", &format!("--clip-weight={v}")]);
        assert!(r.code == Some(2) && r.stderr.contains("--clip-weight"), "{v}: {}", r.stderr);
    }
}

#[test]
fn synthetic_bodies_needs_real_body_concepts_and_synthesised_videos() {
    let d = TempDir::new("train_bodies");
    ok(&pmc(d.path(), &["simulate", "-o", "ds", "--sequences", "4", "--exercises", "squat,jump_jack", "--multi-fraction", "0", "--seed", "2", "--quiet"]));
    // A library with real-body concepts (from the pixel-space simulation) and one without.
    ok(&pmc(d.path(), &["concepts", "learn", "ds", "-o", "body.json", "--quiet"]));
    let flat = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/default/concepts.json");
    let r = pmc(d.path(), &["train", "ds", "-o", "m", "--synthetic-bodies", flat, "--quiet"]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("no concept learnt from real bodies") && r.stderr.lines().count() == 1, "{}", r.stderr);
    let r = pmc(d.path(), &["train", "ds", "-o", "m", "--synthetic-bodies", "body.json", "--synthetic", "0", "--quiet"]);
    assert!(r.code == Some(2) && r.stderr.contains("needs synthesised training videos"), "{}", r.stderr);
    assert!(!d.path().join("m").exists(), "nothing written");
}

// ---- Item 7: one meaning of --frames, and --timing-from checked --------------------------------

#[test]
fn render_frames_are_inclusive_as_in_pose_and_describe() {
    let d = TempDir::new("frames");
    ok(&pmc(d.path(), &["simulate", "--program", "squat x3", "-o", "s.json", "--seed", "2"]));
    let out = ok(&pmc(d.path(), &["render", "s.json", "-o", "a.gif", "--frames", "0-4", "--size", "64x64"])).to_string();
    assert!(out.contains(": 5 frames,"), "0-4 is five frames: {out}");
    // One number: one frame, as a PNG frame.
    let out = ok(&pmc(d.path(), &["render", "s.json", "-o", "f.png", "--frames", "7", "--size", "64x64"])).to_string();
    assert!(out.contains("frame 7,"), "{out}");
    // a-a is one frame too.
    let out = ok(&pmc(d.path(), &["render", "s.json", "-o", "g.png", "--frames", "7-7", "--size", "64x64"])).to_string();
    assert!(out.contains("frame 7,"), "{out}");
    // An end before the start, and a range after the sequence's end, are errors naming --frames.
    let r = pmc(d.path(), &["render", "s.json", "-o", "b.gif", "--frames", "5-3"]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("--frames") && r.stderr.contains("before the start"), "{}", r.stderr);
    let e = one_line_error(&pmc(d.path(), &["render", "s.json", "-o", "c.gif", "--frames", "100000-100010"]));
    assert!(e.contains("--frames") && e.contains("s.json"), "{e}");
    // The help says it.
    let help = ok(&pmc(d.path(), &["render", "--help"])).to_string();
    assert!(help.contains("inclusive"), "{help}");
}

/// A description with the given repetition spans, in the `pmc describe --json` form.
fn description_with(d: &TempDir, spans: &[(usize, usize)]) -> String {
    ok(&pmc(d.path(), &["simulate", "--program", "squat x3", "-o", "s.json", "--seed", "3"]));
    let json = ok(&pmc(d.path(), &["describe", "s.json", "--json"])).to_string();
    let mut v: serde_json::Value = serde_json::from_str(json.lines().next().unwrap()).unwrap();
    let reps: Vec<serde_json::Value> =
        spans.iter().map(|&(s, e)| serde_json::json!({"start_frame": s, "end_frame": e, "score": 0.9})).collect();
    let block = &mut v["program"][0];
    block["concept"] = "squat".into();
    block["count"] = reps.len().into();
    block["start_frame"] = spans[0].0.into();
    block["end_frame"] = spans[spans.len() - 1].1.into();
    block["repetitions"] = serde_json::Value::Array(reps);
    v["program"] = serde_json::Value::Array(vec![block.clone()]);
    let p = d.file("timing.json");
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    p
}

#[test]
fn timing_from_refuses_repetitions_that_end_before_they_start() {
    let d = TempDir::new("timing-backwards");
    let t = description_with(&d, &[(0, 30), (60, 40), (70, 100)]);
    let e = one_line_error(&pmc(d.path(), &["synthesize", "squat x3", "--timing-from", &t, "-o", "a.npy"]));
    assert!(e.contains("timing.json") && e.contains("repetition 2"), "{e}");
    let t = description_with(&d, &[(0, 30), (30, 30)]);
    let e = one_line_error(&pmc(d.path(), &["synthesize", "squat x3", "--timing-from", &t, "-o", "a.npy"]));
    assert!(e.contains("timing.json") && e.contains("repetition 2"), "{e}");
}

#[test]
fn timing_from_refuses_overlapping_repetitions() {
    let d = TempDir::new("timing-overlap");
    let t = description_with(&d, &[(0, 30), (20, 50), (50, 80)]);
    let e = one_line_error(&pmc(d.path(), &["synthesize", "squat x3", "--timing-from", &t, "-o", "a.npy"]));
    assert!(e.contains("timing.json") && e.contains("repetition 2") && e.contains("overlap"), "{e}");
    // In order and touching is fine.
    let t = description_with(&d, &[(0, 30), (30, 60), (65, 90)]);
    ok(&pmc(d.path(), &["synthesize", "squat x3", "--timing-from", &t, "-o", "a.npy"]));
}

// ---- Item 9: progress bars on a terminal only, and a global --quiet -----------------------------

#[test]
fn quiet_is_accepted_by_every_subcommand() {
    let d = TempDir::new("quiet");
    let subcommands: &[&[&str]] = &[
        &["info"],
        &["convert"],
        &["simulate"],
        &["render"],
        &["pose"],
        &["primitives"],
        &["train"],
        &["describe"],
        &["concepts", "learn"],
        &["concepts", "show"],
        &["concepts", "add"],
        &["synthesize"],
        &["edit"],
        &["eval", "describe"],
        &["eval", "synthesis"],
        &["eval", "train-classifier"],
        &["eval", "roundtrip"],
        &["bench", "primitives"],
        &["bench", "describe"],
    ];
    for sc in subcommands {
        let mut args: Vec<&str> = sc.to_vec();
        args.extend(["--quiet", "--help"]);
        let r = pmc(d.path(), &args);
        assert_eq!(r.code, Some(0), "{sc:?} --quiet: {}", r.stderr);
        // Before the subcommand too.
        let mut args = vec!["--quiet"];
        args.extend(sc.iter().copied());
        args.push("--help");
        assert_eq!(pmc(d.path(), &args).code, Some(0), "--quiet {sc:?}");
    }
    // And it runs: a simulated dataset quietly.
    ok(&pmc(d.path(), &["simulate", "--sequences", "2", "-o", "sim", "--quiet"]));
}

/// Nothing progress-like on stderr when it is not a terminal (here a file), with or without
/// --quiet: no carriage returns, no bars, no ETA.
#[test]
fn no_progress_output_when_stderr_is_not_a_terminal() {
    let d = TempDir::new("noprogress");
    let progress_like = |s: &str| s.contains('\r') || s.contains("eta ") || s.contains("█") || s.contains("\u{1b}[");
    let runs: Vec<Vec<&str>> = vec![
        vec!["simulate", "--sequences", "3", "-o", "sim"],
        vec!["simulate", "--program", "squat x3", "-o", "s.json"],
        vec!["render", "s.json", "-o", "a.gif", "--size", "64x64", "--stride", "4"],
        vec!["describe", "sim", "--json"],
        vec!["primitives", "sim", "-o", "p.jsonl"],
        vec!["synthesize", "squat x2", "-o", "y.npy"],
        vec!["eval", "roundtrip", "--programs", "2"],
    ];
    for args in &runs {
        let r = pmc(d.path(), args);
        ok(&r);
        assert!(!progress_like(&r.stderr), "{args:?} printed progress to a non-terminal: {:?}", r.stderr);
    }
    // And a global --quiet is accepted on a real run (it would hide the bar on a terminal).
    let r = pmc(d.path(), &["--quiet", "render", "s.json", "-o", "b.gif", "--size", "64x64", "--stride", "4"]);
    ok(&r);
    assert!(r.stderr.trim().is_empty(), "{:?}", r.stderr);
}

// ---- Corpus scale: --shard K/N ---------------------------------------------------------------

/// FNV-1a 64 of the name, mod N, is K - 1: the documented rule, reproduced here.
fn shard_of(name: &str, n: u64) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h % n + 1
}

fn lines(s: &str) -> Vec<String> {
    s.lines().filter(|l| !l.trim().is_empty()).map(str::to_string).collect()
}

fn name_of(line: &str) -> String {
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    v["name"].as_str().unwrap().to_string()
}

#[test]
fn describe_shards_are_disjoint_and_cover_the_dataset() {
    let d = TempDir::new("shard-describe");
    ok(&pmc(d.path(), &["simulate", "--sequences", "8", "-o", "sim", "--seed", "5"]));
    let all = lines(ok(&pmc(d.path(), &["describe", "sim", "--json"])));
    assert_eq!(all.len(), 8);
    let n = 3;
    let mut union = BTreeSet::new();
    let mut count = 0;
    for k in 1..=n {
        let shard = format!("{k}/{n}");
        let got = lines(ok(&pmc(d.path(), &["describe", "sim", "--json", "--shard", &shard])));
        for l in &got {
            assert_eq!(shard_of(&name_of(l), n), k, "{} in shard {shard}", name_of(l));
        }
        // Stable: the same shard again gives the same lines.
        assert_eq!(got, lines(ok(&pmc(d.path(), &["describe", "sim", "--json", "--shard", &shard]))));
        count += got.len();
        union.extend(got);
    }
    assert_eq!(count, union.len(), "shards overlap");
    assert_eq!(union, all.into_iter().collect::<BTreeSet<_>>(), "the shards' union is the unsharded output");
}

#[test]
fn primitives_shards_are_disjoint_and_cover_the_dataset() {
    let d = TempDir::new("shard-primitives");
    ok(&pmc(d.path(), &["simulate", "--sequences", "7", "-o", "sim", "--seed", "6"]));
    ok(&pmc(d.path(), &["primitives", "sim", "-o", "all.jsonl"]));
    let all = lines(&std::fs::read_to_string(d.path().join("all.jsonl")).unwrap());
    assert_eq!(all.len(), 7);
    let n = 2;
    let mut union = BTreeSet::new();
    let mut count = 0;
    for k in 1..=n {
        let out = format!("shard-{k}.jsonl");
        ok(&pmc(d.path(), &["primitives", "sim", "-o", &out, "--shard", &format!("{k}/{n}")]));
        let got = lines(&std::fs::read_to_string(d.path().join(&out)).unwrap());
        for l in &got {
            assert_eq!(shard_of(&name_of(l), n), k);
        }
        count += got.len();
        union.extend(got);
    }
    assert_eq!(count, union.len(), "shards overlap");
    assert_eq!(union, all.into_iter().collect::<BTreeSet<_>>());
}

#[test]
fn bad_shard_values_are_errors() {
    let d = TempDir::new("shard-bad");
    ok(&pmc(d.path(), &["simulate", "--sequences", "2", "-o", "sim"]));
    for cmd in [&["describe", "sim", "--json"][..], &["primitives", "sim", "-o", "p.jsonl"][..], &["pose", "sim", "-o", "out"][..]] {
        for bad in ["0/3", "4/3", "1/0", "3", "a/b"] {
            let mut args = cmd.to_vec();
            args.extend(["--shard", bad]);
            let r = pmc(d.path(), &args);
            assert_eq!(r.code, Some(2), "{cmd:?} --shard {bad}: {}", r.stderr);
            assert!(r.stderr.contains("--shard") && r.stderr.contains("K/N") || r.stderr.contains("1 <= K <= N"), "{cmd:?} --shard {bad}: {}", r.stderr);
        }
    }
}

#[test]
fn pose_shards_split_a_folder_of_videos() {
    if !Command::new("ffmpeg").arg("-version").output().map(|o| o.status.success()).unwrap_or(false) {
        eprintln!("skipping: no ffmpeg");
        return;
    }
    let d = TempDir::new("shard-pose");
    let fixture = repo().join("crates/pmc-pose/tests/fixtures/sports2d_demo_f0-29.mp4");
    let videos = d.path().join("videos");
    std::fs::create_dir_all(&videos).unwrap();
    let names = ["clip_a", "clip_b", "clip_c", "clip_d"];
    for n in names {
        std::fs::copy(&fixture, videos.join(format!("{n}.mp4"))).unwrap();
    }
    let n = 2;
    let mut seen = BTreeSet::new();
    for k in 1..=n {
        let out = format!("out{k}");
        let got = lines(ok(&pmc(d.path(), &["pose", "videos", "-o", &out, "--model", "lite", "--frames", "0-4", "--shard", &format!("{k}/{n}")])));
        for l in &got {
            let name = name_of(l);
            assert_eq!(shard_of(&name, n), k, "{name}");
            assert!(d.path().join(&out).join(format!("{name}.json")).is_file(), "{name}.json written");
            assert!(seen.insert(name), "in two shards");
        }
    }
    assert_eq!(seen, names.iter().map(|s| s.to_string()).collect::<BTreeSet<_>>());
    // A single video cannot be sharded.
    let e = one_line_error(&pmc(d.path(), &["pose", "videos/clip_a.mp4", "-o", "x.json", "--shard", "1/2"]));
    assert!(e.contains("--shard"), "{e}");
}
