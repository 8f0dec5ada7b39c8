//! The front door of description: [`Describer`] turns a sequence into its [`Description`].
//!
//! The path of one sequence: the common preprocessing ([`crate::features::prepare`]), the
//! model's units ([`Model::units`]), then for each committee member its network, prefix-beam
//! decoding, forced alignment ([`Describer::decode`]) and the count refinement
//! ([`crate::refine`]); a committee keeps the medoid of its members' descriptions.

use crate::ctc::{beam_decode, force_align, greedy_decode, label_symbols, positions_to_primitives, AlignedToken};
use crate::description::{Block, Description, Repetition};
use crate::features::Unit;
use crate::model::Model;
use crate::refine::{refine, RefineParams, SharedWork};
use crate::DescribeError;
use pmc_motion::Sequence;

/// Prefix-beam width of [`Describer::new`].
pub const DEFAULT_BEAM: usize = 8;

/// Window of [`Describer::new`], in frames: longer sequences are described in overlapping
/// windows of this length (100 s at 30 fps; every RepCount video is shorter). Measured against
/// describing whole in docs/results.md ("Long sequences"). See [`Describer::window`].
pub const DEFAULT_WINDOW: usize = 3000;

/// The shortest window [`Describer::window`] accepts, in frames.
pub const MIN_WINDOW: usize = 300;

/// Describes sequences with one model: its settings are the prefix-beam width and the count
/// refinement (on by default, with its phase step). With a committee model every member
/// describes the sequence and the medoid description is kept ([`medoid`]).
#[derive(Clone)]
pub struct Describer<'m> {
    model: &'m Model,
    refine: Option<RefineParams>,
    beam: usize,
    window: usize,
    /// Name blocks with the model's span classifier too (where it has one).
    classify: bool,
    /// The open vocabulary's threshold (None: the vocabulary's own default).
    min_confidence: Option<f64>,
}

