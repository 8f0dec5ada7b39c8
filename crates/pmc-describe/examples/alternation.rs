//! Which blocks alternate sides? [`alternation`] of every block the bundled
//! model describes in a RepCount-layout dataset (exercises it knows, each repetition one
//! movement), and in simulated sequences of exercises it does not know (lunges and high knees
//! alternate legs from one repetition to the next; torso twists turn to both sides within one):
//! `cargo run --release -p pmc-describe --example alternation -- MODEL_DIR DATASET [PER_EXERCISE]`.

use pmc_describe::features::prepare;
use pmc_motion::Sequence;
use pmc_describe::{Describer, Model};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (model_dir, data) = match args.as_slice() {
        [m, d, ..] => (m, d),
        _ => return Err("usage: alternation MODEL_DIR DATASET [PER_EXERCISE]".into()),
    };
    let per: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(6);
    let model = Model::load_dir(std::path::Path::new(model_dir))?;
    let d = Describer::new(&model).min_confidence(0.0);
    let mut rows: Vec<(String, f64, usize, usize)> = Vec::new();
    let ds = pmc_io::read_input(std::path::Path::new(data), pmc_io::Format::Auto)?;
    for it in &ds.items {
        let Some(l) = &it.labels else { continue };
        let Ok(p) = prepare(&it.sequence) else { continue };
        let desc = d.describe_prepared(&p)?;
        for b in &desc.program {
            if let Some(a) = alternation(&p, &b.repetitions) {
                rows.push((format!("real {}", l.exercise), a, b.count, l.count));
            }
        }
    }
    for (k, ex) in ["lunge", "high_knees", "torso_twist"].iter().enumerate() {
        let cfg = pmc_sim::SimConfig { exercises: vec![ex.to_string()], multi_fraction: 0.0, reps: [4, 12], ..pmc_sim::SimConfig::default() };
        let sim = pmc_sim::repcount_ready(&pmc_sim::simulate_dataset(per, &cfg, 0x51 * (k as u64 + 1))?)?;
        for it in &sim.items {
            let p = prepare(&it.sequence)?;
            let gt = it.labels.as_ref().map_or(0, |l| l.count);
            for b in &d.describe_prepared(&p)?.program {
                if let Some(a) = alternation(&p, &b.repetitions) {
                    rows.push((format!("sim {ex}"), a, b.count, gt));
                }
            }
        }
    }
    rows.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut groups: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
    groups.dedup();
    for g in groups {
        let v: Vec<&(String, f64, usize, usize)> = rows.iter().filter(|r| r.0 == g).collect();
        let q = |f: f64| v[((v.len() - 1) as f64 * f) as usize].1;
        let counts: Vec<String> = v.iter().map(|r| format!("{}/{}", r.2, r.3)).collect();
        println!("{g:22} blocks {:3}  min {:.2} p10 {:.2} median {:.2} p90 {:.2}  (count/truth, by ratio: {})", v.len(), v[0].1, q(0.1), q(0.5), q(0.9), counts.join(" "));
    }
    Ok(())
}

/// How far the second half of each repetition is from the first half with the body's sides
/// exchanged, relative to its distance from the first half as it is: the mean over the
/// repetitions' first halves (frames t, with h half the repetition's length) of the joints'
/// distance from frame t + h to frame t with left and right joints swapped (in place, as a side
/// view sees a lunge on the other leg; or also reflected, as a front view sees it; whichever is
/// nearer), divided by the mean distance from t + h to t itself. Well under 1 when each
/// repetition is a movement to one side followed by the same movement to the other (alternating
/// lunges, high knees), near or above 1 for a symmetric or one-sided movement, whose halves are
/// its opposite phases. `None` when no repetition has 8 frames or the halves never differ.
fn alternation(prep: &Sequence, reps: &[pmc_describe::Repetition]) -> Option<f64> {
    let twin = prep.layout().mirror_twins();
    let (mut same, mut swapped, mut reflected) = (0.0, 0.0, 0.0);
    let d = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    for r in reps {
        let end = r.end_frame.min(prep.num_frames());
        let h = end.saturating_sub(r.start_frame) / 2;
        if h < 4 {
            continue;
        }
        for t in r.start_frame..r.start_frame + h {
            let (p, q) = (prep.frame(t), prep.frame(t + h));
            for (j, &b) in q.iter().enumerate() {
                let s = p[twin[j]];
                let x = (d(p[j], b), d(s, b), d([512.0 - s[0], s[1]], b));
                if x.0.is_finite() && x.1.is_finite() && x.2.is_finite() {
                    same += x.0;
                    swapped += x.1;
                    reflected += x.2;
                }
            }
        }
    }
    (same > 0.0).then(|| swapped.min(reflected) / same)
}
