//! From units to a program: features, network, prefix-beam decoding, forced alignment, and the
//! run-length program with a frame span and score per repetition.

use crate::ctc::{beam_decode, force_align, positions_to_primitives};
use crate::features::{unit_features, Unit};
use crate::model::Model;
use crate::DescribeError;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Repetition {
    pub start_frame: usize,
    /// Exclusive.
    pub end_frame: usize,
    pub score: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Block {
    pub concept: String,
    pub count: usize,
    pub start_frame: usize,
    pub end_frame: usize,
    pub repetitions: Vec<Repetition>,
}

impl Block {
    /// The block of `concept` made of `reps` (in order): its count and its span from the first
    /// repetition's start to the last one's end. `None` when `reps` is empty.
    pub fn from_repetitions(concept: String, reps: Vec<Repetition>) -> Option<Block> {
        let (start_frame, end_frame) = (reps.first()?.start_frame, reps.last()?.end_frame);
        Some(Block { concept, count: reps.len(), start_frame, end_frame, repetitions: reps })
    }
}

/// The description of one sequence (the `--json` schema of `pmc describe`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Description {
    pub name: String,
    pub num_frames: usize,
    pub program: Vec<Block>,
}

impl Description {
    /// The repetition tokens in order (`squat squat jump_jack`).
    pub fn tokens(&self) -> Vec<String> {
        self.program.iter().flat_map(|b| std::iter::repeat_n(b.concept.clone(), b.count)).collect()
    }

    /// `jump_jack x5 (0.0-6.1 s); squat x3 (6.4-11.0 s)`; frames when fps is unknown.
    pub fn program_text(&self, fps: Option<f64>) -> String {
        if self.program.is_empty() {
            return "(no repetitions)".into();
        }
        self.program
            .iter()
            .map(|b| match fps {
                Some(f) if f > 0.0 => {
                    format!("{} x{} ({:.1}-{:.1} s)", b.concept, b.count, b.start_frame as f64 / f, b.end_frame as f64 / f)
                }
                _ => format!("{} x{} (frames {}-{})", b.concept, b.count, b.start_frame, b.end_frame),
            })
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// Aligned label symbols to repetitions: token positions -> unit range -> frames.
///
/// CTC emits a token on one or a few units of its repetition (a spike), so the emitted units are
/// not the repetition's extent. Within a block of the same concept, repetition i spans from the
/// midpoint between the centres of spikes i - 1 and i to the midpoint between spikes i and i + 1;
/// the first and last extend half the block's median spike spacing outwards (clamped to the
/// sequence and to the neighbouring blocks). A single-repetition block keeps its emitted units.
pub fn tokens_to_program(
    model: &Model,
    units: &[Unit],
    tokens: &[crate::ctc::AlignedToken],
) -> Vec<Block> {
    if units.is_empty() {
        return Vec::new();
    }
    let end_all = units[units.len() - 1].end_frame;
    // Per token: emitted frame span and centre.
    let toks: Vec<(String, usize, usize, f64, f64)> = tokens
        .iter()
        .map(|tok| {
            let (a, b) = positions_to_primitives(tok.first, tok.last);
            let (a, b) = (a.min(units.len() - 1), b.min(units.len() - 1));
            let (s, e) = (units[a].start_frame, units[b].end_frame);
            let name = model.config.concepts.get(tok.label - 1).cloned().unwrap_or_default();
            (name, s, e, 0.5 * (s + e) as f64, tok.score)
        })
        .collect();
    let mut blocks: Vec<Block> = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let mut j = i + 1;
        while j < toks.len() && toks[j].0 == toks[i].0 {
            j += 1;
        }
        let run = &toks[i..j];
        let lo_limit = blocks.last().map_or(0, |b: &Block| b.end_frame);
        let hi_limit = toks.get(j).map_or(end_all, |t| t.1.max(run[run.len() - 1].2));
        let reps: Vec<Repetition> = if run.len() == 1 {
            vec![Repetition { start_frame: run[0].1.max(lo_limit), end_frame: run[0].2.max(run[0].1.max(lo_limit) + 1), score: run[0].4 }]
        } else {
            let mut gaps: Vec<f64> = run.windows(2).map(|w| w[1].3 - w[0].3).collect();
            gaps.sort_by(|a, b| a.total_cmp(b));
            let half = 0.5 * gaps[gaps.len() / 2];
            let mut cuts: Vec<usize> = Vec::with_capacity(run.len() + 1);
            cuts.push(((run[0].3 - half).max(lo_limit as f64).round() as usize).min(run[0].1.max(lo_limit)));
            for w in run.windows(2) {
                cuts.push((0.5 * (w[0].3 + w[1].3)).round() as usize);
            }
            let last = &run[run.len() - 1];
            cuts.push(((last.3 + half).round() as usize).clamp(last.2.min(hi_limit), hi_limit.max(last.2)));
            for k in 1..cuts.len() {
                if cuts[k] <= cuts[k - 1] {
                    cuts[k] = cuts[k - 1] + 1;
                }
            }
            run.iter().enumerate().map(|(k, t)| Repetition { start_frame: cuts[k], end_frame: cuts[k + 1], score: t.4 }).collect()
        };
        blocks.extend(Block::from_repetitions(run[0].0.clone(), reps));
        i = j;
    }
    blocks
}

/// Normalised features of units under the model's normalisation.
pub fn model_features(model: &Model, units: &[Unit]) -> Result<Vec<f32>, DescribeError> {
    let mut f = unit_features(units)?;
    model.config.norm.apply(&mut f);
    Ok(f)
}

/// Describes a sequence given its units. `beam`: prefix-beam width (1 = greedy-like).
pub fn describe_units(
    model: &Model,
    units: &[Unit],
    name: &str,
    num_frames: usize,
    beam: usize,
) -> Result<Description, DescribeError> {
    if units.is_empty() {
        return Err(DescribeError::Input(format!("{name}: no units (sequence too short?)")));
    }
    let f = model_features(model, units)?;
    let (z, t, v) = model.logits(&f)?;
    let labels = if beam <= 1 { crate::ctc::greedy_decode(&z, t, v)? } else { beam_decode(&z, t, v, beam)?.0 };
    let program = if labels.is_empty() {
        Vec::new()
    } else {
        let (toks, _) = force_align(&z, t, v, &labels)?;
        tokens_to_program(model, units, &toks)
    };
    Ok(Description { name: name.to_string(), num_frames, program })
}
