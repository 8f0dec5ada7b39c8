//! Describe jobs: an upload or a sample, tracked (videos) and described on a blocking thread, at
//! most `Config::jobs` at once; the others queue and know their position. Progress goes out as
//! server-sent events; a job can be cancelled while queued or running.

use crate::api::{self, motion_json, ApiError};
use crate::sniff::{sniff, Kind};
use crate::App;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::Json;
use pmc_describe::{Describer, Description};
use pmc_motion::Sequence;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::{watch, Semaphore};

/// Finished jobs kept (with their uploads); older ones are dropped and their files removed.
pub const KEEP_JOBS: usize = 16;

/// What a client sees of a job.
#[derive(Clone, Debug, Default, Serialize)]
pub struct JobView {
    pub job: String,
    pub state: &'static str,
    pub queue_position: usize,
    pub stage: &'static str,
    pub done: usize,
    pub total: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl JobView {
    fn ended(&self) -> bool {
        matches!(self.state, "done" | "failed" | "cancelled")
    }
}

/// What a job describes: a file, an upload (removed with the job) or a sample's.
#[derive(Clone, Debug)]
pub struct Input {
    pub path: PathBuf,
    pub kind: Kind,
    /// The name the user knows it by (an upload's is only shown, never trusted).
    pub name: String,
    pub upload: bool,
}

/// A described input: its sequence, description and the JSON result the page gets.
pub struct Done {
    pub seq: Sequence,
    pub desc: Description,
    pub result: serde_json::Value,
}

pub struct Job {
    pub id: String,
    pub input: Input,
    cancel: AtomicBool,
    view: watch::Sender<JobView>,
    pub done: Mutex<Option<Arc<Done>>>,
}

impl Job {
    fn update(&self, f: impl FnOnce(&mut JobView)) {
        self.view.send_modify(f);
    }

    pub fn video(&self) -> Option<(&PathBuf, Kind)> {
        self.input.kind.is_video().then_some((&self.input.path, self.input.kind))
    }

    /// Removes the job's upload (a sample's file stays).
    fn remove_upload(&self) {
        if self.input.upload {
            let _ = std::fs::remove_file(&self.input.path);
        }
    }
}

/// Every job, the queue, and the permits of the running ones.
pub struct Jobs {
    map: Mutex<HashMap<String, Arc<Job>>>,
    /// Ended jobs, oldest first (dropped past [`KEEP_JOBS`]).
    ended: Mutex<VecDeque<String>>,
    waiting: Mutex<Vec<String>>,
    permits: Arc<Semaphore>,
    next: AtomicU64,
    /// Keypoints of videos already tracked, by content and pose options (the newest
    /// [`KEEP_POSES`]): opening the same video again skips the pose front end.
    poses: Mutex<VecDeque<(String, Sequence)>>,
}

/// Tracked videos whose keypoints are kept.
pub const KEEP_POSES: usize = 8;

impl Jobs {
    pub fn new(running: usize) -> Jobs {
        Jobs {
            map: Mutex::default(),
            ended: Mutex::default(),
            waiting: Mutex::default(),
            permits: Arc::new(Semaphore::new(running.max(1))),
            next: AtomicU64::new(1),
            poses: Mutex::default(),
        }
    }

    pub fn get(&self, id: &str) -> Option<Arc<Job>> {
        lock(&self.map).get(id).cloned()
    }

    /// Cancels every job (the server is stopping) and removes their uploads.
    pub fn cancel_all(&self) {
        for j in lock(&self.map).values() {
            j.cancel.store(true, Ordering::Relaxed);
            j.remove_upload();
        }
    }

    /// Tells every queued job its position.
    fn renumber(&self) {
        let waiting = lock(&self.waiting).clone();
        for (i, id) in waiting.iter().enumerate() {
            if let Some(j) = self.get(id) {
                j.update(|v| v.queue_position = i + 1);
            }
        }
    }

