//! Synthetic tests: exact recovery, DP optimality against brute force, C0 continuity,
//! determinism and bad input.

use pmc_motion::{CoordSpace, Layout, Sequence};
use pmc_primitives::segment::{segment, segment_error_direct, DpOptions};
use pmc_primitives::{extract, extract_detailed, CleanParams, ConcreteProgram, CubicBezier, Error, ExtractParams};

/// A small deterministic generator (no rand dependency needed for tests).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// A C0 piecewise-cubic sequence with the given boundaries, `j` joints.
fn piecewise(bounds: &[usize], j: usize, seed: u64) -> (Sequence, Vec<Vec<CubicBezier>>) {
    let mut rng = Lcg(seed);
    let k_n = bounds.len() - 1;
    let mut curves: Vec<Vec<CubicBezier>> = Vec::new();
    let mut start: Vec<[f64; 2]> = (0..j).map(|_| [rng.range(100.0, 400.0), rng.range(100.0, 400.0)]).collect();
    for _ in 0..k_n {
        let mut seg = Vec::new();
        for s in start.iter_mut() {
            let mut p = [*s, [0.0; 2], [0.0; 2], [0.0; 2]];
            // Strongly bent curves so every boundary is a clear change of direction.
            for k in 1..4 {
                p[k] = [s[0] + rng.range(-120.0, 120.0), s[1] + rng.range(-120.0, 120.0)];
            }
            *s = p[3];
            seg.push(CubicBezier::new(p));
        }
        curves.push(seg);
    }
    let t_n = *bounds.last().unwrap();
    let mut xy = Vec::with_capacity(t_n * j);
    for t in 0..t_n {
        let k = bounds.windows(2).position(|w| w[0] <= t && t < w[1]).unwrap();
        let u = (t - bounds[k]) as f64 / (bounds[k + 1] - bounds[k]) as f64;
        for jj in 0..j {
            xy.push(curves[k][jj].eval(u));
        }
    }
    let layout = if j == 13 { Layout::Common13 } else { Layout::BlazePose33 };
    (Sequence::from_positions(layout, xy, CoordSpace::Canonical).unwrap(), curves)
}

fn exact_params() -> ExtractParams {
    ExtractParams {
        lambda: 50.0,
        min_len: 4,
        max_len: 30,
        speed_weight: 0.0,
        speed_sigma: 0.0,
        period_prior: 0.0,
        period_prior_anchored: false,
        clean: CleanParams { enabled: false, ..CleanParams::default() },
        robust_iters: 0,
        robust_delta: 1.0,
    }
}

#[test]
fn exact_recovery_of_piecewise_cubics() {
    let bounds = [0, 12, 20, 37, 45, 60, 84, 90];
    let (seq, truth) = piecewise(&bounds, 13, 7);
    let ex = extract_detailed(&seq, &exact_params()).unwrap();
    let p = &ex.program;
    let found: Vec<usize> = std::iter::once(0).chain(p.primitives.iter().map(|q| q.end_frame)).collect();
    assert_eq!(found, bounds, "boundaries");
    assert!(p.reconstruction_error < 1e-5, "error {}", p.reconstruction_error);
    // Control points recovered too (the last endpoint is extrapolated but still exact).
    for (k, prim) in p.primitives.iter().enumerate() {
        for (c, t) in prim.curves.iter().zip(&truth[k]) {
            for q in 0..4 {
                for d in 0..2 {
                    assert!((c.points[q][d] - t.points[q][d]).abs() < 1e-4, "primitive {k}");
                }
            }
        }
    }
    // The robust default pipeline finds the same boundaries (its glitch repair may touch the
    // sharpest corners of these strongly bent curves a little).
    let mut rp = ExtractParams::default().with_lambda(50.0);
    rp.speed_weight = 0.0;
    let q = extract(&seq, &rp).unwrap();
    let found: Vec<usize> = std::iter::once(0).chain(q.primitives.iter().map(|q| q.end_frame)).collect();
    assert_eq!(found, bounds, "boundaries with cleaning and robust fit");
    assert!(q.reconstruction_error < 0.1, "error {}", q.reconstruction_error);
}

