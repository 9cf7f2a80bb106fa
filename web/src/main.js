// The page: load MuJoCo, ONNX Runtime and one export, run the deploy.json loop in real time, draw it, and
// expose window.vsDemo so a test can drive the same loop faster than real time (see README, "In the browser").

import loadMujoco from "../vendor/mujoco/mujoco_wasm.js";
import * as ort from "../vendor/ort/ort.wasm.min.mjs";
import { ExportError, checkDeploy, toBody } from "./deploy.js";
import { Policy } from "./policy.js";
import { pushSchedule, runScenario } from "./scenario.js";
import { Sim, sha256Hex } from "./sim.js";
import { buildKpBars, indicator, modeNote, renderNumbers, setStatus, showError, updateKpBars } from "./panels.js";
import { parseCsv } from "./tables.js";
import { View } from "./view.js";

const $ = (id) => document.getElementById(id);
const RECOVER_S = 2.0;  // [s] after a push ends without a fall, the indicator says "recovered"
const TICK_BUDGET_MS = 40;  // per frame: catch up with real time, but a slow machine runs slower instead of stalling

const app = {
  mujoco: null, xml: null, xmlSha: null, manifest: null, tables: {}, view: null,
  mode: null, cfg: null, sim: null, policy: null, error: null,
  command: [0, 0, 0], k: 0, fell: false, fallTime: null, push: null, lastPushInfo: null,
  last: null, vxHistory: [], running: false, busy: false, lag: 0, lastFrame: null,
};

async function fetchOk(url, what) {
  let r;
  try {
    r = await fetch(url, { cache: "no-cache" });
  } catch (e) {
    throw new ExportError(`${url}: could not fetch ${what} (${e?.message ?? e})`);
  }
  if (!r.ok) throw new ExportError(`${url}: ${what} not found (HTTP ${r.status}); rebuild the page with \`make demo\` from a checkout that has it`);
  return r;
}

/** Show `msg` (or clear it: null) on the page and remember it for getState(). */
function fail(msg) {
  app.error = msg;
  showError(msg);
}

// ---- loading ------------------------------------------------------------------------------------------
async function loadMode(mode) {
  app.running = false;
  while (app.busy) await new Promise((r) => setTimeout(r, 5));
  app.sim?.dispose();
  app.sim = app.policy = app.cfg = null;
  app.mode = mode;
  $("mode").value = mode;
  fail(null);
  setStatus("loading", `loading ${mode}…`);
  const where = `export/${mode}`;
  try {
    const cfg = checkDeploy(await (await fetchOk(`${where}/deploy.json`, "the export's deploy.json")).json()
      .catch((e) => { throw new ExportError(`${where}/deploy.json is not valid JSON (${e.message})`); }), `${where}/deploy.json`);
    if (cfg.model.sha256 !== app.xmlSha) {
      throw new ExportError(`assets/go2.xml (sha256 ${app.xmlSha.slice(0, 12)}...) is not the model ${where} was trained on ` +
        `(deploy.json model.sha256 ${String(cfg.model.sha256).slice(0, 12)}...)`);
    }
    const onnx = await (await fetchOk(`${where}/${cfg.policy}`, "the export's policy")).arrayBuffer();
    const policy = await Policy.create(ort, cfg, onnx, where);
    const sim = new Sim(app.mujoco, app.xml, cfg);
    Object.assign(app, { cfg, policy, sim });
  } catch (e) {
    fail(e instanceof ExportError ? e.message : `${where}: ${e?.message ?? e}`);
    modeNote(mode, null);
    $("clock").textContent = "not running";
    renderNumbers(app.tables, mode, app.manifest);
    return { ok: false, error: app.error };
  }
  setupCommandSliders();
  buildKpBars(app.cfg.joint_order, app.manifest.kp_axis_max);
  renderNumbers(app.tables, mode, app.manifest);
  modeNote(mode, app.cfg);
  resetEpisode();
  const u = new URL(location.href);
  u.searchParams.set("mode", mode);
  history.replaceState(null, "", u);
  if (!app.paused) start();
  return { ok: true, error: null };
}

