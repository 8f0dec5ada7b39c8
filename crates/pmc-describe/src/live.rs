//! Live description: frames in one at a time, events out while the person moves.
//!
//! [`LiveDescriber`] is the online front door, next to the offline [`Describer`]. It keeps the
//! newest frames (at most one describer window, [`crate::DEFAULT_WINDOW`] frames) and reads them
//! two ways:
//!
//! * **Quick readings.** Every [`LiveParams::step_s`] seconds of stream, the committee's first
//!   model describes the last [`LiveParams::lookback_s`] seconds (the network's counts and
//!   names, without the count refinement or the span classifier). A repetition of that reading that ends at least
//!   [`LiveParams::guard_s`] before the newest frame, and whose middle is after every repetition
//!   already reported, is reported at once ([`LiveEvent::Repetition`], not
//!   committed), with block start and end events around runs of one concept.
//! * **Authoritative readings.** The full describer (committee, count refinement, span
//!   classifier) reads the stream in the offline path's windows of `W` frames overlapping by a
//!   quarter: a window is read once the frame after it arrives, and at the end of the stream. Its
//!   repetitions are committed, exactly as the offline windowed description stitches them
//!   ([`Stitcher`]); where they differ from what quick readings reported, a
//!   [`LiveEvent::Revision`] says so (renamed, added, removed). Committed readings never change.
//!
//! So the final program is the offline path's program wherever the stream fits in one window
//! (100 s at 30 fps, every RepCount video), and is stitched from fixed-stride windows beyond
//! (the offline path spreads its windows over a length it knows in advance); a window there that
//! cannot be described (a joint never detected in it, say) reads as nothing and the stream goes
//! on. State is bounded: at most `W` + 1 frames of keypoints and the uncommitted quick
//! repetitions; the committed program itself grows by one small record per repetition.
//!
//! Events depend on the frames only, never on how they were chunked: readings happen at fixed
//! frame numbers.

use crate::describer::Stitcher;
use crate::{Block, DescribeError, Describer, Description, Model, Repetition};
use pmc_motion::{CoordSpace, Layout, Sequence, SourceMeta};
use serde::Serialize;

/// Settings of the live describer's quick readings (the authoritative ones are the
/// describer's own).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveParams {
    /// Seconds of stream between quick readings.
    pub step_s: f64,
    /// Seconds of stream a quick reading looks at (the newest).
    pub lookback_s: f64,
    /// A quick reading's repetition is complete when it ends at least this many seconds before
    /// the newest frame.
    pub guard_s: f64,
    /// A block ends after this many seconds without a new repetition (or twice its mean
    /// repetition, if longer).
    pub idle_s: f64,
}

impl Default for LiveParams {
    /// Measured on repcount_dev with `pmc eval live` (docs/results.md, "Live description").
    fn default() -> Self {
        LiveParams { step_s: 0.5, lookback_s: 8.0, guard_s: 0.2, idle_s: 3.0 }
    }
}

/// What changed in a revision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Change {
    /// The repetition is another concept.
    Renamed,
    /// A repetition the quick readings missed.
    Added,
    /// A reported repetition that is not one.
    Removed,
}

/// A repetition as first reported, in a revision.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reported {
    pub concept: String,
    pub start_frame: usize,
    pub end_frame: usize,
}

/// One event of the live describer. Frames are stream frame numbers (the first frame pushed is
/// 0); `emitted_at_frame` is the last frame seen when the event was made. Spans are half-open.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum LiveEvent {
    /// A repetition completed (a quick reading, not committed): the `count`-th of its block.
    Repetition { concept: String, start_frame: usize, end_frame: usize, count: usize, score: f64, emitted_at_frame: usize },
    /// A run of repetitions of one concept started (spans its first repetition).
    BlockStart { concept: String, start_frame: usize, end_frame: usize, emitted_at_frame: usize },
    /// The run ended (another concept started, it was idle, or the stream ended).
    BlockEnd { concept: String, start_frame: usize, end_frame: usize, count: usize, emitted_at_frame: usize },
    /// The committed reading differs from what was reported: `concept` and the span are the
    /// committed repetition's (the reported one's for `removed`), `reported` what was reported
    /// (none for `added`).
    Revision {
        concept: String,
        start_frame: usize,
        end_frame: usize,
        change: Change,
        reported: Option<Reported>,
        emitted_at_frame: usize,
    },
}

