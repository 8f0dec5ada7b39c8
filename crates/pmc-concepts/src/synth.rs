//! Synthesis from programs: repetitions sampled primitive by primitive from the concept models and
//! chained without jumps.
//!
//! Each sampled primitive is relative to its start point, so it starts where the previous one ended
//! (C0). A repetition is then closed onto a target end pose (the concept's start pose, or the start
//! of the real motion that follows when editing) by an offset that grows linearly in time over the
//! repetition (exact on Bezier control points), so chains of any length do not drift. Between poses
//! further apart than `blend_threshold` (a change of concept, a deleted block) a blend primitive
//! eases from one to the other (smoothstep, long enough that no joint moves more than
//! `max_step / 2` per frame). Durations are sampled too; `timing` imposes per-repetition lengths.

use crate::library::{ConceptLibrary, ConceptModel};
use crate::program::Program;
use crate::{dist, Error, Result};
use pmc_motion::{Layout, Sequence};
use pmc_primitives::{ConcreteProgram, CubicBezier, Primitive};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Options of [`synthesize`].
#[derive(Clone, Debug, PartialEq)]
pub struct SynthOptions {
    /// Scale of the variances: samples are N(mu, cov_f * sigma^2).
    pub cov_f: f64,
    pub seed: u64,
    /// Output frame rate; library durations are rescaled from the library's fps.
    pub fps: f64,
    /// Frames of each repetition in order (cycled when shorter than the program); `None`: sampled.
    pub timing: Option<Vec<usize>>,
    /// Poses further apart than this (max over joints, canonical units) get a blend primitive.
    pub blend_threshold: f64,
    /// Largest joint step per frame a sampled or blend primitive may have (durations are stretched
    /// to respect it).
    pub max_step: f64,
    /// Frames the first pose is held before the first repetition and the last pose after the last
    /// one (real recordings start and end at rest; 0 = none).
    pub hold: usize,
    /// Where a block of sampled repetitions starts and what each repetition closes onto.
    pub start: StartPose,
}

/// The start pose of a block of sampled repetitions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StartPose {
    /// `Real` for a concept that stores real start poses, `Gaussian` for one that does not (the
    /// bundled library stores none: they would be frames of its training data). The default
    /// ([`DEFAULT_START`]).
    #[default]
    Auto,
    /// Drawn from the concept's start-pose Gaussian N(mu, cov_f sigma^2), a fresh draw for each
    /// repetition's end: near the mean body at small cov_f.
    Gaussian,
    /// One of the learnt occurrences' own start poses, drawn uniformly per block (a real body and
    /// camera view); every repetition of the block closes back onto it. cov_f still scales the
    /// movement. An error for a concept that stores none.
    Real,
}

impl StartPose {
    /// What this is for concept `c`: `Auto` resolved, the others as they are.
    pub fn resolve(self, c: &ConceptModel) -> StartPose {
        match self {
            StartPose::Auto if c.start_poses.is_empty() => StartPose::Gaussian,
            StartPose::Auto => StartPose::Real,
            other => other,
        }
    }
}

impl std::str::FromStr for StartPose {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<StartPose, String> {
        match s {
            "auto" => Ok(StartPose::Auto),
            "gaussian" => Ok(StartPose::Gaussian),
            "real" => Ok(StartPose::Real),
            _ => Err(format!("unknown start pose '{s}' (expected auto, gaussian or real)")),
        }
    }
}

impl std::fmt::Display for StartPose {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StartPose::Auto => "auto",
            StartPose::Gaussian => "gaussian",
            StartPose::Real => "real",
        })
    }
}

impl Default for SynthOptions {
    fn default() -> SynthOptions {
        SynthOptions { cov_f: 0.01, seed: 0, fps: 30.0, timing: None, blend_threshold: 12.0, max_step: 30.0, hold: HOLD_FRAMES, start: DEFAULT_START }
    }
}

impl SynthOptions {
    pub fn validate(&self) -> Result<()> {
        if !(self.cov_f.is_finite() && (0.0..=100.0).contains(&self.cov_f)) {
            return Err(Error::Option(format!("cov_f must be in [0, 100], got {}", self.cov_f)));
        }
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 1000.0) {
            return Err(Error::Option(format!("fps must be in (0, 1000], got {}", self.fps)));
        }
        if let Some(t) = &self.timing {
            if t.is_empty() || t.iter().any(|&n| n == 0 || n > 100_000) {
                return Err(Error::Option("timing: every repetition needs 1..=100000 frames".into()));
            }
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0) || !(self.blend_threshold.is_finite() && self.blend_threshold >= 0.0) {
            return Err(Error::Option("max_step must be > 0 and blend_threshold >= 0".into()));
        }
        Ok(())
    }
}

