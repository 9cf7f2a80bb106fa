// The deploy.json control law, in plain JavaScript (no DOM, no MuJoCo, no ONNX): check an export, build
// the observation from the robot state, turn the network's action into (q_target, kp, kd), tell a fall.
// It follows deploy.json's own field descriptions, as examples/deploy_loop.py does in Python. Arithmetic
// that the Python clients do in float32 is rounded to float32 here (Math.fround after every operation),
// so the same state gives the same observation and gains bit for bit.

import { ExportError, need, reader } from "./check.js";

export const FORMAT = "vs_paper.deploy/3";

const f32 = Math.fround;

export { ExportError };

/**
 * Check every part of deploy.json (already parsed) that the page reads, with its type and size; throws
 * ExportError naming the file and the field. `where` is the file's path (e.g. "export/PLS/deploy.json").
 */
export function checkDeploy(cfg, where) {
  need(cfg && typeof cfg === "object" && !Array.isArray(cfg), `${where}: not a JSON object`);
  const r = reader(cfg, where);
  need(cfg.format === FORMAT, `${where}: format is ${JSON.stringify(cfg.format)}; this page reads ${FORMAT}`);
  for (const k of ["policy", "policy_sha256", "onnx_input", "onnx_output", "model.sha256"]) r.str(k);
  const dt = r.num("control_dt", { gt: 0 }), pdt = r.num("sim_physics_dt", { gt: 0 }), subs = r.int("physics_substeps", 1);
  need(Math.round(dt / pdt) === subs, `${where}: physics_substeps ${subs} != control_dt / sim_physics_dt = ${Math.round(dt / pdt)}`);
  r.nums("default_joint_pos", 12);
  r.nums("torque_limits", 12);
  const soft = r.list("soft_joint_limits", 12);
  soft.forEach((_, j) => r.range(`soft_joint_limits.${j}`));
  const nq = r.int("model.nq", 7), nv = r.int("model.nv", 6);
  r.int("model.nu", 12);
  r.nums("start.sim_qpos", nq);
  r.nums("start.sim_qvel", nv);
  r.num("start.standup.kd", { min: 0 });
  const motors = r.list("model.joint_motors", 12);
  motors.forEach((_, j) => ["index", "qpos_index", "qvel_index"].forEach((k) => r.int(`model.joint_motors.${j}.${k}`)));
  r.list("model.sim_only_actuators").forEach((_, i) => r.int(`model.sim_only_actuators.${i}.index`));
  r.list("joint_order", 12);
  for (const lim of ["vx", "vy", "yaw_rate"]) {
    const [lo, hi] = r.range(`command_limits.${lim}`);
    need(lo <= 0 && hi >= 0, `${where}: command_limits.${lim} is [${lo}, ${hi}]; it must include 0 (standing still)`);
  }
  for (const k of ["speed_mps", "yaw_rate"]) {  // null: no band was shown safe
    if (r.any(`command_deadband.${k}`) !== null) r.num(`command_deadband.${k}`, { min: 0 });
  }
  const obsSize = r.int("observation.size", 1), actSize = r.int("action.size", 12);
  let end = 0;
  r.list("observation.layout").forEach((b, i) => {
    const p = `observation.layout.${i}`, name = r.str(`${p}.name`), start = r.int(`${p}.start`), stop = r.int(`${p}.stop`);
    r.num(`${p}.scale`);
    need(start === end && stop > start, `${where}: observation.layout block "${name}" is not contiguous`);
    need(name in BLOCK_SIZES || name === "last_action", `${where}: unknown observation block "${name}"`);
    const want = name === "last_action" ? actSize : BLOCK_SIZES[name];
    need(stop - start === want, `${where}: observation block "${name}" has ${stop - start} entries, want ${want} (action.size ${actSize})`);
    end = stop;
  });
  need(end === obsSize, `${where}: observation.layout covers ${end} entries but observation.size is ${obsSize}`);
  const [t0, t1] = r.nums("action.target_slice", 2);
  need(t1 - t0 === 12 && t0 >= 0 && t1 <= actSize, `${where}: action.target_slice [${t0}, ${t1}] must be 12 entries within action.size ${actSize}`);
  r.nums("action.target_scale", 12);
  const kind = r.any("action.stiffness.kind");
  need(["fixed", "grouped", "outer"].includes(kind), `${where}: action.stiffness.kind ${JSON.stringify(kind)} is not fixed, grouped or outer`);
  if (kind === "fixed") {
    r.num("action.stiffness.kp", { gt: 0 });
    r.num("action.stiffness.kd", { min: 0 });
  } else {
    r.num("action.stiffness.p_gain", { gt: 0 });
    r.num("action.stiffness.kd_factor", { min: 0 });
    r.range("action.stiffness.kp_range", true);
    const rows = r.list("action.stiffness.membership");
    rows.forEach((_, g) => r.nums(`action.stiffness.membership.${g}`, 12));
    if (kind === "outer") r.int("action.stiffness.n_rows", 1);
    const [s0, s1] = r.nums("action.stiffness_slice", 2);
    need(s0 >= 0 && s1 <= actSize && s1 - s0 === rows.length,
      `${where}: action.stiffness_slice [${s0}, ${s1}] does not fit action.size ${actSize} and ${rows.length} membership rows`);
    if ("group_names" in cfg.action.stiffness) r.list("action.stiffness.group_names", rows.length);
  }
  return cfg;
}

