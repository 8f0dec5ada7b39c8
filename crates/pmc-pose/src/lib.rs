//! A pure-Rust BlazePose front end: video in, BlazePose-33 keypoints out, no Python.
//!
//! * [`video`]: decoding through an `ffmpeg` subprocess (raw RGB on a pipe), sizes and frame
//!   rate from `ffprobe`, an optional region of interest cropped by ffmpeg.
//! * [`convert`]: rewriting MediaPipe's `.tflite` files so `tract-tflite` loads them (fp16
//!   `DEQUANTIZE` and sparse `DENSIFY` of constants folded, `DEPTH_TO_SPACE` as
//!   reshape-transpose-reshape). [`model::load_plan`] applies it in memory to the original files
//!   in `models/pose`; `pmc pose convert-models` writes converted files.
//! * [`model`]: the detector (224x224 letterboxed input in [-1, 1], 2254 SSD anchors, sigmoid
//!   scores, weighted NMS at IoU 0.3) and the landmark network (256x256 rotated crop in [0, 1],
//!   39 x (x, y, z, visibility, presence), heatmap refinement).
//! * [`PoseTracker`]: MediaPipe's video-mode loop: the region of interest follows the previous
//!   frame's auxiliary landmarks, the detector runs only when the track is lost, optional One
//!   Euro smoothing ([`smoothing`]).
//!
//! [`read_video_keypoints`] turns a video file into a [`Sequence`] (BlazePose-33, image pixels,
//! visibility as confidence, NaN with confidence 0 where nobody is found).
//!
//! Needs `ffmpeg` and `ffprobe` on the PATH. Library code never prints; progress is reported
//! through a callback.

pub mod convert;
pub mod geometry;
pub mod model;
pub mod smoothing;
pub mod video;

pub use model::{Detection, Detector, LandmarkModel, Landmarks, ModelKind};
pub use video::{FrameReader, Image, Roi, VideoInfo};

use geometry::Rect;
use pmc_io::{Error, Result};
use pmc_motion::{CoordSpace, Layout, Sequence, SourceMeta};
use std::path::{Path, PathBuf};

/// File extensions read as video.
pub const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mov", "avi", "mkv", "webm", "m4v"];

/// Whether `path` has a video file extension.
pub fn is_video_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| VIDEO_EXTENSIONS.iter().any(|v| v.eq_ignore_ascii_case(e)))
        .unwrap_or(false)
}

/// Options of the front end.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseOptions {
    pub model: ModelKind,
    /// Directory with `pose_detection.tflite` and `pose_landmark_*.tflite`
    /// (default: [`model::default_model_dir`]).
    pub model_dir: Option<PathBuf>,
    /// Only look inside this pixel rectangle (the output stays in full-frame pixels).
    pub roi: Option<Roi>,
    /// First and last frame (inclusive) to process, in the video's frame numbers.
    pub frames: Option<(usize, usize)>,
    /// Detector score threshold (MediaPipe's pose detector uses 0.5).
    pub detection_threshold: f32,
    /// Pose presence below this drops the frame's landmarks and re-runs the detector.
    pub tracking_threshold: f32,
    /// One Euro smoothing of the landmarks and of the tracked region (MediaPipe's defaults).
    pub smooth: bool,
}

impl Default for PoseOptions {
    fn default() -> Self {
        PoseOptions {
            model: ModelKind::Full,
            model_dir: None,
            roi: None,
            frames: None,
            detection_threshold: 0.5,
            tracking_threshold: 0.5,
            smooth: true,
        }
    }
}

/// Parses `a-b` (inclusive) or `a-` (to the end) or a single frame `a`.
pub fn parse_frame_range(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("bad frame range '{s}' (expected a-b, a- or a, in frame numbers)");
    let (a, b) = match s.split_once('-') {
        Some((a, b)) => (a.trim(), b.trim()),
        None => (s.trim(), s.trim()),
    };
    let a: usize = a.parse().map_err(|_| bad())?;
    let b: usize = if b.is_empty() { usize::MAX } else { b.parse().map_err(|_| bad())? };
    if b < a {
        return Err(format!("bad frame range '{s}': the end is before the start"));
    }
    Ok((a, b))
}

