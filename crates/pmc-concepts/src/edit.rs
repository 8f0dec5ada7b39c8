//! Editing real motion through its program.
//!
//! A described sequence becomes a [`Timeline`]: its primitives in order, grouped into repetitions
//! (a primitive belongs to the repetition that holds most of its frames) and filler (idle motion,
//! transitions). Edit operations change blocks; unedited repetitions keep their real primitives;
//! only what changed is synthesised, closed onto the real motion that follows, and blended where
//! real motion meets real motion that was not adjacent before.
//!
//! Operations (blocks are numbered from 1 in the current program; several are applied in order,
//! each to the result of the previous one):
//! * `count K N`: block K gets N repetitions (extra ones are synthesised at its end with the
//!   block's own mean repetition length; fewer drop its last ones; 0 deletes it);
//! * `delete K`;
//! * `insert K CONCEPT xN`: a new block before block K (K = number of blocks + 1 appends);
//! * `replace K CONCEPT`: block K's repetitions resynthesised as CONCEPT (same count);
//! * `speed K F`: block K played F times faster (F > 0);
//! * a whole new program: blocks matched to the old ones by concept (longest common subsequence),
//!   then counts changed, unmatched old blocks deleted, new ones inserted.

use crate::describe::spans;
use crate::library::ConceptLibrary;
use crate::program::{BlockSpec, Program, MAX_COUNT};
use crate::synth::{nearest_real_pose, real_pose, sample_pose, sample_relative, Builder, OutRepetition, StartPose, SynthOptions, Synthesis};
use crate::{dist, Error, Result};
use pmc_describe::Description;
use pmc_motion::Layout;
use pmc_primitives::{ConcreteProgram, Primitive};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One element of a timeline.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// Motion that is no repetition.
    Filler { prims: Vec<Primitive>, speed: f64 },
    /// A repetition: real primitives, or `None` to be synthesised.
    Rep { block: usize, concept: String, prims: Option<Vec<Primitive>>, speed: f64 },
}

/// An edit operation.
#[derive(Clone, Debug, PartialEq)]
pub enum EditOp {
    Count { block: usize, count: usize },
    Delete { block: usize },
    Insert { block: usize, concept: String, count: usize },
    Replace { block: usize, concept: String },
    Speed { block: usize, factor: f64 },
}

/// A block of the current timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct TimelineBlock {
    pub id: usize,
    pub concept: String,
    /// Item indices of its repetitions.
    pub reps: Vec<usize>,
}

/// A sequence's primitives grouped into repetitions and filler.
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    pub items: Vec<Item>,
    pub layout: Layout,
    pub name: String,
    next_id: usize,
    /// Repetitions of the description that covered no primitive (left out).
    pub dropped: usize,
}

const JOIN_TOLERANCE: f64 = 0.5;

impl Timeline {
    /// Builds the timeline of an extracted program and its description.
    pub fn new(program: &ConcreteProgram, desc: &Description) -> Timeline {
        // Repetition index and block of every span.
        let sp = spans(desc);
        let mut block_of = Vec::new();
        for (bi, b) in desc.program.iter().enumerate() {
            block_of.extend(std::iter::repeat_n(bi, b.repetitions.len()));
        }
        let owner = |p: &Primitive| {
            sp.iter().position(|(s, e, _)| {
                let ov = p.end_frame.min(*e).saturating_sub(p.start_frame.max(*s));
                2 * ov > p.duration()
            })
        };
        let mut items: Vec<Item> = Vec::new();
        let mut last_owner: Option<Option<usize>> = None;
        let mut used = vec![false; sp.len()];
        for p in &program.primitives {
            let o = owner(p);
            if last_owner == Some(o) {
                match items.last_mut() {
                    Some(Item::Filler { prims, .. }) => prims.push(p.clone()),
                    Some(Item::Rep { prims: Some(prims), .. }) => prims.push(p.clone()),
                    _ => {}
                }
                continue;
            }
            last_owner = Some(o);
            match o {
                None => items.push(Item::Filler { prims: vec![p.clone()], speed: 1.0 }),
                Some(r) => {
                    used[r] = true;
                    items.push(Item::Rep { block: block_of[r], concept: sp[r].2.clone(), prims: Some(vec![p.clone()]), speed: 1.0 })
                }
            }
        }
        Timeline {
            items,
            layout: program.layout,
            name: program.name.clone(),
            next_id: desc.program.len(),
            dropped: used.iter().filter(|u| !**u).count(),
        }
    }

