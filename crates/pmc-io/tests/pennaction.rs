//! The Penn Action reader: synthetic MAT-files written here (every storage the reader decodes,
//! every error it reports), then the real files of `../shared/data/penn_action` (skipped with a
//! printed reason where absent): all 1258 against `index.csv`, coordinates against values decoded
//! independently (Python's zlib + struct), and corrupted copies.

mod common;

use flate2::write::ZlibEncoder;
use flate2::Compression;
use pmc_io::{Format, ReadOptions};
use pmc_motion::{CoordSpace, Layout};
use std::io::Write;
use std::path::Path;

// ---- A minimal MAT-file writer (MATLAB 5, little-endian) for fixtures and corrupted copies.

const MI_INT8: u32 = 1;
const MI_UINT8: u32 = 2;
const MI_INT16: u32 = 3;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_SINGLE: u32 = 7;
const MI_DOUBLE: u32 = 9;
const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;
const MI_UTF8: u32 = 16;
const MX_CHAR: u32 = 4;
const MX_DOUBLE: u32 = 6;
const MX_UINT8: u32 = 9;

/// A data element: packed into its tag when `small` and it fits in 4 bytes, else tag + data + padding.
fn element(kind: u32, data: &[u8], small: bool) -> Vec<u8> {
    let mut b = Vec::new();
    if small && data.len() <= 4 {
        b.extend_from_slice(&(kind | (data.len() as u32) << 16).to_le_bytes());
        b.extend_from_slice(data);
        b.resize(8, 0);
        return b;
    }
    b.extend_from_slice(&kind.to_le_bytes());
    b.extend_from_slice(&(data.len() as u32).to_le_bytes());
    b.extend_from_slice(data);
    b.resize(b.len().next_multiple_of(8), 0);
    b
}

/// One variable: class, dimensions and its data stored as `kind`.
struct Var<'a> {
    name: &'a str,
    class: u32,
    logical: bool,
    dims: Vec<i32>,
    kind: u32,
    data: Vec<u8>,
}

/// The miMATRIX element of a variable.
fn matrix(v: &Var) -> Vec<u8> {
    let flags = v.class | if v.logical { 0x0200 } else { 0 };
    let mut body = element(MI_UINT32, &[flags.to_le_bytes(), [0; 4]].concat(), false);
    let dims: Vec<u8> = v.dims.iter().flat_map(|d| d.to_le_bytes()).collect();
    body.extend(element(MI_INT32, &dims, false));
    body.extend(element(MI_INT8, v.name.as_bytes(), true));
    body.extend(element(v.kind, &v.data, true));
    let mut m = Vec::new();
    m.extend_from_slice(&MI_MATRIX.to_le_bytes());
    m.extend_from_slice(&(body.len() as u32).to_le_bytes());
    m.extend(body);
    m
}

fn zlib(b: &[u8]) -> Vec<u8> {
    let mut z = ZlibEncoder::new(Vec::new(), Compression::default());
    z.write_all(b).unwrap();
    z.finish().unwrap()
}

/// The miCOMPRESSED element wrapping an element.
fn compressed(m: &[u8]) -> Vec<u8> {
    let z = zlib(m);
    let mut b = Vec::new();
    b.extend_from_slice(&MI_COMPRESSED.to_le_bytes());
    b.extend_from_slice(&(z.len() as u32).to_le_bytes());
    b.extend(z);
    b
}

fn header() -> Vec<u8> {
    let mut h = b"MATLAB 5.0 MAT-file, Platform: test, Created on: never".to_vec();
    h.resize(116, b' ');
    h.resize(124, 0);
    h.extend_from_slice(&0x0100u16.to_le_bytes());
    h.extend_from_slice(b"IM");
    h
}

fn mat_file(elements: &[Vec<u8>]) -> Vec<u8> {
    let mut b = header();
    for e in elements {
        b.extend_from_slice(e);
    }
    b
}

