//! Measures extraction on a RepCount-layout dataset for a grid of parameters.
//!
//! `cargo run --release -p pmc-primitives --example sweep -- DATASET [lambda,min,max,speed_weight,iters,clean]...`
//! A set may also (or only) hold `name=value` items after the positional ones: lambda, min, max,
//! sw, iters, clean (0/1), speed_sigma, min_dev, prior, anchored (0/1) (e.g. `prior=8,anchored=0`).
//! With no parameter sets it measures the defaults. `baseline` measures plain cubic fits on fixed
//! 8-frame pieces (the reference numbers).

use pmc_primitives::{stats, ExtractParams, PinvCache, StatsAccumulator};
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(args.first().cloned().unwrap_or_else(|| "../shared/data/repcount_dev".into()));
    let ds = match pmc_io::read_repcount(&dir) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let sets: Vec<String> = args.iter().skip(1).cloned().collect();
    if sets.iter().any(|s| s == "baseline") {
        baseline(&ds, None);
        baseline(&ds, Some(pmc_motion::Layout::Coco17));
        baseline(&ds, Some(pmc_motion::Layout::Common13));
        return;
    }
    let sets = if sets.is_empty() { vec!["default".to_string()] } else { sets };
    println!("set | lambda min max sw it clean | err_raw mean/med/p90 | err_clean mean/med | prim/rep median mean | at-mode | frames/prim | s | extraction frames/s wall (thread cpu) | repaired");
    for s in sets {
        let mut p = ExtractParams::default();
        if s != "default" {
            // Positional values first, then any `name=value` (prior, lambda, ...).
            let (pos, named): (Vec<&str>, Vec<&str>) = s.split(',').partition(|x| !x.contains('='));
            let v: Vec<f64> = pos.iter().map(|x| x.parse().expect("number")).collect();
            assert!(v.len() <= 6, "at most 6 positional values (lambda,min,max,speed_weight,iters,clean), got {s}; use name=value for the others");
            let v = if v.is_empty() { vec![p.lambda, p.min_len as f64, p.max_len as f64] } else { v };
            p.lambda = v[0];
            p.min_len = v[1] as usize;
            p.max_len = v[2] as usize;
            if v.len() > 3 { p.speed_weight = v[3]; }
            if v.len() > 4 { p.robust_iters = v[4] as usize; }
            if v.len() > 5 { p.clean.enabled = v[5] != 0.0; }
            for kv in named {
                let (k, x) = kv.split_once('=').unwrap();
                let x: f64 = x.parse().expect("number");
                match k {
                    "lambda" => p.lambda = x,
                    "min" => p.min_len = x as usize,
                    "max" => p.max_len = x as usize,
                    "sw" => p.speed_weight = x,
                    "iters" => p.robust_iters = x as usize,
                    "clean" => p.clean.enabled = x != 0.0,
                    "speed_sigma" => p.speed_sigma = x,
                    "min_dev" => p.clean.min_dev = x,
                    "prior" => p.period_prior = x,
                    "anchored" => p.period_prior_anchored = x != 0.0,
                    _ => panic!("unknown parameter {k}"),
                }
            }
        }
        let t0 = Instant::now();
        let mut acc = StatsAccumulator::new();
        let (mut extract_s, mut extract_cpu) = (0.0, 0.0);
        for it in &ds.items {
            let (te, ce) = (Instant::now(), thread_cpu_seconds());
            let res = match (std::env::var_os("SWEEP_ORACLE"), it.labels.as_ref()) {
                (Some(_), Some(l)) => pmc_primitives::extract_detailed_with_cycles(&it.sequence, &p, &l.cycles),
                _ => pmc_primitives::extract_detailed(&it.sequence, &p),
            };
            extract_s += te.elapsed().as_secs_f64();
            extract_cpu += thread_cpu_seconds() - ce;
            let ex = match res {
                Ok(ex) => ex,
                Err(pmc_primitives::Error::NoDetections { .. }) => continue,
                Err(e) => panic!("{}: {e}", it.sequence.source.name),
            };
            let st = acc.add(&ex, it.labels.as_ref());
            if std::env::var_os("SWEEP_VERBOSE").is_some() {
                if let Some(l) = it.labels.as_ref() {
                    let lens: Vec<usize> = l.cycles.iter().map(|c| c.1 - c.0).collect();
                    let j = ex.cleaned.num_joints();
                    let major = pmc_primitives::major_joints(ex.cleaned.layout());
                    let period = pmc_primitives::estimate_period(ex.cleaned.positions(), j, &major);
                    // Estimated cycles over the labelled span (vs the number of repetitions).
                    let cp = pmc_primitives::estimate_phase(ex.cleaned.positions(), j, &major, period);
                    let est = cp.as_ref().map(|c| {
                        let ph = &c.phase;
                        let (s0, e0) = (l.cycles[0].0, l.cycles[l.cycles.len() - 1].1.min(ph.len() - 1));
                        format!("{:.1} cycle {:.1} irr {:.3}", ph[e0] - ph[s0], c.cycle, c.irregularity)
                    });
                    if std::env::var("SWEEP_ANCHORS").is_ok_and(|n| n == st.name) {
                        if let Some(c) = &cp {
                            let an: Vec<usize> = c.anchors.iter().map(|a| a.round() as usize).collect();
                            println!("  anchors {an:?}\n  starts  {:?}", l.cycles.iter().map(|c| c.0).collect::<Vec<_>>());
                        }
                    }
                    println!(
                        "  {} period {:?} est-cycles {:?} reps {} mode {:?} at {}/{} counts {:?} lens {:?}",
                        st.name, period, est, l.cycles.len(), st.repetition_mode, st.repetitions_at_mode,
                        st.primitives_per_repetition.len(), st.primitives_per_repetition, lens
                    );
                }
            }
        }
        let el = t0.elapsed().as_secs_f64();
        let d = acc.finish();
        let seq_med = {
            let mut v: Vec<f64> = acc.per_sequence().iter().map(|s| s.error_raw_mean).collect();
            v.sort_by(|a, b| a.total_cmp(b));
            v[v.len() / 2]
        };
        println!(
            "{s} | {} {} {} {} {} {} | {:.2}/{:.2}/{:.2} (pt-median {:.2} seq-median {:.2}) | {:.2}/{:.2} | {} {:.2} | {:.3} | {:.1} | {:.2} | {:.0} frames/s (cpu {:.0}) | repaired pts {} frames {}",
            p.lambda, p.min_len, p.max_len, p.speed_weight, p.robust_iters, p.clean.enabled,
            d.error_raw_mean, d.error_raw_median, d.error_raw_p90, d.error_raw_point_median, seq_med, d.error_clean_mean, d.error_clean_median,
            d.primitives_per_repetition_median, d.primitives_per_repetition_mean, d.repetitions_at_mode_fraction,
            d.mean_primitive_frames, el, d.frames as f64 / extract_s, d.frames as f64 / extract_cpu, d.points_repaired, d.frames_repaired
        );
    }
}

