// pmc serve: the page. One ES module, no dependencies; it talks only to same-origin /api/...
// Panels: Open (upload or sample, job progress), See (motion, timeline, program), Edit,
// Synthesise, Live. The HTTP API is described in crates/pmc-serve/README.md.

const $ = (id) => document.getElementById(id);

// ---------------------------------------------------------------------------
// Helpers: API calls, the error box, formatting, colours, elements.
// ---------------------------------------------------------------------------

/** Calls the API: the parsed JSON, or an Error carrying the server's one-line message. */
async function api(path, options = {}) {
  let res;
  try {
    res = await fetch(path, options);
  } catch (e) {
    throw new Error(`cannot reach the server (${e.message})`);
  }
  const text = await res.text();
  let body = null;
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    // not JSON: only the status is worth showing
  }
  if (body && typeof body === 'object' && body.error) throw new Error(String(body.error));
  if (!res.ok) throw new Error(`HTTP ${res.status} ${res.statusText} ${text.trim().split('\n')[0].slice(0, 200)}`.trim());
  return body;
}

const postJson = (path, value) =>
  api(path, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(value) });

/** Shows a message in the error box; the page stays usable (a click dismisses it). */
function showError(message) {
  $('error').textContent = String(message);
  $('error').hidden = false;
}

function clearError() {
  $('error').hidden = true;
  $('error').textContent = '';
}

/** A program the server sent, as text (a JSON form is shown as JSON). */
const asText = (v) => (v == null ? '' : typeof v === 'string' ? v : JSON.stringify(v));
const secs = (frame, fps) => (frame / fps).toFixed(2);
const score = (s) => (Number.isFinite(s) ? s.toFixed(2) : '');

/**
 * A stable colour per concept: the FNV-1a hash of its name picks one of 13 distinct colours
 * (13 keeps the 8 bundled concepts apart; the order makes jump_jack orange and squat blue).
 */
const PALETTE = ['#0b7a63', '#9467bd', '#8c564b', '#c98f00', '#138a9e', '#6b7a1e', '#d62728',
  '#2ca02c', '#e8590c', '#2f6fde', '#a21caf', '#d6559f', '#393b79'];
function conceptColor(concept) {
  let h = 0x811c9dc5;
  for (const ch of String(concept)) h = Math.imul(h ^ ch.codePointAt(0), 0x01000193) >>> 0;
  return PALETTE[h % PALETTE.length];
}

/** Creates an element: attributes (class, style object, onX listeners, data-X) and children. */
function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') node.className = v;
    else if (k === 'style') Object.assign(node.style, v);
    else if (k.startsWith('on')) node.addEventListener(k.slice(2), v);
    else if (k.startsWith('data-') || k.startsWith('aria-')) node.setAttribute(k, v);
    else node[k] = v;
  }
  node.append(...children);
  return node;
}

/** Download links for a motion the server keeps. */
function renderDownloads(container, motionId, stem) {
  container.replaceChildren('Download: ');
  for (const ext of ['json', 'npy', 'gif', 'mp4']) {
    container.append(el('a', { href: `/api/motions/${encodeURIComponent(motionId)}.${ext}`, download: `${stem}.${ext}` }, `.${ext}`));
  }
}

/** Runs an action with its button disabled and relabelled meanwhile; errors go to the box. */
async function busy(button, label, what, action) {
  const idle = button.textContent;
  [button.disabled, button.textContent] = [true, label];
  clearError();
  try {
    await action();
  } catch (e) {
    // Say which action failed, unless the server's message already does.
    showError(e.message.startsWith(`${what}:`) ? e.message : `${what}: ${e.message}`);
  } finally {
    [button.disabled, button.textContent] = [false, idle];
  }
}

// ---------------------------------------------------------------------------
/** Milliseconds the page measured itself (read by the browser test): `program_ms`, `edit_ms`. */
const timings = (window.pmcTimings = {});

// Skeletons: one player per canvas, all drawn by one requestAnimationFrame loop, which runs
// only while there is a player (an idle page asks the browser for no frames).
// ---------------------------------------------------------------------------

const players = new Set();
let animating = false;
function animate() {
  for (const p of players) p.draw();
  animating = players.size > 0;
  if (animating) requestAnimationFrame(animate);
}

