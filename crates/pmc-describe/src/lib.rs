//! Motion description: from a primitive sequence to a program (`jump_jack x5; squat x3`) with a
//! frame span per repetition.
//!
//! * [`ctc`]: CTC loss and gradient (forward-backward, log space), greedy and prefix-beam decoding,
//!   forced alignment (Viterbi over the CTC lattice).
//! * [`features`]: the common preprocessing and per-unit features; [`model`]: the candle network;
//!   [`train`]: CTC training and training-set builders; [`pipeline`]: units to program;
//!   [`metrics`]: SeqAcc / NormED / AP.
//!
//! Library code never prints and never panics on bad input; every result is deterministic per seed.

pub mod ctc;
pub mod cv;
pub mod features;
pub mod metrics;
pub mod model;
pub mod phase;
pub mod pipeline;
pub mod recipe;
pub mod refine;
pub mod train;

/// Errors of the description model.
#[derive(Debug, thiserror::Error)]
pub enum DescribeError {
    #[error("bad input: {0}")]
    Input(String),
    #[error("transcript needs {needed} lattice positions, only {positions} available")]
    Infeasible { positions: usize, needed: usize },
    #[error("model: {0}")]
    Model(String),
}

/// Majority concept of a token list (ties: the first to reach the maximum in sorted order).
pub fn majority(tokens: &[String]) -> Option<String> {
    let mut m = std::collections::BTreeMap::new();
    for t in tokens {
        *m.entry(t.clone()).or_insert(0usize) += 1;
    }
    m.into_iter().max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0))).map(|x| x.0)
}

/// Training-free periodicity counter. The pose signal (`frames`, T x D row-major) is smoothed
/// (Gaussian, sigma 2 frames) and mean-removed; its normalised autocorrelation r(l) (summed over
/// dimensions, normalised by the energies of both overlapping parts) is computed for lags up to
/// T / 2. The period is the first local maximum after r first drops below zero that reaches at
/// least 0.7 of the highest such maximum (so a multiple of the period is not picked);
/// count = round(T / period). No zero crossing, or no maximum: 1 (a single movement).
pub fn periodicity_count(frames: &[f32], d: usize, min_lag: usize) -> usize {
    if d == 0 || frames.len() < d * 4 {
        return 0;
    }
    let t = frames.len() / d;
    let x = refine::smooth_centre(frames, d, 2.0);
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

/// Defines `$name`, which runs the `#[inline(always)]` function `$body` (same arguments and
/// result) compiled for AVX2 where the CPU has it, else as built: its loops then use wider
/// registers. Rust never fuses a multiply and an add, so the result is bit-identical either way.
macro_rules! avx2_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident / $avx:ident = $body:ident ($($a:ident: $t:ty),*) -> $r:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx($($a: $t),*) -> $r {
            $body($($a),*)
        }
        $(#[$m])*
        $vis fn $name($($a: $t),*) -> $r {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of
                // the target feature.
                return unsafe { $avx($($a),*) };
            }
            $body($($a),*)
        }
    };
}
pub(crate) use avx2_dispatch;

avx2_dispatch!(fn lane_dot / lane_dot_avx2 = lane_dot_body(a: &[f64], b: &[f64]) -> f64);

/// Period (frames) of a smoothed, centred T x D signal and its normalised autocorrelation there,
/// by the rule of [`periodicity_count`]; `None` when the autocorrelation never drops below zero
/// or has no local maximum after it does.
pub fn periodicity_period(x: &[f64], d: usize, min_lag: usize) -> Option<(usize, f64)> {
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

#[cfg(test)]
mod tests {
    #[test]
    fn periodicity_counts_a_sine() {
        // 3 joints, 600 frames, period 50 -> 12 cycles.
        let d = 6;
        let f: Vec<f32> = (0..600)
            .flat_map(|i| (0..d).map(move |k| ((i as f32) * std::f32::consts::TAU / 50.0 + k as f32).sin() * (1.0 + k as f32)))
            .collect();
        assert_eq!(super::periodicity_count(&f, d, 8), 12);
        assert_eq!(super::periodicity_count(&[], d, 8), 0);
    }
}
