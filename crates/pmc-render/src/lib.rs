//! Drawing keypoint sequences: stick-figure frames, animated GIF, PNG contact sheets, MP4 (through an
//! `ffmpeg` subprocess), an overlay of a second sequence, colouring by segment and a timeline bar.
//!
//! ```
//! use pmc_motion::{CoordSpace, Layout, Sequence};
//! use pmc_render::{render_frame, RenderOptions, Scene};
//! let xy: Vec<[f64; 2]> = (0..13).map(|j| [j as f64, (j * j) as f64]).collect();
//! let seq = Sequence::from_positions(Layout::Common13, xy, CoordSpace::Pixels).unwrap();
//! let img = render_frame(&Scene::new(&seq), &RenderOptions { width: 64, height: 64, ..Default::default() }, 0).unwrap();
//! assert_eq!(img.rgba.len(), 64 * 64 * 4);
//! ```
//!
//! The figure is fitted to the canvas over the whole rendered range (keeping the aspect ratio), or
//! drawn in the canonical 512 frame. Limbs come from [`Layout::limbs`]; the person's left side is
//! drawn in one hue, the right in another, missing joints are not drawn. Every output file is written
//! through a temporary file and a rename. Architecture invariant: depends on `pmc-motion` only; never
//! prints.

mod font;
mod gifenc;

use pmc_motion::{Labels, Layout, Sequence};
use std::borrow::Cow;
use std::io::Write;
use std::path::{Path, PathBuf};
use tiny_skia::{Color, FillRule, LineCap, Paint, PathBuilder, Pixmap, PixmapPaint, Rect, Stroke, Transform};

/// Errors of the renderer; each is one line naming the problem.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("nothing to draw: {0}")]
    Empty(String),
    #[error("bad render option: {0}")]
    Option(String),
    #[error("{path}: {msg}")]
    Io { path: PathBuf, msg: String },
    #[error("ffmpeg not found; install it (apt-get install ffmpeg) or write .gif (tried '{0}')")]
    FfmpegMissing(String),
    #[error("ffmpeg failed: {0}")]
    Ffmpeg(String),
    #[error("{0}")]
    Motion(#[from] pmc_motion::MotionError),
}

pub type Result<T> = std::result::Result<T, RenderError>;

fn io_err(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Io { path: path.to_path_buf(), msg: e.to_string() }
}

/// How coordinates are mapped onto the canvas.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Fit {
    /// Fit the bounding box of all drawn points over the rendered frames, keeping the aspect ratio.
    #[default]
    Auto,
    /// Map each sequence into the canonical 512 x 512 frame (`pmc_motion::to_canonical`) and draw that.
    Canonical,
}

/// Colours and line widths. Colours are RGB.
#[derive(Clone, Debug, PartialEq)]
pub struct Style {
    pub background: [u8; 3],
    /// The person's left side.
    pub left: [u8; 3],
    /// The person's right side.
    pub right: [u8; 3],
    /// Joints and limbs on the midline (face, shoulder and hip lines).
    pub centre: [u8; 3],
    /// The overlaid second sequence.
    pub overlay: [u8; 3],
    pub overlay_alpha: f32,
    pub text: [u8; 3],
    pub timeline_background: [u8; 3],
    /// Line width in pixels at a 480-pixel-high canvas (scaled with the canvas).
    pub line_width: f32,
}

impl Default for Style {
    fn default() -> Style {
        Style {
            background: [250, 250, 247],
            left: [230, 110, 20],
            right: [30, 100, 200],
            centre: [90, 90, 90],
            overlay: [200, 0, 160],
            overlay_alpha: 0.6,
            text: [40, 40, 40],
            timeline_background: [215, 215, 210],
            line_width: 4.0,
        }
    }
}

/// Rendering options.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    pub width: u32,
    pub height: u32,
    pub fit: Fit,
    /// Draw every `stride`-th frame (GIF, MP4).
    pub stride: usize,
    /// Frames [start, end) to draw; `None` = all.
    pub frames: Option<(usize, usize)>,
    /// Playback frame rate; `None` = the sequence's fps, else 30.
    pub fps: Option<f64>,
    /// Draw a timeline bar of the segments under the figure, with a cursor at the current frame.
    pub timeline: bool,
    /// Draw the frame number in the top-left corner.
    pub frame_numbers: bool,
    pub style: Style,
}