    /// The blocks in order: runs of repetitions with the same block id.
    pub fn blocks(&self) -> Vec<TimelineBlock> {
        let mut out: Vec<TimelineBlock> = Vec::new();
        for (i, it) in self.items.iter().enumerate() {
            if let Item::Rep { block, concept, .. } = it {
                match out.last_mut() {
                    Some(b) if b.id == *block => b.reps.push(i),
                    _ => out.push(TimelineBlock { id: *block, concept: concept.clone(), reps: vec![i] }),
                }
            }
        }
        out
    }

    /// The program of the timeline (blocks as they are; adjacent blocks of one concept merged).
    pub fn program(&self) -> Program {
        Program {
            blocks: self.blocks().into_iter().map(|b| BlockSpec { concept: b.concept, count: b.reps.len() }).collect(),
        }
        .normalised()
    }

    fn block_index(&self, k: usize, allow_end: bool) -> Result<usize> {
        let n = self.blocks().len();
        let hi = if allow_end { n + 1 } else { n };
        if k == 0 || k > hi {
            return Err(Error::Edit(format!(
                "block {k} does not exist (the program has {n} block{}: {})",
                if n == 1 { "" } else { "s" },
                self.program_raw()
            )));
        }
        Ok(k - 1)
    }

    fn program_raw(&self) -> String {
        let p = Program {
            blocks: self.blocks().into_iter().map(|b| BlockSpec { concept: b.concept, count: b.reps.len() }).collect(),
        };
        if p.blocks.is_empty() {
            "(no repetitions)".into()
        } else {
            p.to_string()
        }
    }

    /// Applies one operation. Concepts must be in `known` (the library's names).
    pub fn apply(&mut self, op: &EditOp, known: &[String]) -> Result<()> {
        let check = |c: &str| {
            if known.iter().any(|k| k == c) {
                Ok(())
            } else {
                Err(Error::Edit(format!("unknown concept '{c}' (known: {})", known.join(", "))))
            }
        };
        let blocks = self.blocks();
        match op {
            EditOp::Count { block, count } => {
                let b = &blocks[self.block_index(*block, false)?];
                if *count > MAX_COUNT {
                    return Err(Error::Edit(format!("count must be <= {MAX_COUNT}")));
                }
                let m = b.reps.len();
                if *count == 0 {
                    return self.apply(&EditOp::Delete { block: *block }, known);
                }
                if *count < m {
                    // Drop repetitions count.. and everything between them up to the block's end.
                    let from = b.reps[*count - 1] + 1;
                    let to = b.reps[m - 1] + 1;
                    self.items.drain(from..to);
                } else if *count > m {
                    let at = b.reps[m - 1] + 1;
                    let speed = match &self.items[b.reps[m - 1]] {
                        Item::Rep { speed, .. } => *speed,
                        _ => 1.0,
                    };
                    let new: Vec<Item> = (m..*count)
                        .map(|_| Item::Rep { block: b.id, concept: b.concept.clone(), prims: None, speed })
                        .collect();
                    self.items.splice(at..at, new);
                }
            }
            EditOp::Delete { block } => {
                let b = &blocks[self.block_index(*block, false)?];
                let (from, to) = (b.reps[0], b.reps[b.reps.len() - 1] + 1);
                self.items.drain(from..to);
            }
            EditOp::Insert { block, concept, count } => {
                check(concept)?;
                if *count == 0 || *count > MAX_COUNT {
                    return Err(Error::Edit(format!("insert count must be in 1..={MAX_COUNT}")));
                }
                let k = self.block_index(*block, true)?;
                let at = if k < blocks.len() {
                    blocks[k].reps[0]
                } else if let Some(last) = blocks.last() {
                    last.reps[last.reps.len() - 1] + 1
                } else {
                    self.items.len()
                };
                let id = self.next_id;
                self.next_id += 1;
                let new: Vec<Item> =
                    (0..*count).map(|_| Item::Rep { block: id, concept: concept.clone(), prims: None, speed: 1.0 }).collect();
                self.items.splice(at..at, new);
            }
            EditOp::Replace { block, concept } => {
                check(concept)?;
                let b = &blocks[self.block_index(*block, false)?];
                if &b.concept == concept {
                    return Ok(());
                }
                let id = self.next_id;
                self.next_id += 1;
                let (from, to) = (b.reps[0], b.reps[b.reps.len() - 1] + 1);
                let n = b.reps.len();
                let new: Vec<Item> =
                    (0..n).map(|_| Item::Rep { block: id, concept: concept.clone(), prims: None, speed: 1.0 }).collect();
                self.items.splice(from..to, new);
            }
            EditOp::Speed { block, factor } => {
                if !(factor.is_finite() && *factor >= 0.05 && *factor <= 20.0) {
                    return Err(Error::Edit(format!("speed factor must be in [0.05, 20], got {factor}")));
                }
                let b = &blocks[self.block_index(*block, false)?];
                let (from, to) = (b.reps[0], b.reps[b.reps.len() - 1] + 1);
                for it in &mut self.items[from..to] {
                    match it {
                        Item::Filler { speed, .. } | Item::Rep { speed, .. } => *speed *= factor,
                    }
                }
            }
        }
        Ok(())
    }

