//! DeepMimic humanoid clips: raw motion files (`humanoid3d_*.txt`, joint rotations) through forward
//! kinematics, or precomputed 3D joints (`*_joints3d.json`), projected to 2D through a [`Camera`].
//!
//! * Motion file: `{"Loop": "wrap"|"none", "Frames": [[dt, root xyz, root quat wxyz, chest quat,
//!   neck quat, r_hip quat, r_knee angle, r_ankle quat, r_shoulder quat, r_elbow angle, l_hip quat,
//!   l_knee angle, l_ankle quat, l_shoulder quat, l_elbow angle], ...]}` (44 numbers per frame, y up,
//!   metres). Joint rotations are local to the parent; knees and elbows turn about their local z.
//! * Skeleton: the link offsets of DeepMimic's `humanoid.urdf` (urdf units x 0.25 = metres), built in.
//!   The head point is the neck link's centre of mass (0.7 urdf units above the neck joint).
//! * Joints3d file: `{"joints": [16 names], "t": [seconds], "positions": [[[x, y, z] x 16], ...]}`.
//! * Output: [`Layout::DeepMimic16`], [`CoordSpace::World`] (metres at the camera's target distance,
//!   image y down), fps from `dt` / `t`.

use crate::error::{Error, Result};
use crate::util::{self, Msg};
use pmc_motion::{CoordSpace, Dataset, Layout, Sequence};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// URDF units to metres.
pub const URDF_SCALE: f64 = 0.25;

/// Joint origins from `humanoid.urdf` (urdf units), relative to the parent joint, in the parent's
/// frame: (joint, parent, offset).
pub const URDF_OFFSETS: [(&str, &str, [f64; 3]); 14] = [
    ("chest", "root", [0.0, 0.944604, 0.0]),
    ("neck", "chest", [0.0, 0.895576, 0.0]),
    ("right_hip", "root", [0.0, 0.0, 0.339548]),
    ("right_knee", "right_hip", [0.0, -1.686184, 0.0]),
    ("right_ankle", "right_knee", [0.0, -1.639480, 0.0]),
    ("right_shoulder", "chest", [-0.096200, 0.974000, 0.732440]),
    ("right_elbow", "right_shoulder", [0.0, -1.099152, 0.0]),
    ("right_wrist", "right_elbow", [0.0, -1.035788, 0.0]),
    ("left_hip", "root", [0.0, 0.0, -0.339548]),
    ("left_knee", "left_hip", [0.0, -1.686184, 0.0]),
    ("left_ankle", "left_knee", [0.0, -1.639480, 0.0]),
    ("left_shoulder", "chest", [-0.096200, 0.974000, -0.732440]),
    ("left_elbow", "left_shoulder", [0.0, -1.099152, 0.0]),
    ("left_wrist", "left_elbow", [0.0, -1.035788, 0.0]),
];
/// The head point: the neck link's centre of mass (urdf units, neck frame).
pub const HEAD_OFFSET: [f64; 3] = [0.0, 0.7, 0.0];

/// Numbers per motion frame.
pub const MOTION_FRAME_LEN: usize = 44;

/// How 3D points become 2D.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Projection {
    Orthographic,
    Perspective,
}

impl Projection {
    pub fn from_name(s: &str) -> Option<Projection> {
        match s.to_ascii_lowercase().as_str() {
            "ortho" | "orthographic" => Some(Projection::Orthographic),
            "persp" | "perspective" => Some(Projection::Perspective),
            _ => None,
        }
    }
}

/// A camera looking at the clip's mean root position.
///
/// Azimuth 0 is the front view (the camera on the humanoid's +x side, the direction it faces);
/// azimuth 90 views its right side (+z); elevation > 0 looks down from above. Distance is from the
/// target in metres. Perspective output is scaled by the distance, so at the target's depth one unit
/// is one metre in both projections.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub projection: Projection,
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    pub distance_m: f64,
}

impl Default for Camera {
    fn default() -> Camera {
        Camera { projection: Projection::Perspective, azimuth_deg: 0.0, elevation_deg: 0.0, distance_m: 4.0 }
    }
}

