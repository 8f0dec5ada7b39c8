//! The metrics of the supplementary's section 5: FID, Acc, Div, MM on classifier features
//! (action-conditioned synthesis), exact DTW, APE and AVE (controlled synthesis), and the
//! mean / 95% interval over independent runs.

use crate::linalg::{mean_cov, trace_sqrt_product};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// Frechet distance between Gaussians N(m1, s1) and N(m2, s2):
/// |m1 - m2|^2 + tr(s1) + tr(s2) - 2 tr sqrt(s1 s2).
pub fn frechet_distance(m1: &[f64], s1: &crate::linalg::Mat, m2: &[f64], s2: &crate::linalg::Mat) -> Result<f64> {
    if m1.len() != m2.len() || s1.n != m1.len() || s2.n != m2.len() {
        return Err(Error::Input("FID: mean / covariance dimensions differ".into()));
    }
    let d2: f64 = m1.iter().zip(m2).map(|(a, b)| (a - b).powi(2)).sum();
    let tr = trace_sqrt_product(s1, s2)?;
    Ok(d2 + s1.trace() + s2.trace() - 2.0 * tr)
}

/// FID between two feature sets (rows = samples): unbiased covariances of each, then
/// [`frechet_distance`].
pub fn fid(a: &[Vec<f64>], b: &[Vec<f64>]) -> Result<f64> {
    let (m1, s1) = mean_cov(a)?;
    let (m2, s2) = mean_cov(b)?;
    frechet_distance(&m1, &s1, &m2, &s2)
}

/// Fraction of predictions equal to their labels.
pub fn accuracy(pred: &[usize], labels: &[usize]) -> Result<f64> {
    if pred.len() != labels.len() || pred.is_empty() {
        return Err(Error::Input(format!("accuracy: {} predictions for {} labels", pred.len(), labels.len())));
    }
    Ok(pred.iter().zip(labels).filter(|(a, b)| a == b).count() as f64 / pred.len() as f64)
}

fn l2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

/// Diversity: mean L2 distance between paired features of two sets (u_n, v_n).
pub fn diversity(u: &[Vec<f64>], v: &[Vec<f64>]) -> Result<f64> {
    if u.len() != v.len() || u.is_empty() {
        return Err(Error::Input(format!("diversity: sets of {} and {} features", u.len(), v.len())));
    }
    if u.iter().zip(v).any(|(a, b)| a.len() != b.len()) {
        return Err(Error::Input("diversity: feature dimensions differ".into()));
    }
    Ok(u.iter().zip(v).map(|(a, b)| l2(a, b)).sum::<f64>() / u.len() as f64)
}

/// Multimodality: per class c two paired sets (u_c, v_c) of equal size; the mean L2 distance over
/// all classes and pairs, 1 / (C x N) sum_c sum_n |u_cn - v_cn|.
pub fn multimodality(per_class: &[(Vec<Vec<f64>>, Vec<Vec<f64>>)]) -> Result<f64> {
    if per_class.is_empty() {
        return Err(Error::Input("multimodality: no classes".into()));
    }
    let n = per_class[0].0.len();
    if n == 0 || per_class.iter().any(|(u, v)| u.len() != n || v.len() != n) {
        return Err(Error::Input("multimodality: every class needs two sets of the same non-zero size".into()));
    }
    let mut s = 0.0;
    for (u, v) in per_class {
        for (a, b) in u.iter().zip(v) {
            if a.len() != b.len() {
                return Err(Error::Input("multimodality: feature dimensions differ".into()));
            }
            s += l2(a, b);
        }
    }
    Ok(s / (per_class.len() * n) as f64)
}

/// A pose sequence for the controlled metrics: `frames[t][j] = [x, y]`.
pub type Poses = Vec<Vec<[f64; 2]>>;

/// Mean over joints of the L2 distance between two poses (the DTW frame cost).
pub fn pose_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let j = a.len().min(b.len()).max(1);
    a.iter().zip(b).map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()).sum::<f64>() / j as f64
}

/// Exact dynamic time warping between two pose sequences with [`pose_distance`] as the frame
/// cost and steps (1,0), (0,1), (1,1): the minimal total cost and its warping path (pairs of frame
/// indices from (0, 0) to (n - 1, m - 1)). O(n m) time and memory. Ties prefer the diagonal,
/// then the step in `a`.
pub fn dtw(a: &[Vec<[f64; 2]>], b: &[Vec<[f64; 2]>]) -> Result<(f64, Vec<(usize, usize)>)> {
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return Err(Error::Input(format!("DTW: empty sequence ({n} and {m} frames)")));
    }
    let jn = a[0].len();
    if jn == 0 || a.iter().chain(b).any(|f| f.len() != jn) {
        return Err(Error::Input("DTW: every frame needs the same non-zero number of joints".into()));
    }
    pmc_motion::dtw_path(n, m, |i, j| pose_distance(&a[i], &b[j]))
        .ok_or_else(|| Error::Input("DTW: non-finite cost (NaN or infinite coordinates)".into()))
}

