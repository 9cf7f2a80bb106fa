// One episode, as fast as the machine runs it (no rendering, no clock): the test hook's and the
// comparison's unit. Same order per control tick as vs_paper.sim2sim: observe, policy, set the push
// force, physics_substeps PD + physics steps, log, fall check (the episode ends at a fall).

import { ExportError, toBody } from "./deploy.js";

/** The page's scenarios, as vs_paper.sim2sim's: flat; rough (its step boxes); payload (+5 kg on the trunk). */
export const SCENARIOS = {
  flat: { payloadKg: 0, note: "the flat floor of training" },
  rough: { payloadKg: 0, note: "sim2sim's rough terrain: {steps} steps of 0.5–4 cm around the start (never seen in training); walk forward onto them" },
  payload: { payloadKg: 5, note: "+5 kg on the trunk (the orange box), as sim2sim's payload scenario; training saw −1 to +3 kg" },
};

/**
 * The MJCF text for `scenario`: go2.xml as it is, or with the rough terrain's step geoms (web/rough_terrain.json,
 * {anchor, lines}) put before the floor geom as sim2sim.rough_terrain_xml does.
 */
export function scenarioXml(xml, scenario, terrain) {
  if (scenario !== "rough") return xml;
  const where = "rough_terrain.json";
  if (!terrain || typeof terrain.anchor !== "string" || !Array.isArray(terrain.lines) || !terrain.lines.length) {
    throw new ExportError(`${where}: want {anchor, tile, lines: [MJCF geom lines]} (made by scripts/web_rough_terrain.py)`);
  }
  for (const k of ["x", "y"]) {
    const r = terrain.tile?.[k];
    if (!Array.isArray(r) || r.length !== 2 || !(r[0] < r[1])) {
      throw new ExportError(`${where}: tile.${k} is ${JSON.stringify(r)}; want [low, high] [m] (rerun scripts/web_rough_terrain.py)`);
    }
  }
  if (!xml.includes(terrain.anchor)) throw new ExportError(`assets/go2.xml has no ${terrain.anchor} (${where} anchor) to put the terrain before`);
  return xml.replace(terrain.anchor, `${terrain.lines.join("\n    ")}\n    ${terrain.anchor}`);
}

/**
 * A push: `force_n` [N] toward `angle_deg` for `duration_s` from `start_s` [s] (rounded to control ticks).
 * `frame` "world": 0° = +x, 90° = +y; "heading": relative to the trunk's heading when the push starts
 * (90° = toward the robot's left). Returns {start, stop (control-tick indices), at(k, state) -> [fx, fy, 0]}.
 */
export function pushSchedule(push, controlDt) {
  if (!push) return null;
  const { force_n, angle_deg, duration_s, start_s, frame = "heading" } = push;
  for (const [k, v] of Object.entries({ force_n, angle_deg, duration_s, start_s })) {
    if (!Number.isFinite(v)) throw new Error(`push.${k} = ${v}: must be a finite number`);
  }
  if (force_n < 0 || duration_s <= 0) throw new Error(`push: force ${force_n} N, duration ${duration_s} s; want force >= 0, duration > 0`);
  if (frame !== "world" && frame !== "heading") throw new Error(`push.frame ${JSON.stringify(frame)}: "world" or "heading"`);
  const start = Math.round(start_s / controlDt), stop = start + Math.max(1, Math.round(duration_s / controlDt));
  let dir = null;
  return {
    start, stop,
    at(k, state) {
      if (k < start || k >= stop) return null;
      if (dir === null) {
        let a = (angle_deg * Math.PI) / 180;
        if (frame === "heading") a += Math.atan2(state.R[3], state.R[0]);  // trunk yaw
        dir = [Math.cos(a), Math.sin(a)];
      }
      return [force_n * dir[0], force_n * dir[1], 0];
    },
  };
}

