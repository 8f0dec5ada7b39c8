//! The evaluation suite: action-conditioned metrics (FID, Acc, Div, MM) and controlled-synthesis
//! metrics (APE, AVE after exact DTW), each over independent runs, for the real reference, PMC at
//! several cov_f and the two baselines.
//!
//! Protocol per run (the supplementary's section 5):
//! * FID: 1000 real repetitions drawn with replacement from the held-out pool against 1000
//!   generated ones whose classes are those of a second independent draw of 1000 held-out
//!   repetitions (so generated and real share the class distribution); features = the
//!   classifier's 30-unit layer; unbiased covariances.
//! * Acc: the classifier on those 1000 generated motions, against the class they were generated for.
//! * Div: two sets of 200 generated motions (classes drawn from the held-out pool), mean paired L2.
//! * MM: per class two sets of 20 generated motions, mean paired L2 over classes and pairs.
//! * The "real" row computes every metric on held-out real repetitions in place of generated ones
//!   (for Div and MM each pair is two distinct repetitions).
//!
//! Every random choice comes from a seed derived from (suite seed, run, purpose, index), so a row's
//! numbers do not depend on which other rows are computed or in what order.

use crate::baselines::{NearestCopy, WholeRepGaussian};
use crate::classifier::Classifier;
use crate::data::{renormalise_poses, Repetition};
use crate::metrics::{accuracy, ape_ave_dtw, diversity, fid, mean_ci95, multimodality, MeanCi, Poses};
use crate::{Error, Result};
use pmc_concepts::{synthesize, BlockSpec, ConceptLibrary, Program, StartPose, SynthOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Options of the suite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuiteOptions {
    pub runs: usize,
    pub seed: u64,
    pub cov_fs: Vec<f64>,
    /// cov_f of the PMC samples the nearest-copy baseline snaps to the training set.
    pub default_cov_f: f64,
    /// cov_f values of the whole-repetition Gaussian rows.
    pub gaussian_cov_fs: Vec<f64>,
    pub fid_samples: usize,
    pub div_samples: usize,
    pub mm_samples: usize,
    /// Frames the baselines resample repetitions to.
    pub baseline_len: usize,
    /// Worker threads (rows and runs are independent; results do not depend on it).
    pub threads: usize,
    /// Start pose of PMC's sampled blocks (and so of the nearest-copy queries).
    #[serde(default)]
    pub start: StartPose,
    /// Also a PMC row at the default cov_f from the other start pose, and a real-start row of the
    /// whole-repetition Gaussian.
    #[serde(default)]
    pub both_starts: bool,
}

impl Default for SuiteOptions {
    fn default() -> SuiteOptions {
        SuiteOptions {
            runs: 20,
            seed: 0,
            cov_fs: vec![0.001, 0.01, 0.1, 1.0],
            default_cov_f: 0.01,
            gaussian_cov_fs: vec![0.01, 1.0],
            fid_samples: 1000,
            div_samples: 200,
            mm_samples: 20,
            baseline_len: 32,
            threads: 1,
            start: StartPose::default(),
            both_starts: true,
        }
    }
}

/// One way of producing motions for a class.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    Real,
    /// PMC at this cov_f from this start pose.
    Pmc(f64, StartPose),
    /// The training repetition nearest to a PMC sample at this cov_f (suite's start pose).
    Nearest(f64),
    /// A training repetition of the class drawn uniformly: what the training set itself scores.
    Train,
    /// The whole-repetition Gaussian at this cov_f: absolute (`Gaussian`) or relative to a real
    /// training first frame (`Real`).
    Gaussian(f64, StartPose),
}

impl Method {
    /// The row name. PMC's start pose is named only where it is not `default_start` (the
    /// suite's); the baseline's only for its real-start variant (absolute is how it is defined).
    pub fn name(&self, default_start: StartPose) -> String {
        let tag = |s: &StartPose, plain: StartPose| if *s == plain { String::new() } else { format!(" start={s}") };
        match self {
            Method::Real => "real".into(),
            Method::Pmc(c, s) => format!("pmc cov_f={c}{}", tag(s, default_start)),
            Method::Nearest(_) => "nearest-copy".into(),
            Method::Train => "training repetitions".into(),
            Method::Gaussian(c, s) => format!("whole-rep gaussian cov_f={c}{}", tag(s, StartPose::Gaussian)),
        }
    }
}

