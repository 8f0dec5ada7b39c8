//! Whether a whole-span pose classifier ([`pmc_describe::classify`]) combined with the CTC
//! describer names Penn Action clips better than either alone, measured.
//!
//! Protocol (as `penn_representation.rs`): Penn Action's clips, prepared by
//! [`features::prepare`], 5 folds by clip stratified by action (ChaCha8 seeded `SEED ^ 0x57a7`);
//! per fold the describer's recipe is trained from clip labels only and a [`SpanClassifier`] is
//! fitted on the training clips' whole spans and their left-right mirrors. For each held-out clip:
//!
//! * `ctc`: the describer's top-1 with blocks named by the network alone
//!   ([`Describer::without_classifier`]; the concept with most repetitions in its program,
//!   "nothing" for an empty one);
//! * `describer`: the same with the describer's default naming, the network and the span
//!   classifier the recipe fitted (`RecipeParams::classifier`) averaged per block;
//! * `ctc_dist`: argmax of p_ctc, the network's own concept distribution over the clip (softmax
//!   per output position, non-blank probabilities summed over positions, renormalised);
//! * `cls`: argmax of the classifier's p_cls on the whole clip (averaging in the mirrored clip's
//!   p_cls changes nothing: trained on every clip and its mirror, the strictly convex fit's
//!   unique optimum is mirror-symmetric, so p_cls(mirror) = p_cls up to convergence; the run
//!   prints the largest difference);
//! * `mean`: argmax (p_ctc + p_cls) / 2; `product`: argmax p_ctc * p_cls;
//!   `ctc_unless_empty`: ctc, or cls where the program is empty;
//! * `cls_on_span`, `mean_on_span`: `cls` and `mean` with p_cls read on the frames the
//!   network-alone program covers (first block's start to last block's end; the whole clip where
//!   it is empty) instead of the whole clip: the spans the describer's own naming reads;
//! * `(weighted a=..)`: argmax p_ctc^a * p_cls^(1 - a), for a = 0.25 and 0.75: a sensitivity
//!   check only, never taken as the best rule (its weight would be chosen on the test folds).
//!
//! Prints top-1 accuracy over the 15 actions and over the six RepCount exercises' clips (still
//! 15-way predictions), and per rule how many clips it gets right that `ctc` gets wrong (`+`) and
//! wrong that `ctc` gets right (`-`); then, for the best rule (15 actions first, six on a tie),
//! per-class accuracy beside ctc's, its confusions and its errors on the six exercises.
//!
//! Seed 0 (`... penn_action 0`, about 5 min on one core): ctc 0.924 / 0.939 (15 actions / six);
//! the classifier on `pos` 0.921 / 0.929, on `pos+steps` 0.897 / 0.937, on the default
//! `pos+stats+speed+corr` 0.977 / 0.978, which `mean` and `product` lower to 0.966 / 0.963 and
//! 0.969 / 0.965. Seeds 1 and 2: ctc 0.922 / 0.943 and 0.918 / 0.937; cls 0.975 / 0.978 and
//! 0.971 / 0.971; mean 0.975 / 0.986 and 0.969 / 0.971; product 0.973 / 0.978 and 0.967 / 0.965.
//! The describer's own per-block naming (`describer`, seed 0) reads 0.913 / 0.943: the network's
//! programs cover 0.37 of a clip on average, and the classifier, fitted on whole clips, reads
//! those shorter spans badly (`cls_on_span` 0.642, `mean_on_span` 0.917).
//!
//! ```sh
//! RAYON_NUM_THREADS=1 cargo run --release -p pmc-describe --example penn_combined -- ../shared/data/penn_action [SEED [CACHE [LAMBDAS [FEATURES]]]]
//! ```
//!
//! CACHE: a JSON file of the CTC's per-clip outputs; read when it exists (and matches the seed
//! and clips), else written after training, so classifier settings can be compared without
//! retraining the describer ("-": none). LAMBDAS: comma-separated L2 weights (default 1e-3).
//! FEATURES: comma-separated [`SpanFeatures`] names (groups `pos`, `steps`, `stats`, `speed`,
//! `corr` joined by `+`; a `body:` prefix reads the clip in the canonical frame without the
//! per-frame normalisation, a `crops:` prefix also trains on three half-length crops of every
//! training clip (its start, middle and end) and their mirrors); default `pos,pos+steps,pos+stats+speed+corr`.

