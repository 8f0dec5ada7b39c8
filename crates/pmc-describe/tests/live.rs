//! The live describer ([`pmc_describe::live`]): events while frames come in, the final program,
//! chunking invariance, commits that never change, missing frames, bad input.
//! Release mode (`cargo test --release -p pmc-describe --test live`), bundled model and sample;
//! the longer inputs are RepCount videos joined end to end where `../shared/data/repcount_dev`
//! exists (the bundled sample repeated otherwise).

use pmc_describe::live::{evaluate, reported_program, Change, Reported};
use pmc_describe::{Block, DescribeError, Describer, Description, LiveDescriber, LiveEvent, LiveParams, Model, Repetition};
use pmc_motion::{CoordSpace, Item, Labels, Layout, Sequence};
use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn model() -> Model {
    Model::load_dir(&repo().join("models/default")).unwrap()
}

/// The bundled sample: 120 frames at 30 fps, `jump_jack x2`.
fn sample() -> Sequence {
    let p = repo().join("samples/sports2d/reference_keypoints_mediapipe_box_person.json");
    pmc_io::read_input(&p, pmc_io::Format::Auto).unwrap().items.remove(0).sequence
}

/// `../shared/data/repcount_dev`, or `None` after printing why the caller falls back or skips.
fn repcount() -> Option<pmc_motion::Dataset> {
    let ds = repo().join("../shared/data/repcount_dev");
    if !ds.exists() {
        eprintln!("{} not found (../shared/data is absent): the bundled sample stands in, or the RepCount check is skipped", ds.display());
        return None;
    }
    Some(pmc_io::read_repcount(&ds).unwrap())
}

/// `n` frames without a person, in `like`'s layout, space and rate.
fn nobody(like: &Sequence, n: usize) -> Sequence {
    let j = like.num_joints();
    Sequence::new(like.layout(), vec![[f64::NAN; 2]; n * j], vec![0.0; n * j], like.space).unwrap().with_fps(like.fps)
}

/// At least `min_frames` frames: RepCount videos (those with a person in at least 90% of their
/// frames) joined in index order, or the bundled sample repeated.
fn long_input(min_frames: usize) -> Sequence {
    let parts: Vec<Sequence> = match repcount() {
        Some(ds) => ds
            .items
            .into_iter()
            .map(|it| it.sequence)
            .filter(|s| (0..s.num_frames()).filter(|&t| s.frame_detected(t)).count() * 10 >= s.num_frames() * 9)
            .collect(),
        None => vec![sample()],
    };
    let mut long = parts[0].clone();
    let mut i = 1;
    while long.num_frames() < min_frames {
        long.concat(&parts[i % parts.len()]).unwrap();
        i += 1;
    }
    long.source.name = "long".into();
    long
}

fn live_for<'m>(d: &Describer<'m>, seq: &Sequence) -> LiveDescriber<'m> {
    live_with(d, seq, LiveParams::default())
}

fn live_with<'m>(d: &Describer<'m>, seq: &Sequence, params: LiveParams) -> LiveDescriber<'m> {
    LiveDescriber::new(d.clone(), seq.layout(), seq.space, seq.fps, params).unwrap().named(&seq.source.name)
}

/// How frames are pushed.
#[derive(Clone, Copy, Debug)]
enum Feed<'a> {
    /// `push`, one frame at a time.
    Frames,
    /// `push_sequence` of slices of these lengths, in turn (cycled).
    Chunks(&'a [usize]),
    /// `push_sequence` of the whole sequence.
    Whole,
}

/// A live run over a whole sequence.
struct Run {
    /// Every event in emission order, the ones `finish` returned last.
    events: Vec<LiveEvent>,
    /// For each event, the number of frames pushed when its push returned it (`None`: `finish`).
    came_at: Vec<Option<usize>>,
    fin: Description,
    max_buffered: usize,
    revisions: usize,
}

fn run(d: &Describer, seq: &Sequence, feed: Feed) -> Run {
    run_with(d, seq, feed, LiveParams::default())
}

fn run_with(d: &Describer, seq: &Sequence, feed: Feed, params: LiveParams) -> Run {
    let mut live = live_with(d, seq, params);
    let (mut events, mut came_at, mut max_buffered) = (Vec::new(), Vec::new(), 0);
    let n = seq.num_frames();
    match feed {
        Feed::Frames => {
            for t in 0..n {
                let ev = live.push(seq.frame(t), seq.frame_conf(t)).unwrap();
                for e in &ev {
                    // An event is made by the frame that was pushed last.
                    assert_eq!(e.emitted_at_frame(), t, "{e:?}");
                }
                came_at.extend(std::iter::repeat_n(Some(t + 1), ev.len()));
                events.extend(ev);
                assert_eq!(live.frames(), t + 1);
                max_buffered = max_buffered.max(live.buffered_frames());
            }
        }
        Feed::Chunks(lens) => {
            let (mut a, mut i) = (0, 0);
            while a < n {
                let b = (a + lens[i % lens.len()]).min(n);
                let ev = live.push_sequence(&seq.slice(a, b)).unwrap();
                came_at.extend(std::iter::repeat_n(Some(b), ev.len()));
                events.extend(ev);
                assert_eq!(live.frames(), b);
                max_buffered = max_buffered.max(live.buffered_frames());
                a = b;
                i += 1;
            }
        }
        Feed::Whole => {
            let ev = live.push_sequence(seq).unwrap();
            came_at.extend(std::iter::repeat_n(Some(n), ev.len()));
            events.extend(ev);
            max_buffered = live.buffered_frames();
        }
    }
    let revisions = live.revisions();
    let (tail, fin) = live.finish().unwrap();
    for e in &tail {
        assert_eq!(e.emitted_at_frame(), n.saturating_sub(1), "{e:?}");
    }
    came_at.extend(std::iter::repeat_n(None, tail.len()));
    let revisions = revisions + tail.iter().filter(|e| matches!(e, LiveEvent::Revision { .. })).count();
    events.extend(tail);
    Run { events, came_at, fin, max_buffered, revisions }
}

