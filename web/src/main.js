// The page: load MuJoCo, ONNX Runtime and one export (or two, side by side), run the deploy.json loop in
// real time, draw it, and expose window.vsDemo so a test can drive the same loop faster than real time
// (docs/web.md).

import * as ort from "../vendor/ort/ort.wasm.min.mjs";
import { checkManifest } from "./check.js";
import { bindKeys, bindPad, bindPushForm, readPushForm, setPushForm } from "./controls.js";
import { ExportError, checkDeploy } from "./deploy.js";
import { DRAG, bindDrag } from "./drag.js";
import { makeHook } from "./hook.js";
import { KpPlot, buildKpBars, plotGroups, updateKpBars } from "./kp.js";
import { Progress, fetchJson, fetchOk, importCounted } from "./load.js";
import { modeNote, pushNote, renderNumbers, setStatus, showError, showNotice } from "./panels.js";
import { Policy } from "./policy.js";
import { PROTOCOL, TenPushes } from "./protocol.js";
import { Adapt } from "./rate.js";
import { Robot } from "./robot.js";
import { SCENARIOS, pushTrials, runScenario, scenarioXml } from "./scenario.js";
import { Sim, sha256Hex } from "./sim.js";
import { COLUMNS, parseCsv } from "./tables.js";
import { QUALITY, View, parseMeshes } from "./view.js";

const $ = (id) => document.getElementById(id);
const TICK_BUDGET_MS = 40;  // per frame: catch up with real time, but a slow machine runs slower instead of stalling
// "auto": low on a software renderer, high on a GPU, then a level down whenever the page falls behind (rate.js)
const DEFAULT_QUALITY = "auto";
const PAYLOAD_BOX = { body: "trunk", size: [0.09, 0.06, 0.03] };  // [m] half sizes of the drawn 5 kg box
const TWIN_OFFSET = [0, 1.0];  // [m] the second robot is drawn this far to the first one's left (its own world)
const MUJOCO_JS = "vendor/mujoco/mujoco_wasm.js", ORT_WASM = "vendor/ort/ort-wasm-simd-threaded.wasm";

const app = {
  mujoco: null, xml: null, xmlSha: null, manifest: null, tables: {}, terrain: null, view: null, plot: null,
  meshes: null, look: "meshes", mode: null, scenario: "flat", quality: DEFAULT_QUALITY, robot: null, twin: null,
  error: null, notice: null, command: [0, 0, 0], k: 0, drag: null, dragForce: null, protocol: null, protocolLast: null,
  running: false, busy: false, paused: false, lag: 0, lastFrame: null, speed: null, adapt: new Adapt(), rateWarning: null,
  progress: new Progress(),
};
// the primary robot's parts, as the test hook and the Kp panel read them
for (const k of ["cfg", "sim", "policy"]) Object.defineProperty(app, k, { get: () => app.robot?.[k] ?? null });
const robots = () => [app.robot, app.twin].filter(Boolean);

/** Show `msg` (or clear it: null) on the page and remember it for getState(). */
function fail(msg) {
  app.error = msg;
  showError(msg);
}

function notice(msg) {
  app.notice = msg;
  showNotice(msg);
}

/** A message beside the touch strip's buttons (push refused, drag refused); null clears it. */
function say(msg) {
  $("push-msg").textContent = msg ?? "";
  $("push-msg").hidden = msg === null;
}

const kpRange = () => [app.manifest.kp_axis_min, app.manifest.kp_axis_max];

// ---- loading ------------------------------------------------------------------------------------------
async function stopLoop() {
  app.running = false;
  while (app.busy) await new Promise((r) => setTimeout(r, 5));
}

/** An export's checked deploy.json and its policy: {cfg, policy}; throws ExportError naming the file. */
async function loadExport(mode) {
  const where = `export/${mode}`;
  const cfg = checkDeploy(await fetchJson(`${where}/deploy.json`, "the export's deploy.json"), `${where}/deploy.json`);
  if (cfg.model.sha256 !== app.xmlSha) {
    throw new ExportError(`assets/go2.xml (sha256 ${app.xmlSha.slice(0, 12)}...) is not the model ${where} was trained on ` +
      `(deploy.json model.sha256 ${String(cfg.model.sha256).slice(0, 12)}...)`);
  }
  const onnx = await (await fetchOk(`${where}/${cfg.policy}`, "the export's policy", app.progress)).arrayBuffer();
  return { cfg, policy: await Policy.create(ort, cfg, onnx, where) };
}