impl Camera {
    /// Checks the parameters are usable.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !self.azimuth_deg.is_finite() || !self.elevation_deg.is_finite() {
            return Err("camera angles must be finite".into());
        }
        if self.elevation_deg.abs() > 90.0 {
            return Err(format!("camera elevation {} outside [-90, 90] degrees", self.elevation_deg));
        }
        if !(self.distance_m.is_finite() && self.distance_m > 0.0) {
            return Err(format!("camera distance {} must be positive", self.distance_m));
        }
        Ok(())
    }

    /// Projects world points (y up) seen from `target`; None for points behind a perspective camera.
    pub fn project_points(&self, target: [f64; 3], pts: &[[f64; 3]]) -> Vec<Option<[f64; 2]>> {
        let (az, el) = (self.azimuth_deg.to_radians(), self.elevation_deg.to_radians());
        let d = [el.cos() * az.cos(), el.sin(), el.cos() * az.sin()];
        let c = [target[0] + self.distance_m * d[0], target[1] + self.distance_m * d[1], target[2] + self.distance_m * d[2]];
        let f = [-d[0], -d[1], -d[2]];
        // right = f x up
        let mut r = [-f[2], 0.0, f[0]];
        let rn = (r[0] * r[0] + r[2] * r[2]).sqrt();
        if rn < 1e-9 {
            r = [az.sin(), 0.0, -az.cos()];
        } else {
            r = [r[0] / rn, 0.0, r[2] / rn];
        }
        let u = cross(r, f);
        pts.iter()
            .map(|p| {
                let q = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                let (x, y, z) = (dot(q, r), dot(q, u), dot(q, f));
                match self.projection {
                    Projection::Orthographic => Some([x, -y]),
                    Projection::Perspective if z > 0.05 => {
                        Some([self.distance_m * x / z, -self.distance_m * y / z])
                    }
                    Projection::Perspective => None,
                }
            })
            .collect()
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

type Mat = [[f64; 3]; 3];

fn quat(q: &[f64], what: &str) -> Msg<Mat> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !(n > 1e-9 && n.is_finite()) {
        return Err(format!("{what}: degenerate quaternion"));
    }
    let (w, x, y, z) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    Ok([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ])
}