fn mid(s: usize, e: usize) -> usize {
    (s + e) / 2
}

/// The span an event is about.
fn span(e: &LiveEvent) -> (usize, usize) {
    match e {
        LiveEvent::Repetition { start_frame, end_frame, .. }
        | LiveEvent::BlockStart { start_frame, end_frame, .. }
        | LiveEvent::BlockEnd { start_frame, end_frame, .. }
        | LiveEvent::Revision { start_frame, end_frame, .. } => (*start_frame, *end_frame),
    }
}

/// (concept, start, end) of every repetition of a program, in order.
fn flat(program: &[Block]) -> Vec<(String, usize, usize)> {
    program.iter().flat_map(|b| b.repetitions.iter().map(move |r| (b.concept.clone(), r.start_frame, r.end_frame))).collect()
}

fn overlaps_half(a: (usize, usize), b: (usize, usize)) -> bool {
    let ov = a.1.min(b.1).saturating_sub(a.0.max(b.0));
    2 * ov >= (a.1 - a.0).min(b.1 - b.0).max(1)
}

/// A program of `n` frames: repetitions in order, not overlapping, inside the stream; blocks
/// consistent with their repetitions; neighbouring blocks of different concepts.
fn check_program(d: &Description, n: usize) {
    let what = d.program_text(None);
    assert_eq!(d.num_frames, n);
    let reps: Vec<&Repetition> = d.program.iter().flat_map(|b| &b.repetitions).collect();
    assert!(reps.iter().all(|r| r.start_frame < r.end_frame && r.end_frame <= n), "{what}: {reps:?}");
    assert!(reps.windows(2).all(|p| p[0].end_frame <= p[1].start_frame), "{what}: {reps:?}");
    for b in &d.program {
        assert_eq!(b.count, b.repetitions.len(), "{what}");
        assert!(b.count > 0, "{what}");
        assert_eq!((b.start_frame, b.end_frame), (b.repetitions[0].start_frame, b.repetitions[b.count - 1].end_frame), "{what}");
    }
    assert!(d.program.windows(2).all(|p| p[0].concept != p[1].concept), "{what}");
}

/// The events of a stream of `n` frames on their own: emission frames inside the stream and
/// non-decreasing; repetitions reported once complete; blocks open, count and close in turn
/// (every block closed at the end); repetitions reported after the middle of the last one
/// reported; revisions well formed.
fn check_events(events: &[LiveEvent], n: usize) {
    let mut last_at = 0;
    let mut open: Option<(String, usize, usize, usize)> = None;
    let mut last_rep_end: Option<usize> = None;
    for (i, e) in events.iter().enumerate() {
        let at = e.emitted_at_frame();
        assert!(at < n, "event {i} at frame {at} of {n}: {e:?}");
        assert!(at >= last_at, "event {i} at frame {at} after one at {last_at}: {e:?}");
        last_at = at;
        let (s, t) = span(e);
        assert!(s < t && t <= n, "event {i}: {e:?}");
        match e {
            LiveEvent::BlockStart { concept, start_frame, end_frame, .. } => {
                assert!(open.is_none(), "event {i}: a block starts inside {open:?}");
                open = Some((concept.clone(), *start_frame, *end_frame, 0));
                // Its first repetition comes with it.
                match events.get(i + 1) {
                    Some(LiveEvent::Repetition { concept: c, start_frame: a, end_frame: b, count: 1, .. }) => {
                        assert_eq!((c, a, b), (concept, start_frame, end_frame), "event {i}")
                    }
                    other => panic!("event {i}: {e:?} followed by {other:?}"),
                }
            }
            LiveEvent::Repetition { concept, start_frame, end_frame, count, score, emitted_at_frame } => {
                assert!(*end_frame <= *emitted_at_frame, "event {i}: reported before it ended: {e:?}");
                assert!((0.0..=1.0).contains(score), "event {i}: {e:?}");
                let b = open.as_mut().unwrap_or_else(|| panic!("event {i}: a repetition outside any block: {e:?}"));
                assert_eq!(b.0, *concept, "event {i}");
                assert_eq!(*count, b.3 + 1, "event {i}: {e:?}");
                b.2 = *end_frame;
                b.3 = *count;
                if let Some(prev_end) = last_rep_end {
                    assert!(mid(*start_frame, *end_frame) >= prev_end, "event {i}: {e:?} reported over one that ended at {prev_end}");
                }
                last_rep_end = Some(*end_frame);
            }
            LiveEvent::BlockEnd { concept, start_frame, end_frame, count, .. } => {
                let b = open.take().unwrap_or_else(|| panic!("event {i}: a block ends that never started: {e:?}"));
                assert_eq!((&b.0, b.1, b.2, b.3), (concept, *start_frame, *end_frame, *count), "event {i}");
            }
            LiveEvent::Revision { concept, start_frame, end_frame, change, reported, .. } => match change {
                Change::Added => assert!(reported.is_none(), "event {i}: {e:?}"),
                Change::Renamed => {
                    let r = reported.as_ref().unwrap_or_else(|| panic!("event {i}: {e:?}"));
                    assert_ne!(&r.concept, concept, "event {i}: renamed to itself");
                }
                Change::Removed => assert_eq!(
                    reported.as_ref(),
                    Some(&Reported { concept: concept.clone(), start_frame: *start_frame, end_frame: *end_frame }),
                    "event {i}"
                ),
            },
        }
    }
    assert!(open.is_none(), "a block is still open at the end: {open:?}");
}

