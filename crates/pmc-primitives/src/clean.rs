//! Glitch repair for noisy keypoints, before segmentation.
//!
//! RepCount's keypoints were min-max normalised per frame upstream, so one badly detected landmark
//! (a hand thrown off by a few hundred pixels) also rescales every other landmark of that frame,
//! and single landmarks jump for a frame or two. A cubic per joint cannot and should not follow
//! such spikes, and least squares would let them bend the whole segment. Two repairs, both local in
//! time:
//!
//! * **Point glitches** (a Hampel filter per joint, in 2D): a joint whose position is further than
//!   `max(k * sigma, min_dev)` from the component-wise median of its own positions in a window of
//!   `2 * half_window + 1` frames is replaced by linear interpolation between the nearest unflagged frames of that joint; sigma is 1.4826 x the median distance
//!   from the window's points to the window median (a robust standard deviation).
//! * **Frame glitches**: when more than `frame_fraction` of a frame's joints are flagged, the frame
//!   as a whole is distorted (rescaled); all its joints are then replaced by linear interpolation
//!   between the nearest unflagged frames.
//!
//! Missing points must have been interpolated first (the input is fully finite).

/// Options of the glitch repair.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CleanParams {
    /// Whether to repair at all (false: the cleaned input is the interpolated input).
    pub enabled: bool,
    /// Half-width of the median window in frames.
    pub half_window: usize,
    /// Threshold in robust standard deviations.
    pub k: f64,
    /// Smallest deviation (canonical units) ever treated as a glitch.
    pub min_dev: f64,
    /// Fraction of flagged joints above which the whole frame is re-interpolated.
    pub frame_fraction: f64,
}

impl Default for CleanParams {
    fn default() -> CleanParams {
        CleanParams { enabled: true, half_window: 3, k: 3.0, min_dev: 10.0, frame_fraction: 0.5 }
    }
}

/// What the repair changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CleanReport {
    /// Joint positions replaced by their window median.
    pub points_repaired: usize,
    /// Frames re-interpolated as a whole.
    pub frames_repaired: usize,
}

/// Compare-exchange pairs of a sorting network for 7 values (16 pairs, depth 6).
const SORT7: [(usize, usize); 16] =
    [(0, 6), (2, 3), (4, 5), (0, 2), (1, 4), (3, 6), (0, 1), (2, 5), (3, 4), (1, 2), (4, 6), (2, 3), (4, 5), (1, 2), (3, 4), (5, 6)];

/// The median of 7 values through [`SORT7`]: no data-dependent branches (the default window).
/// Each step keeps the pair's two values, so the sorted values, and the median, are those of any
/// other sort.
fn median7(v: &[f64]) -> f64 {
    let mut a: [f64; 7] = v.try_into().expect("7 values");
    for (i, j) in SORT7 {
        let (x, y) = (a[i], a[j]);
        let swap = x > y;
        a[i] = if swap { y } else { x };
        a[j] = if swap { x } else { y };
    }
    a[3]
}

/// The median of a window (sorted in place unless it has 7 values).
fn median_in_place(v: &mut [f64]) -> f64 {
    if v.len() == 7 {
        median7(v)
    } else {
        median_by_insertion(v)
    }
}

