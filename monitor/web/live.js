// The direx live view page: a Foxglove WebSocket protocol client
// (foxglove.websocket.v1, see docs/liveview.md) that decodes every message
// with protobufjs from the schema the server advertises, plots the TLE with
// its running mean, the motor commands, the NRMSE per primitive (`metrics`)
// and reward and length per episode (`episodes`, uPlot), shows each robot from
// `poses` (three.js), lists the services' health, pauses, steps and resumes
// the simulation by publishing on `sim_control`, chooses the primitive the
// player plays on `options`, and changes the controller's runtime parameters
// on `parameters`, showing the controller's reply (`parameter_replies`) and
// the values in force (`controller_state`).
//
// Everything the page shows is also in `window.liveview` (tests read it).
import * as THREE from "three";

const WANTED = ["sensors", "controller_state", "motors", "poses", "health", "metrics", "episodes",
                "parameter_replies", "options"];
const MAX_POINTS = 3000;  // per plot; older points scroll out

const state = {
  connected: false,
  server: null,
  channels: {},      // topic -> {id, schemaName}
  counts: {},        // topic -> messages decoded
  decodeErrors: 0,
  robot: null,       // the robot plotted (the first seen)
  sensors: { tick: null, simTime: null, robot: null },
  tle: { points: 0, tick: null, tle: null, tleMean: null },
  motors: { points: 0, tick: null, values: null },
  pose: { tick: null, robots: {} },  // robot -> [{name, p, q}] as last received
  view: { error: null, robots: {} }, // robot -> [{name, position, quaternion}] as drawn
  health: {},        // service -> {state, detail, counters, sequence}
  statuses: [],      // server status messages
  sent: [],          // sim_control commands sent
  // Runtime parameters: the values in force (controller_state of the robot
  // shown), the requests sent, and every reply to them.
  params: { robot: null, tick: null, eps_c: null, eps_a: null, noise_strength: null,
            requests: {}, replies: [], shown: null },
  // Choices sent; the last `options` message on the bus; what the player
  // reports it plays (metric "playing") and from which tick.
  options: { sent: [], seen: null, playing: null },
  nrmse: {},         // "robot/primitive" -> latest NRMSE
  primitives: null,  // how many the trainer found (metric "primitives")
  episodes: [],      // ended episodes: {robot, episode, reward, length_s}
  rewardSeen: false, // some END carried a non-zero reward, or a "reward" metric came
  bars: { nrmse: null, episodes: null },  // the data the NRMSE and episode bars plot
};
window.liveview = state;

// ---------------------------------------------------------------- protocol

const types = {};  // channel id -> protobufjs Type
let healthStates = null;  // Health.State number -> name
const subscriptions = {};  // subscription id -> topic
let nextSubscription = 1;
// The client's own channels (clientPublish), by topic.
const CLIENT = { sim_control: 1, options: 2, parameters: 3 };
const clientTypes = {};  // topic -> protobufjs Type
const requestBase = Date.now() * 1000;  // request ids of this page: unique across reloads
let nextRequest = 1;

function base64Bytes(text) {
  const raw = atob(text);
  const out = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
  return out;
}

const ws = new WebSocket(`ws://${location.host}/`, ["foxglove.websocket.v1"]);
ws.binaryType = "arraybuffer";
ws.onopen = () => setConnection("open", "connected");
ws.onclose = () => setConnection("closed", "disconnected");
ws.onmessage = (event) => {
  if (typeof event.data === "string") onJson(JSON.parse(event.data));
  else onBinary(new DataView(event.data), new Uint8Array(event.data));
};

function setConnection(kind, text) {
  state.connected = kind === "open";
  const el = document.getElementById("connection");
  el.className = "state " + kind;
  el.textContent = text;
}

