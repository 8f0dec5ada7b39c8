//! Connectionist temporal classification over the 2K - 1 positions of a primitive sequence.
//!
//! Conventions: a lattice is `T` positions x `V` symbols, row-major; symbol [`BLANK`] (= 0) is the
//! CTC blank and symbols `1..V` are concepts. Labels are concept symbols (never blank).
//!
//! * [`ctc_loss`]: `-log p(L | S)` by the forward-backward recursion in log space, with its exact
//!   gradient with respect to the logits (softmax is applied inside).
//! * [`greedy_decode`], [`beam_decode`]: best path and prefix beam search.
//! * [`force_align`]: Viterbi over the CTC lattice of a given transcript: each token's span of
//!   positions and a score.
//!
//! All computations are in f64; inputs are f32 logits as a network produces them.

use crate::DescribeError;

/// Index of the CTC blank symbol.
pub const BLANK: usize = 0;

/// Label symbols of concept names: `concepts[k]` is symbol k + 1 (0 is the blank); an unknown
/// name is an error listing the known ones.
pub(crate) fn label_symbols(tokens: &[String], concepts: &[String]) -> Result<Vec<usize>, DescribeError> {
    tokens
        .iter()
        .map(|t| {
            concepts.iter().position(|c| c == t).map(|i| i + 1).ok_or_else(|| {
                DescribeError::Input(format!("unknown concept '{t}' (known: {})", concepts.join(", ")))
            })
        })
        .collect()
}

fn log_add(a: f64, b: f64) -> f64 {
    if a == f64::NEG_INFINITY {
        return b;
    }
    if b == f64::NEG_INFINITY {
        return a;
    }
    let (hi, lo) = if a > b { (a, b) } else { (b, a) };
    hi + (lo - hi).exp().ln_1p()
}

fn check_lattice(logits: &[f32], t: usize, v: usize) -> Result<(), DescribeError> {
    if v < 2 {
        return Err(DescribeError::Input(format!("lattice needs a blank and at least one concept, got {v} symbols")));
    }
    if t == 0 {
        return Err(DescribeError::Input("empty lattice (no positions)".into()));
    }
    if logits.len() != t * v {
        return Err(DescribeError::Input(format!("lattice has {} values, expected {t} x {v}", logits.len())));
    }
    if let Some(i) = logits.iter().position(|x| !x.is_finite()) {
        return Err(DescribeError::Input(format!("non-finite logit at position {}, symbol {}", i / v, i % v)));
    }
    Ok(())
}

/// Row-wise log-softmax of a T x V lattice of logits.
pub fn log_softmax(logits: &[f32], t: usize, v: usize) -> Vec<f64> {
    let mut out = vec![0.0; t * v];
    for r in 0..t {
        let row = &logits[r * v..(r + 1) * v];
        let m = row.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b)) as f64;
        let lse = m + row.iter().map(|&x| (x as f64 - m).exp()).sum::<f64>().ln();
        for k in 0..v {
            out[r * v + k] = row[k] as f64 - lse;
        }
    }
    out
}

/// Minimum number of positions needed to emit `labels` (one per token plus a blank between repeats).
pub fn min_positions(labels: &[usize]) -> usize {
    labels.len() + labels.windows(2).filter(|w| w[0] == w[1]).count()
}

fn check_labels(labels: &[usize], v: usize) -> Result<(), DescribeError> {
    if let Some(&l) = labels.iter().find(|&&l| l == BLANK || l >= v) {
        return Err(DescribeError::Input(format!("label {l} is blank or out of range 1..{v}")));
    }
    Ok(())
}

/// Checks a lattice and transcript and returns the log-softmax of the logits (T x V) with the
/// extended label sequence (blank, l1, blank, l2, ..., blank) that the loss and the alignment share.
fn lattice(logits: &[f32], t: usize, v: usize, labels: &[usize]) -> Result<(Vec<f64>, Vec<usize>), DescribeError> {
    check_lattice(logits, t, v)?;
    check_labels(labels, v)?;
    if min_positions(labels) > t {
        return Err(DescribeError::Infeasible { positions: t, needed: min_positions(labels) });
    }
    let s_n = 2 * labels.len() + 1;
    let ext = (0..s_n).map(|s| if s % 2 == 0 { BLANK } else { labels[s / 2] }).collect();
    Ok((log_softmax(logits, t, v), ext))
}

