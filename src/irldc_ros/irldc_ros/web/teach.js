// The IRLDC teaching page: one websocket to teach_web; everything drawn from what it sends.
// window.teach holds the page's state (read by the browser tests and the benchmark).
"use strict";

const teach = window.teach = {
  config: null, mode: null, state: null, decision: null, estimate: null, progress: null, pose: null,
  connected: false, frames: 0, frameTimes: [], frameSize: null, mapDraws: 0, errors: [], clicks: [],
  critiqued: {}, requests: {}, budget: false, ws: null,
  shownAt: 0, window: null, notice: null, notices: [], listening: null, ended: null, events: [],
  awaiting: {}, answers: [], refused: {},
};
// teach.shownAt: performance.now() when the shown decision appeared (an answer names it, or the one
// before when it appeared less than a reaction time earlier: teach_web applies irldc_core.teaching);
// teach.window: {step, closes} of the decision counting down (the learner's irldc/learner_events);
// teach.notice: the word shown to the person {text, scope, step, at}; it clears when it no longer applies.
// teach.requests: the shown decision's step → whether it asks for a critique (budget mode). No entry:
// without budget mode (teach.budget false) it asks; in budget mode its request has not arrived yet,
// and it waits (irldc_ros.messages.decision_asks).

const FEATURE_COLOURS = {
  ground: "#d7ccc8", puddle: "#64b5f6", grass: "#81c784", obstacle: "#546e7a", goal: "#ffd54f",
  white: "#fafafa", green: "#66bb6a", blue: "#42a5f5", gray: "#78909c", red: "#ef5350",
};
const PALETTE = ["#a1887f", "#4fc3f7", "#aed581", "#90a4ae", "#ffb74d", "#ba68c8", "#4db6ac"];
const $ = (id) => document.getElementById(id);

function featureColour(name) {
  if (FEATURE_COLOURS[name]) return FEATURE_COLOURS[name];
  const i = teach.config.features.indexOf(name);
  return PALETTE[(i < 0 ? 0 : i) % PALETTE.length];
}

// ------------------------------------------------------------------ the link
function connect() {
  const token = new URLSearchParams(location.search).get("token");
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" +
              (token ? "?token=" + encodeURIComponent(token) : "");
  const ws = new WebSocket(url);
  ws.binaryType = "blob";
  teach.ws = ws;
  ws.onopen = () => { teach.connected = true; link(true); };
  ws.onclose = () => { teach.connected = false; link(false); setTimeout(connect, teach.ended ? 5000 : 1000); };
  ws.onmessage = (event) => {
    if (typeof event.data === "string") receive(JSON.parse(event.data));
    else frame(event.data);
  };
}

function link(up) {
  const el = $("link");
  el.className = "link " + (up ? "up" : "down");
  el.textContent = up ? (teach.listening === false ? "connected — no learner is listening" : "connected")
                 : teach.ended ? "session ended" + (teach.ended.results ? ` — results in ${teach.ended.results}` : "")
                 : "not connected (retrying)";
}

const ENDED_REFUSAL = "the session has ended: nothing was sent";

// a mode button or key: sent, or after the session's end said in words
function sendMode(mode) {
  if (teach.ended) notify(ENDED_REFUSAL, "mode");
  else send({type: "mode", mode});
}

function send(obj) {
  if (teach.ws && teach.ws.readyState === WebSocket.OPEN) teach.ws.send(JSON.stringify(obj));
}

function receive(msg) {
  switch (msg.type) {
    case "config": setup(msg); break;
    case "mode": modeChanged(msg.mode); break;
    case "state": teach.state = msg; clearNotice("action"); drawWorld(); drawMap(false); showWhere(); break;
    case "decision": decided(msg); showDecision(); drawWorld(); break;
    case "request": requested(msg); break;
    case "critiqued": critiqued(msg); break;
    case "demonstrated": clearNotice("action"); break;
    case "refused": notify(msg.words, msg.reason === "wrong_mode" ? "mode" : "decision"); break;
    case "notice": notify(msg.text, msg.scope || "decision"); break;
    case "event": learnerEvent(msg); break;
    case "learner": learnerHeard(msg.listening); break;
    case "ended": teach.ended = msg; notify("session ended" + (msg.results ? ` — results in ${msg.results}` : ""),
                                           "ended"); showMode(); break;
    case "estimate": teach.estimate = msg; drawMap(true); break;
    case "progress": teach.progress = msg; drawCurve(); break;
    case "pose": teach.pose = msg; showWhere(); break;
    case "error": teach.errors.push(msg.text); notify(msg.text, "decision"); break;
  }
}

