//! The direct API routes: samples, edit, synthesise, downloads, and live sessions.

use crate::jobs::lock;
use crate::App;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use pmc_concepts::ConceptLibrary;
use pmc_describe::{Describer, LiveDescriber, LiveEvent, LiveParams};
use pmc_motion::{CoordSpace, Layout, Sequence};
use serde::Deserialize;
use serde_json::{json, Value};
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Motions kept for download (the newest).
pub const KEEP_MOTIONS: usize = 64;
/// Live sessions at once.
pub const MAX_LIVE: usize = 4;
/// Most repetitions a program to synthesise may hold (a web request answers in seconds).
pub const MAX_REPETITIONS: usize = 200;

/// An API error: a status and one line, sent as `{"error": "..."}`.
#[derive(Debug)]
pub struct ApiError(pub StatusCode, pub String);

impl ApiError {
    pub fn new(s: StatusCode, m: impl Into<String>) -> ApiError {
        ApiError(s, m.into())
    }
    pub fn bad(m: impl Into<String>) -> ApiError {
        ApiError(StatusCode::BAD_REQUEST, m.into())
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        error(self.0, &self.1)
    }
}

/// `{"error": msg}` with `status`; the message kept to one line.
pub fn error(status: StatusCode, msg: &str) -> Response {
    let line: String = msg.chars().map(|c| if c.is_control() { ' ' } else { c }).take(500).collect();
    (status, Json(json!({ "error": line }))).into_response()
}

/// Whether ffmpeg is on the PATH (videos, MP4 downloads).
pub fn ffmpeg_available() -> bool {
    static ON_PATH: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON_PATH.get_or_init(|| {
        std::process::Command::new("ffmpeg").arg("-version").stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).status().is_ok_and(|s| s.success())
    })
}

/// A live session: the pose tracker and the live describer of one camera.
pub struct LiveSession {
    tracker: pmc_pose::PoseTracker,
    live: LiveDescriber<'static>,
    frames: usize,
    fps: f64,
    current: Option<(String, usize)>,
}

/// A motion as written (JSON, NPY) and as drawn (GIF, MP4, the page).
type Stored = (Sequence, Sequence);

/// Motions (for download) and live sessions.
#[derive(Default)]
pub struct Store {
    motions: Mutex<(HashMap<String, Arc<Stored>>, VecDeque<String>)>,
    live: Mutex<HashMap<String, Arc<Mutex<Option<LiveSession>>>>>,
    next: AtomicU64,
}

impl Store {
    /// Keeps a motion for download; returns its id. A canonical-space input (a file `pmc
    /// synthesize` wrote) is drawn with each frame's aspect ratio re-estimated.
    pub fn add_motion(&self, seq: Sequence) -> String {
        let drawn = if seq.space == CoordSpace::Canonical { pmc_concepts::display::restore_aspect(&seq) } else { seq.clone() };
        self.add_drawn(seq, drawn)
    }

    /// Keeps a synthesised or edited motion for download; returns its id. It is drawn as `pmc
    /// synthesize --gif` draws it ([`pmc_concepts::display::for_drawing`]).
    pub fn add_synthesised(&self, seq: Sequence, lib: &ConceptLibrary, reps: &[pmc_concepts::synth::OutRepetition]) -> String {
        let drawn = pmc_concepts::display::for_drawing(&seq, lib, reps);
        self.add_drawn(seq, drawn)
    }

    fn add_drawn(&self, seq: Sequence, drawn: Sequence) -> String {
        let id = format!("m{}", self.next.fetch_add(1, Ordering::Relaxed) + 1);
        let mut m = lock(&self.motions);
        m.0.insert(id.clone(), Arc::new((seq, drawn)));
        m.1.push_back(id.clone());
        while m.1.len() > KEEP_MOTIONS {
            if let Some(old) = m.1.pop_front() {
                m.0.remove(&old);
            }
        }
        id
    }

    fn motion(&self, id: &str) -> Option<Arc<Stored>> {
        lock(&self.motions).0.get(id).cloned()
    }

    /// The motion as the page draws it.
    pub fn drawn(&self, id: &str) -> Option<Sequence> {
        self.motion(id).map(|m| m.1.clone())
    }
}

