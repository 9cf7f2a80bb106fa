"""Export a trained policy for a robot: ``policy.onnx`` + ``deploy.json`` (docs/model.md §11).

``policy.onnx``: input ``obs`` float32 ``[N, obs_size]`` (built and scaled as ``deploy.json`` says),
output ``action`` float32 ``[N, action_size]`` = tanh(actor(clip(obs, ±100))), the deterministic action.
``deploy.json`` holds everything a robot-side 50 Hz loop needs: observation layout and scales, action
layout, how to turn the action into joint targets, Kp and Kd, the joint order and its Unitree SDK
motor indices, the start state and a stand-up procedure, torque limits, rates, the model the policy
was trained on (file, sha256, contact set) and the training delay and observation noise.
:class:`vs_paper.deploy.DeployedPolicy` reads them back (the one robot-side control law: used by
``vs_paper.sim2sim``, ``vs_paper.robot`` on a Go2 and ``examples/deploy_loop.py``).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

from vs_paper import control, go2, observation, policy_settings, stiffness
from vs_paper.deploy import FORMAT, deadband_text
from vs_paper.observation import CLIP as OBS_CLIP

SDK_MOTOR_INDEX = {name: i for i, name in enumerate(go2.JOINT_NAMES)}  # Unitree SDK order = ours (docs/model.md §11)

# Stand-up on the robot (new here, not from training): from wherever the joints are to the default pose
# over STANDUP_S at the policy's nominal gains, hold, then hand over. The authors' 3 s blend used
# kp 20 -> 50, kd 1 (docs/model.md §11); the centre of the policy's own Kp range is in that band.
STANDUP_S = 2.0  # [s]
STANDUP_HOLD_S = 1.0  # [s] at the default pose before the policy starts
STANDUP_KP = stiffness.P_GAIN_VIC  # [N·m/rad]
STANDUP_KD = stiffness.KD_FACTOR * math.sqrt(STANDUP_KP)  # [N·m·s/rad], Kd rule of the variable modes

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
    from vs_paper.checkpoint import write_bytes

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path, model.SerializeToString())
    return path


def _jsonable(cfg) -> dict:
    import dataclasses

    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def model_info(contacts: str) -> dict:
    """What a robot-side engineer needs to know about the training model: file + sha256, the contact
    set, which MJCF joints/actuators are the 12 motors and which exist only in simulation."""
    import mujoco

    m = go2.load_model(contacts=contacts)
    obj = mujoco.mjtObj
    free = {j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE}
    motors, sim_only = [], []
    for i in range(m.nu):
        j = int(m.actuator_trnid[i, 0])
        name = mujoco.mj_id2name(m, obj.mjOBJ_ACTUATOR, i)
        if j in free:  # push motors on the free joint: a simulator device, no robot counterpart
            sim_only.append({"actuator": name, "index": i, "gear": m.actuator_gear[i].tolist()})
        else:
            motors.append({"actuator": name, "index": i, "joint": mujoco.mj_id2name(m, obj.mjOBJ_JOINT, j),
                           "qpos_index": int(m.jnt_qposadr[j]), "qvel_index": int(m.jnt_dofadr[j])})
    colliding = [mujoco.mj_id2name(m, obj.mjOBJ_GEOM, g) for g in range(m.ngeom)
                 if m.geom_bodyid[g] != 0 and (m.geom_contype[g] or m.geom_conaffinity[g])]
    return {
        "file": go2.MODEL_XML.relative_to(go2.ASSET_DIR.parent).as_posix(),
        "sha256": hashlib.sha256(go2.MODEL_XML.read_bytes()).hexdigest(),
        "training_contacts": contacts,
        "contacts_note": {"feet": "only the 4 foot spheres collide with the floor in training; the other "
                                  "robot spheres enter rewards/terminations as analytic floor distances",
                          "all": "all robot collision spheres collide with the floor"}[contacts],
        "training_colliding_geoms": colliding,
        "free_joint": mujoco.mj_id2name(m, obj.mjOBJ_JOINT, min(free)),
        "joint_motors": motors,
        "sim_only_actuators": sim_only,
        "sim_only_note": "push-force actuators on the free joint (world-frame force [N]); they exist only "
                         "in simulation: set their ctrl to 0 (no robot counterpart)",
        "nq": int(m.nq), "nv": int(m.nv), "nu": int(m.nu),
    }


def hardware_readiness(env_config, blind: bool, walking_check: dict | None = None,
                       no_check_because: str = "no walking check was given", slow_check: dict | None = None,
                       no_slow_because: str = "no slow-command check was given") -> tuple[list[str], list[str]]:
    """(reasons the policy is not fit for a robot, warnings). No reasons = hardware-ready. ``blind``: the
    policy's own setting (:class:`~vs_paper.policy_settings.PolicySettings`).

    Ready needs a blind policy trained with domain randomization AND a passing ``walking_check`` (a
    :func:`vs_paper.evaluate.walking_check` result of these very params) AND a passing ``slow_check``
    (:func:`vs_paper.evaluate.slow_check`: no fall standing, walking slowly, turning or when the command
    changes); without a check, the reason says ``no_check_because`` / ``no_slow_because``."""
    reasons, warnings = [], []
    if not blind:
        reasons.append("the observation includes the base linear velocity (obs[0:3]), which the Go2 does not "
                       "measure with sport mode off (docs/model.md §11); train the policy blind (--blind, "
                       "PolicySettings(blind=True)) and deploy that export (data/export/PLS_blind)")
    if not env_config.domain_rand.enabled:
        reasons.append("trained without domain randomization (no delay, observation noise or model ranges)")
    if walking_check is None:
        reasons.append(f"not shown to walk: {no_check_because}; run python scripts/walking_check.py <policy folder> "
                       "or export with vs_paper.export.export_policy(..., walking_check='run')")
    elif not walking_check.get("passes", False):
        from vs_paper.evaluate import WALK_TOLERANCE

        # a policy that does not walk in simulation has no business on a robot
        reasons.append(f"the policy fails the 0.5 m/s walking check in simulation (|mean v_x - 0.5| = "
                       f"{walking_check.get('vel_error', float('nan')):.3f} m/s > {WALK_TOLERANCE:g}, fell: "
                       f"{walking_check.get('fell')}; walking_check.json): train it longer")
    if slow_check is None:
        reasons.append(f"not shown to stand and walk slowly: {no_slow_because}; run python scripts/walking_check.py "
                       "<policy folder> (it runs both checks)")
    elif not slow_check.get("passes", False):
        # a robot is stood still and started slowly: a policy that falls there falls on its first command
        fell = slow_check.get("fell") or []
        reasons.append(f"the policy falls under slow commands in simulation ({len(fell)} of {slow_check.get('runs', '?')} "
                       f"runs of the slow-command check fell: {', '.join(fell[:4])}{', ...' if len(fell) > 4 else ''}; "
                       "slow_check.json): retrain it with standing and slow commands (docs/model.md §12 #40)")
    warnings.append("tested in simulation only (MJX training, plain-MuJoCo sim2sim); first runs on a robot "
                    "should be hung or on a gantry")
    return reasons, warnings


#: what deploy.json's command_deadband tells a client to do with a command (vs_paper.deploy.apply_deadband)
DEADBAND_RULE = ("send vx = vy = 0 where 0 < |(vx, vy)| < speed_mps [m/s] and yaw_rate = 0 where |yaw_rate| < "
                 "yaw_rate [rad/s], and tell the user: slower commands were not shown safe in simulation "
                 "(slow_check), a still command was; null: no band was shown safe, send the command as given")


def command_deadband(slow_check: dict | None, no_slow_because: str = "no slow-command check was given") -> dict:
    """deploy.json's ``command_deadband`` from a :func:`vs_paper.evaluate.slow_check` result (or None):
    ``speed_mps`` [m/s] and ``yaw_rate`` [rad/s], the slowest walking speed and turning rate from which no
    faster one fell (None: none was shown safe), ``standing_fell``, where they come from and the rule."""
    if slow_check is None:
        return {"speed_mps": None, "yaw_rate": None, "standing_fell": None, "source": no_slow_because,
                "rule": DEADBAND_RULE}
    return {"speed_mps": slow_check.get("safe_speed_mps"), "yaw_rate": slow_check.get("safe_yaw_rate"),
            "standing_fell": bool(slow_check.get("standing_fell")),
            "source": f"slow_check ({slow_check.get('falls')} of {slow_check.get('runs')} runs fell)",
            "rule": DEADBAND_RULE}


def _observation_layout(own, obs_size: int, env_config) -> list[dict]:
    """deploy.json's observation blocks: each one's slice, scale, units and training noise (a blind policy's
    zeroed block says so)."""
    dr, a = env_config.domain_rand, stiffness.get_mode(own.mode).action_size
    layout, i = [], 0
    for b in observation.ACTOR:
        n = observation.block_size(b, a)
        noise = float(getattr(dr, b.noise)) if b.noise and dr.enabled else 0.0
        note = b.note
        if own.blind and b.name == observation.BLIND_BLOCK:
            noise, note = 0.0, "body frame, trunk origin; ZERO on hardware"  # the env zeroes it and its noise
        layout.append({"name": b.name, "start": i, "stop": i + n, "scale": b.scale, "units": b.units, "note": note,
                       "train_noise": noise})
        i += n
    if i != obs_size:
        raise ValueError(f"mode {own.mode_name}: observation layout has {i} entries but the policy takes {obs_size}; "
                         "the checkpoint is from another vs_paper version (retrain or fix the layout)")
    return layout


def _stiffness_rule(m: stiffness.StiffnessMode) -> dict:
    """deploy.json's action.stiffness: how the stiffness actions set Kp and Kd (or a fixed mode's gains)."""
    stiff = {"kind": m.kind, "kd_rule": f"kd = {stiffness.KD_FACTOR} * sqrt(kp)" if m.variable
             else f"kd = {m.fixed_kd}"}
    if m.variable:
        stiff.update(p_gain=m.p_gain, kp_range=list(m.kp_range), kd_factor=stiffness.KD_FACTOR,
                     group_names=list(m.group_names), membership=m.membership.astype(int).tolist(), n_rows=m.n_rows,
                     formula=("s = a[stiffness_slice]; kp_j = p_gain * (1 + 0.5 * sum_g s[g] * membership[g][j]), "
                              "clipped to kp_range" if m.kind == "grouped" else
                              "s = a[stiffness_slice]; l = 0.5*s[:n_rows] + 0.5, c = 0.5*s[n_rows:] + 0.5; "
                              "kp_j = p_gain * (0.5 + (l @ rows)_j * (c @ cols)_j), clipped to kp_range"))
    else:
        stiff.update(kp=m.fixed_kp, kd=m.fixed_kd)
    return stiff


def _start() -> dict:
    """deploy.json's start: the simulated initial state and the stand-up procedure on the robot."""
    return {
        "sim_qpos": go2.DEFAULT_QPOS.tolist(),
        "sim_qvel": [0.0] * (6 + go2.NUM_JOINTS),
        "qpos_layout": "base position xyz [m], base quaternion (w, x, y, z), 12 joint angles in joint_order [rad]",
        "sim_note": "training episodes and sim2sim start here: default pose at rest, identity orientation; "
                    "the robot drops the last few mm onto its feet",
        "standup": {
            "duration_s": STANDUP_S, "hold_s": STANDUP_HOLD_S, "kp": STANDUP_KP, "kd": STANDUP_KD,
            "procedure": [
                "low-level mode (sport mode off), robot lying down or hung; read q0 = motor q in joint_order",
                "for 0 <= t <= duration_s: q_des = q0 + (t / duration_s) * (default_joint_pos - q0), "
                "dq_des = 0, tau_ff = 0, with the fixed kp, kd above",
                "hold q_des = default_joint_pos for hold_s with the same gains",
                "hand over: last_action = 0, command = 0, then the 50 Hz policy loop (q_target, kp, kd per tick)",
                "to stop at any time: kp = 0, kd = this kd (damping), then lie down",
            ],
        },
    }


