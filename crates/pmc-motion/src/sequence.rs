//! The keypoint sequence: T frames x J joints x (x, y), with per-joint confidence.

use crate::{Layout, MotionError};
use serde::{Deserialize, Serialize};

/// Which coordinate space a sequence's positions are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoordSpace {
    /// Image pixels (y down).
    Pixels,
    /// Each frame min-max normalised on its own to [0, 1] per axis (RepCount). Position and scale are gone.
    UnitPerFrame,
    /// Some other unit-square normalisation of the whole sequence (e.g. MediaPipe normalised coordinates).
    Unit,
    /// The project's canonical 512 x 512 canvas (body height about 400, y down).
    Canonical,
    /// Projected motion capture or simulator output, in arbitrary units (y down).
    World,
}

/// Where a sequence came from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceMeta {
    /// A short name (file stem, dataset entry name).
    pub name: String,
    /// The file it was read from, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// The reader that produced it (`mediapipe_json`, `openpose`, `repcount`, ...).
    #[serde(default)]
    pub format: String,
    /// Image size in pixels, where known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_size: Option<[u32; 2]>,
    /// The frame number in the source of this sequence's first frame.
    #[serde(default)]
    pub first_frame: usize,
}

/// What a source annotates about a whole clip: its action class and camera view (Penn Action's
/// `action` and `pose`). Not repetition labels: those are [`crate::Labels`], and a clip with an
/// annotation has no repetition count unless its item has labels too.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Annotation {
    /// The action of the whole clip (`squat`, `tennis_serve`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action: Option<String>,
    /// The coarse camera view (`front`, `back`, `left`, `right`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
}

impl Annotation {
    pub fn is_empty(&self) -> bool {
        self.action.is_none() && self.view.is_none()
    }
}

/// A 2D keypoint sequence.
///
/// Positions are stored frame-major (`t * J + j`). A missing detection has NaN position and
/// confidence 0; readers never produce zeros for missing points. Use [`crate::interpolate_missing`]
/// to fill them.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    layout: Layout,
    num_frames: usize,
    xy: Vec<[f64; 2]>,
    conf: Vec<f32>,
    /// Frames per second, when the source records it.
    pub fps: Option<f64>,
    pub space: CoordSpace,
    pub source: SourceMeta,
    /// The source's annotation of the whole clip (empty for most formats).
    pub annotation: Annotation,
}

impl Sequence {
    /// Builds a sequence from frame-major positions and confidences.
    ///
    /// Checks shapes, that every position is finite or NaN-with-zero-confidence, and that
    /// confidences are finite and in [0, 1] (up to rounding).
    pub fn new(
        layout: Layout,
        xy: Vec<[f64; 2]>,
        conf: Vec<f32>,
        space: CoordSpace,
    ) -> Result<Sequence, MotionError> {
        let j = layout.num_joints();
        if xy.len() % j != 0 {
            return Err(MotionError::Shape(format!(
                "{} positions is not a multiple of {} joints ({})",
                xy.len(),
                j,
                layout.describe()
            )));
        }
        if conf.len() != xy.len() {
            return Err(MotionError::Shape(format!(
                "{} confidences for {} positions",
                conf.len(),
                xy.len()
            )));
        }
        let num_frames = xy.len() / j;
        for (i, (p, c)) in xy.iter().zip(&conf).enumerate() {
            let (t, jj) = (i / j, i % j);
            if !c.is_finite() || *c < 0.0 || *c > 1.0 + 1e-4 {
                return Err(MotionError::Value(format!(
                    "confidence {c} out of [0, 1] at frame {t}, joint {}",
                    layout.joint_names()[jj]
                )));
            }
            let finite = p[0].is_finite() && p[1].is_finite();
            let nan = p[0].is_nan() && p[1].is_nan();
            if !(finite || (nan && *c == 0.0)) {
                return Err(MotionError::Value(format!(
                    "non-finite position ({}, {}) at frame {t}, joint {}",
                    p[0],
                    p[1],
                    layout.joint_names()[jj]
                )));
            }
        }
        Ok(Sequence {
            layout,
            num_frames,
            xy,
            conf,
            fps: None,
            space,
            source: SourceMeta::default(),
            annotation: Annotation::default(),
        })
    }

