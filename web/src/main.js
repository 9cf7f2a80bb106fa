// The page: load MuJoCo, ONNX Runtime and one export, run the deploy.json loop in real time, draw it, and
// expose window.vsDemo so a test can drive the same loop faster than real time (see README, "In the browser").

import loadMujoco from "../vendor/mujoco/mujoco_wasm.js";
import * as ort from "../vendor/ort/ort.wasm.min.mjs";
import { checkManifest } from "./check.js";
import { bindKeys, bindPad, bindPushForm, readPushForm, setPushForm } from "./controls.js";
import { ExportError, applyDeadband, checkDeploy, toBody } from "./deploy.js";
import { makeHook } from "./hook.js";
import { KpPlot, buildKpBars, plotGroups, updateKpBars } from "./kp.js";
import { indicator, modeNote, pushNote, renderNumbers, setStatus, showError, showNotice } from "./panels.js";
import { Policy } from "./policy.js";
import { SCENARIOS, pushSchedule, pushTrials, runScenario, scenarioXml } from "./scenario.js";
import { Sim, sha256Hex } from "./sim.js";
import { COLUMNS, parseCsv } from "./tables.js";
import { QUALITY, View, parseMeshes } from "./view.js";

const $ = (id) => document.getElementById(id);
const RECOVER_S = 2.0;  // [s] after a push ends without a fall, the indicator says "recovered"
const TICK_BUDGET_MS = 40;  // per frame: catch up with real time, but a slow machine runs slower instead of stalling
// "auto": low on a software renderer (what keeps headless Chromium on the 2-core VM at 1× real time and
// ≈ 20 fps, web/test/rate.mjs), high on a GPU; see view.QUALITY
const DEFAULT_QUALITY = "auto";
const PAYLOAD_BOX = { body: "trunk", size: [0.09, 0.06, 0.03] };  // [m] half sizes of the drawn 5 kg box

