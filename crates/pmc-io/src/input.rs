//! Format detection and the one entry point every command uses to read its input, plus the
//! extension-driven writer.

use crate::deepmimic::Camera;
use crate::{util, Error, Result};
use pmc_motion::{CoordSpace, Dataset, Item, Layout, Sequence};
use std::path::{Path, PathBuf};

/// Input formats. `Auto` detects from the path and content.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Auto,
    /// MediaPipe BlazePose JSON (`frames[].image_px`).
    Mediapipe,
    /// A folder of OpenPose `*_keypoints.json` frames (or one such file).
    Openpose,
    /// AlphaPose result JSON (a list of detections).
    Alphapose,
    /// COCO keypoint annotations (`images`, `annotations`).
    Coco,
    /// CSV `frame,joint,x,y[,confidence]`.
    Csv,
    /// NPY `T x J x 2|3`.
    Npy,
    /// The project's sequence JSON (`"format": "pmc-sequence"`).
    Pmc,
    /// A RepCount-layout dataset directory.
    Repcount,
    /// A DeepMimic clip (motion `.txt` or `_joints3d.json`) or a folder of them, projected by a camera.
    Deepmimic,
    /// A Penn Action annotation file (`NNNN.mat`, MATLAB 5) or a folder of them (`labels/*.mat`).
    Pennaction,
}

impl Format {
    pub const NAMES: &'static [&'static str] =
        &["auto", "mediapipe", "openpose", "alphapose", "coco", "csv", "npy", "pmc", "repcount", "deepmimic", "pennaction"];

    pub fn from_name(s: &str) -> Option<Format> {
        Some(match s.to_ascii_lowercase().as_str() {
            "auto" => Format::Auto,
            "mediapipe" | "blazepose" => Format::Mediapipe,
            "openpose" => Format::Openpose,
            "alphapose" => Format::Alphapose,
            "coco" => Format::Coco,
            "csv" => Format::Csv,
            "npy" => Format::Npy,
            "pmc" | "sequence" | "pmc-sequence" => Format::Pmc,
            "repcount" => Format::Repcount,
            "deepmimic" => Format::Deepmimic,
            "pennaction" | "penn" | "penn_action" => Format::Pennaction,
            _ => return None,
        })
    }

    /// The canonical name (as in [`Format::NAMES`]).
    pub fn name(self) -> &'static str {
        match self {
            Format::Auto => "auto",
            Format::Mediapipe => "mediapipe",
            Format::Openpose => "openpose",
            Format::Alphapose => "alphapose",
            Format::Coco => "coco",
            Format::Csv => "csv",
            Format::Npy => "npy",
            Format::Pmc => "pmc",
            Format::Repcount => "repcount",
            Format::Deepmimic => "deepmimic",
            Format::Pennaction => "pennaction",
        }
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Options for readers that need more than a path.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadOptions {
    /// The camera that projects DeepMimic clips to 2D.
    pub camera: Camera,
    /// The layout of CSV / NPY input (None: inferred from joint names or count).
    pub layout: Option<Layout>,
    /// The coordinate space of NPY input (None: unit if all coordinates lie in [0, 1], else pixels).
    pub space: Option<CoordSpace>,
}

/// Reads any supported input as a dataset (a single sequence is a dataset of one, unlabelled).
pub fn read_input(path: &Path, format: Format) -> Result<Dataset> {
    read_input_with(path, format, &ReadOptions::default())
}

