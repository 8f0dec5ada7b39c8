//! The keypoint stream of `pmc describe --live -`: JSON Lines, one frame per line.
//!
//! ```text
//! {"layout": "blazepose33", "fps": 30}
//! {"t": 0.000, "keypoints": [[412.0, 118.5, 0.98], [415.2, 109.0, 0.97], ...]}
//! {"t": 0.033, "keypoints": [[412.3, 118.9, 0.98], null, ...]}
//! {"t": 0.100, "keypoints": null}
//! ```
//!
//! * The first line may be a header: `layout` (a layout name, as `pmc info` lists them) and
//!   `fps` (frames per second), both optional. Without a layout, the first frame's joint count
//!   decides (33 BlazePose, 17 COCO, 25 BODY_25, 26 Halpe, 16 DeepMimic, 13 common-13; Penn-13
//!   only by name); without `fps`, 30.
//! * A frame: `t`, its time stamp in seconds (finite, increasing), and `keypoints`, one entry per
//!   joint: `[x, y]` or `[x, y, confidence]` (confidence in [0, 1], default 1), or `null` for a
//!   missing joint; `keypoints` null or `[]` is a frame without a person. Coordinates in any
//!   consistent unit (pixels, normalised).
//! * Frames are numbered by time: frame `round((t - t0) * fps)`. A time stamp that skips frames
//!   (dropped frames) fills them as frames without a person, at most [`MAX_GAP_S`] seconds of
//!   them.
//! * A line that breaks these rules is an error naming the line; the reader of the stream
//!   (`pmc describe --live`) reports it and goes on with the next line.

use pmc_motion::Layout;
use serde_json::Value;

/// The most seconds of missing frames a time-stamp gap fills; a longer gap is filled with this
/// many and the stream goes on from there.
pub const MAX_GAP_S: f64 = 10.0;

/// Frames per second of a stream without an `fps` header.
pub const DEFAULT_FPS: f64 = 30.0;

/// One frame's keypoints: positions (NaN where missing) and confidences (0 where missing).
#[derive(Clone, Debug, PartialEq)]
pub struct StreamFrame {
    pub xy: Vec<[f64; 2]>,
    pub conf: Vec<f32>,
}

/// What a line of the stream gave.
#[derive(Clone, Debug, PartialEq)]
pub enum StreamItem {
    /// The header line.
    Header,
    /// Frames to push, in order: `missing` frames without a person (a gap in the time stamps),
    /// then the frame itself (`None`: nobody in it).
    Frames { missing: usize, frame: Option<StreamFrame> },
}

/// Parses a keypoint stream line by line, keeping the layout, rate and clock.
#[derive(Clone, Debug, Default)]
pub struct StreamReader {
    layout: Option<Layout>,
    fps: Option<f64>,
    /// Time stamp of frame 0 and the last frame number given.
    t0: Option<f64>,
    last: Option<i64>,
    lines: usize,
}

impl StreamReader {
    pub fn new() -> StreamReader {
        StreamReader::default()
    }

    /// The layout, once the header or the first frame fixed it.
    pub fn layout(&self) -> Option<Layout> {
        self.layout
    }

    /// Frames per second (the header's, else [`DEFAULT_FPS`]).
    pub fn fps(&self) -> f64 {
        self.fps.unwrap_or(DEFAULT_FPS)
    }

    /// Lines read so far (the number of the line last given to [`StreamReader::line`]).
    pub fn line_number(&self) -> usize {
        self.lines
    }

