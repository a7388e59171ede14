// Browser tests of the operator HMI: a real headless Chromium (Debian's) driven by playwright-core, against the
// whole stack: the simulator (camera pictures and detections from its renderer), the gait and arm planners, the
// gateway, and the delay relay between the robot's DDS domain and the ground's, whose delayed RCP port the page
// uses and whose link delay the page sets. Nodes start one at a time, each once the one before is on the graph.
// Screenshots of the main states go to docs/screenshots/.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

const ROOT = path.resolve(import.meta.dirname, '../..');
const BIN = process.env.RCP_BIN_DIR || path.join(ROOT, 'target/release');
const SHOTS = path.join(ROOT, 'docs/screenshots');
// The robot's DDS domain, and the ground's (the relay's other side) next to it.
const DOMAIN = String(100 + (process.pid % 100));
const GROUND = String(Number(DOMAIN) + 1);
const TMP = fs.mkdtempSync(path.join(os.tmpdir(), 'rcp-hmi-'));
// The HMI's access token, the same across its restart, as an operator would set it (RCP_HMI_TOKEN).
const TOKEN = `hmi-test-${process.pid}-${Date.now()}`;

const procs = new Map();
let browser;
let page;
let gatewayPort;
let relayPort;
let hmiPort;

function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.listen(0, '127.0.0.1', () => { const p = s.address().port; s.close(() => resolve(p)); });
    s.on('error', reject);
  });
}

function start(name, cmd, args, env = {}) {
  const log = fs.openSync(path.join(TMP, `${name}.log`), 'a');
  const p = spawn(cmd, args, { env: { ...process.env, ROS_DOMAIN_ID: DOMAIN, RUST_LOG: 'info', ...env }, stdio: ['ignore', log, log] });
  procs.set(name, p);
  return p;
}

async function stop(name) {
  const p = procs.get(name);
  if (!p || p.exitCode !== null) return;
  const gone = new Promise((r) => p.once('exit', r));
  p.kill('SIGINT');
  const t = setTimeout(() => p.kill('SIGKILL'), 5000);
  await gone;
  clearTimeout(t);
  procs.delete(name);
}

function waitPort(port, what, ms = 30000) {
  const deadline = Date.now() + ms;
  return new Promise((resolve, reject) => {
    const attempt = () => {
      const s = net.connect(port, '127.0.0.1', () => { s.destroy(); resolve(); });
      s.on('error', () => {
        s.destroy();
        if (Date.now() > deadline) reject(new Error(`${what} never listened on ${port}; logs in ${TMP}`));
        else setTimeout(attempt, 100);
      });
    };
    attempt();
  });
}

// Starts a node and waits until it is on the DDS graph: its "node up" log line (nodes started together miss
// each other's discovery now and then; one at a time, they do not).
async function startNode(name, args, ms = 20000) {
  const p = start(name, path.join(BIN, name), ['--config', path.join(TMP, 'config/lunar.yaml'), ...args]);
  const log = path.join(TMP, `${name}.log`);
  const deadline = Date.now() + ms;
  while (!fs.readFileSync(log, 'utf8').includes('node up')) {
    if (p.exitCode !== null) throw new Error(`${name} exited (${p.exitCode}); log in ${log}`);
    if (Date.now() > deadline) throw new Error(`${name} not up after ${ms} ms; log in ${log}`);
    await new Promise((r) => setTimeout(r, 100));
  }
  return p;
}

