// The kinemo web coach: choose an exercise, stream joints (webcam through MediaPipe Pose,
// or a replayed recording) to a live session on the kinemo server, and show what comes
// back on the session's push channel (Server-Sent Events): the fitted skeleton, the live
// angles against the template band, the repetition counter and each repetition's verdict.
import './style.css';
import { api } from './api.js';
import { CameraSource } from './camera.js';
import { AngleChart, drawSkeleton } from './draw.js';
import { concatenate, parseRecording } from './recording.js';

const $ = (id) => document.getElementById(id);

// What the page is doing, also read by the browser test (web/tests/browser_test.mjs).
const state = {
  actions: [],
  layouts: [],
  session: null,
  events: null,
  charts: [],
  framesShown: 0,
  landmarksSent: 0,
  repetitions: [],
  running: false,
  camera: null,
  errors: [],
};
window.kinemoCoach = state;

function message(text, isError = false) {
  $('message').textContent = text;
  $('message').classList.toggle('error', isError);
  if (isError) state.errors.push(text);
}

async function init() {
  try {
    const health = await api('GET', '/api/v1/health');
    $('server-status').textContent = `server ${health.version}, ${health.actions} exercises`;
    state.actions = (await api('GET', '/api/v1/actions')).actions;
    state.layouts = (await api('GET', '/api/v1/layouts')).layouts;
  } catch (e) {
    $('server-status').textContent = 'server unreachable';
    message(e.message, true);
    return;
  }
  const select = $('action-select');
  for (const action of state.actions) {
    const option = document.createElement('option');
    option.value = action.id;
    option.textContent = action.name ? `${action.name} (${action.id})` : action.id;
    select.append(option);
  }
  if (state.actions.length === 0) message('the server has no exercise templates (--templates DIR)', true);
  for (const radio of document.querySelectorAll('input[name=source]')) {
    radio.addEventListener('change', () => {
      const camera = radio.value === 'camera' && radio.checked;
      $('camera-options').hidden = !camera;
      $('replay-options').hidden = camera;
    });
  }
  $('start-button').addEventListener('click', () => start().catch((e) => fail(e)));
  $('stop-button').addEventListener('click', () => stop().catch((e) => fail(e)));
  document.body.dataset.ready = 'true';
}

function fail(e) {
  message(e.message, true);
  stop().catch(() => {});
}

function resetView(action) {
  state.repetitions = [];
  state.framesShown = 0;
  state.landmarksSent = 0;
  $('rep-list').replaceChildren();
  $('rep-count').textContent = '0';
  $('frame-count').textContent = '0';
  $('landmark-count').textContent = '0';
  $('rep-progress-bar').style.width = '0%';
  const charts = $('angle-charts');
  charts.replaceChildren();
  state.charts = (action.curves || []).map((curve) => new AngleChart(charts, curve));
}

async function openSession(actionId, layoutId) {
  if (state.session) await closeSession();
  const action = await api('GET', `/api/v1/actions/${encodeURIComponent(actionId)}`);
  resetView(action);
  const session = await api('POST', '/api/v1/sessions', { action: actionId, layout: layoutId });
  state.session = session;
  // The push channel: every per-frame result of this session, whoever sent the frame.
  await new Promise((resolve, reject) => {
    const events = new EventSource(session.links.events);
    state.events = events;
    const timer = setTimeout(() => reject(new Error('push channel did not open within 10 s')), 10000);
    events.addEventListener('open', () => {
      $('push-state').textContent = 'open';
      clearTimeout(timer);
      resolve();
    }, { once: true });
    events.addEventListener('frame', (e) => show(JSON.parse(e.data)));
    events.addEventListener('finish', (e) => {
      for (const event of JSON.parse(e.data).events) handleEvent(event);
      redraw();
    });
    events.addEventListener('end', (e) => {
      $('push-state').textContent = `closed (${JSON.parse(e.data).reason})`;
      events.close();
    });
    events.onerror = () => {
      if (events.readyState === EventSource.CLOSED) $('push-state').textContent = 'closed';
    };
  });
  return session;
}

async function closeSession() {
  if (state.events) state.events.close();
  state.events = null;
  const session = state.session;
  state.session = null;
  if (session) await api('DELETE', `/api/v1/sessions/${session.id}`).catch(() => {});
}

let drawPending = false;
function redraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => {
    drawPending = false;
    for (const chart of state.charts) chart.draw();
  });
}

function show(result) {
  state.framesShown += 1;
  $('frame-count').textContent = String(state.framesShown);
  $('rep-count').textContent = String(result.repetitions);
  $('tracking-state').textContent = result.tracked ? 'tracking' : 'not tracking';
  $('tracking-state').classList.toggle('ok', result.tracked);
  $('rep-progress-bar').style.width = `${Math.round((result.progress ?? 0) * 100)}%`;
  if (state.session) drawSkeleton($('skeleton-canvas'), result.joints, state.session.parents, result.tracked);
  const names = state.session ? state.session.angles : [];
  for (const chart of state.charts) {
    const index = names.indexOf(chart.curve.name);
    chart.push(result.progress, index >= 0 ? result.angles[index] : NaN);
  }
  for (const event of result.events) handleEvent(event);
  redraw();
}

