//! The page end to end in a real headless Chromium, over the DevTools protocol: open the bundled
//! sample, seek with a repetition tick, edit, synthesise, and count live from Chromium's fake
//! camera (the sample video as a Y4M file). Screenshots of the panels go to
//! `docs/figures/serve_{see,edit,synth,live}.png`.
//!
//! `cargo test --release -p pmc-serve --test browser`. Skipped (with a reason printed) only where
//! `/usr/bin/chromium` or ffmpeg is missing.

use headless_chrome::protocol::cdp::Page;
use headless_chrome::{Browser, LaunchOptions, Tab};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

type R<T> = Result<T, Box<dyn std::error::Error + Send + Sync>>;

const CHROMIUM: &str = "/usr/bin/chromium";
const POLL: Duration = Duration::from_millis(25);

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("the repository root")
}

/// The fake camera's file: still for LEAD_S, the 4-s sample clip, still for TAIL_S (seconds).
const LEAD_S: f64 = 0.5;
const CLIP_S: f64 = 4.0;
const TAIL_S: f64 = 3.0;

fn ffmpeg_on_path() -> bool {
    std::process::Command::new("ffmpeg")
        .arg("-version")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The server, configured as `pmc serve` configures it, on a free loopback port.
fn server(repo: &Path) -> R<pmc_serve::Background> {
    let model: &'static pmc_describe::Model = Box::leak(Box::new(pmc_describe::Model::load_dir(&repo.join("models/default"))?));
    let library = pmc_concepts::ConceptLibrary::load(&repo.join("models/default/concepts.json"))?;
    let samples = vec![pmc_serve::Sample {
        id: "sports2d".into(),
        title: "sports2d".into(),
        video: Some(repo.join("samples/sports2d/sports2d_box.webm")),
        keypoints: Some(repo.join("samples/sports2d/reference_keypoints_mediapipe_box_person.json")),
    }];
    let cfg = pmc_serve::Config {
        host: std::net::Ipv4Addr::LOCALHOST.into(),
        port: 0,
        max_upload: 500 * 1024 * 1024,
        jobs: 1,
        model,
        library,
        samples,
        pose: pmc_pose::PoseOptions::default(),
    };
    Ok(pmc_serve::start_background(cfg)?)
}

/// A JS expression's value (primitives only: objects come back as `None`).
fn eval(tab: &Tab, expr: &str) -> R<serde_json::Value> {
    Ok(tab.evaluate(expr, false)?.value.unwrap_or(serde_json::Value::Null))
}

fn eval_str(tab: &Tab, expr: &str) -> R<String> {
    Ok(match eval(tab, expr)? {
        serde_json::Value::String(s) => s,
        v => v.to_string(),
    })
}

/// Polls `cond` (a JS expression) until it is `true`; on timeout the error tells `what` and the
/// page's state (`state_expr`, a JS expression giving a string).
fn wait_for(tab: &Tab, cond: &str, timeout: Duration, what: &str) -> R<Duration> {
    let t0 = Instant::now();
    loop {
        if eval(tab, cond)? == serde_json::Value::Bool(true) {
            return Ok(t0.elapsed());
        }
        if t0.elapsed() > timeout {
            let state = eval_str(tab, PAGE_STATE).unwrap_or_else(|e| format!("(cannot read the page: {e})"));
            return Err(format!("timed out after {:.0} s waiting for {what}; page: {state}", timeout.as_secs_f64()).into());
        }
        std::thread::sleep(POLL);
    }
}

/// What the page shows, for failure messages.
const PAGE_STATE: &str = r#"JSON.stringify({
  state: document.body.dataset.state,
  error: document.getElementById('error').hidden ? null : document.getElementById('error').textContent,
  progress: document.getElementById('progress-text').textContent,
  program: document.getElementById('program').textContent,
  edited: document.getElementById('edited-program').textContent,
  synth: document.getElementById('synth-described').textContent,
  live_count: document.getElementById('live-count').textContent,
  live_frames: document.getElementById('live-frames').textContent,
  live_program: document.getElementById('live-program').textContent,
})"#;

/// Whether a canvas has any non-transparent pixel (the skeleton is drawn on a cleared canvas).
fn canvas_drawn(id: &str) -> String {
    format!(
        "(() => {{ const c = document.getElementById('{id}'); if (!c || !c.width || !c.height) return false; \
         const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; \
         for (let i = 3; i < d.length; i += 4) if (d[i] !== 0) return true; return false; }})()"
    )
}

fn click(tab: &Tab, selector: &str) -> R<()> {
    tab.find_element(selector)?.click()?;
    Ok(())
}