/// The two sequences warped onto a DTW path (both of the path's length).
pub fn warp(a: &[Vec<[f64; 2]>], b: &[Vec<[f64; 2]>], path: &[(usize, usize)]) -> (Poses, Poses) {
    (path.iter().map(|&(i, _)| a[i].clone()).collect(), path.iter().map(|&(_, j)| b[j].clone()).collect())
}

fn check_pair(p: &[Vec<[f64; 2]>], q: &[Vec<[f64; 2]>]) -> Result<(usize, usize)> {
    if p.len() != q.len() || p.is_empty() {
        return Err(Error::Input(format!("APE/AVE: sequences of {} and {} frames (align them first)", p.len(), q.len())));
    }
    let j = p[0].len();
    if j == 0 || p.iter().chain(q).any(|f| f.len() != j) {
        return Err(Error::Input("APE/AVE: every frame needs the same non-zero number of joints".into()));
    }
    Ok((p.len(), j))
}

/// APE = 1 / (J T) sum_t sum_j |p_t^j - pbar_t^j|_2 for two sequences of equal length (aligned).
pub fn ape(p: &[Vec<[f64; 2]>], q: &[Vec<[f64; 2]>]) -> Result<f64> {
    let (t, _) = check_pair(p, q)?;
    Ok(p.iter().zip(q).map(|(a, b)| pose_distance(a, b)).sum::<f64>() / t as f64)
}

/// Per-joint temporal variance as the supplementary writes it:
/// sigma(j) = 1 / (T - 1) sum_t |p_t^j - mu^j|_2, mu^j the mean position of joint j.
pub fn joint_variances(p: &[Vec<[f64; 2]>]) -> Result<Vec<f64>> {
    if p.len() < 2 {
        return Err(Error::Input(format!("AVE: a variance needs at least 2 frames, got {}", p.len())));
    }
    let j = p[0].len();
    let t = p.len() as f64;
    Ok((0..j)
        .map(|jj| {
            let mu = [p.iter().map(|f| f[jj][0]).sum::<f64>() / t, p.iter().map(|f| f[jj][1]).sum::<f64>() / t];
            p.iter().map(|f| ((f[jj][0] - mu[0]).powi(2) + (f[jj][1] - mu[1]).powi(2)).sqrt()).sum::<f64>() / (t - 1.0)
        })
        .collect())
}

/// AVE = 1 / J sum_j |sigma(j) - sigmabar(j)|_2 (sigma scalar per joint, so the L2 is |.|).
pub fn ave(p: &[Vec<[f64; 2]>], q: &[Vec<[f64; 2]>]) -> Result<f64> {
    let (_, j) = check_pair(p, q)?;
    let (a, b) = (joint_variances(p)?, joint_variances(q)?);
    Ok(a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum::<f64>() / j as f64)
}

/// APE and AVE of a generated sequence against a real one after exact DTW alignment.
pub fn ape_ave_dtw(generated: &[Vec<[f64; 2]>], real: &[Vec<[f64; 2]>]) -> Result<(f64, f64)> {
    let (_, path) = dtw(generated, real)?;
    let (g, r) = warp(generated, real, &path);
    Ok((ape(&g, &r)?, ave(&g, &r)?))
}

/// The mean of a metric over runs and the half-width of its 95% interval,
/// 1.96 x std / sqrt(runs) (std over runs with the 1 / runs normalisation, as Action2Motion's
/// evaluation computes it).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanCi {
    pub mean: f64,
    pub ci95: f64,
}

