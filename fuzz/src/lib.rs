//! Helpers shared by the fuzz targets: a per-process scratch directory for readers that take a
//! path, the container layouts of multi-file inputs, and the error-shape check.
//!
//! Multi-file inputs (one fuzz input, several files):
//! * RepCount: `u32 LE n | n bytes index.csv | u32 LE m | m bytes keypoints_xy_u16.npy | rest`,
//!   where a non-empty rest is `detected_u8.npy` (an empty rest: no detected file).
//! * OpenPose folder: frames separated by the byte 0x1E, written as `clip_{k:012}_keypoints.json`.
//! * Model: `u32 LE n | n bytes config.json | rest = model.safetensors`.
//!
//! Lengths that run past the end are clamped, so every byte string is a valid container.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The scratch directory of this process (tmpfs where there is one), created once.
pub fn scratch_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = if Path::new("/dev/shm").is_dir() { PathBuf::from("/dev/shm") } else { std::env::temp_dir() };
        let d = base.join(format!("pmc-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("scratch directory");
        d
    })
}

/// A fresh empty sub-directory of the scratch directory (removed and recreated each call).
pub fn fresh_dir(name: &str) -> PathBuf {
    let d = scratch_dir().join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch sub-directory");
    d
}

/// Writes `bytes` to `name` in the scratch directory and returns the path.
pub fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let p = scratch_dir().join(name);
    std::fs::write(&p, bytes).expect("scratch file");
    p
}

/// The invariant every pmc-io error keeps: it names a path under `root` and is one line.
pub fn check_io<T>(res: &pmc_io::Result<T>, root: &Path) {
    if let Err(e) = res {
        let msg = e.to_string();
        assert!(e.path.starts_with(root), "error names {} not a path under {}: {msg}", e.path.display(), root.display());
        assert!(!msg.contains('\n'), "multi-line error: {msg:?}");
    }
}

/// One length-prefixed part and the rest (the length clamped to what is there).
pub fn take_part(data: &[u8]) -> (&[u8], &[u8]) {
    if data.len() < 4 {
        return (data, &[]);
    }
    let n = u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize;
    let rest = &data[4..];
    let n = n.min(rest.len());
    rest.split_at(n)
}

/// Packs parts as [`take_part`] reads them (the last part unprefixed).
pub fn pack(parts: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::new();
    for (k, p) in parts.iter().enumerate() {
        if k + 1 < parts.len() {
            out.extend_from_slice(&(p.len() as u32).to_le_bytes());
        }
        out.extend_from_slice(p);
    }
    out
}

/// Writes a RepCount container into a fresh folder and returns it.
pub fn write_repcount(data: &[u8]) -> PathBuf {
    let (index, rest) = take_part(data);
    let (kp, det) = take_part(rest);
    let d = fresh_dir("repcount");
    std::fs::write(d.join("index.csv"), index).expect("index");
    std::fs::write(d.join("keypoints_xy_u16.npy"), kp).expect("keypoints");
    if !det.is_empty() {
        std::fs::write(d.join("detected_u8.npy"), det).expect("detected");
    }
    d
}

/// Writes an OpenPose container (frames split on 0x1E) into a fresh folder and returns it.
pub fn write_openpose(data: &[u8]) -> PathBuf {
    let d = fresh_dir("openpose");
    for (k, frame) in data.split(|&b| b == 0x1e).take(64).enumerate() {
        std::fs::write(d.join(format!("clip_{k:012}_keypoints.json")), frame).expect("frame");
    }
    d
}

/// The concept names of the bundled library (the `known` list of the program parsers).
pub fn known_concepts() -> &'static [String] {
    static NAMES: OnceLock<Vec<String>> = OnceLock::new();
    NAMES.get_or_init(|| {
        pmc_concepts::ConceptLibrary::from_json(include_str!("../../models/default/concepts.json"))
            .expect("bundled library")
            .names()
    })
}
