//! Penn Action annotation files (`labels/NNNN.mat`) and folders of them.
//!
//! A Penn file is a MATLAB 5 (level 5) MAT-file: a 128-byte text header ending in the version
//! (0x0100) and the endian indicator `IM` (little-endian), then one data element per variable,
//! each an `miCOMPRESSED` zlib stream wrapping an `miMATRIX` (array flags, dimensions, name, real
//! part; sub-elements padded to 8 bytes, small ones packed into their tag). This reader reads
//! exactly that: numeric and char matrices, compressed or not; anything else is an error naming
//! the file. One of Penn's files (1605) ends two of its zlib streams without the end marker: a
//! stream that yields every byte its matrix declares is accepted without its trailer.
//!
//! Variables read: `action`, `pose` (the camera view), `x`, `y` (T x 13, pixels), `visibility`
//! (T x 13, 0 / 1), `nframes`, `dimensions` (H, W, T); `bbox`, `train` and others are skipped.
//! Output: [`Layout::Penn13`], [`CoordSpace::Pixels`], fps [`FPS`] (not stored in the files),
//! image size `[W, H]`, name = the file stem (`0002`), [`pmc_motion::Annotation`] = action and
//! view; no repetition labels (Penn has no counts). See the crate README for the validation rules.

use crate::error::{Error, Result};
use crate::util::Msg;
use flate2::{Decompress, FlushDecompress, Status};
use pmc_motion::{Annotation, CoordSpace, Dataset, Item, Layout, Sequence, SourceMeta};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Frames per second given to every clip: the files do not store it; Penn's videos are about 30 fps.
pub const FPS: f64 = 30.0;
/// The folder of annotation files in a Penn Action directory.
pub const LABELS_DIR: &str = "labels";
/// The optional index beside `labels/` (or beside the `.mat` files).
pub const INDEX_FILE: &str = "index.csv";
const INDEX_HEADER: &str = "clip,action,view,num_frames,width,height";

/// Penn annotates 13 joints.
const JOINTS: usize = 13;
const HEADER_LEN: usize = 128;
const HEADER_TEXT: &[u8] = b"MATLAB 5.0 MAT-file";
/// The largest decompressed variable accepted (32 MiB): a larger declared size is refused before
/// its buffer grows.
const MAX_VARIABLE_BYTES: usize = 32 << 20;
/// The most values a variable may hold (as f64, 32 MiB: 13 joints x 322k frames, 3 hours at 30 fps).
const MAX_VALUES: usize = MAX_VARIABLE_BYTES / 8;
/// The variables this reader decodes; the values of any other are skipped, not kept.
const NEEDED: [&str; 7] = ["action", "pose", "x", "y", "visibility", "nframes", "dimensions"];
/// Image sides above this many pixels are refused as absurd.
const MAX_IMAGE_SIDE: f64 = 100_000.0;
/// A point may lie up to this many image sizes beyond the image's edges (Penn's reach 0.44).
const OUTSIDE_MARGIN: f64 = 1.0;

// MAT-file data types and array classes used here.
const MI_INT8: u32 = 1;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;
const MX_CHAR: u8 = 4;

/// Penn Action's names of the six RepCount exercises it shares, and RepCount's names for them.
pub const SHARED_WITH_REPCOUNT: [(&str, &str); 6] = [
    ("bench_press", "bench_pressing"),
    ("jumping_jacks", "jump_jack"),
    ("pullup", "pull_up"),
    ("pushup", "push_up"),
    ("situp", "situp"),
    ("squat", "squat"),
];

/// The concept name of a Penn Action action: RepCount's name for the six exercises both have
/// ([`SHARED_WITH_REPCOUNT`]), Penn's own name for the others.
pub fn concept_name(action: &str) -> &str {
    SHARED_WITH_REPCOUNT.iter().find(|(p, _)| *p == action).map_or(action, |(_, r)| r)
}

/// Turns clips that carry an action annotation and no labels (Penn Action's) into clip-labelled
/// items: labels with the action's [`concept_name`] as `exercise` and no repetitions (what
/// `pmc concepts learn` and the synthesis evaluation learn from). Returns how many it labelled.
pub fn label_clips(ds: &mut Dataset) -> usize {
    let mut n = 0;
    for it in &mut ds.items {
        if let (None, Some(act)) = (&it.labels, &it.sequence.annotation.action) {
            it.labels = Some(pmc_motion::Labels { exercise: concept_name(act).to_string(), ..Default::default() });
            n += 1;
        }
    }
    n
}

