//! Exact dynamic time warping over an arbitrary frame cost (shared by the synthesis metrics'
//! APE / AVE alignment and concept learning's phase alignment).

/// Exact DTW between sequences of `n` and `m` frames with frame cost `cost(i, j)` and steps
/// (1,0), (0,1), (1,1): the minimal total cost and its warping path (pairs of frame indices from
/// (0, 0) to (n - 1, m - 1)). O(n m) time and memory. Ties prefer the diagonal, then the step in
/// the first sequence. `None` when a sequence is empty or the total cost is not finite.
pub fn dtw_path(n: usize, m: usize, cost: impl Fn(usize, usize) -> f64) -> Option<(f64, Vec<(usize, usize)>)> {
    if n == 0 || m == 0 {
        return None;
    }
    let mut d = vec![f64::INFINITY; n * m];
    for i in 0..n {
        for j in 0..m {
            let best = if i == 0 && j == 0 {
                0.0
            } else {
                let diag = if i > 0 && j > 0 { d[(i - 1) * m + j - 1] } else { f64::INFINITY };
                let up = if i > 0 { d[(i - 1) * m + j] } else { f64::INFINITY };
                let left = if j > 0 { d[i * m + j - 1] } else { f64::INFINITY };
                diag.min(up).min(left)
            };
            d[i * m + j] = cost(i, j) + best;
        }
    }
    if !d[n * m - 1].is_finite() {
        return None;
    }
    let mut path = vec![(n - 1, m - 1)];
    let (mut i, mut j) = (n - 1, m - 1);
    while i > 0 || j > 0 {
        let diag = if i > 0 && j > 0 { d[(i - 1) * m + j - 1] } else { f64::INFINITY };
        let up = if i > 0 { d[(i - 1) * m + j] } else { f64::INFINITY };
        let left = if j > 0 { d[i * m + j - 1] } else { f64::INFINITY };
        if diag <= up && diag <= left {
            i -= 1;
            j -= 1;
        } else if up <= left {
            i -= 1;
        } else {
            j -= 1;
        }
        path.push((i, j));
    }
    path.reverse();
    Some((d[n * m - 1], path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_path_and_refusals() {
        let a = [0.0f64, 1.0, 2.0];
        let b = [0.0f64, 0.0, 1.0, 1.0, 2.0];
        let (c, path) = dtw_path(3, 5, |i, j| (a[i] - b[j]).abs()).unwrap();
        assert_eq!(c, 0.0);
        assert_eq!(path, vec![(0, 0), (0, 1), (1, 2), (1, 3), (2, 4)]);
        assert!(dtw_path(0, 5, |_, _| 0.0).is_none());
        assert!(dtw_path(2, 2, |_, _| f64::NAN).is_none());
    }
}
