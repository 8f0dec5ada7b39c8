//! The two networks: loading (with the in-memory rewrite of [`crate::convert`]) and running them.

use crate::geometry::{sample_rect, Border, Rect};
use crate::video::Image;
use pmc_io::{Error, Result};
use std::path::{Path, PathBuf};
use tract_tflite::prelude::*;

type Plan = std::sync::Arc<TypedSimplePlan>;

/// Which landmark network to use (MediaPipe's model complexity 0, 1, 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ModelKind {
    Lite,
    #[default]
    Full,
    Heavy,
}

impl ModelKind {
    pub const NAMES: &'static [&'static str] = &["lite", "full", "heavy"];

    pub fn from_name(s: &str) -> Option<ModelKind> {
        Some(match s {
            "lite" => ModelKind::Lite,
            "full" => ModelKind::Full,
            "heavy" => ModelKind::Heavy,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Lite => "lite",
            ModelKind::Full => "full",
            ModelKind::Heavy => "heavy",
        }
    }

    pub fn landmark_file(self) -> String {
        format!("pose_landmark_{}.tflite", self.name())
    }
}

/// The detector's file name.
pub const DETECTOR_FILE: &str = "pose_detection.tflite";

/// The directory holding the models: `$PMC_POSE_MODELS`, else the repository's `models/pose`.
pub fn default_model_dir() -> PathBuf {
    match std::env::var_os("PMC_POSE_MODELS") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/pose"),
    }
}

/// Reads a MediaPipe `.tflite`, rewrites it for tract in memory and builds an optimised plan.
pub fn load_plan(path: &Path) -> Result<Plan> {
    let bytes = std::fs::read(path).map_err(|e| {
        let hint = if e.kind() == std::io::ErrorKind::NotFound { " (see models/pose/README.md for how to fetch it)" } else { "" };
        Error::new(path, format!("cannot read model: {e}{hint}"))
    })?;
    let (converted, _) = crate::convert::convert_tflite(&bytes).map_err(|e| Error::new(path, format!("cannot convert model: {e}")))?;
    let model = tract_tflite::tflite()
        .model_for_read(&mut &converted[..])
        .and_then(keep_used_outputs)
        .and_then(|m| m.into_optimized())
        .and_then(|m| m.into_runnable())
        .map_err(|e| Error::new(path, format!("cannot load model: {}", one_line(&e))))?;
    Ok(model)
}

/// Drops the outputs pmc-pose does not read (the landmark model's segmentation mask and world
/// landmarks), so that their branches are optimised away.
fn keep_used_outputs(mut m: TypedModel) -> TractResult<TypedModel> {
    let wanted: &[&[usize]] = &[&[1, 195], &[1, 1], &[1, 64, 64, 39], &[1, 2254, 12], &[1, 2254, 1]];
    let mut keep = vec![];
    for o in m.output_outlets()?.to_vec() {
        let shape = m.outlet_fact(o)?.shape.as_concrete().map(|s| s.to_vec());
        if shape.as_deref().is_some_and(|s| wanted.contains(&s)) {
            keep.push(o);
        }
    }
    if !keep.is_empty() {
        m.select_output_outlets(&keep)?;
    }
    Ok(m)
}

fn one_line(e: &anyhow_like::Error) -> String {
    e.chain().map(|c| c.to_string()).collect::<Vec<_>>().join(": ").replace('\n', " ")
}

mod anyhow_like {
    pub use tract_tflite::prelude::TractError as Error;
}

fn run(plan: &Plan, path: &Path, input: Vec<f32>, side: usize) -> Result<TVec<TValue>> {
    let t = Tensor::from_shape(&[1, side, side, 3], &input).map_err(|e| Error::new(path, one_line(&e)))?;
    plan.run(tvec!(t.into())).map_err(|e| Error::new(path, format!("inference failed: {}", one_line(&e))))
}

fn as_f32(path: &Path, v: &TValue) -> Result<Vec<f32>> {
    let a = v.to_plain_array_view::<f32>().map_err(|e| Error::new(path, one_line(&e)))?;
    Ok(a.iter().copied().collect())
}

/// A pose detection in image pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    pub score: f32,
    /// xmin, ymin, xmax, ymax.
    pub bbox: [f64; 4],
    /// Four keypoints: mid-hip centre, a point fixing size and rotation, and two more.
    pub keypoints: [[f64; 2]; 4],
}

