// One episode, as fast as the machine runs it (no rendering, no clock): the test hook's and the
// comparison's unit. Same order per control tick as vs_paper.sim2sim: observe, policy, set the push
// force, physics_substeps PD + physics steps, log, fall check (the episode ends at a fall).

import { toBody } from "./deploy.js";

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