def _training_randomization(env_config) -> dict:
    """deploy.json's training_randomization: the action delay, observation noise, model ranges and pushes."""
    dr = env_config.domain_rand
    # as randomization.sample_delay draws it (0 when disabled)
    on = dr.enabled and dr.delay_substeps_max > 0
    delay = [int(getattr(dr, "delay_substeps_min", 0)) if on else 0, int(dr.delay_substeps_max) if on else 0]
    return {
        "enabled": dr.enabled,
        "action_delay": {
            "substeps": delay, "substep_s": go2.PHYSICS_DT,
            "seconds": [d * go2.PHYSICS_DT for d in delay],
            "rule": "d ~ uniform integer on {substeps}, drawn every control step; for the first d physics "
                    "substeps of a control step the previous action still acts (joint targets and gains; "
                    "in training also the push force)",
        },
        "observation_noise": "observation.layout[*].train_noise: half-width n in the block's units; "
                             "U(-n, n) per element, times the block's scale, added after the clip",
        "domain_rand": _jsonable(dr),
        "pushes": _jsonable(env_config.push),
    }


def deploy_config(mode, obs_size: int, env_config=None, meta: dict | None = None, onnx_sha256: str = "",
                  walking_check: dict | None = None, no_check_because: str = "no walking check was given",
                  slow_check: dict | None = None, no_slow_because: str = "no slow-command check was given") -> dict:
    """The ``deploy.json`` dictionary for a policy of ``mode`` (a mode's name, with the default settings, or
    the policy's :class:`~vs_paper.policy_settings.PolicySettings`) trained with ``env_config`` (an EnvConfig).

    ``walking_check``, ``slow_check``: the passing-or-failing checks of these params (:func:`hardware_readiness`);
    the slow check also gives the command deadband (:func:`command_deadband`)."""
    from vs_paper.env import EnvConfig

    env_config = env_config or EnvConfig()
    own = policy_settings.of(mode)
    m = stiffness.get_mode(own.mode)
    a = m.action_size
    layout = _observation_layout(own, obs_size, env_config)
    reasons, warnings = hardware_readiness(env_config, own.blind, walking_check, no_check_because, slow_check, no_slow_because)
    cr = env_config.command_range
    return {
        "format": FORMAT,
        "mode": m.name,
        "hardware_ready": not reasons,
        "hardware_not_ready_because": reasons,
        "hardware_warnings": warnings,
        "walking_check": walking_check,
        "slow_check": slow_check,
        "command_deadband": command_deadband(slow_check, no_slow_because),
        "hardware_note": ("blind policy (base linear velocity observation zeroed in training and deployment), "
                          "as the authors' hardware policies; start it with start.standup" if not reasons else
                          "not for a robot: " + "; ".join(reasons)),
        "policy": "policy.onnx", "policy_sha256": onnx_sha256,
        "onnx_input": "obs", "onnx_output": "action",
        "control_dt": go2.CTRL_DT, "control_hz": 1.0 / go2.CTRL_DT,
        "sim_physics_dt": go2.PHYSICS_DT, "physics_substeps": go2.N_SUBSTEPS,
        "pd_note": "PD runs on the motor driver (hardware; re-send the command every 1-2 ms) or every physics "
                   "step (sim): tau = kp*(q_target - q) - kd*dq, clipped to torque_limits; dq_target = 0, tau_ff = 0",
        "joint_order": list(go2.JOINT_NAMES),
        "sdk_motor_index": SDK_MOTOR_INDEX,
        "default_joint_pos": go2.DEFAULT_JOINT_POS.tolist(),
        "soft_joint_limits": go2.SOFT_LIMITS.tolist(),
        "hard_joint_limits": go2.HARD_LIMITS.tolist(),
        "torque_limits": go2.TORQUE_LIMITS.tolist(),
        "start": _start(),
        "model": model_info(env_config.contacts),
        "observation": {"size": obs_size, "clip": OBS_CLIP, "layout": layout, "blind": own.blind,
                        "order": "build each block, multiply by its scale, concatenate; the ONNX graph clips"},
        "action": {
            "size": a, "target_slice": [0, go2.NUM_JOINTS], "stiffness_slice": [go2.NUM_JOINTS, a],
            "target_scale": control.TARGET_SCALE.tolist(),
            "target_formula": "q_target = default_joint_pos + a[target_slice] * target_scale "
                              "(sim clips to soft_joint_limits; the authors' robot loop does not)",
            "stiffness": _stiffness_rule(m),
        },
        "training_randomization": _training_randomization(env_config),
        "command_limits": {"vx": list(cr[0]), "vy": list(cr[1]), "yaw_rate": list(cr[2])},
        "trained": meta or {},
    }


