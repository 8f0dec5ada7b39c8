//! `pmc convert`: read any supported input, write pmc sequence JSON, CSV, NPY or a RepCount dataset.

use super::common::{self, CameraArgs};
use anyhow::{anyhow, bail, Context, Result};
use pmc_io::{Format, OutputKind, ReadOptions};
use pmc_motion::{Dataset, Item, Layout};
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Output:\n  OUT ending in .json (pmc sequence JSON), .csv (frame,joint,x,y,confidence) or .npy\n  \
(float32 T x J x 2, canonical coordinates) is one file and needs a single-sequence input.\n  \
Any other OUT is a directory: one file per sequence (--to json|csv|npy), or a RepCount-layout\n  \
dataset (--to repcount, per-frame normalised as RepCount is).\n\n\
Examples:\n  \
pmc convert ../shared/data/sports2d_demo/reference_keypoints_mediapipe_box_person.json -o box.json\n  \
pmc convert openpose_out/ -o run.csv --to-layout common13\n  \
pmc convert ../shared/data/deepmimic/motions/humanoid3d_walk.txt -o walk.npy --camera ortho --azimuth 90\n  \
pmc convert ../shared/data/deepmimic/motions -o deepmimic_rc --to repcount --to-layout common13\n  \
pmc convert ../shared/data/repcount_dev -o rc_json/ --to json")]
pub struct Args {
    /// A keypoint file, a folder of per-frame files, or a dataset directory.
    pub input: PathBuf,
    /// Output file (.json, .csv, .npy) or directory.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Input format (auto detects it from the path and content).
    #[arg(long, default_value = "auto", value_parser = common::parse_format)]
    pub format: Format,
    /// Layout of CSV / NPY input when it cannot be inferred (default: from joint names or count).
    #[arg(long, value_parser = common::parse_layout)]
    pub input_layout: Option<Layout>,
    /// Re-express every sequence in this layout (through shared joint names).
    #[arg(long, value_parser = common::parse_layout)]
    pub to_layout: Option<Layout>,
    /// Map sequences to the canonical 512 x 512 frame before writing (.npy output always is).
    #[arg(long)]
    pub canonical: bool,
    /// What to write into an output directory: json, csv, npy or repcount.
    #[arg(long, default_value = "json")]
    pub to: String,
    #[command(flatten)]
    pub camera: CameraArgs,
}

pub fn run(a: Args) -> Result<()> {
    let opts = ReadOptions { camera: a.camera.camera()?, layout: a.input_layout, space: None };
    let file_output = pmc_io::is_file_output(&a.output, OutputKind::EXTENSIONS)?;
    let to_repcount = a.to.eq_ignore_ascii_case("repcount");
    let plan = pmc_io::OutputPlan::new().input(&a.input);
    let out = if file_output {
        plan.file(&a.output, OutputKind::EXTENSIONS)
    } else if to_repcount {
        plan.dir(&a.output, pmc_io::REPCOUNT_DIR)
    } else {
        plan.dir(&a.output, pmc_io::SEQUENCE_FILES_DIR)
    }
    .prepare()?;
    let tmp = out.temp(&a.output).to_path_buf();
    let mut ds = common::read_with(&a.input, a.format, &opts)?;
    for (k, item) in ds.items.iter_mut().enumerate() {
        let name = item.sequence.source.name.clone();
        if let Some(l) = a.to_layout {
            item.sequence = item.sequence.to_layout(l).with_context(|| format!("sequence {k} ({name})"))?;
        }
        if a.canonical {
            item.sequence = pmc_motion::to_canonical(&item.sequence)
                .with_context(|| format!("sequence {k} ({name}): cannot map to the canonical frame"))?
                .0;
        }
    }
    let frames = ds.total_frames();
    if let Some(kind) = OutputKind::from_path(&a.output).filter(|_| file_output) {
        if ds.len() != 1 {
            bail!(
                "{}: {} holds {} sequences; give a directory as -o (one file per sequence)",
                a.output.display(),
                a.input.display(),
                ds.len()
            );
        }
        let sequence = &ds.items[0].sequence;
        pmc_io::write_item_as(&ds.items[0], kind, &tmp).map_err(|e| anyhow!(out.message(e)))?;
        out.commit()?;
        println!("wrote {} ({} frames, {})", a.output.display(), frames, sequence.layout().describe());
        return Ok(());
    }
    match a.to.to_ascii_lowercase().as_str() {
        "repcount" => {
            if a.canonical {
                bail!("--canonical cannot be combined with --to repcount (RepCount stores per-frame normalised coordinates)");
            }
            let layouts: std::collections::BTreeSet<&str> = ds.items.iter().map(|i| i.sequence.layout().name()).collect();
            if layouts.len() > 1 {
                bail!("sequences have different layouts ({}); use --to-layout", layouts.into_iter().collect::<Vec<_>>().join(", "));
            }
            let norm = Dataset {
                items: ds
                    .items
                    .iter()
                    .map(|i| Item { sequence: pmc_motion::preprocess::per_frame_normalise(&i.sequence), labels: i.labels.clone() })
                    .collect(),
            };
            pmc_io::write_repcount(&norm, &tmp).map_err(|e| anyhow!(out.message(e)))?;
            out.commit()?;
            println!("wrote RepCount dataset {} ({} sequences, {} frames)", a.output.display(), ds.len(), frames);
        }
        ext => {
            let kind = OutputKind::from_extension(ext)
                .ok_or_else(|| anyhow!("--to '{ext}': expected json, csv, npy or repcount"))?;
            let files = pmc_io::write_dataset_files(&ds, &tmp, kind).map_err(|e| anyhow!(out.message(e)))?;
            out.commit()?;
            println!("wrote {} {} files to {} ({} frames)", files.len(), kind.extension(), a.output.display(), frames);
        }
    }
    Ok(())
}