/// [`read_input`] with reader options (camera for DeepMimic, layout / space for CSV and NPY).
pub fn read_input_with(path: &Path, format: Format, opts: &ReadOptions) -> Result<Dataset> {
    if !path.exists() {
        return Err(Error::new(path, "no such file or directory"));
    }
    let format = if format == Format::Auto { detect_format(path)? } else { format };
    let one = |s: Sequence| Ok(Dataset::from(s));
    match format {
        Format::Auto => Err(Error::new(path, "unrecognised input format (use --format to name it)")),
        Format::Repcount => crate::read_repcount(path),
        Format::Openpose => one(crate::read_openpose(path)?),
        Format::Deepmimic if path.is_dir() => crate::read_deepmimic_dir(path, &opts.camera),
        Format::Deepmimic => one(crate::read_deepmimic(path, &opts.camera)?),
        Format::Pennaction if path.is_dir() => crate::read_pennaction_dir(path),
        Format::Pennaction => one(crate::read_pennaction(path)?),
        _ if path.is_dir() => Err(Error::new(path, format!("is a directory, but {format} input is a file"))),
        Format::Mediapipe => one(crate::read_mediapipe_json(path)?),
        Format::Alphapose => one(crate::read_alphapose(path)?),
        Format::Coco => one(crate::read_coco(path)?),
        Format::Csv => one(crate::read_csv_with(path, opts.layout)?),
        Format::Npy => one(crate::read_npy_sequence_with(path, opts.layout, opts.space)?),
        Format::Pmc => Ok(Dataset { items: vec![crate::read_sequence_json(path)?] }),
    }
}

/// Detects the format of a path from its extension, its content (JSON keys) or a folder's files.
pub fn detect_format(path: &Path) -> Result<Format> {
    if path.is_dir() {
        if crate::is_repcount_dir(path) {
            return Ok(Format::Repcount);
        }
        if !crate::openpose::frame_files(path)?.is_empty() {
            return Ok(Format::Openpose);
        }
        if !crate::deepmimic::clip_files(path).is_empty() {
            return Ok(Format::Deepmimic);
        }
        if crate::is_pennaction_dir(path) {
            return Ok(Format::Pennaction);
        }
        return Err(Error::new(
            path,
            "directory holds no recognised frames (no RepCount index, OpenPose *_keypoints.json, DeepMimic clips or Penn Action .mat files)",
        ));
    }
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
    match ext.as_str() {
        "npy" => return Ok(Format::Npy),
        "csv" => return Ok(Format::Csv),
        "mat" => return Ok(Format::Pennaction),
        _ => {}
    }
    let bytes = util::read_bytes(path)?;
    let head = bytes.iter().find(|b| !b.is_ascii_whitespace()).copied();
    if bytes.starts_with(b"\x93NUMPY") {
        return Ok(Format::Npy);
    }
    if crate::pennaction::looks_like(&bytes) {
        return Ok(Format::Pennaction);
    }
    if !matches!(head, Some(b'{') | Some(b'[')) {
        if ext == "json" || ext == "txt" {
            return Err(Error::new(path, if head.is_none() { "empty file" } else { "malformed JSON (does not start with { or [)" }));
        }
        return Err(Error::new(path, "unrecognised input format (use --format to name it)"));
    }
    let v = util::parse_json_bytes(&bytes).map_err(|m| Error::new(path, m))?;
    detect_json(&v).ok_or_else(|| {
        Error::new(path, "JSON of no known keypoint format (use --format to name it)")
    })
}

fn detect_json(v: &serde_json::Value) -> Option<Format> {
    if crate::seqjson::looks_like(v) {
        Some(Format::Pmc)
    } else if crate::mediapipe::looks_like(v) {
        Some(Format::Mediapipe)
    } else if crate::coco::looks_like(v) {
        Some(Format::Coco)
    } else if crate::alphapose::looks_like(v) {
        Some(Format::Alphapose)
    } else if crate::openpose::looks_like(v) {
        Some(Format::Openpose)
    } else if crate::deepmimic::looks_like_motion(v) || crate::deepmimic::looks_like_joints3d(v) {
        Some(Format::Deepmimic)
    } else {
        None
    }
}

/// Output file kinds of [`write_output`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// pmc sequence JSON (`.json`).
    Json,
    /// CSV `frame,joint,x,y,confidence` (`.csv`).
    Csv,
    /// float32 `T x J x 2` canonical NPY (`.npy`).
    Npy,
}

