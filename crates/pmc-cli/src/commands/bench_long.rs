//! `pmc bench long`: describing one very long sequence (a day of a fixed camera is millions of
//! frames), its time and peak memory for 10k, 100k and 1M frames, each in a fresh process so that
//! every peak is its own.

use anyhow::{Context, Result};
use pmc_describe::Describer;
use pmc_motion::Sequence;
use std::path::PathBuf;
use std::time::Instant;

/// The lengths `pmc bench long` measures when none is given.
pub const SIZES: [usize; 3] = [10_000, 100_000, 1_000_000];

/// Runs each of `SIZES` as `pmc bench long --frames N` in a child process (on one thread unless
/// RAYON_NUM_THREADS says otherwise).
pub fn run_all(dataset: &Option<PathBuf>, model: &Option<PathBuf>) -> Result<()> {
    let exe = std::env::current_exe().context("finding the pmc binary")?;
    for n in SIZES {
        let mut cmd = std::process::Command::new(&exe);
        cmd.args(["bench", "long", "--frames", &n.to_string()]);
        // One thread, as every pmc bench figure (the network would otherwise use every core).
        if std::env::var_os("RAYON_NUM_THREADS").is_none() {
            cmd.env("RAYON_NUM_THREADS", "1");
        }
        if let Some(d) = dataset {
            cmd.arg(d);
        }
        if let Some(m) = model {
            cmd.arg("--model").arg(m);
        }
        let status = cmd.status().with_context(|| format!("running {}", exe.display()))?;
        anyhow::ensure!(status.success(), "pmc bench long --frames {n} failed ({status})");
    }
    Ok(())
}

/// The benchmark input of `pmc bench describe` and `pmc bench long`: one sequence of `frames`
/// frames made of a RepCount dataset's videos (those at least half detected) one after another,
/// over and over, or of one simulated sequence repeated where the default dataset is absent (an
/// explicitly given `dataset` must be one). Built in place, so the input itself takes 20 bytes
/// per joint and frame. Returns the sequence and the dataset it came from (`None`: simulated).
pub fn bench_sequence(frames: usize, dataset: &Option<PathBuf>) -> Result<(Sequence, Option<PathBuf>)> {
    let dir = dataset.clone().unwrap_or_else(|| PathBuf::from("../shared/data/repcount_dev"));
    let real = pmc_io::is_repcount_dir(&dir);
    if dataset.is_some() && !real {
        let why = if !dir.exists() {
            "no such file or directory"
        } else if !dir.is_dir() {
            "not a directory"
        } else {
            "not a RepCount dataset"
        };
        anyhow::bail!(
            "{}: {why} (pmc bench needs a RepCount-layout dataset with {} and {}; omit DATASET to benchmark simulated data)",
            dir.display(),
            pmc_io::repcount::KEYPOINTS_FILE,
            pmc_io::repcount::INDEX_FILE
        );
    }
    let videos: Vec<Sequence> = if real {
        let ds = pmc_io::read_repcount(&dir)?;
        ds.items.into_iter().map(|i| i.sequence).filter(|s| s.missing_fraction() < 0.5).collect()
    } else {
        use rand::SeedableRng;
        let prog: Vec<(String, usize)> = vec![("jump_jack".into(), 12), ("squat".into(), 12), ("push_up".into(), 12)];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        vec![pmc_sim::simulate_sequence(&prog, &pmc_sim::SimConfig::default(), &mut rng)?.0]
    };
    anyhow::ensure!(!videos.is_empty(), "{}: no usable video", dir.display());
    let first = &videos[0];
    let j = first.num_joints();
    let (mut xy, mut conf) = (Vec::with_capacity(frames * j), Vec::with_capacity(frames * j));
    'fill: loop {
        for v in &videos {
            for t in 0..v.num_frames() {
                if xy.len() == frames * j {
                    break 'fill;
                }
                xy.extend_from_slice(v.frame(t));
                conf.extend_from_slice(v.frame_conf(t));
            }
        }
    }
    let s = Sequence::new(first.layout(), xy, conf, first.space)?.with_fps(first.fps);
    Ok((s, real.then_some(dir)))
}

/// Peak resident memory (VmHWM) in KiB, from /proc/self/status.
pub fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Describes one `frames`-frame sequence with the default settings on this thread and prints
/// the time, the peak memory of the whole process (input included) and the program's size.
pub fn run_one(frames: usize, dataset: &Option<PathBuf>, model: &Option<PathBuf>) -> Result<()> {
    let model = super::describe::load_model(model)?;
    let (mut seq, from) = bench_sequence(frames, dataset)?;
    seq.source.name = format!("long{frames}");
    let what = match from {
        Some(dir) => format!("{} videos, repeated", dir.display()),
        None => "simulated (dataset not found), repeated".to_string(),
    };
    let input_mib = (seq.positions().len() * 16 + seq.confidences().len() * 4) as f64 / (1024.0 * 1024.0);
    let t0 = Instant::now();
    let d = Describer::new(&model).describe(&seq)?;
    let secs = t0.elapsed().as_secs_f64();
    let reps: usize = d.program.iter().map(|b| b.count).sum();
    let peak = peak_rss_kib().map_or("unavailable".to_string(), |k| format!("{:.0} MiB", k as f64 / 1024.0));
    println!(
        "bench long: {frames:>9} frames ({what}): {secs:8.2} s, {:5.1} us/frame, peak memory {peak} (input {input_mib:.0} MiB; target <= 1024 MiB), {} blocks, {reps} repetitions",
        1e6 * secs / frames as f64,
        d.program.len()
    );
    Ok(())
}