/**
 * deploy.json command_deadband on `command` [vx m/s, vy m/s, yaw rate rad/s], as vs_paper.deploy.apply_deadband:
 * {command: what to send, held: why it differs (text for the user) or null}. vx = vy = 0 where
 * 0 < |(vx, vy)| < speed_mps, yaw rate = 0 where 0 < |yaw rate| < yaw_rate: slower than the policy was shown
 * to move without falling in its slow-command check, so it stands instead; a null bound leaves its part.
 */
export function applyDeadband(cfg, command) {
  const band = cfg.command_deadband, cmd = [...command], held = [], limits = [];
  const v = Math.hypot(cmd[0], cmd[1]), w = Math.abs(cmd[2]);
  if (band.speed_mps !== null && v > 0 && v < band.speed_mps) {
    cmd[0] = cmd[1] = 0;
    held.push(`walking at ${v.toFixed(2)} m/s`);
    limits.push(`walking from ${band.speed_mps} m/s`);
  }
  if (band.yaw_rate !== null && w > 0 && w < band.yaw_rate) {
    cmd[2] = 0;
    held.push(`turning at ${w.toFixed(2)} rad/s`);
    limits.push(`turning from ${band.yaw_rate} rad/s`);
  }
  if (!held.length) return { command: cmd, held: null };
  return { command: cmd, held: `${held.join(" and ")} is slower than the ${cfg.mode ?? ""} policy was shown to move ` +
    `without falling in simulation (${limits.join(", ")}; deploy.json command_deadband): it stands still instead` };
}

const BLOCK_SIZES = {
  base_lin_vel: 3, base_ang_vel: 3, projected_gravity: 3, joint_pos_minus_default: 12, joint_vel: 12, command: 3,
};

/** R(q) row-major [9], body -> world, from a unit quaternion (w, x, y, z); MuJoCo's mju_quat2Mat formula. */
export function quatToMat(w, x, y, z) {
  if (w === 1 && x === 0 && y === 0 && z === 0) return [1, 0, 0, 0, 1, 0, 0, 0, 1];
  const q00 = w * w, q01 = w * x, q02 = w * y, q03 = w * z;
  const q11 = x * x, q12 = x * y, q13 = x * z, q22 = y * y, q23 = y * z, q33 = z * z;
  return [
    q00 + q11 - q22 - q33, 2 * (q12 - q03), 2 * (q13 + q02),
    2 * (q12 + q03), q00 - q11 + q22 - q33, 2 * (q23 - q01),
    2 * (q13 - q02), 2 * (q23 + q01), q00 - q11 - q22 + q33,
  ];
}

/** R^T v for a row-major R [9]: a world vector in the body frame. */
export function toBody(R, v) {
  return [
    R[0] * v[0] + R[3] * v[1] + R[6] * v[2],
    R[1] * v[0] + R[4] * v[1] + R[7] * v[2],
    R[2] * v[0] + R[5] * v[1] + R[8] * v[2],
  ];
}

/**
 * What the robot measures, from MuJoCo's qpos [19] / qvel [18] (free joint first, then the 12 joints in
 * joint_order, which model.joint_motors maps): q, dq [12] (rad, rad/s), quat (w, x, y, z), gyro [3] (rad/s,
 * body frame), lin_vel [3] (m/s, body frame: sim only, a state estimator on a robot), R [9] body -> world.
 */
export function readState(cfg, qpos, qvel) {
  const R = quatToMat(qpos[3], qpos[4], qpos[5], qpos[6]);
  const motors = cfg.model.joint_motors;
  return {
    q: motors.map((j) => qpos[j.qpos_index]),
    dq: motors.map((j) => qvel[j.qvel_index]),
    quat: [qpos[3], qpos[4], qpos[5], qpos[6]],
    gyro: [qvel[3], qvel[4], qvel[5]],
    lin_vel: toBody(R, [qvel[0], qvel[1], qvel[2]]),
    height: qpos[2],
    R,
  };
}