impl Default for RenderOptions {
    fn default() -> RenderOptions {
        RenderOptions {
            width: 480,
            height: 480,
            fit: Fit::Auto,
            stride: 1,
            frames: None,
            fps: None,
            timeline: true,
            frame_numbers: true,
            style: Style::default(),
        }
    }
}

/// A span of frames [start, end) drawn in palette colour `key`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Segment {
    pub start: usize,
    pub end: usize,
    pub key: usize,
}

/// Number of distinct segment colours; keys wrap around.
pub const PALETTE_LEN: usize = 10;

/// The palette colour of a segment key (a qualitative palette, well apart from each other).
pub fn palette(key: usize) -> [u8; 3] {
    const P: [[u8; 3]; PALETTE_LEN] = [
        [228, 26, 28],
        [55, 126, 184],
        [77, 175, 74],
        [152, 78, 163],
        [255, 127, 0],
        [166, 86, 40],
        [247, 129, 191],
        [0, 170, 170],
        [140, 140, 0],
        [60, 60, 160],
    ];
    P[key % PALETTE_LEN]
}

/// One segment per labelled repetition, coloured by its index (consecutive repetitions differ).
pub fn segments_from_labels(labels: &Labels) -> Vec<Segment> {
    segments_from_spans(&labels.cycles)
}

/// One segment per span, coloured by its index: the hook for primitive segmentations and any other
/// `[start, end)` list.
pub fn segments_from_spans(spans: &[(usize, usize)]) -> Vec<Segment> {
    spans.iter().enumerate().map(|(k, &(start, end))| Segment { start, end, key: k }).collect()
}

/// Segments whose colour is the index of their label among the distinct labels (in first-seen
/// order), e.g. one colour per exercise.
pub fn segments_by_label(spans: &[(usize, usize)], labels: &[String]) -> Vec<Segment> {
    let mut seen: Vec<&String> = Vec::new();
    spans
        .iter()
        .zip(labels)
        .map(|(&(start, end), l)| {
            let key = match seen.iter().position(|s| *s == l) {
                Some(k) => k,
                None => {
                    seen.push(l);
                    seen.len() - 1
                }
            };
            Segment { start, end, key }
        })
        .collect()
}

/// An RGB image drawn under the figure (e.g. a video frame), row-major, 3 bytes a pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Background {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// Images under the figure, one per sequence frame: the sequence's coordinates are pixels of
/// these images (all `size()` large). Frames are asked for in increasing order; `Ok(None)` draws
/// the plain background for that frame.
pub trait Backdrop {
    /// Width and height of every image.
    fn size(&self) -> (u32, u32);
    /// The image under sequence frame `t`.
    fn frame(&self, t: usize) -> Result<Option<Background>>;
}

/// What to draw: a sequence, optionally a second one over it, coloured segments, and optionally
/// images (video frames) under it.
#[derive(Clone)]
pub struct Scene<'a> {
    pub sequence: &'a Sequence,
    pub overlay: Option<&'a Sequence>,
    pub segments: Vec<Segment>,
    /// With a backdrop the keypoints are drawn in its pixel coordinates over its images (the
    /// `fit` option is ignored: the image is fitted to the canvas, aspect kept).
    pub backdrop: Option<&'a dyn Backdrop>,
}

impl std::fmt::Debug for Scene<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("sequence", &self.sequence.source.name)
            .field("overlay", &self.overlay.map(|o| o.source.name.clone()))
            .field("segments", &self.segments)
            .field("backdrop", &self.backdrop.map(|b| b.size()))
            .finish()
    }
}

impl<'a> Scene<'a> {
    pub fn new(sequence: &'a Sequence) -> Scene<'a> {
        Scene { sequence, overlay: None, segments: Vec::new(), backdrop: None }
    }
    /// Draws the figure over `backdrop`'s images, in their pixel coordinates.
    pub fn with_backdrop(mut self, backdrop: &'a dyn Backdrop) -> Self {
        self.backdrop = Some(backdrop);
        self
    }
    pub fn with_overlay(mut self, overlay: &'a Sequence) -> Self {
        self.overlay = Some(overlay);
        self
    }
    pub fn with_segments(mut self, segments: Vec<Segment>) -> Self {
        self.segments = segments;
        self
    }
}

/// An RGBA image (straight alpha, row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Image {
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }
}

/// Contact-sheet layout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SheetOptions {
    /// Draw every `every`-th frame of the range; 0 = choose so that at most `max_cells` are drawn.
    pub every: usize,
    /// Columns; 0 = about square.
    pub cols: usize,
    pub cell_width: u32,
    pub cell_height: u32,
    pub max_cells: usize,
}