/// Every segmentation of [0, t_n) into parts with lengths in [lmin, lmax], as boundary lists.
fn compositions(t_n: usize, lmin: usize, lmax: usize) -> Vec<Vec<usize>> {
    fn rec(at: usize, t_n: usize, lmin: usize, lmax: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if at == t_n {
            out.push(cur.clone());
            return;
        }
        for l in lmin..=lmax {
            if at + l > t_n {
                break;
            }
            cur.push(at + l);
            rec(at + l, t_n, lmin, lmax, cur, out);
            cur.pop();
        }
    }
    let mut out = Vec::new();
    rec(0, t_n, lmin, lmax, &mut vec![0], &mut out);
    out
}

#[test]
fn dp_is_optimal_against_brute_force() {
    assert_eq!(compositions(7, 3, 4), vec![vec![0, 3, 7], vec![0, 4, 7]]);
    let mut rng = Lcg(11);
    for trial in 0..12 {
        let t_n = 14 + trial * 2;
        let d = 6;
        // A random walk with bends: no exact segmentation exists, so the optimum is non-trivial.
        let mut y = Vec::with_capacity(t_n * d);
        let mut pos = vec![200.0; d];
        let mut vel: Vec<f64> = (0..d).map(|_| rng.range(-5.0, 5.0)).collect();
        for _ in 0..t_n {
            for c in 0..d {
                if rng.next() < 0.15 {
                    vel[c] = rng.range(-8.0, 8.0);
                }
                pos[c] += vel[c] + rng.range(-1.0, 1.0);
                y.push(pos[c]);
            }
        }
        let bc: Vec<f64> = (0..=t_n).map(|_| rng.range(0.0, 20.0)).collect();
        let (lmin, lmax) = (3 + trial % 2, 7 + trial % 3);
        // A phase prior: a non-uniform phase (units of the wanted segment), cost 40 (dphase - 1)^2.
        let mut phase = vec![0.0];
        for _ in 0..t_n {
            let last = *phase.last().unwrap();
            phase.push(last + rng.range(0.5, 2.0) / (lmin as f64 + 1.5));
        }
        let pw = 40.0;
        for (lambda, with_lc) in [(0.0, false), (15.0, false), (200.0, false), (0.0, true), (15.0, true), (200.0, true)] {
            let lcost = |a: usize, b: usize| if with_lc { pw * (phase[b] - phase[a] - 1.0).powi(2) } else { 0.0 };
            let opt = DpOptions {
                lambda,
                min_len: lmin,
                max_len: lmax,
                boundary_cost: Some(&bc),
                phase: with_lc.then_some(&phase[..]),
                phase_weight: pw,
            };
            let scaled = |a: usize, b: usize| segment_error_direct(&y, d, a, b);
            let dp = segment(&y, d, &opt).expect("feasible");
            let mut best = f64::INFINITY;
            let mut best_b = Vec::new();
            for b in compositions(t_n, lmin, lmax) {
                let cost: f64 = b
                    .windows(2)
                    .map(|w| scaled(w[0], w[1]) + lambda + lcost(w[0], w[1]) + if w[1] < t_n { bc[w[1]] } else { 0.0 })
                    .sum();
                if cost < best - 1e-9 {
                    best = cost;
                    best_b = b;
                }
            }
            assert!((dp.cost - best).abs() < 1e-6 * best.max(1.0), "trial {trial} lambda {lambda}: dp {} brute {}", dp.cost, best);
            let dp_direct: f64 = dp
                .bounds
                .windows(2)
                .map(|w| scaled(w[0], w[1]) + lambda + lcost(w[0], w[1]) + if w[1] < t_n { bc[w[1]] } else { 0.0 })
                .sum();
            assert!((dp_direct - best).abs() < 1e-6 * best.max(1.0), "dp segmentation {:?} vs {:?}", dp.bounds, best_b);
        }
    }
}

#[test]
fn final_program_is_c0_continuous_on_noisy_input() {
    let bounds = [0, 15, 31, 50, 64, 80];
    let (seq, _) = piecewise(&bounds, 33, 3);
    let mut rng = Lcg(5);
    let noisy = seq.map_positions(|_, _, p| [p[0] + rng.range(-6.0, 6.0), p[1] + rng.range(-6.0, 6.0)]);
    let p = extract(&noisy, &ExtractParams::default()).unwrap();
    p.validate().unwrap();
    assert!(p.len() >= 2);
    assert_eq!(p.max_boundary_gap(), 0.0, "boundary points must be shared exactly");
    // Executed frames at each boundary equal the previous curve's u = 1 point.
    let exec = p.execute().unwrap();
    for w in p.primitives.windows(2) {
        let t = w[1].start_frame;
        for (jj, c) in w[0].curves.iter().enumerate() {
            let (a, b) = (c.eval(1.0), exec.get(t, jj));
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
        }
    }
    // Noise of +-6 (mean L2 ~3.5): the fit should stay within that.
    assert!(p.reconstruction_error < 4.5, "{}", p.reconstruction_error);
}