/// The loss `-ln p(labels | lattice)` and its gradient with respect to the logits (T x V).
///
/// Errors on a malformed lattice, bad labels, or a transcript too long for the lattice (T below
/// [`min_positions`]), where p = 0.
pub fn ctc_loss(logits: &[f32], t: usize, v: usize, labels: &[usize]) -> Result<(f64, Vec<f64>), DescribeError> {
    let (lp, ext) = lattice(logits, t, v, labels)?;
    let s_n = ext.len();
    let ninf = f64::NEG_INFINITY;
    let can_skip = |s: usize| s >= 2 && ext[s] != BLANK && ext[s] != ext[s - 2];
    let mut alpha = vec![ninf; t * s_n];
    alpha[0] = lp[ext[0]];
    if s_n > 1 {
        alpha[1] = lp[ext[1]];
    }
    for r in 1..t {
        for s in 0..s_n {
            let mut a = alpha[(r - 1) * s_n + s];
            if s >= 1 {
                a = log_add(a, alpha[(r - 1) * s_n + s - 1]);
            }
            if can_skip(s) {
                a = log_add(a, alpha[(r - 1) * s_n + s - 2]);
            }
            alpha[r * s_n + s] = if a == ninf { ninf } else { a + lp[r * v + ext[s]] };
        }
    }
    let mut beta = vec![ninf; t * s_n];
    beta[(t - 1) * s_n + s_n - 1] = lp[(t - 1) * v + ext[s_n - 1]];
    if s_n > 1 {
        beta[(t - 1) * s_n + s_n - 2] = lp[(t - 1) * v + ext[s_n - 2]];
    }
    for r in (0..t - 1).rev() {
        for s in 0..s_n {
            let mut b = beta[(r + 1) * s_n + s];
            if s + 1 < s_n {
                b = log_add(b, beta[(r + 1) * s_n + s + 1]);
            }
            if s + 2 < s_n && can_skip(s + 2) {
                b = log_add(b, beta[(r + 1) * s_n + s + 2]);
            }
            beta[r * s_n + s] = if b == ninf { ninf } else { b + lp[r * v + ext[s]] };
        }
    }
    let mut log_p = alpha[(t - 1) * s_n + s_n - 1];
    if s_n > 1 {
        log_p = log_add(log_p, alpha[(t - 1) * s_n + s_n - 2]);
    }
    if !log_p.is_finite() {
        return Err(DescribeError::Infeasible { positions: t, needed: min_positions(labels) });
    }
    // d(-ln p)/d z_{r,k} = y_{r,k} - (1/p) sum_{s: ext[s]=k} alpha_r(s) beta_r(s) / y_{r,k}.
    let mut grad = vec![0.0; t * v];
    let mut occ = vec![ninf; v];
    for r in 0..t {
        occ.iter_mut().for_each(|o| *o = ninf);
        for s in 0..s_n {
            let ab = alpha[r * s_n + s] + beta[r * s_n + s];
            if ab.is_finite() {
                occ[ext[s]] = log_add(occ[ext[s]], ab - lp[r * v + ext[s]]);
            }
        }
        for k in 0..v {
            let y = lp[r * v + k].exp();
            let post = if occ[k] == ninf { 0.0 } else { (occ[k] - log_p).exp() };
            grad[r * v + k] = y - post;
        }
    }
    Ok((-log_p, grad))
}