impl<'m> Describer<'m> {
    /// The default settings: beam width [`DEFAULT_BEAM`], the default refinement.
    pub fn new(model: &'m Model) -> Describer<'m> {
        Describer { model, refine: Some(RefineParams::default()), beam: DEFAULT_BEAM, window: DEFAULT_WINDOW, classify: true, min_confidence: None }
    }

    /// Length in frames (at least [`MIN_WINDOW`]) above which a sequence is described in
    /// overlapping windows of this length, so that memory stays bounded and time linear in the
    /// sequence's length: the alignment and the count refinement cost the square of what they
    /// look at. Windows overlap by a quarter; each repetition is taken from the window whose
    /// centre part holds its middle, and blocks of one concept that meet at a window's border
    /// are joined.
    pub fn window(mut self, frames: usize) -> Self {
        self.window = frames.max(MIN_WINDOW);
        self
    }

    /// Prefix-beam width of the CTC decoding (1 = best path).
    pub fn beam(mut self, beam: usize) -> Self {
        self.beam = beam;
        self
    }

    /// The count refinement's settings; `None`: the network's counts alone.
    pub fn refinement(mut self, refine: Option<RefineParams>) -> Self {
        self.refine = refine;
        self
    }

    /// The default refinement without its phase step (a model without a phase counter has none
    /// anyway).
    pub fn without_phase(mut self) -> Self {
        if let Some(p) = &mut self.refine {
            p.phase_weight = 0.0;
        }
        self
    }

    /// Blocks named by the network alone, without the model's span classifier (the ablation
    /// `pmc eval describe` reports as `model_no_classifier`).
    pub fn without_classifier(mut self) -> Self {
        self.classify = false;
        self
    }

    /// With a model that has an open vocabulary ([`crate::vocab`]): blocks whose confidence is
    /// under this (in [0, 1]; clamped) are named [`crate::vocab::UNKNOWN`]. 0: every block keeps
    /// a name (taught concepts are still named). Default: the vocabulary's own threshold.
    pub fn min_confidence(mut self, c: f64) -> Self {
        self.min_confidence = Some(if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) });
        self
    }

    /// The threshold in use: the one set, else the model's vocabulary's (None without one).
    pub fn confidence_threshold(&self) -> Option<f64> {
        self.model.vocabulary().map(|v| self.min_confidence.unwrap_or(v.min_confidence))
    }

    pub fn model(&self) -> &'m Model {
        self.model
    }

    /// The window length in frames ([`Describer::window`]).
    pub fn window_frames(&self) -> usize {
        self.window
    }

    /// These settings with another model.
    pub(crate) fn with_model<'n>(&self, model: &'n Model) -> Describer<'n> {
        Describer { model, refine: self.refine.clone(), beam: self.beam, window: self.window, classify: self.classify, min_confidence: self.min_confidence }
    }

    /// The description of a sequence from any source (raw keypoints, any layout): named after
    /// the sequence, spans in its frames.
    pub fn describe(&self, seq: &Sequence) -> Result<Description, DescribeError> {
        self.describe_with_progress(seq, &mut |_, _| {})
    }

    /// [`Describer::describe`], calling `progress(frames done, total frames)` after each window
    /// (once for a sequence that fits in one).
    pub fn describe_with_progress(&self, seq: &Sequence, progress: &mut dyn FnMut(usize, usize)) -> Result<Description, DescribeError> {
        let t_n = seq.num_frames();
        let mut d = if t_n > self.window {
            let window = |a: usize, b: usize| -> Result<Description, DescribeError> {
                let w = seq.slice(a, b);
                if (0..w.num_frames()).all(|t| !w.frame_detected(t)) {
                    return Ok(nothing(&w, "no joint is detected".into()));
                }
                self.describe_whole(&crate::features::prepare(&w)?)
                    .map_err(|e| DescribeError::Input(format!("frames {a}-{}: {e}", b - 1)))
            };
            self.windowed(t_n, window, progress)?
        } else {
            let d = self.describe_whole(&crate::features::prepare(seq)?)?;
            progress(t_n, t_n);
            d
        };
        d.name = seq.source.name.clone();
        Ok(d)
    }

    /// The description of a sequence already prepared by [`crate::features::prepare`].
    pub fn describe_prepared(&self, prep: &Sequence) -> Result<Description, DescribeError> {
        let t_n = prep.num_frames();
        if t_n <= self.window {
            return self.describe_whole(prep);
        }
        let mut d = self.windowed(t_n, |a, b| self.describe_whole(&prep.slice(a, b)), &mut |_, _| {})?;
        d.name = prep.source.name.clone();
        Ok(d)
    }

    /// One window (or a whole short sequence): nothing for a still or non-body input, else the
    /// model's description.
    fn describe_whole(&self, prep: &Sequence) -> Result<Description, DescribeError> {
        if let Some(why) = crate::features::not_a_moving_body(prep) {
            return Ok(nothing(prep, why));
        }
        let units = self.model.units(prep)?;
        self.describe_units(prep, &units)
    }

    /// The description of `t_n` frames from the descriptions of overlapping windows
    /// (`describe(a, b)` describes frames [a, b) with spans relative to a).
    fn windowed(
        &self,
        t_n: usize,
        mut describe: impl FnMut(usize, usize) -> Result<Description, DescribeError>,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Description, DescribeError> {
        let spans = windows(t_n, self.window);
        // The centre part of window k: from the middle of its overlap with window k - 1 to the
        // middle of its overlap with window k + 1.
        let cut = |k: usize| -> usize {
            if k == 0 {
                0
            } else if k == spans.len() {
                t_n
            } else {
                (spans[k].0 + spans[k - 1].1) / 2
            }
        };
        let mut stitch = Stitcher::default();
        let mut reasons = Vec::new();
        for (k, &(a, b)) in spans.iter().enumerate() {
            let d = describe(a, b)?;
            reasons.extend(d.reason.clone());
            stitch.push(k, a, (cut(k), cut(k + 1)), d);
            progress(b, t_n);
        }
        // Nothing found anywhere and every window said why: say the first reason.
        let program = stitch.program;
        let reason = if program.is_empty() && reasons.len() == spans.len() { reasons.into_iter().next() } else { None };
        Ok(Description { name: String::new(), num_frames: t_n, program, reason })
    }

    /// The description of a prepared sequence given its units (as [`Model::units`] gives them).
    pub fn describe_units(&self, prep: &Sequence, units: &[Unit]) -> Result<Description, DescribeError> {
        let name = &prep.source.name;
        // Phase-counter input windows, grown territories and peak counts depend on the sequence
        // and the settings only, so a committee's members share them.
        let memo = SharedWork::default();
        if units.is_empty() {
            return Err(DescribeError::Input(format!("{name}: no units (sequence too short?)")));
        }
        // Each member's logits, computed once: decoding and the naming of blocks share them.
        let members: Vec<&Model> = std::iter::once(self.model).chain(self.model.voters()).collect();
        let logits = members.iter().map(|m| m.logits(&m.features(units)?)).collect::<Result<Vec<_>, _>>()?;
        let one = |m: &Model, (z, t, v): &(Vec<f32>, usize, usize)| -> Result<Description, DescribeError> {
            let d = decode_logits(m, units, (z, *t, *v), name, prep.num_frames(), self.beam)?;
            match &self.refine {
                Some(p) => refine(m, units, prep, d, p, &memo),
                None => Ok(d),
            }
        };
        let mut all = members.iter().zip(&logits).map(|(m, z)| one(m, z)).collect::<Result<Vec<_>, _>>()?;
        let k = if all.len() == 1 { 0 } else { medoid(&all.iter().map(|d| d.tokens()).collect::<Vec<_>>()) };
        let d = all.swap_remove(k);
        let d = match (self.classify, self.model.classifier()) {
            (true, Some(c)) if d.program.is_empty() => name_whole(self.model, c, prep, units, &logits, d)?,
            (true, Some(c)) => name_blocks(self.model, c, prep, units, &logits, d)?,
            _ => d,
        };
        match (self.model.vocabulary(), self.confidence_threshold()) {
            (Some(v), Some(t)) => open_blocks(self.model, v, prep, units, &logits, d, t),
            // Naming scores are not calibrated confidences: without a vocabulary, none.
            _ => Ok(Description { program: d.program.into_iter().map(|b| Block { confidence: None, ..b }).collect(), ..d }),
        }
    }

    /// The network's own reading of units (decoding and alignment, no refinement) with the
    /// model's first member; `num_frames` is the length of the sequence they came from.
    pub fn decode(&self, units: &[Unit], name: &str, num_frames: usize) -> Result<Description, DescribeError> {
        decode(self.model, units, name, num_frames, self.beam)
    }

    /// Forced alignment of a known transcript (one token per repetition, concept names of the
    /// model) to a sequence from any source: each repetition's frame span and score, by the
    /// model's first member.
    /// The alignment costs the square of the sequence's length, so a sequence longer than the
    /// window ([`Describer::window`]) is refused.
    pub fn align(&self, seq: &Sequence, tokens: &[String]) -> Result<Description, DescribeError> {
        if seq.num_frames() > self.window {
            return Err(DescribeError::Input(format!(
                "{}: {} frames is too long to align a transcript to (at most {}, the describer's window)",
                seq.source.name,
                seq.num_frames(),
                self.window
            )));
        }
        let prep = crate::features::prepare(seq)?;
        let units = self.model.units(&prep)?;
        let labels = label_symbols(tokens, &self.model.config.concepts)?;
        let (z, t, v) = self.model.logits(&self.model.features(&units)?)?;
        let program = aligned_blocks(self.model, &units, (&z, t, v), &labels)?;
        Ok(Description { name: seq.source.name.clone(), num_frames: seq.num_frames(), program, reason: None })
    }
}

