//! What describing in windows ([`Describer::window`]) costs in quality and buys in time, on real
//! videos joined into long sequences:
//! `cargo run --release -p pmc-describe --example windowing -- models/default ../shared/data/repcount_dev ../shared/data/repcount_dev_mix`
//!
//! The labelled videos of each dataset are joined, in index order, into chains of `GROUP`
//! videos (about 10,000 frames). Each chain is described whole (no windowing: the quadratic
//! path) and in windows of 6000, 3000 and 1500 frames; each video is also described alone, as
//! `pmc describe` does today. For every video, its part of a chain's description (repetitions
//! whose middle falls in the video) is scored against its labels: count MAE (|pred - true| /
//! true), off-by-one accuracy, exercise accuracy (the most repeated concept; single-exercise
//! videos) and the token edit distance over the true number of repetitions (NormED). Time is
//! per chain frame, one thread.

use pmc_describe::metrics::{edit_distance, majority};
use pmc_describe::{Describer, Description, Model};
use pmc_motion::{Labels, Sequence};
use std::time::Instant;

const GROUP: usize = 8;

#[derive(Default)]
struct Score {
    n: usize,
    mae: f64,
    obo: usize,
    exercise: (usize, usize),
    ed: usize,
    truth: usize,
    frames: usize,
    seconds: f64,
}

impl Score {
    fn add(&mut self, labels: &Labels, tokens: &[String]) {
        let (p, g) = (tokens.len() as f64, labels.count as f64);
        self.n += 1;
        self.mae += (p - g).abs() / g.max(1.0);
        self.obo += usize::from((p - g).abs() <= 1.0);
        if labels.exercise != "mixed" {
            self.exercise.1 += 1;
            self.exercise.0 += usize::from(majority(tokens).as_deref() == Some(labels.exercise.as_str()));
        }
        self.ed += edit_distance(tokens, &labels.cycle_types);
        self.truth += labels.cycle_types.len();
    }
    fn row(&self, what: &str) -> String {
        let exercise = match self.exercise {
            (_, 0) => "-".to_string(),
            (k, n) => format!("{:.3}", k as f64 / n as f64),
        };
        format!(
            "{what:<22} {:>6.3} {:>6.3} {exercise:>8} {:>7.3} {:>9.1}",
            self.mae / self.n as f64,
            self.obo as f64 / self.n as f64,
            self.ed as f64 / self.truth.max(1) as f64,
            if self.frames > 0 { 1e6 * self.seconds / self.frames as f64 } else { f64::NAN },
        )
    }
}

/// The tokens of repetitions whose middle lies in [a, b).
fn tokens_in(d: &Description, a: usize, b: usize) -> Vec<String> {
    d.program
        .iter()
        .flat_map(|bl| bl.repetitions.iter().map(move |r| (bl.concept.clone(), (r.start_frame + r.end_frame) / 2)))
        .filter(|(_, m)| (a..b).contains(m))
        .map(|(c, _)| c)
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let model = Model::load_dir(std::path::Path::new(&args.next().ok_or("usage: windowing MODEL_DIR DATASET...")?))?;
    let settings: [(&str, usize); 4] = [("chain whole", usize::MAX), ("chain window 6000", 6000), ("chain window 3000", 3000), ("chain window 1500", 1500)];
    for path in args {
        let ds = pmc_io::read_input(std::path::Path::new(&path), pmc_io::Format::Auto)?;
        // Videos that can be described (every joint seen at least once) with their labels.
        let items: Vec<(&Sequence, &Labels)> = ds
            .items
            .iter()
            .filter_map(|it| Some((&it.sequence, it.labels.as_ref()?)))
            .filter(|(s, _)| pmc_describe::features::prepare(s).is_ok())
            .collect();
        let mut alone = Score::default();
        for (s, l) in &items {
            let t = Instant::now();
            let d = Describer::new(&model).describe(s)?;
            alone.seconds += t.elapsed().as_secs_f64();
            alone.frames += s.num_frames();
            alone.add(l, &d.tokens());
        }
        let mut scores: Vec<Score> = settings.iter().map(|_| Score::default()).collect();
        let mut longest = 0;
        for group in items.chunks(GROUP) {
            let mut chain = group[0].0.clone();
            let mut spans = vec![(0, chain.num_frames())];
            for (s, _) in &group[1..] {
                let a = chain.num_frames();
                chain.concat(s)?;
                spans.push((a, chain.num_frames()));
            }
            longest = longest.max(chain.num_frames());
            for ((_, w), score) in settings.iter().zip(&mut scores) {
                let t = Instant::now();
                let d = Describer::new(&model).window(*w).describe(&chain)?;
                score.seconds += t.elapsed().as_secs_f64();
                score.frames += chain.num_frames();
                for ((a, b), (_, l)) in spans.iter().zip(group) {
                    score.add(l, &tokens_in(&d, *a, *b));
                }
            }
        }
        println!("{path}: {} videos, chains of {GROUP} (longest {longest} frames)", items.len());
        println!("{:<22} {:>6} {:>6} {:>8} {:>7} {:>9}", "", "MAE", "OBO", "exercise", "NormED", "us/frame");
        println!("{}", alone.row("each video alone"));
        for ((what, _), s) in settings.iter().zip(&scores) {
            println!("{}", s.row(what));
        }
    }
    Ok(())
}