/// The loss `-ln p(c+ | lattice)` of a clip label without a count, "one or more repetitions of
/// `label`", and its gradient with respect to the logits (T x V).
///
/// The paths that collapse to c, cc, ccc, ... are exactly those over {blank, c} with at least one
/// c, so p = prod_r (y_r(blank) + y_r(c)) - prod_r y_r(blank) in closed form; the posterior of c
/// at position r is y_r(c) / (y_r(blank) + y_r(c)) * A / p and that of blank the rest, with
/// A = prod_r (y_r(blank) + y_r(c)).
pub fn ctc_loss_one_or_more(logits: &[f32], t: usize, v: usize, label: usize) -> Result<(f64, Vec<f64>), DescribeError> {
    check_lattice(logits, t, v)?;
    check_labels(&[label], v)?;
    let lp = log_softmax(logits, t, v);
    // ln(y_b + y_c) per position, ln A, and ln s_r = ln(y_c / (y_b + y_c)).
    let both: Vec<f64> = (0..t).map(|r| log_add(lp[r * v + BLANK], lp[r * v + label])).collect();
    let log_a: f64 = both.iter().sum();
    let log_s: Vec<f64> = (0..t).map(|r| lp[r * v + label] - both[r]).collect();
    // p = A (1 - prod_r (1 - s_r)). With L = sum_r ln(1 - s_r): ln p = ln A + ln(-expm1(L));
    // where every s_r is tiny L rounds to 0, and 1 - prod (1 - s_r) = sum_r s_r to first order
    // (relative error below the sum, here under 1e-12), taken in log space.
    let l: f64 = log_s.iter().map(|&ls| (-ls.exp()).ln_1p()).sum();
    let log_p = if l < -1e-12 {
        log_a + (-l.exp_m1()).ln()
    } else {
        log_a + log_s.iter().fold(f64::NEG_INFINITY, |acc, &x| log_add(acc, x))
    };
    if !log_p.is_finite() {
        return Err(DescribeError::Infeasible { positions: t, needed: 1 });
    }
    let mut grad = vec![0.0; t * v];
    for r in 0..t {
        // Posterior of c at r: s_r A / p, in log space (A / p can overflow where p is tiny).
        let post_c = (log_s[r] + log_a - log_p).exp().min(1.0);
        for k in 0..v {
            let y = lp[r * v + k].exp();
            let post = if k == label {
                post_c
            } else if k == BLANK {
                1.0 - post_c
            } else {
                0.0
            };
            grad[r * v + k] = y - post;
        }
    }
    Ok((-log_p, grad))
}

/// Collapses a path: merges repeats, then drops blanks.
pub fn collapse(path: &[usize]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut prev = usize::MAX;
    for &p in path {
        if p != prev && p != BLANK {
            out.push(p);
        }
        prev = p;
    }
    out
}

/// Best-path decoding: the argmax symbol at each position, collapsed.
pub fn greedy_decode(logits: &[f32], t: usize, v: usize) -> Result<Vec<usize>, DescribeError> {
    check_lattice(logits, t, v)?;
    let path: Vec<usize> = (0..t)
        .map(|r| {
            let row = &logits[r * v..(r + 1) * v];
            (0..v).fold(0, |best, k| if row[k] > row[best] { k } else { best })
        })
        .collect();
    Ok(collapse(&path))
}