/// CPU time of this thread (Linux `/proc/thread-self/schedstat`, ns), NaN elsewhere: a rate that
/// other processes on a loaded machine do not distort as much as wall-clock time.
fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|x| x.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

thread_local!(static FRAMES: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) });

/// Plain least-squares cubics on fixed 8-frame pieces [8k, 8k + 8), u = i / 8, fitted to the
/// interpolated canonical input, error against the raw detected points.
fn baseline(ds: &pmc_motion::Dataset, layout: Option<pmc_motion::Layout>) {
    let mut cache = PinvCache::new();
    let mut all: Vec<f32> = Vec::new();
    let mut seq_means = Vec::new();
    for it in &ds.items {
        if it.sequence.missing_count() == it.sequence.positions().len() {
            continue;
        }
        let seq = match layout { Some(l) => it.sequence.to_layout(l).unwrap(), None => it.sequence.clone() };
        let (raw, _) = pmc_motion::to_canonical(&seq).unwrap();
        let filled = pmc_motion::interpolate_missing(&raw).unwrap();
        let j = raw.num_joints();
        let t_n = raw.num_frames();
        let mut errs = Vec::new();
        let mut frame_errs: Vec<f64> = Vec::new();
        let mut a = 0;
        while a < t_n {
            let m = 8.min(t_n - a);
            let n = 8;
            let curves = if m >= 4 {
                cache.fit_segment(filled.positions(), j, a, m, n).unwrap()
            } else {
                (0..j).map(|jj| pmc_primitives::CubicBezier::constant(filled.get(a, jj))).collect()
            };
            for t in a..a + m {
                let n0 = errs.len();
                for jj in 0..j {
                    let r = raw.get(t, jj);
                    if r[0].is_nan() { continue; }
                    let q = curves[jj].eval((t - a) as f64 / n as f64);
                    errs.push((((q[0] - r[0]).powi(2) + (q[1] - r[1]).powi(2)).sqrt()) as f32);
                }
                if errs.len() > n0 {
                    frame_errs.push(errs[n0..].iter().map(|&x| x as f64).sum::<f64>() / (errs.len() - n0) as f64);
                }
            }
            a += m;
        }
        FRAMES.with(|f| f.borrow_mut().extend(frame_errs));
        seq_means.push(errs.iter().map(|&x| x as f64).sum::<f64>() / errs.len() as f64);
        all.extend(errs);
    }
    let mean = all.iter().map(|&x| x as f64).sum::<f64>() / all.len() as f64;
    all.sort_by(|a, b| a.total_cmp(b));
    seq_means.sort_by(|a, b| a.total_cmp(b));
    println!(
        "baseline {layout:?} fixed 8-frame cubics: pooled mean {:.3} pooled median {:.3} | per-sequence mean: median {:.3} | pinv cache {}",
        mean, all[all.len() / 2], seq_means[seq_means.len() / 2], cache.len()
    );
    let mut fe = FRAMES.with(|f| std::mem::take(&mut *f.borrow_mut()));
    fe.sort_by(|a, b| a.total_cmp(b));
    println!("   per-frame mean-over-joints: mean {:.3} median {:.3}", fe.iter().sum::<f64>() / fe.len() as f64, fe[fe.len() / 2]);
    let _ = stats::DEFAULT_FPS;
}
