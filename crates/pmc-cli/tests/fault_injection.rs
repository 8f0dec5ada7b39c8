//! Fault injection: every writing command is killed (SIGKILL) at seeded random moments over its
//! runtime, 50 times each; every output must then be either the old complete file / dataset or
//! the new complete one, never a mix, and the only temporaries left must be the killed process's,
//! which the next run removes.
//!
//! `PMC_TEST_BIN=/path/to/pmc` runs it against another binary; `PMC_FAULT_RUNS=N` changes the 50;
//! `PMC_FAULT_ONLY=simulate-dir,render` runs only those cases.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> PathBuf {
    std::env::var_os("PMC_TEST_BIN").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmc")))
}

fn runs() -> usize {
    std::env::var("PMC_FAULT_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(50)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmc-fault-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn pmc(dir: &Path, args: &[String]) {
    let o = Command::new(bin()).args(args).current_dir(dir).output().expect("run pmc");
    assert!(o.status.success(), "pmc {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// xorshift64*: a fixed-seed generator, enough for kill times.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

/// What is at a path: a file's bytes, or a directory's files and their bytes.
#[derive(Clone, Debug, PartialEq)]
enum Snapshot {
    Missing,
    File(Vec<u8>),
    Dir(BTreeMap<String, Vec<u8>>),
}

fn snapshot(p: &Path) -> Snapshot {
    match std::fs::symlink_metadata(p) {
        Err(_) => Snapshot::Missing,
        Ok(m) if m.is_dir() => Snapshot::Dir(
            std::fs::read_dir(p)
                .unwrap()
                .map(|e| {
                    let e = e.unwrap();
                    (e.file_name().to_string_lossy().to_string(), std::fs::read(e.path()).unwrap_or_default())
                })
                .collect(),
        ),
        Ok(_) => Snapshot::File(std::fs::read(p).unwrap()),
    }
}

/// `s` without the timings of its JSON files (keys ending in `seconds`).
fn untimed(s: Snapshot) -> Snapshot {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| !k.ends_with("seconds"));
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let json = |name: &str, b: Vec<u8>| -> Vec<u8> {
        if !name.ends_with(".json") {
            return b;
        }
        match serde_json::from_slice::<serde_json::Value>(&b) {
            Ok(mut v) => {
                strip(&mut v);
                v.to_string().into_bytes()
            }
            Err(_) => b,
        }
    };
    match s {
        Snapshot::Dir(files) => Snapshot::Dir(files.into_iter().map(|(n, b)| { let b = json(&n, b); (n, b) }).collect()),
        other => other,
    }
}

fn restore(p: &Path, s: &Snapshot) {
    match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(p).unwrap(),
        Ok(_) => std::fs::remove_file(p).unwrap(),
        Err(_) => {}
    }
    match s {
        Snapshot::Missing => {}
        Snapshot::File(b) => std::fs::write(p, b).unwrap(),
        Snapshot::Dir(files) => {
            std::fs::create_dir(p).unwrap();
            for (n, b) in files {
                std::fs::write(p.join(n), b).unwrap();
            }
        }
    }
}

fn describe(s: &Snapshot) -> String {
    match s {
        Snapshot::Missing => "missing".into(),
        Snapshot::File(b) => format!("a file of {} bytes", b.len()),
        Snapshot::Dir(f) => format!("a directory of {:?}", f.iter().map(|(n, b)| (n.as_str(), b.len())).collect::<Vec<_>>()),
    }
}

/// Names in `dir` that look like temporaries (`.NAME.PID.tmp`), with their PIDs.
fn temps(dir: &Path) -> Vec<(String, Option<u32>)> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let n = e.unwrap().file_name().to_string_lossy().to_string();
            let rest = n.strip_prefix('.')?.strip_suffix(".tmp")?;
            let pid = rest.rsplit('.').next().and_then(|p| p.parse().ok());
            Some((n.clone(), pid))
        })
        .collect()
}

/// One writing command: `setup` args run once in the scratch directory; `old` and `new` write the
/// `outputs` (relative paths) with different content.
struct Case {
    name: &'static str,
    setup: Vec<Vec<&'static str>>,
    old: Vec<&'static str>,
    new: Vec<&'static str>,
    outputs: Vec<&'static str>,
    /// The kill moments, as fractions of the complete run's time (uniform in between).
    window: (f64, f64),
    /// Whether JSON files hold timings (`*seconds` keys), which are left out of the comparison.
    timed: bool,
}