/// Whether `bytes` start like a MATLAB 5 MAT-file.
pub(crate) fn looks_like(bytes: &[u8]) -> bool {
    bytes.starts_with(HEADER_TEXT)
}

/// Whether a file name ends in `.mat` (any case).
fn is_mat_name(p: &Path) -> bool {
    p.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("mat"))
}

/// The folder holding the annotation files of `dir`: `dir/labels` where it holds `.mat` files,
/// else `dir` itself where it does.
fn labels_dir(dir: &Path) -> Option<PathBuf> {
    let sub = dir.join(LABELS_DIR);
    [sub, dir.to_path_buf()].into_iter().find(|d| !mat_files(d).is_empty())
}

/// The `.mat` files of a folder, sorted.
fn mat_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.is_file() && is_mat_name(p)).collect())
        .unwrap_or_default();
    files.sort();
    files
}

/// Whether `dir` is a Penn Action folder: `labels/*.mat`, or `*.mat` files directly.
pub fn is_pennaction_dir(dir: &Path) -> bool {
    dir.is_dir() && labels_dir(dir).is_some()
}

/// Reads one Penn Action annotation file as a [`Layout::Penn13`] sequence in pixels.
pub fn read_pennaction(path: &Path) -> Result<Sequence> {
    let bytes = crate::util::read_bytes(path)?;
    let clip = parse(&bytes).map_err(|m| Error::new(path, m))?;
    let name = crate::util::stem(path);
    let mut seq = Sequence::new(Layout::Penn13, clip.xy, clip.conf, CoordSpace::Pixels)
        .map_err(|e| Error::new(path, e.to_string()))?
        .with_fps(Some(FPS))
        .with_source(SourceMeta {
            name,
            path: Some(path.display().to_string()),
            format: "pennaction".into(),
            image_size: Some([clip.width, clip.height]),
            first_frame: 0,
        });
    seq.annotation = Annotation { action: Some(clip.action), view: Some(clip.view) };
    Ok(seq)
}

/// Reads a Penn Action folder (`labels/*.mat`, or the `.mat` files directly) as an unlabelled
/// dataset in file-name order (names = clip ids). Where `index.csv` sits beside the files or
/// beside `labels/`, every clip must have its row and agree with it.
pub fn read_pennaction_dir(dir: &Path) -> Result<Dataset> {
    if !dir.is_dir() {
        return Err(Error::new(dir, "not a directory"));
    }
    let labels = labels_dir(dir)
        .ok_or_else(|| Error::new(dir, format!("holds no Penn Action annotation files ({LABELS_DIR}/*.mat or *.mat)")))?;
    let items = crate::util::read_clips(&mat_files(&labels), read_pennaction)?;
    let index = [dir.join(INDEX_FILE), labels.join(INDEX_FILE)].into_iter().find(|p| p.is_file());
    if let Some(index) = index {
        check_index(&index, &items)?;
    }
    Ok(Dataset { items })
}

/// Checks `index.csv` against the clips read: one row per clip, with its action, view, frame
/// count and image size.
fn check_index(path: &Path, items: &[Item]) -> Result<()> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::new(path, format!("cannot read: {e}")))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    match lines.next() {
        Some((_, h)) if h.trim() == INDEX_HEADER => {}
        Some((_, h)) => return Err(Error::new(path, format!("unexpected header '{h}' (want '{INDEX_HEADER}')"))),
        None => return Err(Error::new(path, "empty index")),
    }
    let by_name: HashMap<&str, &Sequence> = items.iter().map(|i| (i.sequence.source.name.as_str(), &i.sequence)).collect();
    let mut rows: HashMap<String, usize> = HashMap::new();
    for (ln, line) in lines {
        let bad = |m: String| Error::new(path, format!("line {}: {m}", ln + 1));
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 6 {
            return Err(bad(format!("expected 6 fields, found {}", f.len())));
        }
        if let Some(first) = rows.insert(f[0].to_string(), ln + 1) {
            return Err(bad(format!("clip '{}' repeats line {first}", f[0])));
        }
        let seq = by_name.get(f[0]).ok_or_else(|| bad(format!("clip '{}' has no annotation file", f[0])))?;
        let [w, h] = seq.source.image_size.unwrap_or_default();
        let actual = [
            ("action", seq.annotation.action.clone().unwrap_or_default()),
            ("view", seq.annotation.view.clone().unwrap_or_default()),
            ("num_frames", seq.num_frames().to_string()),
            ("width", w.to_string()),
            ("height", h.to_string()),
        ];
        for ((what, file), listed) in actual.iter().zip(&f[1..]) {
            if file != listed {
                return Err(bad(format!("clip '{}': {what} '{listed}', but its file says '{file}'", f[0])));
            }
        }
    }
    if let Some(i) = items.iter().find(|i| !rows.contains_key(&i.sequence.source.name)) {
        return Err(Error::new(path, format!("no row for clip '{}'", i.sequence.source.name)));
    }
    Ok(())
}