/** A joint worth drawing: present, finite, and not of (near) zero confidence. */
const visible = (j) => j && Number.isFinite(j[0]) && Number.isFinite(j[1]) && !(j[2] <= 0.05);

/** The bounding box of every joint of every frame (so the figure does not jump around). */
function motionBounds(frames) {
  let [x0, y0, x1, y1] = [Infinity, Infinity, -Infinity, -Infinity];
  for (const frame of frames) {
    for (const j of frame || []) {
      if (!visible(j)) continue;
      [x0, x1, y0, y1] = [Math.min(x0, j[0]), Math.max(x1, j[0]), Math.min(y0, j[1]), Math.max(y1, j[1])];
    }
  }
  if (!Number.isFinite(x0)) return { x0: 0, y0: 0, w: 1, h: 1 };
  return { x0, y0, w: Math.max(x1 - x0, 1e-6), h: Math.max(y1 - y0, 1e-6) };
}

/**
 * Plays a motion on a canvas, in one of two modes:
 * - with a video: the frame is round(video.currentTime * fps), the coordinates scaled from
 *   imageSize to the picture the <video> shows (the canvas lies over it);
 * - without: its own clock (play, pause, seek, loop), the bounding box over all frames
 *   fitted into the canvas with the aspect kept, y down.
 */
class SkeletonPlayer {
  constructor(canvas, motion, { fps, video = null, imageSize = null, colorAt = null, onFrame = null } = {}) {
    Object.assign(this, { canvas, video, imageSize, colorAt, onFrame });
    this.ctx = canvas.getContext('2d');
    this.frames = motion.frames || [];
    this.limbs = motion.limbs || [];
    this.fps = fps || motion.fps || 30;
    this.bounds = video ? null : motionBounds(this.frames);
    this.playing = !video;
    this.base = 0; // the frame shown at time t0 while playing; the frame shown while paused
    this.t0 = performance.now();
    players.add(this);
    if (!animating) {
      animating = true;
      requestAnimationFrame(animate);
    }
  }

  stop() {
    players.delete(this);
    this.ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
  }

  /** The frame to show now, clamped to the motion. */
  get frame() {
    const n = this.frames.length;
    let f = this.base;
    if (this.video) f = Math.round(this.video.currentTime * this.fps);
    else if (this.playing) f = (this.base + Math.floor(((performance.now() - this.t0) / 1000) * this.fps)) % Math.max(n, 1);
    return Math.min(Math.max(f, 0), Math.max(n - 1, 0));
  }

  play() {
    if (!this.playing) [this.t0, this.playing] = [performance.now(), true];
  }

  pause() {
    [this.base, this.playing] = [this.frame, false];
  }

  /** Shows a frame and pauses there. */
  seek(frame) {
    this.playing = false;
    this.base = Math.min(Math.max(frame, 0), Math.max(this.frames.length - 1, 0));
  }

  /** Keypoint coordinates to canvas pixels: x' = ox + (x - x0) * sx (the same for y). */
  transform(w, h) {
    if (this.video) {
      // The picture inside the <video> box (object-fit: contain may letterbox it).
      const [iw, ih] = this.imageSize || [this.video.videoWidth || w, this.video.videoHeight || h];
      const [vw, vh] = [this.video.videoWidth || iw, this.video.videoHeight || ih];
      const s = Math.min(w / vw, h / vh);
      return { sx: (vw * s) / iw, sy: (vh * s) / ih, ox: (w - vw * s) / 2, oy: (h - vh * s) / 2, x0: 0, y0: 0 };
    }
    const b = this.bounds;
    const s = 0.88 * Math.min(w / b.w, h / b.h); // a margin of 6% each side
    return { sx: s, sy: s, ox: (w - b.w * s) / 2, oy: (h - b.h * s) / 2, x0: b.x0, y0: b.y0 };
  }

