//! Cross-validation driver for experiments without the CLI:
//! `cargo run --release -p pmc-describe --example cv -- DATASET [key=value ...] > report.json`
//! keys: folds, ws, hidden, context (conv|attention), units (primitives|frames|fixed:N), k,
//! rounds, epochs, patience, lr, wd, dropout, noise, crops, mixes, stretches (a/b/c), mirror (0|1),
//! baselines (0|1), seed, eval_mixes, ensemble, phase (0|1), phase_hidden, phase_epochs, phase_ratios (a/b: extra variants).

use pmc_describe::cv::{cross_validate, table, CvOptions};
use pmc_describe::model::{Context, InputKind};
use pmc_describe::recipe::RecipeParams;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ds = pmc_io::read_input(std::path::Path::new(&args[0]), pmc_io::Format::Auto).expect("dataset");
    let mut videos = Vec::new();
    for it in &ds.items {
        let Some(l) = &it.labels else { continue };
        if l.cycle_types.is_empty() {
            continue;
        }
        if let Ok(s) = pmc_describe::features::prepare(&it.sequence) {
            videos.push((s, l.clone()));
        }
    }
    let mut concepts: Vec<String> = videos.iter().flat_map(|(_, l)| l.cycle_types.iter().cloned()).collect();
    concepts.sort();
    concepts.dedup();
    let mut p = RecipeParams::default();
    p.train.dropout = 0.2;
    p.train.weight_decay = 0.05;
    p.train.feature_noise = 0.05;
    p.train.max_epochs = 40;
    p.train.patience = 10;
    p.train.max_epochs = 60;
    p.train.select_by_ned = true;
    let mut o = CvOptions { folds: 5, eval_mixes: 20, baselines: false, raw_frames: true, seed: 0, verbose: false, refine_variants: Vec::new(), extra: None };
    for kv in &args[1..] {
        let (k, v) = kv.split_once('=').expect("key=value");
        match k {
            "folds" => o.folds = v.parse().unwrap(),
            "eval_mixes" => o.eval_mixes = v.parse().unwrap(),
            "baselines" => o.baselines = v == "1",
            "verbose" => o.verbose = v == "1",
            "raw_frames" => o.raw_frames = v == "1",
            "ned" => p.train.select_by_ned = v == "1",
            "ws" => p.ws = v.parse().unwrap(),
            "hidden" => p.hidden = v.parse().unwrap(),
            "context" => p.context = if v == "attention" { Context::Attention } else { Context::Conv },
            "units" => {
                p.input = match v {
                    "primitives" => InputKind::Primitives,
                    "frames" => InputKind::Frames,
                    _ => InputKind::Fixed(v.trim_start_matches("fixed:").parse().unwrap()),
                }
            }
            "k" => p.singles_per_concept = Some(v.parse().unwrap()),
            "rounds" => p.self_train_rounds = v.parse().unwrap(),
            "epochs" => p.train.max_epochs = v.parse().unwrap(),
            "patience" => p.train.patience = v.parse().unwrap(),
            "lr" => p.train.lr = v.parse().unwrap(),
            "wd" => p.train.weight_decay = v.parse().unwrap(),
            "dropout" => p.train.dropout = v.parse().unwrap(),
            "noise" => p.train.feature_noise = v.parse().unwrap(),
            "crops" => p.augment.crops_per_video = v.parse().unwrap(),
            "mixes" => p.augment.mixes = v.parse().unwrap(),
            "stretches" => p.augment.stretches = v.split('/').map(|x| x.parse().unwrap()).collect(),
            "mirror" => p.augment.mirror = v == "1",
            "seed" => p.seed = v.parse().unwrap(),
            "ensemble" => p.ensemble = v.parse().unwrap(),
            "phase" => if v == "0" { p.phase = None },
            "phase_ratios" => {
                for r in v.split('/') {
                    let rp = pmc_describe::refine::RefineParams { phase_min_ratio: r.parse().unwrap(), ..Default::default() };
                    o.refine_variants.push((format!("phase_ratio_{r}"), rp.clone()));
                    let rt = pmc_describe::refine::RefineParams { phase_whole_sequence: false, ..rp };
                    o.refine_variants.push((format!("phase_ratio_{r}_territory"), rt));
                }
            }
            "phase_hidden" => if let Some(c) = p.phase.as_mut() { c.hidden = v.parse().unwrap() },
            "phase_epochs" => if let Some(c) = p.phase.as_mut() { c.epochs = v.parse().unwrap() },
            _ => panic!("unknown key {k}"),
        }
    }
    p.train.seed = p.seed;
    o.seed = p.seed;
    let r = cross_validate(&videos, &concepts, &p, &o, &mut |s| eprintln!("{s}")).expect("cv");
    eprint!("{}", table(&r));
    if let Some(m) = r["model"]["mixes"].as_object() {
        eprintln!("mix seqacc_per_concept {}", serde_json::to_string(&m["seqacc_per_concept"]).unwrap());
    }
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
}