/** A simulator for `cfg` in the current scenario. */
function simFor(cfg) {
  const sc = SCENARIOS[app.scenario], rough = app.scenario === "rough";
  return new Sim(app.mujoco, scenarioXml(app.xml, app.scenario, app.terrain), cfg, rough ? "go2.xml + rough_terrain.json" : "go2.xml",
    sc.payloadKg, rough ? app.terrain.tile : null);
}

/** What the view draws: each robot, the second one beside the first. */
function setRigs() {
  if (!app.view) return;
  const payload = SCENARIOS[app.scenario].payloadKg ? PAYLOAD_BOX : null;
  app.view.setRigs(app.mujoco, robots().map((r, i) => ({ model: r.sim.m, solid: r.cfg.model.training_colliding_geoms ?? [],
    payload, meshes: app.meshes, look: app.look, offset: i ? TWIN_OFFSET : [0, 0], terrain: i === 0 })));
  tags();
}

function showMode(mode, cfg) {
  renderNumbers(app.tables, mode, app.manifest);
  modeNote(mode, cfg);
  if (!cfg) return;
  pushNote(app.manifest.pushes, mode);
  setupCommandSliders();
  const st = cfg.action.stiffness;
  buildKpBars(cfg.joint_order, kpRange(), st.kind === "fixed" ? null : st.p_gain);
  app.plot = new KpPlot($("kp-plot"), plotGroups(cfg), kpRange(), cfg.control_dt);
}

async function loadMode(mode) {
  await stopLoop();
  stopProtocol(null);
  app.robot?.dispose();
  Object.assign(app, { robot: null, plot: null, mode });
  $("mode").value = mode;
  fail(null);
  setStatus("loading", `loading ${mode}…`);
  try {
    const { cfg, policy } = await loadExport(mode);
    app.robot = new Robot(mode, cfg, simFor(cfg), policy);
  } catch (e) {
    app.robot?.dispose();
    app.robot = null;
    app.progress.finish();
    fail(e instanceof ExportError ? e.message : `export/${mode}: ${e?.message ?? e}`);
    $("clock-text").textContent = "not running";
    showMode(mode, null);
    return { ok: false, error: app.error };
  }
  app.progress.finish();
  showMode(mode, app.cfg);
  setRigs();
  resetEpisode(true);
  setParam("mode", mode);
  if (!app.paused) start();
  return { ok: true, error: null };
}

/** The second robot, side by side: `mode` an export, or "none". */
async function setTwin(mode) {
  const wasRunning = app.running;
  await stopLoop();
  stopProtocol(null);
  app.twin?.dispose();
  app.twin = null;
  $("twin").value = mode;
  say(null);
  if (mode !== "none") {
    try {
      const { cfg, policy } = await loadExport(mode);
      app.twin = new Robot(mode, cfg, simFor(cfg), policy);
      app.twin.setCommand(app.command);
    } catch (e) {
      say(`Side by side: ${e instanceof ExportError ? e.message : e?.message ?? e}`);
      $("twin").value = "none";
    }
  }
  $("twin-note").hidden = !app.twin;
  if (app.robot) {
    setRigs();
    resetEpisode(true);
  }
  if ((wasRunning || app.robot) && !app.paused) start();
  return { ok: !!app.twin || mode === "none", twin: app.twin?.mode ?? null };
}

function setParam(k, v) {
  const u = new URL(location.href);
  u.searchParams.set(k, v);
  history.replaceState(null, "", u);
}

async function setScenario(name) {
  if (!(name in SCENARIOS)) throw new Error(`unknown scenario ${name}`);
  app.scenario = name;
  $("scenario").value = name;
  setParam("scenario", name);
  if (!app.cfg) return { ok: false, error: app.error };
  const wasRunning = app.running;
  await stopLoop();
  stopProtocol(null);
  try {
    for (const r of robots()) {
      r.sim.dispose();
      r.sim = simFor(r.cfg);
    }
  } catch (e) {
    fail(e instanceof ExportError ? e.message : `${name}: ${e?.message ?? e}`);
    return { ok: false, error: app.error };
  }
  $("scenario-note").textContent = `Scenario: ${SCENARIOS[name].note.replace("{steps}", app.terrain.lines.length)}.`;
  setRigs();
  resetEpisode(true);
  if (wasRunning && !app.paused) start();
  return { ok: true, error: null };
}

