// The HMI page's logic: one WebSocket to rcp_hmi (re-opened when it drops), RCP lines out, the session's
// lines, command states and telemetry in; every command is shown at once as pending, whatever the link delay.
'use strict';

const $ = (id) => document.getElementById(id);
const S = {
  ws: null, wsRetryMs: 500, conn: 0, phase: 'disconnected',
  cmdRows: new Map(), logRows: new Map(), scenario: null, odom: null, detections: [], held: null,
  lastUrl: null, choosing: null, mapMark: null,
  // The session to open again after the HMI comes back. Kept in this page's memory only: the operator secret
  // is never written to the browser's storage.
  target: null,
};
// Figures the browser tests read: frames shown and their latency from the simulator's stamp.
window.hmiStats = { frames: 0, latencyMs: [], messages: 0 };

const FINAL = new Set(['COMPLETED', 'KO', 'INTERRUPTED', 'LOST']);

function badge(id, text, cls) {
  const el = $(id);
  el.textContent = text;
  el.className = 'badge ' + (cls || '');
}

function send(obj) {
  if (S.ws && S.ws.readyState === WebSocket.OPEN) { S.ws.send(JSON.stringify(obj)); return true; }
  logRow({ text: 'HMI not connected: ' + (obj.text || obj.type), err: true });
  return false;
}

function rcp(text) { send({ type: 'line', text }); }

function openWs() {
  const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`);
  ws.binaryType = 'arraybuffer';
  ws.onopen = () => {
    S.list = null;
    S.wsRetryMs = 500;
    badge('hmi-state', 'HMI: connected', 'ok');
    // A page that was connected asks again after the HMI came back.
    if (S.target) send(S.target);
  };
  ws.onclose = () => {
    const wait = S.wsRetryMs;
    badge('hmi-state', `HMI: lost, retrying in ${(wait / 1000).toFixed(1)} s`, 'bad');
    badge('rcp-state', 'RCP: unknown (HMI lost)', 'warn');
    // An HMI that came back with another token refuses this page: say so rather than retry in silence.
    fetch('/', { method: 'HEAD', cache: 'no-store' }).then((r) => {
      if (r.status === 401) badge('hmi-state', `HMI: this page's access token is not valid any more; open the URL rcp_hmi logged (retrying in ${(wait / 1000).toFixed(1)} s)`, 'bad');
    }, () => {});
    setTimeout(openWs, wait);
    S.wsRetryMs = Math.min(S.wsRetryMs * 2, 5000);
  };
  ws.onmessage = (e) => {
    window.hmiStats.messages++;
    if (typeof e.data === 'string') onMessage(JSON.parse(e.data)); else onFrame(e.data);
  };
  S.ws = ws;
}

function onMessage(m) {
  switch (m.type) {
    case 'hello': onHello(m); break;
    case 'link': onLink(m); break;
    case 'rcp': onRcp(m); break;
    case 'cmd': onCmd(m); break;
    case 'error': logRow({ text: m.text, err: true }); break;
    case 'scenario': S.scenario = m; fillObjects(); drawMap(); break;
    case 'detections': S.detections = m.items; drawBoxes(); fillObjects(); drawMap(); break;
    case 'odom': S.odom = m; showPose(); drawMap(); break;
    case 'joints': S.joints = m; break;
    case 'link_state': onLinkState(m); break;
  }
}

// The HMI connects only to the gateway addresses of its config: the page offers those, the default first.
function onHello(m) {
  const sel = $('addr');
  const keep = sel.value;
  sel.replaceChildren(...m.gateways.map((g) => new Option(`${g.name} (${g.addr})`, g.addr)));
  sel.value = m.gateways.some((g) => g.addr === keep) ? keep : m.default_addr;
  $('secret').placeholder = m.secret_held ? 'held by the HMI' : '';
}

function onLink(m) {
  // Command rows are keyed by list and index: a resumed session keeps its list, a new session starts one (and
  // so does a new HMI process, whose lists count from 1 again: `S.list` is forgotten when the socket reopens).
  if (m.commands !== S.list) {
    S.list = m.commands;
    S.conn++;
  }
  S.phase = m.phase;
  const cls = { connected: 'ok', connecting: 'warn', reconnecting: 'bad', disconnected: '' }[m.phase];
  const extra = m.phase === 'reconnecting' ? ` (attempt ${m.attempt}: ${m.detail})` : (m.detail ? ` (${m.detail})` : '');
  badge('rcp-state', `RCP: ${m.phase} ${m.addr}${extra}`, cls);
}