/// What one file holds, checked.
struct Clip {
    action: String,
    view: String,
    width: u32,
    height: u32,
    /// Frame-major positions (NaN where Penn left the point unannotated, [`unannotated`], unless
    /// its twin fills it, [`fill_from_twins`]).
    xy: Vec<[f64; 2]>,
    conf: Vec<f32>,
}

/// The values of one variable: numbers (column-major, as f64) or text.
enum Values {
    Numbers(Vec<f64>),
    Text(String),
    /// A class this reader does not decode (cell, struct, sparse, ...), by its name.
    Other(&'static str),
    /// A variable this reader does not need (`bbox`, `train`, ...): its values are not decoded.
    Skipped,
}

struct Variable {
    dims: Vec<usize>,
    logical: bool,
    values: Values,
}

/// Parses and checks the bytes of a Penn Action annotation file.
fn parse(bytes: &[u8]) -> Msg<Clip> {
    let vars = variables(bytes)?;
    let get = |name: &str| {
        vars.get(name).ok_or_else(|| {
            let mut have: Vec<&str> = vars.keys().map(String::as_str).collect();
            have.sort_unstable();
            format!("no variable '{name}' (a Penn Action file has action, pose, x, y, visibility, nframes, dimensions; this one has {})",
                if have.is_empty() { "none".to_string() } else { have.join(", ") })
        })
    };
    let action = text(get("action")?, "action")?;
    let view = text(get("pose")?, "pose")?;
    let nframes = scalar_count(get("nframes")?, "nframes")?;
    let dims = numbers(get("dimensions")?, "dimensions")?;
    if dims.len() != 3 {
        return Err(format!("dimensions has {} values, expected 3 (height, width, frames)", dims.len()));
    }
    let side = |v: f64, what: &str| -> Msg<u32> {
        if v.fract() == 0.0 && (1.0..=MAX_IMAGE_SIDE).contains(&v) {
            Ok(v as u32)
        } else {
            Err(format!("dimensions: image {what} {v} is not a whole number of pixels in 1..={MAX_IMAGE_SIDE}"))
        }
    };
    let (height, width) = (side(dims[0], "height")?, side(dims[1], "width")?);
    if dims[2] != nframes as f64 {
        return Err(format!("nframes is {nframes} but dimensions says {} frames", dims[2]));
    }
    let x = joint_table(get("x")?, "x", nframes)?;
    let y = joint_table(get("y")?, "y", nframes)?;
    let vis = joint_table(get("visibility")?, "visibility", nframes)?;
    let names = Layout::Penn13.joint_names();
    let mut xy = Vec::with_capacity(nframes * JOINTS);
    let mut conf = Vec::with_capacity(nframes * JOINTS);
    for t in 0..nframes {
        for (j, joint) in names.iter().enumerate() {
            // Column-major T x 13: element (t, j) is at j * T + t.
            let k = j * nframes + t;
            let (px, py, v) = (x[k], y[k], vis[k]);
            if v != 0.0 && v != 1.0 {
                return Err(format!("visibility at frame {t}, joint {joint} is {v} (expected 0 or 1)"));
            }
            for (value, axis, size) in [(px, "x", width), (py, "y", height)] {
                let size = size as f64;
                let (lo, hi) = (-OUTSIDE_MARGIN * size, (1.0 + OUTSIDE_MARGIN) * size);
                if !value.is_finite() {
                    return Err(format!("{axis} at frame {t}, joint {joint} is {value}"));
                }
                if value < lo || value > hi {
                    return Err(format!(
                        "{axis} at frame {t}, joint {joint} is {value}, outside {lo}..{hi} (more than one image size beyond the {width} x {height} image)"
                    ));
                }
            }
            if unannotated(px, py, v) {
                xy.push([f64::NAN; 2]);
                conf.push(0.0);
            } else {
                xy.push([px, py]);
                conf.push(v as f32);
            }
        }
    }
    fill_from_twins(&mut xy, &mut conf, nframes);
    Ok(Clip { action, view, width, height, xy, conf })
}

/// Penn's stand-ins for a point nobody annotated: exactly (0, 0) (all 13 points of one frame in
/// the training split), and an invisible point at (s, s) with s at most 2 px (0.67, 0.75, 1.5:
/// the origin after some rescaling; 89,869 of the training split's 1,138,059 points, in 372 of
/// its 1,258 clips, nearly all the far side of side views of the exercises). Kept, such a point
/// puts a joint in the image's corner, which per-frame normalisation then stretches the body to.
fn unannotated(px: f64, py: f64, visibility: f64) -> bool {
    (px == 0.0 && py == 0.0) || (visibility == 0.0 && px == py && px.abs() <= 2.0)
}

/// A joint unannotated in every frame of the clip (the far shoulder, hip or ankle of a side view)
/// takes its left-right twin's positions, with confidence 0: in a side view the hidden joint is
/// about behind the visible one, and every preparation needs all 13 joints somewhere. Where the
/// twin is never annotated either (both ankles of clip 0345, the head of 0347; clip 1920 has only
/// elbows, wrists and one knee), the joint takes the positions of a neighbour along the limbs.
fn fill_from_twins(xy: &mut [[f64; 2]], conf: &mut [f32], nframes: usize) {
    let never = |xy: &[[f64; 2]], j: usize| (0..nframes).all(|t| xy[t * JOINTS + j][0].is_nan());
    let mut copy = |xy: &mut [[f64; 2]], j: usize, from: usize| {
        for t in 0..nframes {
            xy[t * JOINTS + j] = xy[t * JOINTS + from];
            conf[t * JOINTS + j] = 0.0;
        }
    };
    let twins = Layout::Penn13.mirror_twins();
    let missing: Vec<bool> = (0..JOINTS).map(|j| never(xy, j)).collect();
    for (j, &tw) in twins.iter().enumerate() {
        if missing[j] && !missing[tw] {
            copy(xy, j, tw);
        }
    }
    // Then along the skeleton's limbs, until nothing changes: a joint still never seen takes a
    // neighbour's positions (its first neighbour that has any, in the layout's limb order).
    let limbs = Layout::Penn13.limbs();
    let mut changed = true;
    while changed {
        changed = false;
        for &(a, b) in limbs {
            for (j, from) in [(a, b), (b, a)] {
                if never(xy, j) && !never(xy, from) {
                    copy(xy, j, from);
                    changed = true;
                }
            }
        }
    }
}

/// A char variable as one line of text: a 1 x N (or empty) char array, non-empty after trimming,
/// at most 100 characters, no control characters.
fn text(v: &Variable, name: &str) -> Msg<String> {
    let Values::Text(s) = &v.values else {
        return Err(format!("{name} is {}, expected a char array", class_of(v)));
    };
    if v.dims.len() != 2 || v.dims[0] > 1 {
        return Err(format!("{name} is a {} char array, expected one line of text (1 x N)", shape(&v.dims)));
    }
    let s = s.trim();
    if s.is_empty() {
        return Err(format!("{name} is empty"));
    }
    if s.chars().count() > 100 || s.chars().any(char::is_control) {
        return Err(format!("{name} is not a short line of text ({} characters)", s.chars().count()));
    }
    Ok(s.to_string())
}

fn class_of(v: &Variable) -> String {
    match &v.values {
        Values::Numbers(_) if v.logical => "a logical array".into(),
        Values::Numbers(_) => "a numeric array".into(),
        Values::Text(_) => "a char array".into(),
        Values::Other(c) => format!("a {c} array"),
        Values::Skipped => "not decoded".into(),
    }
}

fn shape(dims: &[usize]) -> String {
    dims.iter().map(usize::to_string).collect::<Vec<_>>().join(" x ")
}

fn numbers<'a>(v: &'a Variable, name: &str) -> Msg<&'a [f64]> {
    match &v.values {
        Values::Numbers(n) => Ok(n),
        _ => Err(format!("{name} is {}, expected a numeric array", class_of(v))),
    }
}

