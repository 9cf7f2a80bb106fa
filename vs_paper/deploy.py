"""The robot-side reader of an export: ``deploy.json`` + ``policy.onnx`` -> joint targets and gains.

One control law for every loop that runs an export: ``vs_paper.sim2sim`` (plain MuJoCo),
``vs_paper.robot`` (a Go2 over Unitree's SDK), ``examples/deploy_loop.py`` and, ported to JavaScript
and tested against this, ``web/src/deploy.js``. It imports numpy and onnxruntime only (no JAX, no
MuJoCo), so it runs on a robot's onboard computer. Its parts:

* :class:`DeployedPolicy` -- the 50 Hz policy step: observation -> network -> (q_target, kp, kd).
  :meth:`DeployedPolicy.from_sensors` builds the observation from what a robot measures (joint q, dq,
  IMU quaternion and gyroscope).
* :func:`standup_targets` -- deploy.json ``start.standup``: from the current joint angles to the default
  pose, then hold, at fixed gains; :func:`damping` -- the stop command (kp = 0, kd = standup kd).
* :func:`check_deploy` -- refuse a deploy.json whose layouts do not fit the network, before any tick.
* :func:`apply_deadband` -- deploy.json ``command_deadband``: a command slower than the policy was shown to
  walk or turn in simulation (its slow-command check) is sent as standing, and the caller is told why.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

# /2: distinct target_slice / stiffness_slice keys, start, model, training_randomization; /3: slow_check and
# command_deadband, which a client applies (an older file has none: re-export it)
FORMAT = "vs_paper.deploy/3"


def read_deploy_json(deploy_dir: str | os.PathLike) -> dict:
    """``deploy_dir/deploy.json`` as a dict, or an error naming the file (missing, not JSON, other format)."""
    p = Path(deploy_dir) / "deploy.json"
    if not p.is_file():
        raise FileNotFoundError(f"{p} not found; create it with vs_paper.export.export_policy")
    try:
        cfg = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{p} is not valid JSON ({e})") from None
    if not isinstance(cfg, dict) or cfg.get("format") != FORMAT:
        got = cfg.get("format") if isinstance(cfg, dict) else None
        raise ValueError(f"{p} has format {got!r}, expected {FORMAT}; "
                         "re-export the policy with vs_paper.export.export_policy")
    return cfg


def projected_gravity(quat_wxyz) -> np.ndarray:
    """R(q)^T (0, 0, -1) ``[3]``: gravity's direction in the body frame, from the IMU quaternion (w, x, y, z)."""
    w, x, y, z = quat_wxyz
    # minus the last row of R(q): R^T e_z = R[2, :]
    return -np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)])


def rotation_matrix(quat_wxyz) -> np.ndarray:
    """R(q) ``[3, 3]``, body -> world, from a unit quaternion (w, x, y, z)."""
    w, x, y, z = quat_wxyz
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def fallen(quat_wxyz) -> bool:
    """Trunk tilted more than ~73° (gravity's body-z component above -0.3), from the IMU alone."""
    return bool(projected_gravity(quat_wxyz)[2] > -0.3)