/// The SSD anchor centres of BlazePose's detector (fixed anchor size, so only centres matter).
pub fn ssd_anchors() -> Vec<[f32; 2]> {
    let strides = [8usize, 16, 32, 32, 32];
    let (num_layers, min_scale, max_scale, size) = (5usize, 0.1484375f64, 0.75f64, 224usize);
    let _ = (min_scale, max_scale); // scales only set anchor sizes, which are fixed to 1 here
    let mut out = vec![];
    let mut layer = 0;
    while layer < num_layers {
        let mut last = layer;
        let mut per_cell = 0;
        while last < num_layers && strides[last] == strides[layer] {
            per_cell += 2; // aspect ratio 1.0 plus the interpolated scale
            last += 1;
        }
        let fm = size.div_ceil(strides[layer]);
        for y in 0..fm {
            for x in 0..fm {
                for _ in 0..per_cell {
                    out.push([(x as f32 + 0.5) / fm as f32, (y as f32 + 0.5) / fm as f32]);
                }
            }
        }
        layer = last;
    }
    out
}

/// BlazePose's person detector (cheap to clone: the plan is shared).
#[derive(Clone)]
pub struct Detector {
    plan: Plan,
    path: PathBuf,
    anchors: Vec<[f32; 2]>,
}

const DET: usize = 224;

impl Detector {
    pub fn load(dir: &Path) -> Result<Detector> {
        let path = dir.join(DETECTOR_FILE);
        Ok(Detector { plan: load_plan(&path)?, path, anchors: ssd_anchors() })
    }

    /// Raw outputs (2254 x 12 regressors, 2254 logits) for an already prepared input.
    pub fn raw(&self, input: Vec<f32>) -> Result<(Vec<f32>, Vec<f32>)> {
        let out = run(&self.plan, &self.path, input, DET)?;
        let mut reg = None;
        let mut cls = None;
        for o in out.iter() {
            match o.shape() {
                [1, 2254, 12] => reg = Some(as_f32(&self.path, o)?),
                [1, 2254, 1] => cls = Some(as_f32(&self.path, o)?),
                _ => {}
            }
        }
        match (reg, cls) {
            (Some(r), Some(c)) => Ok((r, c)),
            _ => Err(Error::new(&self.path, "detector outputs are not 1x2254x12 and 1x2254x1")),
        }
    }

    /// Detections in `img` with score >= `threshold`, after weighted NMS (IoU 0.3), best first.
    pub fn detect(&self, img: &Image, threshold: f32) -> Result<Vec<Detection>> {
        // Letterbox: the square around the image centre, zero border (-1 after normalisation).
        let side = img.width.max(img.height) as f64;
        let rect = Rect { cx: img.width as f64 / 2.0, cy: img.height as f64 / 2.0, w: side, h: side, rotation: 0.0 };
        let input = sample_rect(img, &rect, DET, Border::Zero, 2.0 / 255.0, -1.0);
        let (reg, cls) = self.raw(input)?;
        let mut cands = vec![];
        for (i, a) in self.anchors.iter().enumerate() {
            let s = 1.0 / (1.0 + (-cls[i].clamp(-100.0, 100.0)).exp());
            if s < threshold || !s.is_finite() {
                continue;
            }
            let r = &reg[i * 12..i * 12 + 12];
            let (xc, yc) = (r[0] / DET as f32 + a[0], r[1] / DET as f32 + a[1]);
            let (w, h) = (r[2] / DET as f32, r[3] / DET as f32);
            let mut v = [0f32; 12];
            v[..4].copy_from_slice(&[xc - w / 2.0, yc - h / 2.0, xc + w / 2.0, yc + h / 2.0]);
            for k in 0..4 {
                v[4 + 2 * k] = r[4 + 2 * k] / DET as f32 + a[0];
                v[5 + 2 * k] = r[5 + 2 * k] / DET as f32 + a[1];
            }
            cands.push((s, v));
        }
        let kept = weighted_nms(cands, 0.3);
        // From the letterboxed square back to image pixels.
        let (x0, y0) = (rect.cx - side / 2.0, rect.cy - side / 2.0);
        let px = |x: f32| x0 + x as f64 * side;
        let py = |y: f32| y0 + y as f64 * side;
        Ok(kept
            .into_iter()
            .map(|(s, v)| Detection {
                score: s,
                bbox: [px(v[0]), py(v[1]), px(v[2]), py(v[3])],
                keypoints: [0, 1, 2, 3].map(|k| [px(v[4 + 2 * k]), py(v[5 + 2 * k])]),
            })
            .collect())
    }
}