/// A positive whole-number scalar at most the crate's frame limit.
fn scalar_count(v: &Variable, name: &str) -> Msg<usize> {
    let n = numbers(v, name)?;
    let &[value] = n else {
        return Err(format!("{name} is {} ({} values), expected one number", shape(&v.dims), n.len()));
    };
    if value.fract() != 0.0 || !(1.0..=crate::util::MAX_FRAMES as f64).contains(&value) {
        return Err(format!("{name} is {value}, expected a whole number of frames in 1..={}", crate::util::MAX_FRAMES));
    }
    Ok(value as usize)
}

/// A `nframes x 13` numeric table (column-major).
fn joint_table<'a>(v: &'a Variable, name: &str, nframes: usize) -> Msg<&'a [f64]> {
    let n = numbers(v, name)?;
    if v.dims != [nframes, JOINTS] {
        return Err(format!("{name} is {}, expected nframes x 13 = {nframes} x {JOINTS}", shape(&v.dims)));
    }
    Ok(n)
}

/// The variables of a MAT-file by name (each once).
fn variables(bytes: &[u8]) -> Msg<HashMap<String, Variable>> {
    check_header(bytes)?;
    let mut vars = HashMap::new();
    let mut pos = HEADER_LEN;
    while pos < bytes.len() {
        let rest = &bytes[pos..];
        if rest.len() < 8 {
            return Err(format!("{} stray bytes at byte {pos}, too few for an element tag (truncated file?)", rest.len()));
        }
        let (kind, size) = (u32_at(rest, 0), u32_at(rest, 4) as usize);
        let body = rest.get(8..8 + size).ok_or_else(|| {
            format!("variable at byte {pos}: its {size}-byte element runs past the end of the file ({} bytes; truncated?)", bytes.len())
        })?;
        let at = |m: String| format!("variable at byte {pos}: {m}");
        let matrix_bytes;
        let matrix: &[u8] = match kind {
            MI_COMPRESSED => {
                matrix_bytes = inflate_matrix(body).map_err(at)?;
                &matrix_bytes
            }
            MI_MATRIX => body,
            other => return Err(at(format!("element of type {other}, expected a variable (miCOMPRESSED 15 or miMATRIX 14)"))),
        };
        let (name, var) = parse_matrix(matrix).map_err(at)?;
        if vars.contains_key(&name) {
            return Err(format!("variable '{name}' appears twice"));
        }
        vars.insert(name, var);
        // Uncompressed elements are padded to 8 bytes; compressed ones are not.
        pos += 8 + if kind == MI_MATRIX { size.next_multiple_of(8).min(rest.len() - 8) } else { size };
    }
    Ok(vars)
}

