//! Description metrics, per `../shared/data/README.md`: counting MAE / OBO, SeqAcc, NormED, and
//! localisation AP at temporal IoU thresholds.

use std::collections::BTreeMap;

/// Levenshtein distance between token sequences.
pub fn edit_distance<T: PartialEq>(a: &[T], b: &[T]) -> usize {
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// Temporal IoU of half-open spans.
pub fn iou(a: (usize, usize), b: (usize, usize)) -> f64 {
    let inter = a.1.min(b.1).saturating_sub(a.0.max(b.0)) as f64;
    let uni = (a.1 - a.0.min(a.1)) as f64 + (b.1 - b.0.min(b.1)) as f64 - inter;
    if uni <= 0.0 {
        0.0
    } else {
        inter / uni
    }
}

/// A localised repetition: sequence id, span, concept, score.
#[derive(Clone, Debug)]
pub struct Detection {
    pub seq: usize,
    pub span: (usize, usize),
    pub concept: String,
    pub score: f64,
}

/// AP of one concept at one IoU threshold (all-point interpolated precision-recall area; each
/// ground truth matched at most once, detections taken by descending score).
pub fn average_precision(dets: &[&Detection], gts: &[&Detection], thr: f64) -> f64 {
    if gts.is_empty() {
        return f64::NAN;
    }
    let mut d: Vec<&&Detection> = dets.iter().collect();
    d.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.seq.cmp(&b.seq)).then(a.span.cmp(&b.span)));
    let mut used = vec![false; gts.len()];
    let mut tp = Vec::with_capacity(d.len());
    for det in d {
        let mut best = (thr, None);
        for (gi, g) in gts.iter().enumerate() {
            if g.seq == det.seq && !used[gi] {
                let o = iou(det.span, g.span);
                if o >= best.0 {
                    best = (o, Some(gi));
                }
            }
        }
        if let Some(gi) = best.1 {
            used[gi] = true;
            tp.push(true);
        } else {
            tp.push(false);
        }
    }
    let mut prec = Vec::new();
    let mut rec = Vec::new();
    let (mut ntp, mut nfp) = (0.0, 0.0);
    for &t in &tp {
        if t {
            ntp += 1.0
        } else {
            nfp += 1.0
        }
        prec.push(ntp / (ntp + nfp));
        rec.push(ntp / gts.len() as f64);
    }
    // Precision envelope, then area under the step function.
    for i in (0..prec.len().saturating_sub(1)).rev() {
        prec[i] = prec[i].max(prec[i + 1]);
    }
    let mut ap = 0.0;
    let mut r_prev = 0.0;
    for i in 0..prec.len() {
        ap += (rec[i] - r_prev) * prec[i];
        r_prev = rec[i];
    }
    ap
}

/// AP per concept at each threshold; concepts with no ground truth are left out.
pub fn map_per_concept(dets: &[Detection], gts: &[Detection], thrs: &[f64]) -> BTreeMap<String, Vec<f64>> {
    let mut concepts: Vec<&String> = gts.iter().map(|g| &g.concept).collect();
    concepts.sort();
    concepts.dedup();
    concepts
        .into_iter()
        .map(|c| {
            let d: Vec<&Detection> = dets.iter().filter(|x| &x.concept == c).collect();
            let g: Vec<&Detection> = gts.iter().filter(|x| &x.concept == c).collect();
            (c.clone(), thrs.iter().map(|&t| average_precision(&d, &g, t)).collect())
        })
        .collect()
}

/// Majority concept of a token list (ties: the first to reach the maximum in sorted order).
pub fn majority(tokens: &[String]) -> Option<String> {
    let mut m = std::collections::BTreeMap::new();
    for t in tokens {
        *m.entry(t.clone()).or_insert(0usize) += 1;
    }
    m.into_iter().max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0))).map(|x| x.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_basics() {
        assert_eq!(edit_distance(&["a", "a", "b"], &["a", "b"]), 1);
        assert_eq!(edit_distance::<u8>(&[], &[1, 2]), 2);
        assert_eq!(edit_distance(&[1, 2, 3], &[1, 2, 3]), 0);
        assert_eq!(edit_distance(&[1, 2, 3], &[3, 2, 1]), 2);
    }

    #[test]
    fn ap_perfect_and_half() {
        let g = |s: usize, a: usize, b: usize| Detection { seq: s, span: (a, b), concept: "x".into(), score: 1.0 };
        let gts = [g(0, 0, 10), g(0, 10, 20)];
        let gr: Vec<&Detection> = gts.iter().collect();
        assert!((average_precision(&gr, &gr, 0.5) - 1.0).abs() < 1e-12);
        // One good detection (high score) and one miss (low score): precision 1 at recall 0.5.
        let dets = [Detection { score: 0.9, ..g(0, 0, 10) }, Detection { score: 0.1, ..g(0, 40, 50) }];
        let dr: Vec<&Detection> = dets.iter().collect();
        assert!((average_precision(&dr, &gr, 0.5) - 0.5).abs() < 1e-12);
        assert!((iou((0, 10), (5, 15)) - 5.0 / 15.0).abs() < 1e-12);
    }
}