fn iou(a: &[f32; 12], b: &[f32; 12]) -> f32 {
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = ix * iy;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// MediaPipe's weighted non-maximum suppression: each kept detection is the score-weighted mean
/// of the candidates overlapping the best remaining one by more than `threshold`.
pub fn weighted_nms(mut cands: Vec<(f32, [f32; 12])>, threshold: f32) -> Vec<(f32, [f32; 12])> {
    // Stable sort by descending score keeps the anchor order for ties (deterministic).
    cands.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap_or(std::cmp::Ordering::Equal));
    let mut out = vec![];
    while !cands.is_empty() {
        let top = cands[0];
        let (mut group, rest): (Vec<_>, Vec<_>) = cands.into_iter().partition(|c| iou(&top.1, &c.1) > threshold);
        if group.is_empty() {
            group.push(top);
        }
        let total: f32 = group.iter().map(|c| c.0).sum();
        let mut v = [0f32; 12];
        for c in &group {
            for k in 0..12 {
                v[k] += c.1[k] * c.0 / total;
            }
        }
        out.push((top.0, v));
        cands = rest.into_iter().filter(|c| iou(&top.1, &c.1) <= threshold && c.1 != top.1).collect();
    }
    out
}

/// Landmarks of one crop: 39 points in image pixels with visibility and presence.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmarks {
    /// x, y in image pixels, z in pixels (relative depth), visibility, presence (both in [0, 1]).
    pub points: Vec<[f64; 5]>,
    /// Pose presence score in [0, 1].
    pub flag: f32,
}

/// BlazePose's landmark network.
#[derive(Clone)]
pub struct LandmarkModel {
    plan: Plan,
    path: PathBuf,
}

const LM: usize = 256;

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl LandmarkModel {
    pub fn load(dir: &Path, kind: ModelKind) -> Result<LandmarkModel> {
        let path = dir.join(kind.landmark_file());
        Ok(LandmarkModel { plan: load_plan(&path)?, path })
    }

    /// Raw outputs for a prepared 256x256 input: (195 landmark values, flag, 64x64x39 heatmap).
    pub fn raw(&self, input: Vec<f32>) -> Result<(Vec<f32>, f32, Vec<f32>)> {
        let out = run(&self.plan, &self.path, input, LM)?;
        let (mut lm, mut flag, mut hm) = (None, None, None);
        for o in out.iter() {
            match o.shape() {
                [1, 195] => lm = Some(as_f32(&self.path, o)?),
                [1, 1] => flag = as_f32(&self.path, o)?.first().copied(),
                [1, 64, 64, 39] => hm = Some(as_f32(&self.path, o)?),
                _ => {}
            }
        }
        match (lm, flag, hm) {
            (Some(l), Some(f), Some(h)) => Ok((l, f, h)),
            _ => Err(Error::new(&self.path, "landmark model outputs are not 1x195, 1x1 and 1x64x64x39")),
        }
    }

    /// Runs the network on the rotated crop `rect` of `img`; landmarks come back in image pixels.
    pub fn run(&self, img: &Image, rect: &Rect) -> Result<Landmarks> {
        // No border_mode in pose_landmark_by_roi_cpu: ImageToTensorCalculator's default, replicate.
        let input = sample_rect(img, rect, LM, Border::Replicate, 1.0 / 255.0, 0.0);
        let (raw, flag, hm) = self.raw(input)?;
        let mut pts = Vec::with_capacity(39);
        for k in 0..39 {
            let r = &raw[k * 5..k * 5 + 5];
            pts.push([r[0] / LM as f32, r[1] / LM as f32, r[2] / LM as f32, sigmoid(r[3]), sigmoid(r[4])]);
        }
        refine_from_heatmap(&mut pts, &hm, 64, 39, 7, 0.5);
        let (c, s) = (rect.rotation.cos(), rect.rotation.sin());
        let points = pts
            .iter()
            .map(|p| {
                let (x, y) = (p[0] as f64 - 0.5, p[1] as f64 - 0.5);
                [
                    rect.cx + (c * x * rect.w - s * y * rect.h),
                    rect.cy + (s * x * rect.w + c * y * rect.h),
                    p[2] as f64 * rect.w,
                    p[3] as f64,
                    p[4] as f64,
                ]
            })
            .collect();
        Ok(Landmarks { points, flag: if flag.is_finite() { flag.clamp(0.0, 1.0) } else { 0.0 } })
    }
}