function onJson(m) {
  if (m.op === "serverInfo") {
    state.server = m;
    const md = m.metadata || {};
    document.getElementById("source").textContent =
      `${md.source || ""} · domain ${md.domain_id ?? "?"} · partition ${md.partition || "-"}`;
  } else if (m.op === "advertise") {
    const subscribe = [];
    for (const c of m.channels) {
      let type = null;
      try {
        type = protobuf.Root.fromDescriptor(base64Bytes(c.schema)).lookupType(c.schemaName);
      } catch (e) {
        addStatus(2, `schema of '${c.topic}' unusable: ${e.message}`);
        continue;
      }
      types[c.id] = type;
      if (c.topic === "health") healthStates = type.lookupEnum("State").valuesById;
      state.channels[c.topic] = { id: c.id, schemaName: c.schemaName };
      if (c.topic in CLIENT) enableClientTopic(c.topic, c.schemaName, type);
      if (WANTED.includes(c.topic)) {
        const id = nextSubscription++;
        subscriptions[id] = { topic: c.topic, channel: c.id };
        subscribe.push({ id, channelId: c.id });
      }
    }
    if (subscribe.length) ws.send(JSON.stringify({ op: "subscribe", subscriptions: subscribe }));
  } else if (m.op === "status") {
    addStatus(m.level, m.message);
  }
}

function onBinary(view, bytes) {
  if (view.getUint8(0) !== 1) return;  // message data only
  const sub = subscriptions[view.getUint32(1, true)];
  if (!sub) return;
  let msg;
  try {
    // Decoded messages hold every field (defaults on the prototype); 64-bit
    // integers come as numbers (no Long library is loaded).
    msg = types[sub.channel].decode(bytes.subarray(13));
  } catch (e) {
    state.decodeErrors++;
    return;
  }
  state.counts[sub.topic] = (state.counts[sub.topic] || 0) + 1;
  handlers[sub.topic](msg);
}

function addStatus(level, message) {
  state.statuses.push({ level, message });
  const li = document.createElement("li");
  li.className = ["info", "warning", "error"][level] || "info";
  li.textContent = message;
  document.getElementById("status").prepend(li);
}

// ---------------------------------------------------------------- controls

const BUTTONS = { sim_control: ["pause", "step", "resume", "reset"], options: ["play"],
                  parameters: [...document.querySelectorAll(".set-param")].map((b) => b.id) };

function enableClientTopic(topic, schemaName, type) {
  if (clientTypes[topic]) return;
  clientTypes[topic] = type;
  ws.send(JSON.stringify({ op: "advertise", channels: [
    { id: CLIENT[topic], topic, encoding: "protobuf", schemaName }] }));
  for (const id of BUTTONS[topic]) document.getElementById(id).disabled = false;
}

function publish(topic, fields) {
  const type = clientTypes[topic];
  const payload = type.encode(type.fromObject(fields)).finish();
  const frame = new Uint8Array(5 + payload.length);
  const view = new DataView(frame.buffer);
  view.setUint8(0, 1);
  view.setUint32(1, CLIENT[topic], true);
  frame.set(payload, 5);
  ws.send(frame);
}

function sendSimControl(fields) {
  publish("sim_control", fields);
  state.sent.push(fields);
}

// A runtime parameter for every robot the controller serves. The value goes
// as typed: the controller checks it (a text that is not a number is NaN,
// which it refuses too).
function sendParameter(name) {
  const text = document.getElementById(`value-${name}`).value.trim();
  const value = text === "" ? NaN : Number(text);
  const request_id = requestBase + nextRequest++;
  state.params.requests[request_id] = { name, value, text };
  publish("parameters", { all_robots: true, component: "controller", name, value, request_id,
                          source: "liveview" });
  showReply(`controller.${name} = ${text}: sent, waiting for the controller's reply…`, "");
}

function showReply(text, kind) {
  const el = document.getElementById("param-reply");
  el.textContent = text;
  el.className = "reply " + kind;
}

for (const b of document.querySelectorAll(".set-param")) b.onclick = () => sendParameter(b.dataset.name);
document.getElementById("play").onclick = () => {
  const option = Number(document.getElementById("primitive").value);
  const fields = { robot_id: state.robot ?? 0, option };  // tick 0: at once
  publish("options", fields);
  state.options.sent.push(fields);
};

document.getElementById("pause").onclick = () => sendSimControl({ command: "PAUSE" });
document.getElementById("resume").onclick = () => sendSimControl({ command: "RESUME" });
document.getElementById("reset").onclick = () => sendSimControl({ command: "RESET", robot_id: state.robot ?? 0 });
document.getElementById("step").onclick = () =>
  sendSimControl({ command: "STEP", steps: Number(document.getElementById("steps").value) || 1 });

// ---------------------------------------------------------------- plots

