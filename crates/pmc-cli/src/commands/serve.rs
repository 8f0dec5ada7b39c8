//! `pmc serve`: the local web app (crate `pmc-serve`).

use anyhow::{Context as _, Result};
use std::net::IpAddr;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "Examples:\n  pmc serve\n  pmc serve --port 9000 --jobs 2\n  then open http://127.0.0.1:8080/ (or http://127.0.0.1:8080/?open=sample:sports2d)")]
pub struct Args {
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to bind. Anything but loopback lets other machines use the app (a warning is
    /// printed).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Largest upload, in MB.
    #[arg(long, default_value_t = 500)]
    pub max_upload_mb: usize,
    /// Jobs (pose tracking and description) that run at once; the others queue.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Description model directory; default: the bundled model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Concept library; default: DIR/concepts.json of --model DIR where it has one (as
    /// `pmc concepts add` writes), else the bundled models/default/concepts.json.
    #[arg(long)]
    pub concepts: Option<PathBuf>,
    /// Pose model for videos and the live panel: lite, full or heavy.
    #[arg(long, default_value = "full", value_parser = super::pose::parse_model)]
    pub pose_model: pmc_pose::ModelKind,
}

/// The bundled sample (BSD-3-Clause, samples/sports2d), compiled in so an installed binary has it.
const SAMPLE_VIDEO: &[u8] = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../samples/sports2d/sports2d_box.webm"));
const SAMPLE_KEYPOINTS: &[u8] = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../samples/sports2d/reference_keypoints_mediapipe_box_person.json"));

/// The server's configuration from the options, and the directory holding the samples (kept
/// while the server runs).
pub fn config(a: &Args) -> Result<(pmc_serve::Config, tempfile::TempDir)> {
    anyhow::ensure!(a.jobs >= 1, "--jobs must be at least 1");
    anyhow::ensure!(a.max_upload_mb >= 1, "--max-upload-mb must be at least 1");
    let model: &'static pmc_describe::Model = Box::leak(Box::new(super::describe::load_model(&a.model)?));
    let library = super::concepts::library_for(&a.concepts, &a.model)?;
    let dir = tempfile::Builder::new().prefix("pmc-serve-samples-").tempdir().context("creating a directory for the samples")?;
    let video = dir.path().join("sports2d_box.webm");
    let keypoints = dir.path().join("sports2d_box_keypoints.json");
    std::fs::write(&video, SAMPLE_VIDEO).and_then(|_| std::fs::write(&keypoints, SAMPLE_KEYPOINTS)).context("writing the samples")?;
    let samples = vec![pmc_serve::Sample {
        id: "sports2d".into(),
        title: "sports2d: two jumping jacks on a box".into(),
        video: Some(video),
        keypoints: Some(keypoints),
    }];
    let cfg = pmc_serve::Config {
        host: a.host,
        port: a.port,
        max_upload: a.max_upload_mb.saturating_mul(1024 * 1024),
        jobs: a.jobs,
        model,
        library,
        samples,
        pose: pmc_pose::PoseOptions { model: a.pose_model, ..pmc_pose::PoseOptions::default() },
    };
    Ok((cfg, dir))
}

pub fn run(a: Args) -> Result<()> {
    let (cfg, dir) = config(&a)?;
    if !a.host.is_loopback() {
        eprintln!("pmc: warning: serving on {} lets other machines on the network use this app and read what it is given", a.host);
    }
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the server's runtime")?;
    rt.block_on(pmc_serve::serve(cfg, |addr| {
        println!("pmc serve: http://{addr}/  (Ctrl-C stops it)");
    }))
    .with_context(|| format!("serving on {}:{}", a.host, a.port))?;
    drop(dir);
    Ok(())
}

/// `pmc bench serve`: a server on a free port, then through its API the time from opening the
/// bundled sample video to its program, and from an edit to the edited motion.
pub fn bench(repeat: usize) -> Result<()> {
    use std::time::Instant;
    let args = Args { port: 0, host: "127.0.0.1".parse()?, max_upload_mb: 500, jobs: 1, model: None, concepts: None, pose_model: pmc_pose::ModelKind::Full };
    let (cfg, _dir) = config(&args)?;
    let server = pmc_serve::start_background(cfg)?;
    let addr = server.addr;
    let call = |method: &str, path: &str, body: &str| -> Result<serde_json::Value> {
        use std::io::{Read, Write};
        let mut c = std::net::TcpStream::connect(addr)?;
        write!(c, "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}", body.len())?;
        let mut raw = String::new();
        c.read_to_string(&mut raw)?;
        let (_, b) = raw.split_once("\r\n\r\n").context("no HTTP body")?;
        Ok(serde_json::from_str(b)?)
    };
    println!("bench serve: {} (one job at a time, full pose model); the first open tracks the video, later ones find its keypoints in the server's pose cache", server.url());
    let (mut cold, mut open, mut edit) = (0.0, f64::INFINITY, f64::INFINITY);
    let mut program = String::new();
    for k in 0..repeat.max(2) {
        let t0 = Instant::now();
        let job = call("POST", "/api/jobs?sample=sports2d", "")?["job"].as_str().context("no job id")?.to_string();
        let v = loop {
            let v = call("GET", &format!("/api/jobs/{job}"), "")?;
            if v["state"] != "queued" && v["state"] != "running" {
                break v;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        anyhow::ensure!(v["state"] == "done", "the sample job ended {}", v);
        if k == 0 {
            cold = t0.elapsed().as_secs_f64();
        } else {
            open = open.min(t0.elapsed().as_secs_f64());
        }
        program = v["result"]["program_text"].as_str().unwrap_or_default().to_string();
        let t1 = Instant::now();
        let e = call("POST", "/api/edit", &serde_json::json!({"job": job, "ops": "count 1 4"}).to_string())?;
        anyhow::ensure!(e.get("error").is_none(), "edit: {}", e["error"]);
        edit = edit.min(t1.elapsed().as_secs_f64());
    }
    println!("  open the sample video -> its program, first time   {cold:.2} s  (target < 3 s; pose tracking of 120 frames 640x600, then description)  {program}");
    println!("  open the sample video -> its program, again        {open:.2} s  (best of {}; description only)", repeat.max(2) - 1);
    println!("  edit 'count 1 4' -> the edited motion  {edit:.2} s  (target < 1 s)");
    Ok(())
}