/// MediaPipe's `RefineLandmarksFromHeatmapCalculator`: moves each landmark to the
/// confidence-weighted mean position of its heatmap in a `kernel` window around it (the window
/// shrinks at the heatmap's edges; upstream's bounds checks are reproduced exactly).
pub fn refine_from_heatmap(pts: &mut [[f32; 5]], hm: &[f32], size: usize, channels: usize, kernel: usize, min_conf: f32) {
    let off = (kernel as isize - 1) / 2;
    for (k, p) in pts.iter_mut().enumerate().take(channels) {
        let (cc, cr) = ((p[0] * size as f32) as isize, (p[1] * size as f32) as isize);
        // As MediaPipe: the positions truncate toward zero (a point just left of or above the
        // crop still refines), and the row is checked against the column (`center_col >=
        // hm_height` upstream), so a point up to 3 cells below the heatmap refines over the
        // rows that remain.
        if cc < 0 || cc >= size as isize || cr < 0 || cc >= size as isize {
            continue;
        }
        let (c0, c1) = ((cc - off).max(0), (cc + off + 1).min(size as isize));
        let (r0, r1) = ((cr - off).max(0), (cr + off + 1).min(size as isize));
        let (mut sum, mut wc, mut wr, mut max) = (0f32, 0f32, 0f32, 0f32);
        for r in r0..r1 {
            for c in c0..c1 {
                let v = sigmoid(hm[(r as usize * size + c as usize) * channels + k]);
                sum += v;
                max = max.max(v);
                wc += c as f32 * v;
                wr += r as f32 * v;
            }
        }
        if max >= min_conf && sum > 0.0 {
            p[0] = wc / size as f32 / sum;
            p[1] = wr / size as f32 / sum;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchors_count_and_layout() {
        let a = ssd_anchors();
        assert_eq!(a.len(), 2254);
        assert_eq!(a[0], [0.5 / 28.0, 0.5 / 28.0]);
        assert_eq!(a[0], a[1]);
        assert_eq!(a[1568], [0.5 / 14.0, 0.5 / 14.0]);
        assert_eq!(a[2253], [6.5 / 7.0, 6.5 / 7.0]);
    }

    #[test]
    fn nms_merges_overlaps_and_keeps_separate_boxes() {
        let b = |x: f32, s: f32| {
            let mut v = [0f32; 12];
            v[..4].copy_from_slice(&[x, 0.0, x + 1.0, 1.0]);
            (s, v)
        };
        let out = weighted_nms(vec![b(0.0, 0.9), b(0.1, 0.9), b(5.0, 0.6)], 0.3);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].0, 0.9);
        assert!((out[0].1[0] - 0.05).abs() < 1e-6);
        assert_eq!(out[1].1[0], 5.0);
    }

    #[test]
    fn heatmap_refinement_moves_to_peak() {
        let (size, ch) = (8, 1);
        let mut hm = vec![-10f32; size * size];
        hm[3 * size + 4] = 10.0;
        let mut p = [[3.5 / 8.0, 3.5 / 8.0, 0.0, 0.0, 0.0]];
        refine_from_heatmap(&mut p, &hm, size, ch, 3, 0.5);
        assert!((p[0][0] - 4.0 / 8.0).abs() < 1e-3, "{:?}", p);
        assert!((p[0][1] - 3.0 / 8.0).abs() < 1e-3);
        // Low confidence everywhere: unchanged.
        let hm = vec![-10f32; size * size];
        let mut q = [[0.3, 0.3, 0.0, 0.0, 0.0]];
        refine_from_heatmap(&mut q, &hm, size, ch, 3, 0.5);
        assert_eq!(q[0][0], 0.3);
        // Upstream's bounds: slightly left of the heatmap truncates to column 0 and refines;
        // one row below the bottom still refines over the last rows; far below does not.
        let mut hm = vec![-10f32; size * size];
        hm[7 * size] = 10.0;
        let mut r = [[-0.01, 7.5 / 8.0, 0.0, 0.0, 0.0], [0.05, 8.5 / 8.0, 0.0, 0.0, 0.0], [0.05, 12.0 / 8.0, 0.0, 0.0, 0.0]];
        for p in r.iter_mut() {
            refine_from_heatmap(std::slice::from_mut(p), &hm, size, ch, 3, 0.5);
        }
        assert!((r[0][0] - 0.0).abs() < 1e-3 && (r[0][1] - 7.0 / 8.0).abs() < 1e-3, "{:?}", r[0]);
        assert!((r[1][1] - 7.0 / 8.0).abs() < 1e-3, "{:?}", r[1]);
        assert_eq!(r[2][1], 12.0 / 8.0);
    }
}
