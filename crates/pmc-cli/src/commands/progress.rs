//! Progress bars of long commands, on stderr.
//!
//! A bar is drawn only when stderr is a terminal and the global `--quiet` is not given; otherwise
//! [`bar`] returns a hidden bar, so a command updates its bar the same way either way and nothing
//! progress-like reaches a log file or a pipe.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal as _;
use std::sync::atomic::{AtomicBool, Ordering};

/// `pmc --quiet`: set once by `main` before the command runs (a display setting of the whole
/// process, like the terminal itself, so it is not threaded through every command's options).
static QUIET: AtomicBool = AtomicBool::new(false);

/// Records the global `--quiet`.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

/// Whether bars are drawn: stderr is a terminal and `--quiet` was not given.
pub fn enabled() -> bool {
    !QUIET.load(Ordering::Relaxed) && std::io::stderr().is_terminal()
}

/// A bar of `len` steps of `unit` (e.g. "frames"), labelled `what`; hidden unless [`enabled`].
/// `len` 0 means not yet known (set it later with `set_length`).
pub fn bar(what: &str, len: u64, unit: &str) -> ProgressBar {
    if !enabled() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    let template = format!("{{spinner}} {what} {{msg}} {{bar:30}} {{pos}}/{{len}} {unit} {{per_sec}} eta {{eta}}");
    b.set_style(ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()));
    b
}

/// A bar for `items` sequences of a dataset; none (hidden) for a single one, whose own work
/// may have a finer bar.
pub fn sequences(what: &str, items: usize) -> ProgressBar {
    if items < 2 {
        return ProgressBar::hidden();
    }
    bar(what, items as u64, "sequences")
}

/// A spinner with the elapsed time for work of unknown length, labelled `what`; hidden unless
/// [`enabled`]. Print beside it with `spinner.suspend(|| eprintln!(...))`.
pub fn spinner(what: &str) -> ProgressBar {
    if !enabled() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
    let template = format!("{{spinner}} {what} {{elapsed}} {{msg}}");
    b.set_style(ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_spinner()));
    b.enable_steady_tick(std::time::Duration::from_millis(200));
    b
}