    /// Turns the current program into `new`: blocks matched by concept (longest common
    /// subsequence), counts changed, unmatched old blocks deleted, new ones inserted. Returns the
    /// operations it applied.
    pub fn apply_program(&mut self, new: &Program, known: &[String]) -> Result<Vec<EditOp>> {
        let old: Vec<String> = self.blocks().into_iter().map(|b| b.concept).collect();
        let counts: Vec<usize> = self.blocks().into_iter().map(|b| b.reps.len()).collect();
        let (n, m) = (old.len(), new.blocks.len());
        let mut l = vec![vec![0usize; m + 1]; n + 1];
        for i in (0..n).rev() {
            for j in (0..m).rev() {
                l[i][j] = if old[i] == new.blocks[j].concept { l[i + 1][j + 1] + 1 } else { l[i + 1][j].max(l[i][j + 1]) };
            }
        }
        let (mut i, mut j, mut cur) = (0, 0, 0usize);
        let mut ops = Vec::new();
        while i < n || j < m {
            if i < n && j < m && old[i] == new.blocks[j].concept {
                if counts[i] != new.blocks[j].count {
                    ops.push(EditOp::Count { block: cur + 1, count: new.blocks[j].count });
                }
                i += 1;
                j += 1;
                cur += 1;
            } else if i < n && (j >= m || l[i + 1][j] >= l[i][j + 1]) {
                ops.push(EditOp::Delete { block: cur + 1 });
                i += 1;
            } else {
                ops.push(EditOp::Insert { block: cur + 1, concept: new.blocks[j].concept.clone(), count: new.blocks[j].count });
                j += 1;
                cur += 1;
            }
        }
        for op in &ops {
            self.apply(op, known)?;
        }
        Ok(ops)
    }