/// The result of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FramePose {
    /// 33 landmarks: x, y (pixels of the image given to the tracker), visibility.
    pub landmarks: Option<Vec<[f64; 3]>>,
    /// Whether the detector ran on this frame.
    pub detector_ran: bool,
}

/// The models loaded so far in this process, by folder and landmark model: converting and
/// optimising them takes about half a second, and a server tracks many videos.
fn loaded_models(dir: &Path, kind: ModelKind) -> Result<(Detector, LandmarkModel)> {
    type Cache = Vec<((PathBuf, ModelKind), (Detector, LandmarkModel))>;
    static CACHE: std::sync::Mutex<Cache> = std::sync::Mutex::new(Vec::new());
    let key = (dir.to_path_buf(), kind);
    // Held while loading, so that trackers started together load the models once.
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, m)) = cache.iter().find(|(k, _)| *k == key) {
        return Ok(m.clone());
    }
    let m = (Detector::load(dir)?, LandmarkModel::load(dir, kind)?);
    cache.push((key, m.clone()));
    Ok(m)
}

/// MediaPipe's video-mode pose loop over successive frames of one video.
pub struct PoseTracker {
    detector: Detector,
    landmarks: LandmarkModel,
    opts: PoseOptions,
    fps: f64,
    roi: Option<Rect>,
    smooth_lm: smoothing::LandmarkSmoother,
    smooth_aux: smoothing::LandmarkSmoother,
    /// The first frame processed: time stamps count from it, as in MediaPipe's solutions.
    first: Option<usize>,
}

impl PoseTracker {
    /// Loads the models named by `opts` (once per process: later trackers share them); `fps`
    /// sets the smoothing's time step.
    pub fn new(opts: &PoseOptions, fps: f64) -> Result<PoseTracker> {
        let dir = opts.model_dir.clone().unwrap_or_else(model::default_model_dir);
        let (detector, landmarks) = loaded_models(&dir, opts.model)?;
        let fps = if fps.is_finite() && fps > 0.0 { fps } else { 30.0 };
        Ok(PoseTracker {
            detector,
            landmarks,
            opts: opts.clone(),
            fps,
            roi: None,
            smooth_lm: smoothing::LandmarkSmoother::new(smoothing::LANDMARKS, fps),
            smooth_aux: smoothing::LandmarkSmoother::new(smoothing::AUXILIARY, fps),
            first: None,
        })
    }

    /// Forgets the tracked region and the smoothing history.
    pub fn reset(&mut self) {
        self.roi = None;
        self.smooth_lm.reset();
        self.smooth_aux.reset();
    }

    /// Processes frame number `index` (used as the time stamp).
    pub fn process(&mut self, index: usize, img: &Image) -> Result<FramePose> {
        self.first.get_or_insert(index);
        let mut detector_ran = false;
        let rect = match self.roi {
            Some(r) => r,
            None => {
                detector_ran = true;
                let dets = self.detector.detect(img, self.opts.detection_threshold)?;
                // Follow the largest person.
                let best = dets.iter().max_by(|a, b| {
                    let area = |d: &Detection| (d.bbox[2] - d.bbox[0]) * (d.bbox[3] - d.bbox[1]);
                    area(a).partial_cmp(&area(b)).unwrap_or(std::cmp::Ordering::Equal)
                });
                match best.and_then(|d| geometry::rect_from_alignment(d.keypoints[0], d.keypoints[1])) {
                    Some(r) => r,
                    None => {
                        self.reset();
                        return Ok(FramePose { landmarks: None, detector_ran });
                    }
                }
            }
        };
        let lm = self.landmarks.run(img, &rect)?;
        if lm.flag < self.opts.tracking_threshold {
            self.reset();
            return Ok(FramePose { landmarks: None, detector_ran });
        }
        let t = index.saturating_sub(*self.first.get_or_insert(index)) as f64 / self.fps;
        let mut pts: Vec<[f64; 5]> = lm.points[..33].to_vec();
        let mut aux: Vec<[f64; 5]> = lm.points[33..35].to_vec();
        if self.opts.smooth {
            // MediaPipe's PoseLandmarkFiltering: both filters take their velocity scale from
            // the unscaled alignment box of the *unfiltered* auxiliary landmarks
            // (OBJECT_SCALE_ROI), not from the landmarks' own bounding box.
            let scale = geometry::alignment_box_size(aux[0], aux[1]);
            self.smooth_lm.apply_scaled(t, &mut pts, scale);
            self.smooth_aux.apply_scaled(t, &mut aux, scale);
        }
        // The next frame's region comes from the auxiliary landmarks after their own filter.
        self.roi = geometry::rect_from_alignment([aux[0][0], aux[0][1]], [aux[1][0], aux[1][1]]);
        if self.roi.is_none() {
            self.reset();
        }
        let landmarks = pts.iter().map(|p| [p[0], p[1], p[3].clamp(0.0, 1.0)]).collect();
        Ok(FramePose { landmarks: Some(landmarks), detector_ran })
    }
}