/// A PNG of the page region covering the elements `ids` (their union, in page coordinates), written
/// to `docs/figures/NAME` through a temporary file and a rename.
fn screenshot(tab: &Tab, ids: &[&str], name: &str) -> R<PathBuf> {
    let list = ids.iter().map(|i| format!("'{i}'")).collect::<Vec<_>>().join(",");
    let js = format!(
        "(() => {{ const rs = [{list}].map((i) => document.getElementById(i).getBoundingClientRect()); \
         const x0 = Math.min(...rs.map((r) => r.left)) + window.scrollX, y0 = Math.min(...rs.map((r) => r.top)) + window.scrollY; \
         const x1 = Math.max(...rs.map((r) => r.right)) + window.scrollX, y1 = Math.max(...rs.map((r) => r.bottom)) + window.scrollY; \
         return JSON.stringify([x0, y0, x1 - x0, y1 - y0]); }})()"
    );
    let rect: Vec<f64> = serde_json::from_str(&eval_str(tab, &js)?)?;
    let pad = 8.0;
    let clip = Page::Viewport { x: (rect[0] - pad).max(0.0), y: (rect[1] - pad).max(0.0), width: rect[2] + 2.0 * pad, height: rect[3] + 2.0 * pad, scale: 1.0 };
    let data = tab
        .call_method(Page::CaptureScreenshot {
            format: Some(Page::CaptureScreenshotFormatOption::Png),
            quality: None,
            clip: Some(clip.clone()),
            from_surface: Some(true),
            capture_beyond_viewport: Some(true),
            optimize_for_speed: None,
        })?
        .data;
    let png = base64_decode(&data)?;
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{name}: the screenshot is not a PNG");
    // The README's figures are rewritten only on request (PMC_UPDATE_SCREENSHOTS=1), so that a
    // test run leaves the working tree as it was; otherwise they go to the temporary directory.
    let dir = if std::env::var_os("PMC_UPDATE_SCREENSHOTS").is_some() {
        repo().join("docs/figures")
    } else {
        std::env::temp_dir().join(format!("pmc-serve-screenshots-{}", std::process::id()))
    };
    std::fs::create_dir_all(&dir)?;
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, &png)?;
    let out = dir.join(name);
    std::fs::rename(&tmp, &out)?;
    eprintln!("browser: wrote {} ({} bytes, {:.0}x{:.0} CSS px)", out.display(), png.len(), clip.width, clip.height);
    Ok(out)
}

/// Standard base64 (the screenshot's encoding), without a dependency.
fn base64_decode(s: &str) -> R<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let bytes: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace() && *c != b'=').collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c).ok_or("bad base64")? << (18 - 6 * i);
        }
        let n = chunk.len() * 6 / 8;
        out.extend_from_slice(&acc.to_be_bytes()[1..1 + n]);
    }
    Ok(out)
}