/// The events against the final program: each revision's committed repetition is in it,
/// unchanged; no repetition is revised twice; each reported repetition is kept as reported,
/// renamed or removed, and each final one was reported or added.
fn check_against_final(events: &[LiveEvent], fin: &Description) {
    let finals = flat(&fin.program);
    let what = fin.program_text(None);
    // Repetitions reported: (concept, start, end), with the event's index.
    let reported: Vec<(usize, (String, usize, usize))> = events
        .iter()
        .enumerate()
        .filter_map(|(i, e)| match e {
            LiveEvent::Repetition { concept, start_frame, end_frame, .. } => Some((i, (concept.clone(), *start_frame, *end_frame))),
            _ => None,
        })
        .collect();
    let mut revised_finals = vec![None; finals.len()];
    let mut revised_reports = vec![None; reported.len()];
    for (i, e) in events.iter().enumerate() {
        let LiveEvent::Revision { concept, start_frame, end_frame, change, reported: rep, .. } = e else { continue };
        let committed = (concept.clone(), *start_frame, *end_frame);
        if *change != Change::Removed {
            // The committed repetition, in the final program as it was committed.
            let k = finals.iter().position(|f| *f == committed).unwrap_or_else(|| panic!("event {i}: {e:?} is not in the final program {what}"));
            assert!(revised_finals[k].is_none(), "event {i}: {e:?}: revised twice (first by event {:?})", revised_finals[k]);
            revised_finals[k] = Some(i);
        }
        if let Some(r) = rep {
            // The reported repetition, reported before it was revised, revised once.
            let q = (r.concept.clone(), r.start_frame, r.end_frame);
            let k = reported.iter().position(|(j, x)| *x == q && *j < i).unwrap_or_else(|| panic!("event {i}: {e:?} revises nothing reported before"));
            assert!(revised_reports[k].is_none(), "event {i}: {e:?}: report revised twice (first by event {:?})", revised_reports[k]);
            revised_reports[k] = Some(i);
            if *change == Change::Renamed {
                assert!(overlaps_half((r.start_frame, r.end_frame), (*start_frame, *end_frame)), "event {i}: {e:?}");
            }
        }
    }
    let count = |c: Change| events.iter().filter(|e| matches!(e, LiveEvent::Revision { change, .. } if *change == c)).count();
    // Kept reports and kept final repetitions are the same ones.
    assert_eq!(finals.len() - count(Change::Added), reported.len() - count(Change::Removed), "final {what}, events {events:#?}");
    for (k, f) in finals.iter().enumerate() {
        if revised_finals[k].is_none() {
            assert!(
                reported.iter().any(|(_, q)| q.0 == f.0 && overlaps_half((q.1, q.2), (f.1, f.2))),
                "final repetition {f:?} was neither reported nor added: {events:#?}"
            );
        }
    }
    for (k, (i, q)) in reported.iter().enumerate() {
        if revised_reports[k].is_none() {
            assert!(
                finals.iter().any(|f| q.0 == f.0 && overlaps_half((q.1, q.2), (f.1, f.2))),
                "event {i}: reported {q:?} is neither in the final program {what} nor revised"
            );
        }
    }
}

/// Ports the describer's stitching of window descriptions (`describer.rs`, `Stitcher::join`) to
/// compute what the live describer's authoritative readings should give: windows of `w` frames
/// at a stride of three quarters, each as the offline describer reads it alone, the last one
/// the stream's end.
fn fixed_stride_program(d: &Describer, seq: &Sequence, w: usize) -> Vec<Block> {
    let n = seq.num_frames();
    let stride = w - w / 4;
    let mut windows = Vec::new();
    let mut k = 0;
    // A window is read as a full one once the frame after it has come.
    while k * stride + w < n {
        windows.push((k * stride, k * stride + w, ((k + 1) * stride + k * stride + w) / 2));
        k += 1;
    }
    if n > k * stride {
        windows.push((k * stride, n, n));
    }
    let mut program: Vec<Block> = Vec::new();
    let mut last_window: Option<usize> = None;
    let mut lo = 0;
    for (k, &(a, b, hi)) in windows.iter().enumerate() {
        let part = seq.slice(a, b);
        let desc = if (0..part.num_frames()).any(|t| part.frame_detected(t)) { d.describe(&part).unwrap().program } else { Vec::new() };
        for block in desc {
            let reps: Vec<Repetition> = block
                .repetitions
                .iter()
                .map(|r| Repetition { start_frame: r.start_frame + a, end_frame: r.end_frame + a, score: r.score })
                .filter(|r| (lo..hi).contains(&mid(r.start_frame, r.end_frame)))
                .collect();
            let Some(mut nb) = Block::from_repetitions(block.concept, reps) else { continue };
            nb.confidence = block.confidence;
            if let Some(prev) = program.last_mut() {
                let p_end = prev.repetitions.last().unwrap().end_frame;
                let p_start = prev.repetitions.last().unwrap().start_frame;
                let first = &mut nb.repetitions[0];
                if first.start_frame < p_end {
                    let m = ((first.start_frame + p_end) / 2).clamp(p_start + 1, first.end_frame.saturating_sub(1).max(p_start + 1));
                    prev.repetitions.last_mut().unwrap().end_frame = m;
                    first.start_frame = m;
                    first.end_frame = first.end_frame.max(m + 1);
                    prev.end_frame = m;
                    nb.start_frame = m;
                }
                if prev.concept == nb.concept && Some(k) != last_window {
                    // The repetitions appended, the confidences averaged by repetitions.
                    prev.absorb(nb);
                    last_window = Some(k);
                    continue;
                }
            }
            last_window = Some(k);
            program.push(nb);
        }
        lo = hi;
    }
    program
}