const app = {
  mujoco: null, xml: null, xmlSha: null, manifest: null, tables: {}, terrain: null, view: null, plot: null,
  meshes: null, look: "meshes", mode: null, scenario: "flat", quality: DEFAULT_QUALITY, cfg: null, sim: null, policy: null, error: null, notice: null,
  command: [0, 0, 0], sent: [0, 0, 0], held: null, k: 0, fell: false, fallTime: null, push: null, lastPushInfo: null, last: null, vxHistory: [],
  running: false, busy: false, paused: false, lag: 0, lastFrame: null, speed: null,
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

async function fetchJson(url, what) {
  const text = await (await fetchOk(url, what)).text();
  try {
    return JSON.parse(text);
  } catch (e) {
    throw new ExportError(`${url} is not valid JSON (${e.message})`);
  }
}

/** Show `msg` (or clear it: null) on the page and remember it for getState(). */
function fail(msg) {
  app.error = msg;
  showError(msg);
}

function notice(msg) {
  app.notice = msg;
  showNotice(msg);
}

const kpRange = () => [app.manifest.kp_axis_min, app.manifest.kp_axis_max];

// ---- loading ------------------------------------------------------------------------------------------
async function stopLoop() {
  app.running = false;
  while (app.busy) await new Promise((r) => setTimeout(r, 5));
}

/** The simulator for the loaded export in the current scenario, and the view of its model. */
function buildSim() {
  const sc = SCENARIOS[app.scenario];
  const sim = new Sim(app.mujoco, scenarioXml(app.xml, app.scenario, app.terrain), app.cfg,
    app.scenario === "rough" ? "go2.xml + rough_terrain.json" : "go2.xml", sc.payloadKg);
  app.sim?.dispose();
  app.sim = sim;
  app.view?.setModel(app.mujoco, sim.m, app.cfg.model.training_colliding_geoms ?? [], sc.payloadKg ? PAYLOAD_BOX : null,
    app.meshes, app.look);
  $("scenario-note").textContent = `Scenario: ${sc.note.replace("{steps}", app.terrain.lines.length)}.`;
}

async function loadMode(mode) {
  await stopLoop();
  app.sim?.dispose();
  app.sim = app.policy = app.cfg = null;
  app.mode = mode;
  $("mode").value = mode;
  fail(null);
  setStatus("loading", `loading ${mode}…`);
  const where = `export/${mode}`;
  try {
    const cfg = checkDeploy(await fetchJson(`${where}/deploy.json`, "the export's deploy.json"), `${where}/deploy.json`);
    if (cfg.model.sha256 !== app.xmlSha) {
      throw new ExportError(`assets/go2.xml (sha256 ${app.xmlSha.slice(0, 12)}...) is not the model ${where} was trained on ` +
        `(deploy.json model.sha256 ${String(cfg.model.sha256).slice(0, 12)}...)`);
    }
    const onnx = await (await fetchOk(`${where}/${cfg.policy}`, "the export's policy")).arrayBuffer();
    app.policy = await Policy.create(ort, cfg, onnx, where);
    app.cfg = cfg;
    buildSim();
    setupCommandSliders();
    const st = cfg.action.stiffness;
    buildKpBars(cfg.joint_order, kpRange(), st.kind === "fixed" ? null : st.p_gain);
    app.plot = new KpPlot($("kp-plot"), plotGroups(cfg), kpRange(), cfg.control_dt);
  } catch (e) {
    app.sim?.dispose();
    app.sim = app.policy = app.cfg = app.plot = null;
    fail(e instanceof ExportError ? e.message : `${where}: ${e?.message ?? e}`);
    modeNote(mode, null);
    $("clock").textContent = "not running";
    renderNumbers(app.tables, mode, app.manifest);
    return { ok: false, error: app.error };
  }
  renderNumbers(app.tables, mode, app.manifest);
  modeNote(mode, app.cfg);
  pushNote(app.manifest.pushes, mode);
  resetEpisode(true);
  const u = new URL(location.href);
  u.searchParams.set("mode", mode);
  history.replaceState(null, "", u);
  if (!app.paused) start();
  return { ok: true, error: null };
}

async function setScenario(name) {
  if (!(name in SCENARIOS)) throw new Error(`unknown scenario ${name}`);
  app.scenario = name;
  $("scenario").value = name;
  const u = new URL(location.href);
  u.searchParams.set("scenario", name);
  history.replaceState(null, "", u);
  if (!app.cfg) return { ok: false, error: app.error };
  const wasRunning = app.running;
  await stopLoop();
  try {
    buildSim();
  } catch (e) {
    fail(e instanceof ExportError ? e.message : `${name}: ${e?.message ?? e}`);
    return { ok: false, error: app.error };
  }
  resetEpisode(true);
  if (wasRunning && !app.paused) start();
  return { ok: true, error: null };
}

function setLook(name) {
  app.look = name;
  $("look").value = name;
  if (app.sim && app.view) {
    app.view.setModel(app.mujoco, app.sim.m, app.cfg.model.training_colliding_geoms ?? [],
      SCENARIOS[app.scenario].payloadKg ? PAYLOAD_BOX : null, app.meshes, name);
    draw();
  }
}

function setQuality(name) {
  app.quality = name;
  $("quality").value = name;
  const level = app.view?.setQuality(name);
  $("quality").options[0].textContent = `auto${name === "auto" && level ? ` (${level})` : ""}`;
  draw();
}

// ---- the interactive loop --------------------------------------------------------------------------------
function resetEpisode(camera = false) {
  app.sim.reset();
  app.policy.reset();
  app.plot?.clear();
  Object.assign(app, { k: 0, fell: false, fallTime: null, push: null, lastPushInfo: null, last: null, vxHistory: [] });
  if (camera) app.view?.home(app.sim.d.qpos);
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
    step = await policy.step(state, app.sent);  // the command after deploy.json's deadband (setCommand)
  }
  const force = app.push ? app.push.sched.at(app.k, state) : null;
  sim.tick(step.qTarget, step.kp, step.kd, force);
  app.k++;
  app.last = { ...step, force };
  app.plot?.push(app.k * cfg.control_dt, app.fell ? null : step.kp, !!force);
  const d = sim.d;
  app.vxHistory.push(toBody(sim.state().R, [d.qvel[0], d.qvel[1], d.qvel[2]])[0]);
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
  const s = app.speed, rate = app.running && s?.factor != null ? ` · ${s.factor.toFixed(2)}× real time, ${s.fps.toFixed(0)} fps` : "";
  $("clock").textContent = `t = ${t.toFixed(2)} s · v_x (1 s) ${vx.toFixed(2)} m/s · command ` +
    `(${app.command.map((c) => c.toFixed(1)).join(", ")})${app.held ? " → standing" : ""}${rate}`;
  updateKpBars(app.last?.kp ?? null, kpRange());
}

function draw() {
  if (!app.sim) return;
  app.view?.draw(app.sim.d, app.sim.d.qpos, app.last?.force ?? null);
  app.plot?.draw();
}