impl Default for SheetOptions {
    fn default() -> SheetOptions {
        SheetOptions { every: 0, cols: 0, cell_width: 200, cell_height: 220, max_cells: 24 }
    }
}

/// The output kinds, chosen from a file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    Gif,
    Png,
    Mp4,
}

impl OutputKind {
    pub fn from_path(path: &Path) -> Option<OutputKind> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        OutputKind::from_name(&ext)
    }
    pub fn from_name(s: &str) -> Option<OutputKind> {
        Some(match s.to_ascii_lowercase().as_str() {
            "gif" => OutputKind::Gif,
            "png" => OutputKind::Png,
            "mp4" => OutputKind::Mp4,
            _ => return None,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Preparation: validated options, the frames to draw, the coordinate mapping.

struct Prepared<'a> {
    prim: Cow<'a, Sequence>,
    over: Option<Cow<'a, Sequence>>,
    /// Bounding box [x0, y0, x1, y1] in the (possibly canonical) coordinates.
    bbox: [f64; 4],
    range: (usize, usize),
    segments: &'a [Segment],
    opts: &'a RenderOptions,
    backdrop: Option<&'a dyn Backdrop>,
}

fn check_size(w: u32, h: u32) -> Result<()> {
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        return Err(RenderError::Option(format!("canvas size {w}x{h}: each side must be 16-8192 pixels")));
    }
    Ok(())
}

fn prepare<'a>(scene: &'a Scene<'a>, opts: &'a RenderOptions) -> Result<Prepared<'a>> {
    let seq = scene.sequence;
    let n = seq.num_frames();
    if n == 0 {
        return Err(RenderError::Empty("the sequence has no frames".into()));
    }
    check_size(opts.width, opts.height)?;
    if opts.stride == 0 {
        return Err(RenderError::Option("stride must be at least 1".into()));
    }
    if let Some(f) = opts.fps {
        if !(f.is_finite() && f > 0.0 && f <= 1000.0) {
            return Err(RenderError::Option(format!("fps must be in (0, 1000], got {f}")));
        }
    }
    let range = match opts.frames {
        None => (0, n),
        Some((a, b)) => {
            if a >= b || a >= n {
                return Err(RenderError::Option(format!("frame range {a}-{b} is empty or outside the sequence's {n} frames")));
            }
            (a, b.min(n))
        }
    };
    if let Some(b) = scene.backdrop {
        let (iw, ih) = b.size();
        if iw == 0 || ih == 0 {
            return Err(RenderError::Option(format!("backdrop of {iw}x{ih} pixels")));
        }
        let bbox = [0.0, 0.0, iw as f64, ih as f64];
        let (prim, over) = (Cow::Borrowed(seq), scene.overlay.map(Cow::Borrowed));
        return Ok(Prepared { prim, over, bbox, range, segments: &scene.segments, opts, backdrop: Some(b) });
    }
    let (prim, over) = match opts.fit {
        Fit::Auto => (Cow::Borrowed(seq), scene.overlay.map(Cow::Borrowed)),
        Fit::Canonical => {
            let p = pmc_motion::to_canonical(seq)?.0;
            let o = match scene.overlay {
                Some(o) if o.num_frames() > 0 => Some(Cow::Owned(pmc_motion::to_canonical(o)?.0)),
                Some(o) => Some(Cow::Borrowed(o)),
                None => None,
            };
            (Cow::Owned(p), o)
        }
    };
    let bbox = match opts.fit {
        Fit::Canonical => [0.0, 0.0, 512.0, 512.0],
        Fit::Auto => {
            let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
            let mut grow = |s: &Sequence| {
                for t in range.0..range.1.min(s.num_frames()) {
                    for p in s.frame(t).iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
                        b = [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])];
                    }
                }
            };
            grow(&prim);
            if let Some(o) = &over {
                grow(o);
            }
            if b[0] > b[2] {
                return Err(RenderError::Empty(format!(
                    "every joint is missing in frames {}-{}",
                    range.0,
                    range.1 - 1
                )));
            }
            b
        }
    };
    Ok(Prepared { prim, over, bbox, range, segments: &scene.segments, opts, backdrop: None })
}