  draw() {
    const { canvas, ctx } = this;
    if (!canvas.isConnected || canvas.clientWidth === 0) return; // hidden: nothing to draw
    // The canvas at its displayed size in device pixels, for sharp lines.
    const dpr = window.devicePixelRatio || 1;
    const [w, h] = [Math.round(canvas.clientWidth * dpr), Math.max(1, Math.round(canvas.clientHeight * dpr))];
    if (canvas.width !== w || canvas.height !== h) [canvas.width, canvas.height] = [w, h];
    ctx.clearRect(0, 0, w, h);
    const f = this.frame;
    if (this.onFrame) this.onFrame(f);
    const joints = this.frames[f];
    if (!joints) return;
    const t = this.transform(w, h);
    const pt = (j) => [t.ox + (j[0] - t.x0) * t.sx, t.oy + (j[1] - t.y0) * t.sy];
    const alpha = (...js) => Math.max(0.3, Math.min(1, ...js.map((j) => j[2] ?? 1)));
    const color = (this.colorAt && this.colorAt(f)) || '#1d2330';
    const lw = Math.max(2, Math.min(w, h) / 120);
    Object.assign(ctx, { lineCap: 'round', lineWidth: lw, strokeStyle: color, fillStyle: this.video ? '#fff' : color });
    for (const [a, b] of this.limbs) {
      if (!visible(joints[a]) || !visible(joints[b])) continue;
      ctx.globalAlpha = alpha(joints[a], joints[b]);
      ctx.beginPath();
      ctx.moveTo(...pt(joints[a]));
      ctx.lineTo(...pt(joints[b]));
      ctx.stroke();
    }
    for (const j of joints) {
      if (!visible(j)) continue;
      ctx.globalAlpha = alpha(j);
      ctx.beginPath();
      ctx.arc(...pt(j), lw * 0.9, 0, 2 * Math.PI);
      ctx.fill();
    }
    ctx.globalAlpha = 1;
  }
}

// ---------------------------------------------------------------------------
// Open: a job (upload or sample), its progress over server-sent events, cancel.
// ---------------------------------------------------------------------------

/** The open job. `gen` tells a newer open from a late answer about an older one. */
const job = { gen: 0, id: null, source: null, poll: null, ended: true };
const isTerminal = (state) => ['done', 'failed', 'cancelled'].includes(state);

/** body[data-state]: idle, queued, running, done or failed (for people and tests alike). */
const setState = (state) => (document.body.dataset.state = state);

async function loadSamples() {
  const list = $('samples');
  try {
    const samples = (await api('/api/samples')) || [];
    list.replaceChildren(...samples.map((s) => el('li', {},
      el('span', {}, s.title || s.id, el('span', { class: 'kind' }, s.kind || '')),
      el('button', { type: 'button', class: 'sample-open', 'data-sample': s.id, onclick: () => openSample(s.id) }, 'Open'))));
    if (samples.length === 0) list.append(el('li', { class: 'muted' }, 'No bundled samples.'));
  } catch (e) {
    list.replaceChildren(el('li', { class: 'muted' }, 'Samples unavailable.'));
    showError(`samples: ${e.message}`);
  }
}

const openSample = (id) => startJob(`/api/jobs?sample=${encodeURIComponent(id)}`, { method: 'POST' }, 'starting');
const openFile = (file) =>
  startJob(`/api/jobs?name=${encodeURIComponent(file.name)}`, { method: 'POST', body: file }, `uploading ${file.name}`);

/** Stops following the open job, if any. */
function detachJob() {
  if (job.source) job.source.close();
  clearInterval(job.poll);
  Object.assign(job, { gen: job.gen + 1, id: null, source: null, poll: null, ended: true });
}

/** Starts a job (POST), then follows its progress until it ends. */
async function startJob(url, options, firstText) {
  detachJob();
  clearError();
  clearResult();
  const gen = job.gen;
  job.ended = false;
  setState('queued');
  showProgress(firstText);
  try {
    const created = await api(url, options);
    if (gen !== job.gen) return; // another job was opened meanwhile
    job.id = created.job;
    updateProgress(created);
    if (isTerminal(created.state)) finishJob(created);
    else followJob(gen, created.job);
  } catch (e) {
    if (gen === job.gen) failJob(e.message);
  }
}