/// Peak joint speed of a blend as a fraction of `max_step` (smoothstep peaks at 1.5 x its mean).
const BLEND_SPEED: f64 = 0.5;

/// Default of [`SynthOptions::start`].
pub const DEFAULT_START: StartPose = StartPose::Auto;

/// Default of [`SynthOptions::hold`].
pub const HOLD_FRAMES: usize = 0;

/// One synthesised (or kept) repetition of the output.
#[derive(Clone, Debug, PartialEq)]
pub struct OutRepetition {
    pub concept: String,
    /// Index of its block in the output program.
    pub block: usize,
    pub start_frame: usize,
    pub end_frame: usize,
    /// Primitive index range [first, last) in the output program.
    pub primitives: (usize, usize),
    /// Real primitives of the input (editing) rather than sampled ones.
    pub real: bool,
    /// Sampled from a concept learnt from real bodies ([`crate::ConceptSpace::Body`]): its limbs
    /// are held at constant lengths ([`Synthesis::sequence`]).
    pub body: bool,
}

/// The result of synthesis or editing.
#[derive(Clone, Debug)]
pub struct Synthesis {
    pub program: ConcreteProgram,
    pub repetitions: Vec<OutRepetition>,
}

impl Synthesis {
    /// The keypoints (canonical, fully observed). In the repetitions sampled from real-body
    /// concepts every limb is held at its median length over the repetition (directions kept,
    /// from the shoulders and hips outwards, [`hold_limb_lengths`]): each joint's curve is sampled
    /// on its own, so without this a forearm would stretch and shrink as no real one does.
    pub fn sequence(&self) -> Result<Sequence> {
        let mut seq = self.program.execute()?;
        for r in self.repetitions.iter().filter(|r| r.body) {
            seq = hold_limb_lengths(&seq, r.start_frame, r.end_frame.min(seq.num_frames()));
        }
        Ok(seq)
    }
}

/// Common-13 limb chains from the shoulders and hips outwards (parent, child): upper arm, forearm,
/// thigh, shank on each side.
const CHAINS: [[(usize, usize); 2]; 4] = [[(1, 3), (3, 5)], [(2, 4), (4, 6)], [(7, 9), (9, 11)], [(8, 10), (10, 12)]];