// ------------------------------------------------------------------ controls
function setup(config) {
  teach.config = config;
  $("domain").textContent = `— ${config.domain} (${config.kind})`;
  const modes = $("modes");
  modes.replaceChildren();
  const modeKey = {};
  for (const [key, k] of Object.entries(config.keys)) if (k.type === "mode") modeKey[k.mode] = key;
  for (const mode of config.modes) {
    const b = document.createElement("button");
    b.id = "mode-" + mode;
    b.dataset.mode = mode;
    b.append(mode + " ");
    const kbd = document.createElement("kbd");
    kbd.textContent = modeKey[mode] === " " ? "space" : (modeKey[mode] || "");
    b.append(kbd);
    b.onclick = () => sendMode(mode);
    modes.append(b);
  }
  const actions = $("actions");
  actions.replaceChildren();
  const keysOf = {};
  for (const [key, k] of Object.entries(config.keys)) {
    if (k.type === "action") (keysOf[k.action] = keysOf[k.action] || []).push(ARROWS[key] || key);
  }
  config.actions.forEach((name, a) => {
    const b = document.createElement("button");
    b.id = "action-" + a;
    b.className = "action";
    b.append(name + " ");
    const kbd = document.createElement("kbd");
    kbd.textContent = (keysOf[a] || []).join(" ");
    b.append(kbd);
    b.onclick = () => demonstrate(a);
    actions.append(b);
  });
  $("hint").textContent = "In demonstrate mode the buttons or keys move the robot; in learn mode say " +
                          "Good (g) or Bad (b) about each decision (in budget mode, each one that asks).";
  $("good").onclick = (e) => critique("good", e);
  $("bad").onclick = (e) => critique("bad", e);
  setInterval(countDown, 200);
  if (config.camera) {
    $("world-title").textContent = "Overhead camera";
  } else if (config.kind === "highway") {
    $("world-title").textContent = "The road";
    $("map-title").textContent = "What it has learned (θ per feature)";
    $("map-hint").textContent = "Learned reward weight θ of each feature of the road (red below zero, green above) " +
                                "and the move the learned policy prefers where the car is now.";
  } else {
    $("world-title").textContent = "The world";
  }
  $("curve").dataset.label = config.curve;
  showMode(); drawWorld(); drawMap(false); drawCurve();
}

const ARROWS = {ArrowUp: "↑", ArrowDown: "↓", ArrowLeft: "←", ArrowRight: "→"};

// teach_web keeps the requests (irldc_ros.messages) and says with each decision whether it asks;
// the page holds only the shown decision's answer, and a request that comes after its decision.
function decided(msg) {
  if (teach.decision && msg.step < teach.decision.step) { teach.critiqued = {}; teach.refused = {}; }  // restarted
  teach.previous = teach.decision && msg.step > teach.decision.step ? teach.decision.step : undefined;
  teach.decision = msg;
  teach.shownAt = performance.now();
  if (teach.notice && teach.notice.scope === "decision" && teach.notice.step !== undefined &&
      teach.notice.step < msg.step - 1) clearNotice("decision");
  teach.budget = msg.budget;
  teach.requests = msg.asking === null || msg.asking === undefined ? {} : {[msg.step]: msg.asking};
}

function requested(msg) {
  teach.budget = msg.budget;
  if (teach.decision && msg.step === teach.decision.step) teach.requests[msg.step] = msg.asking;
  showDecision();
}

// whether a decision takes a critique: without budget mode every one; in budget mode only one whose
// request said it asks (teach_web refuses the others: not_requested, request_pending)
function asks(step) {
  const said = teach.requests[step];
  return said === true || (said === undefined && !teach.budget);
}