/// Progress of [`track_video`]: frames done and, when known, the total.
pub type Progress<'a> = &'a mut dyn FnMut(usize, Option<usize>);

/// Summary of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunStats {
    pub frames: usize,
    pub detected: usize,
    pub detector_runs: usize,
    /// Frames of a live source the tracker had no time for ([`track_live`]).
    pub dropped: usize,
    /// Seconds spent, decoding included.
    pub seconds: f64,
}

/// Runs the tracker over a video; returns the keypoints (full-frame pixels) and statistics.
pub fn track_video(path: &Path, opts: &PoseOptions, progress: Progress<'_>) -> Result<(Sequence, RunStats)> {
    track_video_cancellable(path, opts, progress, &std::sync::atomic::AtomicBool::new(false))
}

/// The shortest piece of a video [`track_video`] tracks on its own.
pub const MIN_SEGMENT_FRAMES: usize = 60;
/// Frames a piece of [`track_video`] after the first tracks before its start and discards, so
/// that its tracked region and smoothing have settled where its own frames begin.
pub const WARM_UP_FRAMES: usize = 15;
/// The most pieces [`track_video`] cuts a video into.
pub const MAX_SEGMENTS: usize = 4;

/// How [`track_video`] cuts frames `first..end` (end estimated) into pieces tracked in
/// parallel: as many as fit [`MIN_SEGMENT_FRAMES`], at most [`MAX_SEGMENTS`], with the same work
/// each (every piece after the first also tracks its [`WARM_UP_FRAMES`]; the last one runs to
/// the real end). Depends on the video only, never on the machine, so every machine gives the
/// same keypoints.
pub fn segment_starts(first: usize, end: usize) -> Vec<usize> {
    let n = end.saturating_sub(first);
    let k = (n / MIN_SEGMENT_FRAMES).clamp(1, MAX_SEGMENTS);
    // Piece 0 has L frames, the others L - W frames of their own: k L - (k - 1) W = n.
    let len = (n + (k - 1) * WARM_UP_FRAMES) / k;
    (0..k).map(|i| if i == 0 { first } else { first + len + (i - 1) * (len - WARM_UP_FRAMES) }).collect()
}

