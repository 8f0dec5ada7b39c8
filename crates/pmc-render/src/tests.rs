use super::*;
use pmc_motion::{CoordSpace, Layout, Sequence};

/// A Common13 figure: head at top, arms out, legs down; frame t shifts right by t pixels.
fn figure(frames: usize) -> Sequence {
    let base: [[f64; 2]; 13] = [
        [50.0, 10.0],
        [40.0, 25.0],
        [60.0, 25.0],
        [30.0, 30.0],
        [70.0, 30.0],
        [20.0, 35.0],
        [80.0, 35.0],
        [44.0, 55.0],
        [56.0, 55.0],
        [42.0, 75.0],
        [58.0, 75.0],
        [40.0, 95.0],
        [60.0, 95.0],
    ];
    let mut xy = Vec::new();
    for t in 0..frames {
        for p in base {
            xy.push([p[0] + t as f64, p[1]]);
        }
    }
    Sequence::from_positions(Layout::Common13, xy, CoordSpace::Pixels).unwrap().with_fps(Some(25.0))
}

fn opts(w: u32, h: u32) -> RenderOptions {
    RenderOptions { width: w, height: h, timeline: false, frame_numbers: false, ..RenderOptions::default() }
}

/// Canvas position of a point under the auto fit of `bbox` (same formula as the renderer).
fn to_canvas(p: [f64; 2], bbox: [f64; 4], w: u32, h: u32) -> (u32, u32) {
    let (bw, bh) = (bbox[2] - bbox[0], bbox[3] - bbox[1]);
    let k = (w as f64 * 0.88 / bw).min(h as f64 * 0.88 / bh);
    let ox = (w as f64 - bw * k) / 2.0 - bbox[0] * k;
    let oy = (h as f64 - bh * k) / 2.0 - bbox[1] * k;
    ((p[0] * k + ox) as u32, (p[1] * k + oy) as u32)
}

fn is_bg(px: [u8; 4]) -> bool {
    let bg = Style::default().background;
    px[0] == bg[0] && px[1] == bg[1] && px[2] == bg[2]
}

fn count_near(img: &Image, c: [u8; 3], tol: i32) -> usize {
    img.rgba
        .chunks_exact(4)
        .filter(|p| (0..3).all(|k| (p[k] as i32 - c[k] as i32).abs() <= tol))
        .count()
}

#[test]
fn figure_pixels_at_joints_background_elsewhere() {
    let s = figure(1);
    let img = render_frame(&Scene::new(&s), &opts(200, 200), 0).unwrap();
    let bbox = [20.0, 10.0, 80.0, 95.0];
    for p in s.frame(0) {
        let (x, y) = to_canvas(*p, bbox, 200, 200);
        assert!(!is_bg(img.pixel(x, y)), "joint at ({x}, {y}) is drawn");
    }
    // Corners and the space between the legs below the hips are background.
    for (x, y) in [(0, 0), (199, 0), (0, 199), (199, 199), (100, 190)] {
        assert!(is_bg(img.pixel(x, y)), "background at ({x}, {y}): {:?}", img.pixel(x, y));
    }
    // Left (orange) and right (blue) hues both appear.
    let st = Style::default();
    assert!(count_near(&img, st.left, 10) > 20 && count_near(&img, st.right, 10) > 20);
}

#[test]
fn missing_joints_are_not_drawn() {
    let s = figure(1);
    let mut xy = s.positions().to_vec();
    let mut conf = s.confidences().to_vec();
    xy[3] = [f64::NAN, f64::NAN]; // left elbow (not on the bounding box, so the fit is unchanged)
    conf[3] = 0.0;
    let m = Sequence::new(Layout::Common13, xy, conf, CoordSpace::Pixels).unwrap();
    let bbox = [20.0, 10.0, 80.0, 95.0];
    let img = render_frame(&Scene::new(&m), &opts(200, 200), 0).unwrap();
    let full = render_frame(&Scene::new(&s), &opts(200, 200), 0).unwrap();
    let (x, y) = to_canvas([30.0, 30.0], bbox, 200, 200);
    assert!(!is_bg(full.pixel(x, y)) && is_bg(img.pixel(x, y)), "the missing elbow is not drawn");
    let (x, y) = to_canvas([25.0, 32.5], bbox, 200, 200);
    assert!(!is_bg(full.pixel(x, y)) && is_bg(img.pixel(x, y)), "nor its forearm");
    let (x, y) = to_canvas([20.0, 35.0], bbox, 200, 200);
    assert!(!is_bg(img.pixel(x, y)), "the wrist still is");
    // All missing: a clear error.
    let none = Sequence::new(Layout::Common13, vec![[f64::NAN; 2]; 13], vec![0.0; 13], CoordSpace::Pixels).unwrap();
    let e = render_frame(&Scene::new(&none), &opts(64, 64), 0).unwrap_err().to_string();
    assert!(e.contains("every joint is missing"), "{e}");
    let empty = Sequence::from_positions(Layout::Common13, vec![], CoordSpace::Pixels).unwrap();
    let e = render_frame(&Scene::new(&empty), &opts(64, 64), 0).unwrap_err().to_string();
    assert!(e.contains("no frames"), "{e}");
}

