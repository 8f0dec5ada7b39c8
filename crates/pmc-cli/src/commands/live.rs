//! `pmc describe --live`: the live describer over a keypoint stream on stdin, a keypoint file, a
//! video file or a capture device; one line per event as it happens, then the program.

use anyhow::{bail, Context as _, Result};
use pmc_describe::live::{Change, LiveEvent};
use pmc_describe::{Describer, Description, LiveDescriber, LiveParams};
use pmc_io::{Format, StreamItem, StreamReader};
use pmc_motion::{CoordSpace, Layout};
use std::io::{BufRead, Write};
use std::path::Path;

/// Where the frames come from.
pub enum Source<'a> {
    /// JSON Lines on stdin (`-`).
    Stdin,
    /// A video file or a capture device, through the pose front end.
    Video { path: &'a Path, opts: pmc_pose::PoseOptions, realtime: bool },
    /// A keypoint file or dataset in any format pmc reads, at full speed.
    File { path: &'a Path, format: Format },
}

/// Prints events as they come (`json`: JSON Lines) and the final program of each stream.
struct Printer {
    json: bool,
    /// The stream's rate (`None`: unknown, times are given in frames).
    fps: Option<f64>,
    prefix: String,
}

impl Printer {
    fn events(&self, events: &[LiveEvent]) -> Result<()> {
        let mut out = std::io::stdout().lock();
        for e in events {
            let line = if self.json { serde_json::to_string(e)? } else { format!("{}{}", self.prefix, event_text(e, self.fps)) };
            writeln!(out, "{line}")?;
        }
        out.flush()?;
        Ok(())
    }

    fn program(&self, d: &Description) -> Result<()> {
        let line = if self.json {
            let mut v = serde_json::to_value(d)?;
            if let Some(o) = v.as_object_mut() {
                o.insert("event".into(), "program".into());
            }
            serde_json::to_string(&v)?
        } else {
            format!("{}program: {}", self.prefix, d.program_text(self.fps))
        };
        println!("{line}");
        Ok(())
    }
}

/// One event as a line of text: the stream time (or frame) it was printed at, then what happened.
fn event_text(e: &LiveEvent, fps: Option<f64>) -> String {
    let at = |f: usize| match fps {
        Some(r) => format!("{:.1} s", f as f64 / r),
        None => format!("frame {f}"),
    };
    let span = |a: usize, b: usize| match fps {
        Some(r) => format!("{:.1}-{:.1} s", a as f64 / r, b as f64 / r),
        None => format!("frames {a}-{b}"),
    };
    let what = match e {
        LiveEvent::Repetition { concept, start_frame, end_frame, count, .. } => format!("{concept} {count}  ({})", span(*start_frame, *end_frame)),
        LiveEvent::BlockStart { concept, start_frame, .. } => format!("{concept} started at {}", at(*start_frame)),
        LiveEvent::BlockEnd { concept, start_frame, end_frame, count, .. } => format!("{concept} x{count} ended  ({})", span(*start_frame, *end_frame)),
        LiveEvent::Revision { concept, start_frame, end_frame, change, reported, .. } => match (change, reported) {
            (Change::Renamed, Some(r)) => format!("revised: {concept} ({}), reported as {}", span(*start_frame, *end_frame), r.concept),
            (Change::Added, _) => format!("revised: one more {concept} ({})", span(*start_frame, *end_frame)),
            _ => format!("revised: the {concept} at {} is not a repetition", span(*start_frame, *end_frame)),
        },
    };
    format!("{:>9}  {what}", at(e.emitted_at_frame()))
}

/// Runs the live describer over `source`.
pub fn run(source: Source, describer: &Describer, json: bool) -> Result<()> {
    let params = LiveParams::default();
    match source {
        Source::Stdin => stdin(describer, params, json),
        Source::File { path, format } => {
            let ds = super::common::read(path, format)?;
            let several = ds.len() > 1;
            for it in &ds.items {
                let s = &it.sequence;
                let name = s.source.name.clone();
                let p = Printer { json, fps: s.fps, prefix: if several { format!("{name}: ") } else { String::new() } };
                let mut live = LiveDescriber::new(describer.clone(), s.layout(), s.space, s.fps, params)?.named(&name);
                for t in 0..s.num_frames() {
                    p.events(&live.push(s.frame(t), s.frame_conf(t)).with_context(|| name.clone())?)?;
                }
                let (events, d) = live.finish().with_context(|| name.clone())?;
                p.events(&events)?;
                p.program(&d)?;
            }
            Ok(())
        }
        Source::Video { path, opts, realtime } => {
            let info = pmc_pose::video::probe(path)?;
            let fps = info.fps;
            let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let p = Printer { json, fps: Some(fps.unwrap_or(30.0)), prefix: String::new() };
            let mut live = LiveDescriber::new(describer.clone(), Layout::BlazePose33, CoordSpace::Pixels, fps, params)?.named(&name);
            let mut fail: Option<anyhow::Error> = None;
            let res = pmc_pose::track_live(path, &info, &opts, realtime, &mut |_, f| {
                let ev = match f {
                    pmc_pose::LiveFrame::Pose(Some(lm)) => {
                        let xy: Vec<[f64; 2]> = lm.iter().map(|p| [p[0], p[1]]).collect();
                        let conf: Vec<f32> = lm.iter().map(|p| p[2] as f32).collect();
                        live.push(&xy, &conf)
                    }
                    _ => live.push_missing(),
                };
                match ev.map_err(anyhow::Error::from).and_then(|ev| p.events(&ev)) {
                    Ok(()) => Ok(()),
                    Err(e) => {
                        let msg = e.to_string();
                        fail = Some(e);
                        Err(pmc_io::Error::new(path, msg))
                    }
                }
            });
            if let Some(e) = fail {
                return Err(e);
            }
            let stats = res?;
            let (events, d) = live.finish()?;
            p.events(&events)?;
            p.program(&d)?;
            if realtime || pmc_pose::video::is_capture_device(path) {
                let n = stats.frames + stats.dropped;
                let how = if stats.dropped == 0 {
                    "none dropped: the pose front end kept up".to_string()
                } else {
                    format!("{} dropped ({:.1}%: the pose front end could not keep up)", stats.dropped, 100.0 * stats.dropped as f64 / n as f64)
                };
                eprintln!("pmc: {}: {n} frames at the source's rate, {how}", path.display());
            }
            Ok(())
        }
    }
}

/// The JSON Lines keypoint stream on stdin (`pmc_io::stream`): a malformed line is reported on
/// stderr with its number and skipped; the stream goes on.
fn stdin(describer: &Describer, params: LiveParams, json: bool) -> Result<()> {
    let mut reader = StreamReader::new();
    let mut live: Option<(LiveDescriber, Printer)> = None;
    let mut skipped = 0usize;
    let mut leading = 0usize;
    let mut buf = String::new();
    let input = std::io::stdin();
    let mut input = input.lock();
    loop {
        buf.clear();
        let n = input.read_line(&mut buf).context("stdin: reading the keypoint stream")?;
        if n == 0 {
            break;
        }
        let item = match reader.line(&buf) {
            Ok(Some(StreamItem::Frames { missing, frame })) => (missing, frame),
            Ok(_) => continue,
            Err(e) => {
                eprintln!("pmc: stdin line {}: {e}; line skipped", reader.line_number());
                skipped += 1;
                continue;
            }
        };
        let (mut missing, frame) = item;
        if live.is_none() {
            // The layout is known once a frame with a person came (or the header named it);
            // frames before it are pushed then, as frames without a person.
            let Some(layout) = reader.layout() else {
                leading += missing + 1;
                continue;
            };
            missing += leading;
            let fps = reader.fps();
            let d = LiveDescriber::new(describer.clone(), layout, CoordSpace::Pixels, Some(fps), params)?.named("stdin");
            live = Some((d, Printer { json, fps: Some(fps), prefix: String::new() }));
        }
        let (d, p) = live.as_mut().expect("set above");
        for _ in 0..missing {
            p.events(&d.push_missing()?)?;
        }
        let ev = match &frame {
            Some(f) => d.push(&f.xy, &f.conf),
            None => d.push_missing(),
        };
        p.events(&ev.with_context(|| format!("stdin line {}", reader.line_number()))?)?;
    }
    if skipped > 0 {
        eprintln!("pmc: stdin: {skipped} malformed line(s) skipped");
    }
    let Some((d, p)) = live else {
        bail!("stdin: no frame with keypoints in the stream{}", if skipped > 0 { " (every frame line was malformed)" } else { "" });
    };
    let (events, desc) = d.finish()?;
    p.events(&events)?;
    p.program(&desc)?;
    Ok(())
}
