//! Video input through `ffprobe` / `ffmpeg` subprocesses: raw RGB frames on a pipe.

use pmc_io::{Error, Result};
use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// What `ffprobe` says about the first video stream.
#[derive(Clone, Debug, PartialEq)]
pub struct VideoInfo {
    pub width: u32,
    pub height: u32,
    /// Frames per second (the stream's average frame rate, else its nominal rate).
    pub fps: Option<f64>,
    /// Frame count when the container records it.
    pub num_frames: Option<usize>,
    /// The container's duration in seconds, when it records one.
    pub duration: Option<f64>,
}

impl VideoInfo {
    /// The frame count, else the duration times the frame rate (rounded), else `None`.
    pub fn estimated_frames(&self) -> Option<usize> {
        self.num_frames.or_else(|| match (self.duration, self.fps) {
            (Some(d), Some(f)) if d.is_finite() && d > 0.0 && d * f < 1e9 => Some((d * f).round() as usize),
            _ => None,
        })
    }
}

/// An RGB8 image, row-major, 3 bytes per pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

/// A pixel rectangle `x, y, w, h` (the region of interest).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Roi {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

impl std::str::FromStr for Roi {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Roi, String> {
        let v: Vec<&str> = s.split(',').map(str::trim).collect();
        if v.len() != 4 {
            return Err(format!("bad region of interest '{s}' (expected x,y,w,h in pixels)"));
        }
        let mut n = [0u32; 4];
        for (k, p) in v.iter().enumerate() {
            n[k] = p.parse().map_err(|_| format!("bad region of interest '{s}': '{p}' is not a whole number of pixels"))?;
        }
        if n[2] < 16 || n[3] < 16 {
            return Err(format!("bad region of interest '{s}': width and height must be at least 16 pixels"));
        }
        Ok(Roi { x: n[0], y: n[1], w: n[2], h: n[3] })
    }
}

fn spawn_error(path: &Path, tool: &str, e: std::io::Error) -> Error {
    if e.kind() == std::io::ErrorKind::NotFound {
        Error::new(path, format!("cannot decode video: `{tool}` not found on PATH (install ffmpeg, e.g. `apt-get install -y ffmpeg`)"))
    } else {
        Error::new(path, format!("cannot run `{tool}`: {e}"))
    }
}

fn parse_rate(s: &str) -> Option<f64> {
    let (a, b) = s.split_once('/').unwrap_or((s, "1"));
    let (a, b): (f64, f64) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
    (a > 0.0 && b > 0.0).then(|| a / b)
}

/// Whether `path` names a capture device (`/dev/video0`), read through ffmpeg's `v4l2` input.
pub fn is_capture_device(path: &Path) -> bool {
    path.starts_with("/dev/")
}

/// ffmpeg's input options for `path`: the `v4l2` demuxer for a capture device, and with
/// `realtime` a file is read at its own frame rate (`-re`).
fn input_args(path: &Path, realtime: bool) -> Vec<&'static str> {
    if is_capture_device(path) {
        vec!["-f", "v4l2"]
    } else if realtime {
        vec!["-re"]
    } else {
        vec![]
    }
}

/// Size, frame rate and frame count of the first video stream.
pub fn probe(path: &Path) -> Result<VideoInfo> {
    if is_capture_device(path) {
        if !path.exists() {
            return Err(Error::new(path, "no such capture device"));
        }
    } else if !path.is_file() {
        return Err(Error::new(path, "no such file"));
    }
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-show_entries", "stream=width,height,avg_frame_rate,r_frame_rate,nb_frames:format=duration", "-of", "json"])
        .args(input_args(path, false))
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| spawn_error(path, "ffprobe", e))?;
    if !out.status.success() {
        let line = last_lines(&out.stderr).unwrap_or_else(|| format!("ffprobe exited with {}", out.status));
        return Err(Error::new(path, format!("not a readable video: {line}")));
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| Error::new(path, format!("unreadable ffprobe output: {e}")))?;
    let s = v.get("streams").and_then(|s| s.get(0)).ok_or_else(|| Error::new(path, "no video stream"))?;
    let dim = |k: &str| s.get(k).and_then(|x| x.as_u64()).filter(|&x| x > 0 && x < 1 << 16);
    let (width, height) = match (dim("width"), dim("height")) {
        (Some(w), Some(h)) => (w as u32, h as u32),
        _ => return Err(Error::new(path, "video stream without a valid frame size")),
    };
    let rate = |k: &str| s.get(k).and_then(|x| x.as_str()).and_then(parse_rate);
    let fps = rate("avg_frame_rate").or_else(|| rate("r_frame_rate"));
    let num_frames = s.get("nb_frames").and_then(|x| x.as_str()).and_then(|x| x.parse().ok());
    let duration = v.get("format").and_then(|f| f.get("duration")).and_then(|x| x.as_str()).and_then(|x| x.parse::<f64>().ok());
    Ok(VideoInfo { width, height, fps, num_frames, duration })
}

/// The last (at most two) non-empty lines of a tool's stderr, joined by `; ` (the error ffmpeg
/// ends on comes last), or `None` when it said nothing.
fn last_lines(stderr: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(stderr);
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    (!lines.is_empty()).then(|| lines[lines.len().saturating_sub(2)..].join("; "))
}

