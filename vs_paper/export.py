"""Export a trained policy for a robot: ``policy.onnx`` + ``deploy.json`` (SPEC §11).

``policy.onnx``: input ``obs`` float32 ``[N, obs_size]`` (built and scaled as ``deploy.json`` says),
output ``action`` float32 ``[N, action_size]`` = tanh(actor(clip(obs, ±100))), the deterministic action.
``deploy.json`` holds everything a robot-side 50 Hz loop needs: observation layout and scales, action
layout, how to turn the action into joint targets, Kp and Kd, the joint order and its Unitree SDK
motor indices, default pose, torque limits and rates. :func:`DeployedPolicy` is such a loop's core,
written against ``deploy.json`` alone (it imports nothing else from vs_paper).
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from vs_paper import control, go2, stiffness
from vs_paper.env import OBS_CLIP, OBS_SCALES

SDK_MOTOR_INDEX = {name: i for i, name in enumerate(go2.JOINT_NAMES)}  # Unitree SDK order = ours (SPEC §11)


def to_onnx(params: dict, path: str | os.PathLike, obs_size: int) -> Path:
    """Write the actor as an ONNX graph (Clip → residual MLP with ELU → Tanh)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    nodes, inits = [], []

    def dense(name, p, x):
        inits.append(numpy_helper.from_array(np.asarray(p["w"], np.float32), f"{name}_w"))
        inits.append(numpy_helper.from_array(np.asarray(p["b"], np.float32), f"{name}_b"))
        nodes.append(helper.make_node("Gemm", [x, f"{name}_w", f"{name}_b"], [f"{name}_y"]))
        return f"{name}_y"

    def elu(x, name):
        nodes.append(helper.make_node("Elu", [x], [name], alpha=1.0))
        return name

    a = params["actor"]
    inits += [numpy_helper.from_array(np.float32(-OBS_CLIP), "clip_lo"),
              numpy_helper.from_array(np.float32(OBS_CLIP), "clip_hi")]
    nodes.append(helper.make_node("Clip", ["obs", "clip_lo", "clip_hi"], ["obs_c"]))
    h = elu(dense("inp", a["inp"], "obs_c"), "h0")
    for i, blk in enumerate(a["blocks"]):
        y = dense(f"b{i}_l2", blk["l2"], elu(dense(f"b{i}_l1", blk["l1"], h), f"b{i}_e"))
        nodes.append(helper.make_node("Add", [h, y], [f"b{i}_s"]))
        h = elu(f"b{i}_s", f"h{i + 1}")
    out = dense("out", a["out"], h)
    nodes.append(helper.make_node("Tanh", [out], ["action"]))
    n_act = int(np.shape(a["out"]["b"])[0])
    graph = helper.make_graph(
        nodes, "vs_paper_actor",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", obs_size])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["N", n_act])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="vs_paper")
    model.ir_version = 8
    onnx.checker.check_model(model)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(path))
    return path