impl LiveEvent {
    pub fn emitted_at_frame(&self) -> usize {
        match self {
            LiveEvent::Repetition { emitted_at_frame, .. }
            | LiveEvent::BlockStart { emitted_at_frame, .. }
            | LiveEvent::BlockEnd { emitted_at_frame, .. }
            | LiveEvent::Revision { emitted_at_frame, .. } => *emitted_at_frame,
        }
    }
}

/// A quick reading's repetition, reported and not yet committed.
#[derive(Clone, Debug)]
struct Quick {
    concept: String,
    start: usize,
    end: usize,
}

/// The block the quick readings are in.
#[derive(Clone, Debug)]
struct OpenBlock {
    concept: String,
    start: usize,
    last_end: usize,
    count: usize,
}

/// The online describer: push frames, collect events, finish for the program.
pub struct LiveDescriber<'m> {
    describer: Describer<'m>,
    /// The committee's first model, for quick readings.
    quick: Model,
    layout: Layout,
    space: CoordSpace,
    fps: Option<f64>,
    name: String,
    // Quick-reading settings in frames.
    step: usize,
    lookback: usize,
    guard: usize,
    idle: usize,
    /// Authoritative windows: length and stride.
    window: usize,
    stride: usize,
    /// Frames pushed so far; the buffer holds frames [buf_start, frames).
    frames: usize,
    buf_start: usize,
    xy: Vec<[f64; 2]>,
    conf: Vec<f32>,
    /// Index of the next authoritative window (it starts at `k * stride`) and the start of its
    /// centre part (every repetition whose middle is before it is committed).
    k: usize,
    cut: usize,
    stitch: Stitcher,
    /// How many of the stitched program's repetitions have been reconciled with quick ones.
    reconciled: usize,
    quick_reps: Vec<Quick>,
    /// The end of the last repetition reported or committed: quick readings report only after it.
    frontier: usize,
    block: Option<OpenBlock>,
    revisions: usize,
    reason: Option<String>,
}