/// The median of a window after sorting it in place by insertion (deterministic; for the short
/// windows at a sequence's ends).
fn median_by_insertion(v: &mut [f64]) -> f64 {
    for i in 1..v.len() {
        let x = v[i];
        let mut k = i;
        while k > 0 && v[k - 1] > x {
            v[k] = v[k - 1];
            k -= 1;
        }
        v[k] = x;
    }
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Joint jj at frame s, linearly interpolated between frames `left` and `right` of `xy`.
fn lerp_between(xy: &[[f64; 2]], j: usize, jj: usize, s: usize, left: Option<usize>, right: Option<usize>) -> [f64; 2] {
    match (left, right) {
        (Some(l), Some(r)) => {
            let u = (s - l) as f64 / (r - l) as f64;
            let (pl, pr) = (xy[l * j + jj], xy[r * j + jj]);
            [pl[0] + u * (pr[0] - pl[0]), pl[1] + u * (pr[1] - pl[1])]
        }
        (Some(l), None) => xy[l * j + jj],
        (None, Some(r)) => xy[r * j + jj],
        (None, None) => xy[s * j + jj],
    }
}

/// Repairs frame-major, fully finite positions `xy` (T x `j`) in place.
pub fn repair(xy: &mut [[f64; 2]], j: usize, p: &CleanParams) -> CleanReport {
    let mut rep = CleanReport::default();
    if !p.enabled || j == 0 || xy.len() < j {
        return rep;
    }
    let t_n = xy.len() / j;
    let h = p.half_window;
    let src = xy.to_vec();
    let mut flagged = vec![false; xy.len()];
    let (mut wx, mut wy, mut wd) = (Vec::with_capacity(2 * h + 1), Vec::with_capacity(2 * h + 1), Vec::with_capacity(2 * h + 1));
    for jj in 0..j {
        for t in 0..t_n {
            let (lo, hi) = (t.saturating_sub(h), (t + h + 1).min(t_n));
            wx.clear();
            wy.clear();
            for s in lo..hi {
                let q = src[s * j + jj];
                wx.push(q[0]);
                wy.push(q[1]);
            }
            let med = [median_in_place(&mut wx), median_in_place(&mut wy)];
            wd.clear();
            for s in lo..hi {
                let q = src[s * j + jj];
                wd.push(((q[0] - med[0]).powi(2) + (q[1] - med[1]).powi(2)).sqrt());
            }
            let sigma = 1.4826 * median_in_place(&mut wd);
            let q = src[t * j + jj];
            let d = ((q[0] - med[0]).powi(2) + (q[1] - med[1]).powi(2)).sqrt();
            if d > (p.k * sigma).max(p.min_dev) {
                flagged[t * j + jj] = true;
                rep.points_repaired += 1;
            }
        }
        // Repair each flagged run of this joint by linear interpolation between its nearest
        // unflagged frames (holding the end values at the sequence's ends).
        let mut t = 0;
        while t < t_n {
            if !flagged[t * j + jj] {
                t += 1;
                continue;
            }
            let a = t;
            while t < t_n && flagged[t * j + jj] {
                t += 1;
            }
            let (left, right) = (a.checked_sub(1), (t < t_n).then_some(t));
            for s in a..t {
                xy[s * j + jj] = lerp_between(&src, j, jj, s, left, right);
            }
        }
    }
    // Whole-frame glitches: re-interpolate between the nearest good frames.
    let bad: Vec<bool> = (0..t_n)
        .map(|t| flagged[t * j..(t + 1) * j].iter().filter(|&&f| f).count() as f64 > p.frame_fraction * j as f64)
        .collect();
    let mut t = 0;
    while t < t_n {
        if !bad[t] {
            t += 1;
            continue;
        }
        let a = t; // first bad
        while t < t_n && bad[t] {
            t += 1;
        }
        let b = t; // first good after the run (or t_n)
        rep.frames_repaired += b - a;
        let left = a.checked_sub(1);
        let right = (b < t_n).then_some(b);
        for s in a..b {
            for jj in 0..j {
                xy[s * j + jj] = lerp_between(xy, j, jj, s, left, right);
            }
        }
    }
    rep
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_seven_is_the_sorted_middle() {
        // Every 0-1 input (the 0-1 principle: a network that sorts these sorts everything).
        for bits in 0u32..128 {
            let v: Vec<f64> = (0..7).map(|i| ((bits >> i) & 1) as f64).collect();
            let mut s = v.clone();
            s.sort_by(|a, b| a.total_cmp(b));
            assert_eq!(median7(&v), s[3], "{v:?}");
        }
        // Values with ties: bit-identical to the insertion sort the other windows use.
        let mut x = 12345u64;
        for _ in 0..2000 {
            let v: Vec<f64> = (0..7)
                .map(|_| {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    ((x >> 33) % 9) as f64 * 0.5 - 2.0
                })
                .collect();
            assert_eq!(median_in_place(&mut v.clone()).to_bits(), median_by_insertion(&mut v.clone()).to_bits(), "{v:?}");
        }
    }

    #[test]
    fn spike_is_removed_smooth_motion_kept() {
        let j = 2;
        let mut xy: Vec<[f64; 2]> = (0..40).flat_map(|t| [[t as f64 * 2.0, 100.0], [50.0, t as f64]]).collect();
        let clean = xy.clone();
        xy[20 * j] = [300.0, 400.0];
        let rep = repair(&mut xy, j, &CleanParams::default());
        assert_eq!(rep.points_repaired, 1);
        for (a, b) in xy.iter().zip(&clean) {
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9, "{a:?} {b:?}");
        }
    }
}