    fn ended(&self, id: &str) {
        let mut ended = lock(&self.ended);
        ended.push_back(id.to_string());
        while ended.len() > KEEP_JOBS {
            if let Some(old) = ended.pop_front() {
                if let Some(j) = lock(&self.map).remove(&old) {
                    j.remove_upload();
                }
            }
        }
    }
}

pub(crate) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

#[derive(Deserialize)]
pub struct CreateQuery {
    sample: Option<String>,
    name: Option<String>,
}

/// `POST /api/jobs?sample=ID` or `POST /api/jobs?name=FILE` with the file as the body.
pub async fn create(State(app): State<Arc<App>>, Query(q): Query<CreateQuery>, body: Bytes) -> Result<Response, ApiError> {
    let n = app.jobs.next.fetch_add(1, Ordering::Relaxed);
    let id = format!("j{n}");
    let input = match &q.sample {
        Some(s) => {
            let sample = app.cfg.samples.iter().find(|x| x.id == *s).ok_or_else(|| ApiError::bad(format!("no sample '{s}'")))?;
            // The video where ffmpeg can decode it, else the keypoints.
            let video = sample.video.clone().filter(|_| api::ffmpeg_available());
            match (video, &sample.keypoints) {
                (Some(v), _) => Input { kind: sniff_file(&v)?, path: v, name: sample.id.clone(), upload: false },
                (None, Some(k)) => Input { kind: sniff_file(k)?, path: k.clone(), name: sample.id.clone(), upload: false },
                (None, None) => return Err(ApiError::bad(format!("sample '{s}' has no file this server can read"))),
            }
        }
        None => {
            let name = q.name.clone().unwrap_or_else(|| "upload".into());
            let kind = sniff(&body).map_err(|e| ApiError::new(StatusCode::UNSUPPORTED_MEDIA_TYPE, format!("{name}: {e}")))?;
            let path = app.tmp.path().join(format!("upload-{n}.{}", kind.extension()));
            tokio::fs::write(&path, &body).await.map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, format!("storing the upload: {e}")))?;
            Input { path, kind, name, upload: true }
        }
    };
    let (tx, _) = watch::channel(JobView { job: id.clone(), state: "queued", stage: "queued", ..JobView::default() });
    let job = Arc::new(Job { id: id.clone(), input, cancel: AtomicBool::new(false), view: tx, done: Mutex::new(None) });
    lock(&app.jobs.map).insert(id.clone(), job.clone());
    lock(&app.jobs.waiting).push(id.clone());
    app.jobs.renumber();
    let view = job.view.borrow().clone();
    let app2 = app.clone();
    tokio::spawn(async move { run(app2, job).await });
    Ok((StatusCode::ACCEPTED, Json(view)).into_response())
}

fn sniff_file(p: &std::path::Path) -> Result<Kind, ApiError> {
    let mut head = vec![0u8; 4096];
    let n = std::fs::File::open(p).and_then(|mut f| std::io::Read::read(&mut f, &mut head)).map_err(|e| ApiError::bad(format!("{}: {e}", p.display())))?;
    sniff(&head[..n]).map_err(|e| ApiError::bad(format!("{}: {e}", p.display())))
}

/// Waits for a permit, then tracks and describes on a blocking thread.
async fn run(app: Arc<App>, job: Arc<Job>) {
    let permit = app.jobs.permits.clone().acquire_owned().await;
    lock(&app.jobs.waiting).retain(|x| *x != job.id);
    app.jobs.renumber();
    if job.cancel.load(Ordering::Relaxed) || permit.is_err() {
        finish(&app, &job, Err("cancelled".into()));
        return;
    }
    job.update(|v| {
        v.state = "running";
        v.queue_position = 0;
    });
    let (app2, job2) = (app.clone(), job.clone());
    let res = tokio::task::spawn_blocking(move || describe(&app2, &job2)).await.unwrap_or_else(|e| Err(format!("the job failed: {e}")));
    drop(permit);
    finish(&app, &job, res);
}

fn finish(app: &App, job: &Job, res: Result<Done, String>) {
    let cancelled = job.cancel.load(Ordering::Relaxed);
    match res {
        Ok(d) if !cancelled => {
            *lock(&job.done) = Some(Arc::new(d));
            job.update(|v| v.state = "done");
        }
        Ok(_) => job.update(|v| v.state = "cancelled"),
        Err(e) => {
            let state = if cancelled { "cancelled" } else { "failed" };
            job.update(|v| {
                v.state = state;
                v.error = (state == "failed").then_some(e);
            });
        }
    }
    // Only a described video is needed again (to play it); a keypoint upload is read.
    if job.view.borrow().state != "done" || job.video().is_none() {
        job.remove_upload();
    }
    app.jobs.ended(&job.id);
}