#[test]
fn gif_decodes_with_the_right_frames_and_delays() {
    let dir = tempfile::tempdir().unwrap();
    let s = figure(20);
    let path = dir.path().join("a.gif");
    let o = RenderOptions { stride: 3, ..opts(120, 100) };
    let info = write_gif(&Scene::new(&s), &o, &path).unwrap();
    assert_eq!(info.frames, 7); // 0, 3, ..., 18
    let mut dec = gif::DecodeOptions::new();
    dec.set_color_output(gif::ColorOutput::RGBA);
    let mut d = dec.read_info(std::fs::File::open(&path).unwrap()).unwrap();
    assert_eq!((d.width(), d.height()), (120, 100));
    let mut n = 0;
    let mut total_delay = 0u32;
    while let Some(f) = d.read_next_frame().unwrap() {
        n += 1;
        total_delay += f.delay as u32;
    }
    assert_eq!(n, 7);
    // 7 frames at 25/3 fps = 0.84 s.
    assert_eq!(total_delay, 84);
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 1, "{names:?}");
    // Frame range and a first frame decoded back to the rendered image's colours.
    let o2 = RenderOptions { frames: Some((5, 9)), ..opts(120, 100) };
    assert_eq!(write_gif(&Scene::new(&s), &o2, &path).unwrap().frames, 4);
    let e = write_gif(&Scene::new(&s), &RenderOptions { frames: Some((30, 40)), ..opts(64, 64) }, &path).unwrap_err();
    assert!(e.to_string().contains("outside"), "{e}");
}

#[test]
fn overlay_and_segment_colours_appear() {
    let s = figure(10);
    let shifted = s.map_positions(|_, _, p| [p[0] + 3.0, p[1] + 2.0]);
    let st = Style::default();
    let plain = render_frame(&Scene::new(&s), &opts(200, 200), 2).unwrap();
    let over = render_frame(&Scene::new(&s).with_overlay(&shifted), &opts(200, 200), 2).unwrap();
    let ov = mix(st.background, st.overlay, st.overlay_alpha);
    assert_eq!(count_near(&plain, ov, 12), 0);
    assert!(count_near(&over, ov, 12) > 30, "overlay colour drawn");
    // Segment colours: frame 4 lies in segment key 2, drawn in that palette colour's shades.
    let segs = segments_from_spans(&[(0, 3), (3, 4), (4, 8)]);
    assert_eq!(segs[2], Segment { start: 4, end: 8, key: 2 });
    let o = RenderOptions { timeline: true, ..opts(200, 200) };
    let img = render_frame(&Scene::new(&s).with_segments(segs.clone()), &o, 4).unwrap();
    let c = palette(2);
    let (light, dark) = (mix(c, [255, 255, 255], 0.3), mix(c, [0, 0, 0], 0.3));
    assert!(count_near(&img, light, 6) > 20 && count_near(&img, dark, 6) > 20, "figure in segment colours");
    assert_eq!(count_near(&img, st.left, 6), 0, "default hues replaced");
    // The timeline bar shows all three segment colours at the bottom.
    let th = timeline_height(&o, 200);
    let row = 200 - th / 2;
    let bar: Vec<[u8; 3]> = (0..200).map(|x| { let p = img.pixel(x, row); [p[0], p[1], p[2]] }).collect();
    for k in 0..3 {
        assert!(bar.contains(&palette(k)), "timeline shows segment {k}");
    }
    // Outside every segment the default hues return.
    let img = render_frame(&Scene::new(&s).with_segments(segs), &o, 9).unwrap();
    assert!(count_near(&img, st.left, 10) > 20);
    // Labels map to one segment per repetition; by-label colouring groups equal labels.
    let l = pmc_motion::Labels { cycles: vec![(0, 2), (2, 5), (6, 9)], cycle_types: vec!["a".into(), "a".into(), "b".into()], ..Default::default() };
    assert_eq!(segments_from_labels(&l).iter().map(|s| s.key).collect::<Vec<_>>(), vec![0, 1, 2]);
    assert_eq!(segments_by_label(&l.cycles, &l.cycle_types).iter().map(|s| s.key).collect::<Vec<_>>(), vec![0, 0, 1]);
}