// why an input does nothing now, in words (the same words teach_web and the learner use), or null
function refusal(type) {
  const words = teach.config.refusals[type] || {};
  const mode = teach.mode || "pause";
  if (teach.ended) return ENDED_REFUSAL;
  if (words[mode]) return words[mode];
  if (teach.listening === false) return "no learner is listening: nothing was sent";
  if (type !== "critique") return null;
  const d = teach.decision;
  if (!d) return "no decision to critique yet";
  if (!asks(d.step)) return `step ${d.step} did not ask for a critique (acting on)`;
  return null;
}

function critique(word, event) {
  const d = teach.decision;
  const t = event.timeStamp || performance.now();          // when the answer began (click or key down)
  const why = refusal("critique");
  if (why) { notify(why, "mode"); return; }
  const shown = t - teach.shownAt;
  // the step the person was answering: this decision, or the one before if it had only just appeared
  const meant = shown < teach.config.reaction_ms && teach.previous !== undefined ? teach.previous : d.step;
  if (teach.critiqued[meant] !== undefined) { notify(`step ${meant} already has your answer`, "decision", meant); return; }
  teach.clicks.push({step: d.step, meant, value: word, t: performance.timeOrigin + t, shown_ms: shown});
  teach.awaiting[meant] = {value: word, sent: performance.now()};
  send({type: "critique", value: word, step: d.step, shown_ms: Math.max(0, shown)});
}

// the person's last answers and what became of them, newest first; it stays when the decision is replaced
function answered(step, value, outcome) {
  teach.answers = [{step, value, outcome}].concat(teach.answers.filter((a) => a.step !== step)).slice(0, 3);
  $("answers").textContent = teach.answers.length === 0 ? "" : "your answers: " + teach.answers.map((a) =>
    `step ${a.step} ${a.value > 0 || a.value === "good" ? "good" : "bad"} — ${a.outcome}`).join(" · ");
}

function modeChanged(mode) {
  const before = teach.mode;
  teach.mode = mode;
  clearNotice("mode");
  // a decision shown before the mode changed is over (leaving learn ends its window; on entering learn the
  // robot decides anew): nothing to answer until the next one
  if (before !== mode && teach.decision) { teach.decision = null; teach.window = null; showStale(); }
  showMode();
}

function learnerHeard(listening) {
  teach.listening = listening;
  if (!listening && teach.decision) { teach.decision = null; teach.window = null; showStale(); }
  link(teach.connected);
  showMode();
}

function showStale() {
  $("decision").textContent = teach.listening === false ? "no learner is listening"
                            : teach.mode === "learn" ? "waiting for the robot's next decision…" : "—";
  $("verdict").textContent = "";
  $("asking").textContent = "";
}

function demonstrate(action) {
  const why = refusal("action");
  if (why) { notify(why, "mode"); return; }
  send({type: "action", action});
}

document.addEventListener("keydown", (event) => {
  if (!teach.config || event.ctrlKey || event.metaKey || event.altKey) return;
  // Shift or Caps Lock: G is g (the keys are lower case)
  const k = teach.config.keys[event.key] || (event.key.length === 1 && teach.config.keys[event.key.toLowerCase()]);
  if (!k) {
    if (event.key.length === 1 && event.key !== "\t") {
      notify(`the key ${JSON.stringify(event.key)} does nothing here: g good, b bad, 1 demonstrate, 2 learn, ` +
             "space pause, s satisfied", "mode");
    }
    return;
  }
  event.preventDefault();
  if (event.repeat) return;                    // a held key is one press
  if (k.type === "critique") critique(k.value, event);
  else if (k.type === "action") demonstrate(k.action);
  else if (k.type === "mode") sendMode(k.mode);
});

function critiqued(msg) {
  teach.critiqued[msg.step] = msg.value;
  if (teach.awaiting[msg.step]) answered(msg.step, msg.value, "sent");
  const d = teach.decision;
  if (d && msg.step !== d.step) notify(`your ${msg.value > 0 ? "good" : "bad"} went to step ${msg.step}, ` +
                                        "the decision you were answering", "decision", msg.step);
  showDecision();
}