/// The job's work: the sequence (tracked from a video, or read), then its description.
fn describe(app: &App, job: &Job) -> Result<Done, String> {
    let Input { path, kind, name, .. } = &job.input;
    let seq = if kind.is_video() {
        job.update(|v| v.stage = "pose");
        let mut progress = |done: usize, total: Option<usize>| {
            job.update(|v| {
                v.done = done;
                v.total = total;
            })
        };
        let key = std::fs::read(path).map(|b| format!("{:016x}-{:?}", fnv1a64(&b), app.cfg.pose)).map_err(|e| format!("{name}: {e}"))?;
        let cached = lock(&app.jobs.poses).iter().find(|(k, _)| *k == key).map(|(_, s)| s.clone());
        let mut s = match cached {
            Some(s) => s,
            None => {
                let (s, _) = pmc_pose::track_video_cancellable(path, &app.cfg.pose, &mut progress, &job.cancel).map_err(|e| one_line(&e, name, path))?;
                let mut poses = lock(&app.jobs.poses);
                poses.push_back((key, s.clone()));
                if poses.len() > KEEP_POSES {
                    poses.pop_front();
                }
                s
            }
        };
        s.source.name = stem(name);
        s
    } else {
        job.update(|v| v.stage = "read");
        let ds = pmc_io::read_input(path, pmc_io::Format::Auto).map_err(|e| one_line(&e, name, path))?;
        let mut it = ds.items.into_iter();
        let first = it.next().ok_or_else(|| format!("{name}: no sequence in the file"))?;
        let mut s = first.sequence;
        s.source.name = stem(name);
        s
    };
    if job.cancel.load(Ordering::Relaxed) {
        return Err("cancelled".into());
    }
    job.update(|v| {
        v.stage = "describe";
        v.done = 0;
        v.total = Some(seq.num_frames());
    });
    let d = Describer::new(app.cfg.model)
        .describe_with_progress(&seq, &mut |done, total| {
            job.update(|v| {
                v.done = done;
                v.total = Some(total);
            })
        })
        .map_err(|e| format!("{name}: {e}"))?;
    let motion = app.store.add_motion(seq.clone());
    let result = serde_json::json!({
        "name": seq.source.name,
        "kind": if kind.is_video() { "video" } else { "keypoints" },
        "fps": seq.fps.unwrap_or(30.0),
        "num_frames": seq.num_frames(),
        "image_size": seq.source.image_size,
        "program_text": d.program_text(seq.fps),
        "description": d,
        "motion": motion_json(&motion, &seq),
    });
    Ok(Done { seq, desc: d, result })
}

/// FNV-1a, 64 bits (the pose cache's key; not for security).
fn fnv1a64(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| (h ^ x as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The file's name as the user gave it, without the extension.
fn stem(name: &str) -> String {
    std::path::Path::new(name).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| name.to_string())
}

/// A reader's error about the stored file, told with the name the user gave it.
fn one_line(e: &pmc_io::Error, name: &str, path: &std::path::Path) -> String {
    format!("{name}: {}", e.msg).replace(&path.display().to_string(), name)
}

fn view_json(job: &Job, with_result: bool) -> serde_json::Value {
    let mut v = serde_json::to_value(&*job.view.borrow()).unwrap_or_default();
    if with_result {
        if let Some(d) = lock(&job.done).as_ref() {
            v["result"] = d.result.clone();
        }
    }
    v
}

fn find(app: &App, id: &str) -> Result<Arc<Job>, ApiError> {
    app.jobs.get(id).ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("no job '{id}'")))
}

/// `GET /api/jobs/ID`.
pub async fn show(State(app): State<Arc<App>>, Path(id): Path<String>) -> Result<Json<serde_json::Value>, ApiError> {
    let job = find(&app, &id)?;
    Ok(Json(view_json(&job, true)))
}