function onLinkState(m) {
  const text = `link: ${m.up ? 'up' : 'DOWN'} · up ${m.uplink_delay_s.toFixed(1)} s · down ${m.downlink_delay_s.toFixed(1)} s · queued ${m.queued} · lost ${m.dropped}`;
  badge('link-state', text, m.up ? 'ok' : 'bad');
}

function clock(ms) {
  const d = new Date(ms);
  return d.toTimeString().slice(0, 8) + '.' + String(d.getMilliseconds()).padStart(3, '0');
}

// The id and state a gateway line speaks of, read from its first words.
function readLine(text) {
  let r = /^(OK|KO) COMMAND (\d+) (\S+)/.exec(text);
  if (r) {
    const state = r[1] === 'KO' ? 'KO' : (r[3] === 'INTERRUPTEDBY' ? 'INTERRUPTED' : r[3]);
    return { id: r[2], state };
  }
  r = /^SELECT STRATEGY FOR (\d+)/.exec(text);
  if (r) return { id: r[1], state: 'CHOOSING' };
  r = /^NOTIFY (\S+)/.exec(text);
  if (r) return { id: '', state: 'NOTIFY ' + r[1] };
  return { id: '', state: '' };
}

function logRow({ t, dir, id, state, text, err }) {
  const tr = document.createElement('tr');
  if (err) tr.className = 'err';
  const cells = [clock(t || Date.now()), dir === 'out' ? '→' : (dir === 'in' ? '←' : '!'), id || '', state || '', text];
  cells.forEach((c, i) => {
    const td = document.createElement('td');
    td.textContent = c;
    if (i === 1 && dir) td.className = 'dir-' + dir;
    if (i === 3) td.className = 'state st-' + String(state).split(' ')[0];
    tr.appendChild(td);
  });
  const body = $('log').tBodies[0];
  body.appendChild(tr);
  while (body.rows.length > 2000) body.deleteRow(0);
  tr.scrollIntoView({ block: 'nearest' });
  return tr;
}

function onRcp(m) {
  if (m.dir === 'out') {
    const tr = logRow({ t: m.t_ms, dir: 'out', state: 'SENT', text: m.text });
    tr.dataset.testid = 'log-out';
    S.logRows.set(`${S.conn}:${m.index}`, tr);
  } else {
    const r = readLine(m.text);
    const tr = logRow({ t: m.t_ms, dir: 'in', id: r.id, state: r.state, text: m.text });
    tr.dataset.testid = 'log-in';
  }
}

function setCell(tr, i, text, cls) {
  tr.cells[i].textContent = text;
  if (cls !== undefined) tr.cells[i].className = cls;
}

function onCmd(m) {
  const key = `${S.conn}:${m.index}`;
  let tr = S.cmdRows.get(key);
  if (!tr) {
    tr = document.createElement('tr');
    for (let i = 0; i < 5; i++) tr.appendChild(document.createElement('td'));
    tr.dataset.testid = 'cmd';
    $('cmds').tBodies[0].appendChild(tr);
    S.cmdRows.set(key, tr);
    tr.scrollIntoView({ block: 'nearest' });
  }
  tr.dataset.state = m.state;
  tr.dataset.text = m.text;
  if (m.id != null) tr.dataset.id = m.id;
  tr.classList.toggle('pending', !FINAL.has(m.state));
  setCell(tr, 0, String(m.index));
  setCell(tr, 1, m.id != null ? String(m.id) : '…');
  setCell(tr, 2, m.text);
  setCell(tr, 3, m.state, 'state st-' + m.state);
  setCell(tr, 4, m.detail || (m.choices.length ? m.choices.join(', ') : ''));
  // The line in the log carries its command's id and current state too.
  const logTr = S.logRows.get(key);
  if (logTr) {
    if (m.id != null) setCell(logTr, 2, String(m.id));
    setCell(logTr, 3, m.state, 'state st-' + m.state);
  }
  const grab = /^GRAB OBJECT\(\s*([^)\s]+)\s*\)/i.exec(m.text);
  const drop = /^DROP OBJECT\(/i.exec(m.text);
  if (m.state === 'COMPLETED' && grab) S.held = grab[1];
  if (m.state === 'COMPLETED' && drop) S.held = null;
  if (m.state === 'CHOOSING') askStrategy(m);
  else if (S.choosing === m.id) closeStrategy();
}