impl OutputKind {
    /// The extensions of the sequence files pmc writes.
    pub const EXTENSIONS: &'static [&'static str] = &["json", "csv", "npy"];

    /// The kind for a path's extension.
    pub fn from_path(path: &Path) -> Option<OutputKind> {
        Self::from_extension(path.extension()?.to_str()?)
    }

    /// The kind for a path's extension, or the error naming the path and the known extensions.
    pub fn of(path: &Path) -> Result<OutputKind> {
        Self::from_path(path).ok_or_else(|| Error::new(path, "unknown output extension (use .json, .csv or .npy)"))
    }
    pub fn from_extension(ext: &str) -> Option<OutputKind> {
        match ext.to_ascii_lowercase().as_str() {
            "json" => Some(OutputKind::Json),
            "csv" => Some(OutputKind::Csv),
            "npy" => Some(OutputKind::Npy),
            _ => None,
        }
    }
    pub fn extension(self) -> &'static str {
        match self {
            OutputKind::Json => "json",
            OutputKind::Csv => "csv",
            OutputKind::Npy => "npy",
        }
    }
}

/// Writes a sequence, choosing the format by extension: `.json` (pmc sequence JSON), `.csv` or
/// `.npy` (float32 canonical). Atomic: a failure leaves no half-written file.
pub fn write_output(seq: &Sequence, path: &Path) -> Result<()> {
    write_output_as(seq, OutputKind::of(path)?, path)
}

/// Writes a sequence as `kind`, whatever the extension of `path` (a temporary of an
/// [`OutputPlan`](crate::OutputPlan)).
pub fn write_output_as(seq: &Sequence, kind: OutputKind, path: &Path) -> Result<()> {
    match kind {
        OutputKind::Json => crate::write_sequence_json(seq, path),
        OutputKind::Csv => crate::write_csv(seq, path),
        OutputKind::Npy => crate::write_npy(seq, path),
    }
}

/// Writes an item as `kind`: JSON keeps its labels, CSV and NPY hold the sequence only.
pub fn write_item_as(item: &Item, kind: OutputKind, path: &Path) -> Result<()> {
    match kind {
        OutputKind::Json => crate::seqjson::write_item_json(item, path),
        _ => write_output_as(&item.sequence, kind, path),
    }
}

/// Writes one file per sequence of a dataset into `dir` (created if needed), named after each
/// sequence (made unique and file-system safe). JSON output keeps the labels. Returns the paths.
pub fn write_dataset_files(ds: &Dataset, dir: &Path, kind: OutputKind) -> Result<Vec<PathBuf>> {
    if ds.is_empty() {
        return Err(Error::new(dir, "refusing to write an empty dataset"));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::new(dir, format!("cannot create directory: {e}")))?;
    let mut used = std::collections::HashSet::new();
    let mut out = Vec::with_capacity(ds.len());
    for (k, Item { sequence, labels }) in ds.items.iter().enumerate() {
        let base = safe_name(&sequence.source.name, k);
        let mut name = base.clone();
        let mut n = 1;
        while !used.insert(name.clone()) {
            n += 1;
            name = format!("{base}_{n}");
        }
        let p = dir.join(format!("{name}.{}", kind.extension()));
        match kind {
            OutputKind::Json => crate::seqjson::write_item_json(&Item { sequence: sequence.clone(), labels: labels.clone() }, &p)?,
            _ => write_output(sequence, &p)?,
        }
        out.push(p);
    }
    Ok(out)
}

fn safe_name(name: &str, k: usize) -> String {
    let stem = name.rsplit_once('.').filter(|(a, b)| !a.is_empty() && b.len() <= 4).map(|(a, _)| a).unwrap_or(name);
    let s: String = stem
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
        .take(100)
        .collect();
    if s.is_empty() || s.chars().all(|c| c == '_') {
        format!("seq{k:04}")
    } else {
        s
    }
}
