//! The concept library: per-concept generative models of one repetition, learnt from occurrences.
//!
//! A repetition of concept c is l*_c primitives. Primitive l is parameterised relative to its own
//! start point: for each joint the displacements P1 - P0, P2 - P0, P3 - P0 of its Bezier control
//! points (6 numbers), then its duration in frames: 6J + 1 numbers. Index l has a diagonal Gaussian
//! N(mu, cov_f * sigma^2) over them (the supplementary's G_c^l); the absolute start pose of a
//! repetition (2J numbers) has one too, used to place the first repetition and to close each
//! repetition's loop so long chains do not drift.

use crate::{dist, Error, Result};
use pmc_motion::Layout;
use pmc_primitives::{ConcreteProgram, CubicBezier, Primitive};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The format tag written into every library file.
pub const FORMAT: &str = "pmc-concepts/1";

/// A diagonal Gaussian: mean and variance (sigma^2) per dimension.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gaussian {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
}

impl Gaussian {
    /// Maximum-likelihood fit (variance with denominator n; 0 for a single sample).
    pub fn fit(samples: &[Vec<f64>]) -> Option<Gaussian> {
        let n = samples.len();
        let d = samples.first()?.len();
        if samples.iter().any(|s| s.len() != d) {
            return None;
        }
        let mut mean = vec![0.0; d];
        for s in samples {
            for (m, v) in mean.iter_mut().zip(s) {
                *m += v / n as f64;
            }
        }
        let mut var = vec![0.0; d];
        for s in samples {
            for ((q, v), m) in var.iter_mut().zip(s).zip(&mean) {
                *q += (v - m).powi(2) / n as f64;
            }
        }
        Some(Gaussian { mean, var })
    }

    /// One draw from N(mean, cov_f * var).
    pub fn sample(&self, cov_f: f64, rng: &mut impl Rng) -> Vec<f64> {
        self.mean
            .iter()
            .zip(&self.var)
            .map(|(m, v)| {
                let z: f64 = StandardNormal.sample(rng);
                m + (cov_f * v).sqrt() * z
            })
            .collect()
    }

    fn validate(&self, d: usize, what: &str) -> Result<()> {
        if self.mean.len() != d || self.var.len() != d {
            return Err(Error::Library(format!(
                "{what}: {} means and {} variances, expected {d}",
                self.mean.len(),
                self.var.len()
            )));
        }
        if self.mean.iter().any(|v| !v.is_finite()) || self.var.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(Error::Library(format!("{what}: non-finite mean or negative/non-finite variance")));
        }
        Ok(())
    }
}

/// How a group's movement follows its start pose: a least-squares line of every primitive
/// parameter on the start pose's first principal components (about the group's mean start pose),
/// so a repetition started on a real body moves as the group's occurrences that started like it
/// did, not as their average. Fitted only where real start poses are stored (they are what it is
/// conditioned on); the per-index Gaussians stay the marginal ones, and at the mean start pose the
/// line gives their means.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartFollow {
    /// Unit principal directions of the fitted start poses (2J numbers each), largest first.
    pub basis: Vec<Vec<f64>>,
    /// The least and greatest score of the fitted start poses on each direction: a start pose's
    /// scores are clamped to them, so the line is never extrapolated.
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// Per primitive index, per direction: the change of its 6J + 1 parameters per unit of score.
    pub slope: Vec<Vec<Vec<f64>>>,
}

impl StartFollow {
    /// Principal directions used ([`StartFollow::basis`]) ...
    pub const COMPONENTS: usize = 3;
    /// ... and the fewest occurrences a group needs for them (below it: no line).
    pub const MIN_OCCURRENCES: usize = 8;

    /// Fits the line on a group's start poses (2J numbers each) and, per primitive index, the
    /// parameters of the same occurrences in the same order (`params[l][i]`). `None` with too few
    /// occurrences or start poses that do not vary.
    pub fn fit(starts: &[Vec<f64>], mean: &[f64], params: &[Vec<Vec<f64>>]) -> Option<StartFollow> {
        let n = starts.len();
        let d = mean.len();
        if n < Self::MIN_OCCURRENCES || params.iter().any(|p| p.len() != n) {
            return None;
        }
        let x: Vec<Vec<f64>> = starts.iter().map(|s| s.iter().zip(mean).map(|(a, m)| a - m).collect()).collect();
        let mut cov = vec![vec![0.0; d]; d];
        for xi in &x {
            for a in 0..d {
                for b in 0..d {
                    cov[a][b] += xi[a] * xi[b] / n as f64;
                }
            }
        }
        let trace: f64 = (0..d).map(|a| cov[a][a]).sum();
        if !(trace > 1e-9) {
            return None;
        }
        let mut basis: Vec<Vec<f64>> = Vec::new();
        for c in 0..Self::COMPONENTS.min(n - 1) {
            // Power iteration, kept orthogonal to the directions already found; it starts from a
            // fixed vector, so the fit is deterministic.
            let mut v: Vec<f64> = (0..d).map(|a| if a % (c + 2) == 0 { 1.0 } else { 0.5 }).collect();
            let mut lambda = 0.0;
            for _ in 0..300 {
                let mut w: Vec<f64> = (0..d).map(|a| (0..d).map(|b| cov[a][b] * v[b]).sum()).collect();
                for u in &basis {
                    let dot: f64 = w.iter().zip(u).map(|(p, q)| p * q).sum();
                    w.iter_mut().zip(u).for_each(|(p, q)| *p -= dot * q);
                }
                let norm = w.iter().map(|p| p * p).sum::<f64>().sqrt();
                if !(norm > 0.0) {
                    break;
                }
                lambda = norm;
                v = w.into_iter().map(|p| p / norm).collect();
            }
            if lambda < 1e-6 * trace {
                break;
            }
            basis.push(v);
        }
        if basis.is_empty() {
            return None;
        }
        let scores: Vec<Vec<f64>> =
            x.iter().map(|xi| basis.iter().map(|u| u.iter().zip(xi).map(|(p, q)| p * q).sum()).collect()).collect();
        let k = basis.len();
        let lo: Vec<f64> = (0..k).map(|c| scores.iter().map(|z| z[c]).fold(f64::INFINITY, f64::min)).collect();
        let hi: Vec<f64> = (0..k).map(|c| scores.iter().map(|z| z[c]).fold(f64::NEG_INFINITY, f64::max)).collect();
        // The scores on orthogonal principal directions are uncorrelated, so each slope is its
        // own one-variable least-squares fit.
        let zz: Vec<f64> = (0..k).map(|c| scores.iter().map(|z| z[c] * z[c]).sum()).collect();
        let slope = params
            .iter()
            .map(|occ| {
                let p = occ[0].len();
                let ybar: Vec<f64> = (0..p).map(|q| occ.iter().map(|y| y[q]).sum::<f64>() / n as f64).collect();
                (0..k)
                    .map(|c| {
                        (0..p)
                            .map(|q| occ.iter().zip(&scores).map(|(y, z)| z[c] * (y[q] - ybar[q])).sum::<f64>() / zz[c])
                            .collect()
                    })
                    .collect()
            })
            .collect();
        Some(StartFollow { basis, lo, hi, slope })
    }

    /// What primitive index `l`'s parameters move by for a repetition started on `start`.
    pub fn shift(&self, mean: &[f64], start: &[[f64; 2]], l: usize) -> Vec<f64> {
        let x: Vec<f64> = start.iter().flatten().zip(mean).map(|(a, m)| a - m).collect();
        let mut out = vec![0.0; self.slope.get(l).and_then(|s| s.first()).map_or(0, Vec::len)];
        for (c, u) in self.basis.iter().enumerate() {
            let z = u.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>().clamp(self.lo[c], self.hi[c]);
            for (o, s) in out.iter_mut().zip(&self.slope[l][c]) {
                *o += z * s;
            }
        }
        out
    }

