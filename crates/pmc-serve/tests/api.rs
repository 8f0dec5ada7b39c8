//! The HTTP API of `pmc serve` with good and bad input, over real sockets: the page, samples,
//! describe jobs (upload, sample, progress events, cancel, queue), edit, synthesise, downloads,
//! live frames, and the guards (Host check, upload limit, content sniffing).

use pmc_serve::{start_background, Background, Config, Sample};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const SAMPLE_KEYPOINTS: &str = "samples/sports2d/reference_keypoints_mediapipe_box_person.json";

fn model() -> &'static pmc_describe::Model {
    static M: std::sync::OnceLock<&'static pmc_describe::Model> = std::sync::OnceLock::new();
    M.get_or_init(|| Box::leak(Box::new(pmc_describe::Model::load_dir(&repo().join("models/default")).expect("bundled model"))))
}

fn server(max_upload: usize, jobs: usize) -> Background {
    let cfg = Config {
        host: "127.0.0.1".parse().unwrap(),
        port: 0,
        max_upload,
        jobs,
        model: model(),
        library: pmc_concepts::ConceptLibrary::load(&repo().join("models/default/concepts.json")).expect("bundled library"),
        samples: vec![Sample {
            id: "sports2d".into(),
            title: "sports2d".into(),
            video: Some(repo().join("samples/sports2d/sports2d_box.webm")),
            keypoints: Some(repo().join(SAMPLE_KEYPOINTS)),
        }],
        pose: pmc_pose::PoseOptions::default(),
    };
    start_background(cfg).expect("server starts")
}

struct Reply {
    status: u16,
    headers: String,
    body: Vec<u8>,
}

impl Reply {
    fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&self.body)))
    }
    fn error(&self) -> String {
        let v = self.json();
        let e = v["error"].as_str().unwrap_or_else(|| panic!("no error in {v}")).to_string();
        assert!(!e.contains('\n'), "{e}");
        e
    }
}

/// One HTTP/1.1 request (`Connection: close`); `host` None sends none.
fn http(s: &Background, method: &str, path: &str, host: Option<&str>, extra: &[(&str, &str)], body: &[u8]) -> Reply {
    let mut c = TcpStream::connect(s.addr).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    let mut req = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\nContent-Length: {}\r\n", body.len());
    if let Some(h) = host {
        req.push_str(&format!("Host: {h}\r\n"));
    }
    for (k, v) in extra {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    c.write_all(req.as_bytes()).unwrap();
    // A refused upload may be answered before it is all sent.
    let _ = c.write_all(body);
    let mut raw = Vec::new();
    let _ = c.read_to_end(&mut raw);
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap_or_else(|| panic!("no header end in {:?}", String::from_utf8_lossy(&raw)));
    let headers = String::from_utf8_lossy(&raw[..split]).to_string();
    let status: u16 = headers.split_whitespace().nth(1).unwrap().parse().unwrap();
    let mut body = raw[split + 4..].to_vec();
    if headers.to_ascii_lowercase().contains("transfer-encoding: chunked") {
        body = dechunk(&body);
    }
    Reply { status, headers, body }
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(p) = b.windows(2).position(|w| w == b"\r\n") {
        let n = usize::from_str_radix(String::from_utf8_lossy(&b[..p]).trim(), 16).unwrap_or(0);
        if n == 0 {
            break;
        }
        out.extend_from_slice(&b[p + 2..p + 2 + n]);
        b = &b[p + 4 + n..];
    }
    out
}

fn host(s: &Background) -> String {
    s.addr.to_string()
}

fn get(s: &Background, path: &str) -> Reply {
    http(s, "GET", path, Some(&host(s)), &[], b"")
}

fn post(s: &Background, path: &str, body: &[u8]) -> Reply {
    http(s, "POST", path, Some(&host(s)), &[], body)
}

fn post_json(s: &Background, path: &str, v: serde_json::Value) -> Reply {
    http(s, "POST", path, Some(&host(s)), &[("Content-Type", "application/json")], v.to_string().as_bytes())
}

/// Polls a job until it has ended.
fn wait(s: &Background, job: &str) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        let v = get(s, &format!("/api/jobs/{job}")).json();
        if ["done", "failed", "cancelled"].contains(&v["state"].as_str().unwrap()) {
            return v;
        }
        assert!(t0.elapsed() < Duration::from_secs(180), "job {job} did not end: {v}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn sample_bytes() -> Vec<u8> {
    std::fs::read(repo().join(SAMPLE_KEYPOINTS)).unwrap()
}

fn has_ffmpeg() -> bool {
    std::process::Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success())
}