/// The sequence with, in frames [a, b), every limb of a common-13 body held at its median length
/// over those frames: outwards along each chain, the child joint is put at that length along the
/// limb's direction and the rest of the chain moves with it (less and less as a foreshortened limb
/// shrinks from 0.7 to 0.3 of that length, and not at all below). The correction is smoothed over
/// time (a few frames) so that it never jerks a joint, and fades in over the
/// first frames of the span and out over its last ones (up to 4 each, none on the first and last
/// frame), so the span still joins its neighbours without a jump. Other layouts are returned as
/// they are.
pub fn hold_limb_lengths(seq: &Sequence, a: usize, b: usize) -> Sequence {
    if seq.layout() != pmc_motion::Layout::Common13 || a >= b {
        return seq.clone();
    }
    let len = |p: [f64; 2], q: [f64; 2]| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
    let mut target = [[0.0f64; 2]; 4];
    for (c, chain) in CHAINS.iter().enumerate() {
        for (k, &(p, q)) in chain.iter().enumerate() {
            let mut l: Vec<f64> = (a..b).map(|t| len(seq.get(t, p), seq.get(t, q))).collect();
            l.sort_by(|x, y| x.total_cmp(y));
            target[c][k] = l[l.len() / 2];
        }
    }
    let j = seq.num_joints();
    // The correction of every joint in every frame of the span ...
    let mut disp = vec![[0.0f64; 2]; (b - a) * j];
    for t in a..b {
        let mut f: Vec<[f64; 2]> = seq.frame(t).to_vec();
        for (c, chain) in CHAINS.iter().enumerate() {
            for (k, &(p, q)) in chain.iter().enumerate() {
                let (pp, qq) = (f[p], f[q]);
                let d = len(pp, qq);
                if d < 1e-9 {
                    continue;
                }
                // A limb foreshortened towards the camera points nowhere in particular: stretching
                // it would swing the joints below it from frame to frame. So the correction fades
                // out (smoothly, so that it never switches on or off from one frame to the next)
                // as the limb shrinks from 0.7 to 0.3 of its held length.
                let x = ((d / target[c][k] - 0.3) / 0.4).clamp(0.0, 1.0);
                let fade = x * x * (3.0 - 2.0 * x);
                let s = target[c][k] / d;
                let shift = [(qq[0] - pp[0]) * (s - 1.0) * fade, (qq[1] - pp[1]) * (s - 1.0) * fade];
                // The child and everything after it on the chain move together.
                for &(_, r) in &chain[k..] {
                    f[r] = [f[r][0] + shift[0], f[r][1] + shift[1]];
                }
            }
        }
        for (jj, (h, o)) in f.iter().zip(seq.frame(t)).enumerate() {
            disp[(t - a) * j + jj] = [h[0] - o[0], h[1] - o[1]];
        }
    }
    // ... smoothed over time (binomial 1-4-6-4-1, twice), so that it changes gradually, and faded
    // in and out at the span's ends.
    let n = b - a;
    for _ in 0..2 {
        let prev = disp.clone();
        for t in 0..n {
            for jj in 0..j {
                let mut acc = [0.0; 2];
                let mut wsum = 0.0;
                for (o, w) in [(-2i64, 1.0), (-1, 4.0), (0, 6.0), (1, 4.0), (2, 1.0)] {
                    let u = t as i64 + o;
                    if u >= 0 && (u as usize) < n {
                        let v = prev[u as usize * j + jj];
                        acc = [acc[0] + w * v[0], acc[1] + w * v[1]];
                        wsum += w;
                    }
                }
                disp[t * j + jj] = [acc[0] / wsum, acc[1] / wsum];
            }
        }
    }
    let ramp = (n / 4).clamp(1, 4) as f64;
    let mut xy = seq.positions().to_vec();
    for t in a..b {
        let w = (((t - a) as f64) / ramp).min(((b - 1 - t) as f64) / ramp).min(1.0);
        for jj in 0..j {
            let d = disp[(t - a) * j + jj];
            let p = &mut xy[t * j + jj];
            *p = [p[0] + w * d[0], p[1] + w * d[1]];
        }
    }
    seq.map_positions(|t, jj, _| xy[t * j + jj])
}

/// The largest frame-to-frame joint displacement of a sequence (canonical units).
pub fn max_frame_step(seq: &Sequence) -> f64 {
    let j = seq.num_joints();
    let mut m: f64 = 0.0;
    for t in 1..seq.num_frames() {
        for jj in 0..j {
            m = m.max(dist(seq.get(t - 1, jj), seq.get(t, jj)));
        }
    }
    m
}

/// Accumulates primitives with consecutive frames.
pub(crate) struct Builder {
    pub prims: Vec<Primitive>,
    pub frame: usize,
    pub layout: Layout,
    pub max_step: f64,
    pub blend_threshold: f64,
}

/// Speed bound of a curve: max over control polygon legs of 3 |P_{k+1} - P_k| per unit u.
fn curve_speed_bound(c: &CubicBezier) -> f64 {
    (0..3).map(|k| 3.0 * dist(c.points[k], c.points[k + 1])).fold(0.0, f64::max)
}

impl Builder {
    pub fn new(layout: Layout, opts: &SynthOptions) -> Builder {
        Builder { prims: Vec::new(), frame: 0, layout, max_step: opts.max_step, blend_threshold: opts.blend_threshold }
    }

    /// The pose where the next primitive starts (the last primitive's u = 1 point).
    pub fn pose(&self) -> Option<Vec<[f64; 2]>> {
        self.prims.last().map(|p| p.curves.iter().map(|c| c.points[3]).collect())
    }

    /// Appends curves lasting `dur` frames.
    pub fn push(&mut self, curves: Vec<CubicBezier>, dur: usize) {
        let dur = dur.max(1);
        self.prims.push(Primitive { start_frame: self.frame, end_frame: self.frame + dur, curves });
        self.frame += dur;
    }

