//! Synthesised training videos for the description model: random programs synthesised from a
//! concept library learnt on the training videos' annotated repetitions, labelled with the
//! synthesiser's own repetition spans. `pmc train --synthetic N` and `pmc eval describe
//! --synthetic N` (built per fold from that fold's training videos only) use them.

use crate::describe::{learn_with, LearnOptions, OccurrenceSource};
use crate::library::{ConceptLibrary, LearnParams, StartPoses, DEFAULT_GROUPS, DEFAULT_START_POSES};
use crate::roundtrip::random_program;
use crate::synth::{synthesize, StartPose, SynthOptions};
use crate::{Error, Result};
use pmc_motion::{Dataset, Item, Labels, Sequence};
use pmc_primitives::ExtractParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Options of [`synthetic_videos`].
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticOptions {
    /// Number of videos.
    pub videos: usize,
    /// Blocks per program: 1..=max_blocks (consecutive blocks differ).
    pub max_blocks: usize,
    /// Repetitions per block: 1..=max_count.
    pub max_count: usize,
    /// cov_f of each video, drawn log-uniformly in [lo, hi].
    pub cov_f: (f64, f64),
    /// Rest frames held before the first and after the last repetition: 0..=max_hold, drawn per video.
    pub max_hold: usize,
    /// Real non-exercise motion around the synthesised repetitions: up to this many frames of a
    /// random source video's unlabelled lead-in before them and of another's lead-out after them
    /// (each joined by a linear cross-fade), so the network also sees real idle motion, turning
    /// and walking next to synthesised repetitions; 0 = none. Needs source videos.
    pub max_idle: usize,
    /// Start pose of the synthesised blocks ([`SynthOptions::start`]).
    pub start: StartPose,
    /// Groups per concept of the library [`synthetic_from_videos`] learns ([`LearnParams::groups`]).
    pub groups: usize,
    /// Start poses that library stores ([`LearnParams::start_poses`]).
    pub start_poses: StartPoses,
    /// Concepts learnt from real bodies ([`crate::ConceptSpace::Body`], e.g. from Penn Action's
    /// clips) that stand in for the ones [`synthetic_from_videos`] learns of the same name, so
    /// the network reads synthesised motion with true proportions; empty = none.
    pub body_concepts: Vec<crate::ConceptModel>,
    pub seed: u64,
}

impl Default for SyntheticOptions {
    fn default() -> SyntheticOptions {
        SyntheticOptions { videos: 0, max_blocks: 3, max_count: 8, cov_f: (0.01, 1.0), max_hold: 30, max_idle: 90, start: StartPose::Auto, groups: DEFAULT_GROUPS, start_poses: DEFAULT_START_POSES, body_concepts: Vec::new(), seed: 0 }
    }
}

/// `opts.videos` random programs over every concept of `lib`, synthesised (seeded per video from
/// `opts.seed`) and returned as prepared common-13 sequences with their repetition labels.
/// `idle_from`: prepared, labelled real videos whose unlabelled lead-in / lead-out frames pad the
/// synthesised motion ([`SyntheticOptions::max_idle`]); empty = none.
pub fn synthetic_videos(lib: &ConceptLibrary, idle_from: &[(Sequence, Labels)], opts: &SyntheticOptions) -> Result<Vec<(Sequence, Labels)>> {
    let (lo, hi) = opts.cov_f;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
        return Err(Error::Option(format!("synthetic cov_f range must satisfy 0 < lo <= hi, got {lo}..{hi}")));
    }
    let names = lib.names();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5e7_a11);
    let mut out = Vec::with_capacity(opts.videos);
    for i in 0..opts.videos {
        let prog = random_program(&names, opts.max_blocks, opts.max_count, &mut rng);
        let cov_f = (lo.ln() + (hi.ln() - lo.ln()) * rng.random::<f64>()).exp();
        let hold = rng.random_range(0..=opts.max_hold);
        let so = SynthOptions { seed: opts.seed.wrapping_mul(7919).wrapping_add(i as u64), cov_f, hold, start: opts.start, ..SynthOptions::default() };
        let syn = synthesize(lib, &prog, &so)?;
        let mut seq = pmc_describe::features::prepare(&syn.sequence()?)?;
        let mut offset = 0;
        if opts.max_idle > 0 {
            // Its own stream, so the programs and their motion do not depend on the padding.
            let mut irng = ChaCha8Rng::seed_from_u64((opts.seed ^ 0x1d1e).wrapping_mul(0x9e37_79b9).wrapping_add(i as u64));
            let before = idle_segment(idle_from, true, opts.max_idle, &mut irng);
            let after = idle_segment(idle_from, false, opts.max_idle, &mut irng);
            if let Some(b) = before {
                let mut joined = b;
                offset = joined.num_frames();
                offset += append_faded(&mut joined, &seq)?;
                seq = joined;
            }
            if let Some(a) = after {
                append_faded(&mut seq, &a)?;
            }
        }
        seq.source.name = format!("synthetic{i}: {prog}");
        let cycles: Vec<(usize, usize)> = syn.repetitions.iter().map(|r| (offset + r.start_frame, offset + r.end_frame)).collect();
        let cycle_types: Vec<String> = syn.repetitions.iter().map(|r| r.concept.clone()).collect();
        let exercise = if prog.blocks.len() == 1 { prog.blocks[0].concept.clone() } else { "mixed".to_string() };
        let blocks: Vec<(String, usize)> = prog.blocks.iter().map(|b| (b.concept.clone(), b.count)).collect();
        let transcript = Labels::transcript_of(&blocks);
        out.push((seq, Labels { exercise, count: cycles.len(), cycles, cycle_types, transcript }));
    }
    Ok(out)
}

