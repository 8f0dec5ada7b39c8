//! Distribution of the still / non-body gate's statistics ([`pmc_describe::features::liveliness`])
//! on real datasets and on made-up inputs, to place its thresholds.
//!
//! `cargo run --release -p pmc-describe --example liveliness -- ../shared/data/repcount_dev ../shared/data/repcount_dev_mix ../shared/data/penn_action`
//! (the sequences of a real dataset that the gate stops are listed by name)

use pmc_describe::features::{liveliness, not_a_moving_body, prepare, MAX_JERKINESS, MIN_MOVEMENT};
use pmc_motion::{CoordSpace, Layout, Sequence};
use rand::{Rng, SeedableRng};

fn report(name: &str, v: &mut [(f64, f64)]) {
    let q = |v: &mut [(f64, f64)], f: fn(&(f64, f64)) -> f64| {
        let mut x: Vec<f64> = v.iter().map(f).collect();
        x.sort_by(|a, b| a.total_cmp(b));
        let at = |p: f64| x[((x.len() - 1) as f64 * p).round() as usize];
        format!("min {:.3}  p5 {:.3}  median {:.3}  p95 {:.3}  max {:.3}", at(0.0), at(0.05), at(0.5), at(0.95), at(1.0))
    };
    println!("{name} ({} sequences)", v.len());
    println!("  movement        {}", q(v, |p| p.0));
    println!("  jerkiness       {}", q(v, |p| p.1));
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("thresholds: movement >= {MIN_MOVEMENT}, jerkiness <= {MAX_JERKINESS}");
    for path in std::env::args().skip(1) {
        let ds = pmc_io::read_input(std::path::Path::new(&path), pmc_io::Format::Auto)?;
        let mut v = Vec::new();
        for item in &ds.items {
            match prepare(&item.sequence) {
                Ok(prep) => {
                    let l = liveliness(&prep);
                    v.push((l.movement, l.jerkiness));
                    if let Some(why) = not_a_moving_body(&prep) {
                        let a = &item.sequence.annotation;
                        let what = [a.action.as_deref(), a.view.as_deref()].into_iter().flatten().collect::<Vec<_>>().join(", ");
                        println!("  {} ({} frames{}{what}): gated: {why}", item.sequence.source.name, item.sequence.num_frames(), if what.is_empty() { "" } else { ", " });
                    }
                }
                Err(e) => println!("  {}: not prepared: {e}", item.sequence.source.name),
            }
        }
        report(&path, &mut v);
    }
    // Made-up inputs: a still body (one RepCount-like pose, repeated, with and without jitter)
    // and points that are not a body (uniform noise), 300 frames each, 10 seeds.
    let mut still = Vec::new();
    let mut jitter = Vec::new();
    let mut noise = Vec::new();
    for seed in 0..10u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let pose: Vec<[f64; 2]> = (0..13).map(|_| [rng.random_range(100.0..400.0), rng.random_range(50.0..450.0)]).collect();
        let make = |f: &mut dyn FnMut(usize, [f64; 2]) -> [f64; 2]| -> Sequence {
            let xy: Vec<[f64; 2]> = (0..300 * 13).map(|i| f(i, pose[i % 13])).collect();
            Sequence::new(Layout::Common13, xy, vec![1.0; 300 * 13], CoordSpace::Pixels).expect("valid")
        };
        let l = liveliness(&prepare(&make(&mut |_, p| p))?);
        still.push((l.movement, l.jerkiness));
        let l = liveliness(&prepare(&make(&mut |_, p| [p[0] + rng.random_range(-2.0..2.0), p[1] + rng.random_range(-2.0..2.0)]))?);
        jitter.push((l.movement, l.jerkiness));
        let l = liveliness(&prepare(&make(&mut |_, _| [rng.random_range(0.0..640.0), rng.random_range(0.0..480.0)]))?);
        noise.push((l.movement, l.jerkiness));
    }
    report("still pose", &mut still);
    report("still pose, +-2 px jitter", &mut jitter);
    report("uniform noise", &mut noise);
    Ok(())
}