fn text_var<'a>(name: &'a str, s: &str) -> Var<'a> {
    Var { name, class: MX_CHAR, logical: false, dims: vec![1, s.len() as i32], kind: MI_UTF8, data: s.as_bytes().to_vec() }
}

fn doubles<'a>(name: &'a str, dims: Vec<i32>, v: &[f64]) -> Var<'a> {
    Var { name, class: MX_DOUBLE, logical: false, dims, kind: MI_DOUBLE, data: v.iter().flat_map(|x| x.to_le_bytes()).collect() }
}

/// The synthetic clip: 3 frames, x[t, j] = 10 + 20 j + t, y[t, j] = 100 + 5 j + 2 t (column-major),
/// joint 4 occluded in frame 1, joint 7 at (0, 0) in frame 2.
const T: usize = 3;
fn clip_x(t: usize, j: usize) -> f64 {
    if (t, j) == (2, 7) { 0.0 } else { (10 + 20 * j + t) as f64 }
}
fn clip_y(t: usize, j: usize) -> f64 {
    if (t, j) == (2, 7) { 0.0 } else { (100 + 5 * j + 2 * t) as f64 }
}

/// The synthetic clip's variables, with x as uint8, y as uint16 and nframes as a packed uint8
/// (as MATLAB stores doubles that fit), visibility as logical uint8, `train` and `bbox` too.
fn synthetic_vars() -> Vec<Var<'static>> {
    let col = |f: fn(usize, usize) -> f64| -> Vec<f64> { (0..13).flat_map(|j| (0..T).map(move |t| f(t, j))).collect() };
    let vis: Vec<u8> = (0..13).flat_map(|j| (0..T).map(move |t| u8::from((t, j) != (1, 4) && (t, j) != (2, 7)))).collect();
    vec![
        text_var("action", "squat"),
        text_var("pose", "front"),
        Var { name: "x", class: MX_DOUBLE, logical: false, dims: vec![T as i32, 13], kind: MI_UINT8, data: col(clip_x).iter().map(|&v| v as u8).collect() },
        Var {
            name: "y",
            class: MX_DOUBLE,
            logical: false,
            dims: vec![T as i32, 13],
            kind: MI_UINT16,
            data: col(clip_y).iter().flat_map(|&v| (v as u16).to_le_bytes()).collect(),
        },
        Var { name: "visibility", class: MX_UINT8, logical: true, dims: vec![T as i32, 13], kind: MI_UINT8, data: vis },
        Var { name: "train", class: 12, logical: false, dims: vec![1, 1], kind: MI_INT32, data: 1i32.to_le_bytes().to_vec() },
        doubles("bbox", vec![T as i32, 4], &[1.5; 4 * T]),
        Var { name: "dimensions", class: MX_DOUBLE, logical: false, dims: vec![1, 3], kind: MI_UINT16, data: [270u16, 480, T as u16].iter().flat_map(|v| v.to_le_bytes()).collect() },
        Var { name: "nframes", class: MX_DOUBLE, logical: false, dims: vec![1, 1], kind: MI_UINT8, data: vec![T as u8] },
    ]
}

