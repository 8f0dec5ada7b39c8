//! The motion data model of pmc: the first level of the hierarchy (keypoints).
//!
//! * [`Layout`]: skeleton layouts (BlazePose-33, COCO-17, BODY_25, Halpe-26, DeepMimic-16, Penn-13,
//!   and the common 13-joint subset) with joint names, limbs and name-based mappings.
//! * [`Sequence`]: T x J x (x, y) with per-joint confidence; missing points are NaN with confidence 0;
//!   an [`Annotation`] carries a source's clip-level action and camera view.
//! * [`Dataset`]: labelled sequences (exercise, repetition spans, transcript).
//! * [`preprocess`]: interpolation of missing joints, smoothing, the canonical 512 frame and its
//!   inverse, per-frame min-max normalisation.
//!
//! ```
//! use pmc_motion::{Layout, Sequence, CoordSpace, preprocess};
//! let xy = vec![[0.5, 0.5]; 2 * 13];
//! let seq = Sequence::from_positions(Layout::Common13, xy, CoordSpace::Pixels).unwrap();
//! assert_eq!(seq.num_frames(), 2);
//! let filled = preprocess::interpolate_missing(&seq).unwrap();
//! assert_eq!(filled.missing_count(), 0);
//! ```
//!
//! Architecture invariant: this crate does no I/O and depends on no other pmc crate.

mod dataset;
mod dispatch;
pub mod dtw;
pub mod preprocess;
mod sequence;
mod skeleton;

pub use dataset::{Dataset, Item, Labels};
pub use dtw::dtw_path;
pub use preprocess::{interpolate_missing, to_canonical, CanonicalTransform};
pub use sequence::{Annotation, CoordSpace, Sequence, SourceMeta};
pub use skeleton::Layout;

/// Errors of the motion data model. Readers wrap them with the file name.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum MotionError {
    #[error("empty sequence (no frames)")]
    Empty,
    #[error("wrong shape: {0}")]
    Shape(String),
    #[error("bad value: {0}")]
    Value(String),
}