    fn validate(&self, pose: usize, length: usize, per: usize, what: &str) -> Result<()> {
        let k = self.basis.len();
        let bad = |why: String| Err(Error::Library(format!("{what}: {why}")));
        if k == 0 || self.lo.len() != k || self.hi.len() != k {
            return bad(format!("{k} directions, {} lower and {} upper bounds", self.lo.len(), self.hi.len()));
        }
        if self.basis.iter().any(|u| u.len() != pose || u.iter().any(|v| !v.is_finite())) {
            return bad(format!("a direction is not {pose} finite numbers"));
        }
        if self.lo.iter().zip(&self.hi).any(|(a, b)| !(a.is_finite() && b.is_finite() && a <= b)) {
            return bad("bounds not finite or the lower above the upper".into());
        }
        if self.slope.len() != length
            || self.slope.iter().flatten().count() != length * k
            || self.slope.iter().flatten().any(|s| s.len() != per || s.iter().any(|v| !v.is_finite()))
        {
            return bad(format!("slopes are not {length} x {k} x {per} finite numbers"));
        }
        Ok(())
    }
}

/// What learning found for one concept.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ConceptReport {
    #[serde(default)]
    pub name: String,
    /// Occurrences found (with at least one primitive).
    pub found: usize,
    /// Where they came from: `aligned` (forced alignment of transcripts) or `annotated` (boundaries).
    pub source: String,
    /// Histogram of primitive counts l_i.
    pub lengths: BTreeMap<usize, usize>,
    /// l*_c, the mode of l_i.
    pub length: usize,
    /// Kept after length filtering.
    pub after_length: usize,
    /// Annotated references of length l*_c used by the similarity filter.
    pub references: usize,
    /// Kept after similarity filtering (min distance to another reference <= F).
    pub after_similarity: usize,
    /// Length-filtered occurrences whose min distance to another reference is <= F.
    #[serde(default)]
    pub within_threshold: usize,
    /// Median over the length-filtered occurrences of the min distance to a reference.
    pub median_min_distance: Option<f64>,
    /// When fewer than `min_kept` occurrences passed F: the min distance of the last of the
    /// `min_kept` nearest ones, which were kept instead.
    #[serde(default)]
    pub relaxed_threshold: Option<f64>,
    /// Amplitude kept by averaging: the extent (mean over joints of the largest distance of a
    /// curve sample point from the repetition's start point) of the mean repetition, divided by
    /// the mean extent of the kept occurrences. Near 1: averaging kept the full movement; well
    /// below 1: the occurrences were out of phase and the mean flattens them.
    #[serde(default)]
    pub amplitude_ratio: Option<f64>,
    /// Sizes of the further groups ([`LearnParams::groups`]), after the first (`after_similarity`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub group_sizes: Vec<usize>,
}

/// The model of one concept.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConceptModel {
    pub name: String,
    /// l*_c: primitives per repetition.
    pub length: usize,
    /// Absolute start pose of a repetition (2J numbers: x0, y0, x1, y1, ...).
    pub start_pose: Gaussian,
    /// The start poses of the kept occurrences themselves (2J numbers each), for synthesis that
    /// starts from a real body rather than the mean one ([`crate::StartPose::Real`]). Empty in
    /// libraries written before they were stored.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub start_poses: Vec<Vec<f64>>,
    /// One Gaussian per primitive index (6J + 1 numbers: per joint P1-P0, P2-P0, P3-P0; duration).
    pub primitives: Vec<Gaussian>,
    /// How the movement follows the start pose (libraries that store real start poses).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub follow: Option<StartFollow>,
    pub report: ConceptReport,
    /// Further groups of occurrences ([`LearnParams::groups`]), each with its own start poses and
    /// per-index Gaussians; synthesis picks a group per block, in proportion to its size (the
    /// fields above are the first group). Empty for a one-group library.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub modes: Vec<ConceptMode>,
    /// The coordinate space its occurrences came in (files without it: normalised).
    #[serde(default)]
    pub space: ConceptSpace,
    /// The camera view its occurrences were kept from, where the data labels views (`side`,
    /// `front`, `back`; [`crate::describe::view_class`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
}

/// The coordinate space a concept was learnt in. Both are the canonical 512 frame with the body
/// about 400 units tall; they differ in what a frame's proportions mean.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConceptSpace {
    /// Per-frame normalised (RepCount's keypoints, the description model's input): every frame
    /// stretched to fill the square, so proportions and vertical travel are lost; drawn through
    /// [`crate::display::restore_aspect`].
    #[default]
    Normalised,
    /// Real bodies (keypoints in pixels, such as Penn Action's): scaled per clip by its median
    /// head-to-ankle height and centred, so proportions, aspect ratio and vertical travel are kept.
    Body,
}

impl std::fmt::Display for ConceptSpace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ConceptSpace::Normalised => "normalised",
            ConceptSpace::Body => "body",
        })
    }
}

/// A further group of one concept's occurrences: one more style, or one more camera view (which
/// has its own l*_c where its occurrences' commonest primitive count differs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConceptMode {
    /// Occurrences the group was fitted on.
    pub occurrences: usize,
    pub start_pose: Gaussian,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub start_poses: Vec<Vec<f64>>,
    pub primitives: Vec<Gaussian>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub follow: Option<StartFollow>,
    /// Its primitives per repetition where they are not the concept's (a group of another view).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<usize>,
    /// Its camera view where it is not the concept's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
}

impl ConceptMode {
    /// Group `g` (a one-group model) of `occurrences` as a further group of `parent`: its length
    /// and view recorded only where they differ from the parent's.
    pub fn of_group(g: ConceptModel, occurrences: usize, parent: &ConceptModel) -> ConceptMode {
        ConceptMode {
            occurrences,
            start_pose: g.start_pose,
            start_poses: g.start_poses,
            primitives: g.primitives,
            follow: g.follow,
            length: (g.length != parent.length).then_some(g.length),
            view: if g.view != parent.view { g.view } else { None },
        }
    }
}

impl ConceptModel {
    /// Group `i` (0: the first, the model's own fields) as a one-group model; `None` past the end.
    pub fn mode(&self, i: usize) -> Option<std::borrow::Cow<'_, ConceptModel>> {
        if i == 0 {
            return Some(std::borrow::Cow::Borrowed(self));
        }
        let m = self.modes.get(i - 1)?;
        Some(std::borrow::Cow::Owned(ConceptModel {
            name: self.name.clone(),
            length: m.length.unwrap_or(self.length),
            start_pose: m.start_pose.clone(),
            start_poses: m.start_poses.clone(),
            primitives: m.primitives.clone(),
            follow: m.follow.clone(),
            report: self.report.clone(),
            modes: Vec::new(),
            space: self.space,
            view: m.view.clone().or_else(|| self.view.clone()),
        }))
    }

    /// Every group ([`ConceptModel::mode`]) as a one-group model, with the occurrences it was
    /// fitted on.
    pub fn groups(&self) -> Vec<(ConceptModel, usize)> {
        let sizes = std::iter::once(self.report.after_similarity).chain(self.modes.iter().map(|m| m.occurrences));
        (0..=self.modes.len()).filter_map(|i| self.mode(i)).map(|m| m.into_owned()).zip(sizes).collect()
    }

    /// The concept one camera view at a time: per view among its groups (in order of first
    /// appearance), a model of only that view's groups. A concept of one view gives itself.
    pub fn split_views(&self) -> Vec<ConceptModel> {
        let groups = self.groups();
        let mut views: Vec<Option<String>> = Vec::new();
        for (g, _) in &groups {
            if !views.contains(&g.view) {
                views.push(g.view.clone());
            }
        }
        if views.len() < 2 {
            return vec![self.clone()];
        }
        views
            .into_iter()
            .map(|v| {
                let mut of: Vec<(ConceptModel, usize)> = groups.iter().filter(|(g, _)| g.view == v).cloned().collect();
                let (mut first, n) = of.remove(0);
                first.report.after_similarity = n;
                first.report.group_sizes = of.iter().map(|(_, n)| *n).collect();
                first.modes = of.into_iter().map(|(g, n)| ConceptMode::of_group(g, n, &first)).collect();
                first
            })
            .collect()
    }

    /// Mean start pose as J points.
    pub fn mean_start(&self) -> Vec<[f64; 2]> {
        self.start_pose.mean.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
    }

    /// Mean duration of one repetition, in library frames.
    pub fn mean_duration(&self) -> f64 {
        self.primitives.iter().map(|g| *g.mean.last().unwrap_or(&0.0)).sum()
    }
}