def export_policy(policy_dir: str | os.PathLike, out_dir: str | os.PathLike, walking_check: str = "run") -> dict:
    """Export one ``data/policies/<MODE>/seed<N>`` directory to ``out_dir/{policy.onnx, deploy.json}``.

    ``deploy.json`` says ``hardware_ready: true`` only for a blind policy trained with domain
    randomization that passes the walking check (:func:`vs_paper.evaluate.walking_check`) and the
    slow-command check (:func:`vs_paper.evaluate.slow_check`) of these very params:
    ``policy_dir/walking_check.json`` and ``slow_check.json`` whose sha256 of params.npz and env_config.json
    match the files (``scripts/walking_check.py`` writes both). Otherwise ``hardware_not_ready_because``
    lists why. The slow check also gives the export its command deadband (``command_deadband``), which
    the robot and the page apply (no slow check: no deadband). ``walking_check``: ``"run"`` (default) runs
    a check that is missing or of other files and stores it there, for a policy that could be ready (blind,
    trained with randomization: the others' checks are ``scripts/walking_check.py``'s, as every committed
    policy has them); ``"require"`` does not (no check: not ready, saying so).
    """
    from vs_paper import checkpoint

    if walking_check not in ("run", "require"):
        raise ValueError(f"walking_check={walking_check!r}; want 'run' or 'require'")
    params, env_cfg, _, meta = checkpoint.load_policy(policy_dir)
    chk, why = checkpoint.read_walking_check(policy_dir)
    slow, slow_why = checkpoint.read_slow_check(policy_dir)
    own = checkpoint.read_settings(policy_dir)
    if walking_check == "run" and own.blind and env_cfg.domain_rand.enabled:
        from vs_paper import evaluate

        if chk is None:
            chk = checkpoint.write_walking_check(policy_dir, evaluate.walking_check(own, params,
                                                                                    base_config=env_cfg))
        if slow is None:
            slow = checkpoint.write_slow_check(policy_dir, evaluate.slow_check(own, params, base_config=env_cfg))
    out = Path(out_dir)
    onnx_path = to_onnx(params, out / "policy.onnx", meta["obs_size"])
    sha = hashlib.sha256(onnx_path.read_bytes()).hexdigest()
    cfg = deploy_config(own, meta["obs_size"], env_cfg, meta, sha, chk, why, slow, slow_why)
    checkpoint.write_bytes(out / "deploy.json", (json.dumps(cfg, indent=2) + "\n").encode())
    return cfg


