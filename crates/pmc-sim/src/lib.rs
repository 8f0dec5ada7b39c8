//! A deterministic motion simulator for tests and demos.
//!
//! A parametric skeleton (randomised proportions) performs exercises; every repetition is a smooth
//! periodic trajectory of segment angles, turned into the 33 BlazePose landmarks by forward
//! kinematics of the body (face points around the head, hand points at the wrists, heels and toes)
//! and an orthographic camera (front, angled or side view). Tempo, amplitude, camera scale and
//! offset, keypoint noise, dropped detections (whole frames and single joints, NaN with confidence 0)
//! and idle filler between blocks are randomised. The labels are exact: every repetition's frame span
//! `[start, end)` and exercise.
//!
//! ```
//! use pmc_sim::{simulate_sequence, SimConfig};
//! use rand_chacha::ChaCha8Rng;
//! use rand::SeedableRng;
//! let cfg = SimConfig::default();
//! let program = vec![("squat".to_string(), 3), ("jump_jack".to_string(), 2)];
//! let (seq, labels) = simulate_sequence(&program, &cfg, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
//! assert_eq!(labels.transcript, "squat x3, jump_jack x2");
//! assert_eq!(labels.cycles.len(), 5);
//! assert_eq!(seq.num_joints(), 33);
//! ```
//!
//! Determinism: the output depends only on the configuration and the seed (ChaCha8), bit for bit.
//! Architecture invariant: depends on `pmc-motion` only; does no I/O and never prints.

pub mod body;
pub mod exercise;

pub use body::{Body, Pose};
pub use exercise::{Exercise, RepParams};

use body::{forward_kinematics, unit_or, V3};
use pmc_motion::{CoordSpace, Dataset, Item, Labels, Layout, Sequence, SourceMeta};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Errors of the simulator: invalid configuration or program.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SimError {
    #[error("invalid simulator configuration: {0}")]
    Config(String),
    #[error("invalid program: {0}")]
    Program(String),
    #[error("{0}")]
    Motion(#[from] pmc_motion::MotionError),
}

/// Simulator settings. Every range is `[min, max]`; [`SimConfig::validate`] checks them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Frames per second (1-240).
    pub fps: f64,
    /// Image size in pixels [width, height].
    pub image_size: [u32; 2],
    /// Duration of one repetition in seconds (0.3-10); each block draws its tempo from this range.
    pub rep_seconds: [f64; 2],
    /// Relative variation of each repetition's duration around its block's tempo (0-0.5).
    pub tempo_jitter: f64,
    /// Range of motion (1 = nominal, 0.3-1.5); each block draws its amplitude from this range.
    pub amplitude: [f64; 2],
    /// Relative variation of each repetition's amplitude around its block's (0-0.5).
    pub amplitude_jitter: f64,
    /// Relative variation of each body segment's length (0-0.3).
    pub proportion_jitter: f64,
    /// Body height as a fraction of the image height (camera scale, 0.05-1.5).
    pub body_height: [f64; 2],
    /// Largest camera offset of the body centre, as a fraction of the image size (0-0.5).
    pub camera_offset: f64,
    /// Jitter of the camera yaw around the exercise's usual view, degrees (0-45).
    pub view_jitter_deg: f64,
    /// Keypoint noise: standard deviation as a fraction of the body height (0-0.05).
    pub noise: [f64; 2],
    /// Probability that a run of dropped frames (no detection) starts at a frame (0-0.5).
    pub drop_frame_prob: f64,
    /// Length of a run of dropped frames, in frames (>= 1).
    pub drop_run: [usize; 2],
    /// Probability that a single joint of a detected frame is dropped (0-0.5).
    pub drop_joint_prob: f64,
    /// Duration of idle filler (standing or resting with small sway) before, between and after
    /// blocks, seconds (0-30). Between blocks of different postures at least 0.6 s is used.
    pub idle_seconds: [f64; 2],
    /// Exercises [`simulate_dataset`] draws from (names; empty = all).
    pub exercises: Vec<String>,
    /// Repetitions per block in [`simulate_dataset`] (1-100).
    pub reps: [usize; 2],
    /// Fraction of multi-block sequences in [`simulate_dataset`] (0-1).
    pub multi_fraction: f64,
    /// Blocks per multi-block sequence (2-10).
    pub blocks: [usize; 2],
}