function askStrategy(m) {
  S.choosing = m.id;
  $('strategy-text').textContent = `Command ${m.id}, ${m.text}: the robot can do it more than one way. Which strategy? (best first)`;
  const box = $('strategy-choices');
  box.textContent = '';
  m.choices.forEach((c, i) => {
    const b = document.createElement('button');
    b.type = 'button';
    b.textContent = i === 0 ? `${c} (best)` : c;
    b.dataset.testid = 'strategy-choice';
    b.dataset.strategy = c;
    b.onclick = () => { rcp(`USE STRATEGY FOR ${m.id} ${c}`); closeStrategy(); };
    box.appendChild(b);
  });
  const dlg = $('strategy');
  if (!dlg.open) dlg.showModal();
}

function closeStrategy() {
  S.choosing = null;
  const dlg = $('strategy');
  if (dlg.open) dlg.close();
}

function onFrame(buf) {
  const v = new DataView(buf);
  if (v.getUint8(0) !== 1) return;
  const stampMs = Number(v.getBigInt64(1, true)) / 1e6;
  const blob = new Blob([new Uint8Array(buf, 17)], { type: 'image/jpeg' });
  const url = URL.createObjectURL(blob);
  const img = $('cam');
  img.onload = () => {
    if (S.lastUrl) URL.revokeObjectURL(S.lastUrl);
    S.lastUrl = url;
    const lat = Date.now() - stampMs;
    const st = window.hmiStats;
    st.frames++;
    st.latencyMs.push(lat);
    if (st.latencyMs.length > 200) st.latencyMs.shift();
    $('novideo').style.display = 'none';
    if (st.frames % 5 === 1) {
      const mean = st.latencyMs.reduce((a, b) => a + b, 0) / st.latencyMs.length;
      badge('latency', `frames: ${st.frames} · latency ${mean.toFixed(0)} ms`, mean < 1000 ? 'ok' : 'warn');
    }
  };
  img.src = url;
}

// One element per detected object, kept across detection messages (10 Hz) and moved in place, so a box does not
// flicker and a reference to it stays valid while the object stays in view.
function drawBoxes() {
  const box = $('boxes');
  const keep = new Set();
  for (const d of S.detections) {
    const [x, y, w, h] = d.bbox;
    if (!d.visible || w === 0 || h === 0) continue;
    keep.add(d.id);
    let el = [...box.children].find((c) => c.dataset.object === d.id);
    if (!el) {
      el = document.createElement('div');
      el.className = 'box';
      el.dataset.testid = 'detection-box';
      el.dataset.object = d.id;
      el.appendChild(document.createElement('span'));
      box.appendChild(el);
    }
    Object.assign(el.style, { left: `${x}px`, top: `${y}px`, width: `${w}px`, height: `${h}px` });
    el.firstChild.textContent = `${d.id} ${d.distance_m.toFixed(2)} m`;
  }
  for (const c of [...box.children]) if (!keep.has(c.dataset.object)) c.remove();
}

// The object selector: detected objects first, then the scenario's others.
function fillObjects() {
  const sel = $('object');
  const prev = sel.value;
  const seen = S.detections.filter((d) => d.visible).map((d) => d.id);
  const all = (S.scenario ? S.scenario.objects.map((o) => o.id) : []).filter((id) => !seen.includes(id));
  const want = seen.map((id) => [id, `${id} (seen)`]).concat(all.map((id) => [id, id]));
  const now = Array.from(sel.options).map((o) => o.textContent).join('|');
  if (now === want.map((w) => w[1]).join('|')) return;
  sel.textContent = '';
  for (const [id, label] of want) {
    const o = document.createElement('option');
    o.value = id;
    o.textContent = label;
    sel.appendChild(o);
  }
  if (want.some((w) => w[0] === prev)) sel.value = prev;
}

function showPose() {
  const o = S.odom;
  $('pose').textContent = `estimated pose: x ${o.x.toFixed(2)} m, y ${o.y.toFixed(2)} m, heading ${(o.yaw * 180 / Math.PI).toFixed(0)}°, confidence ${o.confidence.toFixed(2)}`;
}