function makePlot(el, title, names) {
  const series = [{ label: "tick" }];
  const palette = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
                   "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#637939"];
  names.forEach((n, i) => series.push({ label: n, stroke: palette[i % palette.length], width: 1.5 }));
  const data = [[], ...names.map(() => [])];
  const width = el.clientWidth || 600;
  const plot = new uPlot({ title, width, height: 240, series, scales: { x: { time: false } } },
                         data, el);
  return { plot, data, dirty: false };
}

const tlePlot = makePlot(document.getElementById("tle"), "", ["TLE", "running mean"]);
let motorPlot = null;

// Bars over an index axis (primitive, episode), redrawn whole.
function makeBars(el, xLabel, names) {
  const palette = ["#3a6ea5", "#ff7f0e", "#2ca02c"];
  const series = [{ label: xLabel }];
  names.forEach((n, i) => series.push({
    label: n, stroke: palette[i], fill: palette[i] + "88", width: 1,
    paths: uPlot.paths.bars({ size: [0.6, 60] }), points: { show: false } }));
  const data = [[], ...names.map(() => [])];
  const plot = new uPlot({ width: el.clientWidth || 600, height: 200, series,
                           scales: { x: { time: false } } }, data, el);
  return { plot, data, dirty: false };
}
const nrmsePlot = makeBars(document.getElementById("nrmse"), "primitive", ["NRMSE"]);
const rewardPlot = makeBars(document.getElementById("reward"), "episode", ["reward", "length (s)"]);

function push(p, x, ys) {
  p.data[0].push(x);
  ys.forEach((y, i) => p.data[i + 1].push(y));
  if (p.data[0].length > MAX_POINTS) p.data.forEach((a) => a.shift());
  p.dirty = true;
}

function redraw() {
  if (tlePlot.dirty) {
    tlePlot.plot.setData(tlePlot.data);
    tlePlot.dirty = false;
    // What the plot holds now (tests compare it with the recording).
    const d = tlePlot.plot.data, n = d[0].length;
    Object.assign(state.tle, { points: n, tick: d[0][n - 1], tle: d[1][n - 1], tleMean: d[2][n - 1] });
  }
  if (motorPlot && motorPlot.dirty) {
    motorPlot.plot.setData(motorPlot.data);
    motorPlot.dirty = false;
    const d = motorPlot.plot.data, n = d[0].length;
    Object.assign(state.motors, { points: n, tick: d[0][n - 1], values: d.slice(1).map((s) => s[n - 1]) });
  }
  for (const [name, p] of [["nrmse", nrmsePlot], ["episodes", rewardPlot]]) {
    if (!p.dirty) continue;
    p.plot.setData(p.data);
    p.dirty = false;
    state.bars[name] = p.plot.data.map((series) => [...series]);  // what the bars show now
  }
  drawScene();
  requestAnimationFrame(redraw);
}

// ---------------------------------------------------------------- 3D view