/** Follows the job's server-sent events; polls the job instead if the stream breaks. */
function followJob(gen, id) {
  const source = (job.source = new EventSource(`/api/jobs/${encodeURIComponent(id)}/events`));
  const data = (e) => {
    try {
      return JSON.parse(e.data);
    } catch {
      return null;
    }
  };
  source.addEventListener('progress', (e) => gen === job.gen && updateProgress(data(e)));
  source.addEventListener('end', (e) => {
    source.close();
    if (gen === job.gen) finishJob(data(e) || { state: 'unknown' });
  });
  // EventSource would reconnect forever on its own: close it and ask for the job each second.
  source.onerror = () => {
    source.close();
    if (gen === job.gen && !job.ended && !job.poll) job.poll = setInterval(() => pollJob(gen, id), 1000);
  };
}

async function pollJob(gen, id) {
  try {
    const j = await api(`/api/jobs/${encodeURIComponent(id)}`);
    if (gen !== job.gen) return;
    updateProgress(j);
    if (isTerminal(j.state)) finishJob(j);
  } catch (e) {
    if (gen === job.gen) failJob(e.message);
  }
}

/** The progress line and bar (value null: indeterminate); Cancel works while the job runs. */
function showProgress(text, value = null) {
  $('progress').hidden = false;
  $('progress-text').textContent = text;
  if (value == null) $('progress-bar').removeAttribute('value');
  else $('progress-bar').value = value;
  $('job-cancel').disabled = job.ended;
}

/** A queued or running job's progress: queue position, or stage with done / total. */
function updateProgress(j) {
  if (job.ended || !j) return;
  if (j.state === 'queued') {
    setState('queued');
    showProgress(`queued (position ${j.queue_position ?? 0})`);
  } else if (j.state === 'running') {
    setState('running');
    const stage = j.stage || 'working';
    if (j.total > 0) showProgress(`${stage}: ${j.done ?? 0} / ${j.total}`, Math.min(1, (j.done ?? 0) / j.total));
    else showProgress(stage);
  }
}

/** The job ended: its result, or its error; a cancelled job leaves nothing open (idle). */
async function finishJob(j) {
  if (job.ended) return;
  const { gen, id } = job;
  job.ended = true;
  clearInterval(job.poll);
  if (j.state === 'cancelled') {
    showProgress('cancelled', 0);
    setState('idle');
  } else if (j.state !== 'done') {
    failJob(j.error || `the job ended in state ${j.state}`);
  } else {
    try {
      // The end event may leave the (large) result out: then ask for the whole job.
      const full = j.result ? j : await api(`/api/jobs/${encodeURIComponent(id)}`);
      if (gen !== job.gen) return;
      if (!full || !full.result) throw new Error('the job is done but has no result');
      showProgress('done', 1);
      showResult(id, full.result);
      setState('done');
    } catch (e) {
      if (gen === job.gen) failJob(e.message);
    }
  }
}

function failJob(message) {
  job.ended = true;
  clearInterval(job.poll);
  showProgress('failed', 0);
  setState('failed');
  showError(message);
}

async function cancelJob() {
  const { gen, id } = job;
  if (!id || job.ended) return;
  $('job-cancel').disabled = true;
  try {
    const j = await api(`/api/jobs/${encodeURIComponent(id)}`, { method: 'DELETE' });
    if (gen === job.gen) finishJob(j && j.state ? j : { state: 'cancelled' });
  } catch (e) {
    showError(`cancel: ${e.message}`);
    $('job-cancel').disabled = job.ended;
  }
}

// ---------------------------------------------------------------------------
// See: the motion, its timeline and its program.
// ---------------------------------------------------------------------------

/** What the See panel shows. */
const view = { player: null, result: null, jobId: null, fps: 30, frames: 1 };

/** Empties the See and Edit panels (another job is being opened). */
function clearResult() {
  if (view.player) view.player.stop();
  Object.assign(view, { player: null, result: null, jobId: null });
  const video = $('video');
  video.onerror = null;
  video.pause();
  video.removeAttribute('src');
  video.load();
  $('see-body').hidden = true;
  $('see-empty').hidden = false;
  for (const id of ['job-name', 'program', 'program-reason']) $(id).textContent = '';
  $('timeline').replaceChildren();
  $('blocks').tBodies[0].replaceChildren();
  setEditEnabled(false);
  clearEditOutput();
}