const startGateway = async () => {
  await startNode('rcp_gateway', ['--listen', `127.0.0.1:${gatewayPort}`]);
  await waitPort(gatewayPort, 'rcp_gateway');
};
// The relay's config: no link delay to begin with (the second test sets one from the page), `outages` (a YAML
// list of windows) both ways, spill files under TMP.
function writeRelayConfig(outages) {
  const relay = fs.readFileSync(path.join(ROOT, 'config/delay_relay.yaml'), 'utf8')
    .replaceAll(/delay_s: [0-9.]+/g, 'delay_s: 0.0')
    .replaceAll('outages: []', `outages: ${outages}`)
    .replace(/^(\s*)dir: \S+/m, `$1dir: ${path.join(TMP, 'spill')}`);
  assert.ok(relay.includes(path.join(TMP, 'spill')) && relay.split(`outages: ${outages}`).length === 3, 'relay config rewritten');
  fs.writeFileSync(path.join(TMP, 'config/delay_relay.yaml'), relay);
}
const startRelay = async () => {
  start('delay_relay', path.join(BIN, 'delay_relay'), ['--config', path.join(TMP, 'config/lunar.yaml'), '--relay-config', path.join(TMP, 'config/delay_relay.yaml'), '--ground-domain', GROUND, '--listen', `127.0.0.1:${relayPort}`, '--gateway', `127.0.0.1:${gatewayPort}`]);
  await waitPort(relayPort, "the relay's delayed RCP port");
};
const startHmi = async () => {
  start('hmi', path.join(BIN, 'rcp_hmi'), ['--listen', `127.0.0.1:${hmiPort}`, '--rcp', `127.0.0.1:${relayPort}`, '--ground-domain', GROUND, '--config', path.join(TMP, 'config/lunar.yaml')], { RCP_HMI_TOKEN: TOKEN });
  await waitPort(hmiPort, 'rcp_hmi');
};

const shot = (name) => page.screenshot({ path: path.join(SHOTS, `hmi-${name}.png`) });
const badge = (id) => page.locator(`[data-testid=${id}]`);
const waitText = (id, re, timeout = 20000) => page.waitForFunction(([id, src]) => new RegExp(src).test(document.querySelector(`[data-testid=${id}]`).textContent), [id, re.source], { timeout });
// The command row for the latest command whose text matches, once it reaches `state`.
const waitCmd = (re, state, timeout = 20000) => page.waitForFunction(([src, state]) => {
  const rows = [...document.querySelectorAll('[data-testid=cmd]')].filter((r) => new RegExp(src).test(r.dataset.text));
  return rows.length > 0 && rows[rows.length - 1].dataset.state === state;
}, [re.source, state], { timeout });

before(async () => {
  fs.mkdirSync(SHOTS, { recursive: true });
  // The project's configs under TMP/config, with the scenario and the relay's config rewritten.
  const cfg = path.join(TMP, 'config');
  fs.mkdirSync(cfg);
  for (const f of fs.readdirSync(path.join(ROOT, 'config'))) {
    if (!['lunar.yaml', 'delay_relay.yaml'].includes(f)) fs.symlinkSync(path.join(ROOT, 'config', f), path.join(cfg, f));
  }
  // The robot starts 1.2 m before the antenna, turned 57 degrees to the right: the antenna is out of the
  // camera's view until the head turns left.
  const lunar = fs.readFileSync(path.join(ROOT, 'config/lunar.yaml'), 'utf8').replace('start: { x_m: 0.0, y_m: 0.0, yaw_rad: 0.0 }', 'start: { x_m: 1.0, y_m: 0.0, yaw_rad: -1.0 }');
  assert.ok(lunar.includes('yaw_rad: -1.0'), 'scenario start rewritten');
  fs.writeFileSync(path.join(cfg, 'lunar.yaml'), lunar);
  writeRelayConfig('[]');
  gatewayPort = await freePort();
  relayPort = await freePort();
  hmiPort = await freePort();
  for (const node of ['joint_state_sim', 'gait_planner', 'arm_planner']) await startNode(node, []);
  await startGateway();
  await startRelay();
  await startHmi();
  // A fresh profile each run (playwright passes it as --user-data-dir).
  browser = await chromium.launchPersistentContext(path.join(TMP, 'chromium'), {
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
      '--disable-component-update', '--disable-sync'],
    viewport: { width: 1400, height: 1000 },
  });
  page = browser.pages()[0] || await browser.newPage();
});

after(async () => {
  if (browser) await browser.close();
  for (const name of [...procs.keys()]) await stop(name);
});

