//! Open vocabulary in use: teaching a model a concept from example clips ([`teach`], behind
//! `pmc concepts add`) and the leave-one-concept-out evaluation of unknown detection, counting
//! of unknown movement and teaching ([`evaluate`], behind `pmc eval open`).

use crate::metrics::majority;
use crate::recipe::{train_recipe, RecipeParams};
use crate::vocab::{auroc, Vocabulary, UNKNOWN};
use crate::{DescribeError, Describer, Description};
use pmc_motion::{Labels, Sequence};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The shortest example clip [`teach`] accepts, in frames.
pub const MIN_EXAMPLE_FRAMES: usize = 30;

/// Whether `name` may name a new concept: 1-40 characters of `a-z`, `0-9` and `_`, starting
/// with a letter, and not [`UNKNOWN`]. The error says why not.
pub fn check_name(name: &str) -> Result<(), DescribeError> {
    let ok = !name.is_empty()
        && name.len() <= 40
        && name.starts_with(|c: char| c.is_ascii_lowercase())
        && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !ok {
        return Err(DescribeError::Input(format!(
            "'{name}' is not a valid concept name (1-40 characters of a-z, 0-9 and _, starting with a letter)"
        )));
    }
    if name == UNKNOWN {
        return Err(DescribeError::Input(format!("'{UNKNOWN}' is reserved for movement that matches no concept")));
    }
    Ok(())
}

/// Teaches the describer's model `name` from example clips (prepared sequences,
/// [`crate::features::prepare`]): each must be at least [`MIN_EXAMPLE_FRAMES`] long and show at
/// least one repetition (the describer, with no threshold, must find one); the concept's
/// prototype is the mean of the examples' vocabulary features over their whole length and their
/// mirror images'. Returns the model's vocabulary with the concept added and each example's
/// description (its repetitions, by whatever name the model gave them). The model must have a
/// vocabulary and must not know `name` already. Errors name the example (its source name).
pub fn teach(describer: &Describer, name: &str, examples: &[&Sequence]) -> Result<(Vocabulary, Vec<Description>), DescribeError> {
    check_name(name)?;
    let model = describer.model();
    let mut vocab = model
        .vocabulary()
        .cloned()
        .ok_or_else(|| DescribeError::Model("the model has no open vocabulary (train it again with this version of pmc)".into()))?;
    if model.config.concepts.iter().any(|c| c == name) || vocab.prototype(name).is_some() {
        return Err(DescribeError::Input(format!("the model already knows a concept named '{name}'")));
    }
    if examples.is_empty() {
        return Err(DescribeError::Input(format!("no example clips of '{name}'")));
    }
    let d0 = describer.clone().min_confidence(0.0);
    let mut feats = Vec::with_capacity(2 * examples.len());
    let mut descriptions = Vec::with_capacity(examples.len());
    for ex in examples {
        let src = &ex.source.name;
        if ex.num_frames() < MIN_EXAMPLE_FRAMES {
            return Err(DescribeError::Input(format!("{src}: too short to teach from ({} frames, at least {MIN_EXAMPLE_FRAMES})", ex.num_frames())));
        }
        let d = d0.describe_prepared(ex).map_err(|e| DescribeError::Input(format!("{src}: {e}")))?;
        if d.program.is_empty() {
            let why = d.reason.as_deref().map(|r| format!(": {r}")).unwrap_or_default();
            return Err(DescribeError::Input(format!("{src}: no repetition found to teach from{why}")));
        }
        let n = ex.num_frames();
        feats.push(Vocabulary::features(ex, 0, n).map_err(|e| DescribeError::Input(format!("{src}: {e}")))?);
        feats.push(Vocabulary::features(&crate::features::mirror(ex), 0, n).map_err(|e| DescribeError::Input(format!("{src}: {e}")))?);
        descriptions.push(d);
    }
    vocab.teach(name, &feats)?;
    Ok((vocab, descriptions))
}

/// Options of [`evaluate`].
#[derive(Clone, Debug)]
pub struct OpenOptions {
    /// Seeds the known videos' split and the teaching draws (the recipe has its own seed).
    pub seed: u64,
    /// Share of each known concept's videos held out for testing (the rest train).
    pub test_fraction: f64,
    /// Numbers of example clips to teach from.
    pub teach_k: Vec<usize>,
    /// Draws of examples per k and held-out concept.
    pub draws: usize,
}