// the learner's word: a decision's window, its verdict on an answer or a move, an episode's end, a slip
function learnerEvent(e) {
  teach.events.push(e);
  if (teach.events.length > 200) teach.events.shift();
  if (e.event === "window") {
    teach.window = {step: e.step, closes: performance.now() + 1000 * e.window};
    countDown();
  } else if (e.event === "verdict") {
    const mine = e.input === "critique" && teach.awaiting[e.step] !== undefined;
    if (mine) delete teach.awaiting[e.step];
    if (e.reason !== "accepted") {
      notify(e.words, e.input === "action" ? "action" : "decision", e.step);
      if (mine) { answered(e.step, e.value, "not taken: " + e.words); teach.refused[e.step] = e.words; showDecision(); }
    } else if (e.input === "critique") {
      teach.critiqued[e.step] = e.value; teach.taken = e.step;
      if (mine) answered(e.step, e.value, "taken");
      showDecision();
    }
  } else if (e.event === "waiting") {
    if (!teach.decision) $("decision").textContent = e.words;
    notify(e.words, "mode");
  } else if (e.event === "episode") {
    notify(e.why === "goal" ? "episode over: the robot reached the goal and starts again"
                            : `episode over after ${e.steps} steps: the robot starts again`, "decision", e.step);
  } else if (e.event === "slip") {
    notify(e.words, "decision", e.step);
  }
}

function countDown() {
  const w = teach.window, el = $("countdown");
  if (!el) return;
  const d = teach.decision;
  for (const [step, a] of Object.entries(teach.awaiting)) {       // an answer the learner never spoke of
    if (performance.now() - a.sent > 2000) {
      delete teach.awaiting[step];
      answered(Number(step), a.value, "no word from the learner: not taken?");
      notify(`no word from the learner about step ${step}: it may not have been taken`, "decision", Number(step));
    }
  }
  if (!w || !d || w.step !== d.step || teach.mode !== "learn" || teach.listening === false) {
    el.textContent = ""; el.className = ""; return;
  }
  const left = (w.closes - performance.now()) / 1000;
  if (teach.critiqued[w.step] !== undefined) { el.textContent = ""; el.className = ""; }
  else if (left > 0) { el.textContent = `${Math.ceil(left)} s left to answer step ${w.step}`; el.className = left < 1.5 ? "soon" : ""; }
  else { el.textContent = `time is up for step ${w.step}`; el.className = "over"; }
}

// one word at a time, where the person looks (under the buttons); scope says when it stops applying:
// "mode" at the next mode change, "action" when the robot's state or a move comes, "decision" two
// decisions on (or 8 s), "ended" never
function notify(text, scope, step) {
  teach.notice = {text, scope, step: step === undefined && teach.decision ? teach.decision.step : step,
                  at: performance.now()};
  teach.notices.push(text);
  $("notice").textContent = text;
  $("notice").className = "notice " + scope;
}

function clearNotice(scope) {
  const n = teach.notice;
  if (!n || (scope && n.scope !== scope) || n.scope === "ended") return;
  teach.notice = null;
  $("notice").textContent = "";
}
setInterval(() => {
  const n = teach.notice;
  if (n && n.scope !== "ended" && performance.now() - n.at > 8000) clearNotice();
}, 500);

// what to do next, for the mode the robot is in
const NEXT = {
  null: "Press 1 (demonstrate) to show the robot your way, or 2 (learn) to let it try and judge it.",
  pause: "Paused. Press 1 (demonstrate) to show the robot your way, or 2 (learn) to let it try and judge it.",
  demonstrate: "Demonstrate: move the robot with the buttons, the arrow keys or i , j l k. Press 2 (learn) when done.",
  learn: "Learn: say Good (g) or Bad (b) about each decision before its countdown ends.",
  satisfied: "You said you are satisfied: the session saves its results. Press 2 to teach on.",
};

// after the session: nothing more is taught on this page
const ENDED = () => "The session has ended" + (teach.ended.results ? `; its results are in ${teach.ended.results}` : "") +
                    ". Start a new session to teach on.";