impl Default for SimConfig {
    fn default() -> SimConfig {
        SimConfig {
            fps: 30.0,
            image_size: [1280, 720],
            rep_seconds: [0.8, 3.0],
            tempo_jitter: 0.1,
            amplitude: [0.85, 1.1],
            amplitude_jitter: 0.06,
            proportion_jitter: 0.06,
            body_height: [0.45, 0.75],
            camera_offset: 0.1,
            view_jitter_deg: 12.0,
            noise: [0.0, 0.005],
            drop_frame_prob: 0.01,
            drop_run: [1, 4],
            drop_joint_prob: 0.005,
            idle_seconds: [0.5, 2.0],
            exercises: Vec::new(),
            reps: [3, 10],
            multi_fraction: 0.5,
            blocks: [2, 3],
        }
    }
}

fn check_range(name: &str, r: [f64; 2], lo: f64, hi: f64) -> Result<(), SimError> {
    if !(r[0].is_finite() && r[1].is_finite()) || r[0] > r[1] || r[0] < lo || r[1] > hi {
        return Err(SimError::Config(format!(
            "{name} must be a range [min, max] with {lo} <= min <= max <= {hi}, got [{}, {}]",
            r[0], r[1]
        )));
    }
    Ok(())
}

fn check_value(name: &str, v: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    if !v.is_finite() || v < lo || v > hi {
        return Err(SimError::Config(format!("{name} must be in [{lo}, {hi}], got {v}")));
    }
    Ok(())
}

impl SimConfig {
    /// Checks every field's range; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_value("fps", self.fps, 1.0, 240.0)?;
        if self.image_size[0] < 16 || self.image_size[1] < 16 || self.image_size[0] > 16384 || self.image_size[1] > 16384 {
            return Err(SimError::Config(format!(
                "image_size must be between 16 and 16384 pixels per side, got {:?}",
                self.image_size
            )));
        }
        check_range("rep_seconds", self.rep_seconds, 0.3, 10.0)?;
        if self.rep_seconds[0] * self.fps < 4.0 {
            return Err(SimError::Config(format!(
                "rep_seconds min {} s at {} fps gives fewer than 4 frames per repetition",
                self.rep_seconds[0], self.fps
            )));
        }
        check_value("tempo_jitter", self.tempo_jitter, 0.0, 0.5)?;
        check_range("amplitude", self.amplitude, 0.3, 1.5)?;
        check_value("amplitude_jitter", self.amplitude_jitter, 0.0, 0.5)?;
        check_value("proportion_jitter", self.proportion_jitter, 0.0, 0.3)?;
        check_range("body_height", self.body_height, 0.05, 1.5)?;
        check_value("camera_offset", self.camera_offset, 0.0, 0.5)?;
        check_value("view_jitter_deg", self.view_jitter_deg, 0.0, 45.0)?;
        check_range("noise", self.noise, 0.0, 0.05)?;
        check_value("drop_frame_prob", self.drop_frame_prob, 0.0, 0.5)?;
        if self.drop_run[0] < 1 || self.drop_run[0] > self.drop_run[1] || self.drop_run[1] > 10_000 {
            return Err(SimError::Config(format!(
                "drop_run must be a range [min, max] with 1 <= min <= max <= 10000, got {:?}",
                self.drop_run
            )));
        }
        check_value("drop_joint_prob", self.drop_joint_prob, 0.0, 0.5)?;
        check_range("idle_seconds", self.idle_seconds, 0.0, 30.0)?;
        for e in &self.exercises {
            if Exercise::from_name(e).is_none() {
                return Err(SimError::Config(format!(
                    "unknown exercise '{e}' (known: {})",
                    Exercise::names().join(", ")
                )));
            }
        }
        if self.reps[0] < 1 || self.reps[0] > self.reps[1] || self.reps[1] > 100 {
            return Err(SimError::Config(format!(
                "reps must be a range [min, max] with 1 <= min <= max <= 100, got {:?}",
                self.reps
            )));
        }
        check_value("multi_fraction", self.multi_fraction, 0.0, 1.0)?;
        if self.blocks[0] < 2 || self.blocks[0] > self.blocks[1] || self.blocks[1] > 10 {
            return Err(SimError::Config(format!(
                "blocks must be a range [min, max] with 2 <= min <= max <= 10, got {:?}",
                self.blocks
            )));
        }
        Ok(())
    }

    /// The exercise pool of [`simulate_dataset`].
    pub fn exercise_pool(&self) -> Result<Vec<Exercise>, SimError> {
        if self.exercises.is_empty() {
            return Ok(Exercise::ALL.to_vec());
        }
        let mut v = Vec::new();
        for e in &self.exercises {
            let x = Exercise::from_name(e)
                .ok_or_else(|| SimError::Config(format!("unknown exercise '{e}' (known: {})", Exercise::names().join(", "))))?;
            if !v.contains(&x) {
                v.push(x);
            }
        }
        Ok(v)
    }
}

