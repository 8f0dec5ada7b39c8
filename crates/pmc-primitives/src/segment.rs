//! Segmentation by dynamic programming, and the final C0-continuous refit.
//!
//! **Objective.** Over all segmentations of frames [0, T) into segments [a, b) with
//! `min_len <= b - a <= max_len`, minimise
//! `sum over segments (fit_error(a, b) + lambda) + sum over interior boundaries b of boundary_cost[b]`.
//! `fit_error(a, b)` is the least-squares error (sum of squared distances over joints and frames)
//! of one cubic per joint fitted to frames a..=b with u = (t - a) / (b - a): the boundary frame b is
//! included because the final program passes through it at u = 1 (it is the next primitive's first
//! frame). The last segment has no frame b and fits a..T.
//!
//! **Cost per candidate.** A cubic in u = i / n is a cubic in the frame offset i, so the fitted
//! space depends only on the number of samples m. For each m, [`MomentBasis`] holds the
//! lower-triangular map from the power moments `sum_i i^p y_i` (p = 0..3) to the coefficients of
//! the orthonormal discrete polynomials; the error is `sum y^2 - |coefficients|^2`. The DP runs
//! forward from each start a and extends b one frame at a time, so the moments are running
//! (prefix) sums from a: every candidate costs O(J), and the whole DP O(T (max_len - min_len) J).
//! Moments are taken in the local offset i and of mean-centred coordinates, which keeps them
//! small enough for f64 (global prefix sums of t^3 y lose most digits on long sequences).

use crate::bezier::{bernstein, CubicBezier};

/// The map from power moments to orthonormal-polynomial coefficients for m samples at offsets
/// i = 0..m (computed once per m by modified Gram-Schmidt on the columns i^p).
#[derive(Clone, Copy, Debug)]
pub struct MomentBasis {
    /// Row k: the coefficients of the k-th orthonormal polynomial in the monomials i^p.
    pub r: [[f64; 4]; 4],
}

impl MomentBasis {
    pub fn new(m: usize) -> MomentBasis {
        // Columns v_p[i] = i^p; orthonormalise, tracking each q_k as a combination of monomials.
        let cols: Vec<Vec<f64>> = (0..4).map(|p| (0..m).map(|i| (i as f64).powi(p)).collect()).collect();
        let mut q: Vec<Vec<f64>> = Vec::new();
        let mut r = [[0.0; 4]; 4];
        for p in 0..4 {
            let mut v = cols[p].clone();
            let mut coef = [0.0; 4];
            coef[p] = 1.0;
            // Two passes of MGS for accuracy.
            for _ in 0..2 {
                for (k, qk) in q.iter().enumerate() {
                    let d: f64 = v.iter().zip(qk).map(|(a, b)| a * b).sum();
                    for (vi, qi) in v.iter_mut().zip(qk) {
                        *vi -= d * qi;
                    }
                    for c in 0..4 {
                        coef[c] -= d * r[k][c];
                    }
                }
            }
            let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            let scale: f64 = cols[p].iter().map(|a| a * a).sum::<f64>().sqrt();
            if norm <= 1e-9 * scale.max(1.0) {
                // Rank deficient (m <= p): this polynomial adds nothing on m points.
                q.push(vec![0.0; m]);
                r[p] = [0.0; 4];
                continue;
            }
            for vi in v.iter_mut() {
                *vi /= norm;
            }
            for c in coef.iter_mut() {
                *c /= norm;
            }
            q.push(v);
            r[p] = coef;
        }
        MomentBasis { r }
    }
}

/// Options of the segmentation DP.
#[derive(Clone, Copy, Debug)]
pub struct DpOptions<'a> {
    pub lambda: f64,
    pub min_len: usize,
    pub max_len: usize,
    /// Extra cost of placing an interior boundary at frame b (len T + 1), if any.
    pub boundary_cost: Option<&'a [f64]>,
    /// Phase prior: with a phase p (len T + 1, non-decreasing, in units of the wanted segment), a
    /// segment [a, b) costs `phase_weight * (p[b] - p[a] - 1)^2` extra, so every segment covers
    /// about one unit of phase. With p[t] = t / L this is a prior towards length L.
    pub phase: Option<&'a [f64]>,
    pub phase_weight: f64,
}

/// The result of the DP: boundaries `0 = b_0 < b_1 < ... < b_K = T` and the optimal objective.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    pub bounds: Vec<usize>,
    pub cost: f64,
}