/** Shows a done job's result: motion, timeline, program, blocks; enables Edit. */
function showResult(id, result) {
  const motion = result.motion || { frames: [], limbs: [] };
  const fps = result.fps || motion.fps || 30;
  const frames = result.num_frames || motion.frames.length || 1;
  Object.assign(view, { result, jobId: id, fps, frames });
  const blocks = (result.description && result.description.program) || [];
  $('see-empty').hidden = true;
  $('see-body').hidden = false;
  $('job-name').textContent = `${result.name || id} · ${result.kind} · ${frames} frames at ${+fps.toFixed(2)} fps`;
  $('program').textContent = result.program_text ?? '';
  // Timing for tests and benchmarks: from the navigation's start to the program on screen.
  timings.program_ms = performance.now();
  const reason = result.description && result.description.reason;
  $('program-reason').hidden = !reason;
  $('program-reason').textContent = reason ? `Empty program: ${reason}` : '';
  showMotion(id, result, motion, blocks);
  renderTimeline(blocks);
  renderBlocksTable(blocks);
  setEditEnabled(true);
}

/** The video with the skeleton over it, or for keypoints the skeleton alone. */
function showMotion(id, result, motion, blocks) {
  const isVideo = result.kind === 'video';
  const video = $('video');
  $('stage').classList.toggle('video-mode', isVideo);
  video.hidden = !isVideo;
  $('play-toggle').hidden = isVideo;
  $('play-toggle').textContent = 'Pause';
  // The skeleton takes the colour of the block it is in.
  const colorAt = (f) => {
    const b = blocks.find((b) => f >= b.start_frame && f < b.end_frame);
    return b ? conceptColor(b.concept) : null;
  };
  const options = { fps: view.fps, colorAt, onFrame: updatePlayhead };
  if (isVideo) {
    video.onerror = () => showError('this browser cannot play the video (the skeleton and the program are still shown)');
    video.src = `/api/jobs/${encodeURIComponent(id)}/video`;
    Object.assign(options, { video, imageSize: result.image_size });
  }
  view.player = new SkeletonPlayer($('see-canvas'), motion, options);
}

/** Seeks the video (and pauses it) or the keypoint player to a frame. */
function seekTo(frame) {
  if (!view.result || !view.player) return;
  if (view.result.kind === 'video') {
    $('video').pause();
    $('video').currentTime = frame / view.fps;
  } else {
    view.player.seek(frame);
    $('play-toggle').textContent = 'Play';
  }
}

function togglePlay() {
  const p = view.player;
  if (!p || p.video) return;
  if (p.playing) p.pause();
  else p.play();
  $('play-toggle').textContent = p.playing ? 'Pause' : 'Play';
}

/**
 * The timeline: the whole duration as a bar, a coloured segment per block, and a tick per
 * repetition (data-block 1-based, data-rep 1-based over the program, data-start in seconds).
 */
function renderTimeline(blocks) {
  const { fps, frames } = view;
  const pct = (f) => `${(100 * Math.min(Math.max(f, 0), frames)) / frames}%`;
  const segments = blocks.map((b, i) => el('div', {
    class: 'segment', 'data-block': i + 1,
    title: `${i + 1}. ${b.concept} x${b.count} (${secs(b.start_frame, fps)}-${secs(b.end_frame, fps)} s)`,
    style: { left: pct(b.start_frame), width: `calc(${pct(b.end_frame)} - ${pct(b.start_frame)})`, background: conceptColor(b.concept) },
  }, `${b.concept} x${b.count}`));
  let rep = 0;
  const ticks = blocks.flatMap((b, i) => (b.repetitions || []).map((r) => {
    rep += 1;
    const title = `${b.concept}, repetition ${rep} at ${secs(r.start_frame, fps)} s (score ${score(r.score)})`;
    return el('button', {
      type: 'button', class: 'rep-tick', title, 'aria-label': title, style: { left: pct(r.start_frame) },
      'data-block': i + 1, 'data-rep': rep, 'data-start': String(r.start_frame / fps),
      onclick: (e) => { e.stopPropagation(); seekTo(r.start_frame); },
    });
  }));
  $('timeline').replaceChildren(...segments, ...ticks, el('div', { class: 'playhead', id: 'playhead' }));
  $('timeline-axis').replaceChildren(el('span', {}, '0.0 s'), el('span', {}, `${(frames / fps).toFixed(1)} s`));
}

