// Browser test of the web coach, run by CTest (tests/server/CMakeLists.txt):
//   node web/tests/browser_test.mjs --kinemo BIN --fixture-tool BIN --web DIST --out DIR
//
// 1. Makes a fixture (template + held-out UI-PRMD recordings + their offline verdicts) with
//    the fixture tool, starts `kinemo serve` on an ephemeral loopback port with it.
// 2. Replay: Debian's headless chromium, driven by playwright-core, loads the page from the
//    server, replays the recordings back to back, and must show the right repetition count
//    and the offline verdicts. Screenshot: OUT/replay.png.
// 3. Camera: a second chromium with a fake camera playing a real video (Debian opencv-doc's
//    vtest.avi, converted by ffmpeg to y4m); MediaPipe Pose runs in the page and its world
//    landmarks must reach the server (the session's frame count > 0). Screenshot:
//    OUT/camera.png.
// Exit codes: 0 pass, 1 fail (with a message saying what), 77 skip (no chromium).
import { spawn, spawnSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';

const CHROMIUM = process.env.KINEMO_CHROMIUM || '/usr/bin/chromium';
const VIDEO = '/usr/share/doc/opencv-doc/examples/data/vtest.avi';
const SKIP = 77;

function args() {
  const out = {};
  const argv = process.argv.slice(2);
  for (let i = 0; i < argv.length; i += 2) out[argv[i].replace(/^--/, '')] = argv[i + 1];
  for (const key of ['kinemo', 'fixture-tool', 'web', 'out']) {
    if (!out[key]) throw new Error(`missing --${key}`);
  }
  return out;
}

function log(message) {
  console.log(`[browser_test] ${message}`);
}

class Failure extends Error {}
function check(condition, message) {
  if (!condition) throw new Failure(message);
}

// Runs `promise` with a deadline; the message says what did not happen in time.
async function within(seconds, what, promise) {
  let timer;
  const timeout = new Promise((_, reject) => {
    timer = setTimeout(() => reject(new Failure(`timed out after ${seconds} s: ${what}`)), seconds * 1000);
  });
  try {
    return await Promise.race([promise, timeout]);
  } finally {
    clearTimeout(timer);
  }
}

function startServer(kinemo, templates, web) {
  const child = spawn(kinemo, ['serve', '--port', '0', '--templates', templates, '--web', web], {
    stdio: ['ignore', 'pipe', 'pipe'],
  });
  let output = '';
  const ready = new Promise((resolvePort, reject) => {
    child.stdout.on('data', (chunk) => {
      output += chunk;
      const match = output.match(/listening on (http:\/\/127\.0\.0\.1:\d+)\//);
      if (match) resolvePort(match[1]);
    });
    child.stderr.on('data', (chunk) => {
      output += chunk;
    });
    child.on('exit', (code) => reject(new Failure(`kinemo serve exited with ${code}: ${output}`)));
  });
  return { child, ready, output: () => output };
}

function chromiumArgs(userDataDir, extra = []) {
  return [
    '--headless=new', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    `--user-data-dir=${userDataDir}`, ...extra,
  ];
}

async function launch(chromium, scratch, name, extra) {
  const dir = join(scratch, `profile-${name}`);
  mkdirSync(dir, { recursive: true });
  // launchPersistentContext gives each run a fresh, empty --user-data-dir.
  return chromium.launchPersistentContext(dir, {
    executablePath: CHROMIUM,
    headless: true,
    args: chromiumArgs(dir, extra).filter((a) => !a.startsWith('--user-data-dir') && a !== '--headless=new'),
    viewport: { width: 1400, height: 900 },
    timeout: 60000,
  });
}

function watchPage(page, name, problems) {
  page.on('pageerror', (e) => problems.push(`${name}: page error: ${e.message}`));
  page.on('console', (m) => {
    if (m.type() === 'error') problems.push(`${name}: console error: ${m.text()}`);
  });
  page.on('requestfailed', (r) => problems.push(`${name}: request failed: ${r.url()} ${r.failure()?.errorText}`));
}

async function replayTest(chromium, scratch, url, fixture, out) {
  const context = await launch(chromium, scratch, 'replay', []);
  const problems = [];
  try {
    const page = context.pages()[0] || (await context.newPage());
    watchPage(page, 'replay', problems);
    await page.goto(url, { timeout: 30000 });
    await within(30, 'the page to load the exercises from the server',
      page.waitForSelector('body[data-ready=true]', { timeout: 30000 }));
    await page.selectOption('#action-select', fixture.action);
    await page.setInputFiles('#replay-files', fixture.files);
    await page.selectOption('#replay-speed', '0');
    await page.click('#start-button');
    await within(90, 'the replay to finish (body[data-finished=true])',
      page.waitForSelector('body[data-finished=true]', { timeout: 90000 }));
    // The push channel may deliver the last results just after the finish reply.
    await within(15, `${fixture.verdicts.length} repetitions to be listed`,
      page.waitForFunction((n) => document.querySelectorAll('#rep-list > li').length >= n,
        fixture.verdicts.length, { timeout: 15000 }));
    const count = Number(await page.textContent('#rep-count'));
    const verdicts = await page.$$eval('#rep-list > li', (items) => items.map((i) => i.dataset.verdict));
    const charts = await page.$$eval('#angle-charts canvas', (c) => c.length);
    const frames = Number(await page.textContent('#frame-count'));
    await page.screenshot({ path: join(out, 'replay.png'), fullPage: true });
    log(`replay: count ${count}, verdicts ${verdicts.join(', ')}, expected ${fixture.verdicts.join(', ')}, ` +
        `${frames} frames shown, ${charts} angle charts`);
    check(count === fixture.verdicts.length,
      `the page shows ${count} repetitions, expected ${fixture.verdicts.length}`);
    check(verdicts.every((v) => v === 'standard' || v === 'not standard'),
      `verdicts shown ${verdicts.join(',')} are not all 'standard' or 'not standard'`);
    // The live verdict of each replayed repetition is the offline `kinemo eval` verdict of
    // its recording (the fixture's expected.json, written by make_browser_fixture).
    check(JSON.stringify(verdicts) === JSON.stringify(fixture.verdicts),
      `live verdicts ${verdicts.join(',')} differ from the offline ones ${fixture.verdicts.join(',')}`);
    check(charts > 0, 'no angle chart was drawn');
    check(frames > 0, 'no frame result arrived on the push channel');
    const pageProblems = problems.filter((p) => !p.includes('favicon'));
    check(pageProblems.length === 0, `the page reported problems:\n${pageProblems.join('\n')}`);
  } finally {
    await context.close();
  }
}

function makeVideo(scratch) {
  check(existsSync(VIDEO), `${VIDEO} not found (Debian package opencv-doc)`);
  const y4m = join(scratch, 'vtest.y4m');
  // The walkers in vtest.avi are ~90 px tall in a 768x576 frame; the crop around the left
  // walkers, scaled 2.67x, gives the pose detector a person of a webcam-like size.
  // 10 s at 10 frames/s is what the test needs (Chromium loops the file).
  const ffmpeg = spawnSync('ffmpeg', ['-hide_banner', '-loglevel', 'error', '-y', '-i', VIDEO,
    '-t', '10', '-vf', 'crop=240:180:150:170,scale=640:480', '-pix_fmt', 'yuv420p', y4m]);
  check(ffmpeg.status === 0, `ffmpeg failed: ${ffmpeg.stderr}`);
  return y4m;
}

async function cameraTest(chromium, scratch, url, fixture, out) {
  const y4m = makeVideo(scratch);
  const context = await launch(chromium, scratch, 'camera', [
    '--use-fake-device-for-media-stream', '--use-fake-ui-for-media-stream',
    `--use-file-for-fake-video-capture=${y4m}`,
    // MediaPipe's graph needs WebGL; with the GPU off, Chromium provides it by SwiftShader.
    '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  ]);
  const problems = [];
  try {
    await context.grantPermissions(['camera'], { origin: url });
    const page = context.pages()[0] || (await context.newPage());
    watchPage(page, 'camera', problems);
    await page.goto(url, { timeout: 30000 });
    await within(30, 'the page to load', page.waitForSelector('body[data-ready=true]', { timeout: 30000 }));
    await page.selectOption('#action-select', fixture.action);
    await page.check('input[name=source][value=camera]');
    await page.selectOption('#model-complexity', '0');
    await page.click('#start-button');
    try {
      await within(150, 'MediaPipe Pose landmarks to reach the server (#landmark-count > 0)',
        page.waitForFunction(() => Number(document.getElementById('landmark-count').textContent) >= 5,
          null, { timeout: 150000, polling: 500 }));
    } catch (e) {
      await page.screenshot({ path: join(out, 'camera-failed.png') });
      const status = await page.textContent('#message');
      throw new Failure(`${e.message}; page says "${status}"; problems:\n${problems.join('\n')}`);
    }
    const sessionId = await page.evaluate(() => window.kinemoCoach.session && window.kinemoCoach.session.id);
    check(sessionId, 'the page has no session');
    const summary = await (await fetch(`${url}api/v1/sessions/${sessionId}`)).json();
    const sent = Number(await page.textContent('#landmark-count'));
    await page.screenshot({ path: join(out, 'camera.png'), fullPage: true });
    log(`camera: ${sent} landmark frames sent, server session has ${summary.frames} frames ` +
        `(${summary.tracked_frames} tracked)`);
    check(summary.frames >= 5, `the server received ${summary.frames} frames from the camera`);
    await page.click('#stop-button');
  } finally {
    await context.close();
  }
}

async function main() {
  if (!existsSync(CHROMIUM)) {
    console.log(`SKIP: ${CHROMIUM} not found; install Debian's chromium (scripts/install-deps.sh)`);
    return SKIP;
  }
  const options = args();
  const web = resolve(options.web);
  check(existsSync(join(web, 'index.html')), `${web}/index.html not found: build the web app (scripts/build-web.sh)`);
  check(existsSync(join(web, 'mediapipe', 'pose.js')), `${web}/mediapipe/pose.js not found: build the web app`);
  const { chromium } = await import('playwright-core');
  const out = resolve(options.out);
  mkdirSync(out, { recursive: true });
  const scratch = mkdtempSync(join(tmpdir(), 'kinemo-browser-'));
  let server = null;
  try {
    const made = spawnSync(options['fixture-tool'], [join(scratch, 'fixture')], { encoding: 'utf8' });
    check(made.status === 0, `fixture tool failed: ${made.stderr}`);
    const fixture = JSON.parse(readFileSync(join(scratch, 'fixture', 'expected.json'), 'utf8'));
    server = startServer(options.kinemo, join(scratch, 'fixture', 'templates'), web);
    const base = `${await within(30, 'kinemo serve to listen', server.ready)}/`;
    log(`kinemo serve at ${base}`);
    await replayTest(chromium, scratch, base, fixture, out);
    await cameraTest(chromium, scratch, base, fixture, out);
    log(`screenshots in ${out}`);
    return 0;
  } finally {
    if (server) {
      server.child.kill('SIGTERM');
      await new Promise((r) => server.child.once('exit', r));
    }
    rmSync(scratch, { recursive: true, force: true });
  }
}

main().then((code) => {
  if (code === 0) console.log('1 passed, 0 failed');
  process.exit(code);
}, (e) => {
  console.error(`[browser_test] FAIL: ${e instanceof Failure ? e.message : e.stack}`);
  console.log('0 passed, 1 failed');
  process.exit(1);
});
