// Plain MuJoCo (the official WebAssembly build) standing in for the Go2, run the way deploy.json says
// and vs_paper.sim2sim does: every collision sphere touches the floor, the PD law at the physics rate with
// the torque clip, physics_substeps steps per control tick, pushes as a world-frame force on the trunk.

import { ExportError, fallen, pdTorques, readState } from "./deploy.js";

/** sha256 of bytes (ArrayBuffer or view) as lowercase hex (Web Crypto: https or localhost only). */
export async function sha256Hex(bytes) {
  const subtle = globalThis.crypto?.subtle;
  if (!subtle) throw new ExportError("this page needs Web Crypto (serve it over https or from localhost) to check the export's sha256");
  const h = new Uint8Array(await subtle.digest("SHA-256", bytes));
  return Array.from(h, (b) => b.toString(16).padStart(2, "0")).join("");
}

export class Sim {
  /**
   * `mujoco`: the loaded mujoco-js module; `xml`: the MJCF text (assets/go2.xml); `cfg`: a checked
   * deploy.json; `payloadKg` [kg] added to the trunk's mass, as vs_paper.sim2sim's payload scenario does.
   * Throws ExportError if the model is not the one deploy.json was trained on.
   */
  constructor(mujoco, xml, cfg, xmlName = "go2.xml", payloadKg = 0, tile = null) {
    this.mj = mujoco;
    this.cfg = cfg;
    const dir = "/vs_paper";
    if (!mujoco.FS.analyzePath(dir).exists) mujoco.FS.mkdir(dir);
    const path = `${dir}/${xmlName}`;
    mujoco.FS.writeFile(path, xml);
    try {
      this.m = mujoco.MjModel.loadFromXML(path);
    } catch (e) {
      throw new ExportError(`${xmlName}: MuJoCo could not load it (${e?.message ?? e})`);
    }
    const m = this.m;
    if (Math.abs(m.opt.timestep - cfg.sim_physics_dt) > 1e-12) {
      throw new ExportError(`${xmlName}: timestep ${m.opt.timestep} s but deploy.json sim_physics_dt is ${cfg.sim_physics_dt} s`);
    }
    if (m.nq !== cfg.model.nq || m.nv !== cfg.model.nv || m.nu !== cfg.model.nu) {
      throw new ExportError(`${xmlName}: nq/nv/nu ${m.nq}/${m.nv}/${m.nu}, deploy.json model says ${cfg.model.nq}/${cfg.model.nv}/${cfg.model.nu}`);
    }
    this.d = new mujoco.MjData(m);
    this.trunk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY.value, "trunk");
    if (this.trunk < 0) throw new ExportError(`${xmlName}: no body named "trunk" to push`);
    m.body_mass[this.trunk] += payloadKg;
    this.act = cfg.model.joint_motors.map((j) => j.index);
    this.simOnly = cfg.model.sim_only_actuators.map((a) => a.index);
    this.terrain = tile ? this.terrainOf(tile) : null;
    this.reset();
  }

  /**
   * The world's fixed geoms but the floor (the rough terrain's steps) and the patch `tile` {x: [lo, hi],
   * y: [lo, hi]} [m] their centres fill, for follow().
   */
  terrainOf(tile) {
    const m = this.m, geoms = [];
    for (let g = 0; g < m.ngeom; g++) if (m.geom_bodyid[g] === 0 && m.geom_type[g] !== 0) geoms.push(g);  // 0: mjGEOM_PLANE
    const base = geoms.map((g) => [m.geom_pos[3 * g], m.geom_pos[3 * g + 1]]);
    return { tile, geoms, base, flags: m.opt.disableflags, moved: 0 };
  }

  /**
   * Endless terrain: each step whose centre has left the patch placed at the robot (x, y) [m] (tile.x, tile.y
   * around it, the patch as it lies around the start) moves by whole patch periods back into it, so the
   * robot always walks on the same pattern, repeated. A step moves only where it is at least the patch's
   * near edge (1 m) away, never under a foot. MuJoCo's midphase keeps a tree of the world's geoms built at
   * compile time, which a moved geom would leave stale (contacts with it are then missed): it is switched
   * off once a step moves (the same contacts, found without the tree). Returns how many steps moved.
   */
  follow(x, y) {
    const t = this.terrain;
    if (!t) return 0;
    const m = this.m, [x0, x1] = t.tile.x, [y0, y1] = t.tile.y, px = x1 - x0, py = y1 - y0;
    let n = 0;
    for (const g of t.geoms) {
      const cx = m.geom_pos[3 * g], cy = m.geom_pos[3 * g + 1];
      const nx = cx - px * Math.floor((cx - x - x0) / px), ny = cy - py * Math.floor((cy - y - y0) / py);
      if (nx === cx && ny === cy) continue;
      if (!n && !t.moved) m.opt.disableflags = t.flags | this.mj.mjtDisableBit.mjDSBL_MIDPHASE.value;
      m.geom_pos[3 * g] = nx;
      m.geom_pos[3 * g + 1] = ny;
      n++;
    }
    t.moved += n;
    return n;
  }

  /** Back to deploy.json start.sim_qpos / sim_qvel at rest (fresh solver warm start, no applied force). */
  reset() {
    const { mj, m, d, cfg } = this;
    if (this.terrain?.moved) {  // the terrain as it lies around the start, as sim2sim has it
      this.terrain.geoms.forEach((g, i) => { [m.geom_pos[3 * g], m.geom_pos[3 * g + 1]] = this.terrain.base[i]; });
      m.opt.disableflags = this.terrain.flags;
      this.terrain.moved = 0;
    }
    mj.mj_resetData(m, d);
    d.qpos.set(cfg.start.sim_qpos);
    d.qvel.set(cfg.start.sim_qvel);
    mj.mj_forward(m, d);
    this.time = 0;
  }

  state() {
    return readState(this.cfg, this.d.qpos, this.d.qvel);
  }

  /**
   * One control tick: hold (qTarget, kp, kd) for physics_substeps steps, PD + torque clip at every step;
   * `force` [fx, fy, fz] N in the world frame acts on the trunk's centre of mass for the whole tick.
   */
  tick(qTarget, kp, kd, force = null) {
    const { mj, m, d, cfg } = this;
    const xfrc = d.xfrc_applied, base = 6 * this.trunk;
    for (let i = 0; i < 3; i++) xfrc[base + i] = force ? force[i] : 0;
    const ctrl = d.ctrl;
    for (const i of this.simOnly) ctrl[i] = 0;
    const motors = cfg.model.joint_motors;
    for (let s = 0; s < cfg.physics_substeps; s++) {
      const qpos = d.qpos, qvel = d.qvel;
      const tau = pdTorques(cfg, qTarget, kp, kd, motors.map((j) => qpos[j.qpos_index]), motors.map((j) => qvel[j.qvel_index]));
      const c = d.ctrl;
      for (let j = 0; j < 12; j++) c[this.act[j]] = tau[j];
      mj.mj_step(m, d);
    }
    this.time += cfg.control_dt;
    const qpos = d.qpos;
    for (let i = 0; i < qpos.length; i++) {
      if (!Number.isFinite(qpos[i])) throw new Error(`MuJoCo state became NaN at t = ${this.time.toFixed(2)} s`);
    }
  }

  fallen() {
    return fallen(this.state());
  }

  /**
   * Everything the next mj_step reads (qpos, qvel, the solver's warm start, ctrl, applied forces, time), so
   * restore() continues exactly as the saved run would: push trials share their walk up to the push.
   */
  save() {
    const d = this.d;
    return { qpos: Float64Array.from(d.qpos), qvel: Float64Array.from(d.qvel), warm: Float64Array.from(d.qacc_warmstart),
      ctrl: Float64Array.from(d.ctrl), xfrc: Float64Array.from(d.xfrc_applied), t: d.time, time: this.time };
  }

  restore(s) {
    const d = this.d;
    d.qpos.set(s.qpos);
    d.qvel.set(s.qvel);
    d.qacc_warmstart.set(s.warm);
    d.ctrl.set(s.ctrl);
    d.xfrc_applied.set(s.xfrc);
    d.time = s.t;
    this.time = s.time;
  }

  dispose() {
    this.d?.delete();
    this.m?.delete();
  }
}