function handleEvent(event) {
  if (event.type === 'tracking_lost') message(`tracking lost at ${event.t.toFixed(1)} s`);
  if (event.type === 'tracking_recovered') message(`tracking recovered at ${event.t.toFixed(1)} s`);
  if (event.type !== 'repetition_ended' || !event.repetition) return;
  const rep = event.repetition;
  state.repetitions.push(rep);
  $('rep-count').textContent = String(Math.max(state.repetitions.length, Number($('rep-count').textContent)));
  for (const chart of state.charts) chart.endRepetition();
  const item = document.createElement('li');
  // The API's verdict values are "standard" and "not standard" (docs/API.md); the class
  // name cannot hold the space.
  const standard = rep.verdict === 'standard';
  item.className = `rep ${standard ? 'standard' : 'not-standard'}`;
  item.dataset.verdict = rep.verdict;
  const head = document.createElement('div');
  head.innerHTML = `<strong class="verdict"></strong> <span class="score"></span>`;
  head.querySelector('.verdict').textContent = `#${rep.index} ${rep.verdict}`;
  // A repetition that could not be scored has a null score (its feedback says why).
  const number = (x) => (typeof x === 'number' ? x.toFixed(3) : 'n/a');
  head.querySelector('.score').textContent =
    `score ${number(rep.score)} / threshold ${number(rep.threshold)}, ` +
    `${rep.start_t.toFixed(1)}–${rep.end_t.toFixed(1)} s`;
  item.append(head);
  if (rep.feedback && rep.feedback.length) {
    const feedback = document.createElement('ul');
    feedback.className = 'feedback';
    for (const line of rep.feedback) {
      const li = document.createElement('li');
      li.textContent = line;
      feedback.append(li);
    }
    item.append(feedback);
  }
  $('rep-list').append(item);
}

async function start() {
  const actionId = $('action-select').value;
  if (!actionId) throw new Error('choose an exercise first');
  const source = document.querySelector('input[name=source]:checked').value;
  state.running = true;
  $('start-button').disabled = true;
  $('stop-button').disabled = false;
  if (source === 'camera') await startCamera(actionId);
  else await startReplay(actionId);
}

async function stop() {
  state.running = false;
  if (state.camera) {
    const camera = state.camera;
    state.camera = null;
    await camera.stop();
    await finish();
  }
  $('start-button').disabled = false;
  $('stop-button').disabled = true;
}

async function finish() {
  if (!state.session) return;
  const done = await api('POST', `/api/v1/sessions/${state.session.id}/finish`);
  message(`done: ${done.summary.repetitions} repetitions, ${done.summary.standard_repetitions} standard`);
  document.body.dataset.finished = 'true';
}

async function startReplay(actionId) {
  const files = [...$('replay-files').files];
  if (files.length === 0) throw new Error('choose one or more recording files to replay');
  const recordings = [];
  for (const file of files) recordings.push(parseRecording(file.name, await file.text(), state.layouts));
  const recording = concatenate(recordings);
  const session = await openSession(actionId, recording.layoutId);
  message(`replaying ${recording.frames.length} frames from ${files.length} file(s)`);
  document.body.dataset.finished = 'false';
  const speed = Number($('replay-speed').value);
  const batch = speed === 0 ? 30 : 1;
  const wallStart = performance.now();
  const t0 = recording.frames[0].t;
  for (let i = 0; i < recording.frames.length && state.running; i += batch) {
    const frames = recording.frames.slice(i, i + batch);
    if (speed > 0) {
      const due = ((frames[0].t - t0) / speed) * 1000 - (performance.now() - wallStart);
      if (due > 0) await new Promise((r) => setTimeout(r, due));
    }
    await api('POST', `/api/v1/sessions/${session.id}/frames`, { frames });
  }
  if (state.running) await finish();
  state.running = false;
  $('start-button').disabled = false;
  $('stop-button').disabled = true;
}

async function startCamera(actionId) {
  const session = await openSession(actionId, 'mediapipe33');
  document.body.dataset.finished = 'false';
  const queue = [];
  let sending = false;
  // Frames are sent as they come; while one request is in flight the next frames queue
  // and go together, so a slow network adds latency but never drops frames.
  const flush = async () => {
    if (sending || queue.length === 0 || !state.session) return;
    sending = true;
    const frames = queue.splice(0, Math.min(queue.length, session.max_frames_per_request));
    try {
      await api('POST', `/api/v1/sessions/${session.id}/frames`, { frames });
      state.landmarksSent += frames.length;
      $('landmark-count').textContent = String(state.landmarksSent);
    } catch (e) {
      message(e.message, true);
    } finally {
      sending = false;
      if (queue.length) flush();
    }
  };
  state.camera = new CameraSource($('camera-video'), {
    modelComplexity: Number($('model-complexity').value),
    onFrame: (frame) => {
      queue.push(frame);
      flush();
    },
    onStatus: (text) => message(text),
  });
  await state.camera.start();
}

init();
