// deploy.json + policy.onnx -> the 50 Hz policy step, with ONNX Runtime Web: checks the ONNX file against
// deploy.json (sha256, input and output sizes) before the robot moves, then maps state -> (q_target, kp, kd).

import { ExportError, observation, targetsAndGains } from "./deploy.js";
import { sha256Hex } from "./sim.js";

export class Policy {
  /** Use `await Policy.create(ort, cfg, onnxBytes, where)`; `where` names the export folder in messages. */
  static async create(ort, cfg, onnxBytes, where) {
    const file = `${where}/${cfg.policy}`;
    const sha = await sha256Hex(onnxBytes);
    if (sha !== cfg.policy_sha256) {
      throw new ExportError(`${file} does not match deploy.json policy_sha256 (file ${sha.slice(0, 12)}..., ` +
        `deploy.json ${String(cfg.policy_sha256).slice(0, 12)}...): the export is stale or mixed up; re-export it`);
    }
    let session;
    try {
      session = await ort.InferenceSession.create(new Uint8Array(onnxBytes), { executionProviders: ["wasm"] });
    } catch (e) {
      throw new ExportError(`${file}: ONNX Runtime could not load it (${e?.message ?? e})`);
    }
    const p = new Policy(ort, cfg, session);
    if (!session.inputNames.includes(cfg.onnx_input) || !session.outputNames.includes(cfg.onnx_output)) {
      throw new ExportError(`${file} has inputs [${session.inputNames}] and outputs [${session.outputNames}]; ` +
        `deploy.json names onnx_input "${cfg.onnx_input}" and onnx_output "${cfg.onnx_output}"`);
    }
    // the network's declared sizes, then one zero observation through it: both must be deploy.json's
    const dim = (meta, name) => meta?.find((v) => v.name === name)?.shape?.at(-1);
    const nIn = dim(session.inputMetadata, cfg.onnx_input), nOut = dim(session.outputMetadata, cfg.onnx_output);
    if ((Number.isInteger(nIn) && nIn !== cfg.observation.size) || (Number.isInteger(nOut) && nOut !== cfg.action.size)) {
      throw new ExportError(`${file} maps ${nIn} observations to ${nOut} actions, but deploy.json says observation.size ` +
        `${cfg.observation.size}, action.size ${cfg.action.size}: deploy.json and policy.onnx come from different exports`);
    }
    let out;
    try {
      out = await p.act(new Float32Array(cfg.observation.size));
    } catch (e) {
      throw new ExportError(`${file} does not take an observation of deploy.json observation.size ` +
        `${cfg.observation.size} (${e?.message ?? e})`);
    }
    if (out.length !== cfg.action.size) {
      throw new ExportError(`${file} outputs ${out.length} actions but deploy.json action.size is ${cfg.action.size}`);
    }
    return p;
  }

  constructor(ort, cfg, session) {
    this.ort = ort;
    this.cfg = cfg;
    this.session = session;
    this.lastAction = new Float32Array(cfg.action.size);
  }

  /** Hand-over: the first observation sees a zero previous action, as in training. */
  reset() {
    this.lastAction.fill(0);
  }

  async act(obs) {
    const feeds = { [this.cfg.onnx_input]: new this.ort.Tensor("float32", obs, [1, obs.length]) };
    const res = await this.session.run(feeds);
    return res[this.cfg.onnx_output].data;
  }

  /** state (see deploy.readState), command [3] -> {obs, action, qTarget, kp, kd}. */
  async step(state, command) {
    const obs = observation(this.cfg, state, command, this.lastAction);
    const action = Float32Array.from(await this.act(obs));
    const { qTarget, kp, kd } = targetsAndGains(this.cfg, action);
    this.lastAction = action;
    return { obs, action, qTarget, kp, kd };
  }
}
