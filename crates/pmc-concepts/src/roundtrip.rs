//! The synthesis -> description round trip: random programs are synthesised from a library and
//! described back; how often the description gives the exact transcript, the right concepts (the
//! same sequence of block concepts), the right count per block, and whether the motion is
//! continuous.
//!
//! The describer is a closure so the caller decides the path (the CLI writes each synthesis to a
//! `.npy` file and reads it back, exactly as `pmc describe OUT.npy` would).

use crate::library::ConceptLibrary;
use crate::program::{BlockSpec, Program};
use crate::synth::{max_frame_step, synthesize, SynthOptions};
use crate::{Error, Result};
use pmc_describe::Description;
use pmc_motion::Sequence;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;

/// Options of [`run`].
#[derive(Clone, Debug, PartialEq)]
pub struct RoundTripOptions {
    pub programs: usize,
    pub seed: u64,
    /// Blocks per program: uniform in 1..=max_blocks (consecutive blocks differ in concept).
    pub max_blocks: usize,
    /// Repetitions per block: uniform in 1..=max_count.
    pub max_count: usize,
    pub cov_f: f64,
    /// The continuity bound (canonical units per frame).
    pub max_step: f64,
    /// [`SynthOptions::hold`].
    pub hold: usize,
    /// [`SynthOptions::start`].
    pub start: crate::StartPose,
}

impl Default for RoundTripOptions {
    fn default() -> RoundTripOptions {
        RoundTripOptions { programs: 100, seed: 0, max_blocks: 3, max_count: 5, cov_f: 0.01, max_step: 40.0, hold: crate::synth::HOLD_FRAMES, start: crate::synth::DEFAULT_START }
    }
}

/// One program of the round trip.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Case {
    pub program: String,
    pub described: String,
    pub exact: bool,
    pub concepts_right: bool,
    pub frames: usize,
    pub max_step: f64,
}

/// Per-concept counts: over the blocks of that concept in all programs.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ConceptStats {
    /// Blocks of this concept synthesised.
    pub blocks: usize,
    /// Programs containing it that came back exactly.
    pub programs: usize,
    pub programs_exact: usize,
    /// Blocks that came back as this concept at their place (programs with the right concepts).
    pub blocks_concept_right: usize,
    /// Of those, blocks with the right count too.
    pub blocks_count_right: usize,
    /// Sum over those blocks of |described - true| / true.
    #[serde(skip)]
    pub count_rel_err: f64,
}

/// The round trip's numbers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RoundTripReport {
    pub programs: usize,
    pub seed: u64,
    pub max_blocks: usize,
    pub max_count: usize,
    pub cov_f: f64,
    pub exact: usize,
    pub concepts_right: usize,
    pub continuous: usize,
    pub worst_step: f64,
    /// Over the blocks of programs with the right concepts: blocks whose count is right, their
    /// number, and the mean relative count error.
    pub blocks_count_right: usize,
    pub blocks_in_right_programs: usize,
    pub count_mae: f64,
    pub per_concept: BTreeMap<String, ConceptStats>,
    pub cases: Vec<Case>,
}

impl RoundTripReport {
    pub fn exact_rate(&self) -> f64 {
        self.exact as f64 / self.programs.max(1) as f64
    }
    pub fn concept_rate(&self) -> f64 {
        self.concepts_right as f64 / self.programs.max(1) as f64
    }

    /// The summary printed by `pmc eval roundtrip`.
    pub fn table(&self) -> String {
        let n = self.programs;
        let pct = |k: usize, n: usize| if n == 0 { 0.0 } else { 100.0 * k as f64 / n as f64 };
        let mut s = format!(
            "round trip over {n} programs (1-{} blocks, counts 1-{}, cov_f {}, seed {}):\n",
            self.max_blocks, self.max_count, self.cov_f, self.seed
        );
        s += &format!("  exact transcript:  {}/{n} = {:.1}%\n", self.exact, pct(self.exact, n));
        s += &format!("  right concepts:    {}/{n} = {:.1}%\n", self.concepts_right, pct(self.concepts_right, n));
        s += &format!(
            "  right count per block (programs with the right concepts): {}/{} = {:.1}%, count MAE {:.3}\n",
            self.blocks_count_right,
            self.blocks_in_right_programs,
            pct(self.blocks_count_right, self.blocks_in_right_programs),
            self.count_mae
        );
        s += &format!("  continuous (every joint step <= 40): {}/{n}; worst step {:.1}\n", self.continuous, self.worst_step);
        s += &format!(
            "  {:<16} {:>6} {:>14} {:>16} {:>14}\n",
            "concept", "blocks", "progs exact", "block concept", "block count"
        );
        for (c, st) in &self.per_concept {
            s += &format!(
                "  {:<16} {:>6} {:>8}/{:<5} {:>10}/{:<5} {:>8}/{:<5}\n",
                c, st.blocks, st.programs_exact, st.programs, st.blocks_concept_right, st.blocks, st.blocks_count_right, st.blocks_concept_right
            );
        }
        s
    }
}

