//! Fits the open vocabulary of the recipe (and with `classifier` the span classifier too: `pmc
//! train` fits both) on a labelled dataset and attaches it to an existing model, network
//! untouched: how the bundled model got its vocabulary (models/default/PROVENANCE.md).
//! `cargo run --release -p pmc-describe --example attach_naming -- MODEL_DIR DATASET OUT_DIR [classifier]`

use pmc_describe::recipe::{fit_classifier, fit_vocabulary, RecipeParams};
use pmc_describe::{features, Model};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (model_dir, data, out, with_classifier) = match args.as_slice() {
        [m, d, o] => (m, d, o, false),
        [m, d, o, c] if c == "classifier" => (m, d, o, true),
        _ => return Err("usage: attach_naming MODEL_DIR DATASET OUT_DIR [classifier]".into()),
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
    let p = RecipeParams { classifier: with_classifier, ..RecipeParams::default() };
    let t0 = std::time::Instant::now();
    let mut model = model;
    if with_classifier {
        model = model.with_classifier(fit_classifier(&videos, &p, &concepts)?)?;
    }
    model = model.with_vocabulary(fit_vocabulary(&videos, &p, &concepts)?)?;
    let what = if with_classifier { "span classifier and open vocabulary" } else { "open vocabulary" };
    model.config.notes.insert("naming".into(), serde_json::json!(format!("{what} fitted on {} videos of {data} (examples/attach_naming.rs)", videos.len())));
    model.save_dir(std::path::Path::new(out))?;
    eprintln!("fitted on {} videos in {:.1} s -> {out}", videos.len(), t0.elapsed().as_secs_f64());
    Ok(())
}
