//! The two baselines of the evaluation, fitted on the same training repetitions as the concept
//! library:
//! * [`NearestCopy`]: returns the training repetition nearest to a query motion (what memorising
//!   scores);
//! * [`WholeRepGaussian`]: no primitives: every training repetition resampled to a fixed number of
//!   frames, one Gaussian per dimension (frame x joint x axis) over them, sampled as
//!   N(mu, cov_f sigma^2) and resampled to a duration drawn from N(mu_d, cov_f sigma_d^2). Its
//!   `real`-start variant, the counterpart of PMC's [`pmc_concepts::StartPose::Real`], models every
//!   frame relative to the repetition's first frame instead and adds the result to the first frame
//!   of a random training repetition of the class.

use crate::data::{renormalise_poses, resample, Repetition};
use crate::metrics::Poses;
use crate::{Error, Result};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

fn flat(p: &Poses) -> Vec<f64> {
    p.iter().flat_map(|f| f.iter().flat_map(|q| [q[0], q[1]])).collect()
}

fn unflat(x: &[f64], joints: usize) -> Poses {
    x.chunks_exact(joints * 2).map(|f| f.chunks_exact(2).map(|q| [q[0], q[1]]).collect()).collect()
}

/// Nearest training repetition of the same class, by mean joint L2 distance after resampling both
/// to `len` frames (the query is per-frame normalised first, as every generated motion is).
pub struct NearestCopy {
    len: usize,
    per_class: Vec<Vec<(Vec<f64>, Poses)>>,
}

impl NearestCopy {
    pub fn fit(train: &[Repetition], classes: usize, len: usize) -> Result<NearestCopy> {
        if len < 2 {
            return Err(Error::Input("nearest copy: len must be >= 2".into()));
        }
        let mut per_class: Vec<Vec<(Vec<f64>, Poses)>> = vec![Vec::new(); classes];
        for r in train {
            if r.class < classes {
                per_class[r.class].push((flat(&resample(&r.poses, len)?), r.poses.clone()));
            }
        }
        Ok(NearestCopy { len, per_class })
    }

    /// The nearest training repetition (its own frames) to `query`; `None` when the class has no
    /// training repetition.
    pub fn nearest(&self, class: usize, query: &Poses) -> Result<Option<&Poses>> {
        self.nearest_as(class, query, true)
    }

    /// [`NearestCopy::nearest`], the query per-frame normalised first only where `renormalise`
    /// (false for body-space repetitions, which are compared as they are).
    pub fn nearest_as(&self, class: usize, query: &Poses, renormalise: bool) -> Result<Option<&Poses>> {
        let Some(pool) = self.per_class.get(class) else { return Ok(None) };
        let q = if renormalise { renormalise_poses(query) } else { query.clone() };
        let q = flat(&resample(&q, self.len)?);
        let mut best: Option<(f64, &Poses)> = None;
        for (x, p) in pool {
            if x.len() != q.len() {
                continue;
            }
            let d: f64 = x.chunks_exact(2).zip(q.chunks_exact(2)).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).sum();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, p));
            }
        }
        Ok(best.map(|(_, p)| p))
    }
}

/// Per-class per-dimension Gaussians over fixed-length resampled repetitions, plus a duration
/// Gaussian.
pub struct WholeRepGaussian {
    pub len: usize,
    pub joints: usize,
    /// Per class: (mean, variance) of the flattened resampled repetition, and of its duration.
    pub per_class: Vec<Option<(Vec<f64>, Vec<f64>, f64, f64)>>,
    /// Per class: the model relative to the first frame.
    pub relative: Vec<Option<RelativeModel>>,
}

/// A class's whole-repetition Gaussian relative to the repetition's first frame.
pub struct RelativeModel {
    /// Mean and variance of the flattened resampled repetition minus its first frame (tiled).
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    /// The first frames of the class's training repetitions (flattened).
    pub firsts: Vec<Vec<f64>>,
}

/// Per-dimension mean and unbiased variance (n >= 2).
fn mean_var(xs: &[&[f64]]) -> (Vec<f64>, Vec<f64>) {
    let n = xs.len() as f64;
    let d = xs[0].len();
    let mut m = vec![0.0; d];
    for x in xs {
        m.iter_mut().zip(x.iter()).for_each(|(a, b)| *a += b / n);
    }
    let mut v = vec![0.0; d];
    for x in xs {
        v.iter_mut().zip(x.iter().zip(&m)).for_each(|(a, (b, mu))| *a += (b - mu).powi(2) / (n - 1.0));
    }
    (m, v)
}