/// A motion as the page draws it: frames of `[x, y, confidence]` (null where missing).
pub fn motion_json(id: &str, seq: &Sequence) -> Value {
    let frames: Vec<Value> = (0..seq.num_frames())
        .map(|t| {
            Value::Array(
                seq.frame(t)
                    .iter()
                    .zip(seq.frame_conf(t))
                    .map(|(p, c)| if p[0].is_finite() { json!([round2(p[0]), round2(p[1]), round2(*c as f64)]) } else { Value::Null })
                    .collect(),
            )
        })
        .collect();
    json!({
        "motion": id,
        "fps": seq.fps.unwrap_or(30.0),
        "num_frames": seq.num_frames(),
        "layout": seq.layout().name(),
        "limbs": seq.layout().limbs(),
        "frames": frames,
    })
}

fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

/// `GET /api/samples`.
pub async fn samples(State(app): State<Arc<App>>) -> Json<Value> {
    let v: Vec<Value> = app
        .cfg
        .samples
        .iter()
        .map(|s| json!({"id": s.id, "title": s.title, "kind": if s.video.is_some() && ffmpeg_available() { "video" } else { "keypoints" }}))
        .collect();
    Json(Value::Array(v))
}

/// Runs blocking work off the async threads; a panic there is a 500, never a dead server.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> Result<T, ApiError> + Send + 'static) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(f).await.unwrap_or_else(|e| Err(ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, format!("internal error: {e}"))))
}

#[derive(Deserialize)]
pub struct EditBody {
    job: String,
    ops: Option<String>,
    program: Option<String>,
    #[serde(default)]
    seed: u64,
}

/// `POST /api/edit`: a done job's motion edited through its program.
pub async fn edit(State(app): State<Arc<App>>, body: Result<Json<EditBody>, axum::extract::rejection::JsonRejection>) -> Result<Json<Value>, ApiError> {
    let Json(b) = body.map_err(|e| ApiError::bad(e.body_text()))?;
    let job = app.jobs.get(&b.job).ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("no job '{}'", b.job)))?;
    let done = lock(&job.done).clone().ok_or_else(|| ApiError::bad(format!("job '{}' has not finished", b.job)))?;
    blocking(move || {
        let lib = &app.cfg.library;
        let names = lib.names();
        let mut ed = pmc_concepts::edit::Editor::new(&done.seq, &done.desc).map_err(|e| ApiError::bad(e.to_string()))?;
        let old = ed.program().to_string();
        match (&b.program, &b.ops) {
            (Some(p), _) => {
                let p = pmc_concepts::Program::parse(p, &names).map_err(|e| ApiError::bad(e.to_string()))?;
                ed.apply_program(&p, &names).map_err(|e| ApiError::bad(e.to_string()))?;
            }
            (None, Some(o)) => {
                ed.apply_ops(o, &names).map_err(|e| ApiError::bad(e.to_string()))?;
            }
            (None, None) => return Err(ApiError::bad("give \"ops\" (e.g. \"count 1 4\") or a new \"program\"")),
        }
        let total: usize = ed.program().blocks.iter().map(|b| b.count).sum();
        if total > MAX_REPETITIONS {
            return Err(ApiError::bad(format!("the edited program has {total} repetitions; at most {MAX_REPETITIONS} here")));
        }
        let opts = pmc_concepts::SynthOptions { seed: b.seed, ..ed.options(lib) };
        let out = ed.render(lib, &opts).map_err(|e| ApiError::bad(e.to_string()))?;
        let seq = out.sequence().map_err(|e| ApiError::bad(e.to_string()))?;
        let id = app.store.add_synthesised(seq, lib, &out.synthesis.repetitions);
        let mut v = motion_json(&id, &app.store.drawn(&id).ok_or_else(|| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "the motion was dropped"))?);
        v["old_program"] = json!(old);
        v["program"] = json!(ed.program().to_string());
        Ok(Json(v))
    })
    .await
}

#[derive(Deserialize)]
pub struct SynthBody {
    program: String,
    #[serde(default)]
    seed: u64,
}