    /// Builds a fully observed sequence (confidence 1 everywhere).
    pub fn from_positions(
        layout: Layout,
        xy: Vec<[f64; 2]>,
        space: CoordSpace,
    ) -> Result<Sequence, MotionError> {
        let conf = vec![1.0; xy.len()];
        Sequence::new(layout, xy, conf, space)
    }

    pub fn with_fps(mut self, fps: Option<f64>) -> Self {
        self.fps = fps;
        self
    }

    pub fn with_source(mut self, source: SourceMeta) -> Self {
        self.source = source;
        self
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }
    pub fn num_frames(&self) -> usize {
        self.num_frames
    }
    pub fn num_joints(&self) -> usize {
        self.layout.num_joints()
    }
    pub fn is_empty(&self) -> bool {
        self.num_frames == 0
    }
    /// All positions, frame-major.
    pub fn positions(&self) -> &[[f64; 2]] {
        &self.xy
    }
    /// All confidences, frame-major.
    pub fn confidences(&self) -> &[f32] {
        &self.conf
    }
    /// The J positions of frame t.
    pub fn frame(&self, t: usize) -> &[[f64; 2]] {
        let j = self.num_joints();
        &self.xy[t * j..(t + 1) * j]
    }
    /// The J confidences of frame t.
    pub fn frame_conf(&self, t: usize) -> &[f32] {
        let j = self.num_joints();
        &self.conf[t * j..(t + 1) * j]
    }
    pub fn get(&self, t: usize, j: usize) -> [f64; 2] {
        self.xy[t * self.num_joints() + j]
    }
    /// Whether joint j of frame t has no detection.
    pub fn is_missing(&self, t: usize, j: usize) -> bool {
        self.xy[t * self.num_joints() + j][0].is_nan()
    }
    /// Whether frame t has at least one detected joint.
    pub fn frame_detected(&self, t: usize) -> bool {
        self.frame(t).iter().any(|p| !p[0].is_nan())
    }
    /// Number of missing joint positions.
    pub fn missing_count(&self) -> usize {
        self.xy.iter().filter(|p| p[0].is_nan()).count()
    }
    /// Fraction of joint positions that are missing.
    pub fn missing_fraction(&self) -> f64 {
        if self.xy.is_empty() {
            0.0
        } else {
            self.missing_count() as f64 / self.xy.len() as f64
        }
    }

    /// Mutable positions; callers keep the NaN-means-missing rule.
    pub(crate) fn positions_mut(&mut self) -> &mut [[f64; 2]] {
        &mut self.xy
    }
    pub(crate) fn conf_mut(&mut self) -> &mut [f32] {
        &mut self.conf
    }

    /// Applies `f` to every observed position (missing ones stay missing).
    pub fn map_positions(&self, mut f: impl FnMut(usize, usize, [f64; 2]) -> [f64; 2]) -> Sequence {
        let j = self.num_joints();
        let mut out = self.clone();
        for (i, p) in out.xy.iter_mut().enumerate() {
            if !p[0].is_nan() {
                *p = f(i / j, i % j, *p);
            }
        }
        out
    }

    /// Frames [a, b) as a new sequence.
    pub fn slice(&self, a: usize, b: usize) -> Sequence {
        let b = b.min(self.num_frames);
        let a = a.min(b);
        let j = self.num_joints();
        let mut source = self.source.clone();
        source.first_frame += a;
        Sequence {
            layout: self.layout,
            num_frames: b - a,
            xy: self.xy[a * j..b * j].to_vec(),
            conf: self.conf[a * j..b * j].to_vec(),
            fps: self.fps,
            space: self.space,
            source,
            annotation: self.annotation.clone(),
        }
    }