impl Prepared<'_> {
    fn frames(&self) -> Vec<usize> {
        (self.range.0..self.range.1).step_by(self.opts.stride).collect()
    }
    fn fps(&self) -> f64 {
        self.opts.fps.or(self.prim.fps).filter(|f| *f > 0.0).unwrap_or(30.0)
    }
    fn segment_at(&self, t: usize) -> Option<&Segment> {
        self.segments.iter().find(|s| s.start <= t && t < s.end)
    }

    /// Draws frame t onto a w x h canvas. `timeline_h` pixels at the bottom hold the timeline.
    fn draw(&self, t: usize, w: u32, h: u32, timeline_h: u32, numbers: bool) -> Result<Pixmap> {
        let st = &self.opts.style;
        let mut pm = Pixmap::new(w, h).ok_or_else(|| RenderError::Option(format!("cannot allocate a {w}x{h} canvas")))?;
        pm.fill(rgb(st.background, 1.0));
        let fig_h = h.saturating_sub(timeline_h).max(1);
        // Mapping with a 6% margin (none over a backdrop image), aspect kept, centred.
        let [x0, y0, x1, y1] = self.bbox;
        let (bw, bh) = ((x1 - x0).max(1e-9), (y1 - y0).max(1e-9));
        let margin = if self.backdrop.is_some() { 1.0 } else { 0.88 };
        let (aw, ah) = (w as f64 * margin, fig_h as f64 * margin);
        let k = (aw / bw).min(ah / bh);
        let ox = (w as f64 - bw * k) / 2.0 - x0 * k;
        let oy = (fig_h as f64 - bh * k) / 2.0 - y0 * k;
        if let Some(b) = self.backdrop {
            if let Some(img) = b.frame(t)? {
                blit_scaled(&mut pm, &img, k, ox, oy, fig_h)?;
            }
        }
        let map = |p: [f64; 2]| ((p[0] * k + ox) as f32, (p[1] * k + oy) as f32);
        let lw = (st.line_width * fig_h as f32 / 480.0).max(1.2);
        let seg = self.segment_at(t);
        let (left, right, centre) = match seg {
            Some(s) => {
                let c = palette(s.key);
                (mix(c, [255, 255, 255], 0.3), mix(c, [0, 0, 0], 0.3), c)
            }
            None => (st.left, st.right, st.centre),
        };
        if t < self.prim.num_frames() {
            draw_figure(&mut pm, &self.prim, t, &map, [left, right, centre], 1.0, lw);
        }
        if let Some(o) = &self.over {
            if t < o.num_frames() {
                let c = st.overlay;
                draw_figure(&mut pm, o, t, &map, [c, c, c], st.overlay_alpha, lw * 0.7);
            }
        }
        if timeline_h > 0 {
            self.draw_timeline(&mut pm, t, fig_h, timeline_h);
        }
        if numbers {
            let scale = (h / 160).max(1);
            font::draw_number(&mut pm, t, 4 + scale as i32, 4 + scale as i32, scale, st.text);
        }
        Ok(pm)
    }

    fn draw_timeline(&self, pm: &mut Pixmap, t: usize, y: u32, th: u32) {
        let st = &self.opts.style;
        let w = pm.width() as f32;
        let (a, b) = self.range;
        let span = (b - a).max(1) as f32;
        let pad = (th as f32 * 0.15).max(1.0);
        let (ty, tht) = (y as f32 + pad, th as f32 - 2.0 * pad);
        let x_of = |f: usize| (f.saturating_sub(a) as f32 / span * w).clamp(0.0, w);
        fill_rect(pm, 0.0, ty, w, tht, st.timeline_background, 1.0);
        for s in self.segments {
            if s.end <= a || s.start >= b {
                continue;
            }
            let (sx, ex) = (x_of(s.start.max(a)), x_of(s.end.min(b)));
            fill_rect(pm, sx, ty, (ex - sx).max(1.0), tht, palette(s.key), 1.0);
            // A thin gap marks where one segment meets the next.
            fill_rect(pm, sx, ty, 1.0, tht, st.background, 1.0);
        }
        let cx = x_of(t) + 0.5 * w / span;
        fill_rect(pm, cx - 1.0, y as f32, 2.0, th as f32, st.text, 1.0);
    }
}