    /// Reads the next line. An error leaves the reader as it was (but for the line count), so
    /// the stream can go on.
    pub fn line(&mut self, text: &str) -> Result<Option<StreamItem>, String> {
        self.lines += 1;
        let text = text.trim();
        if text.is_empty() {
            return Ok(None);
        }
        let v: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
        let obj = v.as_object().ok_or("not a JSON object")?;
        if obj.contains_key("layout") || obj.contains_key("fps") {
            if obj.contains_key("keypoints") {
                return Err("a header (layout, fps) and a frame (keypoints) on one line".into());
            }
            if self.t0.is_some() || self.layout.is_some() {
                return Err("a header after the stream started (only the first line may be one)".into());
            }
            let layout = match obj.get("layout") {
                None | Some(Value::Null) => None,
                Some(Value::String(s)) => Some(Layout::from_name(s).ok_or_else(|| format!("unknown layout '{s}'"))?),
                Some(_) => return Err("\"layout\" is not a string".into()),
            };
            let fps = match obj.get("fps") {
                None | Some(Value::Null) => None,
                Some(x) => Some(x.as_f64().filter(|f| f.is_finite() && *f > 0.0 && *f <= 1000.0).ok_or("\"fps\" is not a number in (0, 1000]")?),
            };
            self.layout = layout;
            self.fps = fps;
            return Ok(Some(StreamItem::Header));
        }
        let t = obj.get("t").ok_or("no time stamp \"t\"")?.as_f64().filter(|t| t.is_finite()).ok_or("\"t\" is not a finite number")?;
        let frame = match obj.get("keypoints") {
            None => return Err("no \"keypoints\"".into()),
            Some(Value::Null) => None,
            Some(Value::Array(a)) if a.is_empty() => None,
            Some(Value::Array(a)) => Some(self.keypoints(a)?),
            Some(_) => return Err("\"keypoints\" is not an array or null".into()),
        };
        let fps = self.fps();
        let t0 = self.t0.unwrap_or(t);
        let n = ((t - t0) * fps).round();
        if n.abs() >= 1e12 {
            return Err(format!("time stamp {t} is too far from the first ({t0})"));
        }
        let n = n as i64;
        if let Some(last) = self.last {
            if n <= last {
                return Err(format!("time stamp {t} s is not after the previous frame's (frame {last} at {fps} fps)"));
            }
        }
        let missing = match self.last {
            Some(last) => ((n - last - 1) as f64).min(MAX_GAP_S * fps) as usize,
            None => 0,
        };
        // A long gap is cut: the clock moves on so the next stamps stay in step.
        let n = match self.last {
            Some(last) => last + missing as i64 + 1,
            None => n,
        };
        self.t0 = Some(t0 + ((((t - t0) * fps).round() as i64 - n) as f64) / fps);
        self.last = Some(n);
        // Fix the layout from the first frame only once the line is known to be good.
        if let Some(f) = &frame {
            if self.layout.is_none() {
                self.layout = Layout::from_num_joints(f.xy.len());
            }
        }
        Ok(Some(StreamItem::Frames { missing, frame }))
    }

    fn keypoints(&self, a: &[Value]) -> Result<StreamFrame, String> {
        let layout = match self.layout {
            Some(l) => l,
            None => Layout::from_num_joints(a.len()).ok_or_else(|| {
                format!("{} keypoints is no known layout (33, 17, 25, 26, 16 or 13; or name it in a header line)", a.len())
            })?,
        };
        if a.len() != layout.num_joints() {
            return Err(format!("{} keypoints for the {} joints of {}", a.len(), layout.num_joints(), layout.describe()));
        }
        let names = layout.joint_names();
        let mut xy = Vec::with_capacity(a.len());
        let mut conf = Vec::with_capacity(a.len());
        for (j, p) in a.iter().enumerate() {
            let bad = |why: &str| format!("keypoint {j} ({}): {why}", names[j]);
            match p {
                Value::Null => {
                    xy.push([f64::NAN; 2]);
                    conf.push(0.0);
                }
                Value::Array(v) if v.len() == 2 || v.len() == 3 => {
                    let num = |k: usize| v[k].as_f64().filter(|x| x.is_finite());
                    let (x, y) = match (num(0), num(1)) {
                        (Some(x), Some(y)) => (x, y),
                        _ => return Err(bad("x and y must be finite numbers")),
                    };
                    let c = if v.len() == 3 { num(2).filter(|c| (0.0..=1.0).contains(c)).ok_or_else(|| bad("confidence must be in [0, 1]"))? } else { 1.0 };
                    if c == 0.0 {
                        xy.push([f64::NAN; 2]);
                    } else {
                        xy.push([x, y]);
                    }
                    conf.push(c as f32);
                }
                _ => return Err(bad("expected [x, y], [x, y, confidence] or null")),
            }
        }
        Ok(StreamFrame { xy, conf })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: f64, n: usize) -> String {
        let kp: Vec<String> = (0..n).map(|j| format!("[{}, {}, 0.9]", 100 + j, 200 + j)).collect();
        format!("{{\"t\": {t}, \"keypoints\": [{}]}}", kp.join(", "))
    }

