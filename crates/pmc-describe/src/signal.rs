//! Signal numerics of the count refinement and the phase counter, on T x D row-major signals
//! (T frames, D coordinates): Gaussian smoothing, the first principal direction, prominent peaks
//! and the autocorrelation period. Pure functions, deterministic.
//!
//! A few kernels are also compiled for AVX2 and chosen after a runtime CPU check
//! (`pmc_motion::avx2_dispatch!`); Rust never fuses a multiply and an add, so both builds give the same
//! bits.

use pmc_motion::Sequence;

/// Training-free periodicity counter. The pose signal (`frames`, T x D row-major) is smoothed
/// (Gaussian, sigma 2 frames) and mean-removed; its normalised autocorrelation r(l) (summed over
/// dimensions, normalised by the energies of both overlapping parts) is computed for lags up to
/// T / 2. The period is the first local maximum after r first drops below zero that reaches at
/// least 0.7 of the highest such maximum (so a multiple of the period is not picked);
/// count = round(T / period). No zero crossing, or no maximum: 1 (a single movement).
pub(crate) fn periodicity_count(frames: &[f32], d: usize, min_lag: usize) -> usize {
    if d == 0 || frames.len() < d * 4 {
        return 0;
    }
    let t = frames.len() / d;
    let x = smooth_centre(frames, d, 2.0);
    match periodicity_period(&x, d, min_lag) {
        Some((period, _)) => ((t as f64 / period as f64).round() as usize).max(1),
        None => 1,
    }
}

/// Lanes of [`lane_dot`].
const LANES: usize = 8;

/// The dot product of two equally long slices as eight interleaved partial sums (element i goes
/// to sum i mod 8), added up in lane order: the same operations in the same order on every
/// machine, so one result whichever instruction set runs it.
#[inline(always)]
fn lane_dot_body(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0f64; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (p, q) in ca.zip(cb) {
        let (p, q): (&[f64; LANES], &[f64; LANES]) = (p.try_into().expect("chunk of LANES"), q.try_into().expect("chunk of LANES"));
        for k in 0..LANES {
            s[k] += p[k] * q[k];
        }
    }
    for (k, (p, q)) in ra.iter().zip(rb).enumerate() {
        s[k] += p * q;
    }
    s.iter().sum()
}

pmc_motion::avx2_dispatch!(fn lane_dot / lane_dot_avx2 = lane_dot_body(a: &[f64], b: &[f64]) -> f64);

/// Period (frames) of a smoothed, centred T x D signal and its normalised autocorrelation there,
/// by the rule of [`periodicity_count`]; `None` when the autocorrelation never drops below zero
/// or has no local maximum after it does.
pub(crate) fn periodicity_period(x: &[f64], d: usize, min_lag: usize) -> Option<(usize, f64)> {
    if d == 0 || x.len() < d * 4 {
        return None;
    }
    let t = x.len() / d;
    let max_lag = t / 2;
    // The energies of the overlapping parts come from prefix sums of the per-frame energies, the
    // cross products from [`lane_dot`]: deterministic, and equal to plain running sums up to
    // rounding.
    let mut prefix = Vec::with_capacity(t + 1);
    prefix.push(0.0f64);
    for f in x.chunks_exact(d) {
        let e: f64 = f.iter().map(|v| v * v).sum();
        prefix.push(prefix[prefix.len() - 1] + e);
    }
    let ac = |lag: usize| -> f64 {
        let n = (t - lag) * d;
        let s = lane_dot(&x[..n], &x[lag * d..lag * d + n]);
        let e1 = prefix[t - lag];
        let e2 = prefix[t] - prefix[lag];
        s / (e1 * e2).sqrt().max(1e-12)
    };
    let vals: Vec<f64> = (0..=max_lag).map(ac).collect();
    let z = (1..vals.len()).find(|&l| vals[l] < 0.0)?;
    let peaks: Vec<usize> = (z.max(min_lag.max(1))..vals.len().saturating_sub(1))
        .filter(|&l| vals[l] >= vals[l - 1] && vals[l] >= vals[l + 1] && vals[l] > 0.0)
        .collect();
    let best = peaks.iter().map(|&l| vals[l]).fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))?;
    let period = peaks.into_iter().find(|&l| vals[l] >= 0.7 * best)?;
    Some((period, vals[period]))
}