/// A held-out real sequence for controlled synthesis: its program and per-repetition timing from
/// its description, and the real poses over the described span.
#[derive(Clone, Debug)]
pub struct ControlledCase {
    pub name: String,
    pub program: Program,
    pub timing: Vec<usize>,
    /// Class of each repetition, in order.
    pub classes: Vec<usize>,
    pub real: Poses,
}

impl ControlledCase {
    /// A case from the prepared poses of a video and the (start, end, concept) spans of its
    /// description; `None` when no span names a known class.
    pub fn new(name: &str, prepared: &Poses, spans: &[(usize, usize, String)], classes: &[String]) -> Option<ControlledCase> {
        let spans: Vec<(usize, usize, usize)> = spans
            .iter()
            .filter_map(|(a, b, c)| {
                let b = (*b).min(prepared.len());
                let k = classes.iter().position(|x| x == c)?;
                (b > *a + 1).then_some((*a, b, k))
            })
            .collect();
        if spans.is_empty() {
            return None;
        }
        let mut blocks: Vec<BlockSpec> = Vec::new();
        for &(_, _, k) in &spans {
            match blocks.last_mut() {
                Some(b) if b.concept == classes[k] => b.count += 1,
                _ => blocks.push(BlockSpec { concept: classes[k].clone(), count: 1 }),
            }
        }
        let (a0, b1) = (spans[0].0, spans.iter().map(|s| s.1).max().unwrap_or(spans[0].1));
        Some(ControlledCase {
            name: name.into(),
            program: Program { blocks },
            timing: spans.iter().map(|s| s.1 - s.0).collect(),
            classes: spans.iter().map(|s| s.2).collect(),
            real: prepared[a0..b1].to_vec(),
        })
    }
}

/// One action-conditioned row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionRow {
    pub name: String,
    pub fid: MeanCi,
    pub acc: MeanCi,
    pub div: MeanCi,
    pub mm: MeanCi,
}

/// One controlled-synthesis row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlledRow {
    pub name: String,
    pub ape: MeanCi,
    pub ave: MeanCi,
}

/// The report (`pmc eval synthesis --json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub action_conditioned: Vec<ActionRow>,
    pub controlled: Vec<ControlledRow>,
    pub classifier_accuracy: f64,
}

/// Everything the suite evaluates with.
pub struct Suite<'a> {
    pub classifier: &'a Classifier,
    pub lib: &'a ConceptLibrary,
    /// Class names (the classifier's), indexing `Repetition::class`.
    pub classes: Vec<String>,
    /// The classes evaluated (indices into `classes`, ascending): the dataset's that the
    /// classifier knows. Generated motions are of these only; Acc is still the classifier's
    /// argmax over all its classes.
    pub eval: Vec<usize>,
    /// Per class of `classes`: whether its motion lives in the body space (the library's concept
    /// is [`pmc_concepts::ConceptSpace::Body`]): generated motion, baselines' outputs and
    /// nearest-copy queries stay as they are; otherwise they are per-frame normalised
    /// ([`renormalise_poses`]) into the space real repetitions were prepared in.
    pub body: Vec<bool>,
    pub train: &'a [Repetition],
    pub test: &'a [Repetition],
    pub cases: &'a [ControlledCase],
    pub opts: SuiteOptions,
    nearest: NearestCopy,
    gaussian: WholeRepGaussian,
    test_feats: Vec<Vec<f64>>,
    test_preds: Vec<usize>,
    test_by_class: Vec<Vec<usize>>,
}

