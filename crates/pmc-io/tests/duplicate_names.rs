//! A dataset whose sequence names repeat is refused with one line naming the file and the name
//! (a later step keyed by name, e.g. one output file per sequence, would silently merge them).

use std::path::{Path, PathBuf};

const HEADER: &str = "seq,name,offset,num_frames,type,count,cycles,cycle_types,transcript";

/// A RepCount-layout folder of `rows.len()` sequences of 2 frames each (13 joints), `rows` giving
/// each sequence's name.
fn repcount_dir(dir: &Path, names: &[&str]) -> PathBuf {
    let d = dir.join("rc");
    std::fs::create_dir_all(&d).unwrap();
    let frames = 2 * names.len();
    let kp: Vec<u16> = (0..frames * 13 * 2).map(|i| (i * 997 % 65536) as u16).collect();
    let mut buf = Vec::new();
    pmc_io::npy::write_u16(&mut buf, &[frames, 13, 2], &kp).unwrap();
    std::fs::write(d.join("keypoints_xy_u16.npy"), buf).unwrap();
    let mut index = format!("{HEADER}\n");
    for (k, n) in names.iter().enumerate() {
        index.push_str(&format!("{k},{n},{},2,squat,1,0-2,squat,squat x1\n", 2 * k));
    }
    std::fs::write(d.join("index.csv"), index).unwrap();
    d
}

#[test]
fn repcount_index_with_a_repeated_name_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let d = repcount_dir(tmp.path(), &["a.mp4", "b.mp4", "a.mp4"]);
    let e = pmc_io::read_repcount(&d).unwrap_err();
    let msg = e.to_string();
    assert_eq!(e.path, d.join("index.csv"), "{msg}");
    assert!(msg.contains("'a.mp4'") && msg.contains("line 4") && msg.contains("line 2"), "{msg}");
    assert!(!msg.contains('\n'), "{msg}");
    // The same through the front door.
    let e2 = pmc_io::read_input(&d, pmc_io::Format::Auto).unwrap_err().to_string();
    assert_eq!(e2, msg);
}

#[test]
fn repcount_index_with_distinct_names_reads() {
    let tmp = tempfile::tempdir().unwrap();
    let d = repcount_dir(tmp.path(), &["a.mp4", "b.mp4", "A.mp4"]);
    assert_eq!(pmc_io::read_repcount(&d).unwrap().len(), 3);
}

#[test]
fn deepmimic_folder_whose_clips_share_a_name_is_refused() {
    // `humanoid3d_walk_joints3d.txt` is a motion clip (humanoid3d_*.txt) whose name, with the
    // `_joints3d` suffix dropped, is that of `humanoid3d_walk.txt`.
    let clip = std::fs::read(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/humanoid3d_walk_excerpt.txt")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("humanoid3d_walk.txt"), &clip).unwrap();
    std::fs::write(tmp.path().join("humanoid3d_walk_joints3d.txt"), &clip).unwrap();
    let e = pmc_io::read_deepmimic_dir(tmp.path(), &pmc_io::Camera::default()).unwrap_err();
    let msg = e.to_string();
    assert!(e.path.starts_with(tmp.path()), "{msg}");
    assert!(msg.contains("'humanoid3d_walk'") && msg.contains("humanoid3d_walk.txt"), "{msg}");
    assert!(!msg.contains('\n'), "{msg}");
}