#[test]
fn extraction_is_deterministic_and_json_round_trips() {
    let (seq, _) = piecewise(&[0, 9, 25, 41, 60], 33, 9);
    let mut rng = Lcg(1);
    let noisy = seq.map_positions(|_, _, p| [p[0] + rng.range(-3.0, 3.0), p[1] + rng.range(-3.0, 3.0)]);
    let a = extract(&noisy, &ExtractParams::default()).unwrap();
    let b = extract(&noisy, &ExtractParams::default()).unwrap();
    assert!(a == b, "two runs differ");
    let js = a.to_json().unwrap();
    assert_eq!(js, b.to_json().unwrap());
    let v: serde_json::Value = serde_json::from_str(&js).unwrap();
    // Keys in the documented order.
    let pos: Vec<usize> = ["\"name\"", "\"layout\"", "\"fps\"", "\"num_frames\"", "\"primitives\"", "\"reconstruction_error\""]
        .iter()
        .map(|k| js.find(k).unwrap_or_else(|| panic!("{k} missing")))
        .collect();
    assert!(pos.windows(2).all(|w| w[0] < w[1]), "{pos:?}");
    assert_eq!(v.as_object().unwrap().len(), 6);
    assert_eq!(v["layout"], "blazepose33");
    let p0 = &v["primitives"][0];
    assert_eq!(p0["curves"].as_array().unwrap().len(), 33);
    assert_eq!(p0["curves"][0].as_array().unwrap().len(), 4);
    assert_eq!(p0["curves"][0][0].as_array().unwrap().len(), 2);
    let back = ConcreteProgram::from_json(&js).unwrap();
    assert_eq!(back.len(), a.len());
    for (p, q) in back.primitives.iter().zip(&a.primitives) {
        assert_eq!((p.start_frame, p.end_frame), (q.start_frame, q.end_frame));
        for (c, d) in p.curves.iter().zip(&q.curves) {
            for k in 0..4 {
                assert!((c.points[k][0] - d.points[k][0]).abs() < 1e-9 && (c.points[k][1] - d.points[k][1]).abs() < 1e-9);
            }
        }
    }
    assert!(a.to_text(false).lines().count() == a.len() + 1);
    assert!(format!("{a:#}").contains("left_wrist"));
}