#[test]
fn the_sample_frame_by_frame_reports_two_jumping_jacks_and_ends_with_the_offline_description() {
    let m = model();
    let s = sample();
    let n = s.num_frames();
    let offline = Describer::new(&m).describe(&s).unwrap();
    assert_eq!(offline.program_text(s.fps), "jump_jack x2 (0.0-2.2 s)");
    let r = run(&Describer::new(&m), &s, Feed::Frames);
    // The stream fits in one window: exactly the offline description, spans and scores included.
    assert_eq!(r.fin, offline);
    assert_eq!(r.fin.tokens(), ["jump_jack", "jump_jack"]);
    check_events(&r.events, n);
    check_against_final(&r.events, &r.fin);
    check_program(&r.fin, n);
    let counts: Vec<usize> = r
        .events
        .iter()
        .filter_map(|e| match e {
            LiveEvent::Repetition { concept, count, .. } => {
                assert_eq!(concept, "jump_jack", "{e:?}");
                Some(*count)
            }
            _ => None,
        })
        .collect();
    let n_rev = r.events.iter().filter(|e| matches!(e, LiveEvent::Revision { .. })).count();
    assert_eq!(n_rev, r.revisions);
    if n_rev == 0 {
        assert_eq!(counts, [1, 2], "{:#?}", r.events);
        // What the user saw is what they get.
        let seen = Description { name: String::new(), num_frames: n, program: reported_program(&r.events), reason: None };
        assert_eq!(seen.tokens(), r.fin.tokens());
    } else {
        // Revisions explain the difference (check_against_final counts them).
        assert!(!counts.is_empty() && counts.iter().enumerate().all(|(i, c)| *c == i + 1), "{:#?}", r.events);
    }
    // While the person moves: the first jumping jack is reported before the second one ends.
    let first_at = r.events.iter().find(|e| matches!(e, LiveEvent::Repetition { .. })).unwrap().emitted_at_frame();
    assert!(first_at < offline.program[0].repetitions[1].end_frame, "first report at frame {first_at}: {:#?}", r.events);
    // And the one block ends with the stream, counting what was reported.
    match r.events.last() {
        Some(LiveEvent::BlockEnd { concept, count, emitted_at_frame, .. }) => {
            assert_eq!((concept.as_str(), *count, *emitted_at_frame), ("jump_jack", counts.len(), n - 1))
        }
        other => panic!("the last event is {other:?}"),
    }
}

#[test]
fn events_and_the_final_description_do_not_depend_on_chunking() {
    let m = model();
    // The sample (one window) with the default describer, and a long input with windows of 600
    // frames, so that authoritative readings commit while frames come in.
    let s = sample();
    let long = long_input(3000);
    for (what, d, seq) in [("sample", Describer::new(&m), &s), ("long", Describer::new(&m).window(600), &long)] {
        let n = seq.num_frames();
        let one = run(&d, seq, Feed::Frames);
        check_events(&one.events, n);
        check_against_final(&one.events, &one.fin);
        check_program(&one.fin, n);
        assert!(!one.fin.program.is_empty(), "{what}");
        for feed in [Feed::Chunks(&[100]), Feed::Chunks(&[1, 7, 100, 449, 13, 600, 2]), Feed::Whole] {
            let other = run(&d, seq, feed);
            assert_eq!(other.events, one.events, "{what}: {feed:?}");
            assert_eq!(other.fin, one.fin, "{what}: {feed:?}");
            assert_eq!(other.revisions, one.revisions, "{what}: {feed:?}");
        }
        if what == "long" {
            assert!(n >= 3000);
            // Commits happened mid-stream: the buffer was cut (and revisions, where any, came
            // before the end).
            assert!(one.max_buffered < n, "{what}: {} frames buffered of {n}", one.max_buffered);
            eprintln!(
                "{what}: {n} frames, {} events, {} revisions ({} before the end): {}",
                one.events.len(),
                one.revisions,
                one.came_at.iter().zip(&one.events).filter(|(c, e)| c.is_some() && matches!(e, LiveEvent::Revision { .. })).count(),
                one.fin.program_text(None)
            );
        }
    }
}