    /// Executes the timeline into a program: real primitives kept (retimed only where a speed
    /// changed), missing repetitions sampled from `lib` and closed onto what follows, blends where
    /// poses do not meet. Deterministic per `opts.seed`.
    pub fn render(&self, lib: &ConceptLibrary, opts: &SynthOptions) -> Result<Synthesis> {
        opts.validate()?;
        if lib.layout != self.layout {
            return Err(Error::Edit(format!("library layout {} differs from the sequence's {}", lib.layout, self.layout)));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
        let time_scale = opts.fps / lib.fps;
        let mut b = Builder::new(self.layout, opts);
        let mut reps: Vec<OutRepetition> = Vec::new();
        let blocks = self.blocks();
        let block_pos = |id: usize| blocks.iter().position(|x| x.id == id).unwrap_or(0);
        // Mean real repetition length (output frames) per block id, for its synthesised repetitions.
        let real_len = |id: usize| -> Option<usize> {
            let v: Vec<f64> = self
                .items
                .iter()
                .filter_map(|it| match it {
                    Item::Rep { block, prims: Some(p), speed, .. } if *block == id => {
                        Some(p.iter().map(|q| q.duration()).sum::<usize>() as f64 / speed)
                    }
                    _ => None,
                })
                .collect();
            (!v.is_empty()).then(|| (v.iter().sum::<f64>() / v.len() as f64).round().max(1.0) as usize)
        };
        let start_of = |it: &Item| -> Option<Vec<[f64; 2]>> {
            match it {
                Item::Filler { prims, .. } | Item::Rep { prims: Some(prims), .. } => {
                    prims.first().map(|p| p.curves.iter().map(|c| c.points[0]).collect())
                }
                _ => None,
            }
        };
        let mut prev_concept: Option<String> = None;
        // A run's real start pose and the group it belongs to.
        let mut block_pose: Option<(Vec<[f64; 2]>, usize)> = None;
        for (i, it) in self.items.iter().enumerate() {
            let f0 = b.frame;
            let k0 = b.prims.len();
            match it {
                Item::Filler { prims, speed } | Item::Rep { prims: Some(prims), speed, .. } => {
                    let Some(start) = start_of(it) else { continue };
                    if let Some(cur) = b.pose() {
                        let gap = cur.iter().zip(&start).map(|(a, c)| dist(*a, *c)).fold(0.0, f64::max);
                        if gap > JOIN_TOLERANCE {
                            b.blend_to(&start, true);
                        }
                    }
                    let f0 = b.frame;
                    let k0 = b.prims.len();
                    for p in prims {
                        let d = if *speed == 1.0 {
                            p.duration()
                        } else {
                            ((p.duration() as f64 / speed).round() as usize).max(1).max(b.min_duration(&p.curves))
                        };
                        b.push(p.curves.clone(), d);
                    }
                    if let Item::Rep { block, concept, .. } = it {
                        reps.push(OutRepetition {
                            concept: concept.clone(),
                            block: block_pos(*block),
                            start_frame: f0,
                            end_frame: b.frame,
                            primitives: (k0, b.prims.len()),
                            real: true,
                            body: false,
                        });
                        prev_concept = Some(concept.clone());
                    } else {
                        prev_concept = None;
                    }
                }
                Item::Rep { block, concept, prims: None, speed } => {
                    let all = lib.get(concept)?;
                    let new_block = prev_concept.as_deref() != Some(concept.as_str());
                    // A real start pose is chosen once per run of sampled repetitions of a concept,
                    // which close back onto it: the stored one nearest to the pose the edit is at
                    // (the input's own body, as near as the library has it), over every group,
                    // and the run moves like that pose's group. Gaussian ones are drawn for every
                    // repetition, from the first group.
                    let real = opts.start.resolve(all) == StartPose::Real;
                    let (start, group) = if real {
                        match (&block_pose, new_block, b.pose()) {
                            (Some((p, g)), false, _) => (p.clone(), *g),
                            (_, _, Some(cur)) => nearest_real_pose(all, &cur)?,
                            (_, _, None) => (real_pose(all, &mut rng)?, 0),
                        }
                    } else {
                        (sample_pose(all, opts.cov_f, &mut rng), 0)
                    };
                    let c = all.mode(group).expect("a group of this concept");
                    let c: &crate::ConceptModel = &c;
                    block_pose = real.then(|| (start.clone(), group));
                    if new_block {
                        b.blend_to(&start, false);
                    }
                    let rel = sample_relative(c, &start, opts.cov_f, time_scale, &mut rng);
                    let end = match self.items.get(i + 1).and_then(start_of) {
                        Some(next_real) => next_real,
                        None if real => start.clone(),
                        None => sample_pose(c, opts.cov_f, &mut rng),
                    };
                    let total = real_len(*block).map(|n| n.max(1)).or_else(|| {
                        (*speed != 1.0).then(|| (rel.iter().map(|r| r.0).sum::<f64>() / speed).round().max(1.0) as usize)
                    });
                    let f1 = b.frame;
                    let range = b.push_relative(&rel, &start, Some(&end), total);
                    reps.push(OutRepetition {
                        concept: concept.clone(),
                        block: block_pos(*block),
                        start_frame: f1,
                        end_frame: b.frame,
                        primitives: range,
                        real: false,
                        body: c.space == crate::ConceptSpace::Body,
                    });
                    prev_concept = Some(concept.clone());
                    let _ = (f0, k0);
                }
            }
        }
        if b.prims.is_empty() {
            return Err(Error::Edit("the edit leaves nothing to show (every block deleted and no filler)".into()));
        }
        Ok(Synthesis { program: b.finish(&self.name, opts.fps)?, repetitions: reps })
    }
}

/// Parses operations: `count 1 8; delete 2; insert 1 squat x2; replace 1 squat; speed 1 1.5`.
/// Errors name the operation's position and what was expected.
pub fn parse_ops(s: &str, known: &[String]) -> Result<Vec<EditOp>> {
    let mut ops = Vec::new();
    for (i, part) in s.split(';').enumerate() {
        let w: Vec<&str> = part.split_whitespace().collect();
        if w.is_empty() {
            continue;
        }
        let e = |m: String| Error::Edit(format!("operation {} ('{}'): {m}", i + 1, part.trim()));
        let num = |k: usize, what: &str| -> Result<usize> {
            w.get(k)
                .ok_or_else(|| e(format!("missing {what}")))?
                .parse::<usize>()
                .map_err(|_| e(format!("{what} must be a whole number, got '{}'", w[k])))
        };
        let concept = |k: usize| -> Result<String> {
            let c = w.get(k).ok_or_else(|| e("missing concept".into()))?.to_string();
            if !known.iter().any(|x| x == &c) {
                return Err(e(format!("unknown concept '{c}' (known: {})", known.join(", "))));
            }
            Ok(c)
        };
        let arity = |n: usize| -> Result<()> {
            if w.len() > n {
                Err(e(format!("unexpected '{}'", w[n..].join(" "))))
            } else {
                Ok(())
            }
        };
        let op = match w[0] {
            "count" => {
                arity(3)?;
                EditOp::Count { block: num(1, "block number")?, count: num(2, "count")? }
            }
            "delete" => {
                arity(2)?;
                EditOp::Delete { block: num(1, "block number")? }
            }
            "insert" => {
                let block = num(1, "block number")?;
                let rest = w.get(2..).map(|r| r.join(" ")).unwrap_or_default();
                let p = Program::parse(&rest, known).map_err(|x| e(x.to_string()))?;
                if p.blocks.len() != 1 {
                    return Err(e("insert takes one block, e.g. 'insert 1 squat x2'".into()));
                }
                EditOp::Insert { block, concept: p.blocks[0].concept.clone(), count: p.blocks[0].count }
            }
            "replace" => {
                arity(3)?;
                EditOp::Replace { block: num(1, "block number")?, concept: concept(2)? }
            }
            "speed" => {
                arity(3)?;
                let f: f64 = w
                    .get(2)
                    .ok_or_else(|| e("missing factor".into()))?
                    .parse()
                    .map_err(|_| e(format!("factor must be a number, got '{}'", w[2])))?;
                if !(f.is_finite() && (0.05..=20.0).contains(&f)) {
                    return Err(e(format!("factor must be in [0.05, 20], got {f}")));
                }
                EditOp::Speed { block: num(1, "block number")?, factor: f }
            }
            other => {
                return Err(e(format!("unknown operation '{other}' (known: count, delete, insert, replace, speed)")));
            }
        };
        ops.push(op);
    }
    if ops.is_empty() {
        return Err(Error::Edit("no operations (e.g. 'count 1 8; delete 2')".into()));
    }
    Ok(ops)
}

/// Why a sequence cannot be opened for editing; one line that names the sequence.
#[derive(Debug)]
pub enum EditorError {
    /// Preprocessing or primitive extraction failed: `NAME: ERROR` (the error with its causes).
    Prepare { name: String, error: Error },
    /// The description holds no repetition: `NAME: nothing to edit: REASON` where the description
    /// says why, `NAME: no repetitions found to edit` otherwise.
    NothingToEdit { name: String, reason: Option<String> },
}

impl std::fmt::Display for EditorError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EditorError::Prepare { name, error } => {
                // The whole chain, as the CLI prints a context and its causes.
                write!(f, "{name}")?;
                let mut cause: Option<&dyn std::error::Error> = Some(error);
                while let Some(c) = cause {
                    write!(f, ": {c}")?;
                    cause = c.source();
                }
                Ok(())
            }
            EditorError::NothingToEdit { name, reason: Some(why) } => write!(f, "{name}: nothing to edit: {why}"),
            EditorError::NothingToEdit { name, reason: None } => write!(f, "{name}: no repetitions found to edit"),
        }
    }
}