/** A click on the bar itself (not on a tick) seeks to that point. */
function onTimelineClick(e) {
  const rect = $('timeline').getBoundingClientRect();
  if (view.result && rect.width > 0) seekTo(Math.round(((e.clientX - rect.left) / rect.width) * view.frames));
}

/** Moves the playhead and the frame label to the frame shown. */
function updatePlayhead(frame) {
  const head = $('playhead');
  if (head) head.style.left = `${(100 * Math.min(frame, view.frames)) / view.frames}%`;
  const label = `frame ${frame} · ${secs(frame, view.fps)} s`;
  if ($('frame-label').textContent !== label) $('frame-label').textContent = label;
}

/** A row per block, then a row per repetition with its score; a click seeks to it. */
function renderBlocksTable(blocks) {
  const fps = view.fps;
  const td = (text, cls = '') => el('td', { class: cls }, text);
  const rows = [];
  let rep = 0;
  blocks.forEach((b, i) => {
    const reps = b.repetitions || [];
    const mean = reps.length ? reps.reduce((s, r) => s + r.score, 0) / reps.length : NaN;
    rows.push(el('tr', { class: 'block-row' }, td(String(i + 1)),
      el('td', {}, el('span', { class: 'swatch', style: { background: conceptColor(b.concept) } }), `${b.concept} x${b.count}`),
      td(''), td(secs(b.start_frame, fps), 'num'), td(secs(b.end_frame, fps), 'num'), td(score(mean), 'num')));
    for (const r of reps) {
      rep += 1;
      rows.push(el('tr', { class: 'rep-row', 'data-rep': rep, onclick: () => seekTo(r.start_frame) },
        td(''), td(b.concept, 'muted'), td(String(rep), 'num'), td(secs(r.start_frame, fps), 'num'),
        td(secs(r.end_frame, fps), 'num'), td(score(r.score), 'num')));
    }
  });
  if (rows.length === 0) rows.push(el('tr', {}, el('td', { colSpan: 6, class: 'muted' }, 'No repetitions found.')));
  $('blocks').tBodies[0].replaceChildren(...rows);
}

// ---------------------------------------------------------------------------
// Edit: operations on the open job's program; the edited motion beside the original.
// ---------------------------------------------------------------------------

const edit = { original: null, edited: null };

function setEditEnabled(on) {
  $('edit-ops').disabled = !on;
  $('edit-apply').disabled = !on;
}

function clearEditOutput() {
  for (const p of [edit.original, edit.edited]) if (p) p.stop();
  Object.assign(edit, { original: null, edited: null });
  $('edit-out').hidden = true;
  $('edited-program').replaceChildren();
  $('edit-downloads').replaceChildren();
}

async function applyEdit(e) {
  e.preventDefault();
  const ops = $('edit-ops').value.trim();
  if (!view.jobId) return;
  if (!ops) return showError('edit: type some operations, e.g. count 1 4');
  const jobId = view.jobId;
  const t0 = performance.now();
  await busy($('edit-apply'), 'Applying…', 'edit', async () => {
    const m = await postJson('/api/edit', { job: jobId, ops });
    if (view.jobId === jobId) {
      showEdit(m);
      // Timing for tests and benchmarks: the click to the edited skeleton's first drawn frame.
      requestAnimationFrame(() => requestAnimationFrame(() => { timings.edit_ms = performance.now() - t0; }));
    }
  });
  setEditEnabled(!!view.jobId);
}

/** The old and new programs, both motions looping side by side, the downloads. */
function showEdit(m) {
  clearEditOutput();
  $('edit-out').hidden = false;
  $('edited-program').append(
    el('div', {}, 'Before: ', el('code', { class: 'old-program' }, asText(m.old_program))),
    el('div', {}, 'After: ', el('code', { class: 'new-program' }, asText(m.program))));
  if (view.result.motion) edit.original = new SkeletonPlayer($('edit-original-canvas'), view.result.motion, { fps: view.fps, colorAt: () => '#667085' });
  edit.edited = new SkeletonPlayer($('edited-canvas'), m, { fps: m.fps, colorAt: () => '#2f6fde' });
  renderDownloads($('edit-downloads'), m.motion, 'edited');
}