function start() {
  if (!app.sim || app.running) return;
  Object.assign(app, { running: true, lag: 0, speed: null, lastFrame: null });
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
      const s = app.speed;  // sim seconds and frames per wall second, over about 1 s
      if (!s) app.speed = { wall: now, k: app.k, frames: 0, factor: null, fps: 0 };
      else if (now - s.wall >= 1000) {
        Object.assign(s, { factor: ((app.k - s.k) * dtMs) / (now - s.wall), fps: (1000 * (s.frames + 1)) / (now - s.wall),
          wall: now, k: app.k, frames: 0 });
      } else s.frames++;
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

/** Push now with `p` {force_n, angle_deg, duration_s, label?}; false while loading or fallen. */
function startPush(p) {
  if (!app.sim || app.fell) return false;
  const push = { start_s: app.k * app.cfg.control_dt, frame: "heading", ...p };
  app.push = { sched: pushSchedule(push, app.cfg.control_dt), info: { ...push, t: push.start_s } };
  updateStatus();
  return true;
}

function pushFromForm() {
  const r = readPushForm();
  return r.ok ? { ok: startPush(r.push), error: null } : r;
}

// ---- controls --------------------------------------------------------------------------------------------
const SLIDERS = [["vx", 0, "vx"], ["vy", 1, "vy"], ["yaw", 2, "yaw_rate"]];

function setupCommandSliders() {
  for (const [id, , lim] of SLIDERS) Object.assign($(`cmd-${id}`), { min: app.cfg.command_limits[lim][0], max: app.cfg.command_limits[lim][1] });
  setCommand(app.command);
}

function setCommand(c) {
  SLIDERS.forEach(([id, i, lim]) => {
    const [lo, hi] = app.cfg ? app.cfg.command_limits[lim] : [-1, 1];
    app.command[i] = Math.min(hi, Math.max(lo, Number(c[i]) || 0));
    $(`cmd-${id}`).value = app.command[i];
    $(`cmd-${id}-val`).textContent = app.command[i].toFixed(2);
  });
  // what the policy gets: a command slower than its slow-command check showed safe is sent as standing, and
  // the note under the sliders says so (deploy.json command_deadband)
  const { command, held } = app.cfg ? applyDeadband(app.cfg, app.command) : { command: [...app.command], held: null };
  Object.assign(app, { sent: command, held });
  $("cmd-note").textContent = held ? `${held[0].toUpperCase()}${held.slice(1)}.` : "";
  $("cmd-note").hidden = !held;
}

const actions = {
  bump: (i, delta) => {
    const c = [...app.command];
    c[i] = Math.round((c[i] + delta) * 10) / 10;
    setCommand(c);
  },
  push: () => pushFromForm(),
  pushPaper: () => startPush({ ...pushOf(app.manifest.pushes.paper), label: "the paper's" }),
  reset: () => app.sim && resetEpisode(),
  pause: () => (app.running ? pause() : start()),
  stop: () => setCommand([0, 0, 0]),
  camera: () => { if (app.sim) { app.view?.home(app.sim.d.qpos); draw(); } },
};
const pushOf = ({ force_n, angle_deg, duration_s }) => ({ force_n, angle_deg, duration_s });

function bindControls() {
  $("mode").addEventListener("change", (e) => { e.target.blur(); loadMode(e.target.value); });
  $("scenario").addEventListener("change", (e) => { e.target.blur(); setScenario(e.target.value); });
  $("quality").addEventListener("change", (e) => { e.target.blur(); setQuality(e.target.value); });
  $("look").addEventListener("change", (e) => { e.target.blur(); setLook(e.target.value); });
  for (const [id, i] of SLIDERS) {
    $(`cmd-${id}`).addEventListener("input", (e) => {
      const c = [...app.command];
      c[i] = Number(e.target.value);
      setCommand(c);
    });
  }
  bindKeys(actions);
  bindPad(actions);
  bindPushForm();
}

// ---- the test hook (window.vsDemo) ----------------------------------------------------------------------
function getState() {
  const st = app.cfg ? statusNow() : [app.error ? "error" : "loading", $("status").textContent];
  return {
    mode: app.mode, scenario: app.scenario, quality: app.quality, look: app.look, error: app.error, notice: app.notice, ready: !!app.sim,
    running: app.running, t: app.cfg ? app.k * app.cfg.control_dt : 0, ticks: app.k, command: [...app.command],
    command_sent: [...app.sent], held: app.held, command_note: $("cmd-note").hidden ? null : $("cmd-note").textContent,
    status: st[0], status_text: $("status").textContent, fell: app.fell, fall_time: app.fallTime,
    pushing: !!app.push, qpos: app.sim ? Array.from(app.sim.d.qpos) : null,
    kp: app.last?.kp ? Array.from(app.last.kp) : null, speed: app.speed ? { factor: app.speed.factor, fps: app.speed.fps } : null,
    view: app.view?.facts() ?? null, plot: app.plot?.summary() ?? null,
    trunk_mass: app.sim ? app.sim.m.body_mass[app.sim.trunk] : null, ngeom: app.sim?.m.ngeom ?? null,
  };
}

// ---- start-up ---------------------------------------------------------------------------------------------
async function main() {
  bindControls();
  const params = new URL(location.href).searchParams;
  app.paused = params.get("paused") === "1";
  if (app.paused) pause();
  const asked = { mode: params.get("mode"), scenario: params.get("scenario"), quality: params.get("quality"), look: params.get("look") };
  try {
    ort.env.wasm.numThreads = 1;  // no cross-origin isolation needed; one thread is plenty for a 50 Hz MLP
    ort.env.wasm.wasmPaths = new URL("../vendor/ort/", import.meta.url).href;
    const [mujoco, manifest, xmlBytes, terrain] = await Promise.all([
      loadMujoco(),
      fetchJson("manifest.json", "the build manifest").then((m) => checkManifest(m)),
      fetchOk("assets/go2.xml", "the Go2 model").then((r) => r.arrayBuffer()),
      fetchJson("rough_terrain.json", "the rough terrain"),
    ]);
    Object.assign(app, { mujoco, manifest, terrain, xml: new TextDecoder().decode(xmlBytes), xmlSha: await sha256Hex(xmlBytes) });
    for (const name of manifest.tables) {
      app.tables[name] = parseCsv(await (await fetchOk(`tables/${name}.csv`, `table ${name}`)).text(), `tables/${name}.csv`, COLUMNS[name] ?? []);
    }
    $("versions").textContent = `MuJoCo ${mujoco.mj_versionString()} (WebAssembly, mujoco-js ${manifest.versions["mujoco-js"]}) · ` +
      `ONNX Runtime Web ${manifest.versions["onnxruntime-web"]} · three.js ${manifest.versions.three} · built from ${manifest.commit}`;
  } catch (e) {
    fail(e instanceof ExportError ? e.message : `start-up failed: ${e?.message ?? e}`);
    return;
  }
  const notes = [];
  const pick = (what, value, valid, fallback) => {
    if (value === null || valid.includes(value)) return value ?? fallback;
    notes.push(`${what} "${value}" is not one of ${valid.join(", ")}: showing ${fallback}.`);
    return fallback;
  };
  const mode = pick("?mode=", asked.mode, app.manifest.modes, app.manifest.default_mode);
  app.scenario = pick("?scenario=", asked.scenario, Object.keys(SCENARIOS), "flat");
  app.quality = pick("?quality=", asked.quality, ["auto", ...Object.keys(QUALITY)], DEFAULT_QUALITY);
  const sel = $("mode");
  for (const m of app.manifest.modes) sel.add(new Option(m, m));
  $("scenario").value = app.scenario;
  setPushForm(app.manifest.pushes.default);
  if (app.manifest.meshes) {  // the Go2's meshes, drawn only: a file that will not parse leaves the spheres
    try {
      app.meshes = parseMeshes(await (await fetchOk(app.manifest.meshes.file, "the Go2 meshes")).arrayBuffer(), app.manifest.meshes.file);
      $("versions").textContent += ` · Go2 meshes: ${app.manifest.meshes.source}`;
    } catch (e) {
      notes.push(`${e?.message ?? e}; drawing the simulated spheres instead.`);
    }
  }
  app.look = pick("?look=", asked.look, app.meshes ? ["meshes", "spheres"] : ["spheres"], app.meshes ? "meshes" : "spheres");
  notice(notes.length ? notes.join(" ") : null);
  $("look").value = app.look;
  $("look").disabled = !app.meshes;
  try {
    app.view = new View($("view"));
    setQuality(app.quality);
  } catch (e) {
    app.view = null;
    $("overlay").textContent = `No 3D view (${e?.message ?? e}); the simulation still runs.`;
    $("overlay").hidden = false;
  }
  await loadMode(mode);
}

window.vsDemo = makeHook({ app, ort, getState, loadMode, setScenario, setQuality, setLook, setCommand, startPush, pushFromForm,
  resetEpisode, updateStatus, draw, start, pause, stopLoop, runScenario, pushTrials, advance });
window.vsDemo.ready = main();