// The map's frame: metres to canvas pixels and back, from the corridor (null before the scenario came).
function mapFrame() {
  const sc = S.scenario;
  if (!sc) return null;
  const cv = $('map');
  const c = sc.corridor;
  const pad = 0.15;
  const k = Math.min(cv.width / (c.x_max_m - c.x_min_m + 2 * pad), cv.height / (c.y_max_m - c.y_min_m + 2 * pad));
  return {
    k,
    px: (x) => (x - c.x_min_m + pad) * k,
    py: (y) => (c.y_max_m + pad - y) * k,
    x: (px) => px / k + c.x_min_m - pad,
    y: (py) => c.y_max_m + pad - py / k,
  };
}

// A pointer event's place on the map, in canvas pixels (the canvas may be drawn scaled).
function canvasPoint(e) {
  const cv = $('map');
  const r = cv.getBoundingClientRect();
  return [(e.clientX - r.left) * cv.width / r.width, (e.clientY - r.top) * cv.height / r.height];
}

// For the browser tests: where on the page a floor point is drawn.
window.hmiMap = {
  toClient(x, y) {
    const f = mapFrame();
    if (!f) return null;
    const cv = $('map');
    const r = cv.getBoundingClientRect();
    return [r.left + f.px(x) * r.width / cv.width, r.top + f.py(y) * r.height / cv.height];
  },
};

function drawMap() {
  const sc = S.scenario;
  if (!sc) return;
  const cv = $('map');
  const g = cv.getContext('2d');
  const c = sc.corridor;
  const { k, px, py } = mapFrame();
  g.fillStyle = '#08090b';
  g.fillRect(0, 0, cv.width, cv.height);
  g.fillStyle = '#4a4a48';
  g.fillRect(px(c.x_min_m), py(c.y_max_m), (c.x_max_m - c.x_min_m) * k, (c.y_max_m - c.y_min_m) * k);
  g.strokeStyle = '#9a948c';
  g.lineWidth = 2;
  g.strokeRect(px(c.x_min_m), py(c.y_max_m), (c.x_max_m - c.x_min_m) * k, (c.y_max_m - c.y_min_m) * k);
  for (const o of sc.objects) {
    const d = S.detections.find((d) => d.id === o.id && d.visible);
    const [x, y] = d ? [d.x, d.y] : [o.x, o.y];
    g.fillStyle = `rgb(${o.colour_rgb.join(',')})`;
    if (o.kind === 'site') {
      g.fillRect(px(x - o.size_m[0] / 2), py(y + o.size_m[1] / 2), o.size_m[0] * k, o.size_m[1] * k);
    } else {
      g.beginPath();
      g.arc(px(x), py(y), Math.max(3, o.size_m[0] * k), 0, 2 * Math.PI);
      g.fill();
    }
    g.fillStyle = d ? '#3f3' : '#bbb';
    g.font = '10px sans-serif';
    g.fillText(o.id, px(x) + 5, py(y) - 5);
  }
  const o = S.odom;
  if (o) {
    g.strokeStyle = 'rgba(90,176,255,.5)';
    g.beginPath();
    g.arc(px(o.x), py(o.y), Math.max(2, o.sigma_m * k), 0, 2 * Math.PI);
    g.stroke();
    g.fillStyle = '#5ab0ff';
    g.beginPath();
    const r = 9;
    const a = -o.yaw;
    g.moveTo(px(o.x) + r * Math.cos(a), py(o.y) + r * Math.sin(a));
    g.lineTo(px(o.x) + r * Math.cos(a + 2.5), py(o.y) + r * Math.sin(a + 2.5));
    g.lineTo(px(o.x) + r * Math.cos(a - 2.5), py(o.y) + r * Math.sin(a - 2.5));
    g.fill();
  }
  // Where the operator points: a GOTO target, or the robot's marker being dragged to a position fix.
  const m = S.mapMark;
  if (m) {
    g.strokeStyle = m.kind === 'fix' ? '#5ab0ff' : '#ffd24a';
    g.lineWidth = 2;
    g.beginPath();
    g.arc(px(m.x), py(m.y), 6, 0, 2 * Math.PI);
    g.moveTo(px(m.x) - 9, py(m.y));
    g.lineTo(px(m.x) + 9, py(m.y));
    g.moveTo(px(m.x), py(m.y) - 9);
    g.lineTo(px(m.x), py(m.y) + 9);
    g.stroke();
  }
}