// ---------------------------------------------------------------------------
// Synthesise: motion from a program.
// ---------------------------------------------------------------------------

let synthPlayer = null;

async function runSynth(e) {
  e.preventDefault();
  const program = $('synth-program').value.trim();
  const seed = Number.parseInt($('synth-seed').value, 10);
  await busy($('synth-run'), 'Synthesising…', 'synthesise', async () => {
    const m = await postJson('/api/synthesize', { program, seed: Number.isFinite(seed) ? seed : 0 });
    if (synthPlayer) synthPlayer.stop();
    $('synth-out').hidden = false;
    $('synth-program-out').textContent = asText(m.program);
    $('synth-described').textContent = asText(m.described);
    synthPlayer = new SkeletonPlayer($('synth-canvas'), m, { fps: m.fps, colorAt: () => '#2f6fde' });
    renderDownloads($('synth-downloads'), m.motion, 'synthesised');
  });
}

// ---------------------------------------------------------------------------
// Live: camera frames as RGBA to a live session; the count as it grows.
// ---------------------------------------------------------------------------

const LIVE_FPS = 15;
const live = { stream: null, session: null, timer: null, inFlight: false, canvas: null, ctx: null };

async function startLive() {
  clearError();
  if (!navigator.mediaDevices || !navigator.mediaDevices.getUserMedia) {
    return showError('camera: not available here (the page needs a secure context such as http://127.0.0.1)');
  }
  $('live-start').disabled = true;
  try {
    live.stream = await navigator.mediaDevices.getUserMedia({ video: { width: 640, height: 480 }, audio: false });
  } catch (e) {
    $('live-start').disabled = false;
    return showError(`camera: ${e.name ? `${e.name}: ` : ''}${e.message}`);
  }
  try {
    const video = $('live-video');
    [video.srcObject, video.hidden] = [live.stream, false];
    await video.play().catch(() => {}); // autoplay starts it anyway
    live.session = (await api(`/api/live?fps=${LIVE_FPS}`, { method: 'POST' })).session;
  } catch (e) {
    stopCamera();
    $('live-start').disabled = false;
    return showError(`live: ${e.message}`);
  }
  $('live-events').replaceChildren();
  for (const id of ['live-program', 'live-frames']) $(id).textContent = '';
  $('live-count').textContent = '—';
  $('live-stop').disabled = false;
  live.t0 = performance.now();
  live.timer = setInterval(sendLiveFrame, 1000 / LIVE_FPS);
}

/** The camera frame, downscaled so its long side is at most 640 pixels, as RGBA. */
function grabFrame() {
  const video = $('live-video');
  const s = Math.min(1, 640 / Math.max(video.videoWidth, video.videoHeight));
  const [w, h] = [Math.round(video.videoWidth * s), Math.round(video.videoHeight * s)];
  if (!w || !h) return null; // no picture yet
  if (!live.canvas) live.canvas = document.createElement('canvas');
  if (live.canvas.width !== w || live.canvas.height !== h || !live.ctx) {
    [live.canvas.width, live.canvas.height] = [w, h];
    live.ctx = live.canvas.getContext('2d', { willReadFrequently: true });
  }
  live.ctx.drawImage(video, 0, 0, w, h);
  return live.ctx.getImageData(0, 0, w, h);
}

/** Sends one frame, unless the last is still on its way (then this one is skipped). */
async function sendLiveFrame() {
  if (live.inFlight || !live.session) return;
  const image = grabFrame();
  if (!image) return;
  const session = live.session;
  // The capture time: the server places the frame on the stream's clock by it, so frames skipped
  // while the previous one was on its way count as missing frames, not as lost time.
  const t = ((performance.now() - live.t0) / 1000).toFixed(3);
  live.inFlight = true;
  try {
    const r = await api(`/api/live/${encodeURIComponent(session)}/frame?w=${image.width}&h=${image.height}&t=${t}`, {
      method: 'POST', headers: { 'Content-Type': 'application/octet-stream' }, body: new Blob([image.data]),
    });
    if (live.session !== session) return;
    addLiveEvents(r.events);
    $('live-count').textContent = r.concept ? `${r.concept} ${r.count ?? 0}` : '—';
    $('live-count').style.color = r.concept ? conceptColor(r.concept) : '';
    $('live-frames').textContent = `${r.frames ?? '?'} frames`;
  } catch (e) {
    // A frame answered after Stop ended its session is not an error.
    if (live.session !== session) return;
    // One error, not one per frame: stop sending; Stop still ends the session.
    clearInterval(live.timer);
    showError(`live: ${e.message}`);
  } finally {
    live.inFlight = false;
  }
}

