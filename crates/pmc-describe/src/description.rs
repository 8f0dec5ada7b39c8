//! What a description is: the program of a sequence, block by block, with a frame span and a
//! score per repetition (the `--json` schema of `pmc describe`).

use serde::{Deserialize, Serialize};

/// One repetition of a block.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Repetition {
    /// First frame (inclusive).
    pub start_frame: usize,
    /// Exclusive.
    pub end_frame: usize,
    /// Confidence in [0, 1]: the mean posterior of the repetition's token over the positions
    /// aligned to it (repetitions the count refinement adds take their block's mean score).
    pub score: f64,
}

/// `count` repetitions of one concept, in order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Block {
    pub concept: String,
    pub count: usize,
    pub start_frame: usize,
    pub end_frame: usize,
    pub repetitions: Vec<Repetition>,
    /// With a model that has an open vocabulary ([`crate::vocab`]): the calibrated confidence
    /// that the block's movement is of a concept the model knows (a block under the threshold is
    /// named [`crate::vocab::UNKNOWN`]). Absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f64>,
}

impl Block {
    /// The block of `concept` made of `reps` (in order): its count and its span from the first
    /// repetition's start to the last one's end. `None` when `reps` is empty.
    pub fn from_repetitions(concept: String, reps: Vec<Repetition>) -> Option<Block> {
        let (start_frame, end_frame) = (reps.first()?.start_frame, reps.last()?.end_frame);
        Some(Block { concept, count: reps.len(), start_frame, end_frame, repetitions: reps, confidence: None })
    }

    /// Appends the repetitions of the block that follows (its concept is not checked): the
    /// count and end follow, and the confidence becomes the repetition-weighted mean of both
    /// (the one present where only one has it).
    pub fn absorb(&mut self, mut next: Block) {
        let (n, m) = (self.repetitions.len() as f64, next.repetitions.len() as f64);
        self.confidence = match (self.confidence, next.confidence) {
            (Some(a), Some(b)) if n + m > 0.0 => Some((a * n + b * m) / (n + m)),
            (a, b) => a.or(b),
        };
        self.repetitions.append(&mut next.repetitions);
        self.count = self.repetitions.len();
        self.end_frame = next.end_frame.max(self.end_frame);
    }
}

/// The description of one sequence (the `--json` schema of `pmc describe`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Description {
    pub name: String,
    pub num_frames: usize,
    pub program: Vec<Block>,
    /// Why the program is empty without the model having looked: the input does not move or is
    /// not a body ([`crate::features::not_a_moving_body`]). `None` otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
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