/// A file of variables, each compressed (as Penn's are) or, with `plain`, stored as is.
fn file_of(vars: &[Var], plain: bool) -> Vec<u8> {
    let els: Vec<Vec<u8>> = vars.iter().map(|v| if plain { matrix(v) } else { compressed(&matrix(v)) }).collect();
    mat_file(&els)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// The reader's error for `path`: one line, naming the file, containing `want`.
fn assert_error(path: &Path, want: &str) {
    let e = match pmc_io::read_input(path, Format::Auto) {
        Ok(_) => panic!("{}: read without error, expected '{want}'", path.display()),
        Err(e) => e,
    };
    let msg = e.to_string();
    assert_eq!(e.path, path, "{msg}");
    assert!(msg.starts_with(&format!("{}: ", path.display())), "{msg}");
    assert!(!msg.contains('\n'), "multi-line: {msg:?}");
    assert!(msg.contains(want), "expected '{want}' in: {msg}");
}

// ---- Synthetic files.

#[test]
fn synthetic_clip_reads_with_small_integer_storage_compressed_or_not() {
    let dir = tempfile::tempdir().unwrap();
    for plain in [false, true] {
        let p = write(dir.path(), &format!("0042_{plain}.mat"), &file_of(&synthetic_vars(), plain));
        assert_eq!(pmc_io::detect_format(&p).unwrap(), Format::Pennaction);
        let ds = pmc_io::read_input(&p, Format::Auto).unwrap();
        assert_eq!(ds.len(), 1);
        assert!(ds.items[0].labels.is_none(), "Penn has no repetition labels");
        let s = &ds.items[0].sequence;
        assert_eq!((s.layout(), s.num_frames(), s.space, s.fps), (Layout::Penn13, T, CoordSpace::Pixels, Some(30.0)));
        assert_eq!(s.source.name, format!("0042_{plain}"));
        assert_eq!((s.source.format.as_str(), s.source.image_size), ("pennaction", Some([480, 270])));
        assert_eq!((s.annotation.action.as_deref(), s.annotation.view.as_deref()), (Some("squat"), Some("front")));
        for t in 0..T {
            for j in 0..13 {
                let (p, c) = (s.get(t, j), s.frame_conf(t)[j]);
                if (t, j) == (2, 7) {
                    assert!(p[0].is_nan() && p[1].is_nan() && c == 0.0, "(0, 0) is missing");
                } else {
                    assert_eq!(p, [clip_x(t, j), clip_y(t, j)], "frame {t} joint {j}");
                    assert_eq!(c, if (t, j) == (1, 4) { 0.0 } else { 1.0 }, "occluded keeps its point, confidence 0");
                }
            }
        }
        assert_eq!(s.missing_count(), 1);
        // Through common13: Penn's head takes the nose slot, sides re-ordered.
        let c = s.to_layout(Layout::Common13).unwrap();
        assert_eq!(c.get(0, 0), s.get(0, 0));
        assert_eq!(c.get(0, 1), s.get(0, 2)); // left_shoulder
    }
}

#[test]
fn other_numeric_storage_types_and_utf16_text_decode() {
    let dir = tempfile::tempdir().unwrap();
    let mut vars = synthetic_vars();
    let xs: Vec<f64> = (0..13).flat_map(|j| (0..T).map(move |t| clip_x(t, j))).collect();
    let ys: Vec<f64> = (0..13).flat_map(|j| (0..T).map(move |t| clip_y(t, j))).collect();
    for (kind, enc) in [
        (MI_INT8, (|v: f64| (v as i8).to_le_bytes().to_vec()) as fn(f64) -> Vec<u8>),
        (MI_INT16, |v| (v as i16).to_le_bytes().to_vec()),
        (MI_INT32, |v| (v as i32).to_le_bytes().to_vec()),
        (MI_UINT32, |v| (v as u32).to_le_bytes().to_vec()),
        (MI_SINGLE, |v| (v as f32).to_le_bytes().to_vec()),
        (MI_DOUBLE, |v| v.to_le_bytes().to_vec()),
    ] {
        // Values above 127 do not fit int8: keep them small there.
        let small = |v: &Vec<f64>| -> Vec<f64> { if kind == MI_INT8 { v.iter().map(|v| v % 100.0).collect() } else { v.clone() } };
        let (xv, yv) = (small(&xs), small(&ys));
        vars[2] = Var { name: "x", class: MX_DOUBLE, logical: false, dims: vec![T as i32, 13], kind, data: xv.iter().flat_map(|&v| enc(v)).collect() };
        vars[3] = Var { name: "y", class: MX_DOUBLE, logical: false, dims: vec![T as i32, 13], kind, data: yv.iter().flat_map(|&v| enc(v)).collect() };
        vars[1] = Var { name: "pose", class: MX_CHAR, logical: false, dims: vec![1, 4], kind: MI_UINT16, data: "left".encode_utf16().flat_map(|u| u.to_le_bytes()).collect() };
        let p = write(dir.path(), &format!("k{kind}.mat"), &file_of(&vars, false));
        let s = pmc_io::read_pennaction(&p).unwrap();
        assert_eq!(s.get(1, 12), [xv[12 * T + 1], yv[12 * T + 1]], "type {kind}");
        assert_eq!(s.get(2, 0), [xv[2], yv[2]], "type {kind}");
        assert_eq!(s.annotation.view.as_deref(), Some("left"));
    }
}

#[test]
fn a_folder_is_a_dataset_sorted_by_clip_checked_against_its_index() {
    let dir = tempfile::tempdir().unwrap();
    let labels = dir.path().join("labels");
    std::fs::create_dir_all(&labels).unwrap();
    let mut vars = synthetic_vars();
    write(&labels, "0010.mat", &file_of(&vars, false));
    vars[0] = text_var("action", "pullup");
    write(&labels, "0003.mat", &file_of(&vars, true));
    for input in [dir.path().to_path_buf(), labels.clone()] {
        assert_eq!(pmc_io::detect_format(&input).unwrap(), Format::Pennaction);
        let ds = pmc_io::read_input(&input, Format::Auto).unwrap();
        let names: Vec<&str> = ds.items.iter().map(|i| i.sequence.source.name.as_str()).collect();
        assert_eq!(names, ["0003", "0010"]);
        assert_eq!(ds.items[0].sequence.annotation.action.as_deref(), Some("pullup"));
        assert_eq!(ds.total_frames(), 2 * T);
    }
    let good = "clip,action,view,num_frames,width,height\n0003,pullup,front,3,480,270\n0010,squat,front,3,480,270\n";
    let index = write(dir.path(), "index.csv", good.as_bytes());
    assert_eq!(pmc_io::read_input(dir.path(), Format::Pennaction).unwrap().len(), 2);
    for (text, want) in [
        (good.replace("0010,squat,front,3", "0010,squat,back,3"), "line 3: clip '0010': view 'back', but its file says 'front'"),
        (good.replace(",3,480", ",4,480"), "line 2: clip '0003': num_frames '4', but its file says '3'"),
        (good.replace("0010", "0011"), "line 3: clip '0011' has no annotation file"),
        (good.lines().take(2).collect::<Vec<_>>().join("\n"), "no row for clip '0010'"),
        (good.replace("clip,", "id,"), "unexpected header"),
        (good.replace(",270\n0010", ",270,9\n0010"), "line 2: expected 6 fields, found 7"),
    ] {
        std::fs::write(&index, text).unwrap();
        let e = pmc_io::read_input(dir.path(), Format::Auto).unwrap_err();
        assert_eq!(e.path, index, "{e}");
        assert!(e.to_string().contains(want) && !e.to_string().contains('\n'), "want '{want}': {e}");
    }
    // A bad file in the folder is an error naming that file.
    std::fs::remove_file(&index).unwrap();
    let bad = write(&labels, "0005.mat", b"MATLAB 5.0 MAT-file, truncated");
    let e = pmc_io::read_input(dir.path(), Format::Auto).unwrap_err();
    assert_eq!(e.path, bad, "{e}");
    // Asking for Penn Action on a folder without .mat files.
    let empty = tempfile::tempdir().unwrap();
    let e = pmc_io::read_input(empty.path(), Format::Pennaction).unwrap_err();
    assert!(e.to_string().contains("no Penn Action annotation files"), "{e}");
}

#[test]
fn a_penn13_dataset_is_not_written_where_its_layout_would_be_lost() {
    // RepCount stores no layout name; 13 joints read back as common13, so penn13 is refused there.
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "0001.mat", &file_of(&synthetic_vars(), false));
    let ds = pmc_io::read_input(&p, Format::Auto).unwrap();
    let e = pmc_io::write_repcount(&ds, &dir.path().join("rc")).unwrap_err();
    assert!(e.to_string().contains("a penn13 dataset cannot be stored in the RepCount layout: it would read back as common13"), "{e}");
}

