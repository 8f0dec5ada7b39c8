//! `pmc eval plausibility`: synthesised motion of each concept against real clips of it (limb
//! lengths, joint angles, proportions, hip travel, wrists overhead; `pmc_eval::plausibility`).

use super::common;
use super::concepts::load_library;
use anyhow::{anyhow, Result};
use pmc_io::Format;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc eval plausibility ../shared/data/penn_action\n  pmc eval plausibility ../shared/data/penn_action --concepts lib.json --runs 20 --json")]
pub struct Args {
    /// Real clips with true proportions, labelled per clip with an action (Penn Action).
    pub real: PathBuf,
    /// Input format of the real clips (auto: detected from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Concept library; default: the bundled models/default/concepts.json.
    #[arg(long)]
    pub concepts: Option<PathBuf>,
    /// Synthesised clips per concept (seeds --seed, --seed + 1, ...).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub runs: u64,
    /// Repetitions per synthesised clip.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub count: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Covariance factor of sampled repetitions (0 = the concept means, 1 = the learnt spread).
    #[arg(long = "cov-f", default_value_t = pmc_concepts::SynthOptions::default().cov_f)]
    pub cov_f: f64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> Result<()> {
    anyhow::ensure!(a.cov_f.is_finite() && a.cov_f >= 0.0, "--cov-f must be a finite number >= 0, got {}", a.cov_f);
    let lib = load_library(&a.concepts)?;
    let ds = common::read(&a.real, a.format)?;
    let mut real = Vec::new();
    for it in &ds.items {
        let Some(act) = &it.sequence.annotation.action else { continue };
        if !pmc_concepts::describe::has_real_body(&it.sequence) {
            continue;
        }
        match pmc_concepts::describe::prepare_body(&it.sequence) {
            Ok(s) => {
                let view = it.sequence.annotation.view.as_deref().map(|v| pmc_concepts::describe::view_class(v).to_string());
                real.push((pmc_io::pennaction::concept_name(act).to_string(), view, s))
            }
            Err(e) => eprintln!("pmc: skipping {}: {e}", it.sequence.source.name),
        }
    }
    anyhow::ensure!(!real.is_empty(), "{}: no clips with an action label and real body proportions (keypoints in pixels)", a.real.display());
    let opts = pmc_eval::plausibility::Options {
        runs: a.runs as usize,
        count: a.count as usize,
        seed: a.seed,
        synth: pmc_concepts::SynthOptions { cov_f: a.cov_f, ..pmc_concepts::SynthOptions::default() },
    };
    let spin = super::progress::spinner(&format!("plausibility: {} concepts x {} runs", lib.concepts.len(), a.runs));
    let res = pmc_eval::plausibility::evaluate(&lib, &real, &opts);
    spin.finish_and_clear();
    let res = res.map_err(|e| anyhow!("{e}"))?;
    anyhow::ensure!(!res.is_empty(), "{}: no clip of any concept of the library", a.real.display());
    if a.json {
        println!("{}", serde_json::to_string_pretty(&res)?);
        return Ok(());
    }
    println!(
        "{} runs of `concept x{}` per concept (cov_f {}, seeds from {}) against {} real clips of {}",
        a.runs,
        a.count,
        a.cov_f,
        a.seed,
        real.len(),
        a.real.display()
    );
    println!(
        "{:<16} {:>10} {:>10}  {:>9} {:>7}  {:>16} {:>11}  {:>20} {:>11}  {:>9} {:>5}",
        "concept", "space", "real", "limbs ok", "angles", "sh/torso (ok)", "real p5-p95", "hip travel (p10-p90)", "real p10-90", "wrists up", "real"
    );
    for r in &res {
        println!(
            "{:<16} {:>10} {:>10}  {:>7.2}/8 {:>7.3}  {:>9.2} ({:>4.2}) {:>6.2}-{:.2}  {:>7.2} ({:.2}-{:.2}) {:>6.2}-{:.2}  {:>9.2} {:>5.2}",
            r.concept,
            r.space,
            format!("{} {}", r.reference.clips, r.view.as_deref().unwrap_or("all")),
            r.limbs_ok,
            r.angles_inside,
            r.shoulder_torso,
            r.shoulder_torso_ok,
            r.reference.shoulder_torso[0],
            r.reference.shoulder_torso[1],
            r.hip_travel[0],
            r.hip_travel[1],
            r.hip_travel[2],
            r.reference.hip_travel[0],
            r.reference.hip_travel[1],
            r.reps_wrists_up,
            r.real_wrists_up_clips
        );
    }
    println!(
        "real: the clips compared with (those of the concept's view where it was learnt from one); limbs ok: limbs whose length varies (coefficient of variation) no more than the real clips' 90th percentile; angles: share of \
         frames x 8 joint angles inside the real 1st-99th percentiles; sh/torso: mean shoulder width / torso length (share of runs \
         inside the real 5th-95th percentiles); hip travel: vertical travel of the mid-hip over the head-to-ankle distance; wrists up: share of \
         synthesised repetitions with both wrists above the head in some frame (real: share of clips with both up in a fifth of the frames)"
    );
    Ok(())
}