#[test]
fn committed_repetitions_never_change_and_later_events_stay_after_the_cut() {
    let m = model();
    let w = 600;
    let d = Describer::new(&m).window(w);
    let seq = long_input(2400);
    assert!(seq.num_frames() >= 2000);
    // The default quick readings, and sparse ones (every 5 s): then a commit often comes before
    // the quick readings have reported what it commits.
    let sparse = LiveParams { step_s: 5.0, ..LiveParams::default() };
    let a = check_commits(&d, &seq, w, LiveParams::default());
    let b = check_commits(&d, &seq, w, sparse);
    // The authoritative readings do not depend on the quick ones.
    assert_eq!(a, b);
}

/// A frame-by-frame run with windows of `w` frames: committed repetitions never change, and
/// after each commit no event concerns what it settled. Returns the final description.
fn check_commits(d: &Describer, seq: &Sequence, w: usize, params: LiveParams) -> Description {
    let n = seq.num_frames();
    let r = run_with(d, seq, Feed::Frames, params);
    check_events(&r.events, n);
    check_against_final(&r.events, &r.fin);
    check_program(&r.fin, n);
    let finals = flat(&r.fin.program);
    // The authoritative readings are the offline describer's readings of fixed-stride windows,
    // stitched.
    assert_eq!(r.fin.program, fixed_stride_program(d, seq, w), "live {}", r.fin.program_text(None));

    // Window k is read when frame k * stride + w (the one after it) comes; its centre part ends at hi_k. The
    // stitched repetitions then are those whose middle is before hi_k (later stitching only
    // moves the end of the last one back, and the start of the next window's first one on);
    // all but the last are committed; quick repetitions whose middle is before
    // B_k = min(start of that last one, hi_k) are settled.
    let stride = w - w / 4;
    let mut commits = Vec::new();
    let mut k = 0;
    while k * stride + w < n {
        let f = k * stride + w + 1;
        let hi = ((k + 1) * stride + f) / 2;
        let stitched: Vec<&(String, usize, usize)> = finals.iter().filter(|x| mid(x.1, x.2) < hi).collect();
        assert!(finals.iter().take(stitched.len()).eq(stitched.iter().copied()), "stitched repetitions are a prefix");
        let committed = stitched.len().saturating_sub(1);
        let boundary = stitched.last().map_or(hi, |x| x.1.min(hi));
        commits.push((f, hi, committed, boundary));
        k += 1;
    }
    assert!(commits.len() >= 3, "{n} frames, windows of {w}: {} commits", commits.len());
    let mut revisions_mid_stream = 0;
    for (i, (e, came)) in r.events.iter().zip(&r.came_at).enumerate() {
        if let LiveEvent::Revision { .. } = e {
            // Revisions come with authoritative readings only: at a window's last frame or at the end.
            if let Some(f) = came {
                assert!(commits.iter().any(|c| c.0 == *f), "event {i} came with frame {f}, no window ends there: {e:?}");
                revisions_mid_stream += 1;
            }
        }
    }
    eprintln!("{params:?}: {n} frames, {} commits mid-stream, {} revisions, {revisions_mid_stream} before the end", commits.len(), r.revisions);
    for (c, &(f, hi, committed, boundary)) in commits.iter().enumerate() {
        let before = if c == 0 { 0 } else { commits[c - 1].2 };
        let frontier = finals[..committed].iter().map(|x| x.2).max().unwrap_or(0);
        for (i, (e, came)) in r.events.iter().zip(&r.came_at).enumerate() {
            let (s, t) = span(e);
            let is_revision = matches!(e, LiveEvent::Revision { .. });
            let at_this_commit = *came == Some(f) && is_revision;
            // In the push of frame f, the authoritative reading comes first: its revisions,
            // then the quick reading's events.
            let after = match came {
                None => true,
                Some(x) => *x > f || (*x == f && !is_revision),
            };
            if at_this_commit {
                match e {
                    LiveEvent::Revision { concept, change: Change::Added | Change::Renamed, .. } => {
                        let x = (concept.clone(), s, t);
                        let pos = finals.iter().position(|y| *y == x).unwrap();
                        assert!(
                            (before..committed).contains(&pos),
                            "event {i}: {e:?} at the commit of frame {f} is repetition {pos}, not one of {before}..{committed}"
                        );
                    }
                    _ => assert!(mid(s, t) < boundary, "event {i}: {e:?} removed at frame {f} lies after the settled part {boundary}"),
                }
            }
            if !after {
                continue;
            }
            match e {
                LiveEvent::Repetition { .. } | LiveEvent::BlockStart { .. } => {
                    assert!(mid(s, t) >= hi, "event {i}: {e:?} after the commit at frame {f} lies before its cut {hi}");
                    assert!(mid(s, t) >= frontier, "event {i}: {e:?} after the commit at frame {f} overlaps a committed repetition ending at {frontier}");
                }
                LiveEvent::Revision { concept, change, .. } => {
                    assert!(mid(s, t) >= boundary, "event {i}: {e:?} after the commit at frame {f} concerns frames settled before {boundary}");
                    if *change != Change::Removed {
                        let x = (concept.clone(), s, t);
                        let pos = finals.iter().position(|y| *y == x).unwrap();
                        assert!(pos >= committed, "event {i}: {e:?} revises repetition {pos}, committed at frame {f}");
                    }
                }
                LiveEvent::BlockEnd { .. } => {}
            }
        }
    }
    r.fin
}