/// Parses a program such as `squat x4, jump_jack x6` (also `squat 4`, `squat*4`; `,` or `;`
/// between blocks). Exercise names are checked and normalised.
pub fn parse_program(text: &str) -> Result<Vec<(String, usize)>, SimError> {
    let mut out = Vec::new();
    for part in text.split([',', ';']) {
        let part = part.trim();
        if part.is_empty() {
            continue;
        }
        let (name, count) = match part.rsplit_once(|c: char| c.is_whitespace() || c == '*') {
            Some((n, c)) => (n.trim(), c.trim()),
            None => (part, "1"),
        };
        let (name, count) = if count.is_empty() { (part, "1") } else { (name, count) };
        let count_s = count.trim_start_matches(['x', 'X', '*']);
        let n: usize = count_s
            .parse()
            .map_err(|_| SimError::Program(format!("'{part}': expected `exercise xN`, e.g. `squat x4`")))?;
        let ex = Exercise::from_name(name.trim_end_matches(['*', ' '])).ok_or_else(|| {
            SimError::Program(format!("unknown exercise '{name}' (known: {})", Exercise::names().join(", ")))
        })?;
        out.push((ex.name().to_string(), n));
    }
    if out.is_empty() {
        return Err(SimError::Program(format!("'{text}' has no blocks; write e.g. `squat x4, jump_jack x6`")));
    }
    Ok(out)
}

/// A block's fixed settings.
#[derive(Clone, Debug)]
struct BlockCtx {
    ex: Exercise,
    yaw: f64,
    center: f64,
    lead: usize,
}