#[test]
fn bad_synthetic_files_are_one_line_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let with = |k: usize, v: Var<'static>| {
        let mut vars = synthetic_vars();
        vars[k] = v;
        file_of(&vars, false)
    };
    let x_of = |vals: Vec<f64>| doubles("x", vec![T as i32, 13], &vals);
    let mut nan_x = vec![5.0; 13 * T];
    nan_x[4 * T + 1] = f64::NAN;
    let mut far_x = vec![5.0; 13 * T];
    far_x[T + 2] = 961.0;
    let mut neg_x = vec![5.0; 13 * T];
    neg_x[0] = -480.5;
    let without_x: Vec<Var> = synthetic_vars().into_iter().filter(|v| v.name != "x").collect();
    let twice: Vec<Var> = synthetic_vars().into_iter().chain(std::iter::once(text_var("pose", "back"))).collect();
    // A matrix tag declaring 4 GiB, and one declaring 1000 bytes but holding 10.
    let big = [MI_MATRIX.to_le_bytes(), u32::MAX.to_le_bytes()].concat();
    let mut short = Vec::new();
    short.extend_from_slice(&MI_MATRIX.to_le_bytes());
    short.extend_from_slice(&1000u32.to_le_bytes());
    short.extend_from_slice(&[0; 10]);
    // The Adler-32 checksum at the end of the first stream broken.
    let mut els: Vec<Vec<u8>> = synthetic_vars().iter().map(|v| compressed(&matrix(v))).collect();
    *els[0].last_mut().unwrap() ^= 1;
    let checksum = mat_file(&els);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("checksum", checksum, "corrupt compressed data"),
        ("empty", vec![], "empty file"),
        ("text", b"hello".to_vec(), "not a MATLAB 5 MAT-file"),
        ("v73", b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00".to_vec(), "MATLAB 7.3 (HDF5)"),
        ("bigendian", [&header()[..126], b"MI"].concat(), "big-endian"),
        ("missing_x", file_of(&without_x, false), "no variable 'x'"),
        ("twice", file_of(&twice, false), "variable 'pose' appears twice"),
        ("x_width", with(2, doubles("x", vec![T as i32, 12], &[5.0; 12 * T])), "x is 3 x 12, expected nframes x 13 = 3 x 13"),
        ("x_transposed", with(2, doubles("x", vec![13, T as i32], &[5.0; 13 * T])), "x is 13 x 3"),
        ("x_huge", with(2, doubles("x", vec![400_000, 13], &[])), "x: a 400000 x 13 array, more than the 4194304 values"),
        ("x_count", with(2, doubles("x", vec![T as i32, 13], &[5.0; 13 * T - 1])), "x: 38 values for a 3 x 13 array"),
        ("x_nan", with(2, x_of(nan_x)), "x at frame 1, joint left_elbow is NaN"),
        ("x_far", with(2, x_of(far_x)), "x at frame 2, joint right_shoulder is 961, outside -480..960"),
        ("x_negative", with(2, x_of(neg_x)), "x at frame 0, joint head is -480.5"),
        ("x_text", with(2, text_var("x", "abc")), "x is a char array, expected a numeric array"),
        ("nframes", with(8, doubles("nframes", vec![1, 1], &[4.0])), "nframes is 4 but dimensions says 3 frames"),
        ("nframes_zero", with(8, doubles("nframes", vec![1, 1], &[0.0])), "nframes is 0, expected a whole number"),
        ("nframes_half", with(8, doubles("nframes", vec![1, 1], &[2.5])), "nframes is 2.5"),
        ("dims", with(7, doubles("dimensions", vec![1, 2], &[270.0, 480.0])), "dimensions has 2 values"),
        ("width", with(7, doubles("dimensions", vec![1, 3], &[270.0, 0.0, 3.0])), "image width 0"),
        ("vis", with(4, doubles("visibility", vec![T as i32, 13], &[2.0; 13 * T])), "visibility at frame 0, joint head is 2"),
        ("action_empty", with(0, text_var("action", " ")), "action is empty"),
        ("action_number", with(0, doubles("action", vec![1, 1], &[1.0])), "action is a numeric array, expected a char array"),
        ("absurd_size", mat_file(&[compressed(&big)]), "more than the 33554432 bytes this reader accepts"),
        ("short_stream", mat_file(&[compressed(&short)]), "compressed matrix holds 10 of the 1000 bytes it declares"),
        ("not_zlib", mat_file(&[[MI_COMPRESSED.to_le_bytes(), 4u32.to_le_bytes(), *b"junk"].concat()]), "corrupt compressed data"),
        ("wrong_element", mat_file(&[element(MI_DOUBLE, &[0; 8], false)]), "element of type 9, expected a variable"),
        ("stray", [file_of(&synthetic_vars(), false), vec![0; 5]].concat(), "5 stray bytes"),
    ];
    for (name, bytes, want) in cases {
        let p = write(dir.path(), &format!("{name}.mat"), &bytes);
        assert_error(&p, want);
    }
}

