//! The stable counterpart of the cargo-fuzz targets (`fuzz/`, docs/fuzzing.md): real files (the
//! repository's fixtures and sample, and `../shared/data` where present) mutated a few thousand
//! times with a fixed seed (bit flips, truncations, insertions, deletions, number replacements,
//! duplicated chunks); every reader must return `Ok` or a one-line error naming a path under its
//! input, never panic. Deterministic: the same mutants every run.

mod common;

use pmc_io::{Camera, Format};
use std::path::{Path, PathBuf};

/// xorshift64*: a tiny deterministic generator (no dependency, same stream everywhere).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Numbers that break readers: zero, negatives, huge, overflowing, non-finite spellings.
const NUMBERS: &[&str] = &[
    "0", "-1", "1", "-0", "1e308", "-1e308", "1e999", "NaN", "nan", "inf", "-inf", "4294967296", "18446744073709551616",
    "9223372036854775807", "-9223372036854775808", "99999999999999999999999", "0.5", "1e-320", "65535", "33", "13", "2",
    "\"3\"", "null", "[]",
];

/// One mutation of `b` (never more than a few hundred bytes longer).
fn mutate(b: &mut Vec<u8>, rng: &mut Rng) {
    if b.is_empty() {
        b.push(rng.next() as u8);
        return;
    }
    let i = rng.below(b.len());
    match rng.below(7) {
        0 => b[i] ^= 1 << rng.below(8),
        1 => b.truncate(i),
        2 => b.insert(i, *b"{}[],:\"0-.e9 n\n;x\x00\xff".get(rng.below(19)).unwrap()),
        3 => {
            let n = rng.below(16).min(b.len() - i);
            b.drain(i..i + n);
        }
        4 | 5 => {
            // Replace the number starting at or after i.
            let Some(s) = (i..b.len()).find(|&k| b[k].is_ascii_digit()) else { return };
            let e = (s..b.len()).find(|&k| !matches!(b[k], b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+')).unwrap_or(b.len());
            let s = if s > 0 && b[s - 1] == b'-' { s - 1 } else { s };
            b.splice(s..e, NUMBERS[rng.below(NUMBERS.len())].bytes());
        }
        _ => {
            // Duplicate a chunk (repeated frames, keys, rows).
            let n = rng.below(200).min(b.len() - i);
            let chunk: Vec<u8> = b[i..i + n].to_vec();
            let at = rng.below(b.len() + 1);
            b.splice(at..at, chunk);
        }
    }
}

fn mutant(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        mutate(&mut b, rng);
    }
    b
}

/// Errors name a path under `root` and are one line.
fn check<T>(res: pmc_io::Result<T>, root: &Path, what: &str) {
    if let Err(e) = res {
        let msg = e.to_string();
        assert!(e.path.starts_with(root), "{what}: error names {} not {}: {msg}", e.path.display(), root.display());
        assert!(!msg.contains('\n'), "{what}: multi-line error {msg:?}");
    }
}

fn fx(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

/// A JSON document with its first list under `key` cut to `n` entries (and the parallel `t`).
fn first_frames(bytes: &[u8], key: &str, n: usize) -> Vec<u8> {
    let mut v: serde_json::Value = serde_json::from_slice(bytes).unwrap();
    for k in [key, "t"] {
        if let Some(a) = v.get_mut(k).and_then(|a| a.as_array_mut()) {
            a.truncate(n);
        }
    }
    serde_json::to_vec(&v).unwrap()
}

/// (format, file name to write, seed bytes)
fn single_file_seeds() -> Vec<(Format, &'static str, Vec<u8>)> {
    let mut s: Vec<(Format, &'static str, Vec<u8>)> = vec![
        (Format::Mediapipe, "m.json", std::fs::read(fx("mediapipe_gap.json")).unwrap()),
        (Format::Mediapipe, "m.json", std::fs::read(fx("sports2d_excerpt_mediapipe.json")).unwrap()),
        (Format::Alphapose, "a.json", std::fs::read(fx("alphapose_coco.json")).unwrap()),
        (Format::Alphapose, "a.json", std::fs::read(fx("alphapose_halpe.json")).unwrap()),
        (Format::Coco, "c.json", std::fs::read(fx("coco.json")).unwrap()),
        (Format::Csv, "k.csv", std::fs::read(fx("names_common13.csv")).unwrap()),
        (Format::Csv, "k.csv", std::fs::read(fx("indices_coco17.csv")).unwrap()),
        (Format::Pmc, "s.json", std::fs::read(fx("sequence_common13.json")).unwrap()),
        (Format::Deepmimic, "humanoid3d_x.txt", std::fs::read(fx("humanoid3d_walk_excerpt.txt")).unwrap()),
        (Format::Deepmimic, "x_joints3d.json", std::fs::read(fx("humanoid3d_walk_excerpt_joints3d.json")).unwrap()),
        (Format::Openpose, "x_000001_keypoints.json", std::fs::read(fx("openpose_body25/clip_000000000000_keypoints.json")).unwrap()),
    ];
    let sample = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../samples/sports2d/reference_keypoints_mediapipe_box_person.json");
    if let Ok(b) = std::fs::read(&sample) {
        s.push((Format::Mediapipe, "m.json", first_frames(&b, "frames", 3)));
    }
    // NPY of a few dtypes, written by the crate's own writers.
    let mut f32s = Vec::new();
    let data: Vec<f32> = (0..3 * 13 * 3).map(|i| (i % 7) as f32 * 0.1 + 0.05).collect();
    pmc_io::npy::write_f32(&mut f32s, &[3, 13, 3], &data).unwrap();
    s.push((Format::Npy, "k.npy", f32s));
    let mut u16s = Vec::new();
    pmc_io::npy::write_u16(&mut u16s, &[2, 17, 2], &(0..68).map(|i| i * 900).collect::<Vec<u16>>()).unwrap();
    s.push((Format::Npy, "k.npy", u16s));
    if let Some(d) = common::shared("deepmimic") {
        for (dir, name, key) in [("motions", "humanoid3d_x.txt", "Frames"), ("joints3d", "x_joints3d.json", "positions")] {
            let mut files: Vec<PathBuf> = std::fs::read_dir(d.join(dir)).unwrap().map(|e| e.unwrap().path()).collect();
            files.sort();
            for f in files.iter().take(3) {
                s.push((Format::Deepmimic, name, first_frames(&std::fs::read(f).unwrap(), key, 3)));
            }
        }
    }
    if let Some(p) = common::shared("sports2d_demo/reference_keypoints_mediapipe_box_person.json") {
        s.push((Format::Mediapipe, "m.json", first_frames(&std::fs::read(p).unwrap(), "frames", 5)));
    }
    s
}

#[test]
fn mutated_real_files_never_panic_a_reader() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let tmp = tempfile::tempdir().unwrap();
    let seeds = single_file_seeds();
    let per_seed = 3000 / seeds.len();
    let mut runs = 0;
    for (k, (format, name, seed)) in seeds.iter().enumerate() {
        let dir = tmp.path().join(format!("s{k}"));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        for m in 0..per_seed {
            let b = mutant(seed, &mut rng);
            std::fs::write(&p, &b).unwrap();
            let what = format!("seed {k} ({format}) mutant {m}");
            check(pmc_io::read_input(&p, *format), &p, &what);
            if m % 4 == 0 {
                check(pmc_io::read_input(&p, Format::Auto), &p, &what);
            }
            runs += 1;
        }
    }
    eprintln!("mutation smoke: {runs} mutants of {} seeds", seeds.len());
}

/// A RepCount folder: index.csv, keypoints and detected arrays (mutated one at a time).
fn repcount_seeds() -> Vec<[Vec<u8>; 3]> {
    let mut out = Vec::new();
    // A small hand-made split: two sequences of 3 frames of 13 joints.
    let mut kp = Vec::new();
    pmc_io::npy::write_u16(&mut kp, &[6, 13, 2], &(0..156).map(|i| (i * 401 % 65536) as u16).collect::<Vec<u16>>()).unwrap();
    let mut det = Vec::new();
    pmc_io::npy::write_u8(&mut det, &[6], &[1, 1, 0, 1, 1, 1]).unwrap();
    let index = "seq,name,offset,num_frames,type,count,cycles,cycle_types,transcript\n\
                 0,a.mp4,0,3,squat,1,0-3,squat,squat x1\n\
                 1,b.mp4,3,3,mixed,2,0-1;1-3,squat;jump_jack,\"squat x1, jump_jack x1\"\n";
    out.push([index.as_bytes().to_vec(), kp, det]);
    for split in ["repcount_dev", "repcount_dev_mix"] {
        let Some(d) = common::shared(split) else { continue };
        // The first sequence (the arrays cut to its frames).
        let text = std::fs::read_to_string(d.join("index.csv")).unwrap();
        let lines: Vec<&str> = text.lines().take(2).collect();
        let last: Vec<&str> = lines[1].split(',').collect();
        let end: usize = last[2].parse::<usize>().unwrap() + last[3].parse::<usize>().unwrap();
        let full = pmc_io::npy::parse(&std::fs::read(d.join("keypoints_xy_u16.npy")).unwrap()).unwrap();
        let j = full.shape[1];
        let kp16: Vec<u16> = full.data[..end * j * 2].iter().map(|&v| v as u16).collect();
        let mut kp = Vec::new();
        pmc_io::npy::write_u16(&mut kp, &[end, j, 2], &kp16).unwrap();
        let dfull = pmc_io::npy::parse(&std::fs::read(d.join("detected_u8.npy")).unwrap()).unwrap();
        let mut det = Vec::new();
        pmc_io::npy::write_u8(&mut det, &[end], &dfull.data[..end].iter().map(|&v| v as u8).collect::<Vec<u8>>()).unwrap();
        out.push([(lines.join("\n") + "\n").into_bytes(), kp, det]);
    }
    out
}

#[test]
fn mutated_repcount_folders_never_panic() {
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rc");
    std::fs::create_dir_all(&dir).unwrap();
    let names = ["index.csv", "keypoints_xy_u16.npy", "detected_u8.npy"];
    let seeds = repcount_seeds();
    let per_seed = 600 / seeds.len();
    for (k, seed) in seeds.iter().enumerate() {
        for m in 0..per_seed {
            let which = rng.below(3);
            for (f, (name, bytes)) in names.iter().zip(seed).enumerate() {
                let b = if f == which { mutant(bytes, &mut rng) } else { bytes.clone() };
                std::fs::write(dir.join(name), b).unwrap();
            }
            if m % 10 == 9 {
                let _ = std::fs::remove_file(dir.join(names[2])); // no detected file
            }
            check(pmc_io::read_input(&dir, Format::Auto), &dir, &format!("repcount seed {k} mutant {m} ({})", names[which]));
        }
    }
}

#[test]
fn mutated_openpose_and_deepmimic_folders_never_panic() {
    let mut rng = Rng(0x94D0_49BB_1331_11EB);
    let tmp = tempfile::tempdir().unwrap();
    let mut frames: Vec<(String, Vec<u8>)> = std::fs::read_dir(fx("openpose_body25"))
        .unwrap()
        .map(|e| e.unwrap())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
        .collect();
    frames.sort();
    let clips: Vec<(String, Vec<u8>)> = [
        ("humanoid3d_walk.txt", "humanoid3d_walk_excerpt.txt"),
        ("humanoid3d_walk_joints3d.json", "humanoid3d_walk_excerpt_joints3d.json"),
        ("humanoid3d_run.txt", "humanoid3d_walk_excerpt.txt"),
    ]
    .map(|(n, f)| (n.to_string(), std::fs::read(fx(f)).unwrap()))
    .into();
    for m in 0..300 {
        for (kind, files) in [("openpose", &frames[..]), ("deepmimic", &clips[..])] {
            let dir = tmp.path().join(format!("{kind}{m}"));
            std::fs::create_dir_all(&dir).unwrap();
            let which = rng.below(files.len());
            for (k, (name, b)) in files.iter().enumerate() {
                let b = if k == which { mutant(b, &mut rng) } else { b.clone() };
                std::fs::write(dir.join(name), b).unwrap();
            }
            check(pmc_io::read_input(&dir, Format::Auto), &dir, &format!("{kind} mutant {m}"));
            if kind == "deepmimic" {
                let cam = Camera { projection: pmc_io::Projection::Orthographic, azimuth_deg: 90.0, ..Camera::default() };
                check(pmc_io::read_deepmimic_dir(&dir, &cam), &dir, &format!("{kind} mutant {m}, ortho"));
            }
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}

/// A MAT-file element: tag, data, padding to 8 bytes.
fn mat_element(kind: u32, data: &[u8]) -> Vec<u8> {
    let mut b = [kind.to_le_bytes(), (data.len() as u32).to_le_bytes()].concat();
    b.extend_from_slice(data);
    b.resize(b.len().next_multiple_of(8), 0);
    b
}

/// A small Penn Action file (2 frames) with its variables stored uncompressed, so mutations reach
/// the matrix parser and not only the zlib streams: x as uint8, y as double, nframes as uint8.
fn penn_synthetic() -> Vec<u8> {
    let var = |name: &str, class: u32, dims: [i32; 2], kind: u32, data: Vec<u8>| {
        let mut body = mat_element(6, &[class.to_le_bytes(), [0; 4]].concat());
        body.extend(mat_element(5, &dims.iter().flat_map(|d| d.to_le_bytes()).collect::<Vec<u8>>()));
        body.extend(mat_element(1, name.as_bytes()));
        body.extend(mat_element(kind, &data));
        mat_element(14, &body)
    };
    let mut b = b"MATLAB 5.0 MAT-file, Platform: mutation test".to_vec();
    b.resize(124, b' ');
    b.extend_from_slice(&[0, 1, b'I', b'M']);
    b.extend(var("action", 4, [1, 5], 16, b"squat".to_vec()));
    b.extend(var("pose", 4, [1, 4], 16, b"left".to_vec()));
    b.extend(var("x", 6, [2, 13], 2, (0..26).map(|i| 20 + i as u8).collect()));
    b.extend(var("y", 6, [2, 13], 9, (0..26).flat_map(|i| (100.0 + i as f64 * 1.5).to_le_bytes()).collect()));
    b.extend(var("visibility", 9 | 0x0200, [2, 13], 2, (0..26).map(|i| u8::from(i % 5 != 0)).collect()));
    b.extend(var("dimensions", 6, [1, 3], 4, [270u16, 480, 2].iter().flat_map(|v| v.to_le_bytes()).collect()));
    b.extend(var("nframes", 6, [1, 1], 2, vec![2]));
    b
}

/// A real MAT-file with every compressed variable inflated and stored as a plain miMATRIX.
fn penn_inflated(bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes[..128].to_vec();
    let mut pos = 128;
    while pos + 8 <= bytes.len() {
        let size = u32::from_le_bytes(bytes[pos + 4..pos + 8].try_into().unwrap()) as usize;
        let mut m = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::ZlibDecoder::new(&bytes[pos + 8..pos + 8 + size]), &mut m).unwrap();
        out.extend(m);
        pos += 8 + size;
    }
    out
}

#[test]
fn mutated_pennaction_files_never_panic() {
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let tmp = tempfile::tempdir().unwrap();
    let mut seeds = vec![penn_synthetic()];
    // The seed must read, or its mutants test nothing.
    let p = tmp.path().join("seed.mat");
    std::fs::write(&p, &seeds[0]).unwrap();
    assert_eq!(pmc_io::read_pennaction(&p).unwrap().num_frames(), 2);
    if let Some(d) = common::shared("penn_action/labels") {
        for clip in ["0002", "0115", "1605"] {
            let b = std::fs::read(d.join(format!("{clip}.mat"))).unwrap();
            if clip == "0002" {
                seeds.push(penn_inflated(&b));
            }
            seeds.push(b);
        }
    }
    let per_seed = 1200 / seeds.len();
    for (k, seed) in seeds.iter().enumerate() {
        let p = tmp.path().join(format!("{k:04}.mat"));
        for m in 0..per_seed {
            std::fs::write(&p, mutant(seed, &mut rng)).unwrap();
            check(pmc_io::read_input(&p, Format::Auto), &p, &format!("penn seed {k} mutant {m}"));
        }
    }
    // A folder of them (labels/ and a mutated index.csv).
    let dir = tmp.path().join("penn");
    std::fs::create_dir_all(dir.join("labels")).unwrap();
    std::fs::write(dir.join("labels/0001.mat"), &seeds[0]).unwrap();
    let index = b"clip,action,view,num_frames,width,height\n0001,squat,left,2,480,270\n".to_vec();
    assert!(pmc_io::read_input(&dir, Format::Auto).is_ok());
    for m in 0..200 {
        std::fs::write(dir.join("index.csv"), mutant(&index, &mut rng)).unwrap();
        check(pmc_io::read_input(&dir, Format::Auto), &dir, &format!("penn index mutant {m}"));
    }
}