#[test]
fn missing_frames_at_the_start_and_in_the_middle() {
    let m = model();
    let s = sample();
    let d = Describer::new(&m);
    // 30 frames without anybody, the first half of the sample, 30 more, the second half.
    let mut equiv = nobody(&s, 30);
    equiv.concat(&s.slice(0, 60)).unwrap();
    equiv.concat(&nobody(&s, 30)).unwrap();
    equiv.concat(&s.slice(60, 120)).unwrap();
    equiv.source.name = "gaps".into();
    let mut live = live_for(&d, &equiv);
    let mut events = Vec::new();
    for _ in 0..30 {
        events.extend(live.push_missing().unwrap());
    }
    for t in 0..60 {
        events.extend(live.push(s.frame(t), s.frame_conf(t)).unwrap());
    }
    for _ in 0..30 {
        events.extend(live.push_missing().unwrap());
    }
    for t in 60..120 {
        events.extend(live.push(s.frame(t), s.frame_conf(t)).unwrap());
    }
    let (tail, fin) = live.finish().unwrap();
    events.extend(tail);
    let n = equiv.num_frames();
    assert_eq!(n, 180);
    check_events(&events, n);
    check_against_final(&events, &fin);
    check_program(&fin, n);
    // push_missing is a frame of NaN joints with confidence 0; the stream fits in one window:
    // the offline description of the same frames.
    assert_eq!(fin, d.describe(&equiv).unwrap());
    assert!(fin.tokens().iter().any(|t| t == "jump_jack"), "{}", fin.program_text(s.fps));
    // Nothing is reported from the first 30 frames alone (the describer may still give a
    // repetition's span a start among them: missing frames are filled from the nearest seen).
    assert!(events.iter().all(|e| e.emitted_at_frame() >= 30), "{events:#?}");
    // Same as a run pushing the equivalent sequence.
    let r = run(&d, &equiv, Feed::Frames);
    assert_eq!((r.events, r.fin), (events, fin));
}

#[test]
fn a_person_leaving_and_coming_back_ends_the_block_and_starts_another() {
    let m = model();
    let s = sample();
    let d = Describer::new(&m);
    // The sample, 4 s without anybody (longer than the idle time), the sample again.
    let gap = 120;
    let mut seq = s.clone();
    seq.concat(&nobody(&s, gap)).unwrap();
    seq.concat(&s).unwrap();
    seq.source.name = "away".into();
    let n = seq.num_frames();
    let r = run(&d, &seq, Feed::Frames);
    check_events(&r.events, n);
    check_against_final(&r.events, &r.fin);
    check_program(&r.fin, n);
    assert_eq!(r.fin, d.describe(&seq).unwrap());
    let back = 120 + gap;
    // The first block ends while nobody is there; another starts after the person is back.
    let ends_in_gap = r.events.iter().any(|e| matches!(e, LiveEvent::BlockEnd { .. }) && (120..back).contains(&e.emitted_at_frame()));
    assert!(ends_in_gap, "{:#?}", r.events);
    let starts = r.events.iter().filter(|e| matches!(e, LiveEvent::BlockStart { .. })).count();
    assert!(starts >= 2, "{:#?}", r.events);
    assert!(r.events.iter().any(|e| matches!(e, LiveEvent::BlockStart { start_frame, .. } if *start_frame >= back)), "{:#?}", r.events);
    // Nothing reported from the frames without anybody.
    for e in &r.events {
        if let LiveEvent::Repetition { start_frame, end_frame, .. } = e {
            assert!(*end_frame <= 120 + 6 || *start_frame + 6 >= back, "{e:?}");
        }
    }
}

#[test]
fn bad_frames_are_refused_naming_the_frame_and_the_stream_goes_on() {
    let m = model();
    let s = sample();
    let d = Describer::new(&m);
    let n = s.num_frames();
    let j = s.num_joints();
    let clean = run(&d, &s, Feed::Frames);
    let mut live = live_for(&d, &s);
    let mut events = Vec::new();
    for t in 0..10 {
        events.extend(live.push(s.frame(t), s.frame_conf(t)).unwrap());
    }
    let good_xy = s.frame(10).to_vec();
    let good_c = s.frame_conf(10).to_vec();
    let mut nan_xy = good_xy.clone();
    nan_xy[3] = [f64::NAN, f64::NAN];
    let mut ones = good_c.clone();
    ones[3] = 1.0;
    let mut half_nan = good_xy.clone();
    half_nan[5] = [f64::NAN, 1.0];
    let mut inf_xy = good_xy.clone();
    inf_xy[2] = [f64::INFINITY, 0.0];
    let mut two = good_c.clone();
    two[7] = 2.0;
    let mut negative = good_c.clone();
    negative[0] = -0.5;
    let mut nan_c = good_c.clone();
    nan_c[1] = f32::NAN;
    // (what, positions, confidences, what the message says)
    type Bad<'a> = (&'a str, Vec<[f64; 2]>, Vec<f32>, &'a str);
    let bad: Vec<Bad> = vec![
        ("too few joints", good_xy[..j - 1].to_vec(), good_c[..j - 1].to_vec(), "frame 10:"),
        ("too many joints", [good_xy.clone(), vec![[1.0, 1.0]]].concat(), [good_c.clone(), vec![1.0]].concat(), "frame 10:"),
        ("confidences short", good_xy.clone(), good_c[..j - 1].to_vec(), "frame 10:"),
        ("NaN position, confidence 1", nan_xy, ones, "frame 10, joint"),
        ("half NaN position", half_nan, vec![0.0; j], "frame 10, joint"),
        ("infinite position", inf_xy, good_c.clone(), "frame 10, joint"),
        ("confidence 2", good_xy.clone(), two, "frame 10, joint"),
        ("negative confidence", good_xy.clone(), negative, "frame 10, joint"),
        ("NaN confidence", good_xy.clone(), nan_c, "frame 10, joint"),
        ("no joints", Vec::new(), Vec::new(), "frame 10:"),
    ];
    for (what, xy, c, needle) in &bad {
        let err = live.push(xy, c).unwrap_err();
        assert!(matches!(err, DescribeError::Input(_)), "{what}: {err:?}");
        let msg = err.to_string();
        assert!(msg.contains(needle), "{what}: {msg}");
        // The frame was not taken.
        assert_eq!(live.frames(), 10, "{what}");
    }
    let coco = Sequence::from_positions(Layout::Coco17, vec![[1.0, 2.0]; 17 * 3], CoordSpace::Pixels).unwrap();
    let err = live.push_sequence(&coco).unwrap_err().to_string();
    assert!(err.contains("chunk"), "{err}");
    assert_eq!(live.frames(), 10);
    // The stream goes on as if the bad frames had never come.
    events.extend(live.push_sequence(&s.slice(10, n)).unwrap());
    let (tail, fin) = live.finish().unwrap();
    events.extend(tail);
    assert_eq!(fin, clean.fin);
    assert_eq!(events, clean.events);
    // Joints a tracker did not find (NaN, confidence 0) are fine.
    let mut live = live_for(&d, &s);
    let mut xy = good_xy.clone();
    xy[4] = [f64::NAN; 2];
    let mut c = good_c.clone();
    c[4] = 0.0;
    live.push(&xy, &c).unwrap();
    live.push_missing().unwrap();
    assert_eq!(live.frames(), 2);
}