/// Network, decoding and alignment of one model on `units`.
fn decode(model: &Model, units: &[Unit], name: &str, num_frames: usize, beam: usize) -> Result<Description, DescribeError> {
    if units.is_empty() {
        return Err(DescribeError::Input(format!("{name}: no units (sequence too short?)")));
    }
    let (z, t, v) = model.logits(&model.features(units)?)?;
    decode_logits(model, units, (&z, t, v), name, num_frames, beam)
}

/// Decoding and alignment of one model's logits on `units`.
fn decode_logits(
    model: &Model,
    units: &[Unit],
    (z, t, v): (&[f32], usize, usize),
    name: &str,
    num_frames: usize,
    beam: usize,
) -> Result<Description, DescribeError> {
    let labels = if beam <= 1 { greedy_decode(z, t, v)? } else { beam_decode(z, t, v, beam)?.0 };
    let program = if labels.is_empty() { Vec::new() } else { aligned_blocks(model, units, (z, t, v), &labels)? };
    Ok(Description { name: name.to_string(), num_frames, program, reason: None })
}

/// The empty description of a sequence, with the reason.
fn nothing(seq: &Sequence, why: String) -> Description {
    Description { name: seq.source.name.clone(), num_frames: seq.num_frames(), program: Vec::new(), reason: Some(why) }
}

