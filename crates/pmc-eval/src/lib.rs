//! Evaluation of motion synthesis, following the supplementary's section 5 and method.md
//! "Evaluation":
//!
//! * [`classifier`]: the feature extractor, a GRU action classifier on single repetitions
//!   (2 layers, hidden 128, zero initial state, a 30-unit tanh layer = the feature, then the class
//!   layer), trained on real repetitions of training videos;
//! * [`metrics`]: FID (unbiased covariances, trace of the square root through symmetric
//!   eigen-decompositions, [`linalg`]), Acc, Div, MM; exact DTW, APE and AVE; mean and 95% interval;
//! * [`data`]: the video split, real repetitions in the space synthesis outputs;
//! * [`baselines`]: nearest training repetition copy, whole-repetition Gaussian;
//! * [`plausibility`]: limb lengths, joint angles, proportions and travel of motion against real clips;
//! * [`suite`]: the whole protocol over independent runs and its report; [`plot`]: the cov_f
//!   ablation figure.
//!
//! Library code never prints and never panics on bad input; every random choice is ChaCha8 with a
//! seed derived from the suite seed.

pub mod baselines;
pub mod classifier;
pub mod data;
pub mod linalg;
pub mod metrics;
pub mod plausibility;
pub mod plot;
pub mod suite;

/// Errors of evaluation; each is one line.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("input: {0}")]
    Input(String),
    #[error("classifier: {0}")]
    Model(String),
    #[error("synthesis: {0}")]
    Synthesis(String),
    #[error("{0}")]
    Io(String),
}

pub type Result<T> = std::result::Result<T, Error>;