/// Gaussian smoothing along time of a T x D row-major signal, then mean removal per dimension.
pub(crate) fn smooth_centre(frames: &[f32], d: usize, sigma: f64) -> Vec<f64> {
    let t = frames.len() / d;
    let mut x = smooth_signal(frames, d, sigma);
    for k in 0..d {
        let m = (0..t).map(|i| x[i * d + k]).sum::<f64>() / t.max(1) as f64;
        for i in 0..t {
            x[i * d + k] -= m;
        }
    }
    x
}

/// Gaussian smoothing along time of a T x D row-major signal (the kernel renormalised at the
/// ends), without mean removal.
pub(crate) fn smooth_signal(frames: &[f32], d: usize, sigma: f64) -> Vec<f64> {
    let t = frames.len() / d;
    let r = (3.0 * sigma).ceil().max(1.0) as usize;
    let w: Vec<f64> = (0..=2 * r).map(|k| (-((k as f64 - r as f64).powi(2)) / (2.0 * sigma * sigma).max(1e-9)).exp()).collect();
    let mut x = vec![0.0f64; t * d];
    smooth_kernel(frames, d, &w, &mut x);
    x
}

/// Per output frame: the kernel weights `w` (centred) of the frames inside the sequence, summed
/// in window order, and per coordinate the weighted sum in the same order (the coordinates in
/// the inner loop, so it vectorises; every sum adds the same terms in the same order as a
/// per-coordinate loop would).
#[inline(always)]
fn smooth_kernel_body(frames: &[f32], d: usize, w: &[f64], x: &mut [f64]) {
    let t = frames.len() / d;
    let r = w.len() / 2;
    let mut acc = vec![0.0f64; d];
    for i in 0..t {
        acc.iter_mut().for_each(|a| *a = 0.0);
        let mut ws = 0.0;
        for (o, &wk) in w.iter().enumerate() {
            let j = i as i64 + o as i64 - r as i64;
            if j < 0 || j as usize >= t {
                continue;
            }
            let row = &frames[j as usize * d..(j as usize + 1) * d];
            for (a, &f) in acc.iter_mut().zip(row) {
                *a += wk * f as f64;
            }
            ws += wk;
        }
        for (o, a) in x[i * d..(i + 1) * d].iter_mut().zip(&acc) {
            *o = a / ws;
        }
    }
}

pmc_motion::avx2_dispatch!(fn smooth_kernel / smooth_kernel_avx2 = smooth_kernel_body(frames: &[f32], d: usize, w: &[f64], x: &mut [f64]) -> ());

/// First principal component scores of a centred T x D signal (power iteration from a fixed
/// start, so deterministic).
pub(crate) fn first_component(x: &[f64], d: usize) -> Vec<f64> {
    let t = x.len() / d;
    let w = first_direction(x, d);
    (0..t).map(|i| (0..d).map(|k| x[i * d + k] * w[k]).sum()).collect()
}

/// Adds the outer product of every row of the row-major `x` (rows of `d`) to `c` (d x d), row
/// after row (each entry's sum in row order).
#[inline(always)]
fn covariance_body(x: &[f64], d: usize, c: &mut [f64]) {
    for row in x.chunks_exact(d) {
        for (a, ca) in c.chunks_exact_mut(d).enumerate() {
            let ra = row[a];
            for (cb, rb) in ca.iter_mut().zip(row) {
                *cb += ra * rb;
            }
        }
    }
}

pmc_motion::avx2_dispatch!(fn covariance / covariance_avx2 = covariance_body(x: &[f64], d: usize, c: &mut [f64]) -> ());

/// Unit direction of the first principal component of a centred T x D signal.
pub(crate) fn first_direction(x: &[f64], d: usize) -> Vec<f64> {
    let t = x.len() / d;
    let mut c = vec![0.0f64; d * d];
    covariance(&x[..t * d], d, &mut c);
    let mut w = vec![1.0f64 / (d as f64).sqrt(); d];
    for _ in 0..100 {
        let mut n: Vec<f64> = (0..d).map(|a| (0..d).map(|b| c[a * d + b] * w[b]).sum()).collect();
        let norm = n.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 1e-12 {
            break;
        }
        n.iter_mut().for_each(|v| *v /= norm);
        let delta: f64 = n.iter().zip(&w).map(|(a, b)| (a - b).abs()).sum();
        w = n;
        if delta < 1e-10 {
            break;
        }
    }
    w
}