// ---- the interactive loop --------------------------------------------------------------------------------
function resetEpisode() {
  app.sim.reset();
  app.policy.reset();
  Object.assign(app, { k: 0, fell: false, fallTime: null, push: null, lastPushInfo: null, last: null, vxHistory: [] });
  app.view?.home(app.sim.d.qpos);
  updateStatus();
  draw();
}

/** One control tick of the interactive robot (the policy, or damping only once it has fallen). */
async function advance() {
  const { sim, policy, cfg } = app;
  const state = sim.state();
  let step;
  if (app.fell) {  // deploy.json start.standup.procedure: to stop, kp = 0 and the stand-up kd (damping)
    const kd = cfg.start.standup.kd;
    step = { qTarget: state.q, kp: new Array(12).fill(0), kd: new Array(12).fill(kd), action: null };
  } else {
    step = await policy.step(state, app.command);
  }
  const force = app.push ? app.push.sched.at(app.k, state) : null;
  sim.tick(step.qTarget, step.kp, step.kd, force);
  app.k++;
  app.last = { ...step, force };
  const d = sim.d;
  const after = sim.state();
  app.vxHistory.push(toBody(after.R, [d.qvel[0], d.qvel[1], d.qvel[2]])[0]);
  if (app.vxHistory.length > Math.round(1 / cfg.control_dt)) app.vxHistory.shift();
  if (!app.fell && sim.fallen()) {
    app.fell = true;
    app.fallTime = app.k * cfg.control_dt;
  }
  if (app.push && app.k >= app.push.sched.stop) {
    app.lastPushInfo = { ...app.push.info, endTick: app.push.sched.stop };
    app.push = null;
  }
}

function statusNow() {
  return indicator({ k: app.k, dt: app.cfg.control_dt, fell: app.fell, fallTime: app.fallTime, push: app.push,
    lastPush: app.lastPushInfo }, RECOVER_S);
}

function updateStatus() {
  if (!app.cfg) return;
  setStatus(...statusNow());
  const t = app.k * app.cfg.control_dt;
  const vx = app.vxHistory.length ? app.vxHistory.reduce((a, b) => a + b, 0) / app.vxHistory.length : 0;
  const speed = app.running && app.speed?.factor != null ? ` · ${app.speed.factor.toFixed(2)}× real time` : "";
  $("clock").textContent = `t = ${t.toFixed(2)} s · v_x (last 1 s) = ${vx.toFixed(2)} m/s · command ` +
    `(${app.command.map((c) => c.toFixed(2)).join(", ")})${speed}`;
  updateKpBars(app.last?.kp ?? null, app.manifest.kp_axis_max);
}

function draw() {
  if (!app.view || !app.sim) return;
  app.view.draw(app.sim.d, app.sim.d.qpos, app.last?.force ?? null);
}

function start() {
  if (!app.sim || app.running) return;
  app.running = true;
  app.lag = 0;
  app.speed = null;
  app.lastFrame = null;
  $("pause").textContent = "Pause (P)";
  requestAnimationFrame(frame);
}

function pause() {
  app.running = false;
  $("pause").textContent = "Play (P)";
}

async function frame(now) {
  if (!app.running) return;
  // wall time accrues on every frame, also those that find the previous frame's ticks still running
  app.lag += app.lastFrame === null ? 0 : Math.min(now - app.lastFrame, 250);
  app.lastFrame = now;
  if (!app.busy && app.sim) {
    app.busy = true;
    try {
      const dtMs = app.cfg.control_dt * 1000;
      const t0 = performance.now();
      while (app.lag >= dtMs && performance.now() - t0 < TICK_BUDGET_MS) {
        await advance();
        app.lag -= dtMs;
      }
      if (app.lag >= dtMs) app.lag = 0;  // behind: drop the backlog rather than spiral
      if (!app.speed || now - app.speed.wall >= 1000) {  // sim seconds per wall second, over about 1 s
        if (app.speed) app.speed.factor = ((app.k - app.speed.k) * app.cfg.control_dt * 1000) / (now - app.speed.wall);
        app.speed = { wall: now, k: app.k, factor: app.speed?.factor ?? null };
      }
      updateStatus();
      draw();
    } catch (e) {
      fail(`simulation stopped: ${e?.message ?? e}`);
      app.running = false;
    } finally {
      app.busy = false;
    }
  }
  if (app.running) requestAnimationFrame(frame);
}