/// `POST /api/synthesize`: motion from a program, and that motion described back.
pub async fn synthesize(State(app): State<Arc<App>>, body: Result<Json<SynthBody>, axum::extract::rejection::JsonRejection>) -> Result<Json<Value>, ApiError> {
    let Json(b) = body.map_err(|e| ApiError::bad(e.body_text()))?;
    blocking(move || {
        let lib = &app.cfg.library;
        let program = pmc_concepts::Program::parse(&b.program, &lib.names()).map_err(|e| ApiError::bad(e.to_string()))?;
        let total: usize = program.blocks.iter().map(|b| b.count).sum();
        if total > MAX_REPETITIONS {
            return Err(ApiError::bad(format!("the program has {total} repetitions; at most {MAX_REPETITIONS} here")));
        }
        let opts = pmc_concepts::SynthOptions { seed: b.seed, ..pmc_concepts::SynthOptions::default() };
        let s = pmc_concepts::synthesize(lib, &program, &opts).map_err(|e| ApiError::bad(e.to_string()))?;
        let mut seq = s.sequence().map_err(|e| ApiError::bad(e.to_string()))?;
        seq.source.name = program.to_string();
        let d = Describer::new(app.cfg.model).describe(&seq).map_err(|e| ApiError::bad(e.to_string()))?;
        let fps = seq.fps;
        let id = app.store.add_synthesised(seq, lib, &s.repetitions);
        let mut v = motion_json(&id, &app.store.drawn(&id).ok_or_else(|| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "the motion was dropped"))?);
        v["program"] = json!(program.to_string());
        v["described"] = json!(d.program_text(fps));
        v["description"] = json!(d);
        Ok(Json(v))
    })
    .await
}

/// `GET /api/motions/ID.EXT`: a motion as JSON, NPY, GIF or MP4.
pub async fn download(State(app): State<Arc<App>>, Path(file): Path<String>) -> Result<Response, ApiError> {
    let (id, ext) = file.rsplit_once('.').ok_or_else(|| ApiError::bad(format!("'{file}': name a format: .json, .npy, .gif or .mp4")))?;
    let seq = app.store.motion(id).ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("no motion '{id}'")))?;
    let (ext, id) = (ext.to_string(), id.to_string());
    let dir = app.tmp.path().to_path_buf();
    blocking(move || {
        let mime = match ext.as_str() {
            "json" => "application/json",
            "npy" => "application/octet-stream",
            "gif" => "image/gif",
            "mp4" => "video/mp4",
            _ => return Err(ApiError::bad(format!("'{ext}': no such format (json, npy, gif, mp4)"))),
        };
        let path = dir.join(format!("download-{id}-{}.{ext}", std::process::id()));
        let res = write(&seq.0, &seq.1, &ext, &path);
        let bytes = res.and_then(|_| std::fs::read(&path).map_err(|e| e.to_string()));
        let _ = std::fs::remove_file(&path);
        let bytes = bytes.map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e))?;
        let disposition = format!("attachment; filename=\"{id}.{ext}\"");
        Ok(([(header::CONTENT_TYPE, mime.to_string()), (header::CONTENT_DISPOSITION, disposition)], bytes).into_response())
    })
    .await
}

fn write(seq: &Sequence, drawn: &Sequence, ext: &str, path: &std::path::Path) -> Result<(), String> {
    let scene = pmc_render::Scene::new(drawn);
    let ro = pmc_render::RenderOptions::default();
    match ext {
        "json" => pmc_io::write_sequence_json(seq, path).map_err(|e| e.to_string()),
        "npy" => pmc_io::write_npy(seq, path).map_err(|e| e.to_string()),
        "gif" => pmc_render::write_gif(&scene, &ro, path).map(|_| ()).map_err(|e| e.to_string()),
        _ => pmc_render::write_mp4(&scene, &ro, path, std::path::Path::new("ffmpeg")).map(|_| ()).map_err(|e| e.to_string()),
    }
}

#[derive(Deserialize)]
pub struct LiveQuery {
    fps: Option<f64>,
}

/// `POST /api/live?fps=F`: a live session (pose tracker + live describer).
pub async fn live_start(State(app): State<Arc<App>>, Query(q): Query<LiveQuery>) -> Result<Json<Value>, ApiError> {
    if lock(&app.store.live).len() >= MAX_LIVE {
        return Err(ApiError::new(StatusCode::TOO_MANY_REQUESTS, format!("{MAX_LIVE} live sessions already; stop one first")));
    }
    let fps = q.fps.filter(|f| f.is_finite() && *f > 0.0 && *f <= 120.0).unwrap_or(15.0);
    let app2 = app.clone();
    let session = blocking(move || {
        let tracker = pmc_pose::PoseTracker::new(&app2.cfg.pose, fps).map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
        let live = LiveDescriber::new(Describer::new(app2.cfg.model), Layout::BlazePose33, CoordSpace::Pixels, Some(fps), LiveParams::default())
            .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?
            .named("live");
        Ok(LiveSession { tracker, live, frames: 0, fps, current: None })
    })
    .await?;
    let id = format!("l{}", app.store.next.fetch_add(1, Ordering::Relaxed) + 1);
    lock(&app.store.live).insert(id.clone(), Arc::new(Mutex::new(Some(session))));
    Ok(Json(json!({ "session": id })))
}