pmc_motion::avx2_dispatch!(
    /// Runs the DP on frame-major data `y` (T frames x `d` coordinates). Returns `None` when no
    /// segmentation with lengths in [min_len, max_len] exists (or T = 0), or when a cost slice is
    /// shorter than documented.
    ///
    /// Compiled a second time for AVX2 and chosen after a runtime CPU check: the per-coordinate
    /// loops then use wider registers. The projection is summed over coordinates in order in
    /// both builds, so the result is bit-identical either way.
    pub fn segment / segment_avx2 = segment_body(y: &[f64], d: usize, opt: &DpOptions) -> Option<Segmentation>
);

#[inline(always)]
fn segment_body(y: &[f64], d: usize, opt: &DpOptions) -> Option<Segmentation> {
    if d == 0 || y.is_empty() || y.len() % d != 0 || opt.min_len == 0 || opt.max_len < opt.min_len {
        return None;
    }
    let t_n = y.len() / d;
    let (lmin, lmax) = (opt.min_len, opt.max_len.min(t_n));
    if opt.boundary_cost.is_some_and(|bc| bc.len() < t_n + 1) || opt.phase.is_some_and(|p| p.len() < t_n + 1) {
        return None;
    }
    // Centre each coordinate on its mean (the fit error is translation invariant).
    let mut mean = vec![0.0; d];
    for f in y.chunks_exact(d) {
        for (m, v) in mean.iter_mut().zip(f) {
            *m += v;
        }
    }
    for m in mean.iter_mut() {
        *m /= t_n as f64;
    }
    let yc: Vec<f64> = y.chunks_exact(d).flat_map(|f| f.iter().zip(&mean).map(|(v, m)| v - m)).collect();
    let bases: Vec<MomentBasis> = (0..=lmax + 1).map(MomentBasis::new).collect();
    let mut best = vec![f64::INFINITY; t_n + 1];
    let mut prev = vec![usize::MAX; t_n + 1];
    best[0] = 0.0;
    let (mut m0, mut m1, mut m2, mut m3) = (vec![0.0; d], vec![0.0; d], vec![0.0; d], vec![0.0; d]);
    let mut terms = vec![0.0; d];
    for a in 0..t_n {
        if !best[a].is_finite() || a + lmin > t_n {
            continue;
        }
        let pa = opt.phase.map_or(0.0, |p| p[a]);
        let f = &yc[a * d..(a + 1) * d];
        m0.copy_from_slice(f);
        m1.fill(0.0);
        m2.fill(0.0);
        m3.fill(0.0);
        let mut sumsq: f64 = f.iter().map(|v| v * v).sum();
        for n in 1..=lmax {
            let b = a + n;
            if b > t_n {
                break;
            }
            let m = if b == t_n {
                n
            } else {
                let (i1, f) = (n as f64, &yc[b * d..(b + 1) * d]);
                let (i2, i3) = (i1 * i1, i1 * i1 * i1);
                for c in 0..d {
                    let v = f[c];
                    m0[c] += v;
                    m1[c] += i1 * v;
                    m2[c] += i2 * v;
                    m3[c] += i3 * v;
                }
                let mut s = 0.0;
                for &v in f {
                    s += v * v;
                }
                sumsq += s;
                n + 1
            };
            if n >= lmin {
                let r = &bases[m].r;
                // Per coordinate (vectorisable), then summed in coordinate order.
                for c in 0..d {
                    let c0 = r[0][0] * m0[c];
                    let c1 = r[1][0] * m0[c] + r[1][1] * m1[c];
                    let c2 = r[2][0] * m0[c] + r[2][1] * m1[c] + r[2][2] * m2[c];
                    let c3 = r[3][0] * m0[c] + r[3][1] * m1[c] + r[3][2] * m2[c] + r[3][3] * m3[c];
                    terms[c] = c0 * c0 + c1 * c1 + c2 * c2 + c3 * c3;
                }
                let mut proj = 0.0;
                for &t in &terms {
                    proj += t;
                }
                let err = (sumsq - proj).max(0.0);
                let bc = if b < t_n { opt.boundary_cost.map_or(0.0, |bc| bc[b]) } else { 0.0 };
                let pc = opt.phase.map_or(0.0, |p| opt.phase_weight * (p[b] - pa - 1.0) * (p[b] - pa - 1.0));
                let cand = best[a] + err + opt.lambda + bc + pc;
                if cand < best[b] {
                    best[b] = cand;
                    prev[b] = a;
                }
            }
            if b == t_n {
                break;
            }
        }
    }
    if !best[t_n].is_finite() {
        return None;
    }
    let mut bounds = vec![t_n];
    let mut b = t_n;
    while b > 0 {
        b = prev[b];
        bounds.push(b);
    }
    bounds.reverse();
    Some(Segmentation { bounds, cost: best[t_n] })
}