#[test]
fn page_assets_samples_and_guards() {
    let s = server(pmc_serve::DEFAULT_MAX_UPLOAD, 1);
    let page = get(&s, "/");
    assert_eq!(page.status, 200);
    assert!(String::from_utf8_lossy(&page.body).contains("/assets/app.js"));
    assert!(get(&s, "/assets/app.js").headers.contains("text/javascript"));
    assert_eq!(get(&s, "/assets/app.css").status, 200);
    let samples = get(&s, "/api/samples").json();
    assert_eq!(samples[0]["id"], "sports2d");
    let nf = get(&s, "/api/nope");
    assert_eq!(nf.status, 404);
    nf.error();
    // DNS rebinding: another Host is refused, loopback names are served.
    let bad = http(&s, "GET", "/api/samples", Some("evil.example:80"), &[], b"");
    assert_eq!(bad.status, 403);
    assert!(bad.error().contains("evil.example"));
    assert_eq!(http(&s, "GET", "/api/samples", None, &[], b"").status, 400);
    let port = s.addr.port();
    assert_eq!(http(&s, "GET", "/api/samples", Some(&format!("localhost:{port}")), &[], b"").status, 200);
    assert_eq!(http(&s, "GET", "/api/samples", Some(&format!("localhost:{}", port + 1)), &[], b"").status, 403);
}

#[test]
fn an_upload_is_described_with_progress_events_and_its_motion_downloads() {
    let s = server(pmc_serve::DEFAULT_MAX_UPLOAD, 1);
    let r = post(&s, "/api/jobs?name=box.json", &sample_bytes());
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    let job = r.json()["job"].as_str().unwrap().to_string();
    // Server-sent events: progress, then one `end` with the final state.
    let ev = get(&s, &format!("/api/jobs/{job}/events"));
    assert!(ev.headers.contains("text/event-stream"), "{}", ev.headers);
    let text = String::from_utf8_lossy(&ev.body).to_string();
    assert!(text.contains("event: end") && text.contains("\"state\":\"done\""), "{text}");
    let v = wait(&s, &job);
    let res = &v["result"];
    assert_eq!(res["kind"], "keypoints");
    assert!(res["program_text"].as_str().unwrap().starts_with("jump_jack x2 ("), "{}", res["program_text"]);
    assert_eq!(res["motion"]["frames"].as_array().unwrap().len(), 120);
    assert_eq!(res["motion"]["frames"][0].as_array().unwrap().len(), 33);
    let m = res["motion"]["motion"].as_str().unwrap();
    let j = get(&s, &format!("/api/motions/{m}.json"));
    assert_eq!(j.status, 200);
    assert!(j.headers.contains("attachment"));
    let npy = get(&s, &format!("/api/motions/{m}.npy"));
    assert!(npy.body.starts_with(b"\x93NUMPY"));
    let gif = get(&s, &format!("/api/motions/{m}.gif"));
    assert!(gif.body.starts_with(b"GIF89a"), "{}", gif.status);
    assert_eq!(get(&s, &format!("/api/motions/{m}.bmp")).status, 400);
    assert_eq!(get(&s, "/api/motions/m999.json").status, 404);
    assert_eq!(get(&s, "/api/jobs/j999").status, 404);
    // The keypoint upload was read and removed; its job has no video.
    assert_eq!(get(&s, &format!("/api/jobs/{job}/video")).status, 404);
}

