//! End-to-end checks on the sports2d demo clip (BSD-3-Clause, in ../shared/data/sports2d_demo):
//! the keypoints of the man on the box must stay within 4 px (mean over the 33 landmarks, frames
//! where both detect) of MediaPipe 0.10.21's own output. Skipped, with the reason printed, when
//! the data or ffmpeg is absent.

use pmc_pose::{read_video_keypoints, ModelKind, PoseOptions};
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/sports2d_demo")
}

fn have_ffmpeg() -> bool {
    ["ffmpeg", "ffprobe"].iter().all(|t| std::process::Command::new(t).arg("-version").output().map(|o| o.status.success()).unwrap_or(false))
}

fn skip_reason() -> Option<String> {
    let d = data_dir();
    if !d.join("sports2d_demo.mp4").is_file() || !d.join("reference_keypoints_mediapipe_box_person.json").is_file() {
        return Some(format!("{} not found", d.display()));
    }
    if !have_ffmpeg() {
        return Some("ffmpeg/ffprobe not on PATH".into());
    }
    None
}

/// Per-frame mean distances (px, over the 33 landmarks) to the reference, frames where both detect.
fn frame_distances(seq: &pmc_motion::Sequence) -> Vec<f64> {
    let text = std::fs::read(data_dir().join("reference_keypoints_mediapipe_box_person.json")).unwrap();
    let r: serde_json::Value = serde_json::from_slice(&text).unwrap();
    let mut out = vec![];
    for f in r["frames"].as_array().unwrap() {
        let t = f["frame"].as_u64().unwrap() as usize - seq.source.first_frame;
        let Some(px) = f["image_px"].as_array() else { continue };
        if t >= seq.num_frames() || !seq.frame_detected(t) || px.len() != 33 {
            continue;
        }
        let mut sum = 0.0;
        for (j, q) in px.iter().enumerate() {
            let p = seq.get(t, j);
            sum += ((p[0] - q[0].as_f64().unwrap()).powi(2) + (p[1] - q[1].as_f64().unwrap()).powi(2)).sqrt();
        }
        out.push(sum / 33.0);
    }
    out
}

#[test]
fn full_model_matches_mediapipe_within_4px() {
    if let Some(why) = skip_reason() {
        eprintln!("skipping: {why}");
        return;
    }
    let opts = PoseOptions {
        model: ModelKind::Full,
        roi: Some("360,0,640,600".parse().unwrap()),
        frames: Some((0, 119)),
        ..Default::default()
    };
    let seq = read_video_keypoints(&data_dir().join("sports2d_demo.mp4"), &opts).unwrap();
    assert_eq!(seq.num_frames(), 120);
    assert_eq!(seq.fps, Some(30.0));
    assert_eq!(seq.source.image_size, Some([1768, 994]));
    let mut d = frame_distances(&seq);
    assert!(d[0] <= 1.0, "frame 0 (detector only) is {:.3} px from MediaPipe", d[0]);
    let n = d.len();
    let mean = d.iter().sum::<f64>() / n as f64;
    d.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let median = d[n / 2];
    eprintln!("distance to MediaPipe over {n} frames: mean {mean:.3} px, median frame {median:.3} px, worst {:.1} px", d[n - 1]);
    assert!(n >= 110, "person found in only {n} of 120 frames");
    // The target. Measured 1.56 px mean, 0.85 px median frame, worst frame 27 px (frame
    // 71, arms overhead, where the network's left/right call is on a knife edge).
    assert!(median <= 1.5, "median frame distance {median:.3} px > 1.5 px");
    assert!(mean <= 4.0, "mean distance {mean:.3} px > 4 px");
}