fn seq_of(frames: usize) -> Sequence {
    let xy: Vec<[f64; 2]> = (0..frames * 13).map(|i| [(i % 13) as f64 * 10.0 + (i / 13) as f64, 100.0]).collect();
    Sequence::from_positions(Layout::Common13, xy, CoordSpace::Canonical).unwrap()
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let p = ExtractParams::default();
    // Empty.
    let empty = Sequence::from_positions(Layout::Common13, vec![], CoordSpace::Canonical).unwrap();
    assert_eq!(extract(&empty, &p), Err(Error::Empty));
    // Too short for min_len.
    assert!(matches!(extract(&seq_of(3), &p), Err(Error::TooShort { frames: 3, min_len: 4 })));
    // A joint that is never detected.
    let s = seq_of(20);
    let mut xy = s.positions().to_vec();
    let mut conf = s.confidences().to_vec();
    for t in 0..20 {
        xy[t * 13 + 5] = [f64::NAN, f64::NAN];
        conf[t * 13 + 5] = 0.0;
    }
    let s = Sequence::new(Layout::Common13, xy, conf, CoordSpace::Canonical).unwrap();
    let e = extract(&s, &p).unwrap_err();
    assert!(matches!(e, Error::Motion(_)) && e.to_string().contains("left_wrist"), "{e}");
    // Nothing detected at all.
    let none = Sequence::new(Layout::Common13, vec![[f64::NAN; 2]; 13 * 10], vec![0.0; 13 * 10], CoordSpace::Canonical).unwrap();
    assert_eq!(extract(&none, &p), Err(Error::NoDetections { frames: 10 }));
    // No feasible segmentation: 11 frames with lengths in [6, 8].
    let q = ExtractParams::default().with_lengths(6, 8);
    assert!(matches!(extract(&seq_of(11), &q), Err(Error::NoSegmentation { .. })));
    // Bad parameters.
    let s = seq_of(30);
    for bad in [
        ExtractParams::default().with_lambda(f64::NAN),
        ExtractParams::default().with_lambda(-1.0),
        ExtractParams::default().with_lengths(2, 10),
        ExtractParams::default().with_lengths(10, 5),
        ExtractParams { robust_delta: 0.0, ..ExtractParams::default() },
        ExtractParams { speed_weight: f64::INFINITY, ..ExtractParams::default() },
        ExtractParams { speed_weight: 1.0, ..ExtractParams::default() },
        ExtractParams { speed_sigma: -1.0, ..ExtractParams::default() },
        ExtractParams { period_prior: f64::NAN, ..ExtractParams::default() },
        ExtractParams { period_prior: -1.0, ..ExtractParams::default() },
        ExtractParams { clean: CleanParams { half_window: 0, ..CleanParams::default() }, ..ExtractParams::default() },
    ] {
        assert!(matches!(extract(&s, &bad), Err(Error::InvalidParams(_))), "{bad:?}");
    }
    // A whole frame missing, and a constant sequence, are fine.
    let mut xy = s.positions().to_vec();
    let mut conf = s.confidences().to_vec();
    for jj in 0..13 {
        xy[4 * 13 + jj] = [f64::NAN, f64::NAN];
        conf[4 * 13 + jj] = 0.0;
    }
    let holed = Sequence::new(Layout::Common13, xy, conf, CoordSpace::Canonical).unwrap();
    assert!(extract(&holed, &p).is_ok());
    let flat = Sequence::from_positions(Layout::Common13, vec![[256.0, 256.0]; 13 * 25], CoordSpace::Canonical).unwrap();
    let f = extract(&flat, &p).unwrap();
    assert!(f.reconstruction_error < 1e-9);
    // Invalid programs from files are rejected.
    let mut prog = extract(&s, &p).unwrap();
    prog.num_frames += 1;
    assert!(matches!(prog.validate(), Err(Error::InvalidProgram(_))));
    assert!(ConcreteProgram::from_json("{\"name\": 1}").is_err());
}

#[test]
fn period_estimate_and_major_joints() {
    assert_eq!(pmc_primitives::major_joints(Layout::BlazePose33).len(), 12);
    assert_eq!(pmc_primitives::major_joints(Layout::Common13).len(), 12);
    // 13 joints oscillating with period 25 frames (plus a slower drift): the estimate is 25.
    let j = 13;
    let xy: Vec<[f64; 2]> = (0..300)
        .flat_map(|t| {
            (0..j).map(move |k| {
                let ph = 2.0 * std::f64::consts::PI * t as f64 / 25.0 + 0.3 * k as f64;
                [200.0 + 40.0 * ph.sin() + 0.05 * t as f64, 250.0 + 30.0 * ph.cos() + k as f64]
            })
        })
        .collect();
    let joints: Vec<usize> = (0..j).collect();
    let p = pmc_primitives::estimate_period(&xy, j, &joints).unwrap();
    assert!((p - 25.0).abs() <= 1.0, "period {p}");
    // White-ish noise has no period.
    let mut rng = Lcg(3);
    let noise: Vec<[f64; 2]> = (0..300 * j).map(|_| [rng.range(0.0, 100.0), rng.range(0.0, 100.0)]).collect();
    assert_eq!(pmc_primitives::estimate_period(&noise, j, &joints), None);
}