/// Draws `img` scaled by `k` with its origin at (`ox`, `oy`) (bilinear), above row `fig_h`.
fn blit_scaled(pm: &mut Pixmap, img: &Background, k: f64, ox: f64, oy: f64, fig_h: u32) -> Result<()> {
    let (iw, ih) = (img.width as usize, img.height as usize);
    if iw == 0 || ih == 0 || img.rgb.len() != iw * ih * 3 {
        return Err(RenderError::Option(format!("backdrop image of {iw}x{ih} pixels has {} bytes", img.rgb.len())));
    }
    let w = pm.width() as usize;
    let h = (fig_h as usize).min(pm.height() as usize);
    let data = pm.data_mut();
    let at = |x: usize, y: usize, c: usize| img.rgb[(y * iw + x) * 3 + c] as f64;
    for y in 0..h {
        let sy = (y as f64 + 0.5 - oy) / k - 0.5;
        if sy < -0.5 || sy > ih as f64 - 0.5 {
            continue;
        }
        let sy = sy.clamp(0.0, (ih - 1) as f64);
        let (y0, fy) = (sy.floor() as usize, sy - sy.floor());
        let y1 = (y0 + 1).min(ih - 1);
        for x in 0..w {
            let sx = (x as f64 + 0.5 - ox) / k - 0.5;
            if sx < -0.5 || sx > iw as f64 - 0.5 {
                continue;
            }
            let sx = sx.clamp(0.0, (iw - 1) as f64);
            let (x0, fx) = (sx.floor() as usize, sx - sx.floor());
            let x1 = (x0 + 1).min(iw - 1);
            let o = (y * w + x) * 4;
            for c in 0..3 {
                let top = at(x0, y0, c) * (1.0 - fx) + at(x1, y0, c) * fx;
                let bot = at(x0, y1, c) * (1.0 - fx) + at(x1, y1, c) * fx;
                data[o + c] = (top * (1.0 - fy) + bot * fy).round().clamp(0.0, 255.0) as u8;
            }
            data[o + 3] = 255;
        }
    }
    Ok(())
}

fn rgb(c: [u8; 3], a: f32) -> Color {
    Color::from_rgba8(c[0], c[1], c[2], (a.clamp(0.0, 1.0) * 255.0).round() as u8)
}

fn mix(a: [u8; 3], b: [u8; 3], w: f32) -> [u8; 3] {
    [0, 1, 2].map(|i| (a[i] as f32 + w * (b[i] as f32 - a[i] as f32)).round() as u8)
}

fn paint(c: [u8; 3], a: f32) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(rgb(c, a));
    p.anti_alias = true;
    p
}

fn fill_rect(pm: &mut Pixmap, x: f32, y: f32, w: f32, h: f32, c: [u8; 3], a: f32) {
    if let Some(r) = Rect::from_xywh(x, y, w, h) {
        pm.fill_rect(r, &paint(c, a), Transform::identity(), None);
    }
}

/// Which side of the body a joint is on: 0 left, 1 right, 2 midline.
fn side_of(name: &str) -> usize {
    if name.starts_with("left") || name.starts_with("l_") {
        0
    } else if name.starts_with("right") || name.starts_with("r_") {
        1
    } else {
        2
    }
}

fn draw_figure(
    pm: &mut Pixmap,
    seq: &Sequence,
    t: usize,
    map: &dyn Fn([f64; 2]) -> (f32, f32),
    colours: [[u8; 3]; 3],
    alpha: f32,
    lw: f32,
) {
    let layout: Layout = seq.layout();
    let names = layout.joint_names();
    let f = seq.frame(t);
    let ok = |j: usize| j < f.len() && f[j][0].is_finite() && f[j][1].is_finite();
    // One path per colour class, so overlapping limbs of one class do not double the alpha.
    for class in [2usize, 1, 0] {
        let mut pb = PathBuilder::new();
        let mut any = false;
        for &(a, b) in layout.limbs() {
            if !ok(a) || !ok(b) {
                continue;
            }
            let (sa, sb) = (side_of(names[a]), side_of(names[b]));
            let c = if sa == sb { sa } else { 2 };
            if c != class {
                continue;
            }
            let (pa, pq) = (map(f[a]), map(f[b]));
            pb.move_to(pa.0, pa.1);
            pb.line_to(pq.0, pq.1);
            any = true;
        }
        if any {
            if let Some(path) = pb.finish() {
                let stroke = Stroke { width: lw, line_cap: LineCap::Round, ..Stroke::default() };
                pm.stroke_path(&path, &paint(colours[class], alpha), &stroke, Transform::identity(), None);
            }
        }
    }
    for class in [2usize, 1, 0] {
        let mut pb = PathBuilder::new();
        let mut any = false;
        for j in 0..f.len().min(names.len()) {
            if !ok(j) || side_of(names[j]) != class {
                continue;
            }
            let p = map(f[j]);
            pb.push_circle(p.0, p.1, lw * 0.9);
            any = true;
        }
        if any {
            if let Some(path) = pb.finish() {
                pm.fill_path(&path, &paint(mix(colours[class], [0, 0, 0], 0.35), alpha), FillRule::Winding, Transform::identity(), None);
            }
        }
    }
}