function showMode() {
  for (const b of document.querySelectorAll("#modes button")) b.classList.toggle("on", b.dataset.mode === teach.mode);
  for (const b of document.querySelectorAll("button.action")) b.disabled = refusal("action") !== null;
  $("next").textContent = teach.ended ? ENDED() : NEXT[teach.mode] || NEXT.null;
  showDecision();
}

function showDecision() {
  const d = teach.decision;
  const verdict = $("verdict");
  if (!d) { $("good").disabled = $("bad").disabled = true; return; }
  const given = teach.critiqued[d.step];
  $("decision").textContent = `step ${d.step}: ${d.words}`;
  const said = teach.requests[d.step];
  const asking = $("asking");
  asking.className = "asking" + (said === true ? " yes" : said === false ? " no" : teach.budget ? " no" : "");
  asking.textContent = said === true ? "asking: Good / Bad" : said === false ? "not asking — acting on"
                     : teach.budget ? "waiting for the learner: asking or not" : "";
  const open = given === undefined && refusal("critique") === null;
  $("good").disabled = !open;
  $("bad").disabled = !open;
  verdict.className = given === 1 ? "good" : given === -1 ? "bad" : "";
  const taken = teach.taken === d.step ? " (taken)" : "";
  verdict.textContent = teach.refused[d.step] ? "not taken: " + teach.refused[d.step]
                      : given === 1 ? "you said: good" + taken : given === -1 ? "you said: bad" + taken : "";
}

function showWhere() {
  const s = teach.state, p = teach.pose, parts = [];
  if (s) parts.push(`robot at ${s.words}`);
  if (p) parts.push(`tracked pose (${p.x.toFixed(3)}, ${p.y.toFixed(3)}) m, ` +
                    `${Math.round(p.yaw * 180 / Math.PI) || 0}°`);
  $("where").textContent = parts.join(" — ");
}

// ------------------------------------------------------------------ the world
function frame(blob) {
  createImageBitmap(blob).then((bitmap) => {
    const canvas = $("world");
    if (canvas.width !== bitmap.width || canvas.height !== bitmap.height) {
      canvas.width = bitmap.width; canvas.height = bitmap.height;
    }
    canvas.getContext("2d").drawImage(bitmap, 0, 0);
    teach.frameSize = [bitmap.width, bitmap.height];
    bitmap.close();
    teach.frames += 1;
    teach.frameTimes.push(performance.now());
    if (teach.frameTimes.length > 300) teach.frameTimes.shift();
  });
}

function drawWorld() {
  const c = teach.config;
  if (!c || c.camera) {
    if (c && teach.frames === 0) message($("world"), "waiting for the overhead camera…");
    return;
  }
  if (c.kind === "highway") drawRoad(); else drawGrid();
}

function message(canvas, text) {
  const g = canvas.getContext("2d");
  g.fillStyle = "#eceff1"; g.fillRect(0, 0, canvas.width, canvas.height);
  g.fillStyle = "#555"; g.font = "16px sans-serif"; g.textAlign = "center";
  g.fillText(text, canvas.width / 2, canvas.height / 2);
}

function cellGeometry(canvas, c) {
  const size = Math.min(canvas.width / c.cols, canvas.height / c.rows);
  // the printed map's order: row rows-1 at the top
  return {size, x: (col) => col * size, y: (row) => (c.rows - 1 - row) * size};
}

function drawGrid() {
  const c = teach.config, canvas = $("world"), g = canvas.getContext("2d");
  canvas.width = 640; canvas.height = Math.round(640 * c.rows / c.cols);
  const geo = cellGeometry(canvas, c);
  for (let r = 0; r < c.rows; r++) for (let col = 0; col < c.cols; col++) {
    g.fillStyle = featureColour(c.cells[r][col]);
    g.fillRect(geo.x(col), geo.y(r), geo.size, geo.size);
    g.strokeStyle = "#0003"; g.strokeRect(geo.x(col), geo.y(r), geo.size, geo.size);
  }
  const d = teach.decision, s = teach.state;
  const at = s ? s.view : d ? d.view : null;
  if (at) robot(g, geo, at, "#263238");
  if (d && (!s || s.state === d.state)) arrowFor(g, geo, d.view, d.action, "#d32f2f");
}