function startPush(opts) {
  if (!app.sim || app.fell) return false;
  const push = { start_s: app.k * app.cfg.control_dt, frame: "heading", ...opts };
  app.push = { sched: pushSchedule(push, app.cfg.control_dt), info: { ...push, t: push.start_s } };
  updateStatus();
  return true;
}

function readPushInputs() {
  return { force_n: Number($("push-force").value), angle_deg: Number($("push-angle").value), duration_s: Number($("push-duration").value) };
}

// ---- controls --------------------------------------------------------------------------------------------
const SLIDERS = [["vx", 0, "vx"], ["vy", 1, "vy"], ["yaw", 2, "yaw_rate"]];

function setupCommandSliders() {
  for (const [id, , lim] of SLIDERS) {
    const [lo, hi] = app.cfg.command_limits[lim];
    const s = $(`cmd-${id}`);
    s.min = lo;
    s.max = hi;
  }
  setCommand(app.command);
}

function setCommand(c) {
  SLIDERS.forEach(([id, i, lim]) => {
    const [lo, hi] = app.cfg ? app.cfg.command_limits[lim] : [-1, 1];
    app.command[i] = Math.min(hi, Math.max(lo, Number(c[i]) || 0));
    $(`cmd-${id}`).value = app.command[i];
    $(`cmd-${id}-val`).textContent = app.command[i].toFixed(2);
  });
}

function bindControls() {
  $("mode").addEventListener("change", (e) => loadMode(e.target.value));
  for (const [id, i] of SLIDERS) {
    $(`cmd-${id}`).addEventListener("input", (e) => {
      const c = [...app.command];
      c[i] = Number(e.target.value);
      setCommand(c);
    });
  }
  $("push-btn").addEventListener("click", () => startPush(readPushInputs()));
  $("reset").addEventListener("click", () => app.sim && resetEpisode());
  $("pause").addEventListener("click", () => (app.running ? pause() : start()));
  $("stop-cmd").addEventListener("click", () => setCommand([0, 0, 0]));
  window.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    const c = [...app.command], k = e.key.toLowerCase();
    const bump = { w: [0, 0.1], arrowup: [0, 0.1], s: [0, -0.1], arrowdown: [0, -0.1], q: [1, 0.1], e: [1, -0.1],
      a: [2, 0.1], arrowleft: [2, 0.1], d: [2, -0.1], arrowright: [2, -0.1] }[k];
    if (bump) {
      c[bump[0]] = Math.round((c[bump[0]] + bump[1]) * 10) / 10;
      setCommand(c);
    } else if (k === " ") startPush(readPushInputs());
    else if (k === "r") app.sim && resetEpisode();
    else if (k === "p") (app.running ? pause() : start());
    else if (k === "x") setCommand([0, 0, 0]);
    else return;
    e.preventDefault();
  });
}

// ---- the test hook -------------------------------------------------------------------------------------
function getState() {
  const st = app.cfg ? statusNow() : [app.error ? "error" : "loading", $("status").textContent];
  return {
    mode: app.mode, error: app.error, ready: !!app.sim, running: app.running,
    t: app.cfg ? app.k * app.cfg.control_dt : 0, ticks: app.k, command: [...app.command],
    status: st[0], status_text: $("status").textContent, fell: app.fell, fall_time: app.fallTime,
    pushing: !!app.push, qpos: app.sim ? Array.from(app.sim.d.qpos) : null,
    kp: app.last?.kp ? Array.from(app.last.kp) : null,
  };
}

async function exclusive(fn) {
  const wasRunning = app.running;
  app.running = false;
  while (app.busy) await new Promise((r) => setTimeout(r, 5));
  app.busy = true;
  try {
    return await fn();
  } finally {
    app.busy = false;
    if (wasRunning && !app.paused) start();
  }
}

