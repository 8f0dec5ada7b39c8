//! Property tests: arbitrary bytes and mutated valid files never panic any reader, and every
//! failure is an error naming the file it came from.

use pmc_io::{read_input, Camera, Format};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn fx(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

/// (format, file name to write, a valid fixture to mutate)
const CASES: &[(Format, &str, &str)] = &[
    (Format::Mediapipe, "m.json", "mediapipe_gap.json"),
    (Format::Alphapose, "a.json", "alphapose_coco.json"),
    (Format::Coco, "c.json", "coco.json"),
    (Format::Csv, "k.csv", "names_common13.csv"),
    (Format::Pmc, "s.json", "sequence_common13.json"),
    (Format::Deepmimic, "humanoid3d_x.txt", "humanoid3d_walk_excerpt.txt"),
    (Format::Deepmimic, "x_joints3d.json", "humanoid3d_walk_excerpt_joints3d.json"),
];

fn check(_path: &Path, res: pmc_io::Result<pmc_motion::Dataset>, root: &Path) -> Result<(), TestCaseError> {
    if let Err(e) = res {
        prop_assert!(e.path.starts_with(root), "error names {} not {}", e.path.display(), root.display());
        let msg = e.to_string();
        prop_assert!(msg.starts_with(&root.display().to_string()), "{}", msg);
        prop_assert!(!msg.contains('\n'), "multi-line: {}", msg);
    }
    Ok(())
}

fn mutate(mut b: Vec<u8>, muts: &[(usize, u8, u8)], cut: Option<usize>) -> Vec<u8> {
    for &(pos, kind, val) in muts {
        if b.is_empty() {
            b.push(val);
            continue;
        }
        let i = pos % b.len();
        match kind % 4 {
            0 => b[i] = val,
            1 => b.insert(i, val),
            2 => {
                b.remove(i);
            }
            _ => {
                // Replace a byte with a JSON-significant one.
                b[i] = *b"{}[],:\"0-.e9 n\n".get(val as usize % 15).unwrap_or(&b'0');
            }
        }
    }
    if let Some(c) = cut {
        let n = b.len();
        b.truncate(c % (n + 1));
    }
    b
}

fn run_file(bytes: &[u8], case: usize, fmt_auto: bool) -> Result<(), TestCaseError> {
    let (format, name, _) = CASES[case];
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    check(&p, read_input(&p, if fmt_auto { Format::Auto } else { format }), &p)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400), case in 0..CASES.len(), auto in any::<bool>()) {
        run_file(&bytes, case, auto)?;
    }

    #[test]
    fn mutated_valid_files_never_panic(
        case in 0..CASES.len(),
        muts in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 0..6),
        cut in proptest::option::of(any::<usize>()),
        auto in any::<bool>(),
    ) {
        let valid = std::fs::read(fx(CASES[case].2)).unwrap();
        run_file(&mutate(valid, &muts, cut), case, auto)?;
    }

    #[test]
    fn openpose_folders_with_mutated_frames_never_panic(
        muts in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 0..6),
        cut in proptest::option::of(any::<usize>()),
        junk in proptest::collection::vec(any::<u8>(), 0..200),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let src = fx("openpose_body25");
        for (k, e) in std::fs::read_dir(&src).unwrap().enumerate() {
            let e = e.unwrap();
            let b = std::fs::read(e.path()).unwrap();
            let b = if k == 0 { mutate(b, &muts, cut) } else { b };
            std::fs::write(dir.path().join(e.file_name()), b).unwrap();
        }
        std::fs::write(dir.path().join("zz_000099_keypoints.json"), &junk).unwrap();
        check(dir.path(), read_input(dir.path(), Format::Auto), dir.path())?;
        check(dir.path(), read_input(dir.path(), Format::Openpose), dir.path())?;
    }

    #[test]
    fn npy_bytes_and_mutations_never_panic(
        t in 0usize..4, j in prop::sample::select(vec![13usize, 17, 20, 33]), c in 1usize..4,
        vals in proptest::collection::vec(prop::num::f64::ANY, 0..300),
        muts in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 0..4),
        cut in proptest::option::of(any::<usize>()),
    ) {
        let mut data: Vec<f32> = vals.iter().map(|&v| v as f32).collect();
        data.resize(t * j * c, 1.0);
        let mut buf = Vec::new();
        pmc_io::npy::write_f32(&mut buf, &[t, j, c], &data).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.npy");
        std::fs::write(&p, mutate(buf, &muts, cut)).unwrap();
        check(&p, read_input(&p, Format::Auto), &p)?;
        check(&p, read_input(&p, Format::Npy), &p)?;
    }

    #[test]
    fn any_camera_projects_or_errors(az in prop::num::f64::ANY, el in -100.0f64..100.0, d in prop::num::f64::ANY, ortho in any::<bool>()) {
        let cam = Camera { projection: if ortho { pmc_io::Projection::Orthographic } else { pmc_io::Projection::Perspective }, azimuth_deg: az, elevation_deg: el, distance_m: d };
        let p = fx("humanoid3d_walk_excerpt.txt");
        match pmc_io::read_deepmimic(&p, &cam) {
            Ok(s) => prop_assert!(s.positions().iter().all(|q| q[0].is_finite() || q[0].is_nan())),
            Err(e) => prop_assert_eq!(e.path, p),
        }
    }
}