enum Span {
    Idle { from: Option<usize>, to: Option<usize>, n: usize },
    Rep { block: usize, n: usize, params: RepParams },
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

fn project_x(p: V3, yaw: f64) -> f64 {
    p[0] * yaw.cos() + p[2] * yaw.sin()
}

/// Simulates one sequence performing `program` (blocks of `(exercise, repetitions)`), with idle
/// filler before, between and after blocks. Returns the sequence (BlazePose-33, pixels, y down,
/// fps set) and its exact labels.
pub fn simulate_sequence(
    program: &[(String, usize)],
    cfg: &SimConfig,
    rng: &mut ChaCha8Rng,
) -> Result<(Sequence, Labels), SimError> {
    cfg.validate()?;
    if program.is_empty() {
        return Err(SimError::Program("empty program (no blocks)".into()));
    }
    let mut exs = Vec::with_capacity(program.len());
    for (name, n) in program {
        let ex = Exercise::from_name(name).ok_or_else(|| {
            SimError::Program(format!("unknown exercise '{name}' (known: {})", Exercise::names().join(", ")))
        })?;
        if *n == 0 || *n > 10_000 {
            return Err(SimError::Program(format!("'{name} x{n}': repetitions must be 1-10000")));
        }
        exs.push((ex, *n));
    }
    let fps = cfg.fps;
    let body = Body::random(rng, cfg.proportion_jitter);
    // Camera.
    let [w, h] = cfg.image_size.map(|v| v as f64);
    let scale = rng.random_range(cfg.body_height[0]..=cfg.body_height[1]) * h;
    let cx = w / 2.0 + rng.random_range(-1.0..=1.0) * cfg.camera_offset * w;
    let floor = h / 2.0 + scale / 2.0 + rng.random_range(-1.0..=1.0) * cfg.camera_offset * h;
    let noise_px = rng.random_range(cfg.noise[0]..=cfg.noise[1]) * scale;
    let sway_f: [f64; 3] = [rng.random_range(0.15..0.4), rng.random_range(0.2..0.5), rng.random_range(0.3..0.7)];
    let sway_ph: [f64; 3] = [rng.random_range(0.0..2.0 * PI), rng.random_range(0.0..2.0 * PI), rng.random_range(0.0..2.0 * PI)];
    // Blocks and the timeline.
    let mut blocks = Vec::new();
    let mut tempos = Vec::new();
    let mut amps = Vec::new();
    for &(ex, _) in &exs {
        let views = ex.views();
        let base = views[rng.random_range(0..views.len())];
        let yaw = base + rng.random_range(-1.0..=1.0) * cfg.view_jitter_deg.to_radians();
        let lead = rng.random_range(0..2usize);
        let rest = ex.pose(&body, 0.0, &RepParams { amp: 1.0, index: 0, lead });
        let pts = forward_kinematics(&body, &rest);
        let (lo, hi) = pts.iter().map(|p| project_x(*p, yaw)).fold((f64::MAX, f64::MIN), |(l, h), x| (l.min(x), h.max(x)));
        blocks.push(BlockCtx { ex, yaw, center: -(lo + hi) / 2.0, lead });
        tempos.push(rng.random_range(cfg.rep_seconds[0]..=cfg.rep_seconds[1]));
        amps.push(rng.random_range(cfg.amplitude[0]..=cfg.amplitude[1]));
    }
    let idle_frames = |rng: &mut ChaCha8Rng, min_s: f64| -> usize {
        let s = rng.random_range(cfg.idle_seconds[0]..=cfg.idle_seconds[1]).max(min_s);
        (s * fps).round() as usize
    };
    let mut spans = Vec::new();
    let n0 = idle_frames(rng, 0.0);
    spans.push(Span::Idle { from: None, to: Some(0), n: n0 });
    for (b, &(_, reps)) in exs.iter().enumerate() {
        if b > 0 {
            let (pa, pb) = (&blocks[b - 1], &blocks[b]);
            let same = pa.ex.views() == pb.ex.views() && posture(pa.ex) == posture(pb.ex) && (pa.yaw - pb.yaw).abs() < 0.2;
            let n = idle_frames(rng, if same { 0.0 } else { 0.6 + 0.3 * (pa.yaw - pb.yaw).abs() });
            spans.push(Span::Idle { from: Some(b - 1), to: Some(b), n });
        }
        for i in 0..reps {
            let dur = tempos[b] * (1.0 + rng.random_range(-1.0..=1.0) * cfg.tempo_jitter);
            let dur = dur.clamp(cfg.rep_seconds[0], cfg.rep_seconds[1]);
            let n = ((dur * fps).round() as usize).max(4);
            let amp = amps[b] * (1.0 + rng.random_range(-1.0..=1.0) * cfg.amplitude_jitter);
            spans.push(Span::Rep { block: b, n, params: RepParams { amp, index: i, lead: blocks[b].lead } });
        }
    }
    let nl = idle_frames(rng, 0.0);
    spans.push(Span::Idle { from: Some(exs.len() - 1), to: None, n: nl });
    // Frames.
    let total: usize = spans.iter().map(|s| match s { Span::Idle { n, .. } | Span::Rep { n, .. } => *n }).sum();
    let mut xy: Vec<[f64; 2]> = Vec::with_capacity(total * 33);
    let mut cycles = Vec::new();
    let mut cycle_types = Vec::new();
    let mut t = 0usize;
    let to_px = |pts: &[V3; 33], yaw: f64, center: f64, out: &mut Vec<[f64; 2]>| {
        for p in pts {
            out.push([cx + scale * (project_x(*p, yaw) + center), floor - scale * p[1]]);
        }
    };
    let rest_with_sway = |b: &BlockCtx, time: f64, env: f64| -> [V3; 33] {
        let mut p = b.ex.pose(&body, 0.0, &RepParams { amp: 1.0, index: 0, lead: b.lead });
        let s = |k: usize| (2.0 * PI * sway_f[k] * time + sway_ph[k]).sin() * env;
        p.shift[0] += 0.008 * s(0);
        p.twist += 3f64.to_radians() * s(1);
        p.head = unit_or([p.head[0] + 0.05 * s(2), p.head[1], p.head[2]], p.head);
        forward_kinematics(&body, &p)
    };
    for span in &spans {
        match span {
            Span::Rep { block, n, params } => {
                let b = &blocks[*block];
                for k in 0..*n {
                    let u = k as f64 / *n as f64;
                    let pts = forward_kinematics(&body, &b.ex.pose(&body, u, params));
                    to_px(&pts, b.yaw, b.center, &mut xy);
                }
                cycles.push((t, t + n));
                cycle_types.push(b.ex.name().to_string());
                t += n;
            }
            Span::Idle { from, to, n } => {
                for k in 0..*n {
                    let v = (k as f64 + 0.5) / *n as f64;
                    let env = (PI * v).sin().powi(2);
                    let time = (t + k) as f64 / fps;
                    let (a, b) = match (from, to) {
                        (Some(a), Some(b)) => (&blocks[*a], &blocks[*b]),
                        (Some(a), None) => (&blocks[*a], &blocks[*a]),
                        (None, Some(b)) => (&blocks[*b], &blocks[*b]),
                        (None, None) => unreachable!("idle spans always border a block"),
                    };
                    let pa = rest_with_sway(a, time, env);
                    if std::ptr::eq(a, b) {
                        to_px(&pa, a.yaw, a.center, &mut xy);
                    } else {
                        let pb = rest_with_sway(b, time, env);
                        let wgt = smoothstep((v - 0.15) / 0.7);
                        let mut pts = [[0.0; 3]; 33];
                        for j in 0..33 {
                            pts[j] = body::lerp3(pa[j], pb[j], wgt);
                        }
                        let yaw = a.yaw + wgt * (b.yaw - a.yaw);
                        let center = a.center + wgt * (b.center - a.center);
                        to_px(&pts, yaw, center, &mut xy);
                    }
                }
                t += n;
            }
        }
    }
    // Noise and dropped detections.
    let normal = Normal::new(0.0, noise_px.max(0.0)).map_err(|e| SimError::Config(format!("noise: {e}")))?;
    let mut conf = Vec::with_capacity(xy.len());
    let mut run_left = 0usize;
    for f in 0..total {
        let drop_frame = if run_left > 0 {
            run_left -= 1;
            true
        } else if cfg.drop_frame_prob > 0.0 && rng.random_bool(cfg.drop_frame_prob) {
            run_left = rng.random_range(cfg.drop_run[0]..=cfg.drop_run[1]) - 1;
            true
        } else {
            false
        };
        for j in 0..33 {
            let p = &mut xy[f * 33 + j];
            let drop = drop_frame || (cfg.drop_joint_prob > 0.0 && rng.random_bool(cfg.drop_joint_prob));
            if drop {
                *p = [f64::NAN, f64::NAN];
                conf.push(0.0f32);
            } else {
                if noise_px > 0.0 {
                    p[0] += normal.sample(rng);
                    p[1] += normal.sample(rng);
                }
                conf.push(1.0 - 0.25 * rng.random::<f32>());
            }
        }
    }
    let name = String::new();
    let seq = Sequence::new(Layout::BlazePose33, xy, conf, CoordSpace::Pixels)?
        .with_fps(Some(fps))
        .with_source(SourceMeta {
            name,
            path: None,
            format: "sim".into(),
            image_size: Some(cfg.image_size),
            first_frame: 0,
        });
    let blocks_rl: Vec<(String, usize)> = exs.iter().map(|(e, n)| (e.name().to_string(), *n)).collect();
    let mut merged: Vec<(String, usize)> = Vec::new();
    for (e, n) in blocks_rl {
        match merged.last_mut() {
            Some((m, k)) if *m == e => *k += n,
            _ => merged.push((e, n)),
        }
    }
    let exercise = if merged.len() == 1 { merged[0].0.clone() } else { "mixed".to_string() };
    let labels = Labels {
        exercise,
        count: cycles.len(),
        cycles,
        cycle_types,
        transcript: Labels::transcript_of(&merged),
    };
    Ok((seq, labels))
}

/// Standing, plank, hanging or lying: blocks of different postures get a longer transition.
fn posture(e: Exercise) -> u8 {
    match e {
        Exercise::PushUp => 1,
        Exercise::PullUp => 2,
        Exercise::Situp | Exercise::BenchPressing => 3,
        _ => 0,
    }
}

/// Draws the program of one dataset sequence.
fn draw_program(cfg: &SimConfig, pool: &[Exercise], rng: &mut ChaCha8Rng) -> Vec<(String, usize)> {
    let multi = pool.len() >= 2 && rng.random_bool(cfg.multi_fraction);
    let nb = if multi { rng.random_range(cfg.blocks[0]..=cfg.blocks[1]) } else { 1 };
    let mut out: Vec<(String, usize)> = Vec::new();
    let mut used: Vec<Exercise> = Vec::new();
    for _ in 0..nb {
        // Prefer exercises not used yet; never repeat the previous block's.
        let fresh: Vec<Exercise> = pool.iter().copied().filter(|e| !used.contains(e)).collect();
        let cands: Vec<Exercise> = if fresh.is_empty() {
            pool.iter().copied().filter(|e| Some(e) != used.last()).collect()
        } else {
            fresh
        };
        let ex = cands[rng.random_range(0..cands.len())];
        used.push(ex);
        out.push((ex.name().to_string(), rng.random_range(cfg.reps[0]..=cfg.reps[1])));
    }
    out
}

/// Simulates `n` labelled sequences named `sim_0000`, `sim_0001`, ...: a `multi_fraction` share of
/// multi-block sequences (distinct consecutive exercises), the rest single-exercise.
pub fn simulate_dataset(n: usize, cfg: &SimConfig, seed: u64) -> Result<Dataset, SimError> {
    simulate_dataset_with_progress(n, cfg, seed, &mut |_| {})
}

/// [`simulate_dataset`], calling `progress(k)` after the k-th sequence (1-based) is made.
pub fn simulate_dataset_with_progress(n: usize, cfg: &SimConfig, seed: u64, progress: &mut dyn FnMut(usize)) -> Result<Dataset, SimError> {
    cfg.validate()?;
    if n == 0 {
        return Err(SimError::Config("number of sequences must be at least 1".into()));
    }
    let pool = cfg.exercise_pool()?;
    let mut master = ChaCha8Rng::seed_from_u64(seed);
    let mut items = Vec::with_capacity(n);
    for k in 0..n {
        let mut rng = ChaCha8Rng::seed_from_u64(master.random::<u64>());
        let program = draw_program(cfg, &pool, &mut rng);
        let (mut seq, labels) = simulate_sequence(&program, cfg, &mut rng)?;
        seq.source.name = format!("sim_{k:04}");
        items.push(Item { sequence: seq, labels: Some(labels) });
        progress(k + 1);
    }
    Ok(Dataset { items })
}

/// Prepares a simulated (pixel) dataset for the RepCount layout: single dropped joints inside
/// detected frames are filled by interpolation in time (the layout can only mark whole frames as
/// undetected, and MediaPipe never drops single landmarks), whole dropped frames stay missing, and
/// every frame is min-max normalised on its own to [0, 1] as RepCount was upstream.
pub fn repcount_ready(ds: &Dataset) -> Result<Dataset, SimError> {
    let mut items = Vec::with_capacity(ds.items.len());
    for item in &ds.items {
        let s = &item.sequence;
        if s.is_empty() {
            return Err(SimError::Motion(pmc_motion::MotionError::Empty));
        }
        let filled = pmc_motion::interpolate_missing(s)?;
        let j = s.num_joints();
        let mut xy = Vec::with_capacity(s.positions().len());
        let mut conf = Vec::with_capacity(s.positions().len());
        for t in 0..s.num_frames() {
            let det = s.frame_detected(t);
            for jj in 0..j {
                if det {
                    xy.push(filled.get(t, jj));
                    conf.push(if s.is_missing(t, jj) { 0.0 } else { s.frame_conf(t)[jj] });
                } else {
                    xy.push([f64::NAN, f64::NAN]);
                    conf.push(0.0);
                }
            }
        }
        let seq = Sequence::new(s.layout(), xy, conf, s.space)?.with_fps(s.fps).with_source(s.source.clone());
        items.push(Item { sequence: pmc_motion::preprocess::per_frame_normalise(&seq), labels: item.labels.clone() });
    }
    Ok(Dataset { items })
}

#[cfg(test)]
mod tests;