#[test]
fn bad_uploads_are_one_line_errors_and_the_server_keeps_serving() {
    let s = server(64 * 1024, 1);
    // Wrong type, sniffed from the bytes whatever the name says.
    let png = post(&s, "/api/jobs?name=clip.mp4", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR");
    assert_eq!(png.status, 415);
    assert!(png.error().contains("not a video"), "{}", png.error());
    assert_eq!(post(&s, "/api/jobs?name=empty.json", b"").status, 415);
    // Oversize: over the 64 KiB limit of this server.
    let big = post(&s, "/api/jobs?name=big.json", &vec![b' '; 200 * 1024]);
    assert_eq!(big.status, 413, "{}", String::from_utf8_lossy(&big.body));
    // Truncated: accepted (it looks like JSON), then the job fails with the reader's message.
    let bytes = sample_bytes();
    let cut = &bytes[..bytes.len() / 3];
    let s2 = server(pmc_serve::DEFAULT_MAX_UPLOAD, 1);
    let r = post(&s2, "/api/jobs?name=cut.json", cut);
    assert_eq!(r.status, 202);
    let v = wait(&s2, r.json()["job"].as_str().unwrap());
    assert_eq!(v["state"], "failed", "{v}");
    let e = v["error"].as_str().unwrap();
    assert!(e.starts_with("cut.json: ") && !e.contains('\n') && !e.contains("upload-"), "{e}");
    // Still serving.
    assert_eq!(get(&s, "/api/samples").status, 200);
    assert_eq!(get(&s2, "/api/samples").status, 200);
    assert_eq!(post(&s2, "/api/jobs?sample=nope", b"").status, 400);
}

#[test]
fn edit_and_synthesise_good_and_bad() {
    let s = server(pmc_serve::DEFAULT_MAX_UPLOAD, 1);
    let job = post(&s, "/api/jobs?name=box.json", &sample_bytes()).json()["job"].as_str().unwrap().to_string();
    assert_eq!(wait(&s, &job)["state"], "done");
    let e = post_json(&s, "/api/edit", serde_json::json!({"job": job, "ops": "count 1 4"}));
    assert_eq!(e.status, 200, "{}", String::from_utf8_lossy(&e.body));
    let v = e.json();
    assert_eq!((v["old_program"].as_str(), v["program"].as_str()), (Some("jump_jack x2"), Some("jump_jack x4")));
    assert!(v["num_frames"].as_u64().unwrap() > 120);
    let p = post_json(&s, "/api/edit", serde_json::json!({"job": job, "program": "jump_jack x3"})).json();
    assert_eq!(p["program"], "jump_jack x3");
    for (body, status, needle) in [
        (serde_json::json!({"job": job, "ops": "count 9 4"}), 400, "block"),
        (serde_json::json!({"job": job, "ops": "insert 1 frobnicate x2"}), 400, "frobnicate"),
        (serde_json::json!({"job": job}), 400, "ops"),
        (serde_json::json!({"job": "j999", "ops": "count 1 4"}), 404, "j999"),
    ] {
        let r = post_json(&s, "/api/edit", body.clone());
        assert_eq!(r.status, status, "{body}: {}", String::from_utf8_lossy(&r.body));
        assert!(r.error().contains(needle), "{body}: {}", r.error());
    }
    let bad_json = http(&s, "POST", "/api/edit", Some(&host(&s)), &[("Content-Type", "application/json")], b"{\"job\": ");
    assert_eq!(bad_json.status, 400);
    bad_json.error();
    // Synthesis, described back the same.
    let y = post_json(&s, "/api/synthesize", serde_json::json!({"program": "squat x3; jump_jack x2", "seed": 0}));
    assert_eq!(y.status, 200, "{}", String::from_utf8_lossy(&y.body));
    let y = y.json();
    assert_eq!(y["program"], "squat x3; jump_jack x2");
    let described: Vec<(String, u64)> =
        y["description"]["program"].as_array().unwrap().iter().map(|b| (b["concept"].as_str().unwrap().into(), b["count"].as_u64().unwrap())).collect();
    assert_eq!(described, [("squat".to_string(), 3), ("jump_jack".to_string(), 2)]);
    // The same seed, the same motion.
    let again = post_json(&s, "/api/synthesize", serde_json::json!({"program": "squat x3; jump_jack x2", "seed": 0})).json();
    assert_eq!(again["frames"], y["frames"]);
    for (prog, needle) in [("frobnicate x3", "unknown concept 'frobnicate'"), ("squat x0", ""), ("squat x500", "")] {
        let r = post_json(&s, "/api/synthesize", serde_json::json!({ "program": prog }));
        assert_eq!(r.status, 400, "{prog}: {}", String::from_utf8_lossy(&r.body));
        assert!(r.error().contains(needle), "{prog}: {}", r.error());
    }
}

#[test]
fn eight_concurrent_uploads_queue_and_all_come_back_right_and_one_can_be_cancelled() {
    let s = server(pmc_serve::DEFAULT_MAX_UPLOAD, 1);
    let bytes = sample_bytes();
    let replies: Vec<serde_json::Value> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..8).map(|i| {
            let (s, bytes) = (&s, &bytes);
            sc.spawn(move || post(s, &format!("/api/jobs?name=c{i}.json"), bytes).json())
        }).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut ids: Vec<String> = replies.iter().map(|r| r["job"].as_str().unwrap().to_string()).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 8);
    // One runs at a time: the others were queued with positions.
    let positions: Vec<u64> = ids.iter().map(|id| get(&s, &format!("/api/jobs/{id}")).json()["queue_position"].as_u64().unwrap()).collect();
    let cancelled = ids.last().unwrap().clone();
    let c = http(&s, "DELETE", &format!("/api/jobs/{cancelled}"), Some(&host(&s)), &[], b"").json();
    for id in &ids {
        let v = wait(&s, id);
        if *id == cancelled && v["state"] == "cancelled" {
            continue;
        }
        assert_eq!(v["state"], "done", "{v}");
        assert!(v["result"]["program_text"].as_str().unwrap().starts_with("jump_jack x2 ("), "{v}");
    }
    assert!(positions.iter().any(|&p| p > 0) || c["state"] == "done", "positions {positions:?}");
    assert!(["cancelled", "done"].contains(&c["state"].as_str().unwrap()), "{c}");
}