function robot(g, geo, v, colour) {
  const cx = geo.x(v.col) + geo.size / 2, cy = geo.y(v.row) + geo.size / 2;
  g.fillStyle = colour; g.beginPath(); g.arc(cx, cy, geo.size * 0.28, 0, 2 * Math.PI); g.fill();
  if (v.heading !== undefined) {
    const a = v.heading * Math.PI / 2;
    g.strokeStyle = "#fff"; g.lineWidth = 3; g.beginPath(); g.moveTo(cx, cy);
    g.lineTo(cx + Math.cos(a) * geo.size * 0.28, cy - Math.sin(a) * geo.size * 0.28); g.stroke();
    g.lineWidth = 1;
  }
}

function arrowFor(g, geo, v, action, colour) {
  // grid: up, down, left, right, stay in screen directions; the arena's decision is shown in words
  const dirs = {0: [0, -1], 1: [0, 1], 2: [-1, 0], 3: [1, 0]};
  if (teach.config.kind !== "grid") return;
  const cx = geo.x(v.col) + geo.size / 2, cy = geo.y(v.row) + geo.size / 2;
  if (!(action in dirs)) {                       // stay: a ring around the robot
    g.strokeStyle = colour; g.lineWidth = 3; g.beginPath(); g.arc(cx, cy, geo.size * 0.4, 0, 2 * Math.PI); g.stroke();
    g.lineWidth = 1;
    return;
  }
  const [dx, dy] = dirs[action];
  arrow(g, cx, cy, cx + dx * geo.size * 0.8, cy + dy * geo.size * 0.8, colour, 3);
}

function arrow(g, x0, y0, x1, y1, colour, width) {
  const a = Math.atan2(y1 - y0, x1 - x0), h = 4 + 2 * width;
  g.strokeStyle = g.fillStyle = colour; g.lineWidth = width;
  g.beginPath(); g.moveTo(x0, y0); g.lineTo(x1, y1); g.stroke();
  g.beginPath(); g.moveTo(x1, y1);
  g.lineTo(x1 - h * Math.cos(a - 0.4), y1 - h * Math.sin(a - 0.4));
  g.lineTo(x1 - h * Math.cos(a + 0.4), y1 - h * Math.sin(a + 0.4)); g.fill();
  g.lineWidth = 1;
}

function drawRoad() {
  const c = teach.config, canvas = $("world"), g = canvas.getContext("2d");
  canvas.width = 480; canvas.height = 480;
  const lanes = c.lanes.length, rows = c.window, laneW = 120, left = (canvas.width - lanes * laneW) / 2;
  const rowH = (canvas.height - 60) / rows;
  g.fillStyle = "#607d8b"; g.fillRect(0, 0, canvas.width, canvas.height);
  g.fillStyle = "#37474f"; g.fillRect(left, 0, lanes * laneW, canvas.height);
  g.fillStyle = "#fff"; g.font = "14px sans-serif"; g.textAlign = "center";
  c.lanes.forEach((name, i) => g.fillText(name, left + (i + 0.5) * laneW, 18));
  const step = teach.decision ? teach.decision.step : 0;
  g.strokeStyle = "#eee"; g.setLineDash([18, 18]); g.lineDashOffset = -(step % 2) * 18; g.lineWidth = 3;
  for (let i = 1; i < lanes; i++) {
    g.beginPath(); g.moveTo(left + i * laneW, 30); g.lineTo(left + i * laneW, canvas.height); g.stroke();
  }
  g.setLineDash([]); g.lineWidth = 1;
  const msg = teach.decision && (!teach.state || teach.state.state === teach.decision.state) ? teach.decision : teach.state;
  if (!msg) return;
  const v = msg.view, rowY = (gap) => canvas.height - (gap + 0.5) * rowH;
  const car = (lane, gap, colour) => {
    g.fillStyle = colour;
    g.fillRect(left + lane * laneW + 30, rowY(gap) - rowH * 0.32, laneW - 60, rowH * 0.64);
  };
  v.gaps.forEach((gap, lane) => { if (gap < rows) car(lane, gap, "#ffca28"); });
  car(v.lane, 0, v.collision ? "#e53935" : "#26c6da");
  g.fillStyle = "#fff"; g.textAlign = "left";
  g.fillText(`${c.speeds[v.speed]} speed` + (v.collision ? " — COLLISION" : ""), 8, canvas.height - 8);
  if (msg === teach.decision) {
    const dx = {0: -1, 1: 1}[msg.action] || 0, dy = {2: -1, 3: 1}[msg.action] || 0;
    const cx = left + (v.lane + 0.5) * laneW, cy = rowY(0);
    if (dx || dy) arrow(g, cx, cy, cx + dx * laneW * 0.7, cy + dy * rowH * 0.7, "#fff", 3);
  }
}