#[test]
fn reported_program_groups_runs_of_one_concept() {
    let rep = |c: &str, s: usize, e: usize, count: usize, at: usize| LiveEvent::Repetition {
        concept: c.into(),
        start_frame: s,
        end_frame: e,
        count,
        score: 0.5 + s as f64 / 1000.0,
        emitted_at_frame: at,
    };
    let events = vec![
        LiveEvent::BlockStart { concept: "squat".into(), start_frame: 0, end_frame: 30, emitted_at_frame: 40 },
        rep("squat", 0, 30, 1, 40),
        rep("squat", 30, 62, 2, 70),
        LiveEvent::BlockEnd { concept: "squat".into(), start_frame: 0, end_frame: 62, count: 2, emitted_at_frame: 100 },
        LiveEvent::BlockStart { concept: "jump_jack".into(), start_frame: 100, end_frame: 120, emitted_at_frame: 130 },
        rep("jump_jack", 100, 120, 1, 130),
        // A revision changes nothing of what was reported.
        LiveEvent::Revision {
            concept: "squat".into(),
            start_frame: 30,
            end_frame: 62,
            change: Change::Removed,
            reported: Some(Reported { concept: "squat".into(), start_frame: 30, end_frame: 62 }),
            emitted_at_frame: 130,
        },
        LiveEvent::Revision { concept: "squat".into(), start_frame: 62, end_frame: 90, change: Change::Added, reported: None, emitted_at_frame: 130 },
        LiveEvent::BlockEnd { concept: "jump_jack".into(), start_frame: 100, end_frame: 120, count: 1, emitted_at_frame: 200 },
        // The same concept after an idle end: a new block of the quick readings, joined here.
        LiveEvent::BlockStart { concept: "jump_jack".into(), start_frame: 220, end_frame: 240, emitted_at_frame: 250 },
        rep("jump_jack", 220, 240, 1, 250),
        LiveEvent::BlockEnd { concept: "jump_jack".into(), start_frame: 220, end_frame: 240, count: 1, emitted_at_frame: 260 },
        rep("squat", 300, 330, 1, 340),
    ];
    let p = reported_program(&events);
    let r = |s: usize, e: usize| Repetition { start_frame: s, end_frame: e, score: 0.5 + s as f64 / 1000.0 };
    let want = vec![
        Block { concept: "squat".into(), count: 2, start_frame: 0, end_frame: 62, repetitions: vec![r(0, 30), r(30, 62)], confidence: None },
        Block { concept: "jump_jack".into(), count: 2, start_frame: 100, end_frame: 240, repetitions: vec![r(100, 120), r(220, 240)], confidence: None },
        Block { concept: "squat".into(), count: 1, start_frame: 300, end_frame: 330, repetitions: vec![r(300, 330)], confidence: None },
    ];
    assert_eq!(p, want);
    assert!(reported_program(&[]).is_empty());
    assert!(reported_program(&events[6..8]).is_empty());
}