#[test]
fn the_sample_video_and_live_frames() {
    if !has_ffmpeg() {
        eprintln!("skipped: ffmpeg is not on the PATH (video decoding)");
        return;
    }
    let s = server(pmc_serve::DEFAULT_MAX_UPLOAD, 1);
    let r = post(&s, "/api/jobs?sample=sports2d", b"");
    assert_eq!(r.status, 202);
    let job = r.json()["job"].as_str().unwrap().to_string();
    let v = wait(&s, &job);
    assert_eq!(v["result"]["kind"], "video", "{v}");
    assert!(v["result"]["program_text"].as_str().unwrap().starts_with("jump_jack x2 ("), "{}", v["result"]["program_text"]);
    assert_eq!(v["result"]["image_size"], serde_json::json!([640, 600]));
    // The video, whole and by byte range (the page seeks).
    let whole = get(&s, &format!("/api/jobs/{job}/video"));
    assert!(whole.headers.contains("video/webm") && whole.headers.contains("accept-ranges: bytes"), "{}", whole.headers);
    let part = http(&s, "GET", &format!("/api/jobs/{job}/video"), Some(&host(&s)), &[("Range", "bytes=0-99")], b"");
    assert_eq!(part.status, 206);
    assert_eq!(part.body, whole.body[..100]);
    // Live: the same clip's frames as RGBA, through a session.
    let path = repo().join("samples/sports2d/sports2d_box.webm");
    let out = std::process::Command::new("ffmpeg").args(["-v", "error", "-i"]).arg(&path).args(["-f", "rawvideo", "-pix_fmt", "rgba", "-"]).output().unwrap();
    assert!(out.status.success());
    let (w, h) = (640usize, 600usize);
    let frames: Vec<&[u8]> = out.stdout.chunks_exact(w * h * 4).collect();
    assert_eq!(frames.len(), 120);
    let sid = post(&s, "/api/live?fps=30", b"").json()["session"].as_str().unwrap().to_string();
    let wrong = post(&s, &format!("/api/live/{sid}/frame?w=10&h=10"), b"abc");
    assert_eq!(wrong.status, 400);
    assert!(wrong.error().contains("RGBA"));
    let mut reps = 0;
    for f in &frames {
        let r = post(&s, &format!("/api/live/{sid}/frame?w={w}&h={h}"), f);
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        reps += r.json()["events"].as_array().unwrap().iter().filter(|e| e["event"] == "repetition").count();
    }
    assert!(reps >= 1, "no repetition reported while the clip played");
    let end = http(&s, "DELETE", &format!("/api/live/{sid}"), Some(&host(&s)), &[], b"").json();
    assert!(end["program_text"].as_str().unwrap().starts_with("jump_jack x2 ("), "{end}");
    assert_eq!(post(&s, &format!("/api/live/{sid}/frame?w={w}&h={h}"), frames[0]).status, 404);
}