fn check_header(bytes: &[u8]) -> Msg<()> {
    if bytes.is_empty() {
        return Err("empty file (expected a MAT-file)".into());
    }
    if bytes.starts_with(b"MATLAB 7.3 MAT-file") {
        return Err("a MATLAB 7.3 (HDF5) MAT-file; only MATLAB 5 MAT-files are read".into());
    }
    if !looks_like(bytes) {
        return Err("not a MATLAB 5 MAT-file (the header does not start with 'MATLAB 5.0 MAT-file')".into());
    }
    if bytes.len() < HEADER_LEN {
        return Err(format!("truncated header: {} bytes, a MAT-file header has {HEADER_LEN}", bytes.len()));
    }
    match &bytes[126..128] {
        b"IM" => {}
        b"MI" => return Err("a big-endian MAT-file; only little-endian ones are read".into()),
        other => return Err(format!("bad endian indicator {other:?} at byte 126 (expected 'IM')")),
    }
    let version = u16::from_le_bytes([bytes[124], bytes[125]]);
    if version != 0x0100 {
        return Err(format!("MAT-file version {version:#06x}, expected 0x0100"));
    }
    Ok(())
}

/// Inflates a compressed variable to its `miMATRIX` body. The matrix's declared size is checked
/// against [`MAX_VARIABLE_BYTES`] before the buffer grows beyond its tag, and the buffer only
/// ever holds what the stream has produced.
fn inflate_matrix(src: &[u8]) -> Msg<Vec<u8>> {
    let mut z = Decompress::new(true);
    let mut out = Vec::new();
    inflate_to(&mut z, src, &mut out, 8)?;
    if out.len() < 8 {
        return Err(format!("compressed data ends after {} bytes, before its first element (truncated?)", out.len()));
    }
    let (kind, size) = (u32_at(&out, 0), u32_at(&out, 4) as usize);
    if kind != MI_MATRIX {
        return Err(format!("compressed element of type {kind}, expected miMATRIX (14)"));
    }
    if size > MAX_VARIABLE_BYTES {
        return Err(format!("declares a {size}-byte matrix, more than the {MAX_VARIABLE_BYTES} bytes this reader accepts"));
    }
    inflate_to(&mut z, src, &mut out, 8 + size)?;
    if out.len() < 8 + size {
        return Err(format!("compressed matrix holds {} of the {size} bytes it declares (truncated?)", out.len() - 8));
    }
    check_trailer(&mut z, src)?;
    out.truncate(8 + size);
    out.drain(..8);
    Ok(out)
}