/**
 * Run `seconds` from deploy.json's start state. `command` [vx, vy, yaw rate]; `push` see pushSchedule;
 * `log`: keep per-tick arrays. Returns {fell, fall_time, vx_mean (mean body-frame forward velocity, m/s),
 * ticks, t_end, push_window [start, stop] ticks, first_obs (the first network input), and with `log`:
 * qpos, qvel, action, kp, vx (per tick, after it)}.
 */
export async function runScenario(sim, policy, { seconds = 8, command = [0.5, 0, 0], push = null, log = true } = {}) {
  const cfg = sim.cfg, steps = Math.round(seconds / cfg.control_dt);
  sim.reset();
  policy.reset();
  const sched = pushSchedule(push, cfg.control_dt);
  const out = { qpos: [], qvel: [], action: [], kp: [], vx: [] };
  let firstObs = null;
  let fell = false, fallTime = null, vxSum = 0, k = 0;
  for (; k < steps; k++) {
    const state = sim.state();
    const { obs, action, qTarget, kp, kd } = await policy.step(state, command);
    if (k === 0) firstObs = Array.from(obs);
    sim.tick(qTarget, kp, kd, sched ? sched.at(k, state) : null);
    const after = sim.state(), d = sim.d;
    const vx = toBody(after.R, [d.qvel[0], d.qvel[1], d.qvel[2]])[0];
    vxSum += vx;
    if (log) {
      out.vx.push(vx);
      out.qpos.push(Array.from(d.qpos));
      out.qvel.push(Array.from(d.qvel));
      out.action.push(Array.from(action));
      out.kp.push(Array.from(kp));
    }
    if (sim.fallen()) {
      fell = true;
      fallTime = (k + 1) * cfg.control_dt;
      k++;
      break;
    }
  }
  const res = { fell, fall_time: fallTime, vx_mean: vxSum / k, ticks: k, t_end: k * cfg.control_dt,
    push_window: sched ? [sched.start, sched.stop] : null, first_obs: firstObs };
  return log ? { ...res, ...out } : res;
}

/**
 * The same push at several start times, each from deploy.json's start state walking at `command`: does the
 * robot stay up until `after_s` [s] past the push's end? The walk up to the earliest time is run once and
 * restored for each trial (Sim.save/restore and the policy's last action), so a trial is the episode a fresh
 * run with that push would give, tick for tick. `push` {force_n, angle_deg, duration_s, frame} (see
 * pushSchedule; start_s comes from `times` [s]). Returns [{t, fell, fall_time (s from the
 * episode's start), ticks, qpos_end [nq]}].
 */
export async function pushTrials(sim, policy, { command = [0.5, 0, 0], push, times, after_s = 5 }) {
  const dt = sim.cfg.control_dt, first = Math.round(Math.min(...times) / dt);
  sim.reset();
  policy.reset();
  for (let k = 0; k < first; k++) {
    const state = sim.state();
    const { qTarget, kp, kd } = await policy.step(state, command);
    sim.tick(qTarget, kp, kd, null);
    if (sim.fallen()) return times.map((t) => ({ t, fell: true, fall_time: (k + 1) * dt, walk_fell: true }));
  }
  const saved = sim.save(), lastAction = Float32Array.from(policy.lastAction);
  const out = [];
  for (const t of times) {
    sim.restore(saved);
    policy.lastAction = Float32Array.from(lastAction);
    const sched = pushSchedule({ ...push, start_s: t }, dt), end = sched.stop + Math.round(after_s / dt);
    let fell = false, k = first;
    for (; k < end && !fell; k++) {
      const state = sim.state();
      const { qTarget, kp, kd } = await policy.step(state, command);
      sim.tick(qTarget, kp, kd, sched.at(k, state));
      fell = sim.fallen();
    }
    out.push({ t, fell, fall_time: fell ? k * dt : null, ticks: k, qpos_end: Array.from(sim.d.qpos) });
  }
  return out;
}