/// The least-squares fit error of one segment computed directly (design matrix and normal
/// equations, no moments): the reference the DP is tested against.
pub fn segment_error_direct(y: &[f64], d: usize, a: usize, b: usize) -> f64 {
    let t_n = y.len() / d;
    let n = b - a;
    let last = if b < t_n { b } else { t_n - 1 };
    let rows: Vec<[f64; 4]> = (a..=last).map(|t| bernstein((t - a) as f64 / n as f64)).collect();
    let mut g = [[0.0; 4]; 4];
    for r in &rows {
        for p in 0..4 {
            for q in 0..4 {
                g[p][q] += r[p] * r[q];
            }
        }
    }
    // Fewer than 4 samples: a cubic interpolates them exactly.
    let gi = if rows.len() < 4 { None } else { crate::bezier::invert4(g) };
    let mut err = 0.0;
    for c in 0..d {
        let ys: Vec<f64> = (a..=last).map(|t| y[t * d + c]).collect();
        let fit: Vec<f64> = match gi {
            Some(gi) => {
                let mut rhs = [0.0; 4];
                for (r, v) in rows.iter().zip(&ys) {
                    for p in 0..4 {
                        rhs[p] += r[p] * v;
                    }
                }
                let coef: Vec<f64> = (0..4).map(|p| (0..4).map(|q| gi[p][q] * rhs[q]).sum()).collect();
                rows.iter().map(|r| (0..4).map(|p| r[p] * coef[p]).sum()).collect()
            }
            None => ys.clone(), // fewer than 4 samples: interpolated exactly
        };
        err += ys.iter().zip(&fit).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
    }
    err
}

/// Per-frame Bernstein weights and unknown index for a segmentation (shared by all joints).
struct Layout1 {
    basis: Vec<[f64; 4]>,
    first: Vec<usize>,
    seg: Vec<usize>,
}

fn frame_layout(bounds: &[usize]) -> Layout1 {
    let t_n = *bounds.last().unwrap_or(&0);
    let mut basis = Vec::with_capacity(t_n);
    let mut first = Vec::with_capacity(t_n);
    let mut seg = Vec::with_capacity(t_n);
    for (k, w) in bounds.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        for t in a..b {
            basis.push(bernstein((t - a) as f64 / (b - a) as f64));
            first.push(3 * k);
            seg.push(k);
        }
    }
    Layout1 { basis, first, seg }
}

/// Relative weight of the regulariser that pulls interior control points towards the straight
/// line between the boundary points: only there to keep the system non-singular when a segment has
/// too few frames (it changes well-determined fits by ~1e-9 of their curvature).
const RIDGE: f64 = 1e-9;

/// Solves the C0-continuous weighted least-squares fit for one joint: unknowns per coordinate are
/// the K + 1 boundary points and the 2 interior control points of each of the K segments, ordered
/// B_0, P1_0, P2_0, B_1, P1_1, ... so the normal matrix is banded (half-bandwidth 3) and a banded
/// Cholesky solves it in O(K).
fn solve_joint(lay: &Layout1, k_n: usize, y: impl Fn(usize) -> [f64; 2], w: impl Fn(usize) -> f64) -> Vec<[f64; 2]> {
    let n = 3 * k_n + 1;
    let mut a = vec![[0.0f64; 4]; n]; // a[i][d] = A[i][i + d]
    let mut rhs = vec![[0.0f64; 2]; n];
    let mut wsum = vec![0.0f64; k_n];
    for (t, (bs, &i0)) in lay.basis.iter().zip(&lay.first).enumerate() {
        let wt = w(t);
        let p = y(t);
        wsum[lay.seg[t]] += wt;
        for r in 0..4 {
            let wr = wt * bs[r];
            for c in r..4 {
                a[i0 + r][c - r] += wr * bs[c];
            }
            rhs[i0 + r][0] += wr * p[0];
            rhs[i0 + r][1] += wr * p[1];
        }
    }
    let rows = [[-2.0 / 3.0, 1.0, 0.0, -1.0 / 3.0], [-1.0 / 3.0, 0.0, 1.0, -2.0 / 3.0]];
    for (k, ws) in wsum.iter().enumerate() {
        let eps = RIDGE * ws.max(1e-12);
        for row in &rows {
            for r in 0..4 {
                for c in r..4 {
                    a[3 * k + r][c - r] += eps * row[r] * row[c];
                }
            }
        }
    }
    // Banded Cholesky A = U^T U, u[i][d] = U[i][i + d].
    let mut u = vec![[0.0f64; 4]; n];
    for i in 0..n {
        for d in 0..4 {
            let j = i + d;
            if j >= n {
                break;
            }
            let mut s = a[i][d];
            for k in j.saturating_sub(3)..i {
                s -= u[k][i - k] * u[k][j - k];
            }
            if d == 0 {
                u[i][0] = s.max(1e-300).sqrt();
            } else {
                u[i][d] = s / u[i][0];
            }
        }
    }
    let mut z = vec![[0.0f64; 2]; n];
    for i in 0..n {
        let mut s = rhs[i];
        for k in i.saturating_sub(3)..i {
            s[0] -= u[k][i - k] * z[k][0];
            s[1] -= u[k][i - k] * z[k][1];
        }
        z[i] = [s[0] / u[i][0], s[1] / u[i][0]];
    }
    let mut x = vec![[0.0f64; 2]; n];
    for i in (0..n).rev() {
        let mut s = z[i];
        for d in 1..4 {
            if i + d < n {
                s[0] -= u[i][d] * x[i + d][0];
                s[1] -= u[i][d] * x[i + d][1];
            }
        }
        x[i] = [s[0] / u[i][0], s[1] / u[i][0]];
    }
    x
}