/// Runs the stream to its end where it has one, so its Adler-32 checksum is verified (a stream
/// without its end, as in Penn's file 1605, passes). Output past the matrix is not kept.
fn check_trailer(z: &mut Decompress, src: &[u8]) -> Msg<()> {
    let mut scratch = Vec::with_capacity(256);
    for _ in 0..64 {
        scratch.clear();
        let (read, written) = (z.total_in(), z.total_out());
        let input = &src[(read as usize).min(src.len())..];
        let status = z
            .decompress_vec(input, &mut scratch, FlushDecompress::None)
            .map_err(|e| format!("corrupt compressed data ({e})"))?;
        if status == Status::StreamEnd || (z.total_in() == read && z.total_out() == written) {
            break;
        }
    }
    Ok(())
}

/// Inflates until `out` holds `want` bytes, the stream ends, or the input is spent.
fn inflate_to(z: &mut Decompress, src: &[u8], out: &mut Vec<u8>, want: usize) -> Msg<()> {
    while out.len() < want {
        out.reserve_exact((want - out.len()).min(1 << 20));
        let (read, written) = (z.total_in(), z.total_out());
        let input = &src[(read as usize).min(src.len())..];
        let status = z
            .decompress_vec(input, out, FlushDecompress::None)
            .map_err(|e| format!("corrupt compressed data ({e})"))?;
        if status == Status::StreamEnd || (z.total_in() == read && z.total_out() == written) {
            break;
        }
    }
    Ok(())
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Sub-elements of a matrix, read in order.
struct Elements<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Elements<'a> {
    /// The next element's data type and bytes, in the normal or the small (packed) format.
    fn next(&mut self, what: &str) -> Msg<(u32, &'a [u8])> {
        let rest = &self.b[self.pos.min(self.b.len())..];
        if rest.len() < 8 {
            return Err(format!("matrix ends before its {what}"));
        }
        let tag = u32_at(rest, 0);
        if tag >> 16 != 0 {
            // Small element: the size in the tag's upper half, up to 4 bytes of data after it.
            let (kind, size) = (tag & 0xffff, (tag >> 16) as usize);
            if size > 4 {
                return Err(format!("{what}: packed element of {size} bytes (at most 4)"));
            }
            self.pos += 8;
            return Ok((kind, &rest[4..4 + size]));
        }
        let size = u32_at(rest, 4) as usize;
        let data = rest.get(8..8 + size).ok_or_else(|| format!("{what}: {size} bytes run past the end of the matrix"))?;
        self.pos += 8 + size.next_multiple_of(8);
        Ok((tag, data))
    }
}