/// Parameters of learning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearnParams {
    /// Similarity threshold F (canonical units).
    pub similarity_threshold: f64,
    /// When fewer than this many occurrences pass F, the fallback ([`Fallback`]) keeps up to
    /// `min_kept` instead (and the report says so); 0 or 1 = plain filtering. A concept left with
    /// no occurrence is excluded from the library. This is a departure from the supplementary
    /// (which keeps only those within F): on RepCount almost no repetition is within F = 8 of
    /// another (crates/pmc-concepts/README.md).
    pub min_kept: usize,
    /// Which `min_kept` occurrences the fallback keeps.
    #[serde(default)]
    pub fallback: Fallback,
    /// How the kept occurrences' primitives are brought into phase before the per-index
    /// Gaussians are fitted. Files written before this option read as `none`.
    #[serde(default)]
    pub align: Align,
    /// Whose start poses each concept stores for real-start synthesis
    /// ([`crate::StartPose::Real`]). Files written before this option read as `kept`.
    #[serde(default = "kept_start_poses")]
    pub start_poses: StartPoses,
    /// Groups of occurrences per concept fitted by the medoid fallback: the medoid group, then
    /// the medoid group of what is left, and so on (each at most `min_kept` and at most the closer
    /// half of what is left, at least 3). 1 = the supplementary's one model per concept. Files
    /// written before this option read as 1.
    #[serde(default = "one_group")]
    pub groups: usize,
}

fn one_group() -> usize {
    1
}

fn kept_start_poses() -> StartPoses {
    StartPoses::Kept
}

/// Groups per concept by default ([`LearnParams::groups`]): `pmc concepts learn --groups`,
/// `pmc eval synthesis --groups`, `pmc train --synthetic-groups`.
pub const DEFAULT_GROUPS: usize = 3;

/// Start poses a library stores by default ([`LearnParams::start_poses`]).
pub const DEFAULT_START_POSES: StartPoses = StartPoses::Nearest;

/// The occurrences whose start poses a concept stores.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartPoses {
    /// The kept occurrences, whose primitives the Gaussians are fitted on: body, camera view and
    /// movement come from the same group.
    Kept,
    /// Every occurrence found for the concept (any length, before filtering): more bodies and
    /// views than the movement model was fitted on.
    All,
    /// Every occurrence found: each group stores its own occurrences' start poses, and each
    /// occurrence no group kept goes to the group whose mean start pose is nearest (Euclidean over
    /// the 2J coordinates). Every body and view of the data, each moving like the group of bodies
    /// most like it. With one group, the same poses as `all`.
    Nearest,
    /// None: the library holds fitted parameters only (the bundled one: stored start poses would
    /// be frames of its training data); real-start synthesis is then unavailable.
    None,
}

impl std::str::FromStr for StartPoses {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<StartPoses, String> {
        match s {
            "kept" => Ok(StartPoses::Kept),
            "all" => Ok(StartPoses::All),
            "nearest" => Ok(StartPoses::Nearest),
            "none" => Ok(StartPoses::None),
            _ => Err(format!("unknown start-pose set '{s}' (expected kept, all, nearest or none)")),
        }
    }
}

impl std::fmt::Display for StartPoses {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StartPoses::Kept => "kept",
            StartPoses::All => "all",
            StartPoses::Nearest => "nearest",
            StartPoses::None => "none",
        })
    }
}

/// Phase alignment of the kept occurrences before fitting (a departure from the supplementary,
/// which averages the extracted primitives as they are).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Align {
    /// Each occurrence keeps its own extracted primitive boundaries: primitive l of two
    /// occurrences may cover different phases of the movement, and averaging them flattens it.
    #[default]
    None,
    /// Each occurrence is aligned to the kept set's medoid by exact DTW over its centred poses;
    /// the medoid's primitive boundaries are carried over along the warping path and the
    /// occurrence is refitted (C0 cubic curves) at those boundaries, so primitive l covers the
    /// same phase in every occurrence.
    Dtw,
}

/// The similarity filter's fallback when fewer than `min_kept` occurrences pass F.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    /// The `min_kept` occurrences nearest to any reference.
    #[default]
    Nearest,
    /// The medoid of the length-filtered occurrences (least summed 4-point distance to the others)
    /// and the occurrences nearest to it: `min_kept` in all, at most the closer half.
    Medoid,
}

impl Default for LearnParams {
    fn default() -> LearnParams {
        LearnParams { similarity_threshold: 8.0, min_kept: 20, fallback: Fallback::Medoid, align: Align::None, start_poses: DEFAULT_START_POSES, groups: DEFAULT_GROUPS }
    }
}

/// A library of concept models.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConceptLibrary {
    pub format: String,
    pub layout: Layout,
    /// Frame rate the durations are measured in (RepCount records none; 30 is assumed).
    pub fps: f64,
    /// Where the library comes from (data, model, filters).
    pub provenance: String,
    pub params: LearnParams,
    pub concepts: Vec<ConceptModel>,
    /// Reports of concepts that had no occurrence left.
    #[serde(default)]
    pub excluded: Vec<ConceptReport>,
}

/// One occurrence of a concept: a repetition's span and the primitives it covers.
#[derive(Clone, Debug, PartialEq)]
pub struct Occurrence {
    pub concept: String,
    /// The sequence it comes from.
    pub source: String,
    /// The repetition's frame span [start, end) in that sequence.
    pub frames: (usize, usize),
    /// The primitives covering it (a primitive belongs to the span holding most of its frames).
    pub primitives: Vec<Primitive>,
    /// From annotated boundaries (true) or from an alignment (false).
    pub annotated: bool,
}

/// Occurrences of labelled spans `(start, end, concept)` in an extracted program: each primitive is
/// given to the span that overlaps more than half of its frames; spans that get no primitive are
/// dropped.
pub fn occurrences_from_spans(
    program: &ConcreteProgram,
    spans: &[(usize, usize, String)],
    annotated: bool,
) -> Vec<Occurrence> {
    let mut out = Vec::new();
    for (s, e, c) in spans {
        let prims: Vec<Primitive> = program
            .primitives
            .iter()
            .filter(|p| {
                let ov = p.end_frame.min(*e).saturating_sub(p.start_frame.max(*s));
                2 * ov > p.duration()
            })
            .cloned()
            .collect();
        if !prims.is_empty() {
            out.push(Occurrence {
                concept: c.clone(),
                source: program.name.clone(),
                frames: (*s, *e),
                primitives: prims,
                annotated,
            });
        }
    }
    out
}

/// The supplementary's distance: mean L2 distance between the 4 points sampled at u = 0, 1/3, 2/3, 1
/// on every curve (every joint of every primitive) of `a` and `b`. `None` if their primitive or
/// joint counts differ.
pub fn occurrence_distance(a: &[Primitive], b: &[Primitive]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let mut s = 0.0;
    let mut n = 0usize;
    for (p, q) in a.iter().zip(b) {
        if p.curves.len() != q.curves.len() {
            return None;
        }
        for (c, d) in p.curves.iter().zip(&q.curves) {
            for (x, y) in c.sample_points().iter().zip(d.sample_points().iter()) {
                s += dist(*x, *y);
                n += 1;
            }
        }
    }
    (n > 0).then(|| s / n as f64)
}

