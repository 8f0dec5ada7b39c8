//! `pmc`: Programmatic Motion Concepts from the command line.
//!
//! This binary only parses flags and wires the libraries together; each subcommand lives in its
//! own module under `commands/` with an `Args` struct and a `run` function.

mod commands;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "pmc",
    version,
    about = "Programmatic Motion Concepts: describe, synthesise and edit human motion as programs",
    long_about = "pmc turns 2D body keypoints into an interpretable program of what a person does \
                  (`jump_jack x5; squat x3`, each repetition located in time), synthesises motion \
                  from such programs, and edits real motion by editing its program.",
    after_help = "Run `pmc <COMMAND> --help` for the options and examples of each command."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Draw no progress bars (they are drawn on stderr only when it is a terminal).
    #[arg(long, global = true)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Summarise sequences: frames, joints, layout, fps, % missing.
    Info(commands::info::Args),
    /// Convert keypoints between formats (JSON, CSV, NPY, RepCount) and layouts.
    Convert(commands::convert::Args),
    /// Simulate labelled exercise sequences (a RepCount-layout dataset or one sequence file).
    Simulate(commands::simulate::Args),
    /// Draw a sequence as a stick figure: animated GIF, PNG contact sheet or frame, MP4.
    Render(commands::render::Args),
    /// BlazePose keypoints from a video (pure Rust; ffmpeg decodes): `pmc pose VIDEO -o keypoints.json`.
    Pose(commands::pose::Args),
    /// Extract cubic-spline primitives (concrete programs) with reconstruction statistics.
    Primitives(commands::primitives::Args),
    /// Train a description model (CTC over primitives) on a labelled dataset.
    Train(commands::train::Args),
    /// Describe sequences as programs (`jump_jack x5 (0.0-6.1 s); squat x3 (6.4-11.0 s)`).
    Describe(commands::describe::Args),
    /// Concept libraries: `pmc concepts learn DATASET -o LIB`, `pmc concepts show [LIB]`, and
    /// teaching a model a new concept: `pmc concepts add NAME EXAMPLE... --model M -o DIR`.
    Concepts(commands::concepts::Args),
    /// Synthesise motion from a program (`jump_jack x3; squat x2`) with a concept library.
    Synthesize(commands::synthesize::Args),
    /// Edit real motion through its program (`--ops 'count 1 8; delete 2'` or `--program NEW`).
    Edit(commands::edit::Args),
    /// Evaluation: `pmc eval describe DATASET`, `pmc eval synthesis DATASET`, `pmc eval roundtrip`.
    Eval(commands::eval::Args),
    /// Single-threaded benchmarks: `pmc bench primitives`, `pmc bench describe`.
    Bench(commands::bench::Args),
    /// A local web app: open a video or keypoints, see its program, edit, synthesise, count live.
    Serve(commands::serve::Args),
}

/// Restores the default action of SIGPIPE (Rust ignores it, so a print to a closed pipe, as in
/// `pmc describe DATASET --json | head -1`, would panic): the process then ends quietly, as other
/// Unix tools do.
#[cfg(unix)]
fn default_sigpipe() {
    // SAFETY: `signal` with SIG_DFL only changes this process's disposition of SIGPIPE; it runs
    // first thing in `main`, before any other thread exists, and touches no Rust memory.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    #[cfg(unix)]
    default_sigpipe();
    let cli = Cli::parse();
    commands::progress::set_quiet(cli.quiet);
    let result = match cli.command {
        Command::Info(a) => commands::info::run(a),
        Command::Pose(a) => commands::pose::run(a),
        Command::Convert(a) => commands::convert::run(a),
        Command::Simulate(a) => commands::simulate::run(a),
        Command::Render(a) => commands::render::run(a),
        Command::Train(a) => commands::train::run(a),
        Command::Describe(a) => commands::describe::run(a),
        Command::Eval(a) => commands::eval::run(a),
        Command::Primitives(a) => commands::primitives::run(a),
        Command::Bench(a) => commands::bench::run(a),
        Command::Concepts(a) => commands::concepts::run(a),
        Command::Synthesize(a) => commands::synthesize::run(a),
        Command::Edit(a) => commands::edit::run(a),
        Command::Serve(a) => commands::serve::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the error and its causes, joined.
            let msg = e.chain().map(|c| c.to_string()).collect::<Vec<_>>().join(": ");
            eprintln!("pmc: error: {msg}");
            ExitCode::from(2)
        }
    }
}