pub fn mean_ci95(xs: &[f64]) -> MeanCi {
    if xs.is_empty() {
        return MeanCi { mean: f64::NAN, ci95: f64::NAN };
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    MeanCi { mean: m, ci95: 1.96 * var.sqrt() / n.sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::Mat;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn gaussian_samples(n: usize, mean: &[f64], std: &[f64], rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
        (0..n)
            .map(|_| {
                mean.iter().zip(std).map(|(m, s)| m + s * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng)).collect()
            })
            .collect()
    }

    #[test]
    fn fid_of_a_set_with_itself_is_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let x = gaussian_samples(500, &[0.0; 30], &[1.0; 30], &mut rng);
        let f = fid(&x, &x).unwrap();
        assert!(f.abs() < 1e-8, "{f}");
        // Two independent samples of one distribution: small relative to the feature scale (30).
        let y = gaussian_samples(5000, &[0.0; 30], &[1.0; 30], &mut rng);
        let z = gaussian_samples(5000, &[0.0; 30], &[1.0; 30], &mut rng);
        let f = fid(&y, &z).unwrap();
        assert!(f > 0.0 && f < 0.3, "{f}");
    }

    #[test]
    fn frechet_matches_closed_form_for_known_gaussians() {
        // Diagonal Gaussians: FID = |m1 - m2|^2 + sum (s1_i - s2_i)^2 (s = std).
        let (m1, m2) = (vec![0.0, 1.0, 2.0], vec![1.0, 1.0, 0.0]);
        let (d1, d2) = (vec![1.0, 4.0, 9.0], vec![4.0, 1.0, 1.0]);
        let mut s1 = Mat::zeros(3);
        let mut s2 = Mat::zeros(3);
        for i in 0..3 {
            s1.set(i, i, d1[i]);
            s2.set(i, i, d2[i]);
        }
        let f = frechet_distance(&m1, &s1, &m2, &s2).unwrap();
        let want = 1.0 + 0.0 + 4.0 + (1.0f64 - 2.0).powi(2) + (2.0f64 - 1.0).powi(2) + (3.0f64 - 1.0).powi(2);
        assert!((f - want).abs() < 1e-10, "{f} vs {want}");
        // A rotated (non-diagonal) pair: rotating both covariances by the same R leaves FID unchanged.
        let (c, s) = (0.6f64, 0.8f64);
        let r = Mat { n: 2, a: vec![c, -s, s, c] };
        let a = Mat { n: 2, a: vec![2.0, 0.0, 0.0, 0.5] };
        let b = Mat { n: 2, a: vec![1.0, 0.0, 0.0, 3.0] };
        let ra = r.matmul(&a).matmul(&r.transpose());
        let rb = r.matmul(&b).matmul(&r.transpose());
        let f = frechet_distance(&[0.0, 0.0], &ra, &[0.0, 0.0], &rb).unwrap();
        let want = (2f64.sqrt() - 1.0).powi(2) + (0.5f64.sqrt() - 3f64.sqrt()).powi(2);
        assert!((f - want).abs() < 1e-10, "{f} vs {want}");
        // From samples of two known Gaussians, the estimate approaches the closed form.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let x = gaussian_samples(20000, &m1, &[1.0, 2.0, 3.0], &mut rng);
        let y = gaussian_samples(20000, &m2, &[2.0, 1.0, 1.0], &mut rng);
        let f = fid(&x, &y).unwrap();
        assert!((f - 11.0).abs() < 0.3, "{f}");
    }

    #[test]
    fn div_and_mm_on_constructed_features() {
        // Pairs at distance 3-4-5: each pair's L2 is 5.
        let u = vec![vec![0.0, 0.0], vec![1.0, 1.0]];
        let v = vec![vec![3.0, 4.0], vec![4.0, 5.0]];
        assert!((diversity(&u, &v).unwrap() - 5.0).abs() < 1e-12);
        let u2 = vec![vec![0.0, 0.0], vec![0.0, 0.0]];
        let v2 = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        // (5 + 5 + 1 + 1) / (2 classes x 2 pairs) = 3.
        assert!((multimodality(&[(u, v), (u2, v2)]).unwrap() - 3.0).abs() < 1e-12);
        assert!(diversity(&[vec![0.0]], &[]).is_err());
        assert!(multimodality(&[]).is_err());
        assert!(multimodality(&[(vec![vec![0.0]], vec![])]).is_err());
    }

    fn seq1(xs: &[f64]) -> Poses {
        xs.iter().map(|&x| vec![[x, 0.0]]).collect()
    }

    fn brute_force_dtw(a: &Poses, b: &Poses) -> f64 {
        // Enumerate every monotone path from (0,0) to (n-1,m-1) recursively.
        fn go(a: &Poses, b: &Poses, i: usize, j: usize) -> f64 {
            let c = pose_distance(&a[i], &b[j]);
            if i == a.len() - 1 && j == b.len() - 1 {
                return c;
            }
            let mut best = f64::INFINITY;
            if i + 1 < a.len() {
                best = best.min(go(a, b, i + 1, j));
            }
            if j + 1 < b.len() {
                best = best.min(go(a, b, i, j + 1));
            }
            if i + 1 < a.len() && j + 1 < b.len() {
                best = best.min(go(a, b, i + 1, j + 1));
            }
            c + best
        }
        go(a, b, 0, 0)
    }

    #[test]
    fn dtw_matches_brute_force_on_small_inputs() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        use rand::Rng;
        for _ in 0..60 {
            let n = rng.random_range(1..=6);
            let m = rng.random_range(1..=6);
            let a: Poses = (0..n).map(|_| (0..2).map(|_| [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)]).collect()).collect();
            let b: Poses = (0..m).map(|_| (0..2).map(|_| [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)]).collect()).collect();
            let (c, path) = dtw(&a, &b).unwrap();
            let bf = brute_force_dtw(&a, &b);
            assert!((c - bf).abs() < 1e-9, "{c} vs {bf}");
            // The path is monotone, contiguous, and its cost is the reported one.
            assert_eq!(path[0], (0, 0));
            assert_eq!(*path.last().unwrap(), (n - 1, m - 1));
            for w in path.windows(2) {
                let (di, dj) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
                assert!(di <= 1 && dj <= 1 && di + dj >= 1);
            }
            let pc: f64 = path.iter().map(|&(i, j)| pose_distance(&a[i], &b[j])).sum();
            assert!((pc - c).abs() < 1e-9);
        }
    }

    #[test]
    fn dtw_known_case() {
        // [0, 1, 2] against [0, 0, 1, 1, 2]: a time-stretched copy aligns at zero cost.
        let (c, path) = dtw(&seq1(&[0.0, 1.0, 2.0]), &seq1(&[0.0, 0.0, 1.0, 1.0, 2.0])).unwrap();
        assert_eq!(c, 0.0);
        assert_eq!(path, vec![(0, 0), (0, 1), (1, 2), (1, 3), (2, 4)]);
        // [0, 2] against [1]: both frames map to the single one, cost 1 + 1.
        let (c, _) = dtw(&seq1(&[0.0, 2.0]), &seq1(&[1.0])).unwrap();
        assert_eq!(c, 2.0);
        // Classic 1-D example: [1, 2, 3] vs [2, 2, 2, 3, 4] -> 1 + 0 + 0 + 0 + 0 + 1 = 2.
        let (c, _) = dtw(&seq1(&[1.0, 2.0, 3.0]), &seq1(&[2.0, 2.0, 2.0, 3.0, 4.0])).unwrap();
        assert_eq!(c, 2.0);
        assert!(dtw(&[], &seq1(&[1.0])).is_err());
        assert!(dtw(&seq1(&[f64::NAN]), &seq1(&[1.0])).is_err());
    }

    #[test]
    fn ape_and_ave_by_hand() {
        // Two joints; q is p shifted by (3, 4) in every frame: APE 5, AVE 0.
        let p: Poses = vec![vec![[0.0, 0.0], [1.0, 0.0]], vec![[2.0, 0.0], [1.0, 2.0]], vec![[4.0, 0.0], [1.0, 4.0]]];
        let q: Poses = p.iter().map(|f| f.iter().map(|x| [x[0] + 3.0, x[1] + 4.0]).collect()).collect();
        assert!((ape(&p, &q).unwrap() - 5.0).abs() < 1e-12);
        assert!(ave(&p, &q).unwrap().abs() < 1e-12);
        // sigma of joint 0 in p: mean (2, 0), distances 2, 0, 2 -> 4 / (T - 1) = 2.
        let s = joint_variances(&p).unwrap();
        assert!((s[0] - 2.0).abs() < 1e-12 && (s[1] - 2.0).abs() < 1e-12);
        // A still sequence against p: AVE = (2 + 2) / 2.
        let still: Poses = vec![vec![[0.0, 0.0], [0.0, 0.0]]; 3];
        assert!((ave(&p, &still).unwrap() - 2.0).abs() < 1e-12);
        assert!(ape(&p, &q[..2]).is_err());
        // Through DTW, a time-stretched copy has APE 0.
        let stretched: Poses = p.iter().flat_map(|f| [f.clone(), f.clone()]).collect();
        let (a, _) = ape_ave_dtw(&stretched, &p).unwrap();
        assert_eq!(a, 0.0);
    }

    #[test]
    fn ci95() {
        let m = mean_ci95(&[1.0, 3.0]);
        assert_eq!(m.mean, 2.0);
        assert!((m.ci95 - 1.96 * 1.0 / 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(mean_ci95(&[5.0; 20]).ci95, 0.0);
    }
}