impl Default for OpenOptions {
    fn default() -> Self {
        OpenOptions { seed: 0, test_fraction: 1.0 / 3.0, teach_k: vec![1, 3], draws: 5 }
    }
}

/// One described sequence of the evaluation.
#[derive(Clone, Debug, serde::Serialize)]
struct Record {
    name: String,
    /// The held-out concept of this round.
    round: String,
    /// Its true concept, and whether the round's model knows it.
    truth: String,
    known: bool,
    gt_count: usize,
    program: String,
    count: usize,
    /// (confidence, repetitions) per block.
    blocks: Vec<(f64, usize)>,
    /// The block score each confidence came from ([`crate::vocab::block_score`]).
    scores: Vec<f64>,
    /// Per block, other scores of "known": the network's mean repetition score and the span
    /// classifier's largest probability over the block's territory (0 without one).
    other_scores: Vec<(f64, f64)>,
    /// The majority token.
    read_as: String,
}

fn record(round: &str, known: bool, model: &crate::Model, seq: &Sequence, l: &Labels, d: &Description) -> Record {
    let toks = d.tokens();
    let spans = crate::describer::territories(&d.program, seq.num_frames());
    let other_scores = d
        .program
        .iter()
        .zip(spans)
        .map(|(b, (ta, tb))| {
            let net = b.repetitions.iter().map(|r| r.score).sum::<f64>() / b.repetitions.len().max(1) as f64;
            let cls = model.classifier().and_then(|c| c.read(seq, ta, tb).ok()).map_or(0.0, |p| p.iter().cloned().fold(0.0, f64::max));
            (net, cls)
        })
        .collect();
    Record {
        name: seq.source.name.clone(),
        round: round.to_string(),
        truth: l.exercise.clone(),
        known,
        gt_count: l.count,
        program: d.program_text(None),
        count: toks.len(),
        blocks: d.program.iter().map(|b| (b.confidence.unwrap_or(1.0), b.count)).collect(),
        scores: d.program.iter().map(|b| model.vocabulary().map_or(f64::NAN, |v| v.score_of_confidence(b.confidence.unwrap_or(1.0)))).collect(),
        other_scores,
        read_as: majority(&toks).unwrap_or_default(),
    }
}

