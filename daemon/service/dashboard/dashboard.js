// SPDX-License-Identifier: GPL-3.0-or-later
// The classroom dashboard: an overview table of every robot (sortable, filterable), and a panel
// per robot with its state, its controller (and its control surface), live plots (uPlot) of
// the heading, target and error and of both motor powers, every sample, the trajectory over
// the waypoints for a path robot, and controls for the setpoint, the gains, the controller,
// start and stop. Where the robots come from: with [mqtt] websocket_url (GET /api/config), the
// broker over websockets (mqtt.js), every robot of every daemon; else this daemon's robots,
// their states polled once a second and their samples streamed (SSE). Commands go to the
// daemon that owns the robot: this one by HTTP, another through the broker. With a token the
// API answers 401 until the token is given (kept for this tab only).
"use strict";

const kPoints = 1000;  // every sample: the last 10 s at 100 Hz, 50 s at 20 Hz
const panels = new Map();

function token() { return sessionStorage.getItem("nxtloop-token"); }

async function api(path, body) {
  const headers = {"Content-Type": "application/json"};
  if (token()) headers["Authorization"] = "Bearer " + token();
  const res = await fetch(path, body === undefined ? {headers} : {method: "POST", headers, body: JSON.stringify(body)});
  if (res.status === 401) {
    const t = prompt("This classroom needs its token:");
    if (t) sessionStorage.setItem("nxtloop-token", t);
    throw new Error("unauthorized");
  }
  const json = await res.json();
  if (!res.ok) throw new Error(json.error || res.statusText);
  return json;
}

function el(tag, attrs = {}, children = []) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) k === "text" ? (e.textContent = v) : e.setAttribute(k, v);
  for (const c of children) e.appendChild(c);
  return e;
}

function makePanel(robot) {
  const root = el("section", {class: "robot", "data-name": robot.name, "data-points": "0"});
  const state = el("span", {class: "state"});
  const error = el("div", {class: "error"});
  root.appendChild(el("h2", {}, [document.createTextNode(robot.name + " "), state]));
  root.appendChild(el("div", {class: "brick", text: robot.brick + " - " + robot.experiment}));
  const mode = el("div", {class: "mode", title: "how the loop reaches the brick, and why"});
  root.appendChild(mode);
  // The controller: its name and kind, its surface (nxtloop surface) on demand, and a choice
  // of another: the built-in fuzzy PD, the PID, or a student's .fll / .fis file.
  const controller = el("span", {class: "controller-name"});
  const surface = el("img", {class: "surface", alt: "control surface", hidden: ""});
  const file = el("input", {type: "file", accept: ".fll,.fis", title: "a fuzzy system: FLL or FIS"});
  const controllerError = el("span", {class: "error"});
  const show = el("button", {text: "surface"});
  show.onclick = () => {
    if (surface.hidden) surface.src = panels.get(robot.name).controllerKey;
    surface.hidden = !surface.hidden;
  };
  const choose = (body) => command(robot.name, "controller", body)
    .then(() => { controllerError.textContent = ""; })
    .catch((e) => { controllerError.textContent = e.message; });
  const builtIn = el("button", {text: "fuzzy-pd"});
  builtIn.onclick = () => choose({kind: "fuzzy-pd"});
  const pid = el("button", {text: "pid"});
  pid.onclick = () => choose({kind: "pid"});
  file.onchange = async () => {
    const f = file.files[0];
    if (!f) return;
    const kind = f.name.toLowerCase().endsWith(".fis") ? "fis" : "fll";
    await choose({kind, name: f.name, text: await f.text()});
    file.value = "";
  };
  root.appendChild(el("div", {class: "controller"}, [document.createTextNode("controller "), controller, show,
    builtIn, pid, file, controllerError]));
  root.appendChild(surface);
  const heading = el("div", {class: "plot heading"});
  const powers = el("div", {class: "plot powers"});
  root.appendChild(heading);
  root.appendChild(powers);
  // A path robot's trajectory over its waypoints (the paper's figure 11), every sample.
  const trajectory = el("canvas", {class: "trajectory", width: "590", height: "300", hidden: ""});
  root.appendChild(trajectory);
  const target = el("input", {type: "number", step: "1", value: robot.target_deg, title: "target heading (deg)"});
  const ge = el("input", {type: "number", step: "any", value: robot.gains.ge, title: "Ge"});
  const gr = el("input", {type: "number", step: "any", value: robot.gains.gr, title: "Gr"});
  const gu = el("input", {type: "number", step: "any", value: robot.gains.gu, title: "Gu"});
  const act = (label, f) => {
    const b = el("button", {text: label});
    b.onclick = async () => {
      try { await f(); error.textContent = ""; } catch (e) { error.textContent = e.message; }
    };
    return b;
  };
  root.appendChild(el("div", {class: "controls"}, [
    document.createTextNode("target"), target,
    act("set", () => command(robot.name, "setpoint", {target_deg: Number(target.value)})),
    document.createTextNode(" Ge"), ge, document.createTextNode("Gr"), gr, document.createTextNode("Gu"), gu,
    act("set gains", () => command(robot.name, "gains", {ge: Number(ge.value), gr: Number(gr.value), gu: Number(gu.value)})),
    act("start", () => command(robot.name, "start", {})),
    act("stop", () => command(robot.name, "stop", {})),
  ]));
  root.appendChild(error);
  document.getElementById("robots").appendChild(root);
  const series = (label, stroke) => ({label, stroke, width: 1.5, spanGaps: true});
  const opts = (title, s) => ({title, width: 590, height: 170, scales: {x: {time: false}}, series: [{label: "t (s)"}, ...s]});
  const p = {
    root, state, error, mode, controller, surface, show, trajectory, controllerKey: "", last: -1, gaps: 0,
    path: [], waypoints: [], drawPending: false, lastUnix: -Infinity, data: [[], [], [], []], power: [[], [], []],
    headingPlot: new uPlot(opts("heading (deg)", [series("heading", "#1f77b4"), series("target", "#555"), series("error", "#d62728")]),
                           [[], [], [], []], heading),
    powerPlot: new uPlot(opts("motor power", [series("A (left)", "#2ca02c"), series("B (right)", "#ff7f0e")]), [[], [], []], powers),
  };
  panels.set(robot.name, p);
  return p;
}

