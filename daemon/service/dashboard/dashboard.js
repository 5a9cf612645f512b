// SPDX-License-Identifier: GPL-3.0-or-later
// The classroom dashboard: a panel per robot with its state, its controller (and its control
// surface), live plots (uPlot) of the heading, target and error and of both motor powers, and
// controls for the setpoint, the gains, the controller, start and stop. It polls GET /api/robots five times a second; with a token the
// API answers 401 until the token is given (kept for this tab only).
"use strict";

const kPoints = 300;  // the last 15 s at 20 Hz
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
  const choose = (body) => api(`/api/robots/${robot.name}/controller`, body)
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
    act("set", () => api(`/api/robots/${robot.name}/setpoint`, {target_deg: Number(target.value)})),
    document.createTextNode(" Ge"), ge, document.createTextNode("Gr"), gr, document.createTextNode("Gu"), gu,
    act("set gains", () => api(`/api/robots/${robot.name}/gains`, {ge: Number(ge.value), gr: Number(gr.value), gu: Number(gu.value)})),
    act("start", () => api(`/api/robots/${robot.name}/start`, {})),
    act("stop", () => api(`/api/robots/${robot.name}/stop`, {})),
  ]));
  root.appendChild(error);
  document.getElementById("robots").appendChild(root);
  const series = (label, stroke) => ({label, stroke, width: 1.5, spanGaps: true});
  const opts = (title, s) => ({title, width: 590, height: 170, scales: {x: {time: false}}, series: [{label: "t (s)"}, ...s]});
  const p = {
    root, state, error, mode, controller, surface, controllerKey: "", last: -1, data: [[], [], [], []], power: [[], [], []],
    headingPlot: new uPlot(opts("heading (deg)", [series("heading", "#1f77b4"), series("target", "#555"), series("error", "#d62728")]),
                           [[], [], [], []], heading),
    powerPlot: new uPlot(opts("motor power", [series("A (left)", "#2ca02c"), series("B (right)", "#ff7f0e")]), [[], [], []], powers),
  };
  panels.set(robot.name, p);
  return p;
}

function update(robot) {
  const p = panels.get(robot.name) || makePanel(robot);
  p.state.textContent = robot.state;
  p.state.className = "state " + robot.state;
  p.root.setAttribute("data-state", robot.state);
  if (robot.last_error) p.error.textContent = robot.last_error;
  p.mode.textContent = "mode " + robot.mode + (robot.mode_note ? ": " + robot.mode_note : "");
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
  const t = robot.telemetry;
  if (!t || t.cycle === p.last) return;
  p.last = t.cycle;
  const push = (arrays, values) => arrays.forEach((a, i) => { a.push(values[i]); if (a.length > kPoints) a.shift(); });
  push(p.data, [t.t_s, t.heading_deg, t.target_deg, t.error_deg]);
  push(p.power, [t.t_s, t.power_a, t.power_b]);
  p.headingPlot.setData(p.data);
  p.powerPlot.setData(p.power);
  p.root.setAttribute("data-points", String(p.data[0].length));
}

async function poll() {
  try {
    const robots = await api("/api/robots");
    robots.forEach(update);
    document.getElementById("status").textContent = `${robots.length} robots, ${new Date().toLocaleTimeString()}`;
  } catch (e) {
    document.getElementById("status").textContent = "no answer: " + e.message;
  }
  setTimeout(poll, 200);
}
poll();