/// Extent of a repetition given as primitives: mean over joints of the largest distance of a curve
/// sample point (u = 0, 1/3, 2/3, 1) from the joint's start point.
pub fn extent(prims: &[Primitive]) -> f64 {
    let Some(first) = prims.first() else { return 0.0 };
    let j = first.curves.len();
    if j == 0 {
        return 0.0;
    }
    let mut s = 0.0;
    for jj in 0..j {
        let o = first.curves[jj].points[0];
        let m = prims
            .iter()
            .filter_map(|p| p.curves.get(jj))
            .flat_map(|c| c.sample_points())
            .map(|q| dist(q, o))
            .fold(0.0, f64::max);
        s += m;
    }
    s / j as f64
}

/// The mean repetition of a concept model: its mean relative primitives chained from its mean
/// start pose.
pub fn mean_repetition(c: &ConceptModel) -> Vec<Primitive> {
    let mut cur = c.mean_start();
    let j = cur.len();
    let mut frame = 0usize;
    let mut out = Vec::with_capacity(c.primitives.len());
    for g in &c.primitives {
        let m = &g.mean;
        let curves: Vec<CubicBezier> = (0..j)
            .map(|jj| {
                let o = cur[jj];
                let b = &m[jj * 6..jj * 6 + 6];
                CubicBezier::new([o, [o[0] + b[0], o[1] + b[1]], [o[0] + b[2], o[1] + b[3]], [o[0] + b[4], o[1] + b[5]]])
            })
            .collect();
        cur = curves.iter().map(|c| c.points[3]).collect();
        let d = m[6 * j].round().max(1.0) as usize;
        out.push(Primitive { start_frame: frame, end_frame: frame + d, curves });
        frame += d;
    }
    out
}

/// The parameter vector of a primitive relative to its start point (6J + 1 numbers).
pub fn relative_params(p: &Primitive) -> Vec<f64> {
    let mut v = Vec::with_capacity(p.curves.len() * 6 + 1);
    for c in &p.curves {
        let o = c.points[0];
        for k in 1..4 {
            v.push(c.points[k][0] - o[0]);
            v.push(c.points[k][1] - o[1]);
        }
    }
    v.push(p.duration() as f64);
    v
}

/// The frames a run of consecutive primitives reconstructs, frame-major (T x J), T = the frames
/// from the first primitive's start to the last one's end (exclusive).
fn reconstruct(prims: &[Primitive]) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for p in prims {
        for t in p.start_frame..p.end_frame {
            out.extend(p.eval(p.u_of(t)));
        }
    }
    out
}

/// Exact DTW ([`pmc_motion::dtw_path`]) between two pose sequences (frame-major, `j` joints each;
/// cost: mean joint distance after removing each sequence's mean pose). Returns for every frame of
/// `a` the mean index of the frames of `b` matched to it on the optimal path.
fn dtw_map(a: &[[f64; 2]], b: &[[f64; 2]], j: usize) -> Vec<f64> {
    let centred = |x: &[[f64; 2]]| -> Vec<[f64; 2]> {
        let t = x.len() / j;
        let mut m = vec![[0.0; 2]; j];
        for f in 0..t {
            for k in 0..j {
                m[k][0] += x[f * j + k][0] / t as f64;
                m[k][1] += x[f * j + k][1] / t as f64;
            }
        }
        x.iter().enumerate().map(|(i, p)| [p[0] - m[i % j][0], p[1] - m[i % j][1]]).collect()
    };
    let (ca, cb) = (centred(a), centred(b));
    let (n, m) = (a.len() / j, b.len() / j);
    let cost = |i: usize, k: usize| -> f64 { (0..j).map(|q| dist(ca[i * j + q], cb[k * j + q])).sum::<f64>() / j as f64 };
    let (mut sum, mut cnt) = (vec![0.0; n], vec![0usize; n]);
    // Reconstructed curves are finite, so a path always exists; without one, map linearly.
    match pmc_motion::dtw_path(n, m, cost) {
        Some((_, path)) => {
            for (i, k) in path {
                sum[i] += k as f64;
                cnt[i] += 1;
            }
        }
        None => {
            for i in 0..n {
                sum[i] = (i * m.saturating_sub(1)) as f64 / n.saturating_sub(1).max(1) as f64;
                cnt[i] = 1;
            }
        }
    }
    sum.iter().zip(&cnt).map(|(s, &c)| s / c as f64).collect()
}

/// The medoid of `occ` (least summed 4-point distance to the others; the first of equals) and the
/// n x n distance matrix (row-major; infinite between occurrences of different shapes).
fn medoid(occ: &[&Occurrence]) -> (usize, Vec<f64>) {
    let n = occ.len();
    let mut dm = vec![0.0; n * n];
    for a in 0..n {
        for b in a + 1..n {
            let d = occurrence_distance(&occ[a].primitives, &occ[b].primitives).unwrap_or(f64::INFINITY);
            dm[a * n + b] = d;
            dm[b * n + a] = d;
        }
    }
    let row = |a: usize| -> f64 { dm[a * n..(a + 1) * n].iter().sum() };
    let m = (0..n).min_by(|&a, &b| row(a).total_cmp(&row(b))).unwrap_or(0);
    (m, dm)
}

/// The occurrences of `occ` ordered by their distance to its medoid (the medoid first), with
/// those distances in the same order.
fn by_distance_to_medoid(occ: &[&Occurrence]) -> (Vec<usize>, Vec<f64>) {
    let n = occ.len();
    let (med, dm) = medoid(occ);
    let row = &dm[med * n..(med + 1) * n];
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| row[a].total_cmp(&row[b]));
    let dist = order.iter().map(|&i| row[i]).collect();
    (order, dist)
}

/// The start pose of an occurrence (its first primitive's u = 0 points, 2J numbers).
fn start_of(o: &Occurrence) -> Vec<f64> {
    o.primitives[0].curves.iter().flat_map(|c| c.points[0]).collect()
}

/// [`Align::Dtw`]: every occurrence (all of length l, at least one) refitted at the medoid's
/// primitive boundaries carried over by DTW. The medoid itself is returned unchanged.
fn align_to_medoid(kept: &[&Occurrence]) -> Vec<Vec<Primitive>> {
    let n = kept.len();
    let l = kept[0].primitives.len();
    let j = kept[0].primitives[0].curves.len();
    if l < 2 || n < 2 {
        return kept.iter().map(|o| o.primitives.clone()).collect();
    }
    let (medoid, _) = medoid(kept);
    let mp = &kept[medoid].primitives;
    let m0 = mp[0].start_frame;
    let mframes = reconstruct(mp);
    let mbounds: Vec<usize> = mp.iter().map(|p| p.start_frame - m0).skip(1).collect();
    kept.iter()
        .enumerate()
        .map(|(i, o)| {
            let t = o.primitives.last().map_or(0, |p| p.end_frame) - o.primitives[0].start_frame;
            if i == medoid || t < l {
                return o.primitives.clone();
            }
            let frames = reconstruct(&o.primitives);
            let map = dtw_map(&mframes, &frames, j);
            let mut bounds = vec![0usize];
            for (q, &b) in mbounds.iter().enumerate() {
                // Strictly increasing, leaving at least one frame for each later primitive.
                let lo = bounds[q] + 1;
                let hi = t - (l - 1 - q);
                bounds.push((map[b].round() as usize).clamp(lo, hi));
            }
            bounds.push(t);
            let s0 = o.primitives[0].start_frame;
            let curves = pmc_primitives::segment::fit_c0(&frames, j, &bounds, None);
            bounds
                .windows(2)
                .zip(curves)
                .map(|(w, curves)| Primitive { start_frame: s0 + w[0], end_frame: s0 + w[1], curves })
                .collect()
        })
        .collect()
}

fn mode(lengths: &BTreeMap<usize, usize>) -> Option<usize> {
    // Ties go to the shorter length (BTreeMap iterates in increasing order; max_by keeps the last max).
    lengths.iter().rev().max_by_key(|(_, &n)| n).map(|(&l, _)| l)
}