/// Joins the descriptions of overlapping windows into one program, window after window: window
/// `k` starting at frame `a` contributes the repetitions whose middle lies in its centre part
/// `[lo, hi)`; blocks of one concept from neighbouring windows are joined, and where a window's
/// first repetition overlaps the previous window's last, the overlap is split at its middle (the
/// only change a later window makes to what earlier ones gave: the end of the last repetition).
/// The offline windowed description and the live describer ([`crate::live`]) both use it.
#[derive(Clone, Debug, Default)]
pub(crate) struct Stitcher {
    pub program: Vec<Block>,
    last_window: Option<usize>,
}

impl Stitcher {
    pub fn push(&mut self, k: usize, a: usize, (lo, hi): (usize, usize), d: Description) {
        for block in d.program {
            let reps: Vec<Repetition> = block
                .repetitions
                .iter()
                .map(|r| Repetition { start_frame: r.start_frame + a, end_frame: r.end_frame + a, score: r.score })
                .filter(|r| (lo..hi).contains(&((r.start_frame + r.end_frame) / 2)))
                .collect();
            if let Some(mut b) = Block::from_repetitions(block.concept, reps) {
                b.confidence = block.confidence;
                self.join(k, b);
            }
        }
    }

    fn join(&mut self, k: usize, mut b: Block) {
        if let Some(prev) = self.program.last_mut() {
            let (p_end, first) = (prev.repetitions.last().map_or(0, |r| r.end_frame), &mut b.repetitions[0]);
            if first.start_frame < p_end {
                let p_start = prev.repetitions.last().map_or(0, |r| r.start_frame);
                let mid = ((first.start_frame + p_end) / 2).clamp(p_start + 1, first.end_frame.saturating_sub(1).max(p_start + 1));
                if let Some(r) = prev.repetitions.last_mut() {
                    r.end_frame = mid;
                }
                first.start_frame = mid;
                first.end_frame = first.end_frame.max(mid + 1);
                prev.end_frame = mid;
                b.start_frame = mid;
            }
            if prev.concept == b.concept && Some(k) != self.last_window {
                prev.absorb(b);
                self.last_window = Some(k);
                return;
            }
        }
        self.last_window = Some(k);
        self.program.push(b);
    }
}

/// Windows [a, b) of `window` frames covering `t_n > window` frames, overlapping by at least a
/// quarter of a window, spread evenly so that all have the full length.
fn windows(t_n: usize, window: usize) -> Vec<(usize, usize)> {
    let overlap = window / 4;
    let stride = window - overlap;
    let n = (t_n - overlap).div_ceil(stride).max(2);
    (0..n)
        .map(|k| {
            let a = ((k * (t_n - window)) as f64 / (n - 1) as f64).round() as usize;
            (a, a + window)
        })
        .collect()
}

