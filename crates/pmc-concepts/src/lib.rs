//! Concepts, the third level of the PMC hierarchy: learning a generative model of each motion
//! concept from its occurrences, programs as text, synthesis from programs, and editing of real
//! motion through its program.
//!
//! * [`library`]: [`ConceptLibrary`], learnt from [`Occurrence`]s (repetitions found by forced
//!   alignment of transcripts, or annotated boundaries) with length filtering to the modal primitive
//!   count l*_c, similarity filtering against annotated single repetitions (4-point curve distance,
//!   threshold F = 8 canonical units), and one diagonal Gaussian per primitive index over the
//!   primitive's parameters relative to its start point (control-point displacements + duration),
//!   sampled as N(mu, cov_f * sigma^2).
//! * [`program`]: `jump_jack x5; squat x3` and its JSON form.
//! * [`synth`]: repetitions sampled index by index, chained without jumps, blends between concepts,
//!   per-repetition timing.
//! * [`edit`]: edit operations on the program of a described real sequence; unedited repetitions
//!   keep their real primitives.
//! * [`describe`]: the glue to `pmc-describe` (preprocessing, primitives, description, forced
//!   alignment of a known transcript).
//!
//! Library code never prints and never panics on bad input; everything random is ChaCha8 seeded.
//!
//! ```
//! use pmc_concepts::program::Program;
//! let known = vec!["jump_jack".to_string(), "squat".to_string()];
//! let p = Program::parse("jump_jack x5; squat", &known).unwrap();
//! assert_eq!(p.to_string(), "jump_jack x5; squat x1");
//! ```

pub mod augment;
pub mod describe;
pub mod display;
pub mod edit;
pub mod library;
pub mod program;
pub mod roundtrip;
pub mod synth;

pub use edit::{EditOp, Edited, Editor, EditorError, Timeline};
pub use library::{Align, ConceptLibrary, ConceptMode, ConceptModel, ConceptReport, ConceptSpace, Fallback, LearnParams, Occurrence, StartFollow, StartPoses};
pub use program::{BlockSpec, Program};
pub use synth::{max_frame_step, synthesize, StartPose, SynthOptions, Synthesis};

/// Errors of concept learning, synthesis and editing; each is one line.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("program: {0}")]
    Program(String),
    #[error("edit: {0}")]
    Edit(String),
    #[error("concept library: {0}")]
    Library(String),
    #[error("learning: {0}")]
    Learn(String),
    #[error("bad option: {0}")]
    Option(String),
    #[error("description: {0}")]
    Describe(String),
    #[error("primitives: {0}")]
    Primitives(#[from] pmc_primitives::Error),
    #[error("{0}")]
    Motion(#[from] pmc_motion::MotionError),
}

impl From<pmc_describe::DescribeError> for Error {
    fn from(e: pmc_describe::DescribeError) -> Error {
        Error::Describe(e.to_string())
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// Distance between two points.
#[inline]
pub(crate) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}