test('the page loads small, connects, shows the camera, and every command with its final state', async () => {
  // Without the token the HMI says what to open; the URL it logged opens the page.
  const refused = await page.goto(`http://127.0.0.1:${hmiPort}/`, { waitUntil: 'load' });
  assert.equal(refused.status(), 401);
  assert.match(await page.textContent('body'), /Open the URL rcp_hmi logged/);
  const logged = fs.readFileSync(path.join(TMP, 'hmi.log'), 'utf8').match(/http:\/\/127\.0\.0\.1:\d+\/\?token=\S+/);
  assert.equal(logged && logged[0], `http://127.0.0.1:${hmiPort}/?token=${TOKEN}`);
  const opened = await page.goto(logged[0], { waitUntil: 'load' });
  assert.equal(opened.status(), 200);
  assert.equal(page.url(), `http://127.0.0.1:${hmiPort}/`, 'the token left the address bar');
  const headers = await opened.allHeaders();
  assert.match(headers['content-security-policy'], /default-src 'self';.*frame-ancestors 'none'/);
  assert.equal(headers['x-frame-options'], 'DENY');
  await waitText('hmi-state', /HMI: connected/);
  // What the page loads: the resources the browser fetched, read again for their sizes.
  const urls = await page.evaluate(() => [location.href, ...performance.getEntriesByType('resource').map((e) => e.name)]);
  assert.deepEqual(urls.map((u) => new URL(u).pathname).sort(), ['/', '/app.js', '/style.css']);
  const bytes = await page.evaluate(async (us) => {
    let n = 0;
    for (const u of us) n += (await (await fetch(u)).arrayBuffer()).byteLength;
    return n;
  }, urls);
  console.log(`page load size: ${bytes} bytes (HTML, JS, CSS)`);
  assert.ok(bytes > 1000 && bytes < 100000, `page load size ${bytes}`);
  // The page's default address is the relay's delayed port: the operator feels the link.
  assert.equal(await page.inputValue('[data-testid=addr]'), `127.0.0.1:${relayPort}`);

  await page.fill('[data-testid=secret]', 'hoap3');
  await page.click('[data-testid=connect]');
  await waitText('rcp-state', /RCP: connected/);
  await waitCmd(/^CONNECT operator \*\*\*$/, 'COMPLETED');
  await waitCmd(/^CONTROL BEGIN$/, 'COMPLETED');
  // The secret is in no storage of the browser.
  const stored = await page.evaluate(() => JSON.stringify({ ...sessionStorage }) + JSON.stringify({ ...localStorage }) + document.cookie);
  assert.ok(!stored.includes('hoap3') && !stored.includes(TOKEN), `stored: ${stored}`);
  // Frames from the simulator's camera.
  await page.waitForFunction(() => window.hmiStats.frames >= 10, null, { timeout: 30000 });
  const lat = await page.evaluate(() => window.hmiStats.latencyMs.slice(-10));
  const mean = lat.reduce((a, b) => a + b, 0) / lat.length;
  console.log(`frame latency simulator -> page (no link delay, 10 frames): mean ${mean.toFixed(1)} ms, max ${Math.max(...lat).toFixed(1)} ms`);
  assert.ok(mean < 1000, `frame latency ${mean} ms`);
  // The robot stands turned away: no antenna yet.
  assert.equal(await page.locator('[data-testid=detection-box][data-object=antenna]').count(), 0);
  await shot('connected');

  await page.fill('[data-testid=steps]', '2');
  await page.click('[data-testid=walk-forward]');
  await waitCmd(/^MOVE WALKING FORWARD 2 STEPS$/, 'COMPLETED', 60000);

  // Turn the head towards the antenna: the simulator's detection box appears over the video.
  await page.fill('[data-testid=head-deg]', '57');
  await page.click('[data-testid=head-left]');
  await waitCmd(/^MOVE HEAD LEFT 57 DEGREES$/, 'COMPLETED');
  // Both rectangles read in the page in one go, once the box is there (the page moves it at every detection).
  const rects = await page.waitForFunction(() => {
    const box = document.querySelector('[data-testid=detection-box][data-object=antenna]');
    const video = document.querySelector('[data-testid=video]');
    if (!box || !video) return null;
    const r = (e) => { const { x, y, width, height } = e.getBoundingClientRect(); return { x, y, width, height }; };
    return { b: r(box), v: r(video) };
  }, null, { timeout: 20000 });
  const { b, v } = await rects.jsonValue();
  assert.ok(b.x >= v.x && b.y >= v.y && b.x + b.width <= v.x + v.width + 1 && b.y + b.height <= v.y + v.height + 1, 'box inside the video');
  assert.ok(b.height > 40, `antenna box ${JSON.stringify(b)}`);
  await page.waitForFunction(() => [...document.querySelectorAll('#object option')].some((o) => o.textContent === 'antenna (seen)'));
  await shot('antenna-detected');

  // Look ahead and down (14 degrees, near the tilt limit): walking there, the camera keeps the antenna in view to
  // one step before grasp range, so the arm planner places it from a recent sighting.
  await page.click('[data-testid=head-right]');
  await waitCmd(/^MOVE HEAD RIGHT 57 DEGREES$/, 'COMPLETED');
  await page.fill('[data-testid=head-deg]', '14');
  await page.click('[data-testid=head-down]');
  await waitCmd(/^MOVE HEAD DOWN 14 DEGREES$/, 'COMPLETED');
  // Go to it, grab it (answering the strategy choice), drop it.
  await page.selectOption('[data-testid=object]', 'antenna');
  await page.click('[data-testid=goto]');
  await waitCmd(/^GOTO OBJECT\(antenna\)$/, 'COMPLETED', 120000);
  await page.click('[data-testid=grab]');
  await page.locator('[data-testid=strategy]').waitFor({ state: 'visible', timeout: 20000 });
  const choices = await page.locator('[data-testid=strategy-choice]').evaluateAll((bs) => bs.map((b) => b.dataset.strategy));
  assert.deepEqual([...choices].sort(), ['left_arm', 'right_arm']);
  await shot('strategy-choice');
  await page.click('[data-testid=strategy-choice][data-strategy=left_arm]');
  await waitCmd(/^USE STRATEGY FOR \d+ left_arm$/, 'COMPLETED');
  await waitCmd(/^GRAB OBJECT\(antenna\)$/, 'COMPLETED', 90000);
  await page.click('[data-testid=drop]');
  await waitCmd(/^DROP OBJECT\(antenna\)$/, 'COMPLETED', 90000);

  // The log has every line sent, each with its command id and final state.
  const out = await page.locator('[data-testid=log-out]').evaluateAll((rows) => rows.map((r) => [...r.cells].map((c) => c.textContent)));
  const texts = out.map((r) => r[4]);
  for (const want of ['CONNECT operator ***', 'CONTROL BEGIN', 'MOVE WALKING FORWARD 2 STEPS', 'MOVE HEAD LEFT 57 DEGREES', 'MOVE HEAD RIGHT 57 DEGREES', 'MOVE HEAD DOWN 14 DEGREES', 'GOTO OBJECT(antenna)', 'GRAB OBJECT(antenna)', 'DROP OBJECT(antenna)']) {
    assert.ok(texts.includes(want), `log misses ${want}: ${texts}`);
  }
  for (const r of out) {
    assert.match(r[2], /^\d+$/, `no id in ${r}`);
    assert.match(r[3], /^(COMPLETED|KO|INTERRUPTED)$/, `not final: ${r}`);
  }
  const ins = await page.locator('[data-testid=log-in]').count();
  assert.ok(ins >= 2 * out.length, `replies logged: ${ins}`);
  await shot('task-done');
});