    #[test]
    fn header_frames_gaps_and_errors() {
        let mut r = StreamReader::new();
        assert_eq!(r.line("{\"layout\": \"coco17\", \"fps\": 10}").unwrap(), Some(StreamItem::Header));
        assert_eq!(r.layout(), Some(Layout::Coco17));
        match r.line(&frame(5.0, 17)).unwrap() {
            Some(StreamItem::Frames { missing: 0, frame: Some(f) }) => {
                assert_eq!(f.xy[3], [103.0, 203.0]);
                assert_eq!(f.conf[3], 0.9);
            }
            other => panic!("{other:?}"),
        }
        // 0.3 s later at 10 fps: two dropped frames.
        assert!(matches!(r.line(&frame(5.3, 17)).unwrap(), Some(StreamItem::Frames { missing: 2, frame: Some(_) })));
        assert!(matches!(r.line("{\"t\": 5.4, \"keypoints\": null}").unwrap(), Some(StreamItem::Frames { missing: 0, frame: None })));
        // Errors name what is wrong and leave the clock as it was.
        assert!(r.line(&frame(5.4, 17)).unwrap_err().contains("not after"));
        assert!(r.line(&frame(5.5, 33)).unwrap_err().contains("33 keypoints for the 17 joints"));
        assert!(r.line("{\"t\": 5.5, \"keypoints\": [[1, 2, 3]]}").unwrap_err().contains("17 joints"));
        assert!(r.line("{\"t\": \"x\", \"keypoints\": null}").unwrap_err().contains("\"t\""));
        assert!(r.line("{\"t\": 5.5}").unwrap_err().contains("keypoints"));
        assert!(r.line("[1, 2]").unwrap_err().contains("object"));
        assert!(r.line("{\"t\": 5.5, ").unwrap_err().contains("not JSON"));
        assert!(r.line("{\"fps\": 30}").unwrap_err().contains("header after"));
        let mut bad = frame(5.5, 17);
        bad = bad.replacen("0.9]", "1.5]", 1);
        assert!(r.line(&bad).unwrap_err().contains("keypoint 0 (nose): confidence"));
        assert!(matches!(r.line(&frame(5.5, 17)).unwrap(), Some(StreamItem::Frames { missing: 0, frame: Some(_) })));
        assert_eq!(r.line("  ").unwrap(), None);
        assert_eq!(r.line_number(), 15);
        // A long gap is cut to MAX_GAP_S and the clock follows.
        assert!(matches!(r.line(&frame(100.0, 17)).unwrap(), Some(StreamItem::Frames { missing: 100, .. })));
        assert!(matches!(r.line(&frame(100.1, 17)).unwrap(), Some(StreamItem::Frames { missing: 0, .. })));
    }

    /// Mutated real-looking lines (bit flips, truncations, inserted bytes and numbers) never
    /// panic, and every error is one line; the reader goes on after each.
    #[test]
    fn mutated_lines_are_errors_or_frames_never_panics() {
        let mut rng = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            rng ^= rng >> 12;
            rng ^= rng << 25;
            rng ^= rng >> 27;
            rng.wrapping_mul(0x2545_F491_4F6C_DD1D)
        };
        let mut r = StreamReader::new();
        r.line("{\"layout\": \"coco17\", \"fps\": 30}").unwrap();
        let (mut ok, mut bad) = (0, 0);
        for i in 0..4000 {
            let mut b = frame(i as f64 / 30.0, 17).into_bytes();
            for _ in 0..1 + next() % 3 {
                if b.is_empty() {
                    b.push(b'{');
                }
                let k = (next() % b.len() as u64) as usize;
                match next() % 5 {
                    0 => b[k] ^= 1 << (next() % 8),
                    1 => b.truncate(k),
                    2 => b.insert(k, b"{}[],:\"0-.e9n\n\xff"[(next() % 15) as usize]),
                    3 => {
                        let w = ["1e999", "-1", "NaN", "null", "[]", "2", "1e308", "\"x\""][(next() % 8) as usize];
                        b.splice(k..k, w.bytes());
                    }
                    _ => b.truncate(b.len().saturating_sub(1)),
                }
            }
            match r.line(&String::from_utf8_lossy(&b)) {
                Ok(_) => ok += 1,
                Err(e) => {
                    assert!(!e.contains('\n') && !e.is_empty(), "{e:?}");
                    bad += 1;
                }
            }
        }
        assert!(ok > 50 && bad > 100, "{ok} good, {bad} bad");
    }

    #[test]
    fn layout_from_the_first_frame_and_missing_joints() {
        let mut r = StreamReader::new();
        assert!(r.line("{\"t\": 0, \"keypoints\": [[1, 2]]}").unwrap_err().contains("no known layout"));
        assert_eq!(r.layout(), None);
        let mut kp = vec!["[1.0, 2.0]".to_string(); 13];
        kp[2] = "null".into();
        kp[4] = "[5, 6, 0]".into();
        let line = format!("{{\"t\": 0, \"keypoints\": [{}]}}", kp.join(","));
        match r.line(&line).unwrap() {
            Some(StreamItem::Frames { frame: Some(f), .. }) => {
                assert!(f.xy[2][0].is_nan() && f.conf[2] == 0.0);
                assert!(f.xy[4][0].is_nan() && f.conf[4] == 0.0);
                assert_eq!((f.xy[0], f.conf[0]), ([1.0, 2.0], 1.0));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(r.layout(), Some(Layout::Common13));
        assert_eq!(r.fps(), DEFAULT_FPS);
        assert!(StreamReader::new().line("{\"layout\": \"nope\"}").unwrap_err().contains("unknown layout"));
        assert!(StreamReader::new().line("{\"fps\": -3}").unwrap_err().contains("fps"));
    }
}
