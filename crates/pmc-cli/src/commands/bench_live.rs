//! `pmc bench live`: the live describer over a one-hour keypoint stream on one thread: speed as a
//! multiple of real time, and peak memory after 10 and after 60 minutes (flat when the state is
//! bounded).

use super::bench_long::{bench_sequence, peak_rss_kib};
use anyhow::Result;
use pmc_describe::{Describer, LiveDescriber, LiveEvent, LiveParams};
use std::path::PathBuf;
use std::time::Instant;

/// Stream minutes at which memory is read.
const MINUTES: [usize; 2] = [10, 60];

pub fn run(dataset: &Option<PathBuf>, model: &Option<PathBuf>) -> Result<()> {
    let model = super::describe::load_model(model)?;
    let fps = 30.0;
    // Ten minutes of RepCount videos concatenated (or simulated), played in a loop: the input
    // itself takes constant memory however long the stream.
    let (base, from) = bench_sequence(MINUTES[0] * 60 * 30, dataset)?;
    let what = match from {
        Some(dir) => format!("{} videos concatenated, looped", dir.display()),
        None => "simulated (dataset not found), looped".to_string(),
    };
    let describer = Describer::new(&model);
    let mut live = LiveDescriber::new(describer, base.layout(), base.space, Some(fps), LiveParams::default())?;
    println!("bench live: a {}-minute stream at {fps} fps ({what}), one thread", MINUTES[1]);
    let total = MINUTES[1] * 60 * 30;
    let (mut reps, mut revisions, mut max_buffer) = (0usize, 0usize, 0usize);
    let t0 = Instant::now();
    let mut marks = Vec::new();
    for t in 0..total {
        let k = t % base.num_frames();
        for e in live.push(base.frame(k), base.frame_conf(k))? {
            match e {
                LiveEvent::Repetition { .. } => reps += 1,
                LiveEvent::Revision { .. } => revisions += 1,
                _ => {}
            }
        }
        max_buffer = max_buffer.max(live.buffered_frames());
        if MINUTES.iter().any(|m| (t + 1) == m * 60 * 30) {
            marks.push(((t + 1) / 1800, t0.elapsed().as_secs_f64(), peak_rss_kib()));
        }
    }
    let (events, d) = live.finish()?;
    revisions += events.iter().filter(|e| matches!(e, LiveEvent::Revision { .. })).count();
    let secs = t0.elapsed().as_secs_f64();
    let stream_s = total as f64 / fps;
    println!("  speed        {:.0}x real time  ({:.3} ms per frame; target >= 100x)", stream_s / secs, secs * 1e3 / total as f64);
    for (m, s, rss) in &marks {
        let rss = rss.map_or("unavailable".to_string(), |k| format!("{:.1} MiB", k as f64 / 1024.0));
        println!("  at {m:>2} min    peak memory {rss} (VmHWM, whole process)  after {s:.1} s");
    }
    println!("  state        at most {max_buffer} frames of keypoints held");
    println!("  events       {reps} repetitions reported, {revisions} revisions; final program {} blocks, {} repetitions", d.program.len(), d.tokens().len());
    Ok(())
}