    /// Appends another sequence of the same layout and space.
    pub fn concat(&mut self, other: &Sequence) -> Result<(), MotionError> {
        if other.layout != self.layout {
            return Err(MotionError::Shape(format!(
                "cannot join {} and {} sequences",
                self.layout, other.layout
            )));
        }
        self.xy.extend_from_slice(&other.xy);
        self.conf.extend_from_slice(&other.conf);
        self.num_frames += other.num_frames;
        Ok(())
    }

    /// Re-expresses the sequence in another layout through shared joint names.
    pub fn to_layout(&self, target: Layout) -> Result<Sequence, MotionError> {
        if target == self.layout {
            return Ok(self.clone());
        }
        let map = self.layout.mapping_to(target).map_err(|missing| {
            MotionError::Shape(format!(
                "{} has no joints {} needed by {}",
                self.layout.describe(),
                missing.join(", "),
                target.describe()
            ))
        })?;
        let j = self.num_joints();
        let mut xy = Vec::with_capacity(self.num_frames * map.len());
        let mut conf = Vec::with_capacity(self.num_frames * map.len());
        for t in 0..self.num_frames {
            for &m in &map {
                xy.push(self.xy[t * j + m]);
                conf.push(self.conf[t * j + m]);
            }
        }
        let mut out = Sequence::new(target, xy, conf, self.space)?;
        out.fps = self.fps;
        out.source = self.source.clone();
        out.annotation = self.annotation.clone();
        Ok(out)
    }

    /// Duration in seconds where fps is known.
    pub fn duration_s(&self) -> Option<f64> {
        self.fps.map(|f| self.num_frames as f64 / f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// `Sequence::new` never panics: any input is accepted or rejected with an error, and an
        /// accepted sequence holds only finite points or NaN-with-zero-confidence.
        #[test]
        fn new_validates_without_panicking(
            vals in proptest::collection::vec(prop_oneof![
                Just(f64::NAN), Just(f64::INFINITY), -1e6f64..1e6], 0..80),
            confs in proptest::collection::vec(prop_oneof![Just(f32::NAN), Just(0.0f32), -1.0f32..2.0], 0..40),
        ) {
            let xy: Vec<[f64; 2]> = vals.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            if let Ok(s) = Sequence::new(Layout::Common13, xy, confs, CoordSpace::Pixels) {
                for (p, c) in s.positions().iter().zip(s.confidences()) {
                    prop_assert!((p[0].is_finite() && p[1].is_finite()) || (p[0].is_nan() && *c == 0.0));
                }
                prop_assert_eq!(s.positions().len(), s.num_frames() * 13);
            }
        }
    }

    #[test]
    fn shape_errors_are_reported() {
        let e = Sequence::from_positions(Layout::Coco17, vec![[0.0, 0.0]; 20], CoordSpace::Pixels).unwrap_err();
        assert!(e.to_string().contains("multiple of 17"), "{e}");
        let e = Sequence::new(Layout::Common13, vec![[f64::NAN, 1.0]; 13], vec![0.0; 13], CoordSpace::Pixels)
            .unwrap_err();
        assert!(e.to_string().contains("non-finite"), "{e}");
    }

    #[test]
    fn slice_concat_and_layout_mapping() {
        let xy: Vec<[f64; 2]> = (0..33 * 4).map(|i| [i as f64, -(i as f64)]).collect();
        let s = Sequence::from_positions(Layout::BlazePose33, xy, CoordSpace::Pixels).unwrap();
        let mut a = s.slice(0, 2);
        a.concat(&s.slice(2, 4)).unwrap();
        assert_eq!(a.positions(), s.positions());
        let c = s.to_layout(Layout::Coco17).unwrap();
        assert_eq!(c.get(1, 5), s.get(1, 11)); // left_shoulder
        assert!(s.to_layout(Layout::Body25).is_err()); // BlazePose has no neck / mid_hip
    }
}