/// The C0-continuous fit of frame-major `xy` (T x `j` joints) for the segmentation `bounds`,
/// optionally weighted per (frame, joint). Returns per primitive the J curves; consecutive
/// primitives share their boundary point exactly.
pub fn fit_c0(xy: &[[f64; 2]], j: usize, bounds: &[usize], weights: Option<&[f64]>) -> Vec<Vec<CubicBezier>> {
    let k_n = bounds.len().saturating_sub(1);
    let lay = frame_layout(bounds);
    let mut out = vec![Vec::with_capacity(j); k_n];
    for jj in 0..j {
        let x = solve_joint(&lay, k_n, |t| xy[t * j + jj], |t| weights.map_or(1.0, |w| w[t * j + jj]));
        for (k, o) in out.iter_mut().enumerate() {
            o.push(CubicBezier::new([x[3 * k], x[3 * k + 1], x[3 * k + 2], x[3 * k + 3]]));
        }
    }
    out
}

/// Robust C0 fit by iteratively reweighted least squares: weights 1 / max(r, delta), where r is
/// the distance of a joint's fitted point from its target, so the fit converges towards the
/// minimum of the summed (not squared) distances, i.e. the mean per-joint L2 error, and isolated
/// glitches lose their pull. `iters = 0` is the plain least-squares fit.
pub fn fit_c0_robust(xy: &[[f64; 2]], j: usize, bounds: &[usize], iters: usize, delta: f64) -> Vec<Vec<CubicBezier>> {
    let mut curves = fit_c0(xy, j, bounds, None);
    if iters == 0 {
        return curves;
    }
    let lay = frame_layout(bounds);
    let mut w = vec![1.0; xy.len()];
    for _ in 0..iters {
        for (t, (bs, &k)) in lay.basis.iter().zip(&lay.seg).enumerate() {
            for jj in 0..j {
                let q = &curves[k][jj].points;
                let fx = bs[0] * q[0][0] + bs[1] * q[1][0] + bs[2] * q[2][0] + bs[3] * q[3][0];
                let fy = bs[0] * q[0][1] + bs[1] * q[1][1] + bs[2] * q[2][1] + bs[3] * q[3][1];
                let p = xy[t * j + jj];
                let r = ((fx - p[0]).powi(2) + (fy - p[1]).powi(2)).sqrt();
                w[t * j + jj] = 1.0 / r.max(delta);
            }
        }
        curves = fit_c0(xy, j, bounds, Some(&w));
    }
    curves
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_build_of_the_dp_gives_the_same_bits() {
        // A noisy random walk of 13 joints, with and without the boundary and phase costs.
        let (t_n, d) = (300, 26);
        let mut x = 7u64;
        let mut rnd = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut y = vec![0.0; t_n * d];
        for t in 1..t_n {
            for c in 0..d {
                y[t * d + c] = y[(t - 1) * d + c] + 5.0 * rnd() + 40.0 * ((t as f64) / 9.0 + c as f64).sin();
            }
        }
        let bc: Vec<f64> = (0..=t_n).map(|_| 30.0 * rnd()).collect();
        let phase: Vec<f64> = (0..=t_n).map(|t| t as f64 / 11.0).collect();
        for (bc, phase) in [(None, None), (Some(&bc[..]), Some(&phase[..]))] {
            let opt = DpOptions { lambda: 500.0, min_len: 4, max_len: 30, boundary_cost: bc, phase, phase_weight: 200.0 };
            let (a, b) = (segment(&y, d, &opt).expect("feasible"), segment_body(&y, d, &opt).expect("feasible"));
            assert_eq!(a.bounds, b.bounds);
            assert_eq!(a.cost.to_bits(), b.cost.to_bits());
        }
    }
}