#[test]
fn every_truncation_of_a_synthetic_file_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    for plain in [false, true] {
        let full = file_of(&synthetic_vars(), plain);
        let p = dir.path().join("cut.mat");
        for n in 0..full.len() {
            std::fs::write(&p, &full[..n]).unwrap();
            let e = pmc_io::read_pennaction(&p).expect_err(&format!("cut at {n} of {} read", full.len()));
            assert_eq!(e.path, p);
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }
}

// ---- The real files.

#[test]
fn all_real_files_read_and_agree_with_the_index() {
    let Some(root) = common::shared("penn_action") else { return };
    let ds = pmc_io::read_input(&root, Format::Auto).unwrap();
    assert_eq!(pmc_io::detect_format(&root).unwrap(), Format::Pennaction);
    assert_eq!(ds.len(), 1258);
    let index = std::fs::read_to_string(root.join("index.csv")).unwrap();
    let rows: Vec<Vec<&str>> = index.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 1258);
    for (item, row) in ds.items.iter().zip(&rows) {
        let s = &item.sequence;
        assert_eq!(s.source.name, row[0]);
        assert_eq!(s.annotation.action.as_deref(), Some(row[1]), "{}", row[0]);
        assert_eq!(s.annotation.view.as_deref(), Some(row[2]), "{}", row[0]);
        assert_eq!(s.num_frames(), row[3].parse::<usize>().unwrap(), "{}", row[0]);
        assert_eq!(s.source.image_size, Some([row[4].parse().unwrap(), row[5].parse().unwrap()]), "{}", row[0]);
        assert_eq!((s.layout(), s.space, s.fps), (Layout::Penn13, CoordSpace::Pixels, Some(30.0)));
        assert!(item.labels.is_none());
    }
    // Unannotated points ((0, 0), or invisible at (s, s) with s <= 2 px) are missing, except where
    // a joint is unannotated in every frame of its clip and takes a twin's or a neighbour's
    // positions: 342 points stay missing (clip 2173's last frame, all 13, and gaps in time that
    // interpolation fills), and every clip has every joint somewhere, so every clip prepares.
    let missing: usize = ds.items.iter().map(|i| i.sequence.missing_count()).sum();
    assert_eq!(missing, 342);
    for it in &ds.items {
        let s = &it.sequence;
        for (p, c) in s.positions().iter().zip(s.confidences()) {
            assert!(!(*c == 0.0 && p[0] == p[1] && p[0].abs() <= 2.0), "{}: a stand-in point {p:?} kept", s.source.name);
        }
        let c13 = s.to_layout(Layout::Common13).unwrap();
        assert!(pmc_motion::preprocess::interpolate_missing(&c13).is_ok(), "{}", s.source.name);
    }
    // Clip 1920 has only elbows, wrists and one knee: the rest is filled, with confidence 0.
    let c = ds.items.iter().find(|i| i.sequence.source.name == "1920").unwrap();
    assert!(c.sequence.frame_conf(0)[0] == 0.0 && c.sequence.frame_conf(0)[3] == 1.0);
    // The labels folder alone reads the same clips (no index there).
    let labels = pmc_io::read_input(&root.join("labels"), Format::Auto).unwrap();
    assert_eq!(labels.len(), ds.len());
    for (a, b) in labels.items.iter().zip(&ds.items) {
        assert_eq!((&a.sequence.source, &a.sequence.annotation), (&b.sequence.source, &b.sequence.annotation));
        assert_eq!(a.sequence.confidences(), b.sequence.confidences());
    }
}