test('the map: a click walks the robot there after a confirmation, dragging its marker sends a position fix', async () => {
  // A point half a metre further along the corridor from where the task left the robot, clear of the objects.
  const here = await page.evaluate(() => ({ x: S.odom.x, y: S.odom.y }));
  const target = { x: Math.min(here.x + 0.5, 3.5), y: Math.max(-0.3, Math.min(0.3, here.y + 0.2)) };
  const at = async (p) => page.evaluate(([x, y]) => window.hmiMap.toClient(x, y), [p.x, p.y]);
  const [cx, cy] = await at(target);
  await page.mouse.click(cx, cy);
  await page.locator('[data-testid=map-action]').waitFor({ state: 'visible' });
  const asked = await page.textContent('[data-testid=map-action-text]');
  const line = /\(GOTO (-?\d+\.\d\d) (-?\d+\.\d\d)\)/.exec(asked);
  assert.ok(line, `the confirmation shows the target: ${asked}`);
  assert.ok(Math.abs(Number(line[1]) - target.x) < 0.03 && Math.abs(Number(line[2]) - target.y) < 0.03, asked);
  await shot('map-goto');
  // Cancel sends nothing; the second click is confirmed.
  await page.click('[data-testid=map-cancel]');
  assert.equal(await page.locator('[data-testid=cmd]').evaluateAll((rows) => rows.filter((r) => /^GOTO -?\d/.test(r.dataset.text)).length), 0);
  await page.mouse.click(cx, cy);
  await page.click('[data-testid=map-confirm]');
  const goto = new RegExp(`^GOTO ${line[1].replace('.', '\\.')} ${line[2].replace('.', '\\.')}$`);
  await waitCmd(goto, 'COMPLETED', 90000);
  const there = await page.evaluate(() => ({ x: S.odom.x, y: S.odom.y }));
  assert.ok(Math.hypot(there.x - target.x, there.y - target.y) < 0.2, `the robot went to ${JSON.stringify(there)}, not ${JSON.stringify(target)}`);

  // Drag the robot's marker 0.3 m to the side: a POSITION fix with the chosen confidence moves the estimate.
  const fix = { x: there.x, y: there.y > 0 ? there.y - 0.3 : there.y + 0.3 };
  const [rx, ry] = await at(there);
  const [fx, fy] = await at(fix);
  await page.mouse.move(rx, ry);
  await page.mouse.down();
  await page.mouse.move((rx + fx) / 2, (ry + fy) / 2, { steps: 4 });
  await page.mouse.move(fx, fy, { steps: 4 });
  await page.mouse.up();
  await page.locator('[data-testid=map-action]').waitFor({ state: 'visible' });
  assert.match(await page.textContent('[data-testid=map-action-text]'), /POSITION fix/);
  await page.fill('[data-testid=map-confidence]', '0.95');
  await page.click('[data-testid=map-confirm]');
  await waitCmd(/^POSITION -?\d+\.\d\d -?\d+\.\d\d 0\.95$/, 'COMPLETED');
  await page.waitForFunction(([x, y]) => S.odom && Math.hypot(S.odom.x - x, S.odom.y - y) < 0.06, [fix.x, fix.y], { timeout: 20000 });
});