function update(robot) {
  const p = panels.get(robot.name) || makePanel(robot);
  p.robot = robot;
  p.state.textContent = robot.state;
  p.state.className = "state " + robot.state;
  p.root.setAttribute("data-state", robot.state);
  p.root.setAttribute("data-daemon", robot.daemon || "");
  if (robot.last_error) p.error.textContent = robot.last_error;
  p.mode.textContent = "mode " + robot.mode + (robot.mode_note ? ": " + robot.mode_note : "");
  p.waypoints = robot.experiment === "path" ? robot.waypoints : [];
  p.trajectory.hidden = robot.experiment !== "path";
  // Another daemon's robot: its surface is drawn by that daemon, not this one.
  p.show.hidden = !own(robot);
  if (robot.controller) {
    // The surface's address changes with anything the surface depends on (the file's text too).
    const key = robot.controller.surface;
    if (key !== p.controllerKey) {
      p.controllerKey = key;
      p.controller.textContent = robot.controller.description;
      p.root.setAttribute("data-controller", robot.controller.name);
      p.root.setAttribute("data-controller-kind", robot.controller.kind);
      if (!p.surface.hidden) p.surface.src = key;
    }
  }
  overview.set(robot.name, robot);
  scheduleTable();
}

// One sample (an SSE event, an MQTT telemetry message): every one is plotted.
function sample(name, t) {
  const p = panels.get(name);
  if (!p) return;
  // A sample seen already (a stream that reconnected starts with the robot's recent ones).
  if (t.unix_s !== undefined && t.unix_s <= p.lastUnix) return;
  p.lastUnix = t.unix_s === undefined ? p.lastUnix : t.unix_s;
  if (p.last >= 0 && t.cycle < p.last) {  // a new run (a setpoint, gains, a controller): new plots
    p.data.forEach((a) => (a.length = 0));
    p.power.forEach((a) => (a.length = 0));
    p.path = [];
    p.last = -1;
  }
  if (p.last >= 0 && t.cycle > p.last + 1) p.gaps += t.cycle - p.last - 1;
  p.last = t.cycle;
  const push = (arrays, values) => arrays.forEach((a, i) => { a.push(values[i]); if (a.length > kPoints) a.shift(); });
  push(p.data, [t.t_s, t.heading_deg, t.target_deg, t.error_deg]);
  push(p.power, [t.t_s, t.power_a, t.power_b]);
  if (t.x_m !== null && t.x_m !== undefined) {
    p.path.push([t.x_m, t.y_m]);
    if (p.path.length > 20000) p.path.shift();
  }
  p.root.setAttribute("data-points", String(p.data[0].length));
  p.root.setAttribute("data-gaps", String(p.gaps));
  p.root.setAttribute("data-path-points", String(p.path.length));
  if (p.robot) p.robot.telemetry = t;
  if (!p.drawPending) {
    p.drawPending = true;
    requestAnimationFrame(() => {
      p.drawPending = false;
      p.headingPlot.setData(p.data);
      p.powerPlot.setData(p.power);
      if (!p.trajectory.hidden) drawTrajectory(p);
    });
  }
  scheduleTable();
}