/// Values decoded from the files with Python's zlib and struct only (a scratch script, not scipy):
/// (clip, frame, joint, x, y, visibility).
const REFERENCE: &[(&str, usize, usize, f64, f64, f32)] = &[
    ("0002", 0, 0, 48.0, 52.0, 1.0),
    ("0002", 0, 12, 69.33333333333333, 247.33333333333331, 1.0),
    ("0002", 79, 5, 164.66666666666666, 100.66666666666666, 0.0),
    ("0002", 40, 7, 59.33333333333333, 157.33333333333331, 1.0),
    ("0115", 0, 0, 130.0, 22.0, 1.0),   // x stored as uint8, y as uint16
    ("0115", 10, 3, 163.0, 135.0, 1.0),
    ("0100", 0, 0, 269.0, 31.0, 1.0),   // x stored as uint16, y as uint8
    ("0100", 5, 12, 280.0, 212.0, 1.0),
    ("1605", 0, 0, 333.0, 228.0, 1.0),  // x and y streams lack the zlib end
    ("1605", 156, 12, 132.75, 216.0, 1.0),
    ("1605", 100, 6, 180.75, 214.5, 1.0),
    ("2173", 86, 0, 298.5, 77.25, 1.0),
];

#[test]
fn real_coordinates_match_an_independent_decoding() {
    let Some(root) = common::shared("penn_action/labels") else { return };
    for &(clip, t, j, x, y, v) in REFERENCE {
        let p = root.join(format!("{clip}.mat"));
        let s = pmc_io::read_pennaction(&p).unwrap();
        assert_eq!(s.get(t, j), [x, y], "{clip} frame {t} joint {j}");
        assert_eq!(s.frame_conf(t)[j], v, "{clip} frame {t} joint {j}");
    }
    let s = pmc_io::read_pennaction(&root.join("0002.mat")).unwrap();
    assert_eq!((s.num_frames(), s.source.image_size), (80, Some([480, 270])));
    assert_eq!((s.annotation.action.as_deref(), s.annotation.view.as_deref()), (Some("baseball_pitch"), Some("back")));
    let s = pmc_io::read_pennaction(&root.join("2173.mat")).unwrap();
    assert_eq!(s.num_frames(), 88);
    assert!((0..13).all(|j| s.is_missing(87, j)) && (0..13).all(|j| !s.is_missing(86, j)));
    // A converted clip keeps its action and view through the pmc JSON.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("0002.json");
    pmc_io::write_output(&pmc_io::read_pennaction(&root.join("0002.mat")).unwrap(), &out).unwrap();
    let back = pmc_io::read_input_with(&out, Format::Auto, &ReadOptions::default()).unwrap().items.remove(0).sequence;
    assert_eq!((back.layout(), back.annotation.action.as_deref(), back.annotation.view.as_deref()), (Layout::Penn13, Some("baseball_pitch"), Some("back")));
    assert_eq!(back.positions(), pmc_io::read_pennaction(&root.join("0002.mat")).unwrap().positions());
}

