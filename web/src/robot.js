// One simulated robot on the page: an export's Sim and Policy and its episode so far (fall, pushes, the
// command it is sent after its own deadband). The page runs one, or two side by side that take the same
// command and the same pushes; each keeps its own state.

import { applyDeadband, toBody } from "./deploy.js";
import { pushSchedule } from "./scenario.js";

export const RECOVER_S = 2.0;  // [s] after a push ends without a fall, the indicator says "recovered"
export const RECOVERED_SHOWN_S = 5.0;  // [s] "recovered" stays up this long, then standing or walking again

export class Robot {
  constructor(mode, cfg, sim, policy) {
    Object.assign(this, { mode, cfg, sim, policy, sent: [0, 0, 0], held: null });
    this.reset();
  }

  reset() {
    this.sim.reset();
    this.policy.reset();
    Object.assign(this, { fell: false, fallTime: null, push: null, lastPush: null, last: null, vxHistory: [] });
  }

  dispose() {
    this.sim.dispose();
  }

  /** What this robot is sent for the visitor's `command`: below its export's safe band, standing (deploy.json). */
  setCommand(command) {
    const { command: sent, held } = applyDeadband(this.cfg, command);
    Object.assign(this, { sent, held });
  }

  /**
   * A push from tick `k`: `p` {force_n, angle_deg, duration_s, frame?, label?} (see scenario.pushSchedule), or
   * `live` (a drag): a function () -> [fx, fy, fz] N read every tick until endPush(). False once fallen.
   */
  startPush(p, k, live = null) {
    if (this.fell) return false;
    const dt = this.cfg.control_dt, info = { ...p, t: k * dt, startTick: k };
    if (live) this.push = { at: () => live(), stop: Infinity, info: { ...info, live: true }, live: true };
    else {
      const sched = pushSchedule({ frame: "heading", ...p, start_s: k * dt }, dt);
      this.push = { at: (kk, state) => sched.at(kk, state), stop: sched.stop, info };
    }
    return true;
  }

  /** End a live push at tick `k` (the drag let go); `peak` [N] the largest force it gave. */
  endPush(k, peak) {
    if (!this.push?.live) return;
    this.push.stop = k;
    this.push.info.force_n = Math.round(peak);
    this.finishPush(k);
  }

  finishPush(k) {
    if (this.push && k >= this.push.stop) {
      this.lastPush = { ...this.push.info, endTick: this.push.stop };
      this.push = null;
    }
  }

  /** One control tick from tick `k` (the policy, or damping only once fallen); `endless`: terrain follows. */
  async tick(k, endless = true) {
    const { sim, policy, cfg } = this;
    const state = sim.state();
    let step;
    if (this.fell) {  // deploy.json start.standup.procedure: to stop, kp = 0 and the stand-up kd (damping)
      const kd = cfg.start.standup.kd;
      step = { qTarget: state.q, kp: new Array(12).fill(0), kd: new Array(12).fill(kd), action: null };
    } else {
      step = await policy.step(state, this.sent);
    }
    const force = this.push && k < this.push.stop ? this.push.at(k, state) : null;
    sim.tick(step.qTarget, step.kp, step.kd, force);
    const d = sim.d;
    if (endless) sim.follow(d.qpos[0], d.qpos[1]);
    this.last = { ...step, force };
    this.vxHistory.push(toBody(sim.state().R, [d.qvel[0], d.qvel[1], d.qvel[2]])[0]);
    if (this.vxHistory.length > Math.round(1 / cfg.control_dt)) this.vxHistory.shift();
    if (!this.fell && sim.fallen()) Object.assign(this, { fell: true, fallTime: (k + 1) * cfg.control_dt });
    this.finishPush(k + 1);
  }

  /** Mean forward velocity over the last second [m/s]. */
  vx() {
    return this.vxHistory.length ? this.vxHistory.reduce((a, b) => a + b, 0) / this.vxHistory.length : 0;
  }

  /**
   * The indicator at tick `k`, [kind, text]: "fell"; "pushed" while a push acts and for RECOVER_S after it;
   * "recovered" for RECOVERED_SHOWN_S after that; else "standing" (a still command, or one below the safe
   * band: `held` says so) or "walking".
   */
  status(k) {
    const dt = this.cfg.control_dt;
    if (this.fell) return ["fell", `fell at t = ${this.fallTime.toFixed(2)} s — press Reset (R)`];
    const p = this.push?.info ?? this.lastPush;
    if (p) {
      const what = `${p.force_n} N ${p.live ? "drag" : "push"}${p.label ? ` (${p.label})` : ""} at t = ${p.t.toFixed(2)} s`;
      if (this.push) return ["pushed", this.push.live ? `pushing: dragged at ${p.t.toFixed(2)} s` : `pushing: ${what}`];
      const since = (k - this.lastPush.endTick) * dt;
      if (since < RECOVER_S) return ["pushed", `recovering from the ${what}…`];
      if (since < RECOVER_S + RECOVERED_SHOWN_S) return ["recovered", `recovered from the ${what}`];
    }
    const [vx, vy, yaw] = this.sent;
    if (vx === 0 && vy === 0 && yaw === 0) return ["standing", this.held ? "standing: the command is below the safe band" : "standing"];
    const speed = Math.hypot(vx, vy);
    return ["walking", speed > 0 ? `walking at ${speed.toFixed(1)} m/s` : `turning at ${yaw.toFixed(1)} rad/s`];
  }
}