impl std::error::Error for EditorError {}

/// A sequence ready to edit: its primitives (in the description model's space) and its
/// [`Timeline`] from a description. The one way to edit real motion: open it ([`Editor::new`]),
/// apply operations or a whole new program, [`Editor::render`] the result.
///
/// Edits are atomic: an operation list or program that fails leaves the editor as it was.
/// Cloning an editor is cheap next to opening one (no preprocessing or extraction), so a caller
/// editing one input several ways can open it once and clone it per edit.
#[derive(Clone, Debug)]
pub struct Editor {
    name: String,
    fps: Option<f64>,
    faces_left: bool,
    primitives: ConcreteProgram,
    old: Program,
    timeline: Timeline,
}

/// What [`Editor::new_with`] computes before the description.
struct Opened {
    name: String,
    fps: Option<f64>,
    faces_left: bool,
    primitives: ConcreteProgram,
}

/// An edit rendered: the output program and its repetitions, not yet executed into keypoints (so
/// a caller can refuse one that is too long first).
#[derive(Clone, Debug)]
pub struct Edited {
    /// The output program; `repetitions[i].real` tells kept repetitions from synthesised ones.
    pub synthesis: Synthesis,
    /// The output's name: the input's with ` (edited)`.
    pub name: String,
}

impl Edited {
    /// Frames of the output.
    pub fn num_frames(&self) -> usize {
        self.synthesis.program.num_frames
    }