/// The blocks of the forced alignment of label symbols to `units`, given the network's logits
/// for them (row-major T x V).
/// Names each block of a description by the mean of two distributions over the concepts: the
/// network's (the non-blank posteriors over the block's lattice positions, summed, averaged over
/// a committee's members, renormalised) and the span classifier's over the block's territory
/// (the sequence cut at the middles of the gaps between blocks: the whole sequence for a
/// one-block program, as the classifier was fitted on whole clips and videos; a block's own span
/// is often a small part of a clip, which it reads badly); then joins neighbouring blocks that
/// now name the same concept. Counts and spans are unchanged.
fn name_blocks(
    model: &Model,
    cls: &crate::classify::SpanClassifier,
    prep: &Sequence,
    units: &[Unit],
    logits: &[(Vec<f32>, usize, usize)],
    d: Description,
) -> Result<Description, DescribeError> {
    if d.program.is_empty() {
        return Ok(d);
    }
    let n_c = model.config.concepts.len();
    let (post, t_n) = summed_posteriors(logits);
    let spans = territories(&d.program, prep.num_frames());
    let mut program: Vec<Block> = Vec::with_capacity(d.program.len());
    for (mut b, (ta, tb)) in d.program.into_iter().zip(spans) {
        let (i0, i1) = block_units(units, &b);
        let p_net = net_distribution(&post, n_c, 2 * i0..(2 * i1).min(t_n.saturating_sub(1)) + 1);
        let (best, score) = best_of_both(&p_net, &cls.read(prep, ta, tb)?);
        b.concept = model.config.concepts[best].clone();
        b.confidence = Some(score);
        push_joined(&mut program, b);
    }
    Ok(Description { program, ..d })
}

/// Appends a block to a program, joined to the last block when both name the same concept.
fn push_joined(program: &mut Vec<Block>, b: Block) {
    match program.last_mut() {
        Some(prev) if prev.concept == b.concept => prev.absorb(b),
        _ => program.push(b),
    }
}

/// The territory of each block of a program over `t_frames` frames: from the middle of the gap
/// before it to the middle of the gap after it (the whole sequence for a one-block program),
/// never less than the block itself.
pub(crate) fn territories(program: &[Block], t_frames: usize) -> Vec<(usize, usize)> {
    let cuts: Vec<usize> = std::iter::once(0)
        .chain(program.windows(2).map(|w| (w[0].end_frame + w[1].start_frame.max(w[0].end_frame)) / 2))
        .chain(std::iter::once(t_frames))
        .collect();
    program
        .iter()
        .enumerate()
        .map(|(bi, b)| {
            let (ta, tb) = (cuts[bi].min(b.start_frame), cuts[bi + 1].max(b.end_frame).min(t_frames));
            (ta, tb.max(ta + 1))
        })
        .collect()
}

/// Judges each block of a description with the model's open vocabulary ([`crate::vocab`]):
/// its confidence that the movement is of a known concept is
/// [`crate::vocab::Vocabulary::score_confidence`] of the [`crate::vocab::block_score`] of its
/// naming score (the mean of the network's and the span classifier's probability of the concept,
/// as [`name_blocks`] left it in `confidence`; for a model without a classifier, the network's
/// probability over the block's lattice rows) and its repetitions' mean score; under
/// `min_confidence` the block is [`crate::vocab::UNKNOWN`]. Where the
/// vocabulary has taught concepts, a block whose features over its territory are nearest to a
/// taught prototype ([`crate::vocab::Vocabulary::taught_name`]) takes that name
/// (the network cannot name taught concepts) and the distance confidence. Neighbouring blocks
/// that now name the same concept are joined. Counts and spans are unchanged.
fn open_blocks(
    model: &Model,
    vocab: &crate::vocab::Vocabulary,
    prep: &Sequence,
    units: &[Unit],
    logits: &[(Vec<f32>, usize, usize)],
    d: Description,
    min_confidence: f64,
) -> Result<Description, DescribeError> {
    if d.program.is_empty() {
        return Ok(d);
    }
    let spans = territories(&d.program, prep.num_frames());
    let n_c = model.config.concepts.len();
    let post = d.program.iter().any(|b| b.confidence.is_none()).then(|| summed_posteriors(logits));
    let mut program: Vec<Block> = Vec::with_capacity(d.program.len());
    for (mut b, (ta, tb)) in d.program.into_iter().zip(spans) {
        let score = match (b.confidence, &post) {
            (Some(s), _) => s,
            (None, Some((post, t_n))) => {
                let (i0, i1) = block_units(units, &b);
                let p_net = net_distribution(post, n_c, 2 * i0..(2 * i1).min(t_n.saturating_sub(1)) + 1);
                model.config.concepts.iter().position(|c| *c == b.concept).map_or(0.0, |k| p_net[k])
            }
            (None, None) => 0.0,
        };
        let rep = b.repetitions.iter().map(|r| r.score).sum::<f64>() / b.repetitions.len().max(1) as f64;
        b.confidence = Some(vocab.score_confidence(crate::vocab::block_score(score, rep)));
        let taught = if vocab.has_taught() { vocab.taught_name(&crate::vocab::Vocabulary::features(prep, ta, tb)?)? } else { None };
        match taught {
            Some((name, c)) => {
                b.concept = name;
                b.confidence = Some(c);
            }
            None if b.confidence.is_some_and(|c| c < min_confidence) => b.concept = crate::vocab::UNKNOWN.to_string(),
            None => {}
        }
        push_joined(&mut program, b);
    }
    Ok(Description { program, ..d })
}

