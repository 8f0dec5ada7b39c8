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
        let j = self.layout.num_joints();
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
                    let rel = sample_relative(c, j, opts.cov_f, time_scale, &mut rng);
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