function setLook(name) {
  app.look = name;
  $("look").value = name;
  if (app.sim) {
    setRigs();
    draw();
  }
}

/** `name` "auto" or a level; "auto" starts at `start` (default: the renderer's pick) and adapts from there. */
function setQuality(name, start = null) {
  app.quality = name;
  $("quality").value = name;
  app.view?.setQuality(name === "auto" && start ? start : name);
  Object.assign(app, { speed: null, rateWarning: null });
  app.adapt.reset();
  autoLabel();
  draw();
}

function autoLabel() {
  $("quality").options[0].textContent = `auto${app.quality === "auto" && app.view ? ` (${app.view.quality})` : ""}`;
}

// ---- the interactive loop --------------------------------------------------------------------------------
function resetEpisode(camera = false) {
  for (const r of robots()) r.reset();
  app.plot?.clear();
  app.k = 0;
  if (camera && app.sim) app.view?.home(focus());
  updateStatus();
  draw();
}

/** Where the camera looks: the primary robot, or the middle of the two as drawn. */
function focus() {
  const ps = robots().map((r, i) => app.view.trunkOf(i, r.sim.d.qpos).toArray());
  return [0, 1, 2].map((j) => ps.reduce((a, p) => a + p[j], 0) / ps.length);
}

/** One control tick of every robot (the same command, the same push). */
async function advance() {
  if (app.protocol) protocolTick();
  app.dragForce = app.drag?.force() ?? null;
  for (const r of robots()) await r.tick(app.k);
  app.k++;
  const last = app.robot.last;
  app.plot?.push(app.k * app.cfg.control_dt, last.action === null ? null : last.kp, !!last.force);
}

function updateStatus() {
  if (!app.cfg) return;
  setStatus(...app.robot.status(app.k));
  const t = app.k * app.cfg.control_dt, s = app.speed;
  $("clock-text").textContent = `t = ${t.toFixed(2)} s · v_x (1 s) ${app.robot.vx().toFixed(2)} m/s · command ` +
    `(${app.command.map((c) => c.toFixed(1)).join(", ")})${app.robot.held ? " → standing" : ""}`;
  const rate = $("rate");
  rate.textContent = app.running && s?.factor != null ? `${s.factor.toFixed(2)}× real time · ${s.fps.toFixed(0)} fps` +
    `${app.rateWarning ? ` — ${app.rateWarning}` : ""}` : "";
  rate.hidden = !rate.textContent;
  rate.dataset.slow = String(!!app.rateWarning);
  updateKpBars(app.last?.kp ?? null, kpRange());
  tags();
}

/** Over the view, with two robots: each one's mode and state above it. */
function tags() {
  const box = $("tags");
  const rs = app.twin ? robots() : [];
  while (box.children.length > rs.length) box.lastChild.remove();
  while (box.children.length < rs.length) box.appendChild(document.createElement("div")).className = "tag";
  rs.forEach((r, i) => {
    const [kind] = r.status(app.k), el = box.children[i];
    el.textContent = `${r.mode}: ${kind === "fell" ? "fell" : kind}`;
    el.dataset.kind = kind;
    if (!app.view) return;
    const [x, y] = app.view.toScreen(app.view.trunkOf(i, r.sim.d.qpos).add({ x: 0, y: 0, z: 0.3 }).toArray());
    const c = $("view").getBoundingClientRect();
    el.style.left = `${Math.round(x - c.left)}px`;
    el.style.top = `${Math.round(y - c.top)}px`;
  });
}
Object.defineProperty(app, "last", { get: () => app.robot?.last ?? null });