/// A running `ffmpeg` decoder that yields RGB frames (optionally cropped to a region).
pub struct FrameReader {
    child: Child,
    path: std::path::PathBuf,
    width: usize,
    height: usize,
    index: usize,
    /// The first frame this reader returns (see [`FrameReader::open_at`]).
    start: usize,
    done: bool,
}

impl FrameReader {
    /// Starts decoding `path`; with `roi`, ffmpeg crops each frame to it (clipped to the frame).
    pub fn open(path: &Path, info: &VideoInfo, roi: Option<Roi>) -> Result<FrameReader> {
        FrameReader::open_live(path, info, roi, false)
    }

    /// [`FrameReader::open`] whose first frame is frame number `start` (counted in decoding
    /// order, as [`FrameReader::next_frame`] numbers them: ffmpeg decodes and drops the frames
    /// before it). A `start` past the end gives no frames, not an error.
    pub fn open_at(path: &Path, info: &VideoInfo, roi: Option<Roi>, start: usize) -> Result<FrameReader> {
        FrameReader::spawn(path, info, roi, false, start)
    }

    /// [`FrameReader::open`] for live use: a capture device (`/dev/video0`), or with `realtime`
    /// a file decoded no faster than its own frame rate.
    pub fn open_live(path: &Path, info: &VideoInfo, roi: Option<Roi>, realtime: bool) -> Result<FrameReader> {
        FrameReader::spawn(path, info, roi, realtime, 0)
    }

    fn spawn(path: &Path, info: &VideoInfo, roi: Option<Roi>, realtime: bool, start: usize) -> Result<FrameReader> {
        // OpenCV (and so most Python MediaPipe pipelines) converts YUV with the BT.601 matrix
        // whatever the stream's tag says; do the same so keypoints match theirs.
        let (mut w, mut h) = (info.width, info.height);
        let mut filter = if start > 0 { format!("select=gte(n\\,{start}),") } else { String::new() };
        filter.push_str("scale=in_color_matrix=bt601:flags=bicubic");
        if let Some(r) = roi {
            if r.x >= info.width || r.y >= info.height {
                return Err(Error::new(
                    path,
                    format!("region of interest {},{},{},{} lies outside the {}x{} frame", r.x, r.y, r.w, r.h, info.width, info.height),
                ));
            }
            w = r.w.min(info.width - r.x);
            h = r.h.min(info.height - r.y);
            filter.push_str(&format!(",crop={w}:{h}:{}:{}", r.x, r.y));
        }
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-v", "error", "-nostdin"]).args(input_args(path, realtime)).arg("-i").arg(path).args(["-map", "0:v:0", "-fps_mode", "passthrough"]);
        cmd.args(["-vf", &filter]);
        cmd.args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"]);
        let child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| spawn_error(path, "ffmpeg", e))?;
        Ok(FrameReader { child, path: path.to_path_buf(), width: w as usize, height: h as usize, index: start, start, done: false })
    }

    /// Size of the frames this reader returns.
    pub fn frame_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The next frame and its number, or `None` at the end of the stream.
    pub fn next_frame(&mut self) -> Result<Option<(usize, Image)>> {
        if self.done {
            return Ok(None);
        }
        let n = self.width * self.height * 3;
        let mut data = vec![0u8; n];
        let stdout = self.child.stdout.as_mut().ok_or_else(|| Error::new(&self.path, "ffmpeg output closed"))?;
        let mut got = 0;
        while got < n {
            match stdout.read(&mut data[got..]) {
                Ok(0) => break,
                Ok(k) => got += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::new(&self.path, format!("reading decoded frames: {e}"))),
            }
        }
        if got < n {
            self.done = true;
            let status = self.child.wait().map_err(|e| Error::new(&self.path, format!("ffmpeg: {e}")))?;
            let mut err = String::new();
            if let Some(mut s) = self.child.stderr.take() {
                let _ = s.read_to_string(&mut err);
            }
            let line = last_lines(err.as_bytes());
            if !status.success() || (self.index == 0 && self.start == 0 && got == 0) {
                let why = line.unwrap_or_else(|| format!("ffmpeg exited with {status}"));
                return Err(Error::new(&self.path, format!("cannot decode video at frame {}: {why}", self.index)));
            }
            return Ok(None);
        }
        let i = self.index;
        self.index += 1;
        Ok(Some((i, Image { width: self.width, height: self.height, data })))
    }
}

impl Drop for FrameReader {
    fn drop(&mut self) {
        if !self.done {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roi_parsing() {
        assert_eq!("360,0,640,600".parse::<Roi>().unwrap(), Roi { x: 360, y: 0, w: 640, h: 600 });
        assert!("360,0,640".parse::<Roi>().unwrap_err().contains("x,y,w,h"));
        assert!("a,0,640,600".parse::<Roi>().unwrap_err().contains("'a'"));
        assert!("0,0,-5,600".parse::<Roi>().is_err());
        assert!("0,0,4,600".parse::<Roi>().unwrap_err().contains("at least"));
    }

    #[test]
    fn rates() {
        assert_eq!(parse_rate("30/1"), Some(30.0));
        assert!((parse_rate("30000/1001").unwrap() - 29.97).abs() < 0.01);
        assert_eq!(parse_rate("0/0"), None);
    }
}