/// Frames [a, b) of a sequence as a row-major (b - a) x 2J signal.
pub(crate) fn flat_frames(seq: &Sequence, a: usize, b: usize) -> Vec<f32> {
    (a..b).flat_map(|t| seq.frame(t).iter().flat_map(|q| [q[0] as f32, q[1] as f32])).collect()
}

pub(crate) fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[((s.len() - 1) as f64 * q).round() as usize]
}

/// Prominent local maxima of `sig`, merged within `min_gap` frames (the higher one kept).
pub(crate) fn peaks(sig: &[f64], period: usize, prominence: f64, min_gap: usize) -> Vec<usize> {
    let amp = percentile(sig, 0.9) - percentile(sig, 0.1);
    let mut idx: Vec<usize> = Vec::new();
    if amp <= 1e-9 || sig.len() < 3 {
        return idx;
    }
    for t in 1..sig.len() - 1 {
        if sig[t] >= sig[t - 1] && sig[t] > sig[t + 1] {
            let lo = sig[t.saturating_sub(period)..(t + period + 1).min(sig.len())].iter().cloned().fold(f64::INFINITY, f64::min);
            if sig[t] - lo > prominence * amp {
                match idx.last_mut() {
                    Some(last) if t - *last < min_gap => {
                        if sig[t] > sig[*last] {
                            *last = t;
                        }
                    }
                    _ => idx.push(t),
                }
            }
        }
    }
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_keeps_a_constant_and_centring_removes_it() {
        let f = vec![3.0f32; 40 * 2];
        assert!(smooth_signal(&f, 2, 2.0).iter().all(|v| (v - 3.0).abs() < 1e-12));
        assert!(smooth_centre(&f, 2, 2.0).iter().all(|v| v.abs() < 1e-12));
    }

    #[test]
    fn first_direction_finds_the_axis_of_motion() {
        // Motion along (3, 4) / 5 in 2D, centred.
        let x: Vec<f64> = (0..50).flat_map(|i| { let s = (i as f64 * 0.3).sin(); [3.0 * s, 4.0 * s] }).collect();
        let w = first_direction(&x, 2);
        assert!((w[0].abs() - 0.6).abs() < 1e-9 && (w[1].abs() - 0.8).abs() < 1e-9, "{w:?}");
        let pc = first_component(&x, 2);
        assert!(pc.iter().zip(x.chunks(2)).all(|(p, r)| (p.abs() - (r[0] * r[0] + r[1] * r[1]).sqrt()).abs() < 1e-9));
    }

    #[test]
    fn peaks_of_a_sine_are_its_maxima() {
        let sig: Vec<f64> = (0..300).map(|i| (i as f64 * std::f64::consts::TAU / 40.0).sin()).collect();
        let p = peaks(&sig, 40, 0.4, 20);
        assert_eq!(p, (0..8).map(|k| 10 + 40 * k).collect::<Vec<usize>>());
        assert_eq!(percentile(&[5.0, 1.0, 3.0], 0.5), 3.0);
        assert!(peaks(&[1.0; 20], 5, 0.4, 2).is_empty());
    }

    #[test]
    fn lane_dot_is_the_dot_product() {
        let a: Vec<f64> = (0..21).map(|i| i as f64).collect();
        assert_eq!(lane_dot(&a, &a), (0..21).map(|i| (i * i) as f64).sum::<f64>());
    }

    #[test]
    fn periodicity_counts_a_sine() {
        // 3 joints, 600 frames, period 50 -> 12 cycles.
        let d = 6;
        let f: Vec<f32> = (0..600)
            .flat_map(|i| (0..d).map(move |k| ((i as f32) * std::f32::consts::TAU / 50.0 + k as f32).sin() * (1.0 + k as f32)))
            .collect();
        assert_eq!(periodicity_count(&f, d, 8), 12);
        assert_eq!(periodicity_count(&[], d, 8), 0);
    }
}

