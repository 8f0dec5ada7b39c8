//! The `pmc` binary end to end: MP4 output when ffmpeg exits early, `pmc bench describe` with a
//! dataset that is not one, and the examples of `pmc render --help` run as written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The binary under test; `PMC_TEST_BIN` points these tests at another build (e.g. an older one).
fn pmc_bin() -> PathBuf {
    std::env::var_os("PMC_TEST_BIN").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmc")))
}

fn pmc_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(pmc_bin()).args(args).current_dir(dir).output().expect("run pmc")
}

fn have_ffmpeg() -> bool {
    Command::new("ffmpeg").arg("-version").output().map(|o| o.status.success()).unwrap_or(false)
}

/// A fresh scratch directory, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> TempDir {
        let d = std::env::temp_dir().join(format!("pmc-render-bench-cli-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const BOX: &str = "samples/sports2d/reference_keypoints_mediapipe_box_person.json";

/// Exit code 2 and exactly one line on stderr, `pmc: error: ...`; returns that line.
fn one_line_error(out: &Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "exit {:?} (141 = killed by SIGPIPE), stderr: {err}", out.status);
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("pmc: error: "), "{err}");
    err.trim_end().to_string()
}

#[test]
fn mp4_into_an_unwritable_path_is_a_one_line_error() {
    if !have_ffmpeg() {
        eprintln!("skipped: ffmpeg is not on PATH");
        return;
    }
    let out = pmc_in(&repo(), &["render", BOX, "-o", "/proc/r.mp4", "--frames", "0-5"]);
    let err = one_line_error(&out);
    assert!(err.contains("/proc/r.mp4") && err.contains("ffmpeg"), "{err}");
    assert!(!Path::new("/proc/r.mp4").exists());
}

#[cfg(unix)]
#[test]
fn mp4_with_an_ffmpeg_that_exits_early_is_a_one_line_error_and_leaves_no_file() {
    use std::os::unix::fs::PermissionsExt;
    // An "ffmpeg" that reads no frame, says why on stderr and exits 1 (as ffmpeg does without an
    // encoder); the frames then go into a closed pipe.
    let dir = TempDir::new("fake-ffmpeg");
    let fake = dir.path().join("ffmpeg-no-encoder.sh");
    std::fs::write(&fake, "#!/bin/sh\necho \"Unknown encoder 'libx264'\" >&2\nexit 1\n").unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let outdir = dir.path().join("out");
    std::fs::create_dir(&outdir).unwrap();
    let mp4 = outdir.join("r.mp4");
    let input = repo().join(BOX);
    let out = pmc_in(
        dir.path(),
        &["render", input.to_str().unwrap(), "-o", mp4.to_str().unwrap(), "--frames", "0-5", "--ffmpeg", fake.to_str().unwrap()],
    );
    let err = one_line_error(&out);
    assert!(err.contains(mp4.to_str().unwrap()) && err.contains("Unknown encoder 'libx264'"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&outdir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.is_empty(), "files left behind: {left:?}");
}

#[test]
fn bench_describe_with_a_missing_or_wrong_dataset_is_an_error() {
    let out = pmc_in(&repo(), &["bench", "describe", "/no/such", "--repeat", "1"]);
    let err = one_line_error(&out);
    assert!(err.contains("/no/such"), "{err}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("simulated"), "no benchmark of simulated data");
    // An existing directory that is not a RepCount dataset.
    let dir = TempDir::new("not-a-dataset");
    let out = pmc_in(&repo(), &["bench", "describe", dir.path().to_str().unwrap(), "--repeat", "1"]);
    let err = one_line_error(&out);
    assert!(err.contains(dir.path().to_str().unwrap()) && err.contains("not a RepCount dataset"), "{err}");
}

#[test]
fn bench_describe_without_a_dataset_falls_back_to_simulated_data_where_the_default_is_absent() {
    // From a fresh temporary directory ../shared/data/repcount_dev does not exist.
    let dir = TempDir::new("no-default");
    let cwd = dir.path().join("cwd");
    std::fs::create_dir(&cwd).unwrap();
    let out = pmc_in(&cwd, &["bench", "describe", "--repeat", "1"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("simulated (dataset not found)"), "{stdout}");
}

/// The example lines of `pmc render --help` (after "Examples:").
fn render_examples() -> Vec<String> {
    let out = pmc_in(&repo(), &["render", "--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout).to_string();
    let ex = help.split_once("Examples:").expect("render --help has examples").1;
    ex.lines().map(str::trim).filter(|l| l.starts_with("pmc ")).map(String::from).collect()
}

/// Runs an example line with `sh -c` in `cwd`, with the tested `pmc` first on PATH.
fn run_example(cwd: &Path, line: &str) {
    let bin = pmc_bin().parent().unwrap().to_path_buf();
    let path = std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()))).unwrap();
    let out = Command::new("sh").arg("-c").arg(line).current_dir(cwd).env("PATH", path).output().expect("run sh");
    assert!(
        out.status.success(),
        "example failed ({:?}): {line}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A scratch directory `root/work` where `../shared` is the repository's `../shared`, so that
/// examples naming `../shared/data/...` run as written without writing into the repository.
fn sandbox(root: &Path) -> PathBuf {
    let work = root.join("work");
    std::fs::create_dir(&work).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(repo().join("../shared").canonicalize().unwrap(), root.join("shared")).unwrap();
    work
}

#[test]
fn render_help_contact_sheet_example_runs_as_written() {
    let ds = repo().join("../shared/data/repcount_dev");
    if !ds.is_dir() {
        eprintln!("skipped: {} not found (../shared/data is absent)", ds.display());
        return;
    }
    let ex = render_examples();
    let line = ex.iter().find(|l| l.contains("repcount_dev") && l.contains("--every")).expect("a contact-sheet example with --every");
    let dir = TempDir::new("sheet");
    let work = sandbox(dir.path());
    run_example(&work, line);
    let png = work.join("rc3.png");
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG", "{line}");
    // More cells than --max-cells: a one-line error naming the options that change it.
    let out = pmc_in(&work, &["render", "../shared/data/repcount_dev", "--sequence", "3", "-o", "x.png", "--every", "10", "--max-cells", "24"]);
    let err = one_line_error(&out);
    assert!(err.contains("--max-cells") && err.contains("--every") && err.contains("x.png"), "{err}");
}

#[test]
fn render_help_over_example_names_a_file_a_command_writes() {
    let ex = render_examples();
    assert!(!ex.iter().any(|l| l.contains("reconstruction.json")), "no command writes reconstruction.json");
    let over = ex.iter().find(|l| l.contains("--over")).expect("an --over example");
    if !have_ffmpeg() && over.contains(".mp4") {
        eprintln!("skipped running the --over example: ffmpeg is not on PATH");
        return;
    }
    // The first example writes demo.json, which the --over example reads.
    let first = ex.iter().find(|l| l.starts_with("pmc simulate") && l.contains("demo.json")).expect("an example writing demo.json");
    let dir = TempDir::new("over");
    run_example(dir.path(), first);
    run_example(dir.path(), over);
    let words: Vec<&str> = over.split_whitespace().collect();
    let out = words[words.iter().rposition(|w| *w == "-o").unwrap() + 1];
    assert!(dir.path().join(out).metadata().unwrap().len() > 0, "{over}");
}