function drawTrajectory(p) {
  const c = p.trajectory, g = c.getContext("2d");
  const points = p.path.concat(p.waypoints.map((w) => [w[0], w[1]]), [[0, 0]]);
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (const [x, y] of points) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
  const span = Math.max(x1 - x0, y1 - y0, 0.1) * 1.1, pad = 20;
  const scale = Math.min(c.width - 2 * pad, c.height - 2 * pad) / span;
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const X = (x) => c.width / 2 + (x - cx) * scale, Y = (y) => c.height / 2 - (y - cy) * scale;
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = "#999"; g.setLineDash([4, 4]); g.beginPath(); g.moveTo(X(0), Y(0));
  for (const w of p.waypoints) g.lineTo(X(w[0]), Y(w[1]));
  g.stroke(); g.setLineDash([]);
  g.fillStyle = "#222";
  for (const w of p.waypoints) g.fillRect(X(w[0]) - 4, Y(w[1]) - 4, 8, 8);
  g.strokeStyle = "#1f77b4"; g.lineWidth = 2; g.beginPath();
  p.path.forEach(([x, y], i) => (i ? g.lineTo(X(x), Y(y)) : g.moveTo(X(x), Y(y))));
  g.stroke(); g.lineWidth = 1;
  g.fillStyle = "#555"; g.fillText(`x-y (m), ${p.path.length} samples`, 6, 12);
}

// The class overview: robot, daemon, link, state, error, rate, replies a cycle, battery, last error.
const overview = new Map();
let tablePending = false, sortKey = "robot", sortUp = true;
const columns = [
  ["robot", (r) => r.name], ["daemon", (r) => r.daemon || "this one"], ["link", (r) => r.brick + " " + r.mode],
  ["state", (r) => r.state], ["error (deg)", (r) => (r.telemetry && r.telemetry.error_deg !== null ? r.telemetry.error_deg : "")],
  ["rate (Hz)", (r) => r.rate_hz], ["replies a cycle", (r) => (r.telemetry ? r.telemetry.replies : "")],
  ["battery", (r) => (r.battery_mv ? (r.battery_mv / 1000).toFixed(2) + " V" : "")],
  ["last error", (r) => r.last_error || ""]];
function scheduleTable() {
  if (tablePending) return;
  tablePending = true;
  setTimeout(() => { tablePending = false; drawTable(); }, 250);
}
function drawTable() {
  const filter = document.getElementById("filter").value.toLowerCase();
  const table = document.getElementById("overview");
  const head = el("tr", {}, columns.map(([name]) => {
    const th = el("th", {text: name + (name === sortKey ? (sortUp ? " \u25b2" : " \u25bc") : "")});
    th.onclick = () => { sortUp = sortKey === name ? !sortUp : true; sortKey = name; drawTable(); };
    return th;
  }));
  const get = columns.find(([name]) => name === sortKey)[1];
  const rows = [...overview.values()]
    .filter((r) => !filter || columns.some(([, f]) => String(f(r)).toLowerCase().includes(filter)))
    .sort((a, b) => {
      const x = get(a), y = get(b);
      const c = typeof x === "number" && typeof y === "number" ? x - y : String(x).localeCompare(String(y));
      return sortUp ? c : -c;
    });
  table.replaceChildren(head, ...rows.map((r) => el("tr", {"data-robot": r.name}, columns.map(([name, f]) => {
    const v = f(r);
    return el("td", {text: typeof v === "number" && name !== "replies a cycle" ? v.toFixed(1) : String(v)});
  }))));
  table.setAttribute("data-rows", String(rows.length));
}

// Where the robots come from, and where their commands go.
let broker = null, site = "", thisDaemon = "";
const pending = new Map();
let nextId = 1;
function own(robot) { return !broker || !robot.daemon || robot.daemon === thisDaemon; }