/// A random program over `names`: 1..=max_blocks blocks, consecutive blocks of different concepts,
/// counts 1..=max_count.
pub fn random_program(names: &[String], max_blocks: usize, max_count: usize, rng: &mut ChaCha8Rng) -> Program {
    let nb = rng.random_range(1..=max_blocks.max(1));
    let mut blocks: Vec<BlockSpec> = Vec::new();
    while blocks.len() < nb {
        let c = names[rng.random_range(0..names.len())].clone();
        if names.len() > 1 && blocks.last().is_some_and(|b| b.concept == c) {
            continue;
        }
        blocks.push(BlockSpec { concept: c, count: rng.random_range(1..=max_count.max(1)) });
    }
    Program { blocks }
}

/// Runs the round trip over the concepts of `names` (all must be in the library). Program i is
/// synthesised with seed `seed * 1000 + i`; the programs themselves come from ChaCha8(seed).
pub fn run(
    lib: &ConceptLibrary,
    names: &[String],
    opts: &RoundTripOptions,
    describe: &mut dyn FnMut(usize, &Sequence) -> Result<Description>,
) -> Result<RoundTripReport> {
    if opts.programs == 0 || opts.max_count == 0 || opts.max_blocks == 0 {
        return Err(Error::Option("programs, max_count and max_blocks must be >= 1".into()));
    }
    if names.is_empty() {
        return Err(Error::Option("no concepts to draw programs from".into()));
    }
    for n in names {
        lib.get(n)?;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut rep = RoundTripReport {
        programs: opts.programs,
        seed: opts.seed,
        max_blocks: opts.max_blocks,
        max_count: opts.max_count,
        cov_f: opts.cov_f,
        exact: 0,
        concepts_right: 0,
        continuous: 0,
        worst_step: 0.0,
        blocks_count_right: 0,
        blocks_in_right_programs: 0,
        count_mae: 0.0,
        per_concept: names.iter().map(|n| (n.clone(), ConceptStats::default())).collect(),
        cases: Vec::with_capacity(opts.programs),
    };
    let mut rel_err = 0.0;
    for i in 0..opts.programs {
        let prog = random_program(names, opts.max_blocks, opts.max_count, &mut rng);
        let so = SynthOptions {
            seed: opts.seed.wrapping_mul(1000).wrapping_add(i as u64),
            cov_f: opts.cov_f,
            hold: opts.hold,
            start: opts.start,
            ..SynthOptions::default()
        };
        let mut seq = synthesize(lib, &prog, &so)?.sequence()?;
        seq.source.name = prog.to_string();
        let step = max_frame_step(&seq);
        rep.worst_step = rep.worst_step.max(step);
        rep.continuous += (step <= opts.max_step) as usize;
        let d = describe(i, &seq)?;
        let got: Vec<(String, usize)> = d.program.iter().map(|b| (b.concept.clone(), b.count)).collect();
        let want: Vec<(String, usize)> = prog.blocks.iter().map(|b| (b.concept.clone(), b.count)).collect();
        let exact = got == want;
        let concepts_right = got.iter().map(|g| &g.0).eq(want.iter().map(|w| &w.0));
        rep.exact += exact as usize;
        rep.concepts_right += concepts_right as usize;
        let mut seen: Vec<&String> = Vec::new();
        for (k, (c, n)) in want.iter().enumerate() {
            let st = rep.per_concept.entry(c.clone()).or_default();
            st.blocks += 1;
            if !seen.contains(&c) {
                seen.push(c);
                st.programs += 1;
                st.programs_exact += exact as usize;
            }
            if concepts_right {
                let m = got[k].1;
                st.blocks_concept_right += 1;
                st.blocks_count_right += (m == *n) as usize;
                let e = (m as f64 - *n as f64).abs() / *n as f64;
                st.count_rel_err += e;
                rel_err += e;
                rep.blocks_in_right_programs += 1;
                rep.blocks_count_right += (m == *n) as usize;
            }
        }
        rep.cases.push(Case {
            program: prog.to_string(),
            described: got.iter().map(|(c, n)| format!("{c} x{n}")).collect::<Vec<_>>().join("; "),
            exact,
            concepts_right,
            frames: seq.num_frames(),
            max_step: step,
        });
    }
    rep.count_mae = rel_err / rep.blocks_in_right_programs.max(1) as f64;
    Ok(rep)
}
