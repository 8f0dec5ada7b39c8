//! `pmc serve`: a local web app over pmc's stages (see README.md for the HTTP API).
//!
//! The front door is [`serve`] (bind and run until Ctrl-C) over [`router`]: the page and its
//! assets (compiled in), the `/api/` routes, and the guards every request passes: the `Host`
//! check against DNS rebinding and the upload size limit. Long work (pose tracking and
//! description) runs as queued jobs on blocking threads, at most [`Config::jobs`] at once, with
//! progress as server-sent events and cancellation ([`jobs`]); edits, synthesis and live frames
//! are answered directly ([`api`]). Uploads live in a private temporary directory under
//! server-chosen names and are removed with their job or when the server stops.
//!
//! Architecture invariant: this crate calls the stages' front doors (`pmc_io::read_input`,
//! `pmc_pose`, `Describer`, `LiveDescriber`, `pmc_concepts::edit::Editor`,
//! `pmc_concepts::synthesize`, `pmc_render`) and spells no pipeline out itself; it never prints
//! but for the address it serves and the non-loopback warning (through the caller).

pub mod api;
pub mod jobs;
pub mod sniff;

use axum::extract::{Request, State};
use axum::http::{header, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, get, post};
use axum::Router;
use pmc_concepts::ConceptLibrary;
use pmc_describe::Model;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

/// The default upload limit.
pub const DEFAULT_MAX_UPLOAD: usize = 500 * 1024 * 1024;

/// A bundled sample the page offers.
#[derive(Clone, Debug)]
pub struct Sample {
    pub id: String,
    pub title: String,
    /// Its video, where there is one and ffmpeg can decode it.
    pub video: Option<PathBuf>,
    /// Its keypoints (used where there is no video or video decoding is unavailable).
    pub keypoints: Option<PathBuf>,
}

/// What the server serves with.
pub struct Config {
    pub host: std::net::IpAddr,
    pub port: u16,
    pub max_upload: usize,
    /// Jobs that run at once; the rest queue.
    pub jobs: usize,
    pub model: &'static Model,
    pub library: ConceptLibrary,
    pub samples: Vec<Sample>,
    /// Pose model for videos and the live panel.
    pub pose: pmc_pose::PoseOptions,
}

/// Shared state of the handlers.
pub struct App {
    pub cfg: Config,
    /// The `Host` values accepted.
    allowed_hosts: Vec<String>,
    pub jobs: jobs::Jobs,
    pub store: api::Store,
    /// Private directory of uploads and downloads (removed when the server stops).
    pub tmp: tempfile::TempDir,
}

/// The `Host` header values a server on `host:port` answers to: its own address, and the
/// loopback names when it is on loopback.
pub fn allowed_hosts(host: std::net::IpAddr, port: u16) -> Vec<String> {
    let mut v = vec![match host {
        std::net::IpAddr::V6(h) => format!("[{h}]:{port}"),
        h => format!("{h}:{port}"),
    }];
    if host.is_loopback() || host.is_unspecified() {
        v.extend([format!("127.0.0.1:{port}"), format!("localhost:{port}"), format!("[::1]:{port}")]);
    }
    v
}

/// The state of a server with `cfg` (`port` is the one actually bound).
pub fn app(cfg: Config) -> std::io::Result<Arc<App>> {
    let tmp = tempfile::Builder::new().prefix("pmc-serve-").tempdir()?;
    // Load the pose models before serving rather than in the first video's job (about half a
    // second); a missing model is reported by the jobs that need it.
    drop(pmc_pose::PoseTracker::new(&cfg.pose, 30.0));
    Ok(Arc::new(App { allowed_hosts: allowed_hosts(cfg.host, cfg.port), jobs: jobs::Jobs::new(cfg.jobs), store: api::Store::default(), tmp, cfg }))
}

const INDEX: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const APP_CSS: &str = include_str!("../assets/app.css");

/// Every route of the app.
pub fn router(app: Arc<App>) -> Router {
    let limit = app.cfg.max_upload;
    Router::new()
        .route("/", get(|| async { ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], INDEX) }))
        .route("/assets/app.js", get(|| async { ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8")], APP_JS) }))
        .route("/assets/app.css", get(|| async { ([(header::CONTENT_TYPE, "text/css; charset=utf-8")], APP_CSS) }))
        .route("/api/samples", get(api::samples))
        .route("/api/jobs", post(jobs::create))
        .route("/api/jobs/{id}", get(jobs::show).delete(jobs::cancel))
        .route("/api/jobs/{id}/events", get(jobs::events))
        .route("/api/jobs/{id}/video", get(jobs::video))
        .route("/api/edit", post(api::edit))
        .route("/api/synthesize", post(api::synthesize))
        .route("/api/motions/{file}", get(api::download))
        .route("/api/live", post(api::live_start))
        .route("/api/live/{id}/frame", post(api::live_frame))
        .route("/api/live/{id}", delete(api::live_stop))
        .fallback(|| async { api::error(StatusCode::NOT_FOUND, "no such page or API route") })
        .layer(axum::extract::DefaultBodyLimit::max(limit))
        .layer(axum::middleware::from_fn_with_state(app.clone(), check_host))
        .with_state(app)
}

/// Refuses a request whose `Host` is not the served host (a page of another site resolving its
/// name to 127.0.0.1 must not reach the API: DNS rebinding).
async fn check_host(State(app): State<Arc<App>>, req: Request, next: Next) -> Response {
    let host = req.headers().get(header::HOST).and_then(|h| h.to_str().ok()).map(|h| h.to_ascii_lowercase());
    match host {
        Some(h) if app.allowed_hosts.contains(&h) => next.run(req).await,
        Some(h) => api::error(StatusCode::FORBIDDEN, &format!("Host '{h}' is not this server ({})", app.allowed_hosts[0])).into_response(),
        None => api::error(StatusCode::BAD_REQUEST, "no Host header").into_response(),
    }
}

/// Binds `cfg.host:cfg.port` (port 0: any free port) and serves until Ctrl-C; `on_bound` gets
/// the bound address first (to print it). Uploads are removed on the way out.
pub async fn serve(mut cfg: Config, on_bound: impl FnOnce(SocketAddr)) -> std::io::Result<()> {
    let listener = tokio::net::TcpListener::bind((cfg.host, cfg.port)).await?;
    let addr = listener.local_addr()?;
    cfg.port = addr.port();
    let app = app(cfg)?;
    on_bound(addr);
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    let res = axum::serve(listener, router(app.clone())).with_graceful_shutdown(shutdown).await;
    app.jobs.cancel_all();
    res
}

/// A server running on its own thread (tests, `pmc bench serve`): stopped when dropped.
pub struct Background {
    pub addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Background {
    /// `http://ADDR` of the server.
    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Starts a server with `cfg` on a thread of its own (`cfg.port` 0: a free port) and returns
/// once it listens.
pub fn start_background(mut cfg: Config) -> std::io::Result<Background> {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let listener = rt.block_on(tokio::net::TcpListener::bind((cfg.host, cfg.port)))?;
    let addr = listener.local_addr()?;
    cfg.port = addr.port();
    let app = app(cfg)?;
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let thread = std::thread::spawn(move || {
        rt.block_on(async move {
            let _ = axum::serve(listener, router(app.clone()))
                .with_graceful_shutdown(async {
                    let _ = rx.await;
                })
                .await;
            app.jobs.cancel_all();
        });
    });
    Ok(Background { addr, stop: Some(tx), thread: Some(thread) })
}