function draw() {
  if (!app.sim || !app.view) return;
  app.view.draw(robots().map((r) => ({ data: r.sim.d, force: r.last?.force ?? null })), focus());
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

/** Sim seconds and frames per wall second, over about 1 s; each new sample may change the quality. */
function measure(now, dtMs) {
  const s = app.speed;
  if (!s) {
    app.speed = { wall: now, k: app.k, frames: 0, factor: null, fps: 0 };
    return;
  }
  if (now - s.wall < 1000) {
    s.frames++;
    return;
  }
  const k0 = s.k > app.k ? 0 : s.k;  // a reset (10 pushes' next trial) restarts the count
  Object.assign(s, { factor: ((app.k - k0) * dtMs) / (now - s.wall), fps: (1000 * (s.frames + 1)) / (now - s.wall), wall: now, k: app.k, frames: 0 });
  if (!app.view) return;
  const r = app.adapt.sample(app.view.quality, app.quality === "auto", s);
  app.rateWarning = r.warning;
  if (r.level !== app.view.quality) {
    app.view.setQuality(r.level);
    autoLabel();
  }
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
      measure(now, dtMs);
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

// ---- pushes: the buttons, a drag, 10 pushes ------------------------------------------------------------------
/** Push every robot now with `p` {force_n, angle_deg, duration_s, frame?, label?}; false while loading or fallen. */
function startPush(p) {
  if (!app.sim) return false;
  if (app.protocol) {
    say("10 pushes is running: its own pushes only (Stop 10 pushes first).");
    return false;
  }
  if (app.robot.fell) {
    say("It has fallen: press Reset (R) before pushing again.");
    return false;
  }
  say(null);
  for (const r of robots()) r.startPush(p, app.k);
  updateStatus();
  return true;
}

function pushFromForm() {
  const r = readPushForm();
  if (!r.ok) {
    say(r.error);  // beside the button too: on a phone the form is a screen further down
    return r;
  }
  return { ok: startPush(r.push), error: null };
}

const dragHooks = {
  grab(rig) {
    if (!app.sim || app.protocol || robots()[rig]?.fell) {
      say(app.protocol ? "10 pushes is running: dragging is off until it ends." : app.sim ? "It has fallen: press Reset (R) first." : null);
      return false;
    }
    say(null);
    for (const r of robots()) r.startPush({ force_n: 0, angle_deg: 0, duration_s: 0, label: null }, app.k, () => app.dragForce);
    return true;
  },
  trunk: (rig) => (app.view ? app.view.trunkOf(rig, robots()[rig].sim.d.qpos).toArray() : [0, 0, 0]),
  release(peak) {
    for (const r of robots()) r.endPush(app.k, peak);
    app.dragForce = null;
    updateStatus();
  },
};

/** "10 pushes" (protocol.js): `seed` draws the pushes; null: a fresh one each time. */
function startProtocol(seed = null) {
  if (!app.sim) return null;
  const s = seed ?? Math.floor(Math.random() * 2 ** 31);
  setCommand([PROTOCOL.speed_mps, 0, 0], "protocol");
  app.protocol = new TenPushes(s, robots().map((r) => r.mode));
  say(null);
  resetEpisode(true);
  protocolLine();
  if (!app.paused) start();
  return app.protocol.summary();
}

/** End a running 10 pushes; `why` is shown (null: silently, as a mode change does). */
function stopProtocol(why) {
  if (!app.protocol) return;
  app.protocolLast = app.protocol;
  app.protocol = null;
  protocolLine(why);
}

function protocolTick() {
  const p = app.protocol, r = p.tick(app.k, robots().map((x) => x.fell), app.cfg.control_dt);
  if (r.push) for (const x of robots()) x.startPush({ ...r.push, label: `10 pushes, ${p.trial + 1}/10` }, app.k);
  if (r.next) resetEpisode(true);
  if (r.done) stopProtocol(null);
  if (r.push || r.next || r.done) protocolLine();
}

function protocolLine(why = null) {
  const p = app.protocol ?? app.protocolLast, el = $("protocol-line");
  el.hidden = !p;
  if (p) el.textContent = `${p.text(app.k, app.cfg.control_dt)}${why ? ` Stopped: ${why}.` : ""}`;
  $("ten-push").textContent = app.protocol ? "Stop 10 pushes" : "10 pushes";
}

// ---- controls --------------------------------------------------------------------------------------------
const SLIDERS = [["vx", 0, "vx"], ["vy", 1, "vy"], ["yaw", 2, "yaw_rate"]];

function setupCommandSliders() {
  for (const [id, , lim] of SLIDERS) Object.assign($(`cmd-${id}`), { min: app.cfg.command_limits[lim][0], max: app.cfg.command_limits[lim][1] });
  setCommand(app.command);
}

/**
 * The visitor's command; each robot is sent it after its own deadband (a command slower than its slow-command
 * check showed safe is sent as standing). The reason is shown beside what caused it: under the sliders for
 * a slider, under the view's drive buttons for a key or a button. A visitor's change stops 10 pushes.
 */
function setCommand(c, source = "hook") {
  if (app.protocol && (source === "key" || source === "slider")) stopProtocol("the command changed");
  SLIDERS.forEach(([id, i, lim]) => {
    const [lo, hi] = app.cfg ? app.cfg.command_limits[lim] : [-1, 1];
    app.command[i] = Math.min(hi, Math.max(lo, Number(c[i]) || 0));
    $(`cmd-${id}`).value = app.command[i];
    $(`cmd-${id}-val`).textContent = app.command[i].toFixed(2);
  });
  for (const r of robots()) r.setCommand(app.command);
  const held = app.robot?.held ?? null, text = held ? `${held[0].toUpperCase()}${held.slice(1)}.` : "";
  const bySlider = source === "slider";
  for (const [id, show] of [["cmd-note", bySlider], ["drive-note", !bySlider]]) {
    $(id).textContent = show ? text : "";
    $(id).hidden = !(held && show);
  }
  updateStatus();
}

const actions = {
  bump: (i, delta) => {
    const c = [...app.command];
    c[i] = Math.round((c[i] + delta) * 10) / 10;
    setCommand(c, "key");
  },
  push: () => pushFromForm(),
  pushPaper: () => startPush({ ...pushOf(app.manifest.pushes.paper), label: "the paper's" }),
  tenPushes: () => (app.protocol ? stopProtocol("stopped by the button") : startProtocol()),
  reset: () => { stopProtocol("reset"); if (app.sim) resetEpisode(); },
  pause: () => (app.running ? pause() : start()),
  stop: () => setCommand([0, 0, 0], "key"),
  camera: () => { if (app.sim) { app.view?.home(focus()); draw(); } },
};
const pushOf = ({ force_n, angle_deg, duration_s }) => ({ force_n, angle_deg, duration_s });

function bindControls() {
  const pick = (id, fn) => $(id).addEventListener("change", (e) => { e.target.blur(); fn(e.target.value); });
  pick("mode", loadMode);
  pick("twin", setTwin);
  pick("scenario", setScenario);
  pick("quality", setQuality);
  pick("look", setLook);
  for (const [id, i] of SLIDERS) {
    $(`cmd-${id}`).addEventListener("input", (e) => {
      const c = [...app.command];
      c[i] = Number(e.target.value);
      setCommand(c, "slider");
    });
  }
  bindKeys(actions);
  bindPad(actions);
  bindPushForm();
  $("push-form").addEventListener("input", () => say(null));  // the form's own message says what is left
}

// ---- the test hook (window.vsDemo) ----------------------------------------------------------------------
function getState() {
  const st = app.cfg ? app.robot.status(app.k) : [app.error ? "error" : "loading", $("status").textContent];
  const r = app.robot, shown = (id) => ($(id).hidden ? null : $(id).textContent);
  return {
    mode: app.mode, scenario: app.scenario, quality: app.quality, look: app.look, error: app.error, notice: app.notice, ready: !!app.sim,
    running: app.running, t: app.cfg ? app.k * app.cfg.control_dt : 0, ticks: app.k, command: [...app.command],
    command_sent: r ? [...r.sent] : [0, 0, 0], held: r?.held ?? null, command_note: shown("cmd-note"), drive_note: shown("drive-note"),
    push_msg: shown("push-msg"), status: st[0], status_text: $("status").textContent, fell: r?.fell ?? false, fall_time: r?.fallTime ?? null,
    pushing: !!r?.push, push_force: r?.last?.force ?? null, qpos: r ? Array.from(r.sim.d.qpos) : null,
    kp: r?.last?.kp ? Array.from(r.last.kp) : null, speed: app.speed ? { factor: app.speed.factor, fps: app.speed.fps } : null,
    rate_text: shown("rate"), rate_warning: app.rateWarning, view: app.view?.facts() ?? null, plot: app.plot?.summary() ?? null,
    trunk_mass: r ? r.sim.m.body_mass[r.sim.trunk] : null, ngeom: r?.sim.m.ngeom ?? null,
    twin: app.twin ? { mode: app.twin.mode, status: app.twin.status(app.k)[0], fell: app.twin.fell, pushing: !!app.twin.push,
      qpos: Array.from(app.twin.sim.d.qpos), push_force: app.twin.last?.force ?? null } : null,
    tags: [...$("tags").children].map((e) => e.textContent), drag: app.drag?.state() ?? null,
    protocol: (app.protocol ?? app.protocolLast)?.summary() ?? null, protocol_running: !!app.protocol, protocol_line: shown("protocol-line"),
    load_log: app.progress.log,
  };
}

// ---- start-up ---------------------------------------------------------------------------------------------
/** MuJoCo, ONNX Runtime's binary, the manifest, the model, the terrain and the tables, the bytes counted. */
async function loadBasics() {
  ort.env.wasm.numThreads = 1;  // no cross-origin isolation needed; one thread is plenty for a 50 Hz MLP
  ort.env.wasm.wasmPaths = new URL("../vendor/ort/", import.meta.url).href;
  const manifest = checkManifest(await fetchJson("manifest.json", "the build manifest"));
  const p = app.progress, sizes = manifest.sizes ?? {};
  const mode = new URL(location.href).searchParams.get("mode");
  const first = manifest.modes.includes(mode) ? mode : manifest.default_mode;
  for (const f of [MUJOCO_JS, ORT_WASM, "assets/go2.xml", manifest.meshes?.file, `export/${first}/policy.onnx`]) if (f) p.expect(f, sizes[f]);
  p.show();
  const [loadMujoco, wasm, xmlBytes, terrain] = await Promise.all([
    importCounted(MUJOCO_JS, p),
    fetchOk(ORT_WASM, "ONNX Runtime (WebAssembly)", p).then((r) => r.arrayBuffer()),
    fetchOk("assets/go2.xml", "the Go2 model", p).then((r) => r.arrayBuffer()),
    fetchJson("rough_terrain.json", "the rough terrain"),
  ]);
  ort.env.wasm.wasmBinary = new Uint8Array(wasm);
  const mujoco = await loadMujoco();
  Object.assign(app, { mujoco, manifest, terrain, xml: new TextDecoder().decode(xmlBytes), xmlSha: await sha256Hex(xmlBytes) });
  for (const name of manifest.tables) {
    app.tables[name] = parseCsv(await (await fetchOk(`tables/${name}.csv`, `table ${name}`)).text(), `tables/${name}.csv`, COLUMNS[name] ?? []);
  }
  $("versions").textContent = `MuJoCo ${mujoco.mj_versionString()} (WebAssembly, mujoco-js ${manifest.versions["mujoco-js"]}) · ` +
    `ONNX Runtime Web ${manifest.versions["onnxruntime-web"]} · three.js ${manifest.versions.three} · built from ${manifest.commit}`;
}

/** The Go2 meshes (drawn only: a file that will not parse leaves the spheres, with a notice in `notes`). */
async function loadMeshes(notes) {
  const m = app.manifest.meshes;
  if (!m) return;
  try {
    app.meshes = parseMeshes(await (await fetchOk(m.file, "the Go2 meshes", app.progress)).arrayBuffer(), m.file);
    $("versions").textContent += ` · Go2 meshes: ${m.source}`;
  } catch (e) {
    notes.push(`${e?.message ?? e}; drawing the simulated spheres instead.`);
  }
}

async function main() {
  bindControls();
  const params = new URL(location.href).searchParams;
  app.paused = params.get("paused") === "1";
  if (app.paused) pause();
  const asked = { mode: params.get("mode"), scenario: params.get("scenario"), quality: params.get("quality"), look: params.get("look") };
  try {
    await loadBasics();
  } catch (e) {
    app.progress.finish();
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
  for (const m of app.manifest.modes) {
    $("mode").add(new Option(m, m));
    $("twin").add(new Option(m, m));
  }
  $("scenario").value = app.scenario;
  $("scenario-note").textContent = `Scenario: ${SCENARIOS[app.scenario].note.replace("{steps}", app.terrain.lines.length)}.`;
  setPushForm(app.manifest.pushes.default);
  await loadMeshes(notes);
  app.look = pick("?look=", asked.look, app.meshes ? ["meshes", "spheres"] : ["spheres"], app.meshes ? "meshes" : "spheres");
  notice(notes.length ? notes.join(" ") : null);
  $("look").value = app.look;
  $("look").disabled = !app.meshes;
  try {
    app.view = new View($("view"));
    setQuality(app.quality);
    app.drag = bindDrag($("viewbox"), app.view, dragHooks);
  } catch (e) {
    app.view = null;
    $("overlay").textContent = `No 3D view (${e?.message ?? e}); the simulation still runs.`;
    $("overlay").hidden = false;
  }
  await loadMode(mode);
}

window.vsDemo = makeHook({ app, ort, getState, loadMode, setTwin, setScenario, setQuality, setLook, setCommand, startPush, pushFromForm,
  resetEpisode, updateStatus, draw, start, pause, stopLoop, runScenario, pushTrials, advance, startProtocol, stopProtocol,
  PROTOCOL, DRAG });
window.vsDemo.ready = main();