// ------------------------------------------------------------------ the learned reward
function drawMap(fresh) {
  const c = teach.config, e = teach.estimate, canvas = $("map");
  if (!c) return;
  if (!e) { message(canvas, "no estimate yet"); return; }
  if (c.kind === "highway") drawTheta(); else drawCells();
  if (fresh) { teach.mapDraws += 1; teach.mapValues = e.cells || e.theta; }
}

function valueColour(x) {            // x in [-1, 1]: red (-1) -> pale yellow (0) -> green (+1), as reward.png
  const stops = [[215, 48, 39], [255, 255, 191], [26, 152, 80]];
  const t = Math.max(-1, Math.min(1, x)), [a, b] = t < 0 ? [stops[1], stops[0]] : [stops[1], stops[2]];
  const u = Math.abs(t);
  return `rgb(${a.map((v, i) => Math.round(v + (b[i] - v) * u)).join(",")})`;
}

function drawCells() {
  const c = teach.config, e = teach.estimate, canvas = $("map"), g = canvas.getContext("2d");
  canvas.width = 480; canvas.height = Math.round(480 * c.rows / c.cols);
  const geo = cellGeometry(canvas, c);
  const span = Math.max(1e-9, ...e.cells.flat().map(Math.abs));
  g.textAlign = "center";
  const font = Math.max(8, Math.round(geo.size * 0.16));
  for (let r = 0; r < c.rows; r++) for (let col = 0; col < c.cols; col++) {
    const x = geo.x(col), y = geo.y(r);
    g.fillStyle = valueColour(e.cells[r][col] / span);
    g.fillRect(x, y, geo.size, geo.size);
    g.strokeStyle = "#0002"; g.strokeRect(x, y, geo.size, geo.size);
    g.fillStyle = "#222"; g.font = `${font}px sans-serif`;
    g.fillText(c.cells[r][col], x + geo.size / 2, y + font + 1);
    g.fillText(e.cells[r][col].toFixed(2), x + geo.size / 2, y + geo.size - 3);
    if (e.moves && !c.goal.includes(c.cells[r][col])) {
      const dest = e.moves[r][col], dr = Math.floor(dest / c.cols), dc = dest % c.cols;
      const cx = x + geo.size / 2, cy = y + geo.size / 2;
      if (dr === r && dc === col) {
        g.fillStyle = "#000"; g.beginPath(); g.arc(cx, cy, 3, 0, 2 * Math.PI); g.fill();
      } else {
        arrow(g, cx - (dc - col) * geo.size * 0.22, cy + (dr - r) * geo.size * 0.22,
              cx + (dc - col) * geo.size * 0.26, cy - (dr - r) * geo.size * 0.26, "#000", 1.5);
      }
    }
  }
  if (teach.state) {
    const v = teach.state.view;
    g.strokeStyle = "#000"; g.lineWidth = 3; g.strokeRect(geo.x(v.col) + 2, geo.y(v.row) + 2, geo.size - 4, geo.size - 4);
    g.lineWidth = 1;
  }
}