impl<'m> LiveDescriber<'m> {
    /// A live describer for a stream of `layout` frames in `space` at `fps` frames per second
    /// (`None`: 30), reading authoritatively with `describer` (its model, beam, refinement and
    /// window).
    pub fn new(describer: Describer<'m>, layout: Layout, space: CoordSpace, fps: Option<f64>, params: LiveParams) -> Result<LiveDescriber<'m>, DescribeError> {
        let rate = fps.filter(|f| f.is_finite() && *f > 0.0).unwrap_or(30.0);
        let frames_of = |s: f64| -> usize { (s * rate).round().max(1.0) as usize };
        let window = describer.window_frames();
        let quick = describer.model().without_voters()?;
        Ok(LiveDescriber {
            step: frames_of(params.step_s),
            lookback: frames_of(params.lookback_s).min(window),
            guard: frames_of(params.guard_s),
            idle: frames_of(params.idle_s),
            stride: window - window / 4,
            window,
            describer,
            quick,
            layout,
            space,
            fps,
            name: String::new(),
            frames: 0,
            buf_start: 0,
            xy: Vec::new(),
            conf: Vec::new(),
            k: 0,
            cut: 0,
            stitch: Stitcher::default(),
            reconciled: 0,
            quick_reps: Vec::new(),
            frontier: 0,
            block: None,
            revisions: 0,
            reason: None,
        })
    }

    /// The name the final description carries.
    pub fn named(mut self, name: &str) -> Self {
        self.name = name.to_string();
        self
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Revision events so far.
    pub fn revisions(&self) -> usize {
        self.revisions
    }

    /// Frames of keypoints held now (at most the describer's window and one).
    pub fn buffered_frames(&self) -> usize {
        self.frames - self.buf_start
    }

    /// Pushes one frame: the layout's joints in order, positions and confidences (a missing
    /// joint is NaN with confidence 0; a frame without a person has every joint missing).
    /// Returns the events this frame produced (usually none).
    pub fn push(&mut self, xy: &[[f64; 2]], conf: &[f32]) -> Result<Vec<LiveEvent>, DescribeError> {
        let j = self.layout.num_joints();
        if xy.len() != j || conf.len() != j {
            return Err(DescribeError::Input(format!(
                "frame {}: {} positions and {} confidences for the {j} joints of {}",
                self.frames,
                xy.len(),
                conf.len(),
                self.layout.describe()
            )));
        }
        for (i, (p, c)) in xy.iter().zip(conf).enumerate() {
            let ok_c = c.is_finite() && *c >= 0.0 && *c <= 1.0 + 1e-4;
            let finite = p[0].is_finite() && p[1].is_finite();
            if !ok_c || !(finite || (p[0].is_nan() && p[1].is_nan() && *c == 0.0)) {
                return Err(DescribeError::Input(format!(
                    "frame {}, joint {}: position ({}, {}) with confidence {c} (a position must be finite, or NaN with confidence 0)",
                    self.frames,
                    self.layout.joint_names()[i],
                    p[0],
                    p[1]
                )));
            }
        }
        self.xy.extend_from_slice(xy);
        self.conf.extend_from_slice(conf);
        self.frames += 1;
        let mut events = Vec::new();
        // A window is read when the frame after it arrives, so that a stream of exactly one
        // window is read whole at its end, as offline.
        if self.frames == self.k * self.stride + self.window + 1 {
            self.read_window(false, &mut events)?;
        }
        if self.k > 0 {
            // What the next window and the quick readings need; nothing older.
            self.buf_start_at((self.k * self.stride).min(self.frames.saturating_sub(self.lookback)));
        }
        if self.frames.is_multiple_of(self.step) {
            self.quick_reading(&mut events)?;
        }
        Ok(events)
    }

    /// Pushes a frame in which nobody was found.
    pub fn push_missing(&mut self) -> Result<Vec<LiveEvent>, DescribeError> {
        let j = self.layout.num_joints();
        self.push(&vec![[f64::NAN; 2]; j], &vec![0.0; j])
    }

    /// Pushes every frame of a sequence (in this describer's layout).
    pub fn push_sequence(&mut self, seq: &Sequence) -> Result<Vec<LiveEvent>, DescribeError> {
        if seq.layout() != self.layout {
            return Err(DescribeError::Input(format!("a {} chunk for a {} stream", seq.layout().describe(), self.layout.describe())));
        }
        let mut events = Vec::new();
        for t in 0..seq.num_frames() {
            events.extend(self.push(seq.frame(t), seq.frame_conf(t))?);
        }
        Ok(events)
    }

    /// Ends the stream: the last authoritative reading, its revisions, the end of the open
    /// block, and the final description (the program every committed event belongs to).
    pub fn finish(mut self) -> Result<(Vec<LiveEvent>, Description), DescribeError> {
        let mut events = Vec::new();
        if self.frames > self.k * self.stride {
            self.read_window(true, &mut events)?;
        }
        self.close_block(self.frames.saturating_sub(1), &mut events);
        let program = std::mem::take(&mut self.stitch.program);
        let reason = if program.is_empty() { self.reason.take().or_else(|| (self.frames == 0).then(|| "no frames".to_string())) } else { None };
        Ok((events, Description { name: self.name.clone(), num_frames: self.frames, program, reason }))
    }

    /// Buffered frames [a, b) as a sequence.
    fn slice(&self, a: usize, b: usize) -> Result<Sequence, DescribeError> {
        let j = self.layout.num_joints();
        let (i, k) = ((a - self.buf_start) * j, (b - self.buf_start) * j);
        Sequence::new(self.layout, self.xy[i..k].to_vec(), self.conf[i..k].to_vec(), self.space)
            .map(|s| s.with_fps(self.fps).with_source(SourceMeta { name: self.name.clone(), ..SourceMeta::default() }))
            .map_err(|e| DescribeError::Input(e.to_string()))
    }

    /// The authoritative reading of window `k` (complete, or the stream's last), its commits
    /// and revisions; then the buffer drops what no later reading needs.
    fn read_window(&mut self, last: bool, events: &mut Vec<LiveEvent>) -> Result<(), DescribeError> {
        let a = self.k * self.stride;
        let b = if last { self.frames } else { a + self.window };
        let seq = self.slice(a, b)?;
        let d = if a == 0 && last {
            // The whole stream in one window: exactly the offline description.
            self.describer.describe(&seq)?
        } else {
            let nothing = |why: String| Description { name: String::new(), num_frames: b - a, program: Vec::new(), reason: Some(why) };
            if (0..seq.num_frames()).all(|t| !seq.frame_detected(t)) {
                nothing("no joint is detected".into())
            } else {
                match crate::features::prepare(&seq).and_then(|p| self.describer.describe_prepared(&p)) {
                    Ok(d) => d,
                    Err(DescribeError::Input(why)) => nothing(format!("frames {a}-{}: {why}", b - 1)),
                    Err(e) => return Err(e),
                }
            }
        };
        self.reason = d.reason.clone().or(self.reason.take());
        // The centre part ends at the middle of the overlap with the next window.
        let hi = if last { b } else { ((self.k + 1) * self.stride + b) / 2 };
        self.stitch.push(self.k, a, (self.cut, hi), d);
        self.cut = hi;
        self.k += 1;
        // The last stitched repetition may still lose the end of its span to the next window's
        // first: it is committed with that window (or at the end of the stream).
        let all: Vec<(String, Repetition)> =
            self.stitch.program.iter().flat_map(|bl| bl.repetitions.iter().map(move |r| (bl.concept.clone(), r.clone()))).collect();
        let upto = if last { all.len() } else { all.len().saturating_sub(1) };
        let boundary = if last { usize::MAX } else { all.get(upto).map_or(hi, |(_, r)| r.start_frame.min(hi)) };
        self.reconcile(&all[self.reconciled.min(upto)..upto], boundary, events);
        self.reconciled = upto;
        Ok(())
    }

    fn buf_start_at(&mut self, start: usize) {
        if start > self.buf_start {
            let j = self.layout.num_joints();
            let n = (start - self.buf_start) * j;
            self.xy.drain(..n);
            self.conf.drain(..n);
            self.buf_start = start;
        }
    }

    /// Compares committed repetitions with the quick ones whose middle is before `boundary`:
    /// the same repetition where they overlap by half of the shorter, else added or removed.
    fn reconcile(&mut self, committed: &[(String, Repetition)], boundary: usize, events: &mut Vec<LiveEvent>) {
        let n_quick = self.quick_reps.iter().take_while(|q| (q.start + q.end) / 2 < boundary).count();
        let quick: Vec<Quick> = self.quick_reps.drain(..n_quick).collect();
        let at = self.frames.saturating_sub(1);
        let mut used = vec![false; quick.len()];
        let mut out = Vec::new();
        for (concept, r) in committed {
            let found = quick.iter().enumerate().find(|(i, q)| {
                let overlap = q.end.min(r.end_frame).saturating_sub(q.start.max(r.start_frame));
                !used[*i] && 2 * overlap >= (q.end - q.start).min(r.end_frame - r.start_frame).max(1)
            });
            let reported = |q: &Quick| Reported { concept: q.concept.clone(), start_frame: q.start, end_frame: q.end };
            match found {
                Some((i, q)) => {
                    used[i] = true;
                    if q.concept != *concept {
                        out.push((r.start_frame, LiveEvent::Revision {
                            concept: concept.clone(),
                            start_frame: r.start_frame,
                            end_frame: r.end_frame,
                            change: Change::Renamed,
                            reported: Some(reported(q)),
                            emitted_at_frame: at,
                        }));
                    }
                }
                None => out.push((r.start_frame, LiveEvent::Revision {
                    concept: concept.clone(),
                    start_frame: r.start_frame,
                    end_frame: r.end_frame,
                    change: Change::Added,
                    reported: None,
                    emitted_at_frame: at,
                })),
            }
            self.frontier = self.frontier.max(r.end_frame);
        }
        for (q, _) in quick.iter().zip(&used).filter(|(_, u)| !**u) {
            out.push((q.start, LiveEvent::Revision {
                concept: q.concept.clone(),
                start_frame: q.start,
                end_frame: q.end,
                change: Change::Removed,
                reported: Some(Reported { concept: q.concept.clone(), start_frame: q.start, end_frame: q.end }),
                emitted_at_frame: at,
            }));
        }
        out.sort_by_key(|(s, _)| *s);
        self.revisions += out.len();
        events.extend(out.into_iter().map(|(_, e)| e));
    }

    /// A quick reading of the newest frames: reports the repetitions it finds complete.
    fn quick_reading(&mut self, events: &mut Vec<LiveEvent>) -> Result<(), DescribeError> {
        let now = self.frames;
        let at = now - 1;
        let wa = self.buf_start.max(now.saturating_sub(self.lookback));
        let seq = self.slice(wa, now)?;
        let d = if (0..seq.num_frames()).any(|t| seq.frame_detected(t)) {
            // The network's counts and names alone: the count refinement and the span
            // classifier read whole blocks, which a few seconds do not hold (both made quick
            // readings worse: docs/results.md, "Live description").
            let quick = self.describer.with_model(&self.quick).refinement(None).without_classifier();
            match quick.describe(&seq) {
                Ok(d) => Some(d),
                // Too few units or the like: this reading says nothing.
                Err(DescribeError::Input(_)) | Err(DescribeError::Infeasible { .. }) => None,
                Err(e) => return Err(e),
            }
        } else {
            None
        };
        for bl in d.iter().flat_map(|d| &d.program) {
            for r in &bl.repetitions {
                let (s, e) = (r.start_frame + wa, r.end_frame + wa);
                let complete = e + self.guard <= now;
                // A repetition that starts at the reading's first frames may be cut by it.
                let whole = wa == 0 || s >= wa + self.guard;
                if complete && whole && (s + e) / 2 >= self.cut.max(self.frontier) {
                    self.report(&bl.concept, s, e, r.score, at, events);
                }
            }
        }
        if let Some(b) = &self.block {
            let mean = (b.last_end - b.start) / b.count.max(1);
            if now > b.last_end + self.idle.max(2 * mean) {
                self.close_block(at, events);
            }
        }
        Ok(())
    }

    fn report(&mut self, concept: &str, s: usize, e: usize, score: f64, at: usize, events: &mut Vec<LiveEvent>) {
        let fresh = match &self.block {
            Some(b) => b.concept != concept || s > b.last_end + self.idle,
            None => true,
        };
        if fresh {
            self.close_block(at, events);
            self.block = Some(OpenBlock { concept: concept.to_string(), start: s, last_end: e, count: 0 });
            events.push(LiveEvent::BlockStart { concept: concept.to_string(), start_frame: s, end_frame: e, emitted_at_frame: at });
        }
        let b = self.block.as_mut().expect("a block is open");
        b.count += 1;
        b.last_end = e;
        events.push(LiveEvent::Repetition { concept: concept.to_string(), start_frame: s, end_frame: e, count: b.count, score, emitted_at_frame: at });
        self.quick_reps.push(Quick { concept: concept.to_string(), start: s, end: e });
        self.frontier = e;
    }

    fn close_block(&mut self, at: usize, events: &mut Vec<LiveEvent>) {
        if let Some(b) = self.block.take() {
            events.push(LiveEvent::BlockEnd { concept: b.concept, start_frame: b.start, end_frame: b.last_end, count: b.count, emitted_at_frame: at });
        }
    }
}

/// The program the quick readings reported (each reported repetition once, renamed or removed
/// ones as first reported), as blocks of runs of one concept: what a user saw before any
/// revision.
pub fn reported_program(events: &[LiveEvent]) -> Vec<Block> {
    let mut program: Vec<Block> = Vec::new();
    for e in events {
        if let LiveEvent::Repetition { concept, start_frame, end_frame, score, .. } = e {
            let r = Repetition { start_frame: *start_frame, end_frame: *end_frame, score: *score };
            match program.last_mut() {
                Some(b) if b.concept == *concept => {
                    b.repetitions.push(r);
                    b.count += 1;
                    b.end_frame = *end_frame;
                }
                _ => program.extend(Block::from_repetitions(concept.clone(), vec![r])),
            }
        }
    }
    program
}

/// What `pmc eval live` measures over labelled sequences.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LiveReport {
    pub sequences: usize,
    /// Labelled sequences without a detected frame, not measured.
    pub skipped: usize,
    /// Sequences whose final live program has the offline program's tokens (concepts and
    /// counts, in order), and whose blocks and spans are identical too.
    pub final_same_tokens: usize,
    pub final_identical: usize,
    /// Sequences whose reported program ([`reported_program`], before any revision) has the
    /// offline program's tokens.
    pub reported_same_tokens: usize,
    /// Mean normalised token edit distance to the truth: offline, final live, reported.
    pub normed_offline: f64,
    pub normed_final: f64,
    pub normed_reported: f64,
    /// Annotated repetitions, and those matched one-to-one by a reported repetition (overlap of
    /// at least half the shorter).
    pub true_repetitions: usize,
    pub matched_repetitions: usize,
    /// Seconds from a matched repetition's true last frame to its report: median, 90th
    /// percentile, mean.
    pub latency_median_s: f64,
    pub latency_p90_s: f64,
    pub latency_mean_s: f64,
    /// Revision events, and the sequences that had any.
    pub revisions: usize,
    pub renamed: usize,
    pub added: usize,
    pub removed: usize,
    pub revised_sequences: usize,
    pub events: usize,
    /// Stream seconds, and seconds the live path took on this thread for them.
    pub stream_s: f64,
    pub live_s: f64,
}

/// Runs the live path (frame by frame) and the offline path on each labelled sequence and
/// compares them: agreement, edit distance to the truth, latency of the reports, revisions.
/// `progress(done, total)` after each sequence.
pub fn evaluate(
    describer: &Describer,
    params: LiveParams,
    items: &[pmc_motion::Item],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<LiveReport, DescribeError> {
    let mut rep = LiveReport::default();
    let mut lat = Vec::new();
    let ned = |pred: &[String], truth: &[String]| crate::metrics::edit_distance(pred, truth) as f64 / truth.len().max(1) as f64;
    for (i, it) in items.iter().enumerate() {
        let Some(labels) = &it.labels else {
            progress(i + 1, items.len());
            continue;
        };
        let seq = &it.sequence;
        if (0..seq.num_frames()).all(|t| !seq.frame_detected(t)) {
            // Nobody in any frame (`pmc describe` skips such a dataset entry too).
            rep.skipped += 1;
            progress(i + 1, items.len());
            continue;
        }
        let name = &seq.source.name;
        let ctx = |what: &str, e: DescribeError| DescribeError::Input(format!("{name}: {what}: {e}"));
        let offline = describer.describe(seq).map_err(|e| ctx("offline", e))?;
        let t0 = std::time::Instant::now();
        let mut live = LiveDescriber::new(describer.clone(), seq.layout(), seq.space, seq.fps, params)?.named(name);
        let mut events = live.push_sequence(seq).map_err(|e| ctx("live", e))?;
        let (tail, fin) = live.finish().map_err(|e| ctx("live, at the end", e))?;
        events.extend(tail);
        rep.live_s += t0.elapsed().as_secs_f64();
        let fps = seq.fps.unwrap_or(30.0);
        rep.stream_s += seq.num_frames() as f64 / fps;
        rep.sequences += 1;
        let reported = Description { name: String::new(), num_frames: seq.num_frames(), program: reported_program(&events), reason: None };
        let truth: Vec<String> = labels.cycle_types.clone();
        rep.final_same_tokens += (fin.tokens() == offline.tokens()) as usize;
        rep.final_identical += (fin.program == offline.program) as usize;
        rep.reported_same_tokens += (reported.tokens() == offline.tokens()) as usize;
        rep.normed_offline += ned(&offline.tokens(), &truth);
        rep.normed_final += ned(&fin.tokens(), &truth);
        rep.normed_reported += ned(&reported.tokens(), &truth);
        let mut n_rev = 0;
        for e in &events {
            if let LiveEvent::Revision { change, .. } = e {
                n_rev += 1;
                match change {
                    Change::Renamed => rep.renamed += 1,
                    Change::Added => rep.added += 1,
                    Change::Removed => rep.removed += 1,
                }
            }
        }
        rep.revisions += n_rev;
        rep.revised_sequences += (n_rev > 0) as usize;
        rep.events += events.len();
        // One-to-one matching of true repetitions and reports, in order.
        let reports: Vec<(usize, usize, usize)> = events
            .iter()
            .filter_map(|e| match e {
                LiveEvent::Repetition { start_frame, end_frame, emitted_at_frame, .. } => Some((*start_frame, *end_frame, *emitted_at_frame)),
                _ => None,
            })
            .collect();
        let mut used = vec![false; reports.len()];
        for &(s, e) in &labels.cycles {
            rep.true_repetitions += 1;
            let best = reports
                .iter()
                .enumerate()
                .filter(|(k, _)| !used[*k])
                .map(|(k, &(a, b, at))| (k, b.min(e).saturating_sub(a.max(s)), (b - a).min(e.saturating_sub(s)).max(1), at))
                .filter(|&(_, ov, short, _)| 2 * ov >= short && ov > 0)
                .max_by_key(|&(_, ov, _, _)| ov);
            if let Some((k, _, _, at)) = best {
                used[k] = true;
                rep.matched_repetitions += 1;
                lat.push((at as f64 - (e.max(1) - 1) as f64) / fps);
            }
        }
        progress(i + 1, items.len());
    }
    let n = rep.sequences.max(1) as f64;
    rep.normed_offline /= n;
    rep.normed_final /= n;
    rep.normed_reported /= n;
    if !lat.is_empty() {
        lat.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| lat[((lat.len() - 1) as f64 * p).round() as usize];
        rep.latency_median_s = q(0.5);
        rep.latency_p90_s = q(0.9);
        rep.latency_mean_s = lat.iter().sum::<f64>() / lat.len() as f64;
    }
    Ok(rep)
}