// The map is a control too: a click asks to GOTO the floor point, dragging the robot's marker asks for a POSITION
// fix there. Both are confirmed first, then sent like every other command (and shown in the commands table).
function wireMap() {
  const cv = $('map');
  let drag = null;
  cv.onpointerdown = (e) => {
    const f = mapFrame();
    if (!f) return;
    const [cx, cy] = canvasPoint(e);
    const o = S.odom;
    const onRobot = o && Math.hypot(cx - f.px(o.x), cy - f.py(o.y)) <= 12;
    drag = { fix: Boolean(onRobot), moved: false };
    cv.setPointerCapture(e.pointerId);
  };
  cv.onpointermove = (e) => {
    if (!drag || !drag.fix) return;
    const f = mapFrame();
    const [cx, cy] = canvasPoint(e);
    drag.moved = true;
    S.mapMark = { kind: 'fix', x: f.x(cx), y: f.y(cy) };
    drawMap();
  };
  cv.onpointerup = (e) => {
    const f = mapFrame();
    const was = drag;
    drag = null;
    if (!f || !was) return;
    const [cx, cy] = canvasPoint(e);
    const x = f.x(cx);
    const y = f.y(cy);
    if (was.fix && !was.moved) return;
    S.mapMark = { kind: was.fix ? 'fix' : 'goto', x, y };
    drawMap();
    askMap(S.mapMark);
  };
  $('map-action').onclose = () => {
    const m = S.mapMark;
    S.mapMark = null;
    drawMap();
    if ($('map-action').returnValue !== 'ok' || !m) return;
    if (m.kind === 'goto') rcp(`GOTO ${m.x.toFixed(2)} ${m.y.toFixed(2)}`);
    else rcp(`POSITION ${m.x.toFixed(2)} ${m.y.toFixed(2)} ${confidence().toFixed(2)}`);
  };
}

function confidence() {
  const c = Number($('map-confidence').value);
  return Number.isFinite(c) ? Math.min(1, Math.max(0, c)) : 0.9;
}

function askMap(m) {
  const where = `x ${m.x.toFixed(2)} m, y ${m.y.toFixed(2)} m`;
  $('map-action-text').textContent = m.kind === 'goto'
    ? `Walk the robot to ${where}? (GOTO ${m.x.toFixed(2)} ${m.y.toFixed(2)})`
    : `Tell the robot it stands at ${where}? (POSITION fix, with the confidence below)`;
  $('map-confidence-row').hidden = m.kind !== 'fix';
  const dlg = $('map-action');
  dlg.returnValue = '';
  if (!dlg.open) dlg.showModal();
}

function num(id) { return Math.max(1, Math.round(Number($(id).value) || 1)); }

function wire() {
  document.querySelectorAll('[data-walk]').forEach((b) => { b.onclick = () => rcp(`MOVE WALKING ${b.dataset.walk} ${num('steps')} STEPS`); });
  document.querySelectorAll('[data-turn]').forEach((b) => { b.onclick = () => rcp(`MOVE TURNING ${b.dataset.turn} ${num('angle')} DEGREES`); });
  document.querySelectorAll('[data-head]').forEach((b) => { b.onclick = () => rcp(`MOVE HEAD ${b.dataset.head} ${num('head-deg')} DEGREES`); });
  const object = () => $('object').value;
  $('goto').onclick = () => object() && rcp(`GOTO OBJECT(${object()})`);
  $('grab').onclick = () => object() && rcp(`GRAB OBJECT(${object()})`);
  // The object held goes down below the hand; with another object chosen, on top of that one (the robot walks
  // there first if its arm does not reach it, and asks how to put it down when there are several ways).
  $('drop').onclick = () => {
    const held = S.held || object();
    if (!held) return;
    const on = S.held && object() && object() !== S.held ? ` ON OBJECT(${object()})` : '';
    rcp(`DROP OBJECT(${held})${on}`);
  };
  $('stop').onclick = () => rcp('DIRECT STOP');
  $('set-delay').onclick = () => {
    const v = Math.max(0, Number($('delay').value) || 0);
    rcp(`SET uplink_delay ${v}`);
    rcp(`SET downlink_delay ${v}`);
  };
  $('conn').onsubmit = (e) => {
    e.preventDefault();
    S.target = { type: 'connect', addr: $('addr').value, profile: $('profile').value.trim(), secret: $('secret').value || null, control: $('control').checked };
    send(S.target);
  };
  $('disconnect').onclick = () => { S.target = null; send({ type: 'disconnect' }); };
  $('manual').onsubmit = (e) => {
    e.preventDefault();
    const t = $('line').value.trim();
    if (t) { rcp(t); $('line').value = ''; }
  };
}

wire();
wireMap();
openWs();