/// `DELETE /api/jobs/ID`: cancels it (queued: it never runs; running: it stops at its next frame).
pub async fn cancel(State(app): State<Arc<App>>, Path(id): Path<String>) -> Result<Json<serde_json::Value>, ApiError> {
    let job = find(&app, &id)?;
    if !job.view.borrow().ended() {
        job.cancel.store(true, Ordering::Relaxed);
        job.update(|v| v.state = "cancelled");
    }
    Ok(Json(view_json(&job, false)))
}

/// `GET /api/jobs/ID/events`: `progress` events while it runs, one `end` when it ended.
pub async fn events(State(app): State<Arc<App>>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let job = find(&app, &id)?;
    let rx = job.view.subscribe();
    // Progress at most every PROGRESS_EVERY (a job changes with every frame it tracks); the
    // end at once.
    let stream = futures_util::stream::unfold((rx, false, None), |(mut rx, over, last): (_, bool, Option<std::time::Instant>)| async move {
        if over {
            return None;
        }
        let v = loop {
            if last.is_some() && rx.changed().await.is_err() {
                return None;
            }
            let v = rx.borrow_and_update().clone();
            if v.ended() || last.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY) {
                break v;
            }
        };
        let ended = v.ended();
        let ev = Event::default().event(if ended { "end" } else { "progress" }).data(serde_json::to_string(&v).unwrap_or_default());
        Some((Ok::<_, std::convert::Infallible>(ev), (rx, ended, Some(std::time::Instant::now()))))
    });
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()).into_response())
}

/// The shortest time between two progress events of one job's event stream.
const PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_millis(200);

/// `GET /api/jobs/ID/video`: the job's video, with byte ranges (the page's `<video>` seeks).
pub async fn video(State(app): State<Arc<App>>, Path(id): Path<String>, headers: HeaderMap) -> Result<Response, ApiError> {
    let job = find(&app, &id)?;
    let (path, kind) = job.video().ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("job '{id}' has no video")))?;
    let bytes = tokio::fs::read(path).await.map_err(|_| ApiError::new(StatusCode::GONE, format!("job '{id}': its video is gone")))?;
    let mime = match kind {
        Kind::Webm => "video/webm",
        Kind::Avi => "video/x-msvideo",
        _ => "video/mp4",
    };
    let n = bytes.len();
    let range = headers.get(header::RANGE).and_then(|r| r.to_str().ok()).and_then(|r| parse_range(r, n));
    Ok(match range {
        Some((a, b)) => (
            StatusCode::PARTIAL_CONTENT,
            [(header::CONTENT_TYPE, mime.to_string()), (header::ACCEPT_RANGES, "bytes".into()), (header::CONTENT_RANGE, format!("bytes {a}-{b}/{n}"))],
            bytes[a..=b].to_vec(),
        )
            .into_response(),
        None => ([(header::CONTENT_TYPE, mime.to_string()), (header::ACCEPT_RANGES, "bytes".into())], bytes).into_response(),
    })
}

/// `bytes=a-b`, `bytes=a-` or `bytes=-n` within a resource of `n` bytes.
fn parse_range(r: &str, n: usize) -> Option<(usize, usize)> {
    let spec = r.strip_prefix("bytes=")?.split(',').next()?.trim();
    let (a, b) = spec.split_once('-')?;
    let (a, b) = match (a.trim(), b.trim()) {
        ("", s) => {
            let k: usize = s.parse().ok()?;
            (n.checked_sub(k.min(n))?, n.checked_sub(1)?)
        }
        (a, "") => (a.parse().ok()?, n.checked_sub(1)?),
        (a, b) => (a.parse().ok()?, b.parse::<usize>().ok()?.min(n.checked_sub(1)?)),
    };
    (a <= b && b < n).then_some((a, b))
}

#[cfg(test)]
mod tests {
    #[test]
    fn ranges() {
        assert_eq!(super::parse_range("bytes=0-9", 100), Some((0, 9)));
        assert_eq!(super::parse_range("bytes=90-", 100), Some((90, 99)));
        assert_eq!(super::parse_range("bytes=-10", 100), Some((90, 99)));
        assert_eq!(super::parse_range("bytes=50-500", 100), Some((50, 99)));
        assert_eq!(super::parse_range("bytes=100-", 100), None);
        assert_eq!(super::parse_range("items=0-1", 100), None);
    }
}