function drawTheta() {
  const c = teach.config, e = teach.estimate, canvas = $("map"), g = canvas.getContext("2d");
  canvas.width = 480; canvas.height = 300;
  g.fillStyle = "#fff"; g.fillRect(0, 0, canvas.width, canvas.height);
  const n = e.theta.length, span = Math.max(1e-9, ...e.theta.map(Math.abs));
  const nameW = 100, valueW = 60, half = (canvas.width - nameW - valueW - 20) / 2, mid = nameW + 10 + half;
  const rowH = (canvas.height - 50) / n;
  g.font = "13px sans-serif";
  e.theta.forEach((v, i) => {
    const y = 10 + i * rowH, w = v / span * half;
    g.fillStyle = valueColour(v / span);
    g.fillRect(Math.min(mid, mid + w), y + 3, Math.abs(w), rowH - 6);
    g.strokeStyle = "#0004"; g.strokeRect(Math.min(mid, mid + w), y + 3, Math.abs(w), rowH - 6);
    g.fillStyle = "#222"; g.textAlign = "right"; g.fillText(c.features[i], nameW, y + rowH * 0.65);
    g.fillText(v.toFixed(2), canvas.width - 10, y + rowH * 0.65);
  });
  g.strokeStyle = "#999"; g.beginPath(); g.moveTo(mid, 5); g.lineTo(mid, canvas.height - 40); g.stroke();
  const greedy = teach.state && teach.state.greedy !== null ? teach.state.greedy : e.greedy;
  g.textAlign = "left"; g.fillStyle = "#222";
  if (greedy !== null && greedy !== undefined) g.fillText(`greedy here: ${c.actions[greedy]}`, 10, canvas.height - 14);
}

// ------------------------------------------------------------------ the learning curve
function drawCurve() {
  const p = teach.progress, canvas = $("curve"), g = canvas.getContext("2d");
  g.fillStyle = "#fff"; g.fillRect(0, 0, canvas.width, canvas.height);
  if (!teach.config) return;
  const label = teach.config.curve;
  const pts = p ? p.curve : [];
  const L = 50, R = canvas.width - 12, T = 12, B = canvas.height - 34;
  const xs = pts.map((q) => q[0]), ys = pts.map((q) => q[1]);
  const xmax = Math.max(10, ...xs);
  let ylo = Math.min(...ys), yhi = Math.max(...ys);
  if (label === "normalised score") { ylo = Math.min(0, ylo); yhi = Math.max(1, yhi); }
  if (!pts.length) { ylo = 0; yhi = 1; }
  if (yhi - ylo < 1e-9) { ylo -= 1; yhi += 1; }
  const X = (x) => L + (R - L) * x / xmax, Y = (y) => B - (B - T) * (y - ylo) / (yhi - ylo);
  g.strokeStyle = "#999"; g.beginPath(); g.moveTo(L, T); g.lineTo(L, B); g.lineTo(R, B); g.stroke();
  g.fillStyle = "#444"; g.font = "12px sans-serif"; g.textAlign = "right";
  g.fillText(yhi.toFixed(2), L - 4, T + 8); g.fillText(ylo.toFixed(2), L - 4, B);
  g.textAlign = "center"; g.fillText("critiques", (L + R) / 2, canvas.height - 6);
  g.fillText(String(xmax), R, B + 14); g.fillText("0", L, B + 14);
  g.save(); g.translate(12, (T + B) / 2); g.rotate(-Math.PI / 2); g.fillText(label, 0, 0); g.restore();
  if (pts.length) {
    g.strokeStyle = "#1e88e5"; g.lineWidth = 2; g.beginPath();
    pts.forEach((q, i) => (i ? g.lineTo(X(q[0]), Y(q[1])) : g.moveTo(X(q[0]), Y(q[1]))));
    g.stroke(); g.lineWidth = 1;
    g.fillStyle = "#1e88e5";
    for (const q of pts) { g.beginPath(); g.arc(X(q[0]), Y(q[1]), 3, 0, 2 * Math.PI); g.fill(); }
  }
  if (p) {
    const last = pts.length ? `; ${label} ${pts[pts.length - 1][1].toFixed(3)}` : "";
    $("counts").textContent = `records ${p.records} · critiques ${p.critiques} · updates ${p.updates}${last}`;
  }
}

connect();