async function command(name, verb, body) {
  const p = panels.get(name);
  if (!broker || own(p.robot)) return api(`/api/robots/${name}/${verb}`, body);
  // Not queued while the broker is away: a command that timed out must not run later.
  if (!broker.connected) throw new Error("the broker is away: not sent");
  const id = `dash-${nextId++}`;
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => {
      pending.delete(id);
      reject(new Error("no reply from the robot's daemon (offline, or the broker refused this account the command)"));
    }, 5000);
    pending.set(id, (reply) => { clearTimeout(timer); reply.ok ? resolve(reply) : reject(new Error(reply.error)); });
    broker.publish(`nxtloop/${site}/${name}/cmd/${verb}`, JSON.stringify({...body, id}), {qos: 1});
  });
}

// A daemon that went offline (its last will, or its stop): its robots' states are old.
const offlineDaemons = new Set();
function markDaemon(daemon, online) {
  online ? offlineDaemons.delete(daemon) : offlineDaemons.add(daemon);
  for (const [name, r] of overview) {
    if (r.daemon !== daemon) continue;
    const p = panels.get(name);
    if (!online) r.state = "offline";
    if (p) { p.state.textContent = r.state; p.state.className = "state " + r.state; p.root.setAttribute("data-state", r.state); }
  }
  scheduleTable();
}

function fromBroker(config) {
  site = config.site;
  thisDaemon = config.daemon;
  // A broker with accounts: asked once a tab (sessionStorage), as the token is.
  const account = JSON.parse(sessionStorage.getItem("nxtloop-broker") || "null");
  broker = mqtt.connect(config.websocket_url, {reconnectPeriod: 1000, ...(account || {})});
  const status = document.getElementById("status");
  broker.on("connect", () => {
    status.textContent = `broker ${config.websocket_url}, site ${site}`;
    broker.subscribe([`nxtloop/${site}/+/state`, `nxtloop/${site}/+/telemetry`, `nxtloop/${site}/+/reply`,
                      `nxtloop/${site}/daemon/+`], {qos: 0});
  });
  broker.on("error", (e) => {
    status.textContent = "broker: " + e.message;
    if (/auth|Not authorized|Bad user/i.test(e.message)) {
      const username = prompt("The broker needs an account (user name):");
      if (username) {
        sessionStorage.setItem("nxtloop-broker", JSON.stringify({username, password: prompt("Password:") || ""}));
        location.reload();
      }
    }
  });
  broker.on("offline", () => { status.textContent = "broker away: reconnecting"; });
  broker.on("message", (topic, payload) => {
    const [, , name, leaf] = topic.split("/");
    const text = payload.toString();
    if (name === "daemon") return markDaemon(leaf, text === "online");
    let body;
    try { body = JSON.parse(text); } catch (e) { return; }
    if (leaf === "state") {
      if (body.daemon && offlineDaemons.has(body.daemon)) body.state = "offline";
      update(body);
    } else if (leaf === "telemetry") sample(name, body);
    else if (leaf === "reply" && body.id && pending.has(body.id)) { pending.get(body.id)(body); pending.delete(body.id); }
  });
}

// Every robot's samples on one stream (GET /api/telemetry), read with fetch so that the token
// goes in its header; read again after a second if it ends.
async function stream() {
  const headers = token() ? {Authorization: "Bearer " + token()} : {};
  try {
    const res = await fetch("/api/telemetry", {headers});
    if (!res.ok) throw new Error(res.statusText);
    const reader = res.body.getReader();
    const decoder = new TextDecoder();
    let buffer = "";
    for (;;) {
      const {value, done} = await reader.read();
      if (done) break;
      buffer += decoder.decode(value, {stream: true});
      let at;
      while ((at = buffer.indexOf("\n\n")) >= 0) {
        const event = buffer.slice(0, at);
        buffer = buffer.slice(at + 2);
        if (event.startsWith("data: ")) {
          const t = JSON.parse(event.slice(6));
          sample(t.robot, t);
        }
      }
    }
  } catch (e) {
    document.getElementById("status").textContent = "telemetry: " + e.message;
  }
  setTimeout(stream, 1000);
}

function fromThisDaemon() {
  let streaming = false;
  const poll = async () => {
    try {
      const robots = await api("/api/robots");
      robots.forEach(update);
      if (!streaming) { streaming = true; stream(); }
      document.getElementById("status").textContent = `${robots.length} robots, ${new Date().toLocaleTimeString()}`;
    } catch (e) {
      document.getElementById("status").textContent = "no answer: " + e.message;
    }
    setTimeout(poll, 1000);
  };
  poll();
}

document.getElementById("filter").oninput = drawTable;
api("/api/config").then((config) => {
  if (config.mqtt && config.mqtt.websocket_url && typeof mqtt !== "undefined") fromBroker(config.mqtt);
  else fromThisDaemon();
}).catch(() => fromThisDaemon());