impl ConceptLibrary {
    /// Learns a library. `occurrences` are the data D_c, all in `space`; `references` the
    /// annotated single repetitions g_j the similarity filter compares against (an occurrence is
    /// never compared with itself: same source and span). A concept without references skips the
    /// similarity filter (its report says `references: 0`). Lines of movement on the start pose
    /// ([`StartFollow`]) are fitted in the body space only: a per-frame normalised start pose is
    /// stretched to fill its frame, so what varies in it is mostly the stretch, and on RepCount's
    /// suite following it raised FID 2.360 -> 2.430 (docs/results.md).
    pub fn learn(
        occurrences: &[Occurrence],
        references: &[Occurrence],
        layout: Layout,
        fps: f64,
        params: &LearnParams,
        space: ConceptSpace,
        provenance: &str,
    ) -> Result<ConceptLibrary> {
        if !(params.similarity_threshold.is_finite() && params.similarity_threshold > 0.0) {
            return Err(Error::Option(format!("similarity threshold F must be > 0, got {}", params.similarity_threshold)));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::Option(format!("fps must be > 0, got {fps}")));
        }
        let j = layout.num_joints();
        let mut names: Vec<&String> = occurrences.iter().map(|o| &o.concept).collect();
        names.sort();
        names.dedup();
        let mut concepts = Vec::new();
        let mut excluded = Vec::new();
        for name in names {
            let d: Vec<&Occurrence> = occurrences
                .iter()
                .filter(|o| &o.concept == name && !o.primitives.is_empty() && o.primitives.iter().all(|p| p.curves.len() == j))
                .collect();
            let mut rep = ConceptReport { name: name.clone(), found: d.len(), ..ConceptReport::default() };
            rep.source = match (d.iter().any(|o| o.annotated), d.iter().any(|o| !o.annotated)) {
                (true, true) => "annotated+aligned",
                (true, false) => "annotated",
                _ => "aligned",
            }
            .into();
            for o in &d {
                *rep.lengths.entry(o.primitives.len()).or_insert(0) += 1;
            }
            let Some(l_star) = mode(&rep.lengths) else {
                excluded.push(rep);
                continue;
            };
            rep.length = l_star;
            let all_starts: Vec<Vec<f64>> = d.iter().map(|o| start_of(o)).collect();
            // Which occurrence each of those poses is (for `StartPoses::Nearest`).
            let all_keys: Vec<(&str, (usize, usize))> = d.iter().map(|o| (o.source.as_str(), o.frames)).collect();
            let d1: Vec<&Occurrence> = d.into_iter().filter(|o| o.primitives.len() == l_star).collect();
            rep.after_length = d1.len();
            let refs: Vec<&Occurrence> = references
                .iter()
                .filter(|g| &g.concept == name && g.primitives.len() == l_star)
                .collect();
            rep.references = refs.len();
            let mut scored: Vec<(f64, &Occurrence)> = d1
                .into_iter()
                .map(|o| {
                    let m = refs
                        .iter()
                        .filter(|g| !(g.source == o.source && g.frames == o.frames))
                        .filter_map(|g| occurrence_distance(&o.primitives, &g.primitives))
                        .fold(f64::INFINITY, f64::min);
                    (m, o)
                })
                .collect();
            let mut mins: Vec<f64> = scored.iter().map(|x| x.0).filter(|m| m.is_finite()).collect();
            mins.sort_by(|a, b| a.total_cmp(b));
            rep.median_min_distance = mins.get(mins.len() / 2).copied();
            // An occurrence with no other reference to compare with (infinite distance) is kept.
            let pass = |m: f64| !m.is_finite() || m <= params.similarity_threshold;
            let n_pass = scored.iter().filter(|x| pass(x.0)).count();
            rep.within_threshold = n_pass;
            let mut extra_groups: Vec<Vec<&Occurrence>> = Vec::new();
            let kept: Vec<&Occurrence> = if n_pass >= params.min_kept || scored.len() <= n_pass {
                scored.into_iter().filter(|x| pass(x.0)).map(|x| x.1).collect()
            } else if params.fallback == Fallback::Medoid {
                // The medoid (least summed distance to the others) and its nearest neighbours: one
                // coherent group (one camera view, one style), so per-index means stay in phase.
                let occ: Vec<&Occurrence> = scored.iter().map(|x| x.1).collect();
                // At most the closer half of them: with few occurrences, keeping them all would
                // not filter at all.
                let size = |n: usize| params.min_kept.min(n.div_ceil(2));
                let (order, dist) = by_distance_to_medoid(&occ);
                let k = size(occ.len()).max(1);
                rep.relaxed_threshold = Some(dist[k - 1]);
                // Further groups: the medoid group of what is left, as many times as asked.
                let mut rest: Vec<&Occurrence> = order[k..].iter().map(|&i| occ[i]).collect();
                while extra_groups.len() + 1 < params.groups && size(rest.len()) >= 3 {
                    let k2 = size(rest.len());
                    let (o2, _) = by_distance_to_medoid(&rest);
                    extra_groups.push(o2[..k2].iter().map(|&i| rest[i]).collect());
                    rest = o2[k2..].iter().map(|&i| rest[i]).collect();
                }
                order.into_iter().take(k).map(|i| occ[i]).collect()
            } else {
                scored.sort_by(|a, b| a.0.total_cmp(&b.0));
                let n = params.min_kept.min(scored.len());
                rep.relaxed_threshold = Some(scored[n - 1].0);
                scored.into_iter().take(n).map(|x| x.1).collect()
            };
            rep.after_similarity = kept.len();
            if kept.is_empty() {
                excluded.push(rep);
                continue;
            }
            // One group's (aligned) occurrences, and its model: every start pose, the start-pose
            // Gaussian and the per-index Gaussians.
            let fit = |grp: &[&Occurrence]| -> Result<(Vec<Occurrence>, ConceptMode)> {
                let aligned: Vec<Vec<Primitive>> = match params.align {
                    Align::None => grp.iter().map(|o| o.primitives.clone()).collect(),
                    Align::Dtw => align_to_medoid(grp),
                };
                let occ: Vec<Occurrence> =
                    grp.iter().zip(aligned).map(|(o, primitives)| Occurrence { primitives, ..(*o).clone() }).collect();
                let starts: Vec<Vec<f64>> = occ.iter().map(start_of).collect();
                let start_pose = Gaussian::fit(&starts).ok_or_else(|| Error::Learn(format!("{name}: no start poses")))?;
                // Per primitive index, every occurrence's parameters.
                let per_index: Vec<Vec<Vec<f64>>> =
                    (0..l_star).map(|l| occ.iter().map(|o| relative_params(&o.primitives[l])).collect()).collect();
                let primitives = per_index
                    .iter()
                    .enumerate()
                    .map(|(l, samples)| Gaussian::fit(samples).ok_or_else(|| Error::Learn(format!("{name}: primitive {l}"))))
                    .collect::<Result<Vec<Gaussian>>>()?;
                let follow = if params.start_poses == StartPoses::None || space != ConceptSpace::Body {
                    None
                } else {
                    StartFollow::fit(&starts, &start_pose.mean, &per_index)
                };
                Ok((occ, ConceptMode { occurrences: grp.len(), start_pose, start_poses: starts, primitives, follow, length: None, view: None }))
            };
            let (kept, mut first) = fit(&kept)?;
            let mut modes = Vec::with_capacity(extra_groups.len());
            for grp in &extra_groups {
                let mut m = fit(grp)?.1;
                if params.start_poses == StartPoses::None {
                    m.start_poses.clear();
                }
                modes.push(m);
            }
            if params.start_poses == StartPoses::Nearest {
                let grouped: std::collections::HashSet<(&str, (usize, usize))> =
                    kept.iter().chain(extra_groups.iter().flatten().copied()).map(|o| (o.source.as_str(), o.frames)).collect();
                for (start, key) in all_starts.iter().zip(&all_keys) {
                    if grouped.contains(key) {
                        continue;
                    }
                    // The group with the nearest mean start pose (the first of equals).
                    let sq = |g: &Gaussian| g.mean.iter().zip(start).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
                    let nearest = std::iter::once(&first.start_pose)
                        .chain(modes.iter().map(|m| &m.start_pose))
                        .map(sq)
                        .enumerate()
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map_or(0, |(g, _)| g);
                    match nearest {
                        0 => first.start_poses.push(start.clone()),
                        g => modes[g - 1].start_poses.push(start.clone()),
                    }
                }
            }
            rep.group_sizes = modes.iter().map(|m| m.occurrences).collect();
            let mut model = ConceptModel {
                name: name.clone(),
                length: l_star,
                start_pose: first.start_pose,
                start_poses: match params.start_poses {
                    StartPoses::Kept | StartPoses::Nearest => first.start_poses,
                    StartPoses::All => all_starts,
                    StartPoses::None => Vec::new(),
                },
                primitives: first.primitives,
                follow: first.follow,
                report: rep,
                modes,
                space,
                view: None,
            };
            let occ_ext = kept.iter().map(|o| extent(&o.primitives)).sum::<f64>() / kept.len() as f64;
            model.report.amplitude_ratio = (occ_ext > 1e-9).then(|| extent(&mean_repetition(&model)) / occ_ext);
            concepts.push(model);
        }
        if concepts.is_empty() {
            return Err(Error::Learn("no concept has any occurrence left after filtering".into()));
        }
        let lib = ConceptLibrary {
            format: FORMAT.into(),
            layout,
            fps,
            provenance: provenance.into(),
            params: params.clone(),
            concepts,
            excluded,
        };
        lib.validate()?;
        Ok(lib)
    }

    /// The left-right mirror of the library (x -> 512 - x on the canonical canvas, every left
    /// joint swapped with its right twin): what a library learnt from right-facing occurrences
    /// becomes for a left-facing sequence (editing keeps the input's facing).
    pub fn mirrored(&self) -> ConceptLibrary {
        let twin: Vec<usize> = self.layout.mirror_twins();
        let j = twin.len();
        let mut out = self.clone();
        for c in &mut out.concepts {
            let flip = |g: &Gaussian, per: usize, x_abs: bool| -> Gaussian {
                let mut m = g.clone();
                for jj in 0..j {
                    let src = twin[jj];
                    for k in 0..per {
                        let (a, b) = (jj * per + k, src * per + k);
                        m.mean[a] = g.mean[b];
                        m.var[a] = g.var[b];
                        if k % 2 == 0 {
                            m.mean[a] = if x_abs { 512.0 - g.mean[b] } else { -g.mean[b] };
                        }
                    }
                }
                m
            };
            let flip_poses = |poses: &mut Vec<Vec<f64>>| {
                for p in poses {
                    let src = p.clone();
                    for (jj, &t) in twin.iter().enumerate() {
                        p[2 * jj] = 512.0 - src[2 * t];
                        p[2 * jj + 1] = src[2 * t + 1];
                    }
                }
            };
            c.start_pose = flip(&c.start_pose, 2, true);
            flip_poses(&mut c.start_poses);
            c.primitives = c.primitives.iter().map(|g| flip(g, 6, false)).collect();
            // A direction or a slope mirrors as a displacement: x negated, twins swapped.
            let flip_vec = |v: &Vec<f64>, per: usize| -> Vec<f64> {
                flip(&Gaussian { mean: v.clone(), var: vec![0.0; v.len()] }, per, false).mean
            };
            let flip_follow = |f: &mut Option<StartFollow>| {
                if let Some(f) = f {
                    f.basis = f.basis.iter().map(|u| flip_vec(u, 2)).collect();
                    f.slope = f.slope.iter().map(|s| s.iter().map(|v| flip_vec(v, 6)).collect()).collect();
                }
            };
            flip_follow(&mut c.follow);
            for m in &mut c.modes {
                m.start_pose = flip(&m.start_pose, 2, true);
                flip_poses(&mut m.start_poses);
                m.primitives = m.primitives.iter().map(|g| flip(g, 6, false)).collect();
                flip_follow(&mut m.follow);
            }
        }
        out
    }

    /// Concept names, in library order.
    pub fn names(&self) -> Vec<String> {
        self.concepts.iter().map(|c| c.name.clone()).collect()
    }

    /// The model of a concept; the error lists the known ones.
    pub fn get(&self, name: &str) -> Result<&ConceptModel> {
        self.concepts
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| Error::Program(format!("unknown concept '{name}' (known: {})", self.names().join(", "))))
    }

    /// Checks every invariant (run on load).
    pub fn validate(&self) -> Result<()> {
        if self.format != FORMAT {
            return Err(Error::Library(format!("format '{}' is not '{FORMAT}'", self.format)));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(Error::Library(format!("fps must be > 0, got {}", self.fps)));
        }
        if self.concepts.is_empty() {
            return Err(Error::Library("no concepts".into()));
        }
        let j = self.layout.num_joints();
        for (i, c) in self.concepts.iter().enumerate() {
            if c.name.is_empty() || !c.name.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-') {
                return Err(Error::Library(format!("concept {i}: bad name '{}'", c.name)));
            }
            if self.concepts[..i].iter().any(|o| o.name == c.name) {
                return Err(Error::Library(format!("concept '{}' appears twice", c.name)));
            }
            if c.modes.iter().any(|m| m.occurrences == 0) {
                return Err(Error::Library(format!("concept '{}': a group of 0 occurrences", c.name)));
            }
            for mi in 0..=c.modes.len() {
                let Some(m) = c.mode(mi) else { break };
                let name = if mi == 0 { c.name.clone() } else { format!("{} (group {})", c.name, mi + 1) };
                if m.length == 0 || m.primitives.len() != m.length {
                    return Err(Error::Library(format!(
                        "concept '{name}': length {} but {} primitive models",
                        m.length,
                        m.primitives.len()
                    )));
                }
                m.start_pose.validate(2 * j, &format!("concept '{name}' start pose"))?;
                if let Some(k) = m.start_poses.iter().position(|p| p.len() != 2 * j || p.iter().any(|v| !v.is_finite())) {
                    return Err(Error::Library(format!(
                        "concept '{name}' real start pose {k}: {} numbers or a non-finite one, expected {} finite",
                        m.start_poses[k].len(),
                        2 * j
                    )));
                }
                if let Some(f) = &m.follow {
                    f.validate(2 * j, m.length, 6 * j + 1, &format!("concept '{name}' start follow"))?;
                }
                for (l, g) in m.primitives.iter().enumerate() {
                    g.validate(6 * j + 1, &format!("concept '{name}' primitive {l}"))?;
                    if g.mean[6 * j] < 1.0 {
                        return Err(Error::Library(format!("concept '{name}' primitive {l}: mean duration < 1 frame")));
                    }
                }
            }
        }
        Ok(())
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Parses and validates a library.
    pub fn from_json(s: &str) -> Result<ConceptLibrary> {
        let lib: ConceptLibrary = serde_json::from_str(s).map_err(|e| Error::Library(format!("bad JSON: {e}")))?;
        lib.validate()?;
        Ok(lib)
    }

    /// Reads a library file.
    pub fn load(path: &std::path::Path) -> Result<ConceptLibrary> {
        let s = std::fs::read_to_string(path).map_err(|e| Error::Library(format!("{}: {e}", path.display())))?;
        ConceptLibrary::from_json(&s).map_err(|e| Error::Library(format!("{}: {e}", path.display())))
    }

    /// A per-concept table: found / after length / after similarity / l*_c.
    pub fn report_table(&self) -> String {
        let mut s = format!(
            "{:<16} {:>6} {:>9} {:>6} {:>9} {:>9} {:>5} {:>9} {:>5}  source / note (F = {})\n",
            "concept", "found", "len-kept", "refs", "within-F", "sim-kept", "l*_c", "med-dist", "amp", self.params.similarity_threshold
        );
        let rows = self.concepts.iter().map(|c| (&c.report, Some(c.space))).chain(self.excluded.iter().map(|r| (r, None)));
        for (r, space) in rows {
            let included = space.is_some();
            let mut note = r.source.clone();
            if space == Some(ConceptSpace::Body) {
                note.push_str(" (real bodies)");
            }
            if let Some(t) = r.relaxed_threshold {
                let how = match self.params.fallback {
                    Fallback::Nearest => "the nearest to a reference",
                    Fallback::Medoid => "the medoid and its nearest",
                };
                note.push_str(&format!("; fewer than {} within F: kept {how} (up to {t:.1})", self.params.min_kept));
            }
            if !r.group_sizes.is_empty() {
                let sizes: Vec<String> = r.group_sizes.iter().map(|n| n.to_string()).collect();
                note.push_str(&format!("; further groups of {}", sizes.join(", ")));
            }
            if !included {
                note.push_str("; EXCLUDED (nothing left)");
            }
            s.push_str(&format!(
                "{:<16} {:>6} {:>9} {:>6} {:>9} {:>9} {:>5} {:>9} {:>5}  {}\n",
                r.name,
                r.found,
                r.after_length,
                r.references,
                r.within_threshold,
                r.after_similarity,
                r.length,
                r.median_min_distance.map(|d| format!("{d:.1}")).unwrap_or_else(|| "-".into()),
                r.amplitude_ratio.map(|d| format!("{d:.2}")).unwrap_or_else(|| "-".into()),
                note
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prim(a: usize, b: usize, dx: f64, j: usize) -> Primitive {
        Primitive {
            start_frame: a,
            end_frame: b,
            curves: (0..j).map(|k| CubicBezier::line([k as f64, 0.0], [k as f64 + dx, 0.0])).collect(),
        }
    }

    #[test]
    fn spans_take_primitives_by_majority_overlap() {
        let j = 13;
        let prog = ConcreteProgram {
            name: "s".into(),
            layout: Layout::Common13,
            fps: None,
            num_frames: 30,
            primitives: vec![prim(0, 10, 1.0, j), prim(10, 20, 1.0, j), prim(20, 30, 1.0, j)],
            reconstruction_error: f64::NAN,
        };
        let o = occurrences_from_spans(&prog, &[(4, 24, "a".into()), (29, 30, "b".into())], true);
        assert_eq!(o.len(), 1);
        assert_eq!(o[0].primitives.len(), 2); // [0,10) overlaps 6 > 5, [10,20) 10, [20,30) only 4
        assert_eq!(o[0].primitives[0].start_frame, 0);
    }

    #[test]
    fn filters_and_fit() {
        let j = 13;
        let mk = |src: &str, n: usize, dx: f64| Occurrence {
            concept: "c".into(),
            source: src.into(),
            frames: (0, 10 * n),
            primitives: (0..n).map(|i| prim(10 * i, 10 * i + 10, dx, j)).collect(),
            annotated: true,
        };
        let occ = vec![mk("a", 2, 1.0), mk("b", 2, 2.0), mk("c", 2, 100.0), mk("d", 3, 1.0)];
        let p = LearnParams { min_kept: 1, ..LearnParams::default() };
        let lib = ConceptLibrary::learn(&occ, &occ, Layout::Common13, 30.0, &p, ConceptSpace::Normalised, "t").unwrap();
        let c = lib.get("c").unwrap();
        let r = &c.report;
        assert_eq!((r.found, r.length, r.after_length, r.references, r.after_similarity), (4, 2, 3, 3, 2));
        // Mean displacement P3 - P0 of joint 0 is the mean of 1 and 2.
        assert!((c.primitives[0].mean[4] - 1.5).abs() < 1e-12);
        assert!((c.primitives[0].var[4] - 0.25).abs() < 1e-12);
        assert_eq!(c.primitives[0].mean[6 * j], 10.0);
        let back = ConceptLibrary::from_json(&lib.to_json()).unwrap();
        assert_eq!(back, lib);
        assert!(lib.get("nope").unwrap_err().to_string().contains("known: c"));
        // With min_kept 3 the nearest three are kept and the report says how far the last was.
        let p = LearnParams { min_kept: 3, fallback: Fallback::Nearest, ..LearnParams::default() };
        let lib = ConceptLibrary::learn(&occ, &occ, Layout::Common13, 30.0, &p, ConceptSpace::Normalised, "t").unwrap();
        let r = &lib.get("c").unwrap().report;
        assert_eq!(r.after_similarity, 3);
        assert!(r.relaxed_threshold.unwrap() > 8.0);
        // The medoid fallback keeps the medoid and its nearest, at most the closer half: the
        // outlier (dx = 100) is left out even though min_kept asks for 3.
        let p = LearnParams { min_kept: 3, fallback: Fallback::Medoid, ..LearnParams::default() };
        let lib = ConceptLibrary::learn(&occ, &occ, Layout::Common13, 30.0, &p, ConceptSpace::Normalised, "t").unwrap();
        let c = lib.get("c").unwrap();
        assert_eq!((c.report.within_threshold, c.report.after_similarity), (2, 2));
        assert!((c.primitives[0].mean[4] - 1.5).abs() < 1e-12);
        assert!(c.report.amplitude_ratio.unwrap() > 0.99);
    }

    #[test]
    fn dtw_alignment_brings_primitives_into_phase() {
        // One movement (every joint: out along x, up along y, back) cut at different boundaries in
        // two occurrences; a third is the same movement played 1.5x slower.
        let j = 13;
        let path = |u: f64| -> [f64; 2] {
            let a = std::f64::consts::TAU * u;
            [50.0 * (1.0 - a.cos()), 30.0 * a.sin()]
        };
        let mk = |src: &str, len: usize, bounds: &[usize]| -> Occurrence {
            let xy: Vec<[f64; 2]> =
                (0..len).flat_map(|t| (0..j).map(move |k| { let p = path(t as f64 / len as f64); [p[0] + k as f64, p[1]] })).collect();
            let curves = pmc_primitives::segment::fit_c0(&xy, j, bounds, None);
            Occurrence {
                concept: "c".into(),
                source: src.into(),
                frames: (100, 100 + len),
                primitives: bounds
                    .windows(2)
                    .zip(curves)
                    .map(|(w, curves)| Primitive { start_frame: 100 + w[0], end_frame: 100 + w[1], curves })
                    .collect(),
                annotated: true,
            }
        };
        let occ = vec![mk("a", 30, &[0, 10, 20, 30]), mk("b", 30, &[0, 14, 20, 30]), mk("c", 45, &[0, 9, 33, 45])];
        let learn = |align| {
            let p = LearnParams { min_kept: 0, align, ..LearnParams::default() };
            ConceptLibrary::learn(&occ, &[], Layout::Common13, 30.0, &p, ConceptSpace::Normalised, "t").unwrap()
        };
        let plain = learn(Align::None);
        let aligned = learn(Align::Dtw);
        let dur_var = |lib: &ConceptLibrary| lib.concepts[0].primitives.iter().map(|g| g.var[6 * j]).sum::<f64>();
        let end_var = |lib: &ConceptLibrary| lib.concepts[0].primitives.iter().map(|g| g.var[4] + g.var[5]).sum::<f64>();
        // Carried over by DTW, the boundaries fall at the same fraction of each occurrence: the
        // relative durations agree and primitive l ends at the same point of the path in all three.
        assert!(end_var(&aligned) < 0.1 * end_var(&plain), "{} vs {}", end_var(&aligned), end_var(&plain));
        let c = &aligned.concepts[0];
        let fr: Vec<f64> = c.primitives.iter().map(|g| g.mean[6 * j]).collect();
        assert!(dur_var(&aligned) > 0.0 && fr.iter().all(|d| *d >= 1.0));
        assert!(c.report.amplitude_ratio.unwrap() >= plain.concepts[0].report.amplitude_ratio.unwrap() - 1e-9);
        // Deterministic, and the default is the supplementary's (no alignment).
        assert_eq!(learn(Align::Dtw), aligned);
        assert_eq!(LearnParams::default().align, Align::None);
        // A library file written before the option reads as no alignment.
        let mut v: serde_json::Value = serde_json::from_str(&plain.to_json()).unwrap();
        v["params"].as_object_mut().unwrap().remove("align");
        assert_eq!(ConceptLibrary::from_json(&v.to_string()).unwrap().params.align, Align::None);
    }

    #[test]
    fn corrupt_library_is_an_error() {
        assert!(ConceptLibrary::from_json("{").is_err());
        assert!(ConceptLibrary::from_json("{}").is_err());
        let j = 13;
        let occ = vec![Occurrence {
            concept: "c".into(),
            source: "a".into(),
            frames: (0, 10),
            primitives: vec![prim(0, 10, 1.0, j)],
            annotated: true,
        }];
        let lib = ConceptLibrary::learn(&occ, &[], Layout::Common13, 30.0, &LearnParams::default(), ConceptSpace::Normalised, "t").unwrap();
        let mut bad = lib.clone();
        bad.concepts[0].primitives[0].var[0] = -1.0;
        let e = ConceptLibrary::from_json(&serde_json::to_string(&bad).unwrap()).unwrap_err().to_string();
        assert!(e.contains("variance"), "{e}");
        let mut bad = lib.clone();
        bad.concepts[0].length = 2;
        assert!(ConceptLibrary::from_json(&serde_json::to_string(&bad).unwrap()).is_err());
        let mut bad = lib.clone();
        bad.concepts[0].start_pose.mean.pop();
        assert!(ConceptLibrary::from_json(&serde_json::to_string(&bad).unwrap()).is_err());
        // A start follow of the wrong shape or with a non-finite slope.
        let follow = StartFollow { basis: vec![vec![0.0; 2 * j]], lo: vec![-1.0], hi: vec![1.0], slope: vec![vec![vec![0.0; 6 * j + 1]]] };
        let mut ok = lib.clone();
        ok.concepts[0].follow = Some(follow.clone());
        ConceptLibrary::from_json(&serde_json::to_string(&ok).unwrap()).unwrap();
        for damage in [0, 1, 2] {
            let mut f = follow.clone();
            match damage {
                0 => f.slope[0][0][3] = f64::NAN,
                1 => f.basis[0].pop().map(|_| ()).unwrap(),
                _ => f.lo[0] = 2.0,
            }
            let mut bad = lib.clone();
            bad.concepts[0].follow = Some(f);
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.contains("start follow"), "{e}");
        }
    }

    /// Twelve start poses of two joints, joint 0's x spread over 44 units; the primitive moves
    /// joint 0 right by 10 units plus half the start's offset from the mean.
    fn following() -> (Vec<Vec<f64>>, Vec<f64>, Vec<Vec<Vec<f64>>>) {
        let starts: Vec<Vec<f64>> =
            (0..12).map(|i| vec![100.0 + 4.0 * i as f64, 50.0, 120.0 + ((i * 7) % 5) as f64 * 0.1, 80.0]).collect();
        let mean: Vec<f64> = (0..4).map(|q| starts.iter().map(|s| s[q]).sum::<f64>() / 12.0).collect();
        let params = vec![starts
            .iter()
            .map(|s| {
                let mut p = vec![0.0; 13];
                p[4] = 10.0 + 0.5 * (s[0] - mean[0]);
                p[12] = 20.0;
                p
            })
            .collect()];
        (starts, mean, params)
    }

    #[test]
    fn movement_follows_the_start_pose_without_extrapolating() {
        let (starts, mean, params) = following();
        let f = StartFollow::fit(&starts, &mean, &params).expect("a line");
        let pose = |s: &[f64]| -> Vec<[f64; 2]> { s.chunks_exact(2).map(|p| [p[0], p[1]]).collect() };
        for s in &starts {
            let shift = f.shift(&mean, &pose(s), 0);
            assert!((shift[4] - 0.5 * (s[0] - mean[0])).abs() < 1e-6, "{shift:?}");
            assert!(shift.iter().enumerate().all(|(q, v)| q == 4 || v.abs() < 1e-6), "{shift:?}");
        }
        // At the mean start pose the line gives the Gaussians' means; far beyond the fitted
        // starts it moves as the farthest of them did.
        assert!(f.shift(&mean, &pose(&mean), 0).iter().all(|v| v.abs() < 1e-9));
        let mut far = starts[11].clone();
        far[0] += 500.0;
        let edge = 0.5 * (starts[11][0] - mean[0]);
        assert!((f.shift(&mean, &pose(&far), 0)[4] - edge).abs() < 0.5, "{:?}", f.shift(&mean, &pose(&far), 0));
        // Too few occurrences, or start poses that do not vary: no line.
        assert!(StartFollow::fit(&starts[..7], &mean, &[params[0][..7].to_vec()]).is_none());
        let same = vec![mean.clone(); 12];
        assert!(StartFollow::fit(&same, &mean, &params).is_none());
        // Deterministic.
        assert_eq!(StartFollow::fit(&starts, &mean, &params), Some(f));
    }

    #[test]
    fn a_mirrored_follow_moves_as_the_mirror_image() {
        let j = 13;
        let wave = |i: usize, q: usize| ((i * 31 + q * 17) % 23) as f64 - 11.0;
        let starts: Vec<Vec<f64>> = (0..12).map(|i| (0..2 * j).map(|q| 200.0 + 3.0 * wave(i, q)).collect()).collect();
        let params: Vec<Vec<f64>> = (0..12)
            .map(|i| (0..6 * j + 1).map(|q| if q == 6 * j { 20.0 + wave(i, q).abs() } else { wave(i, q) + 0.3 * starts[i][q % (2 * j)] }).collect())
            .collect();
        let start_pose = Gaussian::fit(&starts).unwrap();
        let follow = StartFollow::fit(&starts, &start_pose.mean, &[params.clone()]).expect("a line");
        let concept = ConceptModel {
            name: "c".into(),
            length: 1,
            start_pose,
            start_poses: starts.clone(),
            primitives: vec![Gaussian::fit(&params).unwrap()],
            follow: Some(follow),
            report: ConceptReport::default(),
            modes: Vec::new(),
            space: ConceptSpace::Body,
            view: None,
        };
        let lib = ConceptLibrary {
            format: FORMAT.into(),
            layout: Layout::Common13,
            fps: 30.0,
            provenance: String::new(),
            params: LearnParams::default(),
            concepts: vec![concept],
            excluded: Vec::new(),
        };
        lib.validate().unwrap();
        let m = lib.mirrored();
        m.validate().unwrap();
        assert_eq!(m.mirrored().concepts[0].follow, lib.concepts[0].follow, "mirroring twice is the identity");
        let twin = Layout::Common13.mirror_twins();
        let (a, b) = (&lib.concepts[0], &m.concepts[0]);
        let (fa, fb) = (a.follow.as_ref().unwrap(), b.follow.as_ref().unwrap());
        let pose = |s: &[f64]| -> Vec<[f64; 2]> { s.chunks_exact(2).map(|p| [p[0], p[1]]).collect() };
        for s in &starts[..3] {
            let shift = fa.shift(&a.start_pose.mean, &pose(s), 0);
            let ms: Vec<[f64; 2]> = (0..j).map(|jj| [512.0 - s[2 * twin[jj]], s[2 * twin[jj] + 1]]).collect();
            let mshift = fb.shift(&b.start_pose.mean, &ms, 0);
            for jj in 0..j {
                for k in 0..6 {
                    let want = if k % 2 == 0 { -shift[twin[jj] * 6 + k] } else { shift[twin[jj] * 6 + k] };
                    assert!((mshift[jj * 6 + k] - want).abs() < 1e-6, "joint {jj} k {k}: {} vs {want}", mshift[jj * 6 + k]);
                }
            }
            assert!((mshift[6 * j] - shift[6 * j]).abs() < 1e-6);
        }
    }
}