    /// The smallest duration at which these curves, sampled at frames u = t / d (t = 0..=d), move
    /// no joint more than `max_step` between consecutive frames. The control-polygon speed bound
    /// gives a duration that always works; the exact frame steps usually allow a shorter one.
    pub fn min_duration(&self, curves: &[CubicBezier]) -> usize {
        let v = curves.iter().map(curve_speed_bound).fold(0.0, f64::max);
        let hi = ((v / self.max_step).ceil() as usize).max(1);
        let step_at = |d: usize| -> f64 {
            let mut m: f64 = 0.0;
            for c in curves {
                let mut prev = c.eval(0.0);
                for t in 1..=d {
                    let q = c.eval(t as f64 / d as f64);
                    m = m.max(dist(prev, q));
                    prev = q;
                }
            }
            m
        };
        let mut d = 1usize;
        while d < hi {
            let s = step_at(d);
            if s <= self.max_step {
                return d;
            }
            d = (d + 1).max((d as f64 * s / self.max_step).ceil() as usize).min(hi);
        }
        hi
    }

    /// Eases from the current pose to `target` when they are further apart than the blend
    /// threshold (or always with `force` and any gap > 1e-9). Returns whether a blend was added.
    pub fn blend_to(&mut self, target: &[[f64; 2]], force: bool) -> bool {
        let Some(cur) = self.pose() else { return false };
        let gap = cur.iter().zip(target).map(|(a, b)| dist(*a, *b)).fold(0.0, f64::max);
        if gap <= 1e-9 || (!force && gap <= self.blend_threshold) {
            return false;
        }
        let curves: Vec<CubicBezier> = cur.iter().zip(target).map(|(a, b)| CubicBezier::new([*a, *a, *b, *b])).collect();
        // Smoothstep peaks at 1.5 x the mean speed; keep it under half the step limit.
        let dur = ((1.5 * gap / (BLEND_SPEED * self.max_step)).ceil() as usize).max(4);
        self.push(curves, dur);
        true
    }

    /// Appends one repetition given as relative primitives `(duration, per-joint [P1-P0, P2-P0,
    /// P3-P0])`, starting at the current pose (or `start` if nothing came before), closed onto
    /// `end` when given, stretched to `total` frames when given. Returns the primitive range.
    pub fn push_relative(
        &mut self,
        rel: &[(f64, Vec<[[f64; 2]; 3]>)],
        start: &[[f64; 2]],
        end: Option<&[[f64; 2]]>,
        total: Option<usize>,
    ) -> (usize, usize) {
        let first = self.prims.len();
        let origin = self.pose().unwrap_or_else(|| start.to_vec());
        // Integer durations: sampled ones rounded, or `total` split in proportion.
        let raw: Vec<f64> = rel.iter().map(|(d, _)| d.max(1.0)).collect();
        let durs: Vec<usize> = match total {
            Some(tot) => {
                let tot = tot.max(rel.len());
                let sum: f64 = raw.iter().sum();
                let mut acc = 0.0;
                let mut prev = 0usize;
                let mut v = Vec::with_capacity(raw.len());
                for (i, d) in raw.iter().enumerate() {
                    acc += d;
                    let left = raw.len() - 1 - i;
                    let upto = ((acc / sum * tot as f64).round() as usize).clamp(prev + 1, tot - left);
                    v.push(upto - prev);
                    prev = upto;
                }
                v
            }
            None => raw.iter().map(|d| d.round().max(1.0) as usize).collect(),
        };
        // Chain absolute control points.
        let j = origin.len();
        let mut cur = origin.clone();
        let mut abs: Vec<Vec<CubicBezier>> = Vec::with_capacity(rel.len());
        for (_, disp) in rel {
            let curves: Vec<CubicBezier> = (0..j)
                .map(|jj| {
                    let o = cur[jj];
                    let d = disp[jj];
                    CubicBezier::new([
                        o,
                        [o[0] + d[0][0], o[1] + d[0][1]],
                        [o[0] + d[1][0], o[1] + d[1][1]],
                        [o[0] + d[2][0], o[1] + d[2][1]],
                    ])
                })
                .collect();
            cur = curves.iter().map(|c| c.points[3]).collect();
            abs.push(curves);
        }
        // Close the loop: offset linear in time, from 0 at the start to (end - reached) at the end.
        if let Some(end) = end {
            let total_f: f64 = durs.iter().sum::<usize>() as f64;
            let resid: Vec<[f64; 2]> = (0..j).map(|jj| [end[jj][0] - cur[jj][0], end[jj][1] - cur[jj][1]]).collect();
            let mut t0 = 0.0;
            for (curves, &d) in abs.iter_mut().zip(&durs) {
                for (jj, c) in curves.iter_mut().enumerate() {
                    for k in 0..4 {
                        let w = (t0 + d as f64 * k as f64 / 3.0) / total_f;
                        c.points[k][0] += resid[jj][0] * w;
                        c.points[k][1] += resid[jj][1] * w;
                    }
                }
                t0 += d as f64;
            }
        }
        for (curves, d) in abs.into_iter().zip(durs) {
            let d = d.max(self.min_duration(&curves));
            self.push(curves, d);
        }
        (first, self.prims.len())
    }