impl WholeRepGaussian {
    pub fn fit(train: &[Repetition], classes: usize, joints: usize, len: usize) -> Result<WholeRepGaussian> {
        if len < 2 {
            return Err(Error::Input("whole-repetition Gaussian: len must be >= 2".into()));
        }
        let mut per_class = Vec::with_capacity(classes);
        let mut relative = Vec::with_capacity(classes);
        for c in 0..classes {
            let xs: Vec<(Vec<f64>, f64)> = train
                .iter()
                .filter(|r| r.class == c && r.poses.iter().all(|f| f.len() == joints))
                .map(|r| Ok((flat(&resample(&r.poses, len)?), r.poses.len() as f64)))
                .collect::<Result<_>>()?;
            if xs.len() < 2 {
                per_class.push(None);
                relative.push(None);
                continue;
            }
            let n = xs.len() as f64;
            let (m, v) = mean_var(&xs.iter().map(|(x, _)| x.as_slice()).collect::<Vec<_>>());
            let dm = xs.iter().map(|(_, t)| t).sum::<f64>() / n;
            let dv = xs.iter().map(|(_, t)| (t - dm).powi(2)).sum::<f64>() / (n - 1.0);
            per_class.push(Some((m, v, dm, dv)));
            let f = 2 * joints;
            let firsts: Vec<Vec<f64>> = xs.iter().map(|(x, _)| x[..f].to_vec()).collect();
            let rel: Vec<Vec<f64>> = xs.iter().map(|(x, _)| x.iter().enumerate().map(|(i, v)| v - x[i % f]).collect()).collect();
            let (rm, rv) = mean_var(&rel.iter().map(|x| x.as_slice()).collect::<Vec<_>>());
            relative.push(Some(RelativeModel { mean: rm, var: rv, firsts }));
        }
        Ok(WholeRepGaussian { len, joints, per_class, relative })
    }

    /// The sampled duration (frames, >= 2) and the sample at that duration. `frames` overrides the
    /// sampled duration (controlled synthesis follows the real timing).
    /// With `real_start`, the relative model added to the first frame of a random training
    /// repetition of the class.
    pub fn sample(&self, class: usize, cov_f: f64, real_start: bool, frames: Option<usize>, rng: &mut impl Rng) -> Result<Poses> {
        let (Some(Some((m, v, dm, dv))), Some(Some(RelativeModel { mean: rm, var: rv, firsts }))) = (self.per_class.get(class), self.relative.get(class)) else {
            return Err(Error::Input(format!("whole-repetition Gaussian: no model for class {class}")));
        };
        let z = |rng: &mut dyn rand::RngCore| -> f64 { <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng) };
        let x: Vec<f64> = if real_start {
            let first = &firsts[rng.random_range(0..firsts.len())];
            let f = first.len();
            rm.iter().zip(rv).enumerate().map(|(i, (mu, var))| first[i % f] + mu + (cov_f * var).sqrt() * z(rng)).collect()
        } else {
            m.iter().zip(v).map(|(mu, var)| mu + (cov_f * var).sqrt() * z(rng)).collect()
        };
        let dur_sampled = dm + (cov_f * dv).sqrt() * z(rng);
        let dur = frames.unwrap_or_else(|| dur_sampled.round().clamp(2.0, 10_000.0) as usize).max(1);
        resample(&unflat(&x, self.joints), dur)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn rep(class: usize, x: f64, n: usize) -> Repetition {
        let poses: Poses = (0..n).map(|t| vec![[x + t as f64, 0.0], [x, 10.0]]).collect();
        Repetition { video: 0, class, start: 0, end: n, poses }
    }

    #[test]
    fn gaussian_mean_and_zero_cov_sample() {
        let train = vec![rep(0, 0.0, 10), rep(0, 2.0, 20), rep(1, 5.0, 8)];
        let g = WholeRepGaussian::fit(&train, 2, 2, 5).unwrap();
        assert!(g.per_class[1].is_none());
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        // cov_f = 0 gives the mean repetition at the mean duration (15 frames).
        let s = g.sample(0, 0.0, false, None, &mut rng).unwrap();
        assert_eq!(s.len(), 15);
        assert!((s[0][0][0] - 1.0).abs() < 1e-12 && (s[0][1][1] - 10.0).abs() < 1e-12);
        assert_eq!(g.sample(0, 1.0, false, Some(7), &mut rng).unwrap().len(), 7);
        assert!(g.sample(1, 1.0, false, None, &mut rng).is_err());
        assert!(g.sample(1, 1.0, true, None, &mut rng).is_err());
        // Real start, cov_f = 0: a training repetition's first frame plus the mean motion
        // relative to the first frame (both repetitions move joint 0 by t along x).
        for _ in 0..8 {
            let s = g.sample(0, 0.0, true, Some(5), &mut rng).unwrap();
            let x0 = s[0][0][0];
            assert!(x0.abs() < 1e-12 || (x0 - 2.0).abs() < 1e-12, "first frame {x0} is no training first frame");
            // Frame 4 of 5 is the end: the mean relative end displacement, (9 + 19) / 2 = 14.
            assert!((s[4][0][0] - x0 - 14.0).abs() < 1e-9 && (s[4][1][1] - 10.0).abs() < 1e-12);
        }
    }

    #[test]
    fn nearest_finds_the_same_shape() {
        let train: Vec<Repetition> = [0.0, 3.0, 9.0].iter().map(|&x| {
            let poses: Poses = (0..6).map(|t| vec![[0.0, 0.0], [1.0 + x * t as f64, 1.0], [2.0 + x, 3.0]]).collect();
            Repetition { video: 0, class: 0, start: 0, end: 6, poses }
        }).collect();
        let train: Vec<Repetition> = train.into_iter().map(|mut r| { r.poses = renormalise_poses(&r.poses); r }).collect();
        let nc = NearestCopy::fit(&train, 1, 4).unwrap();
        let got = nc.nearest(0, &train[1].poses).unwrap().unwrap();
        assert_eq!(got, &train[1].poses);
        assert!(nc.nearest(3, &train[1].poses).unwrap().is_none());
    }
}