/// The top-level elements of a MAT-file (after the header), each as its inflated miMATRIX.
fn real_elements(bytes: &[u8]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut pos = 128;
    while pos < bytes.len() {
        let size = u32::from_le_bytes(bytes[pos + 4..pos + 8].try_into().unwrap()) as usize;
        let mut m = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::ZlibDecoder::new(&bytes[pos + 8..pos + 8 + size]), &mut m).unwrap();
        out.push(m);
        pos += 8 + size;
    }
    out
}

/// The index of the element holding variable `name` (its name element, packed up to 4 bytes).
fn find_var(els: &[Vec<u8>], name: &str) -> usize {
    let n = name.len() as u32;
    let mut tag = if n <= 4 { (MI_INT8 | n << 16).to_le_bytes().to_vec() } else { [MI_INT8.to_le_bytes(), n.to_le_bytes()].concat() };
    tag.extend_from_slice(name.as_bytes());
    let hits: Vec<usize> = (0..els.len()).filter(|&k| els[k].windows(tag.len()).any(|w| w == tag)).collect();
    assert_eq!(hits.len(), 1, "variable {name}");
    hits[0]
}

#[test]
fn corrupted_real_files_are_one_line_errors_naming_the_file() {
    let Some(src) = common::shared("penn_action/labels/0002.mat") else { return };
    let bytes = std::fs::read(&src).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // Truncated at several offsets: inside the header, at a tag, inside a stream, before the end.
    for n in [0, 1, 64, 127, 128, 131, 136, 150, 185, 190, 1000, 2000, bytes.len() / 2, bytes.len() - 9, bytes.len() - 1] {
        let p = write(dir.path(), &format!("cut{n}.mat"), &bytes[..n]);
        let e = pmc_io::read_input(&p, Format::Auto).expect_err(&format!("cut at {n}"));
        assert_eq!(e.path, p, "{e}");
        assert!(!e.to_string().contains('\n'), "{e}");
    }
    let p = write(dir.path(), "cut3000.mat", &bytes[..3000]);
    assert_error(&p, "runs past the end of the file");
    let els = real_elements(&bytes);
    let rebuilt = |els: &[Vec<u8>]| mat_file(&els.iter().map(|m| compressed(m)).collect::<Vec<_>>());
    // Re-compressing the real elements as they are reads the same clip.
    let p = write(dir.path(), "same.mat", &rebuilt(&els));
    assert_eq!(pmc_io::read_pennaction(&p).unwrap().positions(), pmc_io::read_pennaction(&src).unwrap().positions());
    // A variable renamed: x becomes q.
    let mut renamed = els.clone();
    let k = find_var(&renamed, "x");
    let at = renamed[k].windows(5).position(|w| w == [1, 0, 1, 0, b'x']).unwrap();
    renamed[k][at + 4] = b'q';
    assert_error(&write(dir.path(), "renamed.mat", &rebuilt(&renamed)), "no variable 'x'");
    // nframes disagreeing with the arrays and with dimensions.
    let mut nf = els.clone();
    let k = find_var(&nf, "nframes");
    nf[k] = matrix(&doubles("nframes", vec![1, 1], &[81.0]));
    assert_error(&write(dir.path(), "nframes.mat", &rebuilt(&nf)), "nframes is 81 but dimensions says 80 frames");
    let mut dims = nf.clone();
    let k = find_var(&dims, "dimensions");
    dims[k] = matrix(&doubles("dimensions", vec![1, 3], &[270.0, 480.0, 81.0]));
    assert_error(&write(dir.path(), "nframes2.mat", &rebuilt(&dims)), "x is 80 x 13, expected nframes x 13 = 81 x 13");
    // x of the wrong width.
    let mut wide = els.clone();
    let k = find_var(&wide, "x");
    wide[k] = matrix(&doubles("x", vec![80, 12], &[100.0; 80 * 12]));
    assert_error(&write(dir.path(), "width.mat", &rebuilt(&wide)), "x is 80 x 12, expected nframes x 13 = 80 x 13");
    // A bit flipped inside a compressed stream.
    let mut flipped = bytes.clone();
    flipped[400] ^= 0x10;
    let p = write(dir.path(), "flipped.mat", &flipped);
    let e = pmc_io::read_pennaction(&p).unwrap_err();
    assert_eq!(e.path, p, "{e}");
}