    pub fn finish(self, name: &str, fps: f64) -> Result<ConcreteProgram> {
        let p = ConcreteProgram {
            name: name.into(),
            layout: self.layout,
            fps: Some(fps),
            num_frames: self.frame,
            primitives: self.prims,
            reconstruction_error: f64::NAN,
        };
        p.validate()?;
        Ok(p)
    }
}

/// Samples one repetition of a concept started on `start` as relative primitives, durations in
/// output frames; where the concept has a [`crate::StartFollow`], the movement follows the start.
pub(crate) fn sample_relative(
    c: &ConceptModel,
    start: &[[f64; 2]],
    cov_f: f64,
    time_scale: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<(f64, Vec<[[f64; 2]; 3]>)> {
    let j = start.len();
    c.primitives
        .iter()
        .enumerate()
        .map(|(l, g)| {
            let mut x = g.sample(cov_f, rng);
            if let Some(f) = &c.follow {
                x.iter_mut().zip(f.shift(&c.start_pose.mean, start, l)).for_each(|(v, s)| *v += s);
            }
            let disp = (0..j)
                .map(|jj| {
                    let b = &x[jj * 6..jj * 6 + 6];
                    [[b[0], b[1]], [b[2], b[3]], [b[4], b[5]]]
                })
                .collect();
            ((x[6 * j] * time_scale).max(1.0), disp)
        })
        .collect()
}

/// Samples a start pose from the concept's Gaussian.
pub(crate) fn sample_pose(c: &ConceptModel, cov_f: f64, rng: &mut ChaCha8Rng) -> Vec<[f64; 2]> {
    c.start_pose.sample(cov_f, rng).chunks_exact(2).map(|p| [p[0], p[1]]).collect()
}

/// The error for real-start synthesis of a concept that stores no start poses.
fn no_real_poses(c: &ConceptModel) -> Error {
    Error::Option(format!(
        "concept '{}' stores no real start poses (learnt with --start-poses none, as the bundled library is, or before they were kept): use the gaussian start pose (--start gaussian) or a library learnt with pmc concepts learn",
        c.name
    ))
}

/// One of the concept's real start poses, drawn uniformly.
pub(crate) fn real_pose(c: &ConceptModel, rng: &mut ChaCha8Rng) -> Result<Vec<[f64; 2]>> {
    if c.start_poses.is_empty() {
        return Err(no_real_poses(c));
    }
    let k = rng.random_range(0..c.start_poses.len());
    Ok(c.start_poses[k].chunks_exact(2).map(|p| [p[0], p[1]]).collect())
}

/// The concept's real start pose nearest to `pose` over every group (mean joint distance; ties
/// to the first), and its group ([`ConceptModel::mode`]).
pub(crate) fn nearest_real_pose(c: &ConceptModel, pose: &[[f64; 2]]) -> Result<(Vec<[f64; 2]>, usize)> {
    let d = |p: &[f64]| -> f64 { p.chunks_exact(2).zip(pose).map(|(a, b)| dist([a[0], a[1]], *b)).sum() };
    let groups = std::iter::once(&c.start_poses).chain(c.modes.iter().map(|m| &m.start_poses));
    let best = groups
        .enumerate()
        .flat_map(|(g, ps)| ps.iter().map(move |p| (g, p)))
        .min_by(|a, b| d(a.1).total_cmp(&d(b.1)))
        .ok_or_else(|| no_real_poses(c))?;
    Ok((best.1.chunks_exact(2).map(|p| [p[0], p[1]]).collect(), best.0))
}

/// The group a block is sampled from ([`ConceptModel::modes`]), in proportion to group size; no
/// random draw for a one-group concept (so one-group libraries synthesise as before).
pub(crate) fn pick_mode<'a>(c: &'a ConceptModel, rng: &mut ChaCha8Rng) -> std::borrow::Cow<'a, ConceptModel> {
    if c.modes.is_empty() {
        return std::borrow::Cow::Borrowed(c);
    }
    // A group's weight is the population it stands for: its stored start poses where it has any
    // (with `--start-poses nearest` they include the occurrences given to it), else the
    // occurrences it was fitted on.
    let weight = |stored: usize, fitted: usize| if stored > 0 { stored } else { fitted.max(1) };
    let sizes: Vec<usize> = std::iter::once(weight(c.start_poses.len(), c.report.after_similarity))
        .chain(c.modes.iter().map(|m| weight(m.start_poses.len(), m.occurrences)))
        .collect();
    let mut u = rng.random_range(0..sizes.iter().sum::<usize>());
    let mut i = 0;
    while u >= sizes[i] {
        u -= sizes[i];
        i += 1;
    }
    c.mode(i).expect("index within the groups")
}