class DeployedPolicy:
    """The robot-side policy step, from ``deploy.json`` + ONNX only.

    ``step(obs_parts) -> dict(obs, action, q_target, kp, kd)`` where ``obs_parts`` maps the layout's
    block names to unscaled values (``last_action`` and ``blind`` handled here); ``from_sensors(state,
    command)`` does the same from a robot's readings. Arrays are ``[12]`` in deploy.json's joint_order:
    q_target [rad], kp [N·m/rad], kd [N·m·s/rad].
    """

    def __init__(self, deploy_dir: str | os.PathLike, threads: int = 0):
        """``threads``: onnxruntime's intra-op threads (0: its default, one per core). A control loop wants
        1: the network is small, and a pool's threads spin between runs, which under real-time scheduling
        starves the loop itself."""
        import onnxruntime as ort

        d = Path(deploy_dir)
        self.cfg = read_deploy_json(d)
        onnx_path = d / str(self.cfg.get("policy", "policy.onnx"))
        if not onnx_path.is_file():
            raise FileNotFoundError(f"{onnx_path} (deploy.json 'policy') not found; re-export the policy")
        onnx_bytes = onnx_path.read_bytes()
        if self.cfg.get("policy_sha256") and hashlib.sha256(onnx_bytes).hexdigest() != self.cfg["policy_sha256"]:
            raise ValueError(f"{onnx_path} does not match the checksum in deploy.json (re-export)")
        try:
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = threads
            self.session = ort.InferenceSession(onnx_bytes, sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as e:  # noqa: BLE001 - onnxruntime raises its own exception types
            raise ValueError(f"{onnx_path}: not an ONNX model onnxruntime can load ({e})") from None
        check_deploy(self.cfg, d / "deploy.json", self.session)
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
        """``(q_target, kp, kd)``, each ``[12]`` ([rad], [N·m/rad], [N·m·s/rad]), from an action."""
        a = self.cfg["action"]
        t0, t1 = a["target_slice"]
        if not np.all(np.isfinite(action[t0:t1])):
            raise FloatingPointError(f"non-finite joint-target components in action[{t0}:{t1}] = "
                                     f"{action[t0:t1].tolist()}: no targets to command. On a robot: stop the "
                                     "policy and damp (kp = 0, kd = start.standup.kd)")
        q = self.default + action[t0:t1] * np.asarray(a["target_scale"], np.float32)
        if clip_targets:
            lim = np.asarray(self.cfg["soft_joint_limits"], np.float32)
            q = np.clip(q, lim[:, 0], lim[:, 1])
        st = a["stiffness"]
        if st["kind"] == "fixed":
            return q, np.full(12, st["kp"], np.float32), np.full(12, st["kd"], np.float32)
        s0, s1 = a["stiffness_slice"]
        s = action[s0:s1]
        if not np.all(np.isfinite(s)):
            # one NaN would spread through the group sums to every joint's Kp and Kd
            raise FloatingPointError(f"non-finite stiffness components {s.tolist()} (action[{s0}:{s1}]): no Kp/Kd "
                                     "to command. On a robot: stop the policy and damp (kp = 0, kd = start.standup.kd)")
        w = np.asarray(st["membership"], np.float32)
        if st["kind"] == "grouped":
            kp = st["p_gain"] * (1.0 + 0.5 * s @ w)
        else:
            r = st["n_rows"]
            kp = st["p_gain"] * (0.5 + ((0.5 * s[:r] + 0.5) @ w[:r]) * ((0.5 * s[r:] + 0.5) @ w[r:]))
        kp = np.clip(kp, *st["kp_range"]).astype(np.float32)
        return q, kp, (st["kd_factor"] * np.sqrt(kp)).astype(np.float32)

    def sensor_parts(self, state: dict, command) -> dict:
        """The observation blocks from a robot's readings. ``state``: ``q``, ``dq`` ``[12]`` in joint_order
        [rad, rad/s], ``quat`` (w, x, y, z) and ``gyro`` [rad/s] from the IMU (body frame), and ``lin_vel``
        [m/s] (body frame; needed only by a policy that is not blind). ``command``: (vx [m/s], vy [m/s],
        yaw rate [rad/s])."""
        blind = self.cfg["observation"]["blind"]
        if not blind and state.get("lin_vel") is None:
            raise ValueError("this policy is not blind: its observation needs the base linear velocity "
                             "(state['lin_vel']), which a Go2 does not measure with sport mode off")
        return {
            "base_lin_vel": np.zeros(3) if blind else state["lin_vel"],
            "base_ang_vel": state["gyro"],
            "projected_gravity": projected_gravity(state["quat"]),
            "joint_pos_minus_default": np.asarray(state["q"], np.float64) - self.default,
            "joint_vel": state["dq"],
            "command": np.asarray(command, np.float64),
        }

    def from_sensors(self, state: dict, command, clip_targets: bool = True) -> dict:
        """:meth:`step` on :meth:`sensor_parts` (``state``, ``command``)."""
        return self.step(self.sensor_parts(state, command), clip_targets)

    def step(self, parts: dict, clip_targets: bool = True) -> dict:
        obs = self.build_obs(parts)
        action = self.act(obs)
        q, kp, kd = self.gains_and_targets(action, clip_targets)
        self.last_action = action.astype(np.float32)
        return {"obs": obs, "action": action, "q_target": q, "kp": kp, "kd": kd}


def check_deploy(cfg: dict, where, session=None) -> None:
    """Raise ValueError, naming ``where`` (the deploy.json) and the entry, unless ``cfg``'s observation and
    action layouts fit together and, with an onnxruntime ``session``, fit the network's input and output
    sizes. Run before the first control tick: a wrong slice would otherwise give numpy broadcast errors, or
    silently wrong gains, on the robot."""
    def fail(msg):
        raise ValueError(f"{where}: {msg}; re-export the policy (vs_paper.export.export_policy)")

    try:
        obs, act, st = cfg["observation"], cfg["action"], cfg["action"]["stiffness"]
        n_obs, n_act, kind = obs["size"], act["size"], st["kind"]
        t_sl, s_sl = list(act["target_slice"]), list(act["stiffness_slice"])
        layout = [(b["name"], b["start"], b["stop"]) for b in obs["layout"]]
        n_joint, scale = len(cfg["default_joint_pos"]), act["target_scale"]
    except (KeyError, TypeError) as e:
        fail(f"missing or malformed entry {e}")
    if not all(isinstance(x, int) and x > 0 for x in (n_obs, n_act)):
        fail(f"observation.size {n_obs!r} and action.size {n_act!r} must be integers > 0")
    pos = 0
    for name, start, stop in layout:
        if start != pos or not stop > start:
            fail(f"observation.layout block {name!r} spans [{start}, {stop}), expected to start at {pos}")
        pos = stop
    if pos != n_obs:
        fail(f"observation.layout covers {pos} entries, observation.size is {n_obs}")
    if t_sl != [0, n_joint] or len(scale) != n_joint:
        fail(f"action.target_slice {t_sl} / target_scale ({len(scale)} entries) do not fit {n_joint} joints")
    n_stiff = {"fixed": 0}.get(kind, len(st.get("membership", [])))
    if kind not in ("fixed", "grouped", "outer"):
        fail(f"action.stiffness.kind {kind!r} is not fixed, grouped or outer")
    if kind != "fixed" and any(len(row) != n_joint for row in st["membership"]):
        fail(f"action.stiffness.membership rows must have {n_joint} entries (one per joint)")
    if kind == "outer" and not (isinstance(st.get("n_rows"), int) and 0 < st["n_rows"] < n_stiff):
        fail(f"action.stiffness.n_rows {st.get('n_rows')!r} must split the {n_stiff} membership rows")
    if kind != "fixed" and not (len(st.get("kp_range", ())) == 2 and st["kp_range"][0] <= st["kp_range"][1]):
        fail(f"action.stiffness.kp_range {st.get('kp_range')!r} must be [low, high]")
    if s_sl != [n_joint, n_joint + n_stiff] or n_act != n_joint + n_stiff:
        fail(f"action.size {n_act} and stiffness_slice {s_sl} do not fit {n_joint} joint targets + {n_stiff} "
             f"stiffness components ({kind} stiffness, {n_stiff} membership rows)")
    check_deadband(cfg, where)
    if session is not None:
        (inp,), (out,) = session.get_inputs(), session.get_outputs()
        if inp.shape[-1] != n_obs:
            fail(f"observation.size is {n_obs} but {cfg.get('policy')} takes {inp.shape[-1]} inputs")
        if out.shape[-1] != n_act:
            fail(f"action.size is {n_act} but {cfg.get('policy')} outputs {out.shape[-1]} actions")


def apply_deadband(cfg: dict, command) -> tuple[np.ndarray, str | None]:
    """deploy.json ``command_deadband`` on ``command`` (vx [m/s], vy [m/s], yaw rate [rad/s]): ``(the command
    to send [3], why it differs or None)``. vx = vy = 0 where 0 < ‖(vx, vy)‖ < ``speed_mps``, yaw rate = 0
    where 0 < |yaw rate| < ``yaw_rate``: below those the policy fell, or was not shown to stand, in its
    slow-command check, while a still command (standing) is what it was checked on. A bound that is null
    (none was shown safe) leaves its part as given."""
    band = cfg["command_deadband"]
    cmd = np.asarray(command, np.float64).copy()
    held, limits = [], []
    v, w = float(np.hypot(cmd[0], cmd[1])), float(abs(cmd[2]))
    if band.get("speed_mps") is not None and 0.0 < v < band["speed_mps"]:
        cmd[:2] = 0.0
        held.append(f"walking at {v:.2f} m/s")
        limits.append(f"walking from {band['speed_mps']:g} m/s")
    if band.get("yaw_rate") is not None and 0.0 < w < band["yaw_rate"]:
        cmd[2] = 0.0
        held.append(f"turning at {w:.2f} rad/s")
        limits.append(f"turning from {band['yaw_rate']:g} rad/s")
    if not held:
        return cmd, None
    return cmd, (f"{' and '.join(held)} is slower than the {cfg.get('mode', '')} policy was shown to move without "
                 f"falling in simulation ({', '.join(limits)}; deploy.json command_deadband): it stands still instead")


def deadband_text(band: dict) -> str:
    """One line for a user: what deploy.json's ``command_deadband`` does."""
    if band.get("speed_mps") is None and band.get("yaw_rate") is None:
        return f"none ({band.get('source')}): commands are sent as given"
    parts = [f"walking below {band['speed_mps']:g} m/s" if band.get("speed_mps") is not None else None,
             f"turning below {band['yaw_rate']:g} rad/s" if band.get("yaw_rate") is not None else None]
    return " and ".join(p for p in parts if p) + f" goes to standing ({band.get('source')})"


def check_deadband(cfg: dict, where) -> None:
    """Raise ValueError naming ``where`` unless ``cfg["command_deadband"]`` has ``speed_mps`` and ``yaw_rate``,
    each null or a finite number >= 0."""
    import math

    band = cfg.get("command_deadband")
    if not isinstance(band, dict):
        raise ValueError(f"{where}: no command_deadband object; re-export the policy (vs_paper.export.export_policy)")
    for k in ("speed_mps", "yaw_rate"):
        v = band.get(k, "missing")
        if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{where}: command_deadband.{k} is {v!r}; want null or a number >= 0 "
                             "(re-export the policy: vs_paper.export.export_policy)")


def standup_targets(q0, cfg: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """deploy.json start.standup from joint angles ``q0`` ``[12]`` [rad] (joint_order): ``(q_des [T, 12],
    kp [12], kd [12])``, one row per control tick: linear from q0 to default_joint_pos over duration_s, then
    default_joint_pos for hold_s, at the fixed kp [N·m/rad] and kd [N·m·s/rad]."""
    su, dt = cfg["start"]["standup"], cfg["control_dt"]
    q0, q1 = np.asarray(q0, np.float64), np.asarray(cfg["default_joint_pos"], np.float64)
    n_move, n_hold = int(round(su["duration_s"] / dt)), int(round(su["hold_s"] / dt))
    s = np.minimum(np.arange(1, n_move + n_hold + 1) / max(n_move, 1), 1.0)[:, None]
    return q0 + s * (q1 - q0), np.full(12, su["kp"]), np.full(12, su["kd"])


def damping(cfg: dict) -> tuple[np.ndarray, np.ndarray]:
    """The stop command's gains ``(kp [12] = 0, kd [12] = start.standup.kd)``: the joints resist motion but
    hold no pose, so the robot sinks down slowly instead of falling or kicking."""
    return np.zeros(12), np.full(12, cfg["start"]["standup"]["kd"])