/// SplitMix64 of a seed and a path of indices.
pub fn derive_seed(seed: u64, path: &[u64]) -> u64 {
    let mut z = seed ^ 0x9E37_79B9_7F4A_7C15;
    for &p in path {
        z = z.wrapping_add(p.wrapping_mul(0xBF58_476D_1CE4_E5B9)).wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
    }
    z
}

const P_FID_REF: u64 = 1;
const P_FID_LAB: u64 = 2;
const P_DIV: u64 = 3;
const P_MM: u64 = 4;
const P_GEN: u64 = 5;
const P_CTRL: u64 = 6;

impl<'a> Suite<'a> {
    /// The suite over every class of the classifier.
    pub fn new(
        classifier: &'a Classifier,
        lib: &'a ConceptLibrary,
        train: &'a [Repetition],
        test: &'a [Repetition],
        cases: &'a [ControlledCase],
        opts: SuiteOptions,
    ) -> Result<Suite<'a>> {
        let all: Vec<usize> = (0..classifier.config.classes.len()).collect();
        Suite::with_classes(classifier, lib, &all, train, test, cases, opts)
    }

    /// The suite over the classes `eval` (indices into the classifier's classes): every held-out
    /// and training repetition must be of one of them.
    pub fn with_classes(
        classifier: &'a Classifier,
        lib: &'a ConceptLibrary,
        eval: &[usize],
        train: &'a [Repetition],
        test: &'a [Repetition],
        cases: &'a [ControlledCase],
        opts: SuiteOptions,
    ) -> Result<Suite<'a>> {
        let classes = classifier.config.classes.clone();
        let nc = classes.len();
        let mut eval = eval.to_vec();
        eval.sort_unstable();
        eval.dedup();
        if eval.is_empty() || eval.iter().any(|&c| c >= nc) {
            return Err(Error::Input("suite: the evaluated classes must be some of the classifier's".into()));
        }
        if opts.runs == 0 || opts.fid_samples < 2 || opts.div_samples == 0 || opts.mm_samples == 0 || opts.threads == 0 {
            return Err(Error::Input("suite: runs, samples and threads must be > 0 (FID needs >= 2)".into()));
        }
        if opts.cov_fs.iter().chain(&opts.gaussian_cov_fs).chain([&opts.default_cov_f]).any(|c| !(c.is_finite() && *c >= 0.0)) {
            return Err(Error::Input("suite: every cov_f must be finite and >= 0".into()));
        }
        let missing: Vec<&String> = eval.iter().map(|&c| &classes[c]).filter(|c| lib.get(c).is_err()).collect();
        if !missing.is_empty() {
            return Err(Error::Input(format!(
                "the concept library has no model of {:?} (it has {:?})",
                missing,
                lib.names()
            )));
        }
        let mut test_by_class = vec![Vec::new(); nc];
        for (i, r) in test.iter().enumerate() {
            if r.class >= nc || eval.binary_search(&r.class).is_err() {
                return Err(Error::Input("suite: a repetition's class is outside the evaluated classes".into()));
            }
            test_by_class[r.class].push(i);
        }
        if train.iter().any(|r| eval.binary_search(&r.class).is_err()) {
            return Err(Error::Input("suite: a training repetition's class is outside the evaluated classes".into()));
        }
        if let Some(&c) = eval.iter().find(|&&c| test_by_class[c].len() < 2) {
            return Err(Error::Input(format!("suite: held-out pool has fewer than 2 repetitions of '{}'", classes[c])));
        }
        let nearest = NearestCopy::fit(train, nc, opts.baseline_len)?;
        let gaussian = WholeRepGaussian::fit(train, nc, classifier.config.joints, opts.baseline_len)?;
        if let Some(&c) = eval.iter().find(|&&c| gaussian.per_class[c].is_none()) {
            return Err(Error::Input(format!("suite: fewer than 2 training repetitions of '{}'", classes[c])));
        }
        let refs: Vec<&Poses> = test.iter().map(|r| &r.poses).collect();
        let (test_feats, test_preds) = classifier.features(&refs)?;
        let body = classes.iter().map(|c| lib.get(c).is_ok_and(|m| m.space == pmc_concepts::ConceptSpace::Body)).collect();
        Ok(Suite { classifier, lib, classes, eval, body, train, test, cases, opts, nearest, gaussian, test_feats, test_preds, test_by_class })
    }

    /// Generated poses of `class` into the space its real repetitions are in: as they are for a
    /// body-space class, per-frame normalised otherwise.
    fn to_space(&self, class: usize, p: Poses) -> Poses {
        if self.body.get(class).copied().unwrap_or(false) {
            p
        } else {
            renormalise_poses(&p)
        }
    }

    /// Whether a controlled case lives in the body space (all its classes do).
    fn case_body(&self, case: &ControlledCase) -> bool {
        !case.classes.is_empty() && case.classes.iter().all(|&k| self.body.get(k).copied().unwrap_or(false))
    }

    /// Accuracy of the classifier on the held-out real repetitions.
    pub fn classifier_accuracy(&self) -> Result<f64> {
        let labels: Vec<usize> = self.test.iter().map(|r| r.class).collect();
        accuracy(&self.test_preds, &labels)
    }

    /// The action-conditioned and controlled rows.
    pub fn methods(&self) -> (Vec<Method>, Vec<Method>) {
        let o = &self.opts;
        let other = match o.start {
            StartPose::Gaussian => StartPose::Real,
            StartPose::Real | StartPose::Auto => StartPose::Gaussian,
        };
        let mut a = vec![Method::Real];
        a.extend(o.cov_fs.iter().map(|&c| Method::Pmc(c, o.start)));
        if o.both_starts {
            a.push(Method::Pmc(o.default_cov_f, other));
        }
        a.push(Method::Nearest(o.default_cov_f));
        a.push(Method::Train);
        // The baseline's own default is absolute (as fitted); its real-start counterpart follows.
        a.extend(o.gaussian_cov_fs.iter().map(|&c| Method::Gaussian(c, StartPose::Gaussian)));
        if o.both_starts {
            a.push(Method::Gaussian(o.default_cov_f, StartPose::Real));
        }
        let c = a[1..].iter().filter(|m| **m != Method::Train).cloned().collect();
        (a, c)
    }

    fn pmc_sample(&self, class: usize, cov_f: f64, start: StartPose, seed: u64) -> Result<Poses> {
        let program = Program { blocks: vec![BlockSpec { concept: self.classes[class].clone(), count: 1 }] };
        let opts = SynthOptions { cov_f, seed, fps: self.lib.fps, start, ..SynthOptions::default() };
        let s = synthesize(self.lib, &program, &opts).map_err(|e| Error::Synthesis(e.to_string()))?;
        let seq = s.sequence().map_err(|e| Error::Synthesis(e.to_string()))?;
        let (a, b) = s.repetitions.first().map(|r| (r.start_frame, r.end_frame)).unwrap_or((0, seq.num_frames()));
        let b = b.min(seq.num_frames());
        if b <= a {
            return Err(Error::Synthesis(format!("empty synthesised repetition of '{}'", self.classes[class])));
        }
        Ok(self.to_space(class, (a..b).map(|t| seq.frame(t).to_vec()).collect()))
    }

    /// One generated repetition of `class` by `m` (not `Real`).
    pub fn generate(&self, m: &Method, class: usize, seed: u64) -> Result<Poses> {
        match m {
            Method::Real => Err(Error::Input("generate: the real row draws, it does not generate".into())),
            Method::Pmc(c, st) => self.pmc_sample(class, *c, *st, seed),
            Method::Nearest(c) => {
                let q = self.pmc_sample(class, *c, self.opts.start, seed)?;
                let p = self
                    .nearest
                    .nearest_as(class, &q, !self.body[class])?
                    .ok_or_else(|| Error::Input(format!("no training repetition of '{}'", self.classes[class])))?;
                Ok(self.to_space(class, p.clone()))
            }
            Method::Train => {
                let pool: Vec<&Repetition> = self.train.iter().filter(|r| r.class == class).collect();
                if pool.is_empty() {
                    return Err(Error::Input(format!("no training repetition of '{}'", self.classes[class])));
                }
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                Ok(pool[rng.random_range(0..pool.len())].poses.clone())
            }
            Method::Gaussian(c, st) => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                Ok(self.to_space(class, self.gaussian.sample(class, *c, *st == StartPose::Real, None, &mut rng)?))
            }
        }
    }

    fn feats_of(&self, m: &Method, classes: &[usize], run: usize, purpose: u64) -> Result<(Vec<Vec<f64>>, Vec<usize>)> {
        let gen: Vec<Poses> = classes
            .iter()
            .enumerate()
            .map(|(k, &c)| self.generate(m, c, derive_seed(self.opts.seed, &[P_GEN, run as u64, purpose, k as u64])))
            .collect::<Result<_>>()?;
        let refs: Vec<&Poses> = gen.iter().collect();
        self.classifier.features(&refs)
    }

    /// (FID, Acc, Div, MM) of one method in one run.
    pub fn action_run(&self, m: &Method, run: usize) -> Result<[f64; 4]> {
        let o = &self.opts;
        let n = self.test.len();
        let mut r_ref = ChaCha8Rng::seed_from_u64(derive_seed(o.seed, &[P_FID_REF, run as u64]));
        let real_idx: Vec<usize> = (0..o.fid_samples).map(|_| r_ref.random_range(0..n)).collect();
        let real: Vec<Vec<f64>> = real_idx.iter().map(|&i| self.test_feats[i].clone()).collect();
        let mut r_lab = ChaCha8Rng::seed_from_u64(derive_seed(o.seed, &[P_FID_LAB, run as u64]));
        let lab_idx: Vec<usize> = (0..o.fid_samples).map(|_| r_lab.random_range(0..n)).collect();
        let labels: Vec<usize> = lab_idx.iter().map(|&i| self.test[i].class).collect();
        // Pairs for Div: (a, b) distinct held-out repetitions; generated rows use their classes.
        let mut r_div = ChaCha8Rng::seed_from_u64(derive_seed(o.seed, &[P_DIV, run as u64]));
        let div_pairs: Vec<(usize, usize)> = (0..o.div_samples).map(|_| distinct_pair(&mut r_div, n)).collect();
        let mut r_mm = ChaCha8Rng::seed_from_u64(derive_seed(o.seed, &[P_MM, run as u64]));
        let mm_pairs: Vec<Vec<(usize, usize)>> = self
            .eval
            .iter()
            .map(|&c| &self.test_by_class[c])
            .map(|pool| (0..o.mm_samples).map(|_| {
                let (a, b) = distinct_pair(&mut r_mm, pool.len());
                (pool[a], pool[b])
            }).collect())
            .collect();
        let (gen, pred, du, dv, mm): (Vec<Vec<f64>>, Vec<usize>, Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<(Vec<Vec<f64>>, Vec<Vec<f64>>)>) = match m {
            Method::Real => {
                let f = |i: &usize| self.test_feats[*i].clone();
                (
                    lab_idx.iter().map(f).collect(),
                    lab_idx.iter().map(|&i| self.test_preds[i]).collect(),
                    div_pairs.iter().map(|p| f(&p.0)).collect(),
                    div_pairs.iter().map(|p| f(&p.1)).collect(),
                    mm_pairs.iter().map(|ps| (ps.iter().map(|p| f(&p.0)).collect(), ps.iter().map(|p| f(&p.1)).collect())).collect(),
                )
            }
            _ => {
                let (g, p) = self.feats_of(m, &labels, run, 0)?;
                let cu: Vec<usize> = div_pairs.iter().map(|p| self.test[p.0].class).collect();
                let cv: Vec<usize> = div_pairs.iter().map(|p| self.test[p.1].class).collect();
                let (u, _) = self.feats_of(m, &cu, run, 1)?;
                let (v, _) = self.feats_of(m, &cv, run, 2)?;
                let mut mm = Vec::new();
                for &c in &self.eval {
                    let cs = vec![c; o.mm_samples];
                    let (a, _) = self.feats_of(m, &cs, run, 100 + 2 * c as u64)?;
                    let (b, _) = self.feats_of(m, &cs, run, 101 + 2 * c as u64)?;
                    mm.push((a, b));
                }
                (g, p, u, v, mm)
            }
        };
        Ok([fid(&gen, &real)?, accuracy(&pred, &labels)?, diversity(&du, &dv)?, multimodality(&mm)?])
    }

    /// The generated sequence of a controlled case by `m` (not `Real`).
    pub fn controlled_sequence(&self, m: &Method, case: &ControlledCase, seed: u64) -> Result<Poses> {
        let synth = |cov_f: f64, start: StartPose| -> Result<(Poses, Vec<(usize, usize, String)>)> {
            let opts = SynthOptions {
                cov_f,
                seed,
                fps: self.lib.fps,
                timing: Some(case.timing.clone()),
                start,
                ..SynthOptions::default()
            };
            let s = synthesize(self.lib, &case.program, &opts).map_err(|e| Error::Synthesis(e.to_string()))?;
            let seq = s.sequence().map_err(|e| Error::Synthesis(e.to_string()))?;
            let poses: Poses = (0..seq.num_frames()).map(|t| seq.frame(t).to_vec()).collect();
            Ok((poses, s.repetitions.iter().map(|r| (r.start_frame, r.end_frame, r.concept.clone())).collect()))
        };
        let body = self.case_body(case);
        let space = |p: Poses| if body { p } else { renormalise_poses(&p) };
        match m {
            Method::Real => Ok(case.real.clone()),
            Method::Pmc(c, st) => Ok(space(synth(*c, *st)?.0)),
            Method::Nearest(c) => {
                let (mut poses, reps) = synth(*c, self.opts.start)?;
                poses = space(poses);
                for (a, b, concept) in reps {
                    let b = b.min(poses.len());
                    let Some(k) = self.classes.iter().position(|x| *x == concept) else { continue };
                    if b <= a {
                        continue;
                    }
                    let seg: Poses = poses[a..b].to_vec();
                    if let Some(p) = self.nearest.nearest_as(k, &seg, !body)? {
                        let r = crate::data::resample(p, b - a)?;
                        poses.splice(a..b, r);
                    }
                }
                Ok(poses)
            }
            Method::Train => Err(Error::Input("controlled synthesis has no training-repetitions row".into())),
            Method::Gaussian(c, st) => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let mut out = Vec::new();
                for (&k, &t) in case.classes.iter().zip(&case.timing) {
                    out.extend(self.gaussian.sample(k, *c, *st == StartPose::Real, Some(t), &mut rng)?);
                }
                Ok(space(out))
            }
        }
    }

    /// Mean (APE, AVE) over the controlled cases of one method in one run.
    pub fn controlled_run(&self, m: &Method, run: usize) -> Result<[f64; 2]> {
        if self.cases.is_empty() {
            return Err(Error::Input("controlled synthesis: no held-out case".into()));
        }
        let mut s = [0.0; 2];
        for (i, case) in self.cases.iter().enumerate() {
            let g = self.controlled_sequence(m, case, derive_seed(self.opts.seed, &[P_CTRL, run as u64, i as u64]))?;
            let (a, v) = ape_ave_dtw(&g, &case.real)?;
            s[0] += a;
            s[1] += v;
        }
        let n = self.cases.len() as f64;
        Ok([s[0] / n, s[1] / n])
    }

    /// Runs everything: action-conditioned rows (every method x run) and controlled rows, spread
    /// over `opts.threads` workers. The result does not depend on the number of threads.
    pub fn run(&self) -> Result<Report> {
        let (am, cm) = self.methods();
        let runs = self.opts.runs;
        // Jobs: (is_action, method index, run).
        let mut jobs: Vec<(bool, usize, usize)> = Vec::new();
        for (mi, _) in am.iter().enumerate() {
            for r in 0..runs {
                jobs.push((true, mi, r));
            }
        }
        if !self.cases.is_empty() {
            for (mi, _) in cm.iter().enumerate() {
                for r in 0..runs {
                    jobs.push((false, mi, r));
                }
            }
        }
        let results: Vec<Result<Vec<f64>>> = parallel_map(&jobs, self.opts.threads, |&(act, mi, r)| {
            if act {
                self.action_run(&am[mi], r).map(|v| v.to_vec())
            } else {
                self.controlled_run(&cm[mi], r).map(|v| v.to_vec())
            }
        });
        if results.len() != jobs.len() {
            return Err(Error::Input("suite: a worker thread failed".into()));
        }
        let mut per: std::collections::BTreeMap<(bool, usize), Vec<Vec<f64>>> = Default::default();
        for (job, res) in jobs.iter().zip(results) {
            per.entry((job.0, job.1)).or_default().push(res?);
        }
        let col = |v: &Vec<Vec<f64>>, k: usize| mean_ci95(&v.iter().map(|x| x[k]).collect::<Vec<f64>>());
        let action_conditioned = am
            .iter()
            .enumerate()
            .map(|(mi, m)| {
                let v = &per[&(true, mi)];
                ActionRow { name: m.name(self.opts.start), fid: col(v, 0), acc: col(v, 1), div: col(v, 2), mm: col(v, 3) }
            })
            .collect();
        let controlled = if self.cases.is_empty() {
            Vec::new()
        } else {
            cm.iter()
                .enumerate()
                .map(|(mi, m)| {
                    let v = &per[&(false, mi)];
                    ControlledRow { name: m.name(self.opts.start), ape: col(v, 0), ave: col(v, 1) }
                })
                .collect()
        };
        Ok(Report { action_conditioned, controlled, classifier_accuracy: self.classifier_accuracy()? })
    }
}

