// MuJoCo's WebAssembly build through the page's Sim (src/sim.js), with no policy: PD toward fixed sinusoidal
// joint targets and one push, so tests/test_web.py can run the same in Python's mujoco and compare the
// physics alone. Reads {deploy, ticks, push: {start, stop, force}} as JSON on stdin; writes
// {version, qpos: [ticks][nq]} on stdout.

import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import loadMujoco from "mujoco-js";
import { checkDeploy } from "../src/deploy.js";
import { Sim } from "../src/sim.js";

const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "..", "..");
const chunks = [];
for await (const c of process.stdin) chunks.push(c);
const { deploy, ticks, push, kp, kd, amplitude } = JSON.parse(Buffer.concat(chunks).toString("utf8"));
const cfg = checkDeploy(deploy, "deploy.json");
const mujoco = await loadMujoco();
const sim = new Sim(mujoco, fs.readFileSync(path.join(ROOT, cfg.model.file), "utf8"), cfg);
const qpos = [];
for (let k = 0; k < ticks; k++) {
  const target = cfg.default_joint_pos.map((q, j) => q + amplitude * Math.sin(0.05 * k + j));
  const force = k >= push.start && k < push.stop ? push.force : null;
  sim.tick(target, new Array(12).fill(kp), new Array(12).fill(kd), force);
  qpos.push(Array.from(sim.d.qpos));
}
process.stdout.write(JSON.stringify({ version: mujoco.mj_versionString(), qpos }));