def to_sdk_order(values, joint_order) -> np.ndarray:
    """Reorder a per-joint vector from ``joint_order`` into Unitree SDK motor order (FR, FL, RR, RL)."""
    values = np.asarray(values)
    out = np.empty(12, values.dtype)
    for i, name in enumerate(joint_order):
        out[SDK_MOTOR_INDEX[name]] = values[i]
    return out


def main(argv=None) -> int:
    """``python -m vs_paper.export POLICY_DIR OUT_DIR``: export a policy folder (e.g. one you trained) to
    ``OUT_DIR/{policy.onnx, deploy.json}`` and say whether it is hardware-ready and why not."""
    import argparse

    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("policy_dir", help="policy folder: params.npz, env_config.json, train_config.json, meta.json")
    p.add_argument("out_dir", help="where policy.onnx and deploy.json go (created)")
    p.add_argument("--no-walking-check", action="store_true",
                   help="do not run the walking and slow-command checks when the folder has none of these params "
                        "(then: not ready, and no command deadband)")
    a = p.parse_args(argv)
    try:
        cfg = export_policy(a.policy_dir, a.out_dir, "require" if a.no_walking_check else "run")
    except (ValueError, FileNotFoundError) as e:
        p.error(str(e))
    print(f"{a.out_dir}/deploy.json: mode {cfg['mode']}, hardware_ready {str(cfg['hardware_ready']).lower()}")
    band = cfg["command_deadband"]
    print(f"  command deadband: {deadband_text(band)}")
    for r in cfg["hardware_not_ready_because"]:
        print(f"  not ready: {r}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