test('with a 2 s link delay a command shows pending at once, then completes', async () => {
  // The page sets the delay both ways: the gateway passes each SET on to the relay's parameters.
  await page.fill('[data-testid=delay]', '2');
  await page.click('[data-testid=set-delay]');
  await waitCmd(/^SET downlink_delay 2$/, 'COMPLETED');
  await waitText('link-state', /up 2\.0 s · down 2\.0 s/);
  const t0 = Date.now();
  await page.click('[data-testid=turn-left]');
  await waitCmd(/^MOVE TURNING LEFT 30 DEGREES$/, 'SENT', 1000);
  const shownMs = Date.now() - t0;
  const row = page.locator('[data-testid=cmd][data-text="MOVE TURNING LEFT 30 DEGREES"]').last();
  assert.match(await row.getAttribute('class'), /pending/);
  await shot('pending-under-delay');
  // The command reaches the robot 2 s later, and its first answer (QUEUED) the page 2 s after that.
  await page.waitForFunction(() => {
    const rows = [...document.querySelectorAll('[data-testid=cmd][data-text="MOVE TURNING LEFT 30 DEGREES"]')];
    return rows[rows.length - 1].dataset.state !== 'SENT';
  }, null, { timeout: 30000 });
  const answeredMs = Date.now() - t0;
  await waitCmd(/^MOVE TURNING LEFT 30 DEGREES$/, 'COMPLETED', 60000);
  const doneMs = Date.now() - t0;
  console.log(`under a 2 s delay each way: shown pending after ${shownMs} ms, first answer after ${answeredMs} ms, completed after ${doneMs} ms`);
  assert.ok(shownMs < 1000 && answeredMs >= 3900 && doneMs >= answeredMs, `pending ${shownMs} ms, answered ${answeredMs} ms, completed ${doneMs} ms`);
  await page.fill('[data-testid=delay]', '0');
  await page.click('[data-testid=set-delay]');
  await waitCmd(/^SET downlink_delay 0$/, 'COMPLETED', 30000);
  await waitText('link-state', /up 0\.0 s · down 0\.0 s/);
});