def deploy_config(mode: str, obs_size: int, blind: bool, meta: dict | None = None, onnx_sha256: str = "") -> dict:
    """The ``deploy.json`` dictionary for a policy of ``mode``."""
    m = stiffness.get_mode(mode)
    a = m.action_size
    blocks = [
        ("base_lin_vel", 3, OBS_SCALES["lin_vel"], "m/s", "body frame, trunk origin; ZERO on hardware" if blind
         else "body frame, trunk origin (needs a state estimator on hardware)"),
        ("base_ang_vel", 3, OBS_SCALES["ang_vel"], "rad/s", "IMU gyroscope, body frame"),
        ("projected_gravity", 3, 1.0, "-", "R(q_imu)^T (0, 0, -1), IMU quaternion (w, x, y, z)"),
        ("joint_pos_minus_default", 12, 1.0, "rad", "motor q - default_joint_pos, joint_order"),
        ("joint_vel", 12, OBS_SCALES["joint_vel"], "rad/s", "motor dq, joint_order"),
        ("last_action", a, 1.0, "-", "previous raw network output (zeros at start)"),
        ("command", 3, OBS_SCALES["command"], "m/s, m/s, rad/s", "vx, vy, yaw rate in the body frame"),
    ]
    layout, i = [], 0
    for name, n, scale, units, note in blocks:
        layout.append({"name": name, "start": i, "stop": i + n, "scale": scale, "units": units, "note": note})
        i += n
    assert i == obs_size, (i, obs_size)
    stiff = {"kind": m.kind, "kd_rule": "kd = 0.2 * sqrt(kp)" if m.variable else f"kd = {m.fixed_kd}"}
    if m.variable:
        stiff.update(p_gain=m.p_gain, kp_range=list(m.kp_range), group_names=list(m.group_names),
                     membership=m.membership.astype(int).tolist(), n_rows=m.n_rows,
                     formula=("kp_j = p_gain * (1 + 0.5 * sum_g a[12+g] * membership[g][j]), clipped to kp_range"
                              if m.kind == "grouped" else
                              "l = 0.5*a_rows + 0.5, c = 0.5*a_cols + 0.5 (a_rows = a[12:12+n_rows]); "
                              "kp_j = p_gain * (0.5 + (l @ rows)_j * (c @ cols)_j), clipped to kp_range"))
    else:
        stiff.update(kp=m.fixed_kp, kd=m.fixed_kd)
    return {
        "format": "vs_paper.deploy/1",
        "mode": mode,
        "hardware_ready": bool(blind and mode == "PLS"),
        "hardware_note": ("blind policy (base linear velocity observation zeroed in training and deployment), "
                          "as the authors' hardware policies" if blind else
                          "needs the base linear velocity, which the Go2 does not measure with sport mode off; "
                          "use the blind PLS export on hardware"),
        "policy": "policy.onnx", "policy_sha256": onnx_sha256,
        "onnx_input": "obs", "onnx_output": "action",
        "control_dt": go2.CTRL_DT, "sim_physics_dt": go2.PHYSICS_DT,
        "pd_note": "PD runs on the motor driver (hardware) or every physics step (sim): "
                   "tau = kp*(q_target - q) - kd*dq, clipped to torque_limits",
        "joint_order": list(go2.JOINT_NAMES),
        "sdk_motor_index": SDK_MOTOR_INDEX,
        "default_joint_pos": go2.DEFAULT_JOINT_POS.tolist(),
        "soft_joint_limits": go2.SOFT_LIMITS.tolist(),
        "torque_limits": go2.TORQUE_LIMITS.tolist(),
        "observation": {"size": obs_size, "clip": OBS_CLIP, "layout": layout, "blind": blind,
                        "order": "build each block, multiply by its scale, concatenate; the ONNX graph clips"},
        "action": {
            "size": a, "targets": [0, 12], "stiffness": [12, a],
            "target_scale": control.TARGET_SCALE.tolist(),
            "target_formula": "q_target = default_joint_pos + a[0:12] * target_scale "
                              "(sim clips to soft_joint_limits; the authors' robot loop does not)",
            "stiffness": stiff,
        },
        "command_limits": {"vx": [-1.0, 1.0], "vy": [-1.0, 1.0], "yaw_rate": [-1.0, 1.0]},
        "trained": meta or {},
    }


def export_policy(policy_dir: str | os.PathLike, out_dir: str | os.PathLike) -> dict:
    """Export one ``data/policies/<MODE>/seed<N>`` directory to ``out_dir/{policy.onnx, deploy.json}``."""
    from vs_paper.train import load_policy

    params, env_cfg, _, meta = load_policy(policy_dir)
    out = Path(out_dir)
    onnx_path = to_onnx(params, out / "policy.onnx", meta["obs_size"])
    sha = hashlib.sha256(onnx_path.read_bytes()).hexdigest()
    cfg = deploy_config(meta["mode"], meta["obs_size"], env_cfg.blind, meta, sha)
    (out / "deploy.json").write_text(json.dumps(cfg, indent=2) + "\n")
    return cfg


