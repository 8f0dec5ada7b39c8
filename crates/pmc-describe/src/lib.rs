//! Motion description: from keypoints to a program (`jump_jack x5; squat x3`) with a frame span
//! per repetition.
//!
//! The front door is [`Describer`]: a [`Model`] (the bundled one, or one `pmc train` wrote) and
//! its settings describe a [`Sequence`](pmc_motion::Sequence) from any source as a
//! [`Description`] of [`Block`]s and [`Repetition`]s.
//!
//! ```
//! use pmc_describe::{Describer, Model};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
//! // The bundled model (a committee of three; `pmc train` writes others).
//! let model = Model::load_dir(&root.join("models/default"))?;
//! // Any `Sequence` will do: read by pmc-io (here the bundled MediaPipe sample), tracked from a
//! // video by pmc-pose, or simulated by pmc-sim.
//! let sample = root.join("samples/sports2d/reference_keypoints_mediapipe_box_person.json");
//! let seq = pmc_io::read_input(&sample, pmc_io::Format::Auto)?.items.remove(0).sequence;
//! let d = Describer::new(&model).describe(&seq)?;
//! assert_eq!(d.program_text(seq.fps), "jump_jack x2 (0.0-2.2 s)");
//! assert_eq!(d.program[0].repetitions.len(), 2);
//! // The network's own counts, without the count refinement (`pmc describe --no-refine`):
//! let raw = Describer::new(&model).refinement(None).describe(&seq)?;
//! assert_eq!(raw.tokens(), ["jump_jack", "jump_jack"]);
//! # Ok(()) }
//! ```
//!
//! The stages behind it, each its own module:
//! * [`features`]: the common preprocessing and the units (primitives) and their features;
//!   [`model`]: the network (candle), its saved form and committees; [`phase`]: the learnt,
//!   class-agnostic phase counter;
//! * [`ctc`]: CTC loss, greedy and prefix-beam decoding, forced alignment; the count refinement
//!   (pose-signal peaks and the phase step) on top of the network's reading;
//! * [`train`] and [`recipe`]: CTC training and the recipe of `pmc train`; [`cv`]: the
//!   cross-validation of `pmc eval describe`; [`metrics`]: MAE / OBO, SeqAcc, NormED, AP.
//!
//! Library code never prints and never panics on bad input; every result is deterministic per
//! seed.

pub mod classify;
pub mod ctc;
pub mod cv;
mod describer;
mod description;
pub mod features;
pub mod live;
pub mod metrics;
pub mod model;
pub mod open;
pub mod phase;
pub mod recipe;
mod refine;
mod signal;
mod tensor;
pub mod train;
pub mod vocab;

pub use describer::{Describer, DEFAULT_BEAM, DEFAULT_WINDOW, MIN_WHOLE_SCORE, MIN_WINDOW};
pub use description::{Block, Description, Repetition};
pub use live::{LiveDescriber, LiveEvent, LiveParams};
pub use model::Model;
pub use refine::RefineParams;

/// Errors of the description model.
#[derive(Debug, thiserror::Error)]
pub enum DescribeError {
    #[error("bad input: {0}")]
    Input(String),
    #[error("transcript needs {needed} lattice positions, only {positions} available")]
    Infeasible { positions: usize, needed: usize },
    #[error("model: {0}")]
    Model(String),
}