/// Leave-one-concept-out evaluation of the open vocabulary on annotated videos (one concept
/// each, `Labels::exercise`): for each concept c in turn, a model is trained with the recipe `p`
/// on two thirds (by default) of the other concepts' videos, and describes the remaining third
/// (known), every video of c and every `extra_unknown` sequence (concepts no model knows, e.g.
/// simulated lunges; prepared and labelled like the videos). Then c is taught from k of its
/// videos (`o.draws` draws per k) and the rest of them and the known third are described again.
/// Reports, over all rounds: the AUROC of block confidences (known vs unknown blocks), the share
/// of known blocks called unknown and of unknown blocks flagged at each model's default
/// threshold, a reliability table, the counting of unknown videos (MAE, OBO; all repetitions,
/// whatever they are named), the known videos' exercise accuracy, and per k the taught concept's
/// accuracy on its other videos and the known accuracy before and after.
pub fn evaluate(
    videos: &[(Sequence, Labels)],
    extra_unknown: &[(Sequence, Labels)],
    concepts: &[String],
    p: &RecipeParams,
    o: &OpenOptions,
    log: &mut dyn FnMut(&str),
) -> Result<serde_json::Value, DescribeError> {
    // Each round's model needs three concepts for its vocabulary's own calibration.
    if concepts.len() < 4 {
        return Err(DescribeError::Input(format!("leave-one-concept-out needs four concepts at least, {} given", concepts.len())));
    }
    let of = |c: &str| -> Vec<usize> { (0..videos.len()).filter(|&i| videos[i].1.exercise == c).collect() };
    let mut records: Vec<Record> = Vec::new();
    let mut teach_rows: Vec<serde_json::Value> = Vec::new();
    let mut thresholds = Vec::new();
    for (ci, c) in concepts.iter().enumerate() {
        let held = of(c);
        if held.is_empty() {
            continue;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(o.seed.wrapping_mul(0x9E37_79B9).wrapping_add(ci as u64));
        let (mut train, mut test) = (Vec::new(), Vec::new());
        for k in concepts.iter().filter(|k| *k != c) {
            let mut idx = of(k);
            idx.shuffle(&mut rng);
            let n_test = ((idx.len() as f64 * o.test_fraction).round() as usize).min(idx.len().saturating_sub(1));
            test.extend_from_slice(&idx[..n_test]);
            train.extend_from_slice(&idx[n_test..]);
        }
        // Videos that mix c with other concepts are in neither.
        train.retain(|&i| !videos[i].1.cycle_types.iter().any(|t| t == c));
        test.retain(|&i| !videos[i].1.cycle_types.iter().any(|t| t == c));
        let known_concepts: Vec<String> = concepts.iter().filter(|k| *k != c).cloned().collect();
        let tr: Vec<(Sequence, Labels)> = train.iter().map(|&i| videos[i].clone()).collect();
        let t0 = std::time::Instant::now();
        let (mut model, _) = train_recipe(&tr, None, &known_concepts, &RecipeParams { clip_labelled: 0, train_only: 0, val_extra: 0, ..p.clone() }, &mut |_, _| {})?;
        log(&format!("without {c}: trained on {} videos in {:.0} s", tr.len(), t0.elapsed().as_secs_f64()));
        let base_vocab = model.vocabulary().cloned().ok_or_else(|| DescribeError::Model("the recipe fitted no vocabulary".into()))?;
        thresholds.push(base_vocab.min_confidence);
        let describe_all = |model: &crate::Model, idx: &[usize]| -> Result<Vec<Description>, DescribeError> {
            let d = Describer::new(model);
            idx.iter().map(|&i| d.describe_prepared(&videos[i].0)).collect()
        };
        let known_d = describe_all(&model, &test)?;
        for (&i, d) in test.iter().zip(&known_d) {
            records.push(record(c, true, &model, &videos[i].0, &videos[i].1, d));
        }
        for (&i, d) in held.iter().zip(describe_all(&model, &held)?.iter()) {
            records.push(record(c, false, &model, &videos[i].0, &videos[i].1, d));
        }
        let dm = Describer::new(&model);
        for (s, l) in extra_unknown {
            records.push(record(c, false, &model, s, l, &dm.describe_prepared(s)?));
        }
        let known_acc = |ds: &[Description]| -> f64 {
            let right = test.iter().zip(ds).filter(|(&i, d)| majority(&d.tokens()).as_deref() == Some(videos[i].1.exercise.as_str())).count();
            right as f64 / test.len().max(1) as f64
        };
        let before = known_acc(&known_d);
        // Teaching: k examples of c per draw, the rest of c's videos as targets.
        let mut order = held.clone();
        order.shuffle(&mut rng);
        for &k in &o.teach_k {
            if order.len() <= k {
                continue;
            }
            for draw in 0..o.draws.min(order.len()) {
                let ex_idx: Vec<usize> = (0..k).map(|j| order[(draw * k + j) % order.len()]).collect();
                if draw > 0 && ex_idx.iter().all(|i| (0..k).any(|j| order[j] == *i)) {
                    break;
                }
                let targets: Vec<usize> = held.iter().copied().filter(|i| !ex_idx.contains(i)).collect();
                let exs: Vec<&Sequence> = ex_idx.iter().map(|&i| &videos[i].0).collect();
                let taught = match teach(&Describer::new(&model), c, &exs) {
                    Ok((v, _)) => v,
                    // An example the model finds no repetition in cannot teach: the draw is
                    // reported as refused.
                    Err(DescribeError::Input(why)) => {
                        teach_rows.push(serde_json::json!({"concept": c, "k": k, "draw": draw, "refused": why}));
                        continue;
                    }
                    Err(e) => return Err(e),
                };
                model.config.vocabulary = Some(taught);
                let tg = describe_all(&model, &targets)?;
                let right = tg.iter().filter(|d| majority(&d.tokens()).as_deref() == Some(c.as_str())).count();
                let after = known_acc(&describe_all(&model, &test)?);
                model.config.vocabulary = Some(base_vocab.clone());
                teach_rows.push(serde_json::json!({"concept": c, "k": k, "draw": draw,
                    "examples": ex_idx.iter().map(|&i| videos[i].0.source.name.clone()).collect::<Vec<_>>(),
                    "targets": targets.len(), "right": right, "accuracy": right as f64 / targets.len().max(1) as f64,
                    "known_before": before, "known_after": after}));
            }
        }
    }
    if records.is_empty() {
        return Err(DescribeError::Input("no concept has videos".into()));
    }
    Ok(summarise(&records, &teach_rows, &thresholds, o))
}

fn summarise(records: &[Record], teach_rows: &[serde_json::Value], thresholds: &[f64], o: &OpenOptions) -> serde_json::Value {
    let rounds: Vec<&str> = {
        let mut r: Vec<&str> = records.iter().map(|x| x.round.as_str()).collect();
        r.dedup();
        r
    };
    let threshold_of = |round: &str| thresholds[rounds.iter().position(|r| *r == round).unwrap_or(0)];
    // Blocks: (known, confidence, called unknown at the round's default).
    let blocks: Vec<(bool, f64, bool)> =
        records.iter().flat_map(|r| r.blocks.iter().map(move |&(c, _)| (r.known, c, c < threshold_of(&r.round)))).collect();
    let score_auroc = |f: &dyn Fn(&(f64, f64)) -> f64| -> f64 {
        let p: Vec<f64> = records.iter().filter(|r| r.known).flat_map(|r| r.other_scores.iter().map(f)).collect();
        let n: Vec<f64> = records.iter().filter(|r| !r.known).flat_map(|r| r.other_scores.iter().map(f)).collect();
        auroc(&p, &n)
    };
    let other_auroc = serde_json::json!({"network_score": score_auroc(&|s| s.0), "classifier_max_probability": score_auroc(&|s| s.1)});
    let pos: Vec<f64> = blocks.iter().filter(|b| b.0).map(|b| b.1).collect();
    let neg: Vec<f64> = blocks.iter().filter(|b| !b.0).map(|b| b.1).collect();
    // The calibration these blocks ask for: the logistic fit (equal priors) of known against
    // unknown blocks on their block scores, and the known blocks' THRESHOLD_QUANTILE under it (what
    // `vocab::SCORE_CALIBRATION` and `vocab::DEFAULT_MIN_CONFIDENCE` are set from).
    let xs = |known: bool| -> Vec<f64> { records.iter().filter(|r| r.known == known).flat_map(|r| r.scores.iter().copied()).filter(|x| x.is_finite()).collect() };
    let (xp, xn) = (xs(true), xs(false));
    let fit = crate::vocab::fit_logistic_on(&xp, &xn, crate::vocab::SCORE_RIDGE);
    let xq = if xp.is_empty() { f64::NAN } else { crate::vocab::quantile_of(&xp, crate::vocab::THRESHOLD_QUANTILE) };
    let threshold_fit = 1.0 / (1.0 + (-(fit[0] + fit[1] * xq)).exp());
    let share = |v: &[&(bool, f64, bool)]| v.iter().filter(|b| b.2).count() as f64 / v.len().max(1) as f64;
    let kb: Vec<&(bool, f64, bool)> = blocks.iter().filter(|b| b.0).collect();
    let ub: Vec<&(bool, f64, bool)> = blocks.iter().filter(|b| !b.0).collect();
    // Video level: the repetition-weighted mean confidence.
    let vconf = |r: &Record| -> f64 {
        let n: usize = r.blocks.iter().map(|b| b.1).sum();
        if n == 0 {
            f64::NAN
        } else {
            r.blocks.iter().map(|b| b.0 * b.1 as f64).sum::<f64>() / n as f64
        }
    };
    let vpos: Vec<f64> = records.iter().filter(|r| r.known).map(vconf).filter(|v| v.is_finite()).collect();
    let vneg: Vec<f64> = records.iter().filter(|r| !r.known).map(vconf).filter(|v| v.is_finite()).collect();
    let bins = 10;
    let reliability: Vec<serde_json::Value> = (0..bins)
        .map(|k| {
            let (lo, hi) = (k as f64 / bins as f64, (k + 1) as f64 / bins as f64);
            let inb: Vec<&(bool, f64, bool)> = blocks.iter().filter(|b| b.1 >= lo && (b.1 < hi || (k == bins - 1 && b.1 <= hi))).collect();
            let known = inb.iter().filter(|b| b.0).count();
            serde_json::json!({"from": lo, "to": hi, "blocks": inb.len(), "known": known,
                "known_share": if inb.is_empty() { serde_json::Value::Null } else { serde_json::json!(known as f64 / inb.len() as f64) },
                "mean_confidence": if inb.is_empty() { serde_json::Value::Null } else { serde_json::json!(inb.iter().map(|b| b.1).sum::<f64>() / inb.len() as f64) }})
        })
        .collect();
    // Expected calibration error: the bins' |share known - mean confidence|, weighted by blocks.
    let ece = reliability
        .iter()
        .filter_map(|b| Some(b["blocks"].as_f64()? * (b["known_share"].as_f64()? - b["mean_confidence"].as_f64()?).abs()))
        .sum::<f64>()
        / blocks.len().max(1) as f64;
    let unknown_videos: Vec<&Record> = records.iter().filter(|r| !r.known && r.gt_count > 0).collect();
    let mae = unknown_videos.iter().map(|r| (r.count as f64 - r.gt_count as f64).abs() / r.gt_count as f64).sum::<f64>() / unknown_videos.len().max(1) as f64;
    let obo = unknown_videos.iter().filter(|r| (r.count as i64 - r.gt_count as i64).abs() <= 1).count() as f64 / unknown_videos.len().max(1) as f64;
    let flagged_videos = records.iter().filter(|r| !r.known && r.read_as == UNKNOWN).count() as f64 / records.iter().filter(|r| !r.known).count().max(1) as f64;
    let known_videos: Vec<&Record> = records.iter().filter(|r| r.known).collect();
    let known_acc = known_videos.iter().filter(|r| r.read_as == r.truth).count() as f64 / known_videos.len().max(1) as f64;
    let known_unknown = known_videos.iter().filter(|r| r.read_as == UNKNOWN).count() as f64 / known_videos.len().max(1) as f64;
    let mut teach = serde_json::Map::new();
    for &k in &o.teach_k {
        let refused = teach_rows.iter().filter(|r| r["k"] == k && r["refused"].is_string()).count();
        let rows: Vec<&serde_json::Value> = teach_rows.iter().filter(|r| r["k"] == k && !r["refused"].is_string()).collect();
        if rows.is_empty() {
            continue;
        }
        let mean = |key: &str| rows.iter().map(|r| r[key].as_f64().unwrap_or(f64::NAN)).sum::<f64>() / rows.len() as f64;
        let (right, targets): (u64, u64) = rows.iter().fold((0, 0), |(a, b), r| (a + r["right"].as_u64().unwrap_or(0), b + r["targets"].as_u64().unwrap_or(0)));
        teach.insert(format!("k{k}"), serde_json::json!({"draws": rows.len(), "refused": refused, "accuracy": right as f64 / targets.max(1) as f64,
            "mean_draw_accuracy": mean("accuracy"), "known_before": mean("known_before"), "known_after": mean("known_after"),
            "known_drop": mean("known_before") - mean("known_after")}));
    }
    let mut per_round = serde_json::Map::new();
    for round in &rounds {
        let rs: Vec<&Record> = records.iter().filter(|r| r.round == *round).collect();
        let p: Vec<f64> = rs.iter().filter(|r| r.known).flat_map(|r| r.blocks.iter().map(|b| b.0)).collect();
        let n: Vec<f64> = rs.iter().filter(|r| !r.known && r.truth == *round).flat_map(|r| r.blocks.iter().map(|b| b.0)).collect();
        let held: Vec<&&Record> = rs.iter().filter(|r| r.truth == *round).collect();
        per_round.insert(round.to_string(), serde_json::json!({"threshold": threshold_of(round), "auroc_vs_held_out": auroc(&p, &n),
            "held_out_read_as": held.iter().map(|r| r.read_as.clone()).collect::<Vec<_>>()}));
    }
    serde_json::json!({
        "protocol": "leave-one-concept-out: per concept a model trained on the other concepts' videos (test_fraction of each held out as known test videos) describes those, the left-out concept's videos and the extra unknown sequences; blocks scored by the vocabulary's confidence",
        "options": {"seed": o.seed, "test_fraction": o.test_fraction, "teach_k": o.teach_k, "draws": o.draws},
        "blocks": {"known": pos.len(), "unknown": neg.len(), "auroc": auroc(&pos, &neg),
            "known_called_unknown": share(&kb), "unknown_flagged": share(&ub), "auroc_of_other_scores": other_auroc,
            "calibration_fit": fit, "threshold_fit": threshold_fit, "expected_calibration_error": ece},
        "videos": {"known": known_videos.len(), "unknown": records.len() - known_videos.len(), "auroc": auroc(&vpos, &vneg),
            "known_accuracy": known_acc, "known_called_unknown": known_unknown, "unknown_flagged": flagged_videos},
        "unknown_counting": {"videos": unknown_videos.len(), "mae": mae, "obo": obo},
        "teach": teach,
        "reliability": reliability,
        "per_round": per_round,
        "records": records,
        "teach_draws": teach_rows,
    })
}