class DeployedPolicy:
    """The robot-side policy step, from ``deploy.json`` + ONNX only.

    ``step(obs_parts) -> dict(action, q_target, kp, kd)`` where ``obs_parts`` maps the layout's block
    names to unscaled values (``last_action`` and ``blind`` handled here).
    """

    def __init__(self, deploy_dir: str | os.PathLike):
        import onnxruntime as ort

        d = Path(deploy_dir)
        if not (d / "deploy.json").is_file():
            raise FileNotFoundError(f"{d}/deploy.json not found; create it with vs_paper.export.export_policy")
        self.cfg = json.loads((d / "deploy.json").read_text())
        if self.cfg.get("format") != "vs_paper.deploy/1":
            raise ValueError(f"{d}/deploy.json has format {self.cfg.get('format')!r}, expected vs_paper.deploy/1")
        onnx_bytes = (d / self.cfg["policy"]).read_bytes()
        if self.cfg.get("policy_sha256") and hashlib.sha256(onnx_bytes).hexdigest() != self.cfg["policy_sha256"]:
            raise ValueError(f"{d}/{self.cfg['policy']} does not match the checksum in deploy.json (re-export)")
        self.session = ort.InferenceSession(onnx_bytes, providers=["CPUExecutionProvider"])
        self.last_action = np.zeros(self.cfg["action"]["size"], np.float32)
        self.default = np.asarray(self.cfg["default_joint_pos"], np.float32)

    def reset(self):
        self.last_action[:] = 0.0

    def build_obs(self, parts: dict) -> np.ndarray:
        obs = np.zeros(self.cfg["observation"]["size"], np.float32)
        for blk in self.cfg["observation"]["layout"]:
            if blk["name"] == "last_action":
                v = self.last_action
            elif blk["name"] == "base_lin_vel" and self.cfg["observation"]["blind"]:
                v = np.zeros(3, np.float32)
            else:
                v = np.asarray(parts[blk["name"]], np.float32)
            obs[blk["start"]:blk["stop"]] = v * blk["scale"]
        return obs

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run(["action"], {"obs": obs[None].astype(np.float32)})[0][0]

    def gains_and_targets(self, action: np.ndarray, clip_targets: bool = True):
        a = self.cfg["action"]
        q = self.default + action[:12] * np.asarray(a["target_scale"], np.float32)
        if clip_targets:
            lim = np.asarray(self.cfg["soft_joint_limits"], np.float32)
            q = np.clip(q, lim[:, 0], lim[:, 1])
        st = a["stiffness"]
        if st["kind"] == "fixed":
            return q, np.full(12, st["kp"], np.float32), np.full(12, st["kd"], np.float32)
        s = action[12:]
        w = np.asarray(st["membership"], np.float32)
        if st["kind"] == "grouped":
            kp = st["p_gain"] * (1.0 + 0.5 * s @ w)
        else:
            r = st["n_rows"]
            kp = st["p_gain"] * (0.5 + ((0.5 * s[:r] + 0.5) @ w[:r]) * ((0.5 * s[r:] + 0.5) @ w[r:]))
        kp = np.clip(kp, *st["kp_range"]).astype(np.float32)
        return q, kp, (0.2 * np.sqrt(kp)).astype(np.float32)

    def step(self, parts: dict, clip_targets: bool = True) -> dict:
        obs = self.build_obs(parts)
        action = self.act(obs)
        q, kp, kd = self.gains_and_targets(action, clip_targets)
        self.last_action = action.astype(np.float32)
        return {"obs": obs, "action": action, "q_target": q, "kp": kp, "kd": kd}


def to_sdk_order(values, joint_order) -> np.ndarray:
    """Reorder a per-joint vector from ``joint_order`` into Unitree SDK motor order (FR, FL, RR, RL)."""
    values = np.asarray(values)
    out = np.empty(12, values.dtype)
    for i, name in enumerate(joint_order):
        out[SDK_MOTOR_INDEX[name]] = values[i]
    return out