fn to_image(pm: &Pixmap) -> Image {
    // The background is opaque, so premultiplied and straight alpha are the same.
    Image { width: pm.width(), height: pm.height(), rgba: pm.data().to_vec() }
}

fn timeline_height(opts: &RenderOptions, h: u32) -> u32 {
    if opts.timeline {
        (h / 14).clamp(8, 60)
    } else {
        0
    }
}

/// Renders frame `t` of the scene.
pub fn render_frame(scene: &Scene, opts: &RenderOptions, t: usize) -> Result<Image> {
    let p = prepare(scene, opts)?;
    if t >= scene.sequence.num_frames() {
        return Err(RenderError::Option(format!("frame {t} is outside the sequence's {} frames", scene.sequence.num_frames())));
    }
    let pm = p.draw(t, opts.width, opts.height, timeline_height(opts, opts.height), opts.frame_numbers)?;
    Ok(to_image(&pm))
}

/// Writes `bytes` through a temporary file next to `path` and a rename.
fn atomic_write(path: &Path, write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>) -> Result<()> {
    let tmp = temp_path(path)?;
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        write(&mut f)?;
        f.sync_all()?;
        rename_into_place(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(path, format!("cannot write: {e}")));
    }
    Ok(())
}

/// The temporary to write `path` through: `.NAME.PID.tmp` beside it, or `path` itself when it
/// already is a temporary of this process (one a caller's output plan handed out; the same rule as
/// `pmc_io::is_own_temp`), which is then written in place.
fn temp_path(path: &Path) -> Result<PathBuf> {
    if is_own_temp(path) {
        return Ok(path.to_path_buf());
    }
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| io_err(path, "not a file path"))?;
    Ok(dir.join(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id())))
}

fn is_own_temp(path: &Path) -> bool {
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else { return false };
    let suffix = format!(".{}.tmp", std::process::id());
    name.starts_with('.') && name.len() > suffix.len() + 1 && name.ends_with(&suffix)
}

fn rename_into_place(tmp: &Path, path: &Path) -> std::io::Result<()> {
    if tmp == path {
        Ok(())
    } else {
        std::fs::rename(tmp, path)
    }
}

/// Writes frame `t` as a PNG.
pub fn write_png_frame(scene: &Scene, opts: &RenderOptions, t: usize, path: &Path) -> Result<()> {
    let img = render_frame(scene, opts, t)?;
    let pm = Pixmap::from_vec(img.rgba, tiny_skia::IntSize::from_wh(img.width, img.height).ok_or_else(|| RenderError::Option("bad size".into()))?)
        .ok_or_else(|| RenderError::Option("bad image buffer".into()))?;
    let png = pm.encode_png().map_err(|e| io_err(path, e))?;
    atomic_write(path, |f| f.write_all(&png))
}

