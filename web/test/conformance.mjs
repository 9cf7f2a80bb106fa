// The page's control law (src/deploy.js) on given inputs, for tests/test_web.py to compare with the Python
// clients case by case: reads {mode: {cfg, cases: [{qpos, qvel, command, last_action, action}]}} as JSON
// on stdin, writes {mode: [{obs, q_target, kp, kd, tau, fallen}]} as JSON on stdout.

import { checkDeploy, fallen, observation, pdTorques, readState, targetsAndGains } from "../src/deploy.js";

const chunks = [];
for await (const c of process.stdin) chunks.push(c);
const input = JSON.parse(Buffer.concat(chunks).toString("utf8"));
const out = {};
for (const [mode, { cfg, cases }] of Object.entries(input)) {
  checkDeploy(cfg, `${mode}/deploy.json`);
  out[mode] = cases.map(({ qpos, qvel, command, last_action: last, action }) => {
    const state = readState(cfg, qpos, qvel);
    const obs = observation(cfg, state, command, Float32Array.from(last));
    const { qTarget, kp, kd } = targetsAndGains(cfg, Float32Array.from(action));
    return { obs: Array.from(obs), q_target: qTarget, kp, kd, tau: pdTorques(cfg, qTarget, kp, kd, state.q, state.dq),
      fallen: fallen(state) };
  });
}
process.stdout.write(JSON.stringify(out));