/// The first and last unit whose middle lies in a block (at least the one holding its first
/// frame).
fn block_units(units: &[Unit], b: &Block) -> (usize, usize) {
    let mid = |u: &Unit| (u.start_frame + u.end_frame) / 2;
    let inside: Vec<usize> = (0..units.len()).filter(|&i| (b.start_frame..b.end_frame).contains(&mid(&units[i]))).collect();
    match (inside.first(), inside.last()) {
        (Some(&a), Some(&z)) => (a, z),
        _ => {
            let i = units.iter().position(|u| u.end_frame > b.start_frame).unwrap_or(units.len() - 1);
            (i, i)
        }
    }
}

/// Posteriors (row-major T x V) of the members' logits, summed over the members; and T.
fn summed_posteriors(logits: &[(Vec<f32>, usize, usize)]) -> (Vec<f64>, usize) {
    let mut post: Vec<f64> = Vec::new();
    let mut t_n = 0;
    for (z, t, v) in logits {
        let (t, v) = (*t, *v);
        if post.is_empty() {
            post = vec![0.0; t * v];
            t_n = t;
        }
        for r in 0..t {
            let row = &z[r * v..(r + 1) * v];
            let mx = row.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b)) as f64;
            let e: Vec<f64> = row.iter().map(|&x| (x as f64 - mx).exp()).collect();
            let sum: f64 = e.iter().sum();
            for k in 0..v {
                post[r * v + k] += e[k] / sum;
            }
        }
    }
    (post, t_n)
}

/// The network's distribution over the concepts on lattice rows `rows` of summed posteriors
/// (T x (C + 1), blank first): the non-blank posteriors summed, normalised (uniform if none).
fn net_distribution(post: &[f64], n_c: usize, rows: std::ops::Range<usize>) -> Vec<f64> {
    let v = n_c + 1;
    let mut p = vec![0.0; n_c];
    for r in rows {
        for c in 0..n_c {
            p[c] += post[r * v + c + 1];
        }
    }
    let total: f64 = p.iter().sum();
    if total > 0.0 {
        p.iter_mut().for_each(|x| *x /= total);
    } else {
        p.iter_mut().for_each(|x| *x = 1.0 / n_c as f64);
    }
    p
}

/// The concept with the highest mean of two distributions, and that mean (ties go to the lower
/// concept index).
fn best_of_both(p_net: &[f64], p_cls: &[f64]) -> (usize, f64) {
    let score = |c: usize| 0.5 * (p_net[c] + p_cls[c]);
    let best = (1..p_net.len()).fold(0, |a, c| if score(c) > score(a) { c } else { a });
    (best, score(best))
}

/// The smallest score (mean of the network's and the span classifier's probability) at which a
/// moving sequence the network read no repetition in is named: the concept is then more likely
/// than all the others together.
pub const MIN_WHOLE_SCORE: f64 = 0.5;