impl Case {
    fn new(name: &'static str, setup: Vec<Vec<&'static str>>, old: Vec<&'static str>, new: Vec<&'static str>, outputs: Vec<&'static str>) -> Case {
        Case { name, setup, old, new, outputs, window: (0.0, 1.5), timed: false }
    }
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn check(case: &Case, seed: u64) -> (usize, usize, usize) {
    let d = scratch(case.name);
    for s in &case.setup {
        pmc(&d, &strings(s));
    }
    let paths: Vec<PathBuf> = case.outputs.iter().map(|o| d.join(o)).collect();
    pmc(&d, &strings(&case.old));
    let look = |p: &Path| if case.timed { untimed(snapshot(p)) } else { snapshot(p) };
    // The old outputs as written (restored before each run) and as compared.
    let old_files: Vec<Snapshot> = paths.iter().map(|p| snapshot(p)).collect();
    let old: Vec<Snapshot> = paths.iter().map(|p| look(p)).collect();
    let t0 = Instant::now();
    pmc(&d, &strings(&case.new));
    let runtime = t0.elapsed();
    let new: Vec<Snapshot> = paths.iter().map(|p| look(p)).collect();
    for (k, (o, n)) in old.iter().zip(&new).enumerate() {
        assert_ne!(o, n, "{}: old and new {} must differ for the check to mean anything", case.name, case.outputs[k]);
    }
    let mut rng = Rng(seed);
    let us = runtime.as_micros() as f64;
    let (from, span) = ((us * case.window.0) as u64, ((us * (case.window.1 - case.window.0)) as u64).max(1000));
    let runs = runs();
    let (mut saw_old, mut saw_new, mut killed_with_temp) = (0, 0, 0);
    // Killed runs: a temporary of any of them may stay until a later run gets to remove it.
    let mut killed = std::collections::BTreeSet::new();
    for i in 0..runs {
        for (p, s) in paths.iter().zip(&old_files) {
            restore(p, s);
        }
        let delay = Duration::from_micros(from + rng.below(span));
        let mut child = Command::new(bin())
            .args(strings(&case.new))
            .current_dir(&d)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(delay);
        let _ = child.kill();
        let _ = child.wait();
        killed.insert(child.id());
        for (k, p) in paths.iter().enumerate() {
            let now = look(p);
            if now == old[k] {
                saw_old += 1;
            } else if now == new[k] {
                saw_new += 1;
            } else {
                panic!(
                    "{} run {i} killed after {delay:?}: {} is {}, neither the old ({}) nor the new ({})",
                    case.name,
                    case.outputs[k],
                    describe(&now),
                    describe(&old[k]),
                    describe(&new[k])
                );
            }
            if k == 0 {
                for (t, tpid) in temps(p.parent().unwrap()) {
                    assert!(tpid.is_some_and(|p| killed.contains(&p)), "{} run {i}: a temporary {t} that is not a killed process's", case.name);
                    killed_with_temp += 1;
                }
            }
        }
    }
    // The next complete run removes the dead process's temporaries and writes the new outputs.
    pmc(&d, &strings(&case.new));
    for (k, p) in paths.iter().enumerate() {
        assert_eq!(look(p), new[k], "{}: {} after a complete run", case.name, case.outputs[k]);
        let left = temps(p.parent().unwrap());
        assert!(left.is_empty(), "{}: stale temporaries not removed: {left:?}", case.name);
    }
    let _ = std::fs::remove_dir_all(&d);
    (saw_old, saw_new, killed_with_temp)
}

#[test]
fn killed_commands_leave_the_old_or_the_new_output() {
    let mut cases = vec![
        Case::new(
            "simulate-dir",
            vec![],
            vec!["simulate", "--sequences", "12", "--seed", "1", "-o", "rc"],
            vec!["simulate", "--sequences", "12", "--seed", "2", "-o", "rc"],
            vec!["rc"],
        ),
        Case::new(
            "simulate-file",
            vec![],
            vec!["simulate", "--program", "squat x6", "--seed", "1", "-o", "s.json"],
            vec!["simulate", "--program", "squat x6", "--seed", "2", "-o", "s.json"],
            vec!["s.json"],
        ),
        Case::new(
            "convert-dir",
            vec![
                vec!["simulate", "--sequences", "12", "--seed", "1", "-o", "a"],
                vec!["simulate", "--sequences", "9", "--seed", "2", "-o", "b"],
            ],
            vec!["convert", "a", "-o", "js", "--to", "json"],
            vec!["convert", "b", "-o", "js", "--to", "json"],
            vec!["js"],
        ),
        Case::new(
            "convert-repcount",
            vec![
                vec!["simulate", "--sequences", "12", "--seed", "1", "-o", "a"],
                vec!["simulate", "--sequences", "9", "--seed", "2", "-o", "b"],
            ],
            vec!["convert", "a", "-o", "rc", "--to", "repcount", "--to-layout", "common13"],
            vec!["convert", "b", "-o", "rc", "--to", "repcount", "--to-layout", "common13"],
            vec!["rc"],
        ),
        Case::new(
            "convert-file",
            vec![
                vec!["simulate", "--program", "squat x8", "--seed", "1", "-o", "a.json"],
                vec!["simulate", "--program", "squat x8", "--seed", "2", "-o", "b.json"],
            ],
            vec!["convert", "a.json", "-o", "c.csv"],
            vec!["convert", "b.json", "-o", "c.csv"],
            vec!["c.csv"],
        ),
        Case::new(
            "render",
            vec![
                vec!["simulate", "--program", "squat x2", "--seed", "1", "-o", "a.json"],
                vec!["simulate", "--program", "squat x2", "--seed", "2", "-o", "b.json"],
            ],
            vec!["render", "a.json", "-o", "r.gif", "--size", "120x120", "--stride", "2"],
            vec!["render", "b.json", "-o", "r.gif", "--size", "120x120", "--stride", "2"],
            vec!["r.gif"],
        ),
        Case::new(
            "primitives",
            vec![
                vec!["simulate", "--program", "squat x3", "--seed", "1", "-o", "a.json"],
                vec!["simulate", "--program", "squat x3", "--seed", "2", "-o", "b.json"],
            ],
            vec!["primitives", "a.json", "-o", "p.json", "--stats-json", "st.json"],
            vec!["primitives", "b.json", "-o", "p.json", "--stats-json", "st.json"],
            vec!["p.json", "st.json"],
        ),
        Case::new(
            "synthesize",
            vec![],
            vec!["synthesize", "squat x2", "--seed", "1", "-o", "a.npy", "--gif", "a.gif"],
            vec!["synthesize", "squat x2", "--seed", "2", "-o", "a.npy", "--gif", "a.gif"],
            vec!["a.npy", "a.gif"],
        ),
        Case::new(
            "concepts-learn",
            vec![
                vec!["simulate", "--sequences", "6", "--seed", "1", "--exercises", "squat,jump_jack", "-o", "a"],
                vec!["simulate", "--sequences", "6", "--seed", "2", "--exercises", "squat,jump_jack", "-o", "b"],
            ],
            vec!["concepts", "learn", "a", "-o", "lib.json"],
            vec!["concepts", "learn", "b", "-o", "lib.json"],
            vec!["lib.json"],
        ),
        Case::new(
            "edit",
            vec![vec!["simulate", "--program", "squat x3", "--seed", "1", "-o", "s.json"]],
            vec!["edit", "s.json", "--use-labels", "--ops", "count 1 4", "--seed", "1", "-o", "e.npy"],
            vec!["edit", "s.json", "--use-labels", "--ops", "count 1 4", "--seed", "2", "-o", "e.npy"],
            vec!["e.npy"],
        ),
        // Training writes at its end: the kills fall in its second half and just after it, where
        // the model directory is written and swapped in.
        Case {
            window: (0.5, 1.2),
            timed: true,
            ..Case::new(
                "train",
                vec![vec!["simulate", "--sequences", "3", "--seed", "1", "--exercises", "squat,jump_jack", "-o", "a"]],
                vec!["train", "a", "-o", "m", "--epochs", "1", "--synthetic", "0", "--committee", "1", "--no-augment", "--self-train-rounds", "0", "--hidden", "8", "--seed", "1"],
                vec!["train", "a", "-o", "m", "--epochs", "1", "--synthetic", "0", "--committee", "1", "--no-augment", "--self-train-rounds", "0", "--hidden", "8", "--seed", "2"],
                vec!["m"],
            )
        },
    ];
    // pose needs the real video of ../shared/data and ffmpeg; five frames keep each run short.
    let video = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/sports2d_demo/sports2d_demo.mp4");
    let has_ffprobe = Command::new("ffprobe").arg("-version").output().is_ok_and(|o| o.status.success());
    if video.is_file() && has_ffprobe {
        let video: &'static str = Box::leak(video.display().to_string().into_boxed_str());
        let models: &'static str = Box::leak(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/pose").display().to_string().into_boxed_str());
        let pose = |frames: &'static str| vec!["pose", video, "-o", "p.json", "--roi", "360,0,640,600", "--frames", frames, "--model", "lite", "--model-dir", models];
        cases.push(Case::new("pose", vec![], pose("0-4"), pose("5-9"), vec!["p.json"]));
    } else {
        eprintln!("fault injection: pose skipped ({} or ffprobe not found)", video.display());
    }
    let only = std::env::var("PMC_FAULT_ONLY").ok();
    let cases: Vec<Case> = cases.into_iter().filter(|c| only.as_deref().is_none_or(|o| o.split(',').any(|n| n == c.name))).collect();
    let t0 = Instant::now();
    for (k, case) in cases.iter().enumerate() {
        let t = Instant::now();
        let (o, n, tmp) = check(case, 0x9E37_79B9_7F4A_7C15 ^ k as u64);
        eprintln!(
            "{:<17} {} kills: old {o}, new {n} outputs; {tmp} temporaries of killed runs seen, all removed by the next complete run; {:.1} s",
            case.name,
            runs(),
            t.elapsed().as_secs_f64()
        );
    }
    eprintln!("fault injection: {:.1} s", t0.elapsed().as_secs_f64());
}