use pmc_describe::classify::{argmax, softmax, span_features_with, SpanClassifier, SpanFeatures};
use pmc_describe::metrics::majority;
use pmc_describe::recipe::{train_recipe, RecipeParams};
use pmc_describe::train::TrainParams;
use pmc_describe::{features, Describer, Model};
use pmc_motion::{Labels, Sequence};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The CTC's reading of one held-out clip.
#[derive(Clone, Serialize, Deserialize)]
struct CtcOut {
    top1: String,
    p: Vec<f64>,
    /// The top-1 of the describer as the recipe builds it (blocks named by the network and the
    /// model's own span classifier together), where the model has one.
    #[serde(default)]
    described: Option<String>,
    /// Frames [first block's start, last block's end) of the network-alone program (None: empty).
    #[serde(default)]
    span: Option<(usize, usize)>,
    /// Blocks in the network-alone program.
    #[serde(default)]
    blocks: usize,
}

#[derive(Serialize, Deserialize)]
struct Cache {
    seed: u64,
    concepts: Vec<String>,
    labels: Vec<String>,
    clips: Vec<CtcOut>,
    seconds: f64,
}

/// p_ctc of a prepared clip (uniform where the network cannot read it).
fn ctc_distribution(model: &Model, prep: &Sequence, c: usize) -> Vec<f64> {
    let read = || -> Result<_, pmc_describe::DescribeError> {
        let units = model.units(prep)?;
        let f = model.features(&units)?;
        model.logits(&f)
    };
    let Ok((z, t, v)) = read() else { return vec![1.0 / c as f64; c] };
    assert_eq!(v, c + 1);
    let mut acc = vec![0.0f64; c];
    for r in 0..t {
        let p = softmax(&z[r * v..(r + 1) * v].iter().map(|&x| x as f64).collect::<Vec<_>>());
        acc.iter_mut().zip(&p[1..]).for_each(|(a, q)| *a += q);
    }
    let s: f64 = acc.iter().sum();
    if s > 0.0 {
        acc.iter_mut().for_each(|a| *a /= s);
        acc
    } else {
        vec![1.0 / c as f64; c]
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let root = args.get(1).expect("usage: penn_combined PENN_DIR [SEED [CACHE [LAMBDAS [FEATURES]]]]");
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let cache_path = args.get(3).filter(|s| s.as_str() != "-").map(std::path::PathBuf::from);
    let lambdas: Vec<f64> = args.get(4).map_or(vec![1e-3], |s| s.split(',').map(|x| x.parse().unwrap()).collect());
    // (crops?, body space?, features): a `body:` prefix reads the clip in the canonical frame
    // without the per-frame normalisation (one scale and offset per clip, as
    // penn_representation's `body`); `crops:` adds half-length crops to the training samples.
    let kinds: Vec<(bool, bool, SpanFeatures)> = args
        .get(5)
        .map_or("pos,pos+steps,pos+stats+speed+corr", |s| s.as_str())
        .split(',')
        .map(|k| {
            let (crops, k) = k.strip_prefix("crops:").map_or((false, k), |r| (true, r));
            let (body, k) = k.strip_prefix("body:").map_or((false, k), |r| (true, r));
            (crops, body, SpanFeatures::parse(k).unwrap())
        })
        .collect();
    let kind_name = |(crops, body, k): (bool, bool, SpanFeatures)| {
        format!("{}{}{}", if crops { "crops:" } else { "" }, if body { "body:" } else { "" }, k.name())
    };
    let t_start = std::time::Instant::now();
    let ds = pmc_io::read_pennaction_dir(std::path::Path::new(root)).unwrap();
    let shared: Vec<&str> = pmc_io::pennaction::SHARED_WITH_REPCOUNT.iter().map(|(_, c)| *c).collect();
    let labels: Vec<String> = ds
        .items
        .iter()
        .map(|it| pmc_io::pennaction::concept_name(it.sequence.annotation.action.as_deref().unwrap()).to_string())
        .collect();
    let mut concepts: Vec<String> = labels.clone();
    concepts.sort();
    concepts.dedup();
    let nc = concepts.len();
    let class_of: Vec<usize> = labels.iter().map(|l| concepts.iter().position(|c| c == l).unwrap()).collect();
    // Folds: each action's clips shuffled, dealt in turn (as penn_representation).
    let folds = 5;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x57a7);
    let mut fold_of = vec![0usize; labels.len()];
    let mut next = 0;
    for c in &concepts {
        let mut idx: Vec<usize> = (0..labels.len()).filter(|&i| &labels[i] == c).collect();
        idx.shuffle(&mut rng);
        for i in idx {
            fold_of[i] = next % folds;
            next += 1;
        }
    }
    println!("{} clips, {nc} actions, {folds} folds, seed {seed}", labels.len());
    let preps: Vec<Sequence> = ds.items.iter().map(|it| features::prepare(&it.sequence).unwrap()).collect();
    let mirrors: Vec<Sequence> = preps.iter().map(features::mirror).collect();
    let body_space = |s: &Sequence| {
        let s = s.to_layout(features::LAYOUT).unwrap();
        let s = pmc_motion::preprocess::interpolate_missing(&s).unwrap();
        pmc_motion::preprocess::to_canonical(&s).unwrap().0
    };
    let bodies: Vec<Sequence> =
        if kinds.iter().any(|k| k.1) { ds.items.iter().map(|it| body_space(&it.sequence)).collect() } else { Vec::new() };
    let body_mirrors: Vec<Sequence> = bodies.iter().map(features::mirror).collect();

    // The CTC describer's readings, from the cache or trained here.
    let cached: Option<Cache> = cache_path
        .as_ref()
        .filter(|p| p.exists())
        .map(|p| serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap())
        .filter(|c: &Cache| c.seed == seed && c.labels == labels && c.concepts == concepts);
    let (ctc, ctc_seconds, from_cache) = match cached {
        Some(c) => (c.clips, c.seconds, true),
        None => {
            let t0 = std::time::Instant::now();
            let videos: Vec<(Sequence, Labels)> =
                preps.iter().zip(&labels).map(|(s, c)| (s.clone(), Labels { exercise: c.clone(), ..Default::default() })).collect();
            let mut out: Vec<Option<CtcOut>> = vec![None; labels.len()];
            for fold in 0..folds {
                let tr: Vec<(Sequence, Labels)> = (0..videos.len()).filter(|&i| fold_of[i] != fold).map(|i| videos[i].clone()).collect();
                let p = RecipeParams {
                    clip_labelled: tr.len(),
                    seed: seed + fold as u64,
                    train: TrainParams { seed: seed + fold as u64, dropout: 0.2, weight_decay: 0.05, feature_noise: 0.05, select_by_ned: true, patience: 10, ..TrainParams::default() },
                    ..RecipeParams::default()
                };
                let (model, _) = train_recipe(&tr, None, &concepts, &p, &mut |_, _| {}).unwrap();
                // `ctc`: the network alone; `described`: with the recipe's span classifier.
                let (d_net, d_full) = (Describer::new(&model).without_classifier(), Describer::new(&model));
                let top1 = |d: &pmc_describe::Description| majority(&d.tokens()).unwrap_or_else(|| "nothing".into());
                for i in (0..videos.len()).filter(|&i| fold_of[i] == fold) {
                    let described = model.classifier().map(|_| top1(&d_full.describe_prepared(&preps[i]).unwrap()));
                    let net = d_net.describe_prepared(&preps[i]).unwrap();
                    let span = net.program.first().zip(net.program.last()).map(|(a, z)| (a.start_frame, z.end_frame));
                    out[i] = Some(CtcOut {
                        top1: top1(&net),
                        p: ctc_distribution(&model, &preps[i], nc),
                        described,
                        span,
                        blocks: net.program.len(),
                    });
                }
                eprintln!("ctc fold {fold} done, {:.0} s", t0.elapsed().as_secs_f64());
            }
            let clips: Vec<CtcOut> = out.into_iter().map(Option::unwrap).collect();
            let secs = t0.elapsed().as_secs_f64();
            if let Some(path) = &cache_path {
                let c = Cache { seed, concepts: concepts.clone(), labels: labels.clone(), clips: clips.clone(), seconds: secs };
                std::fs::write(path, serde_json::to_string(&c).unwrap()).unwrap();
            }
            (clips, secs, false)
        }
    };
    println!("ctc: {ctc_seconds:.0} s{}", if from_cache { " (read from the cache)" } else { "" });

    // The classifiers: per (features, lambda), p_cls of every held-out clip, plain and with the
    // mirror averaged in.
    struct Cls {
        name: String,
        plain: Vec<Vec<f64>>,
        /// p_cls over the network-alone program's span (the whole clip where it is empty).
        on_span: Vec<Vec<f64>>,
    }
    let mut clss: Vec<Cls> = Vec::new();
    for &(crops, body, kind) in &kinds {
        let (seqs, mseqs) = if body { (&bodies, &body_mirrors) } else { (&preps, &mirrors) };
        let feats: Vec<Vec<f32>> = seqs.iter().map(|s| span_features_with(s, 0, s.num_frames(), kind).unwrap()).collect();
        let mfeats: Vec<Vec<f32>> = mseqs.iter().map(|s| span_features_with(s, 0, s.num_frames(), kind).unwrap()).collect();
        for &lambda in &lambdas {
            let t0 = std::time::Instant::now();
            let mut plain = vec![Vec::new(); labels.len()];
            let mut on_span = vec![Vec::new(); labels.len()];
            let mut mirror_gap = 0.0f64;
            let mut iters = Vec::new();
            for fold in 0..folds {
                let mut samples: Vec<(Vec<f32>, usize)> = (0..labels.len())
                    .filter(|&i| fold_of[i] != fold)
                    .flat_map(|i| [(feats[i].clone(), class_of[i]), (mfeats[i].clone(), class_of[i])])
                    .collect();
                if crops {
                    // Also three half-length crops of every training clip (start, middle, end)
                    // and their mirrors, so sub-spans are seen in training too.
                    for i in (0..labels.len()).filter(|&i| fold_of[i] != fold) {
                        let n = seqs[i].num_frames();
                        for (a, b) in [(0, n / 2), (n / 4, n / 4 + n / 2), (n - n / 2, n)] {
                            if b > a {
                                samples.push((span_features_with(&seqs[i], a, b, kind).unwrap(), class_of[i]));
                                samples.push((span_features_with(&mseqs[i], a, b, kind).unwrap(), class_of[i]));
                            }
                        }
                    }
                }
                let (cls, rep) = SpanClassifier::fit_with(&samples, concepts.clone(), lambda, pmc_describe::classify::MAX_ITER).unwrap();
                iters.push(rep.iterations);
                for i in (0..labels.len()).filter(|&i| fold_of[i] == fold) {
                    let (p, q) = (cls.probs(&feats[i]).unwrap(), cls.probs(&mfeats[i]).unwrap());
                    mirror_gap = p.iter().zip(&q).fold(mirror_gap, |m, (a, b)| m.max((a - b).abs()));
                    on_span[i] = match ctc[i].span {
                        Some((a, b)) if b > a && b <= seqs[i].num_frames() => cls.probs(&span_features_with(&seqs[i], a, b, kind).unwrap()).unwrap(),
                        _ => p.clone(),
                    };
                    plain[i] = p;
                }
            }
            let name = format!("{} l={lambda:e}", kind_name((crops, body, kind)));
            println!(
                "classifier {name}: {:.0} s, L-BFGS iterations per fold {iters:?}, max |p_cls(clip) - p_cls(mirror)| {mirror_gap:.1e}",
                t0.elapsed().as_secs_f64()
            );
            clss.push(Cls { name, plain, on_span });
        }
    }

    // The rules' predictions.
    let ctc_pred: Vec<String> = ctc.iter().map(|c| c.top1.clone()).collect();
    let name_of = |p: &[f64]| concepts[argmax(p)].clone();
    let mut rules: Vec<(String, String, Vec<String>)> = vec![
        ("ctc".into(), "-".into(), ctc_pred.clone()),
        ("ctc_dist".into(), "-".into(), ctc.iter().map(|c| name_of(&c.p)).collect()),
    ];
    if ctc.iter().all(|c| c.described.is_some()) {
        rules.push(("describer".into(), "recipe's".into(), ctc.iter().map(|c| c.described.clone().unwrap()).collect()));
    }
    for c in &clss {
        {
            let (f, pc) = (c.name.clone(), &c.plain);
            let n = labels.len();
            rules.push(("cls".into(), f.clone(), pc.iter().map(|p| name_of(p)).collect()));
            rules.push(("mean".into(), f.clone(), (0..n).map(|i| name_of(&ctc[i].p.iter().zip(&pc[i]).map(|(a, b)| (a + b) / 2.0).collect::<Vec<_>>())).collect()));
            rules.push(("product".into(), f.clone(), (0..n).map(|i| name_of(&ctc[i].p.iter().zip(&pc[i]).map(|(a, b)| a * b).collect::<Vec<_>>())).collect()));
            // Sensitivity only (never the "best" rule: the weight would be chosen on the test folds):
            // p_ctc^a * p_cls^(1 - a).
            for a in [0.25, 0.75] {
                let lg = |v: f64| v.max(1e-300).ln();
                rules.push((
                    format!("(weighted a={a})"),
                    f.clone(),
                    (0..n).map(|i| name_of(&ctc[i].p.iter().zip(&pc[i]).map(|(p, q)| a * lg(*p) + (1.0 - a) * lg(*q)).collect::<Vec<_>>())).collect(),
                ));
            }
            if ctc.iter().any(|c| c.span.is_some()) {
                let sp = &c.on_span;
                rules.push(("cls_on_span".into(), f.clone(), sp.iter().map(|p| name_of(p)).collect()));
                rules.push(("mean_on_span".into(), f.clone(), (0..n).map(|i| name_of(&ctc[i].p.iter().zip(&sp[i]).map(|(a, b)| (a + b) / 2.0).collect::<Vec<_>>())).collect()));
            }
            rules.push((
                "ctc_unless_empty".into(),
                f,
                (0..n).map(|i| if ctc_pred[i] == "nothing" { name_of(&pc[i]) } else { ctc_pred[i].clone() }).collect(),
            ));
        }
    }
    let acc = |pred: &[String], f: &dyn Fn(&str) -> bool| {
        let sel: Vec<usize> = (0..labels.len()).filter(|&i| f(&labels[i])).collect();
        sel.iter().filter(|&&i| pred[i] == labels[i]).count() as f64 / sel.len().max(1) as f64
    };
    let multi = ctc.iter().filter(|c| c.blocks > 1).count();
    let covered: Vec<f64> = ctc
        .iter()
        .zip(&preps)
        .filter_map(|(c, s)| c.span.map(|(a, b)| (b - a) as f64 / s.num_frames() as f64))
        .collect();
    if !covered.is_empty() {
        println!(
            "network-alone programs: {multi} with several blocks; their span covers {:.2} of the clip on average",
            covered.iter().sum::<f64>() / covered.len() as f64
        );
    }
    println!(
        "\n{:<17} {:<22} {:>8} {:>8} {:>5} {:>5}   (empty ctc programs: {})",
        "rule",
        "classifier",
        "15 acts",
        "six",
        "+",
        "-",
        ctc_pred.iter().filter(|p| *p == "nothing").count()
    );
    let mut best = 0;
    let mut best_key = (0.0, 0.0);
    for (k, (rule, f, pred)) in rules.iter().enumerate() {
        let (a15, a6) = (acc(pred, &|_| true), acc(pred, &|c| shared.contains(&c)));
        let gained = (0..labels.len()).filter(|&i| pred[i] == labels[i] && ctc_pred[i] != labels[i]).count();
        let lost = (0..labels.len()).filter(|&i| pred[i] != labels[i] && ctc_pred[i] == labels[i]).count();
        println!("{rule:<17} {f:<22} {a15:>8.3} {a6:>8.3} {gained:>5} {lost:>5}");
        if (a15, a6) > best_key && !rule.starts_with('(') {
            (best, best_key) = (k, (a15, a6));
        }
    }
    let (rule, f, pred) = &rules[best];
    println!("\nper-class top-1 of the best rule ({rule}, {f}) beside ctc:");
    for c in &concepts {
        let n = labels.iter().filter(|l| *l == c).count();
        println!(
            "  {c:<16} {n:>4} clips  {:.3}  (ctc {:.3})",
            acc(pred, &|x| x == c),
            acc(&ctc_pred, &|x| x == c)
        );
    }
    let mut conf: std::collections::BTreeMap<(String, String), usize> = Default::default();
    for i in (0..labels.len()).filter(|&i| pred[i] != labels[i]) {
        *conf.entry((labels[i].clone(), pred[i].clone())).or_default() += 1;
    }
    let mut conf: Vec<_> = conf.into_iter().collect();
    conf.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    print!("its errors (true -> named: clips):");
    for ((t, p), n) in &conf {
        print!("  {t}->{p}: {n}");
    }
    let cls_pred = rules.iter().find(|r| r.0 == "cls" && &r.1 == f).map_or(ctc_pred.clone(), |r| r.2.clone());
    println!("\nits errors on the six exercises (clip: true / ctc / cls / {rule}):");
    for i in (0..labels.len()).filter(|&i| pred[i] != labels[i] && shared.contains(&labels[i].as_str())) {
        println!("  {}: {} / {} / {} / {}", ds.items[i].sequence.source.name, labels[i], ctc_pred[i], cls_pred[i], pred[i]);
    }
    println!("\n{:.0} s in all", t_start.elapsed().as_secs_f64());
}