test('the page survives a gateway restart and an HMI restart, and reconnects', async () => {
  await page.click('[data-testid=walk-forward]');
  await stop('rcp_gateway');
  await waitText('rcp-state', /reconnecting/);
  await shot('gateway-down');
  await startGateway();
  await waitText('rcp-state', /RCP: connected/, 30000);
  // The HMI tries to resume its session; the new gateway does not know it (UNKNOWN_SESSION), so the walk sent
  // before the restart is lost (unless its final reply had come already) and a new session is opened.
  await page.waitForFunction(() => {
    const rows = [...document.querySelectorAll('[data-testid=cmd]')].filter((r) => r.dataset.text === 'MOVE WALKING FORWARD 2 STEPS');
    return ['LOST', 'COMPLETED'].includes(rows[rows.length - 1].dataset.state);
  }, null, { timeout: 30000 });
  const connects = () => page.locator('[data-testid=cmd][data-text="CONNECT operator ***"][data-state=COMPLETED]').count();
  await page.waitForFunction(() => document.querySelectorAll('[data-testid=cmd][data-text="CONNECT operator ***"][data-state=COMPLETED]').length >= 2);
  const before = await connects();

  await stop('hmi');
  await waitText('hmi-state', /HMI: lost/);
  await startHmi();
  await waitText('hmi-state', /HMI: connected/, 30000);
  await waitText('rcp-state', /RCP: connected/, 30000);
  await page.waitForFunction((n) => document.querySelectorAll('[data-testid=cmd][data-text="CONNECT operator ***"][data-state=COMPLETED]').length > n, before);
  await page.fill('[data-testid=line]', 'QUERY POSITION');
  await page.click('[data-testid=send]');
  await waitCmd(/^QUERY POSITION$/, 'COMPLETED');
  await page.click('[data-testid=stop]');
  await waitCmd(/^DIRECT STOP$/, 'COMPLETED');
  await shot('reconnected');
});

test('the page shows a link outage, holds the commands sent during it, and they complete after it', async () => {
  // The relay comes back with the link down both ways from 6 s to 12 s after its start.
  await stop('delay_relay');
  await waitText('rcp-state', /reconnecting/);
  writeRelayConfig('[{start_s: 6.0, duration_s: 6.0, period_s: null}]');
  const t0 = Date.now();
  await startRelay();
  await waitText('rcp-state', /RCP: connected/, 30000);
  await waitText('link-state', /link: DOWN/, 20000);
  await shot('link-outage');
  // Sent during the outage: shown pending at once, delivered and answered once the link is back.
  await page.fill('[data-testid=line]', 'QUERY POSITION');
  await page.click('[data-testid=send]');
  const row = page.locator('[data-testid=cmd][data-text="QUERY POSITION"]').last();
  await waitCmd(/^QUERY POSITION$/, 'SENT', 1000);
  assert.match(await row.getAttribute('class'), /pending/);
  await waitText('link-state', /link: up/, 30000);
  await waitCmd(/^QUERY POSITION$/, 'COMPLETED', 30000);
  const answeredMs = Date.now() - t0;
  console.log(`link outage 6-12 s after the relay's start: the query sent during it answered ${answeredMs} ms after the restart`);
  assert.ok(answeredMs >= 11500, `answered after ${answeredMs} ms, inside the outage`);
});