/// A periodic motion with a tempo change: the anchored phase counts its cycles, the prior keeps
/// the same number of primitives per cycle, and a config saved before the prior existed loads
/// with it off.
#[test]
fn period_prior_phase_and_old_configs() {
    use pmc_primitives::{estimate_period, estimate_phase, major_joints};
    // 13 joints; cycles of 30 frames, then of 40 (phase accumulates, no jump).
    let mut phase = 0.0f64;
    let mut xy = Vec::new();
    let mut rng = Lcg(3);
    let n_cycles_30 = 8;
    let t_n = 30 * n_cycles_30 + 40 * 6;
    for t in 0..t_n {
        let step = if t < 30 * n_cycles_30 { 1.0 / 30.0 } else { 1.0 / 40.0 };
        for jj in 0..13 {
            let a = 2.0 * std::f64::consts::PI * phase;
            let amp = 20.0 + 3.0 * jj as f64;
            xy.push([200.0 + amp * a.sin() + rng.range(-1.0, 1.0), 150.0 + 10.0 * jj as f64 + amp * (a + 0.3).cos() + rng.range(-1.0, 1.0)]);
        }
        phase += step;
    }
    let seq = Sequence::from_positions(Layout::Common13, xy.clone(), CoordSpace::Canonical).unwrap();
    let major = major_joints(Layout::Common13);
    let p = estimate_period(&xy, 13, &major);
    let cp = estimate_phase(&xy, 13, &major, p).expect("periodic");
    let cycles = cp.phase[t_n] - cp.phase[0];
    assert!((cycles - 14.0).abs() < 0.6, "{cycles} cycles, anchors {:?}", cp.anchors);
    assert!(cp.irregularity < 0.2, "irregularity {}", cp.irregularity);
    // Deterministic.
    assert_eq!(estimate_phase(&xy, 13, &major, p), Some(cp.clone()));
    // With the prior, the interior cycles (between anchors) all get the same primitive count.
    let params = ExtractParams { period_prior: 32.0, period_prior_anchored: true, ..ExtractParams::default() };
    let prog = extract(&seq, &params).unwrap();
    prog.validate().unwrap();
    let cyc: Vec<(usize, usize)> = cp.anchors.windows(2).map(|w| (w[0].round() as usize, w[1].round() as usize)).collect();
    let spans: Vec<(usize, usize)> = prog.primitives.iter().map(|q| (q.start_frame, q.end_frame)).collect();
    let counts = pmc_primitives::stats::primitives_per_repetition(&spans, &cyc);
    let (m, at) = pmc_primitives::stats::mode(&counts).unwrap();
    assert!(at * 10 >= counts.len() * 8, "counts {counts:?} (mode {m})");
    // No cycles in a non-periodic motion: no phase, and the prior does nothing.
    let line: Vec<[f64; 2]> = (0..200).flat_map(|t| (0..13).map(move |jj| [100.0 + t as f64, 100.0 + jj as f64 * 9.0])).collect();
    assert_eq!(estimate_phase(&line, 13, &major, None), None);
    // A config saved before the prior existed (no period_prior* fields) loads with it off.
    let mut v = serde_json::to_value(ExtractParams::default()).unwrap();
    for k in ["period_prior", "period_prior_anchored"] {
        v.as_object_mut().unwrap().remove(k);
    }
    let old: ExtractParams = serde_json::from_value(v).unwrap();
    assert_eq!((old.period_prior, old.period_prior_anchored), (0.0, false));
    old.validate().unwrap();
}

/// The bundled model's saved parameter set (`models/default/config.json`), with the six options
/// earlier versions had at their off values.
const BUNDLED_SAVED: &str = r#"{"clean": {"enabled": true, "frame_fraction": 0.5, "half_window": 3, "k": 3.0, "min_dev": 10.0},
    "dp_minor_weight": 1.0, "dp_smooth_sigma": 0.0, "lambda": 20000.0, "length_exponent": 0.0, "max_len": 30,
    "min_len": 4, "minima_bonus": 0.0, "period_prims": 0.0, "period_prior": 0.0, "period_prior_anchored": true,
    "period_prior_len": 0.0, "robust_delta": 1.0, "robust_iters": 5, "speed_sigma": 2.0, "speed_weight": 0.3}"#;

#[test]
fn saved_parameters_load_with_removed_options_off() {
    let saved: serde_json::Value = serde_json::from_str(BUNDLED_SAVED).unwrap();
    let p = ExtractParams::from_saved(&saved).unwrap();
    let want = ExtractParams { lambda: 20000.0, period_prior: 0.0, period_prior_anchored: true, ..ExtractParams::default() };
    assert_eq!(p, want);
    // The prior is off, so the anchoring flag does not matter: the same as without the prior.
    assert_eq!(ExtractParams { period_prior_anchored: true, ..ExtractParams::without_period_prior() }, p);
    // Integers for the off values are fine too (JSON does not distinguish 1 from 1.0).
    let mut v = saved.clone();
    v["dp_minor_weight"] = serde_json::json!(1);
    v["minima_bonus"] = serde_json::json!(0);
    assert_eq!(ExtractParams::from_saved(&v).unwrap(), want);
    // A set without the removed keys at all, and today's own serialisation, load as they are.
    let mut v = saved.clone();
    for (k, _) in pmc_primitives::REMOVED_OPTIONS {
        v.as_object_mut().unwrap().remove(k);
    }
    assert_eq!(ExtractParams::from_saved(&v).unwrap(), want);
    let d = ExtractParams::default();
    assert_eq!(ExtractParams::from_saved(&serde_json::to_value(d).unwrap()).unwrap(), d);
}