/**
 * The network input [observation.size] (Float32Array): each layout block times its scale, in layout order,
 * both rounded to float32 first as the Python clients do. `command` (vx m/s, vy m/s, yaw rate rad/s),
 * `lastAction` [action.size]. Blind exports get zeros for base_lin_vel. The ONNX graph clips.
 */
export function observation(cfg, state, command, lastAction) {
  const R = state.R;
  const blocks = {
    base_lin_vel: cfg.observation.blind ? [0, 0, 0] : state.lin_vel,
    base_ang_vel: state.gyro,
    projected_gravity: [-R[6], -R[7], -R[8]],  // R^T (0, 0, -1)
    joint_pos_minus_default: state.q.map((q, i) => q - cfg.default_joint_pos[i]),
    joint_vel: state.dq,
    last_action: lastAction,
    command,
  };
  const obs = new Float32Array(cfg.observation.size);
  for (const b of cfg.observation.layout) {
    const v = blocks[b.name], s = f32(b.scale);
    for (let i = 0; i < b.stop - b.start; i++) obs[b.start + i] = f32(f32(v[i]) * s);
  }
  return obs;
}

/**
 * (qTarget, kp, kd), each [12] in joint_order (rad, N·m/rad, N·m·s/rad), from the raw action
 * [action.size], by deploy.json's action.target_formula and action.stiffness rule, in float32.
 * `clipTargets`: clip to soft_joint_limits, as training and sim2sim do.
 */
export function targetsAndGains(cfg, action, clipTargets = true) {
  const a = cfg.action, t0 = a.target_slice[0];
  const qTarget = new Array(12), kp = new Array(12), kd = new Array(12);
  for (let j = 0; j < 12; j++) {
    let q = f32(f32(cfg.default_joint_pos[j]) + f32(f32(action[t0 + j]) * f32(a.target_scale[j])));
    if (clipTargets) {
      const [lo, hi] = cfg.soft_joint_limits[j];
      q = Math.min(Math.max(q, f32(lo)), f32(hi));
    }
    qTarget[j] = q;
  }
  const st = a.stiffness;
  if (st.kind === "fixed") {
    kp.fill(f32(st.kp));
    kd.fill(f32(st.kd));
    return { qTarget, kp, kd };
  }
  const s = Array.from(action.slice(a.stiffness_slice[0], a.stiffness_slice[1]), f32);
  const w = st.membership;
  const dot = (vals, rows, j) => {  // sum_g vals[g] * w[rows[g]][j] in float32, in row order
    let acc = 0;
    for (let g = 0; g < vals.length; g++) acc = f32(acc + f32(vals[g] * f32(w[rows[g]][j])));
    return acc;
  };
  const pg = f32(st.p_gain), [lo, hi] = st.kp_range;
  for (let j = 0; j < 12; j++) {
    let k;
    if (st.kind === "grouped") {  // kp_j = p_gain (1 + 0.5 s . w_j)
      k = f32(pg * f32(1 + f32(0.5 * dot(s, s.map((_, g) => g), j))));
    } else {  // outer: kp_j = p_gain (0.5 + l[row of j] c[column of j]), l, c = 0.5 s + 0.5
      const n = st.n_rows, half = (v) => f32(f32(0.5 * v) + 0.5);
      const l = dot(s.slice(0, n).map(half), [...Array(n).keys()], j);
      const c = dot(s.slice(n).map(half), [...Array(s.length - n).keys()].map((g) => g + n), j);
      k = f32(pg * f32(0.5 + f32(l * c)));
    }
    kp[j] = Math.min(Math.max(k, f32(lo)), f32(hi));
    kd[j] = f32(f32(st.kd_factor) * f32(Math.sqrt(kp[j])));
  }
  return { qTarget, kp, kd };
}

/**
 * Joint torques [12] for one physics step: clip(kp (q_target - q) - kd dq, ±torque_limits), in double,
 * as the motor drivers (and sim2sim) compute them at the physics rate.
 */
export function pdTorques(cfg, qTarget, kp, kd, q, dq) {
  const tau = new Array(12);
  for (let j = 0; j < 12; j++) {
    const lim = cfg.torque_limits[j];
    tau[j] = Math.min(Math.max(kp[j] * (qTarget[j] - q[j]) - kd[j] * dq[j], -lim), lim);
  }
  return tau;
}

/** A fall, as vs_paper.sim2sim tells it: trunk z axis tilted past ~73° (R[2,2] < 0.3) or trunk below 0.12 m. */
export function fallen(state) {
  return state.R[8] < 0.3 || state.height < 0.12;
}