#[test]
fn contact_sheet_grid_and_frame_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let s = figure(30);
    let sheet = SheetOptions { every: 5, cols: 3, cell_width: 100, cell_height: 120, max_cells: 24 };
    let (img, frames) = render_contact_sheet(&Scene::new(&s), &opts(100, 100), &sheet).unwrap();
    assert_eq!(frames, vec![0, 5, 10, 15, 20, 25]);
    assert_eq!((img.width, img.height), (300, 240));
    // Every cell has figure pixels.
    for i in 0..6u32 {
        let (x0, y0) = ((i % 3) * 100, (i / 3) * 120);
        let mut drawn = 0;
        for y in y0 + 5..y0 + 110 {
            for x in x0 + 5..x0 + 95 {
                if !is_bg(img.pixel(x, y)) {
                    drawn += 1;
                }
            }
        }
        assert!(drawn > 100, "cell {i}");
    }
    // The frame number "5" of the second cell is drawn in the text colour (top-left).
    let text = Style::default().text;
    let has_text = (100..120).any(|x| (0..20).any(|y| { let p = img.pixel(x, y); [p[0], p[1], p[2]] == text }));
    assert!(has_text);
    let path = dir.path().join("sheet.png");
    write_contact_sheet(&Scene::new(&s), &opts(100, 100), &sheet, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let too_many = SheetOptions { every: 1, max_cells: 10, ..sheet };
    assert!(render_contact_sheet(&Scene::new(&s), &opts(100, 100), &too_many).unwrap_err().to_string().contains("cells"));
}

#[test]
fn digit_font_has_ten_distinct_glyphs() {
    let mut g: Vec<[u8; 5]> = (0..10).map(font::glyph).collect();
    g.sort();
    g.dedup();
    assert_eq!(g.len(), 10);
    assert_eq!(font::number_width(123, 2), 22);
}

#[test]
fn canonical_fit_uses_the_512_frame() {
    let s = figure(2);
    let o = RenderOptions { fit: Fit::Canonical, ..opts(256, 256) };
    let img = render_frame(&Scene::new(&s), &o, 0).unwrap();
    // Body height 400 of 512 is about 78% of the canvas (times the 88% margin): the drawn figure
    // spans roughly 256 * 0.88 * 400 / 512 = 176 pixels vertically.
    let rows: Vec<u32> = (0..256).filter(|&y| (0..256).any(|x| !is_bg(img.pixel(x, y)))).collect();
    let span = rows.last().unwrap() - rows.first().unwrap();
    assert!((165..=195).contains(&span), "vertical span {span}");
}

#[test]
fn missing_ffmpeg_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let s = figure(3);
    let path = dir.path().join("a.mp4");
    let e = write_mp4(&Scene::new(&s), &opts(64, 64), &path, Path::new("/nonexistent/ffmpeg-xyz")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("ffmpeg not found; install it (apt-get install ffmpeg) or write .gif"), "{msg}");
    assert!(!path.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no temporary file left");
}

/// A stand-in for ffmpeg that reads nothing, complains on stderr and exits 1 (as ffmpeg does
/// without an encoder or with an unwritable output).
#[cfg(unix)]
fn failing_ffmpeg(dir: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join("fake-ffmpeg.sh");
    std::fs::write(&p, "#!/bin/sh\necho 'first complaint' >&2\necho \"Unknown encoder 'libx264'\" >&2\nexit 1\n").unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

#[cfg(unix)]
#[test]
fn ffmpeg_exiting_early_is_a_one_line_error_naming_the_output() {
    // Frames of 480 x 480 RGBA overflow the pipe buffer, so the writer meets the closed pipe
    // (SIGPIPE is ignored in Rust test binaries: the write returns EPIPE).
    let bin = tempfile::tempdir().unwrap();
    let fake = failing_ffmpeg(bin.path());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.mp4");
    let s = figure(8);
    let e = write_mp4(&Scene::new(&s), &opts(480, 480), &path, &fake).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, RenderError::Ffmpeg(_)), "{msg}");
    assert!(msg.contains(&path.display().to_string()), "names the output: {msg}");
    assert!(msg.contains("Unknown encoder 'libx264'") && msg.contains("first complaint"), "ffmpeg's last lines: {msg}");
    assert!(msg.contains("exit status: 1"), "{msg}");
    assert!(!msg.contains('\n'), "one line: {msg}");
    assert!(!path.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no temporary file left");
}

