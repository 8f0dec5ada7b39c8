//! The `pmc` binary on inputs without a moving body (described as nothing, with the reason on
//! stderr; `pmc edit` refuses them) and on a long sequence (`pmc bench long`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The binary under test; `PMC_TEST_BIN` points these tests at another build (e.g. an older one).
fn pmc_bin() -> PathBuf {
    std::env::var_os("PMC_TEST_BIN").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmc")))
}

fn pmc(dir: &Path, args: &[&str]) -> Output {
    Command::new(pmc_bin()).args(args).current_dir(dir).output().unwrap()
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmc-still-long-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The bundled sample as CSV with every position replaced by `f(frame, joint, x, y)`.
fn variant(dir: &Path, name: &str, f: &mut dyn FnMut(usize, &str, &str, &str) -> (String, String)) -> PathBuf {
    let sample = repo().join("samples/sports2d/reference_keypoints_mediapipe_box_person.json");
    let csv = dir.join("sample.csv");
    let o = pmc(dir, &["convert", sample.to_str().unwrap(), "-o", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let body = std::fs::read_to_string(&csv).unwrap();
    let mut out = String::new();
    for line in body.lines() {
        let cells: Vec<&str> = line.split(',').collect();
        match cells[..] {
            [fr, joint, x, y, c] if fr.parse::<usize>().is_ok() => {
                let (x, y) = f(fr.parse().unwrap(), joint, x, y);
                out.push_str(&format!("{fr},{joint},{x},{y},{c}\n"));
            }
            _ => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    let p = dir.join(format!("{name}.csv"));
    std::fs::write(&p, out).unwrap();
    p
}

#[test]
fn a_still_or_non_body_input_is_described_as_nothing_and_not_edited() {
    let dir = scratch("still");
    let d = dir.as_path();
    let mut first = std::collections::HashMap::new();
    let still = variant(d, "still", &mut |fr, j, x, y| {
        if fr == 0 {
            first.insert(j.to_string(), (x.to_string(), y.to_string()));
        }
        first[j].clone()
    });
    let huge = variant(d, "huge", &mut |_, _, _, _| ("1e308".into(), "1e308".into()));
    // Uniform noise from a fixed-seed xorshift.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let noise = variant(d, "noise", &mut |_, _, _, _| (format!("{:.2}", 1768.0 * next()), format!("{:.2}", 994.0 * next())));
    for (p, why) in [(&still, "no movement"), (&huge, "no movement"), (&noise, "not a body")] {
        let name = p.file_stem().unwrap().to_str().unwrap();
        let o = pmc(d, &["describe", p.to_str().unwrap()]);
        assert!(o.status.success(), "{name}: {}", text(&o.stderr));
        assert_eq!(text(&o.stdout).trim(), "(no repetitions)", "{name}");
        let err = text(&o.stderr);
        assert!(err.contains(&format!("{name}: described as nothing: {why}")), "{name}: {err}");
        let o = pmc(d, &["describe", p.to_str().unwrap(), "--json"]);
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(j["program"].as_array().map(|a| a.len()), Some(0), "{name}");
        assert!(j["reason"].as_str().unwrap().starts_with(why), "{name}: {j}");
        let out = d.join(format!("{name}_edited.npy"));
        let o = pmc(d, &["edit", p.to_str().unwrap(), "--ops", "count 1 3", "-o", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let err = text(&o.stderr);
        assert!(err.contains("nothing to edit") && err.lines().count() == 1, "{name}: {err}");
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_long_describes_a_long_sequence_and_reports_time_and_memory() {
    let dir = scratch("bench");
    let o = pmc(&dir, &["bench", "long", "--frames", "20000"]);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.contains("bench long:     20000 frames") && out.contains("peak memory") && out.contains("repetitions"), "{out}");
}