#[test]
fn page_end_to_end_in_headless_chromium() -> R<()> {
    if !Path::new(CHROMIUM).exists() {
        eprintln!("browser: skipped: {CHROMIUM} is absent");
        return Ok(());
    }
    if !ffmpeg_on_path() {
        eprintln!("browser: skipped: ffmpeg is not on the PATH (the sample video and the fake camera need it)");
        return Ok(());
    }
    let t_all = Instant::now();
    let repo = repo();
    let work = tempfile::Builder::new().prefix("pmc-serve-browser-").tempdir()?;

    // The fake camera's picture: the sample video as Y4M, with the person standing still for
    // half a second before it and three seconds after it (its first and last frames held), so
    // that one pass of the file, which Chromium plays from the start when the page opens the
    // camera and then loops, is two jumping jacks between two still stretches.
    let y4m = work.path().join("sports2d_box.y4m");
    let st = std::process::Command::new("ffmpeg")
        .args(["-nostdin", "-loglevel", "error", "-y", "-i"])
        .arg(repo.join("samples/sports2d/sports2d_box.webm"))
        .args(["-vf", &format!("tpad=start_duration={LEAD_S}:stop_duration={TAIL_S}:start_mode=clone:stop_mode=clone"), "-pix_fmt", "yuv420p"])
        .arg(&y4m)
        .status()?;
    assert!(st.success(), "ffmpeg could not convert the sample video to Y4M");

    let srv = server(&repo)?;
    let url = srv.url();
    eprintln!("browser: server at {url}");

    // One browser, launched with the fake camera from the start.
    let profile = work.path().join("profile");
    let fake_video = format!("--use-file-for-fake-video-capture={}", y4m.display());
    let args: Vec<&OsStr> = [
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--use-fake-device-for-media-stream",
        "--use-fake-ui-for-media-stream",
        fake_video.as_str(),
    ]
    .into_iter()
    .map(OsStr::new)
    .collect();
    let browser = Browser::new(LaunchOptions {
        headless: true,
        sandbox: false,
        enable_gpu: false,
        window_size: Some((1280, 1800)),
        path: Some(CHROMIUM.into()),
        user_data_dir: Some(profile),
        args,
        idle_browser_timeout: Duration::from_secs(300),
        ..LaunchOptions::default()
    })?;
    let tab = browser.new_tab()?;
    tab.set_default_timeout(Duration::from_secs(60));

    // 1. Open the sample through the deep link; the program appears. The browser has just
    // started (a fresh profile, on this machine's two cores): the page is loaded once and the
    // browser left a second to settle first, so that what is timed is the link opened in a
    // running browser, as a user opens it.
    tab.navigate_to(&format!("{url}/"))?.wait_until_navigated()?;
    std::thread::sleep(Duration::from_secs(1));
    let t_nav = Instant::now();
    tab.navigate_to(&format!("{url}/?open=sample:sports2d"))?;
    wait_for(
        &tab,
        "document.body.dataset.state === 'done' && document.getElementById('program').textContent.startsWith('jump_jack x2')",
        Duration::from_secs(90),
        "the sample's program (jump_jack x2)",
    )?;
    let t_program = t_nav.elapsed();
    let program = eval_str(&tab, "document.getElementById('program').textContent")?;
    let page_ms = eval_str(&tab, "String(window.pmcTimings.program_ms)")?;
    eprintln!("browser: (a) navigation to the program on screen: {:.2} s as the driver polls, {page_ms} ms as the page measures ({program:?})", t_program.as_secs_f64());
    let viewport = eval_str(&tab, "`${window.innerWidth}x${window.innerHeight}`")?;
    eprintln!("browser: viewport {viewport}");
    // The video has a picture to show under the skeleton before the screenshot.
    wait_for(&tab, "document.getElementById('video').readyState >= 2", Duration::from_secs(20), "the video's first frame")?;
    wait_for(&tab, &canvas_drawn("see-canvas"), Duration::from_secs(10), "the skeleton over the video")?;
    screenshot(&tab, &["open-panel", "see-panel"], "serve_see.png")?;

    // 2. The second repetition's tick seeks the video to its start.
    let start: f64 = eval_str(&tab, "document.querySelector('.rep-tick[data-rep=\"2\"]').dataset.start")?.parse()?;
    click(&tab, ".rep-tick[data-rep=\"2\"]")?;
    let seek = format!("(() => {{ const v = document.getElementById('video'); return !v.seeking && Math.abs(v.currentTime - {start}) < 0.05; }})()");
    let waited = wait_for(&tab, &seek, Duration::from_secs(10), "the seek to the second repetition")?;
    let now: f64 = eval_str(&tab, "String(document.getElementById('video').currentTime)")?.parse()?;
    assert!((now - start).abs() < 0.05, "video at {now} s, the tick says {start} s");
    eprintln!("browser: tick 2 (start {start:.3} s) seeked the video to {now:.3} s in {:.2} s", waited.as_secs_f64());

    // 3. Edit: count 1 4.
    tab.find_element("#edit-ops")?.type_into("count 1 4")?;
    let t_edit = Instant::now();
    click(&tab, "#edit-apply")?;
    wait_for(
        &tab,
        "document.getElementById('edited-program').textContent.includes('jump_jack x4')",
        Duration::from_secs(30),
        "the edited program (jump_jack x4)",
    )?;
    let t_edit_text = t_edit.elapsed();
    wait_for(&tab, &canvas_drawn("edited-canvas"), Duration::from_secs(10), "the edited motion drawn")?;
    let t_edit_drawn = t_edit.elapsed();
    let edited = eval_str(&tab, "document.getElementById('edited-program').textContent")?;
    wait_for(&tab, "window.pmcTimings.edit_ms !== undefined", Duration::from_secs(5), "the page's edit timing")?;
    eprintln!("browser: (b) edit-apply to the edited skeleton drawn, as the page measures: {} ms", eval_str(&tab, "String(Math.round(window.pmcTimings.edit_ms))")?);
    eprintln!(
        "browser: (b) edit-apply to the edited program shown: {:.2} s; to its canvas drawn: {:.2} s ({edited:?})",
        t_edit_text.as_secs_f64(),
        t_edit_drawn.as_secs_f64()
    );
    screenshot(&tab, &["edit-panel"], "serve_edit.png")?;

    // 4. Synthesise a program; it is described back as itself.
    eval(&tab, "document.getElementById('synth-program').value = ''")?;
    tab.find_element("#synth-program")?.type_into("squat x3; jump_jack x2")?;
    assert_eq!(eval_str(&tab, "document.getElementById('synth-program').value")?, "squat x3; jump_jack x2");
    let t_synth = Instant::now();
    click(&tab, "#synth-run")?;
    let described_js = "document.getElementById('synth-described').textContent.replace(/\\s*\\([^)]*\\)/g, '').trim()";
    wait_for(&tab, &format!("{described_js} !== ''"), Duration::from_secs(60), "the synthesised motion described back")?;
    let described = eval_str(&tab, described_js)?;
    let described_raw = eval_str(&tab, "document.getElementById('synth-described').textContent")?;
    eprintln!("browser: synthesised and described back in {:.2} s: {described_raw:?}", t_synth.elapsed().as_secs_f64());
    assert_eq!(described, "squat x3; jump_jack x2", "described back: {described_raw:?}");
    wait_for(&tab, &canvas_drawn("synth-canvas"), Duration::from_secs(10), "the synthesised motion drawn")?;
    screenshot(&tab, &["synth-panel"], "serve_synth.png")?;

    // 5. Live, from the fake camera. Stop once the stream's clock (frames at 15 a second, the
    // page's LIVE_FPS) is a second into the still stretch after the clip, before the file loops.
    let t_live = Instant::now();
    click(&tab, "#live-start")?;
    let stop_at = ((LEAD_S + CLIP_S + 1.0) * 15.0) as usize;
    wait_for(
        &tab,
        &format!("parseInt(document.getElementById('live-frames').textContent) >= {stop_at}"),
        Duration::from_secs(60),
        "the live stream past the clip",
    )?;
    let count = eval_str(&tab, "document.getElementById('live-count').textContent")?;
    let frames = eval_str(&tab, "document.getElementById('live-frames').textContent")?;
    eprintln!("browser: live count {count:?} after {:.2} s ({frames})", t_live.elapsed().as_secs_f64());
    let t_stop = t_live.elapsed();
    click(&tab, "#live-stop")?;
    wait_for(&tab, "document.getElementById('live-program').textContent.trim() !== ''", Duration::from_secs(30), "the live program")?;
    let live_program = eval_str(&tab, "document.getElementById('live-program').textContent")?;
    let events = eval_str(&tab, "[...document.querySelectorAll('#live-events li')].map((li) => li.textContent).join(' | ')")?;
    let frames = eval_str(&tab, "document.getElementById('live-frames').textContent")?;
    eprintln!("browser: live program {live_program:?} ({frames}); events: {events}");
    // The page labels its frames 15 a second (LIVE_FPS) but sends one only when the last has
    // been answered: the rate the server kept up with, for comparison with the times above.
    let sent: f64 = frames.split_whitespace().next().and_then(|n| n.parse().ok()).unwrap_or(f64::NAN);
    eprintln!("browser: live: {sent} frames in {:.1} s from Start to Stop ({:.1} frames/s of real time; the session assumes 15)", t_stop.as_secs_f64(), sent / t_stop.as_secs_f64());
    // Which camera frames the page grabs depends on timing (it sends one when the last is
    // answered), so the keypoints differ from run to run; on this two-jump clip the final count
    // was 2 in 5 local runs (2 of them with both cores kept busy) and 1 in one CI run (the
    // describer's count on a short stream, measured offline by `pmc eval live`). The pipeline
    // is what is checked here: one jump_jack block, its count within one of the truth, and the
    // same count on screen.
    let count_of = |s: &str| s.strip_prefix("jump_jack x").and_then(|r| r.split_whitespace().next()).and_then(|n| n.parse::<u32>().ok());
    let n = count_of(live_program.trim()).unwrap_or_else(|| panic!("live program: {live_program:?}"));
    assert!((1..=3).contains(&n) && !live_program.contains(';'), "live program: {live_program:?}");
    let shown = eval_str(&tab, "document.getElementById('live-count').textContent")?;
    assert_eq!(shown.trim(), format!("jump_jack {n}"), "the count on screen after Stop");
    screenshot(&tab, &["live-panel"], "serve_live.png")?;

    let errors = eval_str(&tab, "document.getElementById('error').hidden ? '' : document.getElementById('error').textContent")?;
    assert!(errors.is_empty(), "the page shows an error: {errors}");
    drop(tab);
    drop(browser);
    drop(srv);
    eprintln!("browser: all steps in {:.1} s", t_all.elapsed().as_secs_f64());
    Ok(())
}