    /// Repetitions kept from the input (real primitives).
    pub fn kept(&self) -> usize {
        self.synthesis.repetitions.iter().filter(|r| r.real).count()
    }

    /// Repetitions synthesised.
    pub fn synthesised(&self) -> usize {
        self.synthesis.repetitions.len() - self.kept()
    }

    /// The edited keypoints (canonical, fully observed), named [`Edited::name`].
    pub fn sequence(&self) -> Result<pmc_motion::Sequence> {
        let mut s = self.synthesis.sequence()?;
        s.source.name = self.name.clone();
        Ok(s)
    }
}

impl Editor {
    /// Opens `seq` with its description (from a `Describer`, or
    /// [`crate::describe::description_from_labels`]): the description model's preprocessing,
    /// primitives, the timeline. A description without repetitions is refused
    /// ([`EditorError::NothingToEdit`]).
    pub fn new(seq: &pmc_motion::Sequence, desc: &Description) -> std::result::Result<Editor, EditorError> {
        Editor::open(seq)?.with(desc)
    }

    /// [`Editor::new`] with the description made by `describe`, called once the sequence is
    /// prepared and cut into primitives (so those errors come first, before e.g. a missing model).
    pub fn new_with<E: From<EditorError>>(
        seq: &pmc_motion::Sequence,
        describe: impl FnOnce() -> std::result::Result<Description, E>,
    ) -> std::result::Result<Editor, E> {
        let opened = Editor::open(seq)?;
        let desc = describe()?;
        Ok(opened.with(&desc)?)
    }