#[test]
fn saved_parameters_with_a_removed_option_on_are_refused() {
    let saved: serde_json::Value = serde_json::from_str(BUNDLED_SAVED).unwrap();
    for (k, on) in [
        ("dp_smooth_sigma", serde_json::json!(1.5)),
        ("dp_minor_weight", serde_json::json!(0.2)),
        ("length_exponent", serde_json::json!(1.0)),
        ("period_prims", serde_json::json!(3.0)),
        ("minima_bonus", serde_json::json!(0.2)),
        ("period_prior_len", serde_json::json!(8.0)),
        ("minima_bonus", serde_json::json!(null)),
        ("dp_minor_weight", serde_json::json!("1")),
    ] {
        let mut v = saved.clone();
        v[k] = on.clone();
        let e = ExtractParams::from_saved(&v).unwrap_err();
        assert!(matches!(e, Error::InvalidParams(_)), "{k}: {e:?}");
        let msg = e.to_string();
        assert!(msg.contains(&format!("`{k}` = {on}")) && msg.contains("no longer has") && msg.contains("retrain"), "{msg}");
        assert_eq!(msg.lines().count(), 1, "{msg}");
    }
    let mut v = saved.clone();
    v["minima_bonus"] = serde_json::json!(0.2);
    assert_eq!(
        ExtractParams::from_saved(&v).unwrap_err().to_string(),
        "invalid parameters: saved extraction parameters set `minima_bonus` = 0.2, an option pmc no longer has; retrain the model with this version"
    );
}

#[test]
fn saved_parameters_are_completed_from_the_baseline_and_validated() {
    let saved: serde_json::Value = serde_json::from_str(BUNDLED_SAVED).unwrap();
    let base = ExtractParams::unsaved_baseline();
    // Lacking the prior's fields: the baseline's values (prior off), not today's default (on).
    let mut v = saved.clone();
    v.as_object_mut().unwrap().remove("period_prior");
    let p = ExtractParams::from_saved(&v).unwrap();
    assert_eq!(p.period_prior, base.period_prior);
    assert_eq!(p.period_prior, 0.0);
    assert_ne!(p.period_prior, ExtractParams::default().period_prior);
    v.as_object_mut().unwrap().remove("period_prior_anchored");
    assert_eq!(ExtractParams::from_saved(&v).unwrap().period_prior_anchored, base.period_prior_anchored);
    // A partial nested object is completed field by field; saved values win.
    let v = serde_json::json!({"lambda": 12345.0, "clean": {"k": 4.0}});
    let p = ExtractParams::from_saved(&v).unwrap();
    assert_eq!(p, ExtractParams { lambda: 12345.0, clean: CleanParams { k: 4.0, ..base.clean }, ..base });
    // An empty set is the baseline.
    assert_eq!(ExtractParams::from_saved(&serde_json::json!({})).unwrap(), base);
    // Invalid values, wrong types and non-objects are errors, never panics.
    let mut v = saved.clone();
    v["min_len"] = serde_json::json!(2);
    let e = ExtractParams::from_saved(&v).unwrap_err();
    assert!(matches!(e, Error::InvalidParams(_)) && e.to_string().contains("min_len"), "{e}");
    let mut v = saved.clone();
    v["lambda"] = serde_json::json!("big");
    assert!(matches!(ExtractParams::from_saved(&v), Err(Error::Json(_))));
    for bad in [serde_json::json!(null), serde_json::json!(3), serde_json::json!([1, 2])] {
        let e = ExtractParams::from_saved(&bad).unwrap_err();
        assert!(matches!(e, Error::Json(_)) && e.to_string().contains("JSON object"), "{e}");
    }
}