/// [`track_video`] that stops with an error ("cancelled") at the next frame once `cancel` is set
/// (from another thread: a web app's cancel button).
///
/// A video of known length is cut by [`segment_starts`] into up to [`MAX_SEGMENTS`] pieces,
/// each tracked by its own tracker (starting from a detection) on its own thread and its own
/// decoder; the pieces are joined in order. Where a piece starts the landmarks come from a fresh
/// detection and unsmoothed, as on a video's first frame, instead of from the previous frame.
pub fn track_video_cancellable(path: &Path, opts: &PoseOptions, progress: Progress<'_>, cancel: &std::sync::atomic::AtomicBool) -> Result<(Sequence, RunStats)> {
    use std::sync::atomic::Ordering::Relaxed;
    let start = std::time::Instant::now();
    let info = video::probe(path)?;
    let fps = info.fps.unwrap_or(30.0);
    let (first, last) = opts.frames.unwrap_or((0, usize::MAX));
    if let Some(n) = info.num_frames {
        if first >= n {
            return Err(Error::new(path, format!("frame range starts at {first} but the video has {n} frames")));
        }
    }
    let estimated_end = info.estimated_frames().map(|n| n.min(last.saturating_add(1)));
    let total = info.num_frames.map(|n| n.min(last.saturating_add(1)).saturating_sub(first));
    let starts = estimated_end.map(|e| segment_starts(first, e)).unwrap_or_else(|| vec![first]);
    // A missing model is one error, not one per piece.
    PoseTracker::new(opts, fps)?;
    let stop = std::sync::atomic::AtomicBool::new(false);
    let warm_detections = std::sync::atomic::AtomicUsize::new(0);
    // One piece: frames start..end through its own decoder and tracker, each sent as it is done,
    // then its error if it failed.
    type Msg = (usize, Result<(usize, FramePose)>);
    let piece = |k: usize, from: usize, to: usize, tx: std::sync::mpsc::Sender<Msg>| {
        let run = || -> Result<()> {
            let mut tracker = PoseTracker::new(opts, fps)?;
            let warm = if k == 0 { from } else { from.saturating_sub(WARM_UP_FRAMES) };
            let mut reader = FrameReader::open_at(path, &info, opts.roi, warm)?;
            while let Some((i, img)) = reader.next_frame()? {
                if i >= to || stop.load(Relaxed) || cancel.load(Relaxed) {
                    break;
                }
                let r = tracker.process(i, &img)?;
                if i < from {
                    warm_detections.fetch_add(r.detector_ran as usize, Relaxed);
                    continue;
                }
                if tx.send((k, Ok((i, r)))).is_err() {
                    break;
                }
            }
            Ok(())
        };
        if let Err(e) = run() {
            let _ = tx.send((k, Err(e)));
        }
    };
    let mut pieces: Vec<Vec<(usize, FramePose)>> = vec![vec![]; starts.len()];
    let mut failure: Option<(usize, Error)> = None;
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::channel::<Msg>();
        for (k, &from) in starts.iter().enumerate() {
            let to = starts.get(k + 1).copied().unwrap_or(last.saturating_add(1));
            let tx = tx.clone();
            let piece = &piece;
            scope.spawn(move || piece(k, from, to, tx));
        }
        drop(tx);
        let mut done = 0;
        for (k, msg) in rx {
            match msg {
                Ok(f) => {
                    pieces[k].push(f);
                    done += 1;
                    progress(done, total);
                }
                Err(e) => {
                    stop.store(true, Relaxed);
                    if failure.as_ref().is_none_or(|(j, _)| k < *j) {
                        failure = Some((k, e));
                    }
                }
            }
        }
    });
    if cancel.load(Relaxed) {
        return Err(Error::new(path, "cancelled"));
    }
    if let Some((_, e)) = failure {
        return Err(e);
    }
    let (ox, oy) = opts.roi.map(|r| (r.x as f64, r.y as f64)).unwrap_or((0.0, 0.0));
    let j = Layout::BlazePose33.num_joints();
    let (mut xy, mut conf) = (vec![], vec![]);
    let mut stats = RunStats { frames: 0, detected: 0, detector_runs: warm_detections.into_inner(), dropped: 0, seconds: 0.0 };
    // A piece can end early only where the video does (its length was over-estimated); then
    // every later piece is empty.
    for ((i, r), expected) in pieces.into_iter().flatten().zip(first..) {
        if i != expected {
            return Err(Error::new(path, format!("the decoder skipped from frame {expected} to {i}")));
        }
        stats.frames += 1;
        stats.detector_runs += r.detector_ran as usize;
        match r.landmarks {
            Some(l) => {
                stats.detected += 1;
                for p in l {
                    xy.push([p[0] + ox, p[1] + oy]);
                    conf.push(p[2] as f32);
                }
            }
            None => {
                xy.extend(std::iter::repeat_n([f64::NAN; 2], j));
                conf.extend(std::iter::repeat_n(0f32, j));
            }
        }
    }
    if stats.frames == 0 {
        return Err(Error::new(path, format!("no frames in the range {first}-{}", if last == usize::MAX { String::new() } else { last.to_string() })));
    }
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let seq = Sequence::new(Layout::BlazePose33, xy, conf, CoordSpace::Pixels)
        .map_err(|e| Error::new(path, e.to_string()))?
        .with_fps(info.fps)
        .with_source(SourceMeta {
            name,
            path: Some(path.display().to_string()),
            format: format!("video_blazepose_{}", opts.model.name()),
            image_size: Some([info.width, info.height]),
            first_frame: first,
        });
    stats.seconds = start.elapsed().as_secs_f64();
    Ok((seq, stats))
}