/// The unlabelled frames before the first (`lead_in`) or after the last repetition of a random
/// video of `videos` that has at least 5 of them, at most `max` frames (those next to the
/// repetitions), mirrored to face right like the library. None when no video has any.
fn idle_segment(videos: &[(Sequence, Labels)], lead_in: bool, max: usize, rng: &mut ChaCha8Rng) -> Option<Sequence> {
    let spans: Vec<(usize, usize, usize)> = videos
        .iter()
        .enumerate()
        .filter_map(|(k, (s, l))| {
            let (a, b) = if lead_in {
                let first = l.cycles.first()?.0.min(s.num_frames());
                (first.saturating_sub(max), first)
            } else {
                let last = l.cycles.last()?.1.min(s.num_frames());
                (last, (last + max).min(s.num_frames()))
            };
            (b >= a + 5).then_some((k, a, b))
        })
        .collect();
    if spans.is_empty() {
        return None;
    }
    let (k, a, b) = spans[rng.random_range(0..spans.len())];
    let seg = videos[k].0.slice(a, b);
    Some(if crate::describe::faces_left(&videos[k].0) { pmc_describe::features::mirror(&seg) } else { seg })
}

/// Appends `next` to `seq` with a linear cross-fade from `seq`'s last pose to `next`'s first (as
/// many frames as keep every joint's step <= 10 canonical units, at least 3); returns the number of
/// cross-fade frames.
fn append_faded(seq: &mut Sequence, next: &Sequence) -> Result<usize> {
    if seq.is_empty() || next.is_empty() {
        seq.concat(next)?;
        return Ok(0);
    }
    let a: Vec<[f64; 2]> = seq.frame(seq.num_frames() - 1).to_vec();
    let b: Vec<[f64; 2]> = next.frame(0).to_vec();
    let gap = a.iter().zip(&b).map(|(p, q)| crate::dist(*p, *q)).fold(0.0, f64::max);
    let n = ((gap / 10.0).ceil() as usize).max(3);
    let mut xy = Vec::with_capacity(n * a.len());
    for k in 1..=n {
        let w = k as f64 / (n + 1) as f64;
        xy.extend(a.iter().zip(&b).map(|(p, q)| [p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])]));
    }
    let fade = Sequence::from_positions(seq.layout(), xy, seq.space)?;
    seq.concat(&fade)?;
    seq.concat(next)?;
    Ok(n)
}

/// A concept library learnt from prepared, labelled videos' annotated repetitions (cut with
/// `extract`, left-facing videos mirrored, default [`LearnParams`] but `opts.groups`), then
/// [`synthetic_videos`], the library's concepts of the names in `opts.body_concepts` replaced by
/// those. A body concept the videos do not label is an error: the network would be trained on a
/// concept it has no real example of.
pub fn synthetic_from_videos(
    videos: &[(Sequence, Labels)],
    extract: &ExtractParams,
    opts: &SyntheticOptions,
) -> Result<Vec<(Sequence, Labels)>> {
    if opts.videos == 0 {
        return Ok(Vec::new());
    }
    let ds = Dataset { items: videos.iter().map(|(s, l)| Item { sequence: s.clone(), labels: Some(l.clone()) }).collect() };
    let lo = LearnOptions {
        source: OccurrenceSource::Annotated,
        params: LearnParams { groups: opts.groups.max(1), start_poses: opts.start_poses, ..LearnParams::default() },
        extract: *extract,
        ..LearnOptions::default()
    };
    let (mut lib, _) = learn_with(&ds, None, &lo, "synthetic training videos: annotated repetitions of the training videos")?;
    for c in &opts.body_concepts {
        if c.space != crate::ConceptSpace::Body {
            return Err(Error::Option(format!("concept '{}' of the real-body library was not learnt from real bodies", c.name)));
        }
        match lib.concepts.iter_mut().find(|k| k.name == c.name) {
            Some(k) => *k = c.clone(),
            None => return Err(Error::Option(format!("real-body concept '{}' is not labelled in the training videos", c.name))),
        }
    }
    synthetic_videos(&lib, videos, opts)
}