    fn open(seq: &pmc_motion::Sequence) -> std::result::Result<Opened, EditorError> {
        let name = seq.source.name.clone();
        let failed = |error: Error| EditorError::Prepare { name: name.clone(), error };
        let prep = crate::describe::prepare(seq).map_err(failed)?;
        let primitives = crate::describe::primitives(&prep).map_err(failed)?;
        Ok(Opened { faces_left: crate::describe::faces_left(&prep), fps: seq.fps, primitives, name })
    }

    /// The input's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The program as edited so far.
    pub fn program(&self) -> Program {
        self.timeline.program()
    }

    /// The input's program (before any edit).
    pub fn old_program(&self) -> &Program {
        &self.old
    }

    /// The timeline as edited so far (its items, e.g. to estimate the output's length).
    pub fn timeline(&self) -> &Timeline {
        &self.timeline
    }

    /// The input's primitives.
    pub fn primitives(&self) -> &ConcreteProgram {
        &self.primitives
    }

    /// Whether the input faces left (new repetitions are then drawn from the mirrored library).
    pub fn faces_left(&self) -> bool {
        self.faces_left
    }

    /// The frame rate an edit renders at by default: the input's, or the library's where the input
    /// records none.
    pub fn fps(&self, lib: &ConceptLibrary) -> f64 {
        self.fps.unwrap_or(lib.fps)
    }

    /// Default render options: [`SynthOptions::default`] at [`Editor::fps`].
    pub fn options(&self, lib: &ConceptLibrary) -> SynthOptions {
        SynthOptions { fps: self.fps(lib), ..SynthOptions::default() }
    }

    /// Parses operations ([`parse_ops`]) and applies them in order (concepts must be in `known`,
    /// the library's names). Returns the operations applied.
    pub fn apply_ops(&mut self, ops: &str, known: &[String]) -> Result<Vec<EditOp>> {
        let ops = parse_ops(ops, known)?;
        let mut t = self.timeline.clone();
        for op in &ops {
            t.apply(op, known)?;
        }
        self.timeline = t;
        Ok(ops)
    }

    /// Applies one operation.
    pub fn apply(&mut self, op: &EditOp, known: &[String]) -> Result<()> {
        let mut t = self.timeline.clone();
        t.apply(op, known)?;
        self.timeline = t;
        Ok(())
    }

    /// Turns the current program into `new` ([`Timeline::apply_program`]). Returns the operations
    /// applied.
    pub fn apply_program(&mut self, new: &Program, known: &[String]) -> Result<Vec<EditOp>> {
        let mut t = self.timeline.clone();
        let ops = t.apply_program(new, known)?;
        self.timeline = t;
        Ok(ops)
    }

    /// Renders the edit ([`Timeline::render`]) at `opts` as given (start from
    /// [`Editor::options`] for the input's frame rate). The library faces right; where the input
    /// faces left it is mirrored first, so new repetitions take the input's facing.
    pub fn render(&self, lib: &ConceptLibrary, opts: &SynthOptions) -> Result<Edited> {
        let mirrored;
        let lib = if self.faces_left {
            mirrored = lib.mirrored();
            &mirrored
        } else {
            lib
        };
        let synthesis = self.timeline.render(lib, opts)?;
        Ok(Edited { synthesis, name: format!("{} (edited)", self.name) })
    }

    /// The input's reconstruction from its primitives (the "before" of a side-by-side).
    pub fn before(&self) -> std::result::Result<pmc_motion::Sequence, pmc_primitives::Error> {
        self.primitives.execute()
    }
}