/// One frame of [`track_live`], in the source's order.
#[derive(Clone, Debug, PartialEq)]
pub enum LiveFrame {
    /// The 33 landmarks (x, y in full-frame pixels, visibility), or none where nobody was found.
    Pose(Option<Vec<[f64; 3]>>),
    /// A frame the tracker had no time for: a newer one had arrived while it was busy.
    Dropped,
}

/// Tracks a video file or a capture device (`/dev/video0`) frame by frame, calling
/// `on_frame(frame number, frame)` for every frame of the source in order. With `realtime` (and
/// always for a capture device) frames arrive at the source's own rate; a frame that a newer one
/// replaces while the tracker (or `on_frame`) is busy is given as [`LiveFrame::Dropped`] and
/// counted, so a slow machine falls behind by dropping frames, never by delay that grows.
/// `info` is the source's [`video::probe`] (the caller needs its frame rate first). Returns the
/// statistics.
pub fn track_live(
    path: &Path,
    info: &VideoInfo,
    opts: &PoseOptions,
    realtime: bool,
    on_frame: &mut dyn FnMut(usize, LiveFrame) -> Result<()>,
) -> Result<RunStats> {
    let start = std::time::Instant::now();
    let fps = info.fps.unwrap_or(30.0);
    let mut tracker = PoseTracker::new(opts, fps)?;
    let mut reader = FrameReader::open_live(path, info, opts.roi, realtime)?;
    let (ox, oy) = opts.roi.map(|r| (r.x as f64, r.y as f64)).unwrap_or((0.0, 0.0));
    let mut stats = RunStats { frames: 0, detected: 0, detector_runs: 0, dropped: 0, seconds: 0.0 };
    let mut track = |i: usize, img: &Image, stats: &mut RunStats| -> Result<LiveFrame> {
        let r = tracker.process(i, img)?;
        stats.frames += 1;
        stats.detector_runs += r.detector_ran as usize;
        stats.detected += r.landmarks.is_some() as usize;
        Ok(LiveFrame::Pose(r.landmarks.map(|l| l.into_iter().map(|p| [p[0] + ox, p[1] + oy, p[2]]).collect())))
    };
    if !(realtime || video::is_capture_device(path)) {
        while let Some((i, img)) = reader.next_frame()? {
            on_frame(i, track(i, &img, &mut stats)?)?;
        }
    } else {
        use std::sync::{Arc, Condvar, Mutex};
        // The newest decoded frame waits here; the decoding thread replaces it when the
        // tracker has not taken it yet.
        type Slot = (Option<(usize, Image)>, Option<Result<()>>);
        let slot: Arc<(Mutex<Slot>, Condvar)> = Arc::new((Mutex::new((None, None)), Condvar::new()));
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let feeder = {
            let (slot, stop) = (slot.clone(), stop.clone());
            std::thread::spawn(move || {
                let end = loop {
                    if stop.load(std::sync::atomic::Ordering::Relaxed) {
                        break Ok(());
                    }
                    match reader.next_frame() {
                        Ok(Some(f)) => {
                            let (m, cv) = &*slot;
                            m.lock().unwrap_or_else(|e| e.into_inner()).0 = Some(f);
                            cv.notify_one();
                        }
                        Ok(None) => break Ok(()),
                        Err(e) => break Err(e),
                    }
                };
                let (m, cv) = &*slot;
                m.lock().unwrap_or_else(|e| e.into_inner()).1 = Some(end);
                cv.notify_one();
            })
        };
        let mut next = 0usize;
        let result = loop {
            let (frame, end) = {
                let (m, cv) = &*slot;
                let mut g = m.lock().unwrap_or_else(|e| e.into_inner());
                while g.0.is_none() && g.1.is_none() {
                    g = cv.wait(g).unwrap_or_else(|e| e.into_inner());
                }
                (g.0.take(), if g.0.is_none() { g.1.take() } else { None })
            };
            if let Some((i, img)) = frame {
                let dropped = (next..i).try_for_each(|k| on_frame(k, LiveFrame::Dropped));
                stats.dropped += i - next;
                next = i + 1;
                if let Err(e) = dropped.and_then(|_| track(i, &img, &mut stats)).and_then(|f| on_frame(i, f)) {
                    break Err(e);
                }
            }
            if let Some(end) = end {
                break end;
            }
        };
        // On an error here the decoder stops at its next frame (its reader, dropped, ends ffmpeg).
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = feeder.join();
        result?;
    }
    if stats.frames == 0 {
        return Err(Error::new(path, "no frames"));
    }
    stats.seconds = start.elapsed().as_secs_f64();
    Ok(stats)
}