/// Parses an `miMATRIX` body: its name and values.
fn parse_matrix(b: &[u8]) -> Msg<(String, Variable)> {
    let mut el = Elements { b, pos: 0 };
    let (kind, flags) = el.next("array flags")?;
    if kind != MI_UINT32 || flags.len() != 8 {
        return Err(format!("array flags are type {kind}, {} bytes (expected miUINT32, 8 bytes)", flags.len()));
    }
    let word = u32_at(flags, 0);
    let (class, complex, logical) = ((word & 0xff) as u8, word & 0x0800 != 0, word & 0x0200 != 0);
    let (kind, d) = el.next("dimensions")?;
    if kind != MI_INT32 || !d.len().is_multiple_of(4) || !(8..=4 * 32).contains(&d.len()) {
        return Err(format!("dimensions are type {kind}, {} bytes (expected 2 to 32 miINT32)", d.len()));
    }
    let mut dims = Vec::with_capacity(d.len() / 4);
    for c in d.chunks_exact(4) {
        let n = i32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        dims.push(usize::try_from(n).map_err(|_| format!("negative dimension {n}"))?);
    }
    let (kind, raw_name) = el.next("name")?;
    if kind != MI_INT8 {
        return Err(format!("array name is type {kind} (expected miINT8)"));
    }
    let name = std::str::from_utf8(raw_name)
        .ok()
        .filter(|n| !n.is_empty() && n.bytes().all(|c| c.is_ascii_alphanumeric() || c == b'_'))
        .ok_or_else(|| format!("bad variable name {:?}", String::from_utf8_lossy(raw_name)))?
        .to_string();
    if !NEEDED.contains(&name.as_str()) {
        return Ok((name, Variable { dims, logical, values: Values::Skipped }));
    }
    let count = dims
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .filter(|&n| n <= MAX_VALUES)
        .ok_or_else(|| format!("{name}: a {} array, more than the {MAX_VALUES} values this reader accepts", shape(&dims)))?;
    let values = match class {
        MX_CHAR | 6..=15 if complex => return Err(format!("{name}: complex values")),
        MX_CHAR => {
            let (kind, data) = el.next(&format!("{name}'s characters"))?;
            let s = chars(kind, data).map_err(|m| format!("{name}: {m}"))?;
            if s.chars().count() != count {
                return Err(format!("{name}: {} characters for a {} char array", s.chars().count(), shape(&dims)));
            }
            Values::Text(s)
        }
        6..=15 => {
            let (kind, data) = el.next(&format!("{name}'s values"))?;
            let v = decode_numbers(kind, data).map_err(|m| format!("{name}: {m}"))?;
            if v.len() != count {
                return Err(format!("{name}: {} values for a {} array", v.len(), shape(&dims)));
            }
            Values::Numbers(v)
        }
        1 => Values::Other("cell"),
        2 => Values::Other("struct"),
        3 => Values::Other("object"),
        5 => Values::Other("sparse"),
        _ => Values::Other("unknown-class"),
    };
    Ok((name, Variable { dims, logical, values }))
}

/// Numbers of any numeric MAT data type (MATLAB stores doubles as smaller integers when lossless).
fn decode_numbers(kind: u32, d: &[u8]) -> Msg<Vec<f64>> {
    fn each<const N: usize>(d: &[u8], f: impl Fn([u8; N]) -> f64) -> Msg<Vec<f64>> {
        if !d.len().is_multiple_of(N) {
            return Err(format!("{} bytes is not a whole number of {N}-byte values", d.len()));
        }
        Ok(d.chunks_exact(N).map(|c| f(c.try_into().unwrap_or([0; N]))).collect())
    }
    match kind {
        1 => each(d, |b: [u8; 1]| i8::from_le_bytes(b) as f64),
        2 => each(d, |b: [u8; 1]| b[0] as f64),
        3 => each(d, |b| i16::from_le_bytes(b) as f64),
        4 => each(d, |b| u16::from_le_bytes(b) as f64),
        5 => each(d, |b| i32::from_le_bytes(b) as f64),
        6 => each(d, |b| u32::from_le_bytes(b) as f64),
        7 => each(d, |b| f32::from_le_bytes(b) as f64),
        9 => each(d, f64::from_le_bytes),
        12 => each(d, |b| i64::from_le_bytes(b) as f64),
        13 => each(d, |b| u64::from_le_bytes(b) as f64),
        other => Err(format!("numbers stored as data type {other}, not a numeric type")),
    }
}

/// Characters of a char array: UTF-8 (miUTF8 16, or 8-bit miINT8 / miUINT8), UTF-16 (miUTF16 17
/// or miUINT16 4) or UTF-32 (miUTF32 18).
fn chars(kind: u32, d: &[u8]) -> Msg<String> {
    match kind {
        1 | 2 | 16 => String::from_utf8(d.to_vec()).map_err(|_| "characters are not valid UTF-8".to_string()),
        4 | 17 => {
            if !d.len().is_multiple_of(2) {
                return Err("odd number of bytes in UTF-16 characters".into());
            }
            let units: Vec<u16> = d.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect();
            String::from_utf16(&units).map_err(|_| "characters are not valid UTF-16".to_string())
        }
        18 => {
            if !d.len().is_multiple_of(4) {
                return Err("UTF-32 characters are not a whole number of 4-byte values".into());
            }
            d.chunks_exact(4).map(|c| char::from_u32(u32_at(c, 0)).ok_or_else(|| "characters are not valid UTF-32".to_string())).collect()
        }
        other => Err(format!("characters stored as data type {other}")),
    }
}