#[test]
fn frame_range_keeps_video_frame_numbers_and_bad_inputs_fail_cleanly() {
    if let Some(why) = skip_reason() {
        eprintln!("skipping: {why}");
        return;
    }
    let video = data_dir().join("sports2d_demo.mp4");
    let opts = PoseOptions { model: ModelKind::Lite, roi: Some("360,0,640,600".parse().unwrap()), frames: Some((100, 104)), ..Default::default() };
    let seq = read_video_keypoints(&video, &opts).unwrap();
    assert_eq!(seq.num_frames(), 5);
    assert_eq!(seq.source.first_frame, 100);
    // Keypoints are in full-frame pixels: the man on the box is inside the region.
    let nose = seq.get(0, 0);
    assert!(nose[0] > 360.0 && nose[0] < 1000.0 && nose[1] > 0.0 && nose[1] < 600.0, "{nose:?}");

    // Region outside the frame, range past the end, corrupt video: one-line errors naming the file.
    let far = PoseOptions { roi: Some("5000,0,100,100".parse().unwrap()), ..opts.clone() };
    let e = read_video_keypoints(&video, &far).unwrap_err().to_string();
    assert!(e.contains("sports2d_demo.mp4") && e.contains("outside"), "{e}");
    let late = PoseOptions { frames: Some((5000, 5010)), ..opts.clone() };
    let e = read_video_keypoints(&video, &late).unwrap_err().to_string();
    assert!(e.contains("230 frames"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("corrupt.mp4");
    std::fs::write(&bad, b"\x00\x00\x00\x18ftypmp42 definitely not a video").unwrap();
    let e = read_video_keypoints(&bad, &opts).unwrap_err().to_string();
    assert!(e.contains("corrupt.mp4") && !e.contains('\n'), "{e}");
    let e = read_video_keypoints(&dir.path().join("missing.mp4"), &opts).unwrap_err().to_string();
    assert!(e.contains("missing.mp4") && e.contains("no such file"), "{e}");
}

/// The committed fixture: frames 0-29 of the clip (stream copy, bit-identical frames) with the
/// matching reference frames. Runs wherever ffmpeg is installed (CI's `.ci/run` installs it).
#[test]
fn fixture_clip_video_to_keypoints() {
    if !have_ffmpeg() {
        eprintln!("skipping: ffmpeg/ffprobe not on PATH");
        return;
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let opts = PoseOptions { model: ModelKind::Full, roi: Some("360,0,640,600".parse().unwrap()), ..Default::default() };
    let seq = read_video_keypoints(&dir.join("sports2d_demo_f0-29.mp4"), &opts).unwrap();
    assert_eq!(seq.num_frames(), 30);
    assert_eq!(seq.layout(), pmc_motion::Layout::BlazePose33);
    assert_eq!(seq.space, pmc_motion::CoordSpace::Pixels);
    let text = std::fs::read(dir.join("sports2d_demo_f0-29_mediapipe.json")).unwrap();
    let r: serde_json::Value = serde_json::from_slice(&text).unwrap();
    let mut d = vec![];
    for f in r["frames"].as_array().unwrap() {
        let t = f["frame"].as_u64().unwrap() as usize;
        assert!(seq.frame_detected(t), "no person at frame {t}");
        let px = f["image_px"].as_array().unwrap();
        let s: f64 = (0..33)
            .map(|j| {
                let p = seq.get(t, j);
                ((p[0] - px[j][0].as_f64().unwrap()).powi(2) + (p[1] - px[j][1].as_f64().unwrap()).powi(2)).sqrt()
            })
            .sum();
        d.push(s / 33.0);
    }
    eprintln!("fixture distances: {:?}", d.iter().map(|x| (x * 100.0).round() / 100.0).collect::<Vec<_>>());
    assert!(d[0] <= 1.0, "frame 0 is {:.3} px from MediaPipe", d[0]);
    let mut s = d.clone();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    // Measured: median 0.5 px, worst 1.4 px.
    assert!(s[15] <= 1.0, "median frame distance {:.3} px", s[15]);
    assert!(s[29] <= 3.0, "worst frame distance {:.3} px", s[29]);
    // Deterministic: a second run gives the same keypoints.
    let again = read_video_keypoints(&dir.join("sports2d_demo_f0-29.mp4"), &opts).unwrap();
    assert_eq!(again.positions(), seq.positions());
}

/// The bundled sample (4 s, 120 frames; the container records no frame count, so the length is
/// estimated from its duration) is tracked in two pieces in parallel. The join must hold every
/// frame once, in order; the first piece is bit-identical to one tracker run from the start, the
/// second close to it (it starts 15 frames early from a detection). Runs wherever ffmpeg is.
#[test]
fn pieces_tracked_in_parallel_join_into_the_sequential_track() {
    if !have_ffmpeg() {
        eprintln!("skipping: ffmpeg/ffprobe not on PATH");
        return;
    }
    let video = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../samples/sports2d/sports2d_box.webm");
    let opts = PoseOptions::default();
    let info = pmc_pose::video::probe(&video).unwrap();
    assert_eq!((info.num_frames, info.estimated_frames()), (None, Some(120)));
    let starts = pmc_pose::segment_starts(0, 120);
    assert_eq!(starts.len(), 2);
    let (seq, stats) = pmc_pose::track_video(&video, &opts, &mut |_, _| {}).unwrap();
    assert_eq!((seq.num_frames(), stats.frames), (120, 120));
    assert_eq!(stats.detector_runs, 2, "one detection per piece");

    // One tracker over every frame, as before the pieces.
    let mut tracker = pmc_pose::PoseTracker::new(&opts, 30.0).unwrap();
    let mut reader = pmc_pose::FrameReader::open(&video, &info, None).unwrap();
    let mut whole = vec![];
    while let Some((i, img)) = reader.next_frame().unwrap() {
        whole.push(tracker.process(i, &img).unwrap().landmarks.expect("a person in every frame"));
    }
    assert_eq!(whole.len(), 120);
    let dist = |t: usize| (0..33).map(|j| ((seq.get(t, j)[0] - whole[t][j][0]).powi(2) + (seq.get(t, j)[1] - whole[t][j][1]).powi(2)).sqrt()).sum::<f64>() / 33.0;
    for t in 0..starts[1] {
        assert_eq!(dist(t), 0.0, "frame {t} of the first piece differs");
    }
    let second: Vec<f64> = (starts[1]..120).map(dist).collect();
    let mean = second.iter().sum::<f64>() / second.len() as f64;
    eprintln!("second piece vs one tracker: mean {mean:.2} px, per frame {:?}", second.iter().map(|d| (d * 10.0).round() / 10.0).collect::<Vec<_>>());
    // Where the arms pass overhead (frames 67-75) the left/right call is on a knife edge for any
    // tracker (frame 71 is also the one furthest from MediaPipe's own track); elsewhere the two
    // tracks agree within a pixel or two (measured: median 1.1 px, 0.87 of the frames within 5 px).
    let mut sorted = second.clone();
    sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let median = sorted[sorted.len() / 2];
    let within = second.iter().filter(|d| **d <= 5.0).count() as f64 / second.len() as f64;
    assert!(median <= 1.5 && within >= 0.8, "the second piece: median {median:.2} px from the sequential track, {within:.2} of frames within 5 px");

    // A reader that starts at a frame gives that frame first, numbered as in the whole video.
    let mut late = pmc_pose::FrameReader::open_at(&video, &info, None, starts[1]).unwrap();
    let mut all = pmc_pose::FrameReader::open(&video, &info, None).unwrap();
    let want = std::iter::from_fn(|| all.next_frame().unwrap()).find(|(i, _)| *i == starts[1]).unwrap();
    assert_eq!(late.next_frame().unwrap().unwrap(), want);
    let mut past = pmc_pose::FrameReader::open_at(&video, &info, None, 500).unwrap();
    assert_eq!(past.next_frame().unwrap(), None, "a start past the end gives no frames, not an error");
}