/// A moving sequence (it passed the still / non-body gate) in which neither the network nor
/// the count refinement found a repetition: often one short action (a golf swing, a pitch) that
/// the network, trained mostly on runs of repetitions, leaves blank. It is named as a whole by
/// the mean of the network's non-blank posteriors over all its positions (normalised) and the
/// span classifier's reading of the whole sequence; when that concept's score is at least
/// [`MIN_WHOLE_SCORE`], the program is one repetition of it, placed by forced alignment with
/// the first member, its score that mean. Otherwise the program stays empty.
fn name_whole(
    model: &Model,
    cls: &crate::classify::SpanClassifier,
    prep: &Sequence,
    units: &[Unit],
    logits: &[(Vec<f32>, usize, usize)],
    d: Description,
) -> Result<Description, DescribeError> {
    let n_c = model.config.concepts.len();
    let (post, t_n) = summed_posteriors(logits);
    let p_net = net_distribution(&post, n_c, 0..t_n);
    let (best, score) = best_of_both(&p_net, &cls.read(prep, 0, prep.num_frames())?);
    if score < MIN_WHOLE_SCORE {
        return Ok(d);
    }
    let (z, t, w) = &logits[0];
    let mut program = aligned_blocks(model, units, (z, *t, *w), &[best + 1])?;
    for b in &mut program {
        b.repetitions.iter_mut().for_each(|r| r.score = score);
        b.confidence = Some(score);
    }
    Ok(Description { program, ..d })
}

pub(crate) fn aligned_blocks(model: &Model, units: &[Unit], (z, t, v): (&[f32], usize, usize), labels: &[usize]) -> Result<Vec<Block>, DescribeError> {
    let (toks, _) = force_align(z, t, v, labels)?;
    Ok(tokens_to_program(model, units, &toks))
}

/// The index of the medoid of token sequences: the one with the smallest summed edit distance
/// to all the others (ties: the earliest). For one-concept descriptions of one exercise this is
/// the median count; a concept most members agree on wins over a count. 0 for an empty slice.
fn medoid<T: PartialEq>(seqs: &[Vec<T>]) -> usize {
    let cost = |i: usize| -> usize { seqs.iter().map(|b| crate::metrics::edit_distance(&seqs[i], b)).sum() };
    (0..seqs.len()).min_by_key(|&i| (cost(i), i)).unwrap_or(0)
}

/// Aligned label symbols to repetitions: token positions -> unit range -> frames.
///
/// CTC emits a token on one or a few units of its repetition (a spike), so the emitted units are
/// not the repetition's extent. Within a block of the same concept, repetition i spans from the
/// midpoint between the centres of spikes i - 1 and i to the midpoint between spikes i and i + 1;
/// the first and last extend half the block's median spike spacing outwards (clamped to the
/// sequence and to the neighbouring blocks). A single-repetition block keeps its emitted units.
fn tokens_to_program(
    model: &Model,
    units: &[Unit],
    tokens: &[AlignedToken],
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

#[cfg(test)]
mod tests {
    use super::{medoid, windows};

    #[test]
    fn medoid_is_the_median_count_and_the_majority_concept() {
        let rep = |c: &str, n: usize| vec![c.to_string(); n];
        // One concept: the median count (3, 5, 4 -> the 4).
        assert_eq!(medoid(&[rep("a", 3), rep("a", 5), rep("a", 4)]), 2);
        // Two members agree on the concept, the third has a count between theirs: the concept wins.
        assert_eq!(medoid(&[rep("s", 5), rep("s", 7), rep("b", 6)]), 0);
        // Ties go to the earliest; one member is itself; none gives 0.
        assert_eq!(medoid(&[rep("a", 2), rep("a", 4)]), 0);
        assert_eq!(medoid(&[rep("a", 2)]), 0);
        assert_eq!(medoid::<String>(&[]), 0);
        // Order matters: a two-block description between two others.
        let ab = [rep("a", 3), rep("b", 2)].concat();
        let ba = [rep("b", 2), rep("a", 3)].concat();
        assert_eq!(medoid(&[ba.clone(), ab.clone(), ab.clone()]), 1);
    }

    #[test]
    fn windows_cover_the_sequence_with_full_length_and_a_quarter_of_overlap() {
        for (t_n, w) in [(301, 300), (1000, 300), (3001, 3000), (10_000, 3000), (1_000_000, 3000), (7777, 1234)] {
            let ws = windows(t_n, w);
            assert_eq!(ws[0].0, 0);
            assert_eq!(ws.last().unwrap().1, t_n, "{t_n} {w}");
            for &(a, b) in &ws {
                assert_eq!(b - a, w);
            }
            for p in ws.windows(2) {
                assert!(p[1].0 > p[0].0, "windows advance");
                assert!(p[0].1 - p[1].0 >= w / 4, "overlap of {t_n} {w}: {:?}", p);
            }
        }
    }
}