fn rot_z(a: f64) -> Mat {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

fn mul(a: &Mat, b: &Mat) -> Mat {
    let mut o = [[0.0; 3]; 3];
    for (i, row) in o.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    o
}

fn apply(a: &Mat, v: [f64; 3]) -> [f64; 3] {
    [dot(a[0], v), dot(a[1], v), dot(a[2], v)]
}

fn offset(name: &str) -> [f64; 3] {
    let o = URDF_OFFSETS.iter().find(|e| e.0 == name).map(|e| e.2).unwrap_or([0.0; 3]);
    [o[0] * URDF_SCALE, o[1] * URDF_SCALE, o[2] * URDF_SCALE]
}

fn child(p: [f64; 3], r: &Mat, off: [f64; 3]) -> [f64; 3] {
    let d = apply(r, off);
    [p[0] + d[0], p[1] + d[1], p[2] + d[2]]
}

/// Forward kinematics of one motion frame (44 numbers, `dt` first) to the 16 joint positions in
/// [`Layout::DeepMimic16`] order (metres, y up).
pub fn forward_kinematics(frame: &[f64]) -> std::result::Result<[[f64; 3]; 16], String> {
    if frame.len() != MOTION_FRAME_LEN {
        return Err(format!("{} numbers per frame, expected {MOTION_FRAME_LEN}", frame.len()));
    }
    if let Some(i) = frame.iter().position(|v| !v.is_finite()) {
        return Err(format!("non-finite value at position {i}"));
    }
    let root = [frame[1], frame[2], frame[3]];
    let r_root = quat(&frame[4..8], "root rotation")?;
    let chest = child(root, &r_root, offset("chest"));
    let r_chest = mul(&r_root, &quat(&frame[8..12], "chest rotation")?);
    let neck = child(chest, &r_chest, offset("neck"));
    let r_neck = mul(&r_chest, &quat(&frame[12..16], "neck rotation")?);
    let head = child(neck, &r_neck, HEAD_OFFSET.map(|v| v * URDF_SCALE));
    let mut out = [[0.0; 3]; 16];
    out[0] = root;
    out[1] = chest;
    out[2] = neck;
    out[3] = head;
    for (side, base, first) in [("right", 16usize, 4usize), ("left", 30, 10)] {
        let hip = child(root, &r_root, offset(&format!("{side}_hip")));
        let r_hip = mul(&r_root, &quat(&frame[base..base + 4], &format!("{side} hip rotation"))?);
        let knee = child(hip, &r_hip, offset(&format!("{side}_knee")));
        let r_knee = mul(&r_hip, &rot_z(frame[base + 4]));
        let ankle = child(knee, &r_knee, offset(&format!("{side}_ankle")));
        // base+5..base+9: ankle rotation (no joint below it in the 16-point skeleton), checked anyway.
        quat(&frame[base + 5..base + 9], &format!("{side} ankle rotation"))?;
        let shoulder = child(chest, &r_chest, offset(&format!("{side}_shoulder")));
        let r_sh = mul(&r_chest, &quat(&frame[base + 9..base + 13], &format!("{side} shoulder rotation"))?);
        let elbow = child(shoulder, &r_sh, offset(&format!("{side}_elbow")));
        let r_el = mul(&r_sh, &rot_z(frame[base + 13]));
        let wrist = child(elbow, &r_el, offset(&format!("{side}_wrist")));
        out[first..first + 6].copy_from_slice(&[hip, knee, ankle, shoulder, elbow, wrist]);
    }
    Ok(out)
}

/// A 3D DeepMimic clip: 16 joints per frame (metres, y up).
#[derive(Clone, Debug, PartialEq)]
pub struct Motion3d {
    pub name: String,
    pub positions: Vec<[[f64; 3]; 16]>,
    pub fps: Option<f64>,
    /// Whether the clip loops (`"Loop": "wrap"`), where known.
    pub looped: Option<bool>,
}

/// Whether a parsed JSON document is a DeepMimic motion clip.
pub(crate) fn looks_like_motion(v: &Value) -> bool {
    v.get("Frames").is_some_and(Value::is_array)
}

/// Whether a parsed JSON document is a DeepMimic joints3d file.
pub(crate) fn looks_like_joints3d(v: &Value) -> bool {
    v.get("positions").is_some_and(Value::is_array) && v.get("frames").is_none()
}

fn clip_name(path: &Path) -> String {
    let s = util::stem(path);
    s.strip_suffix("_joints3d").map(String::from).unwrap_or(s)
}

/// Reads a raw DeepMimic motion clip and runs forward kinematics.
pub fn read_deepmimic_motion_3d(path: &Path) -> Result<Motion3d> {
    let v = util::read_json(path)?;
    motion_from_value(&v, path)
}

pub(crate) fn motion_from_value(v: &Value, path: &Path) -> Result<Motion3d> {
    let err = |m: String| Error::new(path, m);
    let frames = util::arr(util::field(v, "Frames", "document").map_err(err)?, "Frames").map_err(err)?;
    if frames.is_empty() {
        return Err(err("empty sequence: \"Frames\" is empty".into()));
    }
    let mut positions = Vec::with_capacity(frames.len());
    let mut dts = Vec::new();
    for (t, f) in frames.iter().enumerate() {
        let what = format!("Frames[{t}]");
        let vals = util::numbers(f, &what).map_err(err)?;
        let p = forward_kinematics(&vals).map_err(|m| err(format!("{what}: {m}")))?;
        if vals[0] > 0.0 {
            dts.push(vals[0]);
        }
        positions.push(p);
    }
    dts.sort_by(f64::total_cmp);
    let fps = dts.get(dts.len() / 2).map(|dt| util::snap_fps(1.0 / dt));
    let looped = v.get("Loop").and_then(Value::as_str).map(|s| s == "wrap");
    Ok(Motion3d { name: clip_name(path), positions, fps, looped })
}

/// Reads a DeepMimic `*_joints3d.json` file (3D joints per frame).
pub fn read_deepmimic_joints3d_3d(path: &Path) -> Result<Motion3d> {
    let v = util::read_json(path)?;
    joints3d_from_value(&v, path)
}

pub(crate) fn joints3d_from_value(v: &Value, path: &Path) -> Result<Motion3d> {
    let err = |m: String| Error::new(path, m);
    if let Some(j) = v.get("joints") {
        let names = util::arr(j, "joints").map_err(err)?;
        let names: Vec<&str> = names.iter().map(|n| n.as_str().unwrap_or("?")).collect();
        if names != Layout::DeepMimic16.joint_names() {
            return Err(err(format!("\"joints\" lists {} names that are not the DeepMimic-16 joints in order", names.len())));
        }
    }
    let frames = util::arr(util::field(v, "positions", "document").map_err(err)?, "positions").map_err(err)?;
    if frames.is_empty() {
        return Err(err("empty sequence: \"positions\" is empty".into()));
    }
    let mut positions = Vec::with_capacity(frames.len());
    for (t, f) in frames.iter().enumerate() {
        let what = format!("positions[{t}]");
        let pts = util::arr(f, &what).map_err(err)?;
        if pts.len() != 16 {
            return Err(err(format!("{what}: {} joints, expected 16", pts.len())));
        }
        let mut p = [[0.0; 3]; 16];
        for (k, q) in pts.iter().enumerate() {
            let n = util::numbers(q, &format!("{what}[{k}]")).map_err(err)?;
            if n.len() != 3 {
                return Err(err(format!("{what}[{k}]: expected [x, y, z], found {} numbers", n.len())));
            }
            p[k] = [n[0], n[1], n[2]];
        }
        positions.push(p);
    }
    let fps = match v.get("t") {
        Some(t) => {
            let t = util::numbers(t, "t").map_err(err)?;
            if t.len() != positions.len() {
                return Err(err(format!("{} time stamps for {} frames", t.len(), positions.len())));
            }
            let pairs: Vec<(f64, f64)> = t.iter().enumerate().map(|(i, &s)| (i as f64, s)).collect();
            util::fps_from_times(&pairs)
        }
        None => None,
    };
    let looped = v.get("loop").and_then(Value::as_str).map(|s| s == "wrap");
    Ok(Motion3d { name: clip_name(path), positions, fps, looped })
}

/// Projects a 3D clip to a 2D [`Layout::DeepMimic16`] sequence. The camera targets the mean root position.
pub fn project(m: &Motion3d, camera: &Camera) -> std::result::Result<Sequence, String> {
    camera.validate()?;
    if m.positions.is_empty() {
        return Err("empty sequence (no frames)".into());
    }
    let n = m.positions.len() as f64;
    let mut target = [0.0; 3];
    for p in &m.positions {
        for k in 0..3 {
            target[k] += p[0][k] / n;
        }
    }
    let mut xy = Vec::with_capacity(m.positions.len() * 16);
    let mut conf = Vec::with_capacity(m.positions.len() * 16);
    for p in &m.positions {
        for q in camera.project_points(target, p) {
            match q {
                Some(q) if q[0].is_finite() && q[1].is_finite() => {
                    xy.push(q);
                    conf.push(1.0);
                }
                _ => {
                    xy.push([f64::NAN; 2]);
                    conf.push(0.0);
                }
            }
        }
    }
    let seq = Sequence::new(Layout::DeepMimic16, xy, conf, CoordSpace::World).map_err(|e| e.to_string())?;
    Ok(seq.with_fps(m.fps))
}

/// Whether a file name is a DeepMimic clip (`*.txt` motion or `*_joints3d.json`).
pub(crate) fn is_clip_file(p: &Path) -> bool {
    let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
    n.ends_with("_joints3d.json") || (n.starts_with("humanoid3d_") && n.ends_with(".txt"))
}

/// Reads one DeepMimic clip (motion `.txt` or `_joints3d.json`) and projects it.
pub fn read_deepmimic(path: &Path, camera: &Camera) -> Result<Sequence> {
    let v = util::read_json(path)?;
    from_value(&v, path, camera)
}

pub(crate) fn from_value(v: &Value, path: &Path, camera: &Camera) -> Result<Sequence> {
    let m = if looks_like_motion(v) {
        motion_from_value(v, path)?
    } else if v.get("positions").is_some() {
        joints3d_from_value(v, path)?
    } else {
        return Err(Error::new(path, "neither a DeepMimic motion (\"Frames\") nor a joints3d file (\"positions\")"));
    };
    let mut seq = project(&m, camera).map_err(|e| Error::new(path, e))?;
    seq.source = util::source_meta(path, "deepmimic", 0);
    seq.source.name = m.name;
    Ok(seq)
}

/// The DeepMimic clips of a folder, sorted. A folder holding both a clip's motion and its joints3d
/// file yields the motion only.
pub(crate) fn clip_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.is_file() && is_clip_file(p)).collect())
        .unwrap_or_default();
    files.sort();
    let motions: Vec<String> =
        files.iter().filter(|p| p.extension().is_some_and(|e| e == "txt")).map(|p| clip_name(p)).collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "txt") || !motions.contains(&clip_name(p)));
    files
}

/// Reads every DeepMimic clip of a folder (`motions/` or `joints3d/`) as an unlabelled dataset.
pub fn read_deepmimic_dir(dir: &Path, camera: &Camera) -> Result<Dataset> {
    let files = clip_files(dir);
    if files.is_empty() {
        return Err(Error::new(dir, "directory holds no DeepMimic clips (humanoid3d_*.txt or *_joints3d.json)"));
    }
    Ok(Dataset { items: util::read_clips(&files, |f| read_deepmimic(f, camera))? })
}
