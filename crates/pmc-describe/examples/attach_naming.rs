//! Fits the span classifier and the open vocabulary of the recipe (`pmc train` fits both) on a
//! labelled dataset and attaches them to an existing model, network untouched: how the bundled
//! model got its own (models/default/PROVENANCE.md).
//! `cargo run --release -p pmc-describe --example attach_naming -- MODEL_DIR DATASET OUT_DIR`

use pmc_describe::recipe::{fit_classifier, fit_vocabulary, RecipeParams};
use pmc_describe::{features, Model};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [model_dir, data, out] = args.as_slice() else {
        return Err("usage: attach_naming MODEL_DIR DATASET OUT_DIR".into());
    };
    let model = Model::load_dir(std::path::Path::new(model_dir))?;
    let ds = pmc_io::read_input(std::path::Path::new(data), pmc_io::Format::Auto)?;
    let mut videos = Vec::new();
    for it in &ds.items {
        let Some(l) = &it.labels else { continue };
        if l.cycle_types.is_empty() {
            continue;
        }
        match features::prepare(&it.sequence) {
            Ok(s) => videos.push((s, l.clone())),
            Err(e) => eprintln!("skipping {}: {e}", it.sequence.source.name),
        }
    }
    let concepts = model.config.concepts.clone();
    let p = RecipeParams::default();
    let t0 = std::time::Instant::now();
    let mut model = model.with_classifier(fit_classifier(&videos, &p, &concepts)?)?;
    model = model.with_vocabulary(fit_vocabulary(&videos, &p, &concepts)?)?;
    model.config.notes.insert("naming".into(), serde_json::json!(format!("span classifier and open vocabulary fitted on {} videos of {data} (examples/attach_naming.rs)", videos.len())));
    model.save_dir(std::path::Path::new(out))?;
    eprintln!("fitted on {} videos in {:.1} s -> {out}", videos.len(), t0.elapsed().as_secs_f64());
    Ok(())
}