/// The start pose of a block, and whether its repetitions close back onto it (`false`: each
/// closes onto a fresh Gaussian draw).
pub(crate) fn block_start(c: &ConceptModel, opts: &SynthOptions, rng: &mut ChaCha8Rng) -> Result<(Vec<[f64; 2]>, bool)> {
    match opts.start.resolve(c) {
        StartPose::Real => Ok((real_pose(c, rng)?, true)),
        _ => Ok((sample_pose(c, opts.cov_f, rng), false)),
    }
}

/// A one-way movement ends this far from where it started at least (mean over joints, canonical
/// units: a tenth of the body's height) ...
const ONE_WAY_MIN_DISTANCE: f64 = 40.0;
/// ... and at least this fraction of its extent (the mean over joints of the farthest its control
/// points get from the start).
const ONE_WAY_MIN_FRACTION: f64 = 0.4;

/// Whether a concept's mean repetition is a one-way movement (a golf swing, a pitch: the body ends
/// elsewhere and comes back between repetitions) rather than a cycle that returns to its start
/// pose (every exercise). Read from the means of its Gaussians: the summed mean P3 - P0 of its
/// primitives against the extent of the mean path. On Penn Action's concepts learnt in the body
/// space the exercises end 0.04-0.39 of their extent from the start (at most 23 units), six
/// sports 0.46-0.96 (41-396 units); RepCount's normalised concepts at most 0.45 and 42 units
/// (docs/results.md).
pub fn is_one_way(c: &ConceptModel, joints: usize) -> bool {
    let mut cur = vec![[0.0f64; 2]; joints];
    let mut extent = vec![0.0f64; joints];
    for g in &c.primitives {
        let m = &g.mean;
        if m.len() < 6 * joints {
            return false;
        }
        for (jj, (p, e)) in cur.iter_mut().zip(extent.iter_mut()).enumerate() {
            for k in [0, 2, 4] {
                *e = e.max((p[0] + m[jj * 6 + k]).hypot(p[1] + m[jj * 6 + k + 1]));
            }
            *p = [p[0] + m[jj * 6 + 4], p[1] + m[jj * 6 + 5]];
        }
    }
    let n = joints.max(1) as f64;
    let net = cur.iter().map(|p| p[0].hypot(p[1])).sum::<f64>() / n;
    let ext = extent.iter().sum::<f64>() / n;
    net >= ONE_WAY_MIN_DISTANCE && net >= ONE_WAY_MIN_FRACTION * ext
}

