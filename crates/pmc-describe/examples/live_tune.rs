//! The live describer's quick-reading settings against the offline path on RepCount-layout
//! datasets (docs/results.md, "Live description"):
//!
//! `cargo run --release -p pmc-describe --example live_tune -- STEP_S LOOKBACK_S GUARD_S DATASET...`
use pmc_describe::live::{evaluate, LiveParams};
use pmc_describe::{Describer, Model};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        return Err("usage: live_tune STEP_S LOOKBACK_S GUARD_S DATASET...".into());
    }
    let p = LiveParams { step_s: args[0].parse()?, lookback_s: args[1].parse()?, guard_s: args[2].parse()?, ..LiveParams::default() };
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let model = Model::load_dir(&root.join("models/default"))?;
    let d = Describer::new(&model);
    for dir in &args[3..] {
        let ds = pmc_io::read_repcount(std::path::Path::new(dir))?;
        let r = evaluate(&d, p, &ds.items, &mut |_, _| {})?;
        println!("{dir} {p:?}\n{}", serde_json::to_string_pretty(&r)?);
        println!("x realtime {:.1}", r.stream_s / r.live_s);
    }
    Ok(())
}