/// Prefix beam search for the most probable label sequence (summing over alignments), keeping
/// `beam` prefixes per position. Returns the best labels and their log-probability.
pub fn beam_decode(logits: &[f32], t: usize, v: usize, beam: usize) -> Result<(Vec<usize>, f64), DescribeError> {
    check_lattice(logits, t, v)?;
    let beam = beam.max(1);
    let lp = log_softmax(logits, t, v);
    let ninf = f64::NEG_INFINITY;
    const NONE: usize = usize::MAX;
    // The beams: (prefix, log p ending in blank, log p ending in last label).
    let mut beams: Vec<(Vec<usize>, f64, f64)> = vec![(Vec::new(), 0.0, ninf)];
    for r in 0..t {
        let row = &lp[r * v..(r + 1) * v];
        let nb = beams.len();
        // Candidate prefixes of this step, each the prefix of a beam (`None`) or a beam's prefix
        // extended by a label. An extension that equals another beam's prefix is that beam's own
        // candidate: `grown[j * v + k]` is the beam whose prefix is beam j's plus k.
        let mut grown = vec![NONE; nb * v];
        for (i, (p, _, _)) in beams.iter().enumerate() {
            if let Some((&k, head)) = p.split_last() {
                if let Some(j) = beams.iter().position(|(q, _, _)| q.as_slice() == head) {
                    grown[j * v + k] = i;
                }
            }
        }
        let mut cand: Vec<(usize, Option<usize>, f64, f64)> = Vec::with_capacity(nb * v);
        let mut same_slot = vec![NONE; nb];
        let mut ext_slot = vec![NONE; nb * v];
        let mut slot_same = |i: usize, cand: &mut Vec<(usize, Option<usize>, f64, f64)>| -> usize {
            if same_slot[i] == NONE {
                same_slot[i] = cand.len();
                cand.push((i, None, ninf, ninf));
            }
            same_slot[i]
        };
        // Contributions are added in the order of the beams, then of the labels (blank first),
        // as a map from prefixes to probabilities filled in that order would add them.
        for (j, (prefix, pb, pnb)) in beams.iter().enumerate() {
            let total = log_add(*pb, *pnb);
            // Blank: prefix unchanged, now ends in blank.
            let e = slot_same(j, &mut cand);
            cand[e].2 = log_add(cand[e].2, total + row[BLANK]);
            let last = prefix.last().copied();
            for k in 1..v {
                let ext = if grown[j * v + k] != NONE {
                    slot_same(grown[j * v + k], &mut cand)
                } else {
                    if ext_slot[j * v + k] == NONE {
                        ext_slot[j * v + k] = cand.len();
                        cand.push((j, Some(k), ninf, ninf));
                    }
                    ext_slot[j * v + k]
                };
                if Some(k) == last {
                    // Repeat without blank: stays the same prefix.
                    let e = slot_same(j, &mut cand);
                    cand[e].3 = log_add(cand[e].3, pnb + row[k]);
                    // Repeat after a blank: extends the prefix.
                    cand[ext].3 = log_add(cand[ext].3, pb + row[k]);
                } else {
                    cand[ext].3 = log_add(cand[ext].3, total + row[k]);
                }
            }
        }
        let mut all: Vec<(f64, Vec<usize>, f64, f64)> = cand
            .into_iter()
            .map(|(j, k, b, nb)| {
                let mut p = beams[j].0.clone();
                p.extend(k);
                (log_add(b, nb), p, b, nb)
            })
            .collect();
        // Deterministic order: by total probability, ties by the prefix itself.
        all.sort_by(|a, b| b.0.total_cmp(&a.0).then_with(|| a.1.cmp(&b.1)));
        all.truncate(beam);
        beams = all.into_iter().map(|(_, p, b, nb)| (p, b, nb)).collect();
    }
    let (best, pb, pnb) = beams.into_iter().next().unwrap_or((Vec::new(), ninf, ninf));
    Ok((best, log_add(pb, pnb)))
}

/// One token of a forced alignment.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignedToken {
    /// The label symbol.
    pub label: usize,
    /// First and last position (inclusive) the best path spends on this token.
    pub first: usize,
    pub last: usize,
    /// Mean posterior probability of the label over its positions, in (0, 1].
    pub score: f64,
}