/// Synthesises a program: every repetition sampled index by index from its concept's Gaussians.
/// A cyclic concept's repetitions follow one another, each closed onto the block's start pose
/// (or a fresh draw of it); a one-way concept's ([`is_one_way`]) each start from the block's start
/// pose, blended back to between repetitions, and end where their sampled movement takes them.
pub fn synthesize(lib: &ConceptLibrary, program: &Program, opts: &SynthOptions) -> Result<Synthesis> {
    opts.validate()?;
    lib.validate()?;
    if program.blocks.is_empty() {
        return Err(Error::Program("empty program".into()));
    }
    for b in &program.blocks {
        lib.get(&b.concept)?;
        if b.count == 0 {
            return Err(Error::Program(format!("block '{}' has count 0", b.concept)));
        }
    }
    let j = lib.layout.num_joints();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let time_scale = opts.fps / lib.fps;
    let mut b = Builder::new(lib.layout, opts);
    let mut reps = Vec::new();
    let mut k = 0usize;
    for (bi, block) in program.blocks.iter().enumerate() {
        let c = pick_mode(lib.get(&block.concept)?, &mut rng);
        let c: &ConceptModel = &c;
        let (start, close_on_start) = block_start(c, opts, &mut rng)?;
        if bi == 0 && opts.hold > 0 {
            b.push(start.iter().map(|&p| CubicBezier::constant(p)).collect(), opts.hold);
        }
        b.blend_to(&start, false);
        let one_way = is_one_way(c, j);
        for r in 0..block.count {
            if one_way && r > 0 {
                b.blend_to(&start, false);
            }
            let rel = sample_relative(c, &start, opts.cov_f, time_scale, &mut rng);
            let end = if close_on_start { start.clone() } else { sample_pose(c, opts.cov_f, &mut rng) };
            let total = opts.timing.as_ref().map(|t| t[k % t.len()]);
            let f0 = b.frame;
            let range = b.push_relative(&rel, &start, (!one_way).then_some(end.as_slice()), total);
            reps.push(OutRepetition {
                concept: c.name.clone(),
                block: bi,
                start_frame: f0,
                end_frame: b.frame,
                primitives: range,
                real: false,
                body: c.space == crate::ConceptSpace::Body,
            });
            k += 1;
        }
    }
    if opts.hold > 0 {
        if let Some(end) = b.pose() {
            b.push(end.iter().map(|&p| CubicBezier::constant(p)).collect(), opts.hold);
        }
    }
    let name = program.to_string();
    Ok(Synthesis { program: b.finish(&name, opts.fps)?, repetitions: reps })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::library::{ConceptMode, ConceptReport, Gaussian};

    fn g(mean: Vec<f64>) -> Gaussian {
        let var = vec![1.0; mean.len()];
        Gaussian { mean, var }
    }

    #[test]
    fn limbs_are_held_at_their_median_length() {
        use pmc_motion::{CoordSpace, Layout};
        // A body whose left forearm stretches from 50 to 89 units over 40 frames.
        let frames: Vec<[f64; 2]> = (0..40)
            .flat_map(|t| {
                let mut f = vec![[256.0, 100.0]; 13];
                f[1] = [230.0, 150.0];
                f[3] = [230.0, 200.0];
                f[5] = [230.0, 250.0 + t as f64];
                f[2] = [280.0, 150.0];
                f[4] = [280.0, 200.0];
                f[6] = [280.0, 250.0];
                for (k, y) in [(7, 260.0), (8, 260.0), (9, 330.0), (10, 330.0), (11, 400.0), (12, 400.0)] {
                    f[k] = [if k % 2 == 1 { 236.0 } else { 276.0 }, y];
                }
                f
            })
            .collect();
        let seq = Sequence::from_positions(Layout::Common13, frames, CoordSpace::Canonical).unwrap();
        let held = hold_limb_lengths(&seq, 0, 40);
        // The first and last frames are kept (the span joins its neighbours); away from the ends
        // the forearm is the median one (70), pointing down as before; the rest is unchanged.
        assert_eq!(held.frame(0), seq.frame(0));
        assert_eq!(held.frame(39), seq.frame(39));
        for t in 6..34 {
            let (e, w) = (held.get(t, 3), held.get(t, 5));
            assert!((w[1] - e[1] - 70.0).abs() < 1e-6 && (w[0] - e[0]).abs() < 1e-9, "frame {t}: {:?} {:?}", e, w);
            assert_eq!(held.get(t, 6), seq.get(t, 6));
        }
        // The 20-unit correction at the start comes in over the ramp's frames, not in one step.
        assert!(max_frame_step(&held) < 8.0, "{}", max_frame_step(&held));
        // Frames outside the span and empty spans are untouched.
        assert_eq!(hold_limb_lengths(&seq, 0, 2).get(4, 5), seq.get(4, 5));
        assert_eq!(hold_limb_lengths(&seq, 3, 3).positions(), seq.positions());
    }

    /// A 13-joint concept whose two primitives move every joint by `a` then `b` units in x.
    fn moving(name: &str, a: f64, b: f64) -> ConceptModel {
        let prim = |d: f64| {
            let mut m: Vec<f64> = (0..13).flat_map(|_| [d / 3.0, 0.0, 2.0 * d / 3.0, 0.0, d, 0.0]).collect();
            m.push(20.0);
            g(m)
        };
        let pose: Vec<f64> = (0..13).flat_map(|k| [200.0, 100.0 + 25.0 * k as f64]).collect();
        ConceptModel {
            name: name.into(),
            length: 2,
            start_pose: g(pose),
            start_poses: Vec::new(),
            primitives: vec![prim(a), prim(b)],
            follow: None,
            report: ConceptReport::default(),
            modes: Vec::new(),
            space: Default::default(),
            view: None,
        }
    }

    #[test]
    fn one_way_movements_start_over_and_cycles_close() {
        let (swing, cycle, small) = (moving("swing", 60.0, 60.0), moving("cycle", 60.0, -60.0), moving("small", 15.0, 15.0));
        assert!(is_one_way(&swing, 13));
        assert!(!is_one_way(&cycle, 13));
        // Ends far from its start relative to its extent, but under a tenth of the body's height.
        assert!(!is_one_way(&small, 13));
        let lib = ConceptLibrary {
            format: crate::library::FORMAT.into(),
            layout: pmc_motion::Layout::Common13,
            fps: 30.0,
            provenance: "test".into(),
            params: crate::LearnParams::default(),
            concepts: vec![swing, cycle],
            excluded: Vec::new(),
        };
        let opts = SynthOptions { cov_f: 0.0, ..SynthOptions::default() };
        for (name, one_way) in [("swing", true), ("cycle", false)] {
            let syn = synthesize(&lib, &Program::parse(&format!("{name} x3"), &lib.names()).unwrap(), &opts).unwrap();
            let seq = syn.sequence().unwrap();
            let r = &syn.repetitions;
            assert_eq!(r.len(), 3);
            for (k, rep) in r.iter().enumerate() {
                // Every repetition starts on the start pose; a swing ends 120 units on, a cycle
                // back where it started.
                assert!((seq.get(rep.start_frame, 0)[0] - 200.0).abs() < 1e-6, "{name} {k}");
                let end = seq.get(rep.end_frame - 1, 0)[0];
                assert!(if one_way { end > 300.0 } else { (end - 200.0).abs() < 10.0 }, "{name} {k}: ends at {end}");
            }
            // Swings are joined by blends back to the start; cycles follow one another.
            let gaps: Vec<usize> = r.windows(2).map(|w| w[1].start_frame - w[0].end_frame).collect();
            assert!(if one_way { gaps.iter().all(|&g| g > 0) } else { gaps.iter().all(|&g| g == 0) }, "{name}: {gaps:?}");
            assert!(max_frame_step(&seq) <= opts.max_step + 1e-9);
        }
    }

    #[test]
    fn nearest_real_pose_searches_every_group() {
        // One joint: the first group stores x = 0 and 10, the second x = 100, the third none.
        let c = ConceptModel {
            name: "c".into(),
            length: 1,
            start_pose: g(vec![5.0, 0.0]),
            start_poses: vec![vec![0.0, 0.0], vec![10.0, 0.0]],
            primitives: vec![g(vec![0.0; 7])],
            follow: None,
            report: ConceptReport::default(),
            modes: vec![
                ConceptMode { occurrences: 3, start_pose: g(vec![100.0, 0.0]), start_poses: vec![vec![100.0, 0.0]], primitives: vec![g(vec![0.0; 7])], follow: None, length: None, view: None },
                ConceptMode { occurrences: 3, start_pose: g(vec![50.0, 0.0]), start_poses: Vec::new(), primitives: vec![g(vec![0.0; 7])], follow: None, length: None, view: None },
            ],
            space: Default::default(),
            view: None,
        };
        assert_eq!(nearest_real_pose(&c, &[[80.0, 0.0]]).unwrap(), (vec![[100.0, 0.0]], 1));
        assert_eq!(nearest_real_pose(&c, &[[7.0, 0.0]]).unwrap(), (vec![[10.0, 0.0]], 0));
        // A tie goes to the first.
        assert_eq!(nearest_real_pose(&c, &[[5.0, 0.0]]).unwrap(), (vec![[0.0, 0.0]], 0));
        let none = ConceptModel { start_poses: Vec::new(), modes: Vec::new(), ..c };
        assert!(nearest_real_pose(&none, &[[0.0, 0.0]]).is_err());
    }
}