#[test]
fn events_serialise_tagged_by_kind() {
    let e = LiveEvent::Revision {
        concept: "squat".into(),
        start_frame: 3,
        end_frame: 9,
        change: Change::Renamed,
        reported: Some(Reported { concept: "lunge".into(), start_frame: 2, end_frame: 9 }),
        emitted_at_frame: 20,
    };
    let v: serde_json::Value = serde_json::to_value(&e).unwrap();
    assert_eq!(
        v,
        serde_json::json!({"event": "revision", "concept": "squat", "start_frame": 3, "end_frame": 9, "change": "renamed",
            "reported": {"concept": "lunge", "start_frame": 2, "end_frame": 9}, "emitted_at_frame": 20})
    );
    let b = LiveEvent::BlockStart { concept: "squat".into(), start_frame: 0, end_frame: 5, emitted_at_frame: 9 };
    assert_eq!(serde_json::to_value(&b).unwrap()["event"], "block_start");
    let b = LiveEvent::BlockEnd { concept: "squat".into(), start_frame: 0, end_frame: 5, count: 1, emitted_at_frame: 9 };
    assert_eq!(serde_json::to_value(&b).unwrap()["event"], "block_end");
    let added = LiveEvent::Revision { concept: "squat".into(), start_frame: 0, end_frame: 5, change: Change::Added, reported: None, emitted_at_frame: 9 };
    let v = serde_json::to_value(&added).unwrap();
    assert_eq!((v["change"].as_str(), v["reported"].is_null()), (Some("added"), true));
}

#[test]
fn an_empty_stream_has_no_events_and_says_why() {
    let m = model();
    let s = sample();
    let live = live_for(&Describer::new(&m), &s);
    assert_eq!((live.frames(), live.buffered_frames(), live.revisions()), (0, 0, 0));
    let (events, d) = live.finish().unwrap();
    assert!(events.is_empty());
    assert_eq!(d.num_frames, 0);
    assert!(d.program.is_empty());
    assert_eq!(d.reason.as_deref(), Some("no frames"));
    assert_eq!(d.name, s.source.name);
}

#[test]
fn a_stream_of_exactly_one_window_ends_with_the_offline_description() {
    // The module's promise: "the final program is the offline path's program wherever the
    // stream fits in one window". The offline describer reads a sequence of `w` frames whole.
    let m = model();
    let s = sample();
    let mut seq = s.clone();
    for _ in 0..4 {
        seq.concat(&s).unwrap();
    }
    let w = seq.num_frames();
    assert_eq!(w, 600);
    let d = Describer::new(&m).window(w);
    let offline = d.describe(&seq).unwrap();
    let r = run(&d, &seq, Feed::Frames);
    check_events(&r.events, w);
    check_against_final(&r.events, &r.fin);
    assert_eq!(r.fin.program, offline.program, "live {} vs offline {}", r.fin.program_text(None), offline.program_text(None));
}

#[test]
fn the_buffer_holds_at_most_one_window_and_a_frame() {
    // `buffered_frames`: "Frames of keypoints held now (at most the describer's window and one)".
    let m = model();
    let long = long_input(3600);
    for w in [3000, 600] {
        let r = run(&Describer::new(&m).window(w), &long, Feed::Frames);
        assert!(r.max_buffered <= w + 1, "window {w}: {} frames buffered", r.max_buffered);
    }
}

#[test]
fn evaluate_measures_the_live_path_against_the_offline_one() {
    let m = model();
    let d = Describer::new(&m);
    let s = sample();
    let fin = d.describe(&s).unwrap();
    let cycles: Vec<(usize, usize)> = fin.program[0].repetitions.iter().map(|r| (r.start_frame, r.end_frame)).collect();
    let labels = Labels {
        exercise: "jump_jack".into(),
        count: 2,
        cycles,
        cycle_types: vec!["jump_jack".into(); 2],
        transcript: "jump_jack x2".into(),
    };
    let mut items = vec![Item { sequence: s.clone(), labels: Some(labels) }, Item { sequence: nobody(&s, 40), labels: Some(Labels::default()) }];
    items.push(Item { sequence: s.clone(), labels: None });
    let mut seen = Vec::new();
    let rep = evaluate(&d, LiveParams::default(), &items, &mut |a, b| seen.push((a, b))).unwrap();
    assert_eq!((rep.sequences, rep.skipped), (1, 1));
    assert_eq!((rep.final_identical, rep.final_same_tokens), (1, 1));
    assert_eq!((rep.true_repetitions, rep.matched_repetitions), (2, 2));
    assert_eq!(rep.revisions, rep.renamed + rep.added + rep.removed);
    assert!((rep.stream_s - 4.0).abs() < 1e-9, "{rep:?}");
    assert!(rep.latency_median_s >= 0.0 && rep.latency_p90_s >= rep.latency_median_s && rep.latency_p90_s < 2.0, "{rep:?}");
    assert_eq!((rep.normed_offline, rep.normed_final), (0.0, 0.0));
    // Progress after each measured sequence, out of all of them.
    assert_eq!(seen.first(), Some(&(1, 3)), "{seen:?}");
    assert!(seen.iter().all(|&(_, t)| t == 3), "{seen:?}");
    // Every RepCount video fits in the default window: the final live program is the offline
    // one (every fourth video, to keep the test short).
    let Some(ds) = repcount() else { return };
    let some: Vec<Item> = ds.items.into_iter().step_by(4).collect();
    let rep = evaluate(&d, LiveParams::default(), &some, &mut |_, _| {}).unwrap();
    assert_eq!(rep.sequences + rep.skipped, some.len());
    assert_eq!(rep.final_identical, rep.sequences, "{rep:?}");
    assert_eq!(rep.final_same_tokens, rep.sequences, "{rep:?}");
    assert_eq!(rep.normed_final, rep.normed_offline, "{rep:?}");
    assert!(rep.matched_repetitions <= rep.true_repetitions && rep.matched_repetitions * 2 > rep.true_repetitions, "{rep:?}");
}