/// Viterbi alignment of `labels` to the lattice: the single best path that collapses to `labels`.
/// Returns one [`AlignedToken`] per label, in order, and the path's log-probability.
pub fn force_align(
    logits: &[f32],
    t: usize,
    v: usize,
    labels: &[usize],
) -> Result<(Vec<AlignedToken>, f64), DescribeError> {
    let (lp, ext) = lattice(logits, t, v, labels)?;
    let s_n = ext.len();
    let ninf = f64::NEG_INFINITY;
    let mut d = vec![ninf; t * s_n];
    let mut bp = vec![0usize; t * s_n];
    d[0] = lp[ext[0]];
    if s_n > 1 {
        d[1] = lp[ext[1]];
    }
    for r in 1..t {
        for s in 0..s_n {
            let mut best = (d[(r - 1) * s_n + s], s);
            if s >= 1 && d[(r - 1) * s_n + s - 1] > best.0 {
                best = (d[(r - 1) * s_n + s - 1], s - 1);
            }
            if s >= 2 && ext[s] != BLANK && ext[s] != ext[s - 2] && d[(r - 1) * s_n + s - 2] > best.0 {
                best = (d[(r - 1) * s_n + s - 2], s - 2);
            }
            if best.0 > ninf {
                d[r * s_n + s] = best.0 + lp[r * v + ext[s]];
                bp[r * s_n + s] = best.1;
            }
        }
    }
    let mut s = s_n - 1;
    if s_n > 1 && d[(t - 1) * s_n + s_n - 2] > d[(t - 1) * s_n + s_n - 1] {
        s = s_n - 2;
    }
    let score = d[(t - 1) * s_n + s];
    if !score.is_finite() {
        return Err(DescribeError::Infeasible { positions: t, needed: min_positions(labels) });
    }
    let mut states = vec![0usize; t];
    for r in (0..t).rev() {
        states[r] = s;
        if r > 0 {
            s = bp[r * s_n + s];
        }
    }
    let mut tokens: Vec<AlignedToken> = labels
        .iter()
        .map(|&l| AlignedToken { label: l, first: usize::MAX, last: 0, score: 0.0 })
        .collect();
    for (r, &st) in states.iter().enumerate() {
        if st % 2 == 1 {
            let tok = &mut tokens[st / 2];
            tok.first = tok.first.min(r);
            tok.last = tok.last.max(r);
            tok.score += lp[r * v + tok.label].exp();
        }
    }
    for tok in &mut tokens {
        tok.score /= (tok.last - tok.first + 1) as f64;
    }
    Ok((tokens, score))
}