#[test]
fn mp4_through_ffmpeg_when_installed() {
    // Runs only where ffmpeg is installed; elsewhere the missing-ffmpeg test covers the error path.
    if std::process::Command::new("ffmpeg").arg("-version").output().is_err() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let s = figure(12);
    let path = dir.path().join("a.mp4");
    let info = write_mp4(&Scene::new(&s), &opts(65, 63), &path, Path::new("ffmpeg")).unwrap();
    assert_eq!((info.width, info.height, info.frames), (66, 64, 12));
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[4..8], b"ftyp");
}

#[test]
fn bad_options_are_errors() {
    let s = figure(3);
    assert!(render_frame(&Scene::new(&s), &RenderOptions { stride: 0, ..opts(64, 64) }, 0).is_err());
    assert!(render_frame(&Scene::new(&s), &opts(4, 64), 0).unwrap_err().to_string().contains("16-8192"));
    assert!(render_frame(&Scene::new(&s), &opts(64, 64), 3).is_err());
    assert!(render_frame(&Scene::new(&s), &RenderOptions { fps: Some(0.0), ..opts(64, 64) }, 0).is_err());
    assert_eq!(OutputKind::from_path(Path::new("x/y.GIF")), Some(OutputKind::Gif));
    assert_eq!(OutputKind::from_path(Path::new("y.avi")), None);
}

/// A 100 x 100 backdrop whose frame t is a flat grey of level 10 t (frame 2 missing, error at 9).
struct Flat;

impl Backdrop for Flat {
    fn size(&self) -> (u32, u32) {
        (100, 100)
    }
    fn frame(&self, t: usize) -> Result<Option<Background>> {
        match t {
            2 => Ok(None),
            9 => Err(RenderError::Io { path: "video.mp4".into(), msg: "decode failed".into() }),
            _ => Ok(Some(Background { width: 100, height: 100, rgb: vec![(10 * t) as u8 + 40; 100 * 100 * 3] })),
        }
    }
}

#[test]
fn backdrop_images_under_the_figure_in_their_pixels() {
    let s = figure(10);
    let scene = Scene::new(&s).with_backdrop(&Flat);
    // 200 x 200 canvas over a 100 x 100 image: scale 2, no margin.
    let img = render_frame(&scene, &opts(200, 200), 1).unwrap();
    assert_eq!(img.pixel(2, 198), [50, 50, 50, 255], "backdrop corner");
    assert_eq!(img.pixel(197, 2), [50, 50, 50, 255]);
    // Joints are drawn at twice their image coordinates (frame 1 shifts right by 1 px).
    for p in s.frame(1) {
        let (x, y) = ((p[0] * 2.0) as u32, (p[1] * 2.0) as u32);
        assert_ne!(img.pixel(x, y), [50, 50, 50, 255], "joint at ({x}, {y})");
    }
    // A wide canvas letterboxes the square image: plain background at the sides.
    let img = render_frame(&scene, &opts(300, 200), 3).unwrap();
    assert!(is_bg(img.pixel(10, 100)), "{:?}", img.pixel(10, 100));
    assert_eq!(img.pixel(60, 190), [70, 70, 70, 255]);
    // A frame without an image: plain background.
    let img = render_frame(&scene, &opts(200, 200), 2).unwrap();
    assert!(is_bg(img.pixel(2, 198)));
    // The backdrop's error comes through; a bad image is an error, not a panic.
    let e = render_frame(&scene, &opts(200, 200), 9).unwrap_err().to_string();
    assert!(e.contains("video.mp4") && e.contains("decode failed"), "{e}");
    struct Bad;
    impl Backdrop for Bad {
        fn size(&self) -> (u32, u32) {
            (4, 4)
        }
        fn frame(&self, _: usize) -> Result<Option<Background>> {
            Ok(Some(Background { width: 4, height: 4, rgb: vec![0; 5] }))
        }
    }
    assert!(render_frame(&Scene::new(&s).with_backdrop(&Bad), &opts(64, 64), 0).is_err());
}

#[test]
fn backdrop_gif_keeps_the_image_colours() {
    let s = figure(3);
    let scene = Scene::new(&s).with_backdrop(&Flat);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("over.gif");
    let info = write_gif(&scene, &RenderOptions { frames: Some((0, 2)), ..opts(100, 100) }, &path).unwrap();
    assert_eq!(info.frames, 2);
    let mut dec = gif::DecodeOptions::new();
    dec.set_color_output(gif::ColorOutput::RGBA);
    let mut d = dec.read_info(std::fs::File::open(&path).unwrap()).unwrap();
    let f = d.read_next_frame().unwrap().unwrap();
    // Grey 40 is quantised to the nearest palette grey (the cube has 51): within 12 levels.
    let px = &f.buffer[..4];
    assert!((px[0] as i32 - 40).abs() <= 12 && px[0] == px[1] && px[1] == px[2], "{px:?}");
}