#[derive(Deserialize)]
pub struct FrameQuery {
    w: usize,
    h: usize,
    /// Capture time in seconds since the session started: the frame goes to slot
    /// `round(t * fps)` of the stream, the slots skipped before it count as missing frames.
    t: Option<f64>,
}

fn session(app: &App, id: &str) -> Result<Arc<Mutex<Option<LiveSession>>>, ApiError> {
    lock(&app.store.live).get(id).cloned().ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("no live session '{id}'")))
}

/// `POST /api/live/ID/frame?w=W&h=H` with RGBA bytes: the frame's events.
pub async fn live_frame(State(app): State<Arc<App>>, Path(id): Path<String>, Query(q): Query<FrameQuery>, body: Bytes) -> Result<Json<Value>, ApiError> {
    if q.w == 0 || q.h == 0 || q.w > 4096 || q.h > 4096 || body.len() != q.w * q.h * 4 {
        return Err(ApiError::bad(format!("a {}x{} RGBA frame has {} bytes, not {}", q.w, q.h, q.w * q.h * 4, body.len())));
    }
    let s = session(&app, &id)?;
    blocking(move || {
        let mut g = lock(&s);
        let sess = g.as_mut().ok_or_else(|| ApiError::new(StatusCode::GONE, "the session has ended"))?;
        let slot = match q.t.filter(|t| t.is_finite() && *t >= 0.0) {
            // At most a minute of missing frames at once.
            Some(t) => ((t * sess.fps).round() as usize).min(sess.frames + 60 * sess.fps as usize),
            None => sess.frames,
        };
        let mut ev = Vec::new();
        // A frame from before the last one adds nothing.
        if slot >= sess.frames {
            while sess.frames < slot {
                ev.extend(sess.live.push_missing().map_err(|e| ApiError::bad(e.to_string()))?);
                sess.frames += 1;
            }
            let data: Vec<u8> = body.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
            let img = pmc_pose::Image { width: q.w, height: q.h, data };
            let pose = sess.tracker.process(slot, &img).map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
            sess.frames += 1;
            let now = match pose.landmarks {
                Some(lm) => {
                    let xy: Vec<[f64; 2]> = lm.iter().map(|p| [p[0], p[1]]).collect();
                    let conf: Vec<f32> = lm.iter().map(|p| p[2] as f32).collect();
                    sess.live.push(&xy, &conf)
                }
                None => sess.live.push_missing(),
            }
            .map_err(|e| ApiError::bad(e.to_string()))?;
            ev.extend(now);
        }
        for e in &ev {
            if let LiveEvent::Repetition { concept, count, .. } = e {
                sess.current = Some((concept.clone(), *count));
            }
        }
        let (concept, count) = sess.current.clone().map_or((Value::Null, 0), |(c, n)| (json!(c), n));
        Ok(Json(json!({ "events": ev, "concept": concept, "count": count, "frames": sess.frames })))
    })
    .await
}

/// `DELETE /api/live/ID`: ends the session, with its final program.
pub async fn live_stop(State(app): State<Arc<App>>, Path(id): Path<String>) -> Result<Json<Value>, ApiError> {
    let s = session(&app, &id)?;
    lock(&app.store.live).remove(&id);
    blocking(move || {
        let sess = lock(&s).take().ok_or_else(|| ApiError::new(StatusCode::GONE, "the session has ended"))?;
        let fps = sess.fps;
        let (events, d) = match sess.live.finish() {
            Ok(x) => x,
            // Nobody (or some joint) was never seen: the program is empty, and says why.
            Err(pmc_describe::DescribeError::Input(why)) => {
                (Vec::new(), pmc_describe::Description { name: "live".into(), num_frames: sess.frames, program: Vec::new(), reason: Some(why) })
            }
            Err(e) => return Err(ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())),
        };
        Ok(Json(json!({ "events": events, "program_text": d.program_text(Some(fps)), "description": d })))
    })
    .await
}