/// Renders a contact sheet: a grid of every k-th frame of the range, each cell with its frame number
/// and a strip in its segment's colour. Returns the sheet and the frames drawn.
pub fn render_contact_sheet(scene: &Scene, opts: &RenderOptions, sheet: &SheetOptions) -> Result<(Image, Vec<usize>)> {
    let p = prepare(scene, opts)?;
    check_size(sheet.cell_width, sheet.cell_height)?;
    let (a, b) = p.range;
    let every = if sheet.every > 0 {
        sheet.every
    } else {
        (b - a).div_ceil(sheet.max_cells.max(1)).max(1)
    };
    let frames: Vec<usize> = (a..b).step_by(every).collect();
    if frames.len() > sheet.max_cells.max(1) {
        return Err(RenderError::Option(format!(
            "a contact sheet of every {every}th frame has {} cells, more than max_cells {}; draw fewer frames (a larger every, a shorter range) or raise max_cells",
            frames.len(),
            sheet.max_cells
        )));
    }
    let cols = if sheet.cols > 0 { sheet.cols } else { (frames.len() as f64).sqrt().ceil() as usize }.clamp(1, frames.len());
    let rows = frames.len().div_ceil(cols);
    let (cw, ch) = (sheet.cell_width, sheet.cell_height);
    let (sw, sh) = (cw as u64 * cols as u64, ch as u64 * rows as u64);
    if sw > 16384 || sh > 16384 {
        return Err(RenderError::Option(format!("contact sheet of {sw}x{sh} pixels is too large; use smaller cells or fewer frames")));
    }
    let mut out = Pixmap::new(sw as u32, sh as u32).ok_or_else(|| RenderError::Option("cannot allocate the sheet".into()))?;
    out.fill(rgb(opts.style.background, 1.0));
    let strip = (ch / 30).max(3);
    for (i, &t) in frames.iter().enumerate() {
        let cell = p.draw(t, cw, ch, 0, true)?;
        let (x, y) = ((i % cols) as u32 * cw, (i / cols) as u32 * ch);
        out.draw_pixmap(x as i32, y as i32, cell.as_ref(), &PixmapPaint::default(), Transform::identity(), None);
        let c = p.segment_at(t).map(|s| palette(s.key)).unwrap_or(opts.style.timeline_background);
        fill_rect(&mut out, x as f32 + 2.0, (y + ch - strip - 1) as f32, cw as f32 - 4.0, strip as f32, c, 1.0);
        // Cell border.
        fill_rect(&mut out, x as f32, y as f32, 1.0, ch as f32, opts.style.timeline_background, 1.0);
        fill_rect(&mut out, x as f32, y as f32, cw as f32, 1.0, opts.style.timeline_background, 1.0);
    }
    Ok((to_image(&out), frames))
}

/// Writes a contact sheet PNG; returns the frames drawn.
pub fn write_contact_sheet(scene: &Scene, opts: &RenderOptions, sheet: &SheetOptions, path: &Path) -> Result<Vec<usize>> {
    let (img, frames) = render_contact_sheet(scene, opts, sheet)?;
    let size = tiny_skia::IntSize::from_wh(img.width, img.height).ok_or_else(|| RenderError::Option("bad size".into()))?;
    let pm = Pixmap::from_vec(img.rgba, size).ok_or_else(|| RenderError::Option("bad image buffer".into()))?;
    let png = pm.encode_png().map_err(|e| io_err(path, e))?;
    atomic_write(path, |f| f.write_all(&png))?;
    Ok(frames)
}

/// What an animation writer produced.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimationInfo {
    pub frames: usize,
    pub width: u32,
    pub height: u32,
    /// Playback rate of the written frames (fps / stride).
    pub fps: f64,
}

/// Writes an animated GIF (looping; frame delays follow fps and stride, rounded to 1/100 s
/// without drift).
pub fn write_gif(scene: &Scene, opts: &RenderOptions, path: &Path) -> Result<AnimationInfo> {
    write_gif_with_progress(scene, opts, path, &mut |_, _| {})
}