/// Reads a video as BlazePose-33 keypoints in full-frame pixels.
pub fn read_video_keypoints(path: &Path, opts: &PoseOptions) -> Result<Sequence> {
    track_video(path, opts, &mut |_, _| {}).map(|(s, _)| s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_share_the_work() {
        assert_eq!(segment_starts(0, 119), vec![0]);
        assert_eq!(segment_starts(0, 120), vec![0, 67]);
        assert_eq!(segment_starts(10, 130), vec![10, 77]);
        let s = segment_starts(0, 100_000);
        assert_eq!(s.len(), MAX_SEGMENTS);
        // Each piece's work (its own frames plus the warm-up of every piece but the first).
        let mut work: Vec<usize> = s.windows(2).map(|w| w[1] - w[0]).collect();
        work.push(100_000 - s[MAX_SEGMENTS - 1]);
        for w in work.iter_mut().skip(1) {
            *w += WARM_UP_FRAMES;
        }
        assert!(work.iter().max().unwrap() - work.iter().min().unwrap() <= MAX_SEGMENTS, "{work:?}");
        assert_eq!(segment_starts(5, 3), vec![5]);
    }

    #[test]
    fn frame_ranges() {
        assert_eq!(parse_frame_range("0-119"), Ok((0, 119)));
        assert_eq!(parse_frame_range("5"), Ok((5, 5)));
        assert_eq!(parse_frame_range("10-"), Ok((10, usize::MAX)));
        assert!(parse_frame_range("9-3").unwrap_err().contains("before"));
        assert!(parse_frame_range("x-3").is_err());
    }

    #[test]
    fn video_extensions() {
        assert!(is_video_path(Path::new("a/b.MP4")));
        assert!(is_video_path(Path::new("c.webm")));
        assert!(!is_video_path(Path::new("c.json")));
    }

    #[test]
    fn missing_model_is_a_one_line_error() {
        let dir = tempfile::tempdir().unwrap();
        let opts = PoseOptions { model_dir: Some(dir.path().to_path_buf()), ..Default::default() };
        let e = PoseTracker::new(&opts, 30.0).err().unwrap().to_string();
        assert!(e.contains("pose_detection.tflite") && e.contains("cannot read model"), "{e}");
        assert!(!e.contains('\n'));
    }

    #[test]
    fn corrupt_model_is_a_one_line_error() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("pose_detection.tflite"), b"not a model at all").unwrap();
        let e = model::load_plan(&dir.path().join("pose_detection.tflite")).err().unwrap().to_string();
        assert!(e.contains("cannot convert model"), "{e}");
    }
}