fn distinct_pair(rng: &mut ChaCha8Rng, n: usize) -> (usize, usize) {
    let a = rng.random_range(0..n);
    if n < 2 {
        return (a, a);
    }
    let mut b = rng.random_range(0..n - 1);
    if b >= a {
        b += 1;
    }
    (a, b)
}

/// Maps `f` over `items` with `threads` scoped workers taking items in turn; output in input order.
pub fn parallel_map<T: Sync, R: Send>(items: &[T], threads: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = threads.clamp(1, items.len().max(1));
    if threads == 1 {
        return items.iter().map(&f).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<(usize, R)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                        if i >= items.len() {
                            break;
                        }
                        mine.push((i, f(&items[i])));
                    }
                    mine
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
    });
    out.sort_by_key(|(i, _)| *i);
    out.into_iter().map(|(_, r)| r).collect()
}

/// The Markdown tables of a report.
pub fn markdown(rep: &Report, notes: &[String]) -> String {
    let f = |m: &MeanCi, d: usize| format!("{:.d$} ± {:.d$}", m.mean, m.ci95, d = d);
    let mut s = String::new();
    s.push_str("### Action-conditioned synthesis\n\n| method | FID ↓ | Acc ↑ | Div → | MM → |\n|---|---|---|---|---|\n");
    for r in &rep.action_conditioned {
        s.push_str(&format!("| {} | {} | {} | {} | {} |\n", r.name, f(&r.fid, 3), f(&r.acc, 3), f(&r.div, 3), f(&r.mm, 3)));
    }
    if !rep.controlled.is_empty() {
        s.push_str("\n### Controlled synthesis (after exact DTW; canonical units)\n\n| method | APE ↓ | AVE ↓ |\n|---|---|---|\n");
        for r in &rep.controlled {
            s.push_str(&format!("| {} | {} | {} |\n", r.name, f(&r.ape, 2), f(&r.ave, 2)));
        }
    }
    s.push_str(&format!("\nClassifier accuracy on held-out real repetitions: {:.3}\n", rep.classifier_accuracy));
    for n in notes {
        s.push_str(&format!("\n{n}\n"));
    }
    s
}
