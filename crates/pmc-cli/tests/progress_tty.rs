//! Progress bars on a terminal: long commands draw one on stderr when it is a terminal (here a
//! pseudo-terminal made by util-linux `script`), and none with `--quiet`. Skipped with a printed
//! reason where `script` is absent. (`limits_conventions.rs` checks that a pipe or file gets none.)

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> PathBuf {
    std::env::var_os("PMC_TEST_BIN").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmc")))
}

fn scratch() -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmc-progress-tty-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn has_script() -> bool {
    Command::new("script").arg("--version").output().is_ok_and(|o| o.status.success())
}

/// Runs `pmc ARGS` with stdout and stderr on a pseudo-terminal; returns what the terminal got.
fn on_terminal(dir: &Path, args: &[&str]) -> String {
    // `script -c` runs the line through a shell: every word single-quoted.
    let quote = |a: &str| format!("'{}'", a.replace('\'', r"'\''"));
    let line = std::iter::once(quote(&bin().display().to_string())).chain(args.iter().map(|a| quote(a))).collect::<Vec<_>>().join(" ");
    let o = Command::new("script").args(["-qec", &line, "/dev/null"]).current_dir(dir).output().expect("run script");
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{line}: {text}");
    text
}

fn drew_a_bar(text: &str, label: &str) -> bool {
    // indicatif redraws a line with a carriage return and an erase-line sequence.
    text.contains("\u{1b}[2K") && text.contains(label)
}

#[test]
fn long_commands_draw_progress_on_a_terminal_and_not_with_quiet() {
    if !has_script() {
        eprintln!("skipped: util-linux `script` not found (needed for a pseudo-terminal)");
        return;
    }
    let d = scratch();
    let runs: Vec<(Vec<&str>, &str)> = vec![
        (vec!["simulate", "--sequences", "4", "--seed", "1", "-o", "sim"], "simulate"),
        (vec!["simulate", "--program", "squat x6", "--seed", "1", "-o", "s.json"], ""),
        (vec!["render", "s.json", "-o", "r.gif", "--size", "160x160"], "render"),
        (vec!["describe", "sim", "--json"], "describe"),
        (vec!["primitives", "sim", "-o", "p.jsonl"], "primitives"),
        (vec!["synthesize", "squat x4", "-o", "y.npy", "--gif", "y.gif", "--seed", "1"], "gif"),
        (vec!["eval", "roundtrip", "--programs", "3"], "roundtrip"),
        // One sequence longer than a describe window (3000 frames): a bar over its frames.
        (vec!["simulate", "--program", "squat x120", "--seed", "1", "-o", "long.json"], ""),
        (vec!["describe", "long.json"], "describe"),
    ];
    for (args, label) in &runs {
        let shown = on_terminal(&d, args);
        if label.is_empty() {
            continue;
        }
        assert!(drew_a_bar(&shown, label), "pmc {args:?} drew no '{label}' progress bar on a terminal: {shown:?}");
        let mut quiet = args.clone();
        quiet.push("--quiet");
        let shown = on_terminal(&d, &quiet);
        assert!(!shown.contains("\u{1b}[2K") && !shown.contains("eta "), "pmc {quiet:?} drew progress: {shown:?}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