/// The primitive index range (inclusive) covered by positions [first, last] of a 2K - 1 lattice:
/// position 2i is primitive i, position 2i + 1 the boundary between primitives i and i + 1.
/// A token that sits only on a boundary is given the primitive before it.
pub fn positions_to_primitives(first: usize, last: usize) -> (usize, usize) {
    let a = first.div_ceil(2);
    let b = last / 2;
    if a > b {
        (b, b)
    } else {
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_logits(t: usize, v: usize, seed: u64) -> Vec<f32> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..t * v).map(|_| rng.random_range(-2.0f32..2.0)).collect()
    }

    /// Sum over all V^T paths that collapse to `labels` (and the best one).
    fn brute(logits: &[f32], t: usize, v: usize, labels: &[usize]) -> (f64, f64, Vec<usize>) {
        let lp = log_softmax(logits, t, v);
        let mut total = 0.0;
        let mut best = (f64::NEG_INFINITY, Vec::new());
        let mut path = vec![0usize; t];
        for code in 0..v.pow(t as u32) {
            let mut c = code;
            for p in path.iter_mut() {
                *p = c % v;
                c /= v;
            }
            if collapse(&path) == labels {
                let l: f64 = (0..t).map(|r| lp[r * v + path[r]]).sum();
                total += l.exp();
                if l > best.0 {
                    best = (l, path.clone());
                }
            }
        }
        (total, best.0, best.1)
    }

    #[test]
    fn loss_matches_brute_force() {
        let cases: &[(usize, usize, &[usize])] = &[
            (1, 2, &[1]),
            (3, 2, &[1, 1]),
            (4, 3, &[1, 2]),
            (5, 3, &[1, 1, 2]),
            (5, 3, &[2]),
            (6, 3, &[1, 2, 1]),
            (5, 4, &[3, 3]),
            (4, 3, &[]),
        ];
        for (i, &(t, v, labels)) in cases.iter().enumerate() {
            let z = random_logits(t, v, i as u64);
            let (loss, _) = ctc_loss(&z, t, v, labels).unwrap();
            let (p, _, _) = brute(&z, t, v, labels);
            assert!((loss - (-p.ln())).abs() < 1e-9, "case {i}: {loss} vs {}", -p.ln());
        }
    }

    #[test]
    fn one_or_more_matches_brute_force() {
        // p(c+) is the sum over every count n >= 1 of p(c^n); c^n needs 2n - 1 positions.
        for (i, &(t, v, c)) in [(1usize, 2usize, 1usize), (3, 2, 1), (4, 3, 2), (5, 3, 1), (6, 4, 3)].iter().enumerate() {
            let z = random_logits(t, v, 100 + i as u64);
            let (loss, grad) = ctc_loss_one_or_more(&z, t, v, c).unwrap();
            let p: f64 = (1..=t.div_ceil(2)).map(|n| brute(&z, t, v, &vec![c; n]).0).sum();
            assert!((loss - (-p.ln())).abs() < 1e-9, "case {i}: {loss} vs {}", -p.ln());
            // Gradient against central differences of the loss.
            for k in 0..t * v {
                let h = 1e-3f32;
                let mut zp = z.clone();
                zp[k] += h;
                let mut zm = z.clone();
                zm[k] -= h;
                let lp = ctc_loss_one_or_more(&zp, t, v, c).unwrap().0;
                let lm = ctc_loss_one_or_more(&zm, t, v, c).unwrap().0;
                let fd = (lp - lm) / (2.0 * h as f64);
                assert!((fd - grad[k]).abs() < 1e-3, "case {i}, logit {k}: {fd} vs {}", grad[k]);
            }
        }
        // A lattice that is surely blank everywhere has p = 0 only in the limit: still finite.
        let mut z = vec![0.0f32; 3 * 3];
        for r in 0..3 {
            z[r * 3] = 30.0;
        }
        assert!(ctc_loss_one_or_more(&z, 3, 3, 1).unwrap().0.is_finite());
        // Far beyond f64's range of probabilities (y_c about e^-2000 everywhere): the loss is
        // finite (about 2000 - ln 3) and the gradient pulls c up at every position.
        let mut z = vec![0.0f32; 3 * 3];
        for r in 0..3 {
            z[r * 3] = 1000.0;
            z[r * 3 + 1] = -1000.0;
        }
        let (loss, g) = ctc_loss_one_or_more(&z, 3, 3, 1).unwrap();
        assert!((loss - (2000.0 - 3f64.ln())).abs() < 1e-6, "{loss}");
        for r in 0..3 {
            assert!((g[r * 3 + 1] + 1.0 / 3.0).abs() < 1e-9 && g.iter().all(|x| x.is_finite()), "{g:?}");
        }
        assert!(ctc_loss_one_or_more(&z, 3, 3, 0).is_err());
        assert!(ctc_loss_one_or_more(&z, 3, 3, 3).is_err());
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let (t, v) = (5, 3);
        let labels = [1, 2, 2];
        let z = random_logits(t, v, 42);
        let (_, g) = ctc_loss(&z, t, v, &labels).unwrap();
        // Brute-force loss in f64 on perturbed logits.
        let f = |zz: &[f64]| {
            // Fully in f64: log-softmax of zz, enumerate all paths.
            let mut total = 0.0;
            let mut path = vec![0usize; t];
            for code in 0..v.pow(t as u32) {
                let mut c = code;
                for p in path.iter_mut() {
                    *p = c % v;
                    c /= v;
                }
                if collapse(&path) == labels {
                    let mut l = 0.0;
                    for r in 0..t {
                        let row = &zz[r * v..(r + 1) * v];
                        let lse = row.iter().map(|x| x.exp()).sum::<f64>().ln();
                        l += row[path[r]] - lse;
                    }
                    total += l.exp();
                }
            }
            -(total.ln())
        };
        let z64: Vec<f64> = z.iter().map(|&x| x as f64).collect();
        let h = 1e-5;
        for i in 0..t * v {
            let mut zp = z64.clone();
            zp[i] += h;
            let mut zm = z64.clone();
            zm[i] -= h;
            let fd = (f(&zp) - f(&zm)) / (2.0 * h);
            assert!((fd - g[i]).abs() < 1e-6, "grad[{i}] {} vs fd {fd}", g[i]);
        }
        // Each row of the gradient sums to zero (softmax minus a distribution).
        for r in 0..t {
            let s: f64 = g[r * v..(r + 1) * v].iter().sum();
            assert!(s.abs() < 1e-9);
        }
    }

    #[test]
    fn infeasible_and_bad_input_are_errors() {
        let z = random_logits(2, 3, 1);
        assert!(matches!(ctc_loss(&z, 2, 3, &[1, 1]), Err(DescribeError::Infeasible { .. })));
        assert!(ctc_loss(&z, 2, 3, &[0]).is_err());
        assert!(ctc_loss(&z, 2, 3, &[3]).is_err());
        assert!(ctc_loss(&z, 3, 3, &[1]).is_err());
        let mut bad = z.clone();
        bad[1] = f32::NAN;
        assert!(ctc_loss(&bad, 2, 3, &[1]).is_err());
        assert!(greedy_decode(&[], 0, 3).is_err());
        assert!(force_align(&z, 2, 3, &[1, 1]).is_err());
    }

    /// A lattice from a symbol per position, with `p` on that symbol.
    fn lattice(path: &[usize], v: usize, p: f32) -> Vec<f32> {
        let mut z = vec![0.0f32; path.len() * v];
        for (r, &k) in path.iter().enumerate() {
            for j in 0..v {
                z[r * v + j] = if j == k { p.ln() } else { ((1.0 - p) / (v as f32 - 1.0)).ln() };
            }
        }
        z
    }

    #[test]
    fn greedy_on_hand_made_lattice() {
        // positions: a a _ a b b _ b  -> a a b b
        let path = [1, 1, 0, 1, 2, 2, 0, 2];
        let z = lattice(&path, 3, 0.9);
        assert_eq!(greedy_decode(&z, 8, 3).unwrap(), vec![1, 1, 2, 2]);
        assert_eq!(collapse(&[0, 0, 0]), Vec::<usize>::new());
    }

    #[test]
    fn beam_prefers_summed_probability_over_best_path() {
        // Two positions, symbols {blank, a}, p(blank) = 0.6, p(a) = 0.4 at both: the best path is
        // blank-blank (0.36, so greedy gives ""), but "a" sums aa, a_, _a = 0.16 + 2 * 0.24 = 0.64.
        let z: Vec<f32> = vec![0.6f32.ln(), 0.4f32.ln(), 0.6f32.ln(), 0.4f32.ln()];
        assert_eq!(greedy_decode(&z, 2, 2).unwrap(), Vec::<usize>::new());
        let (best, lp) = beam_decode(&z, 2, 2, 4).unwrap();
        assert_eq!(best, vec![1]);
        assert!((lp.exp() - 0.64).abs() < 1e-6);
    }

    /// The prefix beam search written with a map from prefixes to probabilities, filled in beam
    /// then label order: `beam_decode` must give exactly (bit for bit) the same at every width.
    fn beam_with_map(logits: &[f32], t: usize, v: usize, beam: usize) -> (Vec<usize>, f64) {
        let lp = log_softmax(logits, t, v);
        let ninf = f64::NEG_INFINITY;
        let mut beams: Vec<(Vec<usize>, f64, f64)> = vec![(Vec::new(), 0.0, ninf)];
        for r in 0..t {
            let row = &lp[r * v..(r + 1) * v];
            let mut next: std::collections::HashMap<Vec<usize>, (f64, f64)> = std::collections::HashMap::new();
            for (prefix, pb, pnb) in &beams {
                let total = log_add(*pb, *pnb);
                let e = next.entry(prefix.clone()).or_insert((ninf, ninf));
                e.0 = log_add(e.0, total + row[BLANK]);
                for k in 1..v {
                    let mut ext = prefix.clone();
                    ext.push(k);
                    if Some(k) == prefix.last().copied() {
                        let e = next.entry(prefix.clone()).or_insert((ninf, ninf));
                        e.1 = log_add(e.1, pnb + row[k]);
                        let e = next.entry(ext).or_insert((ninf, ninf));
                        e.1 = log_add(e.1, pb + row[k]);
                    } else {
                        let e = next.entry(ext).or_insert((ninf, ninf));
                        e.1 = log_add(e.1, total + row[k]);
                    }
                }
            }
            let mut all: Vec<(Vec<usize>, f64, f64)> = next.into_iter().map(|(k, (b, nb))| (k, b, nb)).collect();
            all.sort_by(|a, b| log_add(b.1, b.2).total_cmp(&log_add(a.1, a.2)).then_with(|| a.0.cmp(&b.0)));
            all.truncate(beam);
            beams = all;
        }
        let (best, pb, pnb) = beams.into_iter().next().unwrap();
        (best, log_add(pb, pnb))
    }

    #[test]
    fn beam_equals_the_map_formulation_at_every_width() {
        for seed in 0..30u64 {
            let (t, v) = (20 + seed as usize, 2 + (seed as usize % 5));
            let z = random_logits(t, v, 300 + seed);
            for beam in [1, 2, 3, 8, 16] {
                let (got, lp) = beam_decode(&z, t, v, beam).unwrap();
                let (want, wl) = beam_with_map(&z, t, v, beam);
                assert_eq!(got, want, "seed {seed} beam {beam}");
                assert_eq!(lp.to_bits(), wl.to_bits(), "seed {seed} beam {beam}");
            }
        }
    }

    #[test]
    fn beam_matches_brute_force_argmax() {
        for seed in 0..20u64 {
            let (t, v) = (5, 3);
            let z = random_logits(t, v, 100 + seed);
            // Enumerate all label sequences up to length t.
            let mut best = (f64::NEG_INFINITY, Vec::new());
            let mut cands: Vec<Vec<usize>> = vec![vec![]];
            for _ in 0..t {
                let mut more = Vec::new();
                for c in &cands {
                    for k in 1..v {
                        let mut n = c.clone();
                        n.push(k);
                        more.push(n);
                    }
                }
                cands.extend(more.into_iter().filter(|c| min_positions(c) <= t));
                cands.sort();
                cands.dedup();
            }
            for c in &cands {
                let (p, _, _) = brute(&z, t, v, c);
                if p.ln() > best.0 {
                    best = (p.ln(), c.clone());
                }
            }
            let (got, lp) = beam_decode(&z, t, v, 64).unwrap();
            assert_eq!(got, best.1, "seed {seed}");
            assert!((lp - best.0).abs() < 1e-9);
        }
    }

    #[test]
    fn forced_alignment_on_hand_made_lattice() {
        // 9 positions (K = 5 primitives): a a _ a _ b b b _
        let path = [1, 1, 0, 1, 0, 2, 2, 2, 0];
        let z = lattice(&path, 3, 0.8);
        let (toks, score) = force_align(&z, 9, 3, &[1, 1, 2]).unwrap();
        assert_eq!(toks.len(), 3);
        assert_eq!((toks[0].first, toks[0].last), (0, 1));
        assert_eq!((toks[1].first, toks[1].last), (3, 3));
        assert_eq!((toks[2].first, toks[2].last), (5, 7));
        assert!((score - 9.0 * 0.8f64.ln()).abs() < 1e-4);
        assert!(toks.iter().all(|t| (t.score - 0.8).abs() < 1e-4));
        // Primitive spans: positions 0-1 -> primitive 0; 3 -> boundary 1|2 -> primitive 1; 5-7 -> 3..3
        assert_eq!(positions_to_primitives(0, 1), (0, 0));
        assert_eq!(positions_to_primitives(3, 3), (1, 1));
        assert_eq!(positions_to_primitives(5, 7), (3, 3));
        assert_eq!(positions_to_primitives(4, 8), (2, 4));
        // Forcing a transcript the lattice disagrees with still aligns, with a lower score.
        let (toks2, score2) = force_align(&z, 9, 3, &[2, 1]).unwrap();
        assert!(score2 < score);
        assert!(toks2[0].last < toks2[1].first);
    }

    #[test]
    fn forced_alignment_matches_brute_force_best_path() {
        for seed in 0..10u64 {
            let (t, v) = (6, 3);
            let labels = [1, 2, 2];
            let z = random_logits(t, v, 200 + seed);
            let (_, best_lp, best_path) = brute(&z, t, v, &labels);
            let (toks, score) = force_align(&z, t, v, &labels).unwrap();
            assert!((score - best_lp).abs() < 1e-9);
            // Token spans agree with the brute-force best path's non-blank runs.
            let mut k = 0;
            let mut r = 0;
            while r < t {
                if best_path[r] != BLANK {
                    let start = r;
                    while r + 1 < t && best_path[r + 1] == best_path[start] {
                        r += 1;
                    }
                    assert_eq!((toks[k].first, toks[k].last), (start, r), "seed {seed}");
                    k += 1;
                }
                r += 1;
            }
            assert_eq!(k, labels.len());
        }
    }
}