/** One live event as a line, as `pmc describe --live` prints it. */
function liveEventText(e) {
  const t = (f) => (f / LIVE_FPS).toFixed(1);
  const span = `${t(e.start_frame)}-${t(e.end_frame)} s`;
  const what = {
    repetition: () => `${e.concept} ${e.count}  (${span})`,
    block_start: () => `${e.concept} started at ${t(e.start_frame)} s`,
    block_end: () => `${e.concept} x${e.count} ended  (${span})`,
    revision: () => (e.change === 'renamed' ? `revised: ${e.concept} (${span}), reported as ${e.reported ? e.reported.concept : '?'}`
      : e.change === 'added' ? `revised: one more ${e.concept} (${span})` : `revised: the ${e.concept} at ${span} is not a repetition`),
  }[e.event];
  return `${t(e.emitted_at_frame ?? e.end_frame ?? 0)} s  ${what ? what() : JSON.stringify(e)}`;
}

function addLiveEvents(events = []) {
  const list = $('live-events');
  list.append(...events.map((e) => el('li', { class: `ev-${e.event}` }, liveEventText(e))));
  if (events.length) list.scrollTop = list.scrollHeight;
}

function stopCamera() {
  if (live.stream) for (const track of live.stream.getTracks()) track.stop();
  live.stream = null;
  [$('live-video').srcObject, $('live-video').hidden] = [null, true];
}

/** Stops the camera and ends the session: its last events and its program. */
async function stopLive() {
  clearInterval(live.timer);
  stopCamera();
  const session = live.session;
  live.session = null;
  $('live-stop').disabled = true;
  $('live-start').disabled = false;
  if (!session) return;
  try {
    const r = await api(`/api/live/${encodeURIComponent(session)}`, { method: 'DELETE' });
    addLiveEvents(r.events);
    $('live-program').textContent = r.program_text ?? '';
    // The count on screen is the final program's last block now (a revision may have changed it).
    const blocks = (r.description && r.description.program) || [];
    const last = blocks[blocks.length - 1];
    $('live-count').textContent = last ? `${last.concept} ${last.count}` : '—';
    $('live-count').style.color = last ? conceptColor(last.concept) : '';
  } catch (e) {
    showError(`live: ${e.message}`);
  }
}

// ---------------------------------------------------------------------------
// Wiring, and the deep link ?open=sample:ID (opens the sample at once).
// ---------------------------------------------------------------------------

function init() {
  $('error').addEventListener('click', clearError);
  $('file-input').addEventListener('change', (e) => {
    const file = e.target.files && e.target.files[0];
    if (file) openFile(file);
    e.target.value = ''; // so that choosing the same file again opens it again
  });
  $('job-cancel').addEventListener('click', cancelJob);
  $('play-toggle').addEventListener('click', togglePlay);
  $('timeline').addEventListener('click', onTimelineClick);
  $('edit-form').addEventListener('submit', applyEdit);
  $('synth-form').addEventListener('submit', runSynth);
  $('live-start').addEventListener('click', startLive);
  $('live-stop').addEventListener('click', stopLive);
  // Leaving the page ends a live session on the server too.
  window.addEventListener('pagehide', () => {
    if (live.session) fetch(`/api/live/${encodeURIComponent(live.session)}`, { method: 'DELETE', keepalive: true }).catch(() => {});
  });

  loadSamples();
  const open = new URLSearchParams(location.search).get('open');
  if (open && open.startsWith('sample:')) openSample(open.slice('sample:'.length));
  else if (open) showError(`cannot open "${open}": expected ?open=sample:ID`);
}

init();