impl Opened {
    fn with(self, desc: &Description) -> std::result::Result<Editor, EditorError> {
        let timeline = Timeline::new(&self.primitives, desc);
        if timeline.blocks().is_empty() {
            return Err(EditorError::NothingToEdit { name: self.name, reason: desc.reason.clone() });
        }
        Ok(Editor { old: timeline.program(), timeline, name: self.name, fps: self.fps, faces_left: self.faces_left, primitives: self.primitives })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::describe::description_from_labels;

    fn bundled() -> ConceptLibrary {
        ConceptLibrary::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default/concepts.json"))
            .expect("bundled library")
    }

    #[test]
    fn editor_edits_a_labelled_sequence_and_refuses_one_without_repetitions() {
        let cfg = pmc_sim::SimConfig {
            exercises: vec!["squat".into(), "jump_jack".into(), "push_up".into()],
            ..pmc_sim::SimConfig::default()
        };
        let prog = vec![("squat".to_string(), 3), ("jump_jack".to_string(), 4)];
        let (seq, labels) = pmc_sim::simulate_sequence(&prog, &cfg, &mut ChaCha8Rng::seed_from_u64(11)).unwrap();
        let desc = description_from_labels(&labels, &seq.source.name, seq.num_frames());
        let lib = bundled();
        let names = lib.names();
        let opened = Editor::new(&seq, &desc).unwrap();
        assert_eq!(opened.old_program().to_string(), "squat x3; jump_jack x4");
        assert_eq!(opened.fps(&lib), seq.fps.unwrap_or(lib.fps));

        // No edit: the output is the input's reconstruction, every repetition kept.
        let same = opened.render(&lib, &opened.options(&lib)).unwrap();
        let (a, b) = (same.sequence().unwrap(), opened.before().unwrap());
        assert_eq!(a.positions(), b.positions());
        assert_eq!((same.kept(), same.synthesised()), (7, 0));

        // A count change: two squats synthesised, the rest kept; the output is named and as long
        // as its program.
        let mut ed = opened.clone();
        let ops = ed.apply_ops("count 1 5", &names).unwrap();
        assert_eq!(ops, vec![EditOp::Count { block: 1, count: 5 }]);
        assert_eq!(ed.program().to_string(), "squat x5; jump_jack x4");
        assert_eq!(ed.old_program().to_string(), "squat x3; jump_jack x4");
        let out = ed.render(&lib, &SynthOptions { seed: 3, ..ed.options(&lib) }).unwrap();
        assert_eq!((out.kept(), out.synthesised()), (7, 2));
        let s = out.sequence().unwrap();
        assert_eq!(s.num_frames(), out.num_frames());
        assert!(s.num_frames() > b.num_frames());
        assert_eq!(s.source.name, format!("{} (edited)", ed.name()));

        // A whole program; a failing edit leaves the editor as it was.
        ed.apply_program(&Program::parse("jump_jack x2", &names).unwrap(), &names).unwrap();
        assert_eq!(ed.program().to_string(), "jump_jack x2");
        assert!(ed.apply_ops("count 1 3; delete 9", &names).unwrap_err().to_string().contains("block 9"));
        assert!(ed.apply_ops("count 1 3; insert 1 moonwalk x2", &names).is_err());
        assert_eq!(ed.program().to_string(), "jump_jack x2");

        // Nothing to edit.
        let empty = Description { program: vec![], reason: Some("the input does not move".into()), ..desc.clone() };
        let e = Editor::new(&seq, &empty).unwrap_err().to_string();
        assert_eq!(e, format!("{}: nothing to edit: the input does not move", seq.source.name));
        let e = Editor::new(&seq, &Description { reason: None, ..empty }).unwrap_err().to_string();
        assert_eq!(e, format!("{}: no repetitions found to edit", seq.source.name));
        // new_with describes once the input is prepared: one too short for primitives fails first,
        // naming the sequence.
        let r: std::result::Result<Editor, EditorError> = Editor::new_with(&seq, || Ok(desc.clone()));
        assert_eq!(r.unwrap().program().to_string(), "squat x3; jump_jack x4");
        let short = seq.slice(0, 3);
        let e = Editor::new_with(&short, || -> std::result::Result<Description, EditorError> { panic!("described first") }).unwrap_err();
        assert!(matches!(e, EditorError::Prepare { .. }), "{e}");
        assert!(e.to_string().starts_with(&format!("{}: ", short.source.name)) && !e.to_string().contains('\n'), "{e}");
    }
}
