//! Readers and writers for keypoint sequences and labelled datasets.
//!
//! Every reader returns [`Error`]s that name the file and the problem in one line; nothing here
//! panics on bad input, and writers write to a temporary file and rename it into place.
//!
//! Architecture invariant: depends only on `pmc-motion`; knows nothing of primitives or models.

pub mod alphapose;
pub mod coco;
pub mod csv;
pub mod deepmimic;
mod error;
mod input;
pub mod mediapipe;
pub mod npy;
pub mod npyseq;
pub mod openpose;
pub mod output;
pub mod pennaction;
pub mod repcount;
pub mod seqjson;
pub mod stream;
mod util;

pub use alphapose::read_alphapose;
pub use coco::read_coco;
pub use csv::{read_csv, read_csv_with, write_csv};
pub use deepmimic::{
    forward_kinematics, project, read_deepmimic, read_deepmimic_dir, read_deepmimic_joints3d_3d,
    read_deepmimic_motion_3d, Camera, Motion3d, Projection,
};
pub use error::{Error, Result};
pub use input::{
    detect_format, read_input, read_input_with, write_dataset_files, write_item_as, write_output, write_output_as, Format, OutputKind,
    ReadOptions,
};
pub use mediapipe::read_mediapipe_json;
pub use npyseq::{read_npy_sequence, read_npy_sequence_with, write_npy};
pub use openpose::read_openpose;
pub use pennaction::{is_pennaction_dir, read_pennaction, read_pennaction_dir};
pub use output::{is_file_output, is_own_temp, DirKind, OutputPlan, Outputs, MODEL_DIR, REPCOUNT_DIR, SEQUENCE_FILES_DIR};
pub use repcount::{is_repcount_dir, read_repcount, write_repcount};
pub use seqjson::{read_sequence_json, sequence_json_string, write_item_json, write_sequence_json};
pub use stream::{StreamFrame, StreamItem, StreamReader};

use std::path::Path;

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// failure never leaves a half-written output. A `path` that is already a temporary of this
/// process ([`is_own_temp`], handed out by an [`OutputPlan`]) is written in place.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    if is_own_temp(path) {
        let res = std::fs::File::create(path).and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_all()
        });
        return res.map_err(|e| Error::new(path, format!("cannot write: {e}")));
    }
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| Error::new(path, "not a file path"))?;
    let tmp = dir.join(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id()));
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::new(path, format!("cannot write: {e}")));
    }
    Ok(())
}