/// [`write_gif`], calling `progress(frames written, frames to write)` after each frame.
pub fn write_gif_with_progress(scene: &Scene, opts: &RenderOptions, path: &Path, progress: &mut dyn FnMut(usize, usize)) -> Result<AnimationInfo> {
    let p = prepare(scene, opts)?;
    let frames = p.frames();
    let (w, h) = (opts.width, opts.height);
    if w > 65535 || h > 65535 {
        return Err(RenderError::Option("GIF sides must be at most 65535 pixels".into()));
    }
    let th = timeline_height(opts, h);
    let fps = p.fps();
    let mut palette = gifenc::Palette::for_style(&opts.style, &p.segments.iter().map(|s| s.key).collect::<Vec<_>>(), p.over.is_some());
    if p.backdrop.is_some() {
        palette = palette.with_colour_cube();
    }
    let tmp = temp_path(path)?;
    let res = (|| -> Result<()> {
        let file = std::fs::File::create(&tmp).map_err(|e| io_err(path, e))?;
        let mut enc = gifenc::Writer::new(std::io::BufWriter::new(file), w as u16, h as u16, palette).map_err(|e| io_err(path, e))?;
        for (i, &t) in frames.iter().enumerate() {
            let pm = p.draw(t, w, h, th, opts.frame_numbers)?;
            let c0 = (100.0 * i as f64 * opts.stride as f64 / fps).round() as i64;
            let c1 = (100.0 * (i + 1) as f64 * opts.stride as f64 / fps).round() as i64;
            let delay = (c1 - c0).clamp(1, 65535) as u16;
            enc.frame(pm.data(), delay).map_err(|e| io_err(path, e))?;
            progress(i + 1, frames.len());
        }
        let f = enc.finish().map_err(|e| io_err(path, e))?;
        let f = f.into_inner().map_err(|e| io_err(path, e.error()))?;
        f.sync_all().map_err(|e| io_err(path, e))?;
        rename_into_place(&tmp, path).map_err(|e| io_err(path, format!("cannot write: {e}")))
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res?;
    Ok(AnimationInfo { frames: frames.len(), width: w, height: h, fps: fps / opts.stride as f64 })
}

/// Writes an H.264 MP4 by piping raw RGBA frames into `ffmpeg` (the program at `ffmpeg`, e.g.
/// `Path::new("ffmpeg")` to search PATH). Odd canvas sides are rounded up to even.
pub fn write_mp4(scene: &Scene, opts: &RenderOptions, path: &Path, ffmpeg: &Path) -> Result<AnimationInfo> {
    write_mp4_with_progress(scene, opts, path, ffmpeg, &mut |_, _| {})
}

/// [`write_mp4`], calling `progress(frames written, frames to write)` after each frame.
pub fn write_mp4_with_progress(
    scene: &Scene,
    opts: &RenderOptions,
    path: &Path,
    ffmpeg: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<AnimationInfo> {
    let mut o = opts.clone();
    o.width += o.width % 2;
    o.height += o.height % 2;
    let p = prepare(scene, &o)?;
    let frames = p.frames();
    let fps = p.fps() / o.stride as f64;
    let tmp = temp_path(path)?;
    let mut child = std::process::Command::new(ffmpeg)
        .args(["-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgba", "-s"])
        .arg(format!("{}x{}", o.width, o.height))
        .arg("-framerate")
        .arg(format!("{fps}"))
        .args(["-i", "-", "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4"])
        .arg(&tmp)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound | std::io::ErrorKind::PermissionDenied => {
                RenderError::FfmpegMissing(ffmpeg.display().to_string())
            }
            _ => RenderError::Ffmpeg(format!("cannot start {}: {e}", ffmpeg.display())),
        })?;
    let th = timeline_height(&o, o.height);
    let mut draw_err = None;
    let mut pipe_err = None;
    if let Some(mut stdin) = child.stdin.take() {
        for (i, &t) in frames.iter().enumerate() {
            match p.draw(t, o.width, o.height, th, o.frame_numbers) {
                Ok(pm) => {
                    if let Err(e) = stdin.write_all(pm.data()) {
                        pipe_err = Some(e);
                        break;
                    }
                    progress(i + 1, frames.len());
                }
                Err(e) => {
                    draw_err = Some(e);
                    break;
                }
            }
        }
    }
    let out = child.wait_with_output().map_err(|e| RenderError::Ffmpeg(e.to_string()))?;
    let cleanup = || {
        let _ = std::fs::remove_file(&tmp);
    };
    if let Some(e) = draw_err {
        cleanup();
        return Err(e);
    }
    if !out.status.success() || pipe_err.is_some() {
        cleanup();
        return Err(RenderError::Ffmpeg(ffmpeg_failure(path, &out.stderr, &out.status, pipe_err.as_ref())));
    }
    rename_into_place(&tmp, path).map_err(|e| {
        cleanup();
        io_err(path, format!("cannot write: {e}"))
    })?;
    Ok(AnimationInfo { frames: frames.len(), width: o.width, height: o.height, fps })
}

/// One line on a failed ffmpeg run: the output file, the last (at most two) non-empty lines of
/// ffmpeg's stderr, its exit status and, when frames could not be written, the pipe error. A
/// broken pipe is only reported where the calling process ignores SIGPIPE (Rust's default; a
/// program that restores the default action must ignore it around [`write_mp4`]).
fn ffmpeg_failure(path: &Path, stderr: &[u8], status: &std::process::ExitStatus, pipe_err: Option<&std::io::Error>) -> String {
    let text = String::from_utf8_lossy(stderr);
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    let said = lines[lines.len().saturating_sub(2)..].join("; ");
    format!(
        "writing {}: {} ({status}){}",
        path.display(),
        if said.is_empty() { "no message on stderr" } else { &said },
        pipe_err.map(|e| format!("; could not send frames: {e}")).unwrap_or_default()
    )
}

#[cfg(test)]
mod tests;