let scene = null, camera = null, renderer = null, grid = null;
const bodies = {};  // robot -> name -> Object3D
try {
  const el = document.getElementById("scene");
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setSize(el.clientWidth || 600, el.clientHeight || 300);
  el.appendChild(renderer.domElement);
  scene = new THREE.Scene();
  scene.background = new THREE.Color(0xeef2f5);
  camera = new THREE.PerspectiveCamera(45, (el.clientWidth || 600) / (el.clientHeight || 300), 0.01, 100);
  camera.up.set(0, 0, 1);  // direx worlds are z-up
  camera.position.set(1.2, -1.6, 1.0);
  camera.lookAt(0, 0, 0);
  grid = new THREE.GridHelper(4, 16, 0x888888, 0xcccccc);
  grid.rotation.x = Math.PI / 2;
  scene.add(grid);
  scene.add(new THREE.AmbientLight(0xffffff, 0.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.2);
  sun.position.set(2, -3, 5);
  scene.add(sun);
} catch (e) {
  state.view.error = String(e.message || e);
  document.getElementById("scene").textContent = "3D view unavailable: " + state.view.error;
  renderer = null;
}

function bodyMesh(name) {
  let geometry, color = 0x3a6ea5, wire = false;
  if (name === "shell") { geometry = new THREE.SphereGeometry(0.15, 24, 16); wire = true; }
  else if (name === "trunk") { geometry = new THREE.BoxGeometry(0.3, 0.15, 0.05); }
  else if (name.startsWith("mass")) { geometry = new THREE.SphereGeometry(0.03, 12, 8); color = 0xd62728; }
  else { geometry = new THREE.CapsuleGeometry(0.015, 0.08, 4, 8); color = 0x555555; }
  const material = new THREE.MeshStandardMaterial({ color, wireframe: wire });
  return new THREE.Mesh(geometry, material);
}

let poseDirty = false;
function drawScene() {
  if (!renderer || !poseDirty) return;
  poseDirty = false;
  for (const [robot, list] of Object.entries(state.pose.robots)) {
    bodies[robot] ??= {};
    const drawn = [];
    for (const b of list) {
      let mesh = bodies[robot][b.name];
      if (!mesh) {
        mesh = bodies[robot][b.name] = bodyMesh(b.name);
        scene.add(mesh);
      }
      mesh.position.set(b.p.x, b.p.y, b.p.z);
      mesh.quaternion.set(b.q.x, b.q.y, b.q.z, b.q.w);
      drawn.push({ name: b.name, position: mesh.position.toArray(), quaternion: mesh.quaternion.toArray() });
    }
    state.view.robots[robot] = drawn;
  }
  const first = state.view.robots[state.robot ?? 0];
  if (first && first.length) {
    const [x, y, z] = first[0].position;
    camera.position.set(x + 1.2, y - 1.6, z + 1.0);
    camera.lookAt(x, y, z);
    // The floor moves along in whole cells (0.25 m), so it looks fixed.
    grid.position.set(Math.round(x * 4) / 4, Math.round(y * 4) / 4, 0);
  }
  renderer.render(scene, camera);
  state.view.frames = (state.view.frames || 0) + 1;
}

// ---------------------------------------------------------------- topics

function vec(v) { return { x: v?.x ?? 0, y: v?.y ?? 0, z: v?.z ?? 0 }; }

const handlers = {
  sensors(m) {
    if (state.robot === null) state.robot = m.robot_id;
    if (m.robot_id !== state.robot) return;
    state.sensors = { tick: m.tick, simTime: m.sim_time, robot: m.robot_id };
    document.getElementById("simtime").textContent = `t = ${m.sim_time.toFixed(2)} s (tick ${m.tick})`;
  },
  controller_state(m) {
    if (state.robot === null) state.robot = m.robot_id;
    if (m.robot_id !== state.robot) return;
    push(tlePlot, m.tick, [m.tle, m.tle_mean]);
    const p = state.params;
    Object.assign(p, { robot: m.robot_id, tick: m.tick, eps_c: m.eps_c, eps_a: m.eps_a,
                       noise_strength: m.noise_strength });
    paramsDirty = true;
  },
  parameter_replies(m) {
    const asked = state.params.requests[m.request_id];
    if (!asked) return;  // another client's
    const reply = { request_id: m.request_id, robot: m.robot_id, name: m.name, value: m.value,
                    accepted: m.accepted, message: m.message, current: m.current,
                    effective_tick: m.effective_tick, episode: m.episode };
    state.params.replies.push(reply);
    const text = m.accepted
      ? `robot ${m.robot_id}: controller.${m.name} = ${m.current} accepted, ${m.message}`
      : `robot ${m.robot_id}: refused: ${m.message}`;
    showReply(text, m.accepted ? "accepted" : "refused");
    state.params.shown = { text, accepted: m.accepted };
    addStatus(m.accepted ? 0 : 2, text);
  },
  options(m) {
    state.options.seen = { robot: m.robot_id, option: m.option, tick: m.tick };
    document.getElementById("option-echo").textContent =
      `options: robot ${m.robot_id} plays primitive ${m.option}`;
  },
  metrics(m) {
    if (m.name === "primitives") {
      state.primitives = m.value;
      const select = document.getElementById("primitive");
      const chosen = select.value;
      select.replaceChildren();
      for (let k = 0; k < m.value; k++) select.add(new Option(String(k), String(k)));
      select.value = chosen < m.value ? chosen : "0";
    } else if (m.name === "nrmse") {
      const primitive = (Array.isArray(m.labels) ? Object.fromEntries(m.labels.map((e) => [e.key, e.value]))
                                                 : m.labels || {}).primitive;
      if (primitive === undefined || (state.robot !== null && m.robot_id !== state.robot)) return;
      state.nrmse[primitive] = m.value;
      const keys = Object.keys(state.nrmse).map(Number).sort((a, b) => a - b);
      nrmsePlot.data = [keys, keys.map((k) => state.nrmse[k])];
      nrmsePlot.dirty = true;
      document.getElementById("nrmse-info").textContent =
        `(from \`metrics\`: ${keys.length} primitives, training tick ${m.tick})`;
    } else if (m.name === "playing") {
      const labels = Array.isArray(m.labels) ? Object.fromEntries(m.labels.map((e) => [e.key, e.value]))
                                             : m.labels || {};
      state.options.playing = { robot: m.robot_id, option: m.value, tick: m.tick,
                                episode: labels.episode === undefined ? null : Number(labels.episode) };
      document.getElementById("player-echo").textContent = m.value >= 0
        ? `player: robot ${m.robot_id} plays primitive ${m.value} from tick ${m.tick}`
        : `player: robot ${m.robot_id} plays a blend from tick ${m.tick}`;
    } else if (m.name === "reward") {
      state.rewardSeen = true;
    }
  },
  episodes(m) {
    // END carries the episode's return; START its start time, for the length.
    const key = `${m.robot_id}/${m.episode}`;
    episodeStarts[key] ??= null;
    if (m.event === 1) episodeStarts[key] = m.sim_time;
    if (m.event !== 2) return;
    if (state.robot !== null && m.robot_id !== state.robot) return;
    const start = episodeStarts[key] ?? 0;
    if (m.reward !== 0) state.rewardSeen = true;
    state.episodes.push({ robot: m.robot_id, episode: m.episode, reward: m.reward,
                          length_s: m.sim_time - start });
    rewardPlot.data = [state.episodes.map((e) => e.episode), state.episodes.map((e) => e.reward),
                       state.episodes.map((e) => e.length_s)];
    rewardPlot.dirty = true;
    document.getElementById("reward-info").textContent = state.rewardSeen
      ? `(from \`episodes\`: ${state.episodes.length} ended)`
      : `(from \`episodes\`: ${state.episodes.length} ended; no service publishes a reward yet, so it is 0)`;
  },
  motors(m) {
    if (state.robot === null) state.robot = m.robot_id;
    if (m.robot_id !== state.robot) return;
    if (!motorPlot) {
      motorPlot = makePlot(document.getElementById("motors"), "",
                           m.values.map((_, i) => `y${i}`));
    }
    push(motorPlot, m.tick, m.values);
  },
  poses(m) {
    state.pose.tick = m.tick;
    state.pose.robots[m.robot_id] = m.bodies.map((b) => ({
      name: b.name, p: vec(b.p), q: { w: b.q?.w ?? 1, ...vec(b.q) } }));
    document.getElementById("posetick").textContent = `pose of tick ${m.tick}`;
    poseDirty = true;
  },
  health(m) {
    const counters = Array.isArray(m.counters)
      ? Object.fromEntries(m.counters.map((e) => [e.key, e.value])) : (m.counters || {});
    const stateName = healthStates?.[m.state] ?? String(m.state);
    state.health[m.service] = { state: stateName, detail: m.detail, counters, sequence: Number(m.sequence) };
    renderHealth();
  },
};

const episodeStarts = {};
let paramsDirty = false;
function renderParams() {
  if (!paramsDirty) return;
  paramsDirty = false;
  const p = state.params;
  document.getElementById("param-robot").textContent = p.robot;
  document.getElementById("param-tick").textContent = p.tick;
  for (const k of ["eps_c", "eps_a", "noise_strength"]) {
    document.getElementById(`now-${k}`).textContent = p[k] === null ? "-" : String(p[k]);
  }
}
setInterval(renderParams, 100);

function renderHealth() {
  const body = document.querySelector("#health tbody");
  body.replaceChildren();
  for (const [service, h] of Object.entries(state.health).sort()) {
    const tr = document.createElement("tr");
    const counters = Object.entries(h.counters).map(([k, v]) => `${k} ${v}`).join(", ");
    for (const [text, cls] of [[service], [h.state, h.state], [h.detail], [counters]]) {
      const td = document.createElement("td");
      td.textContent = text ?? "";
      if (cls) td.className = cls;
      tr.appendChild(td);
    }
    body.appendChild(tr);
  }
}

requestAnimationFrame(redraw);