window.vsDemo = {
  /** Versions and the build's manifest. */
  info: () => ({ manifest: app.manifest, mujoco: app.mujoco?.mj_versionString(), ort: ort.env.versions?.web }),
  load: (mode) => loadMode(mode),
  getState,
  pause: () => { app.paused = true; pause(); },
  resume: () => { app.paused = false; start(); },
  /** A whole episode from the start state (see scenario.runScenario); the page then shows its last state. */
  run: (opts) => exclusive(async () => {
    if (!app.sim) throw new Error(app.error ?? "no export loaded");
    const r = await runScenario(app.sim, app.policy, { ...opts, log: true });
    if (opts?.command) setCommand(opts.command);
    Object.assign(app, { k: r.ticks, fell: r.fell, fallTime: r.fall_time, push: null, lastPushInfo: null,
      last: { kp: r.kp.at(-1), force: null }, vxHistory: r.vx.slice(-Math.round(1 / app.cfg.control_dt)) });
    updateStatus();
    draw();
    return r;
  }),
  /** `n` ticks of the interactive robot now (current command and push), faster than real time. */
  step: (n = 1) => exclusive(async () => {
    if (!app.sim) throw new Error(app.error ?? "no export loaded");
    for (let i = 0; i < n; i++) await advance();
    updateStatus();
    draw();
    return getState();
  }),
  reset: () => exclusive(async () => { if (app.sim) resetEpisode(); return getState(); }),
  setCommand: (c) => { setCommand(c); return [...app.command]; },
  push: (opts) => startPush({ ...readPushInputs(), ...opts }),
};

// ---- start-up ---------------------------------------------------------------------------------------------
async function main() {
  bindControls();
  const params = new URL(location.href).searchParams;
  app.paused = params.get("paused") === "1";
  if (app.paused) pause();
  try {
    ort.env.wasm.numThreads = 1;  // no cross-origin isolation needed; one thread is plenty for a 50 Hz MLP
    ort.env.wasm.wasmPaths = new URL("../vendor/ort/", import.meta.url).href;
    const [mujoco, manifest, xmlBytes] = await Promise.all([
      loadMujoco(),
      fetchOk("manifest.json", "the build manifest").then((r) => r.json()),
      fetchOk("assets/go2.xml", "the Go2 model").then((r) => r.arrayBuffer()),
    ]);
    Object.assign(app, { mujoco, manifest, xml: new TextDecoder().decode(xmlBytes), xmlSha: await sha256Hex(xmlBytes) });
    for (const name of manifest.tables) {
      app.tables[name] = parseCsv(await (await fetchOk(`tables/${name}.csv`, `table ${name}`)).text());
    }
    $("versions").textContent = `MuJoCo ${mujoco.mj_versionString()} (WebAssembly, mujoco-js ${manifest.versions["mujoco-js"]}) · ` +
      `ONNX Runtime Web ${manifest.versions["onnxruntime-web"]} · three.js ${manifest.versions.three} · built from ${manifest.commit}`;
  } catch (e) {
    fail(e instanceof ExportError ? e.message : `start-up failed: ${e?.message ?? e}`);
    return;
  }
  const sel = $("mode");
  for (const m of app.manifest.modes) sel.add(new Option(m, m));
  const first = params.get("mode") ?? app.manifest.default_mode;
  try {
    const feet = JSON.parse(await (await fetchOk(`export/${app.manifest.default_mode}/deploy.json`, "an export")).text())
      .model?.training_colliding_geoms ?? [];
    app.view = new View($("view"), app.mujoco, await modelForView(), feet);
  } catch (e) {
    app.view = null;
    $("overlay").textContent = `No 3D view (${e?.message ?? e}); the simulation still runs.`;
    $("overlay").hidden = false;
  }
  if (!app.manifest.modes.includes(first)) {
    sel.value = "";
    fail(`mode "${first}" has no export in this build (modes: ${app.manifest.modes.join(", ")}); pick one above`);
    return;
  }
  await loadMode(first);
}

/** The view is built once from the plain model (geoms do not change between modes). */
async function modelForView() {
  const path = "/vs_paper/view.xml";
  if (!app.mujoco.FS.analyzePath("/vs_paper").exists) app.mujoco.FS.mkdir("/vs_paper");
  app.mujoco.FS.writeFile(path, app.xml);
  return app.mujoco.MjModel.loadFromXML(path);
}

window.vsDemo.ready = main();
