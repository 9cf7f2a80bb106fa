"""Robot-side reference loop for a vs_paper export, written against ``deploy.json`` + ``policy.onnx`` alone.

It imports numpy, onnxruntime and (for the simulated robot only) mujoco, and nothing from vs_paper:
this is the file to port to a Go2 (unitree_sdk2 / ROS 2). Its parts:

* :class:`Policy` -- deploy.json + ONNX: sensor readings -> observation -> network -> (q_target, kp, kd),
  once per control tick (20 ms).
* :func:`stand_up` -- from the current joint angles to the default pose at fixed, moderate gains, then
  hand over to the policy (deploy.json ``start.standup``).
* :class:`SimRobot` -- plain MuJoCo on assets/go2.xml standing in for the robot. ``read()`` returns
  what the Go2's low-level state gives (joint q, dq in SDK motor order, IMU quaternion and gyroscope);
  ``send()`` runs the motor PD at the physics rate for one control tick, as the motor drivers do.

Run from the repository root::

    python examples/deploy_loop.py data/export/PLS --seconds 8 --vx 0.5 [--standup] [--out traj.npz]

On a robot, replace SimRobot.read/send with LowState / LowCmd (q, dq, quaternion, gyroscope in; q_des =
q_target, dq_des = 0, kp, kd, tau_ff = 0 out, re-sent every 1-2 ms between ticks) and the command with
the joystick. Start hung or on a gantry, and only with an export whose deploy.json says
``"hardware_ready": true`` (this loop warns otherwise). The loop refuses a deploy.json whose observation
or action layout does not fit the ONNX network, and stops on a non-finite action (one NaN stiffness
component would make every Kp and Kd NaN): on the robot, damp instead (kp = 0, kd = start.standup.kd).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

FORMAT = "vs_paper.deploy/2"


def projected_gravity(quat_wxyz) -> np.ndarray:
    """R(q)^T (0, 0, -1): gravity direction in the body frame from the IMU quaternion (w, x, y, z)."""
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


class Policy:
    """The 50 Hz policy step: ``policy(state, command) -> (q_target [12] rad, kp [12] N·m/rad, kd [12] N·m·s/rad)``.

    ``state``: ``q``, ``dq`` ``[12]`` in deploy.json's joint_order (= SDK motor order), ``quat`` (w, x, y, z)
    and ``gyro`` [rad/s] from the IMU (body frame), and ``lin_vel`` [m/s] (body frame) only for a policy
    that is not blind (a state estimator on a robot). ``command``: (vx [m/s], vy [m/s], yaw rate [rad/s]).
    """

    def __init__(self, deploy_dir, clip_targets: bool = True):
        try:
            self._load(Path(deploy_dir), clip_targets)
        except (KeyError, TypeError, IndexError) as e:  # an entry missing or of the wrong kind
            raise ValueError(f"{deploy_dir}/deploy.json: missing or malformed entry {e!r}; re-export the policy") from None

    def _load(self, d: Path, clip_targets: bool):
        import onnxruntime as ort

        try:
            self.cfg = cfg = json.loads((d / "deploy.json").read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"{d}/deploy.json is not valid JSON ({e.msg}, line {e.lineno})") from None
        if not isinstance(cfg, dict) or cfg.get("format") != FORMAT:
            raise ValueError(f"{d}/deploy.json has format {cfg.get('format') if isinstance(cfg, dict) else None!r}; "
                             f"this loop reads {FORMAT}")
        onnx = (d / cfg["policy"]).read_bytes()
        if hashlib.sha256(onnx).hexdigest() != cfg["policy_sha256"]:
            raise ValueError(f"{d}/{cfg['policy']} does not match policy_sha256 in deploy.json; re-export it")
        self.session = ort.InferenceSession(onnx, providers=["CPUExecutionProvider"])
        layout_problems(cfg, self.session.get_inputs()[0].shape[-1], self.session.get_outputs()[0].shape[-1],
                        f"{d}/deploy.json")
        self.layout = cfg["observation"]["layout"]
        self.blind = cfg["observation"]["blind"]
        self.default = np.asarray(cfg["default_joint_pos"])  # float64 for the observation, as q is
        self.clip_targets = clip_targets
        a = cfg["action"]
        self.targets, self.stiff = slice(*a["target_slice"]), slice(*a["stiffness_slice"])
        self.target_scale = np.asarray(a["target_scale"], np.float32)
        self.soft = np.asarray(cfg["soft_joint_limits"], np.float32)
        self.rule = a["stiffness"]
        self.last_action = np.zeros(a["size"], np.float32)

    def reset(self):
        """Call at hand-over: the first observation sees a zero previous action, as in training."""
        self.last_action[:] = 0.0

    def observation(self, state: dict, command) -> np.ndarray:
        """The network input ``[obs_size]`` float32: each layout block, times its scale, in layout order."""
        blocks = {
            "base_lin_vel": np.zeros(3) if self.blind else state["lin_vel"],
            "base_ang_vel": state["gyro"],
            "projected_gravity": projected_gravity(state["quat"]),
            "joint_pos_minus_default": state["q"] - self.default,
            "joint_vel": state["dq"],
            "last_action": self.last_action,
            "command": np.asarray(command, np.float64),
        }
        obs = np.zeros(self.cfg["observation"]["size"], np.float32)
        for b in self.layout:
            obs[b["start"]:b["stop"]] = np.asarray(blocks[b["name"]], np.float32) * b["scale"]
        return obs  # the ONNX graph clips to ±observation.clip itself

    def gains(self, action: np.ndarray):
        """(kp, kd) ``[12]`` from the action's stiffness part, by deploy.json's action.stiffness rule.
        A NaN anywhere in the action raises: one NaN component would make every joint's Kp and Kd NaN."""
        r = self.rule
        if not np.isfinite(action).all():
            raise FloatingPointError(f"policy output {action.tolist()} is not finite: no gains to send. "
                                     "Stop: kp = 0, kd = start.standup.kd (damping), then lie down")
        if r["kind"] == "fixed":
            return np.full(12, r["kp"], np.float32), np.full(12, r["kd"], np.float32)
        s, w = action[self.stiff], np.asarray(r["membership"], np.float32)
        if r["kind"] == "grouped":  # kp_j = p_gain * (1 + 0.5 * s[group of j])
            kp = r["p_gain"] * (1.0 + 0.5 * s @ w)
        else:  # outer: kp_j = p_gain * (0.5 + l[row of j] * c[column of j]), l, c in [0, 1]
            n = r["n_rows"]
            kp = r["p_gain"] * (0.5 + ((0.5 * s[:n] + 0.5) @ w[:n]) * ((0.5 * s[n:] + 0.5) @ w[n:]))
        kp = np.clip(kp, *r["kp_range"]).astype(np.float32)
        return kp, (r["kd_factor"] * np.sqrt(kp)).astype(np.float32)

    def __call__(self, state: dict, command):
        action = self.session.run([self.cfg["onnx_output"]],
                                  {self.cfg["onnx_input"]: self.observation(state, command)[None]})[0][0]
        q_target = np.asarray(self.cfg["default_joint_pos"], np.float32) + action[self.targets] * self.target_scale
        if self.clip_targets:  # as in training; the authors' robot loop does not clip
            q_target = np.clip(q_target, self.soft[:, 0], self.soft[:, 1])
        kp, kd = self.gains(action)
        self.last_action = action.astype(np.float32)
        return q_target, kp, kd, action


def layout_problems(cfg: dict, n_in: int, n_out: int, where: str) -> None:
    """Refuse a deploy.json whose observation or action layout does not fit the network (``n_in`` inputs,
    ``n_out`` outputs) or itself: on the robot it would give broadcast errors or wrong gains at the first tick."""
    obs, act = cfg["observation"], cfg["action"]
    rule, n_j = act["stiffness"], len(cfg["default_joint_pos"])
    n_s = 0 if rule["kind"] == "fixed" else len(rule["membership"])
    stops = [0] + [b["stop"] for b in obs["layout"]]
    problems = [
        (obs["size"] != n_in, f"observation.size {obs['size']} but the network takes {n_in} inputs"),
        ([b["start"] for b in obs["layout"]] != stops[:-1] or stops[-1] != obs["size"],
         "observation.layout blocks do not tile [0, observation.size)"),
        (act["size"] != n_out, f"action.size {act['size']} but the network outputs {n_out}"),
        (list(act["target_slice"]) != [0, n_j], f"action.target_slice {act['target_slice']} is not [0, {n_j}]"),
        (list(act["stiffness_slice"]) != [n_j, n_j + n_s] or n_out != n_j + n_s,
         f"action.stiffness_slice {act['stiffness_slice']}: the network's {n_out} outputs are {n_j} targets "
         f"+ {n_s} stiffness components ({rule['kind']}, {n_s} membership rows)"),
    ]
    bad = [msg for wrong, msg in problems if wrong]
    if bad:
        raise ValueError(f"{where}: " + "; ".join(bad) + "; re-export the policy")


class SimRobot:
    """Plain MuJoCo in place of the Go2: ``read()`` -> low-level state, ``send(q_des, kp, kd)`` -> one tick.

    ``send`` runs tau = clip(kp (q_des - q) - kd dq, ±torque_limits) at every physics step (the motor
    drivers' job on the robot). The model must be the one deploy.json was trained on (sha256 checked).
    Unlike training (contacts: deploy.json model.training_contacts), every collision sphere touches the floor.
    """

    def __init__(self, model_xml, cfg: dict):
        import mujoco

        self.mj = mujoco
        xml = Path(model_xml)
        if hashlib.sha256(xml.read_bytes()).hexdigest() != cfg["model"]["sha256"]:
            raise ValueError(f"{xml} is not the model the policy was trained on ({cfg['model']['file']}, "
                             f"sha256 {cfg['model']['sha256'][:12]}...); pass that file with --model")
        self.m = mujoco.MjModel.from_xml_path(str(xml))
        self.d = mujoco.MjData(self.m)
        motors = cfg["model"]["joint_motors"]
        self.qpos_i = np.array([j["qpos_index"] for j in motors])
        self.qvel_i = np.array([j["qvel_index"] for j in motors])
        self.act_i = np.array([j["index"] for j in motors])
        self.sim_only = [a["index"] for a in cfg["model"]["sim_only_actuators"]]  # push motors: always 0
        self.tau_max = np.asarray(cfg["torque_limits"])
        self.n_sub = int(round(cfg["control_dt"] / self.m.opt.timestep))
        if abs(self.m.opt.timestep - cfg["sim_physics_dt"]) > 1e-12:
            raise ValueError(f"model timestep {self.m.opt.timestep} s != sim_physics_dt {cfg['sim_physics_dt']} s")
        self.dt = cfg["control_dt"]
        self.reset(cfg["start"]["sim_qpos"], cfg["start"]["sim_qvel"])

    def reset(self, qpos, qvel):
        self.d.qpos[:], self.d.qvel[:] = qpos, qvel
        self.mj.mj_forward(self.m, self.d)

    def read(self) -> dict:
        d = self.d
        quat = d.qpos[3:7].copy()  # the IMU site has the trunk's orientation
        return {"q": d.qpos[self.qpos_i], "dq": d.qvel[self.qvel_i], "quat": quat, "gyro": d.qvel[3:6].copy(),
                "lin_vel": rotation_matrix(quat).T @ d.qvel[0:3],  # sim only: "state estimator"
                "base_pos": d.qpos[0:3].copy()}  # sim only, for logging

    def send(self, q_des, kp, kd):
        d = self.d
        d.ctrl[self.sim_only] = 0.0
        for _ in range(self.n_sub):
            d.ctrl[self.act_i] = np.clip(kp * (q_des - d.qpos[self.qpos_i]) - kd * d.qvel[self.qvel_i],
                                         -self.tau_max, self.tau_max)
            self.mj.mj_step(self.m, d)
        if not np.all(np.isfinite(d.qpos)):
            raise FloatingPointError("simulation became NaN")


def stand_up(robot, cfg: dict) -> None:
    """deploy.json start.standup: interpolate from the current joint angles to the default pose over
    duration_s, hold for hold_s, at fixed kp, kd (commands at the control rate)."""
    su = cfg["start"]["standup"]
    q0, q1 = robot.read()["q"], np.asarray(cfg["default_joint_pos"])
    kp, kd = np.full(12, su["kp"]), np.full(12, su["kd"])
    n_move, n_hold = int(round(su["duration_s"] / cfg["control_dt"])), int(round(su["hold_s"] / cfg["control_dt"]))
    for k in range(1, n_move + n_hold + 1):
        s = min(k / n_move, 1.0)
        robot.send(q0 + s * (q1 - q0), kp, kd)


def fallen(state: dict) -> bool:
    """Trunk tilted more than ~73° (gravity's body-z component above -0.3), from the IMU alone."""
    return projected_gravity(state["quat"])[2] > -0.3


def run(deploy_dir, model_xml=None, seconds: float = 8.0, command=(0.5, 0.0, 0.0), standup: bool = False,
        lying_pose=None) -> dict:
    """Walk for ``seconds``. With ``standup``, first lie the robot down at ``lying_pose`` [12] and stand up.

    Returns per control tick ``t`` [s], ``qpos`` ``[T, 19]`` and ``qvel`` ``[T, 18]`` after the tick,
    ``action``, ``kp`` and ``fell``.
    """
    policy = Policy(deploy_dir)
    cfg = policy.cfg
    if not cfg.get("hardware_ready"):  # fine in simulation; on a robot this export must not run
        print("deploy.json: not hardware-ready: " + "; ".join(cfg.get("hardware_not_ready_because", ["?"])),
              file=sys.stderr)
    model_xml = model_xml or Path(__file__).resolve().parent.parent / cfg["model"]["file"]
    robot = SimRobot(model_xml, cfg)
    if standup:
        lie_down(robot, cfg, lying_pose)
        stand_up(robot, cfg)
    policy.reset()  # hand-over
    log = {k: [] for k in ("qpos", "qvel", "action", "kp")}
    fell = False
    for _ in range(int(round(seconds / cfg["control_dt"]))):
        state = robot.read()
        q_target, kp, kd, action = policy(state, command)
        robot.send(q_target, kp, kd)
        for k, v in (("qpos", robot.d.qpos), ("qvel", robot.d.qvel), ("action", action), ("kp", kp)):
            log[k].append(np.array(v))
        if fallen(robot.read()):
            fell = True
            break
    out = {k: np.asarray(v) for k, v in log.items()}
    out["t"] = (np.arange(len(out["qpos"])) + 1) * cfg["control_dt"]
    out["fell"] = fell
    return out


# sim only: a crouch like the Go2's lying pose (hip, thigh, calf per leg) [rad]
LYING_POSE = np.array([0.0, 1.25, -2.5] * 4)


def lie_down(robot, cfg: dict, pose=None, seconds: float = 1.0) -> None:
    """Sim only: put the robot on the floor folded at ``pose`` and let it settle, holding the pose."""
    pose = LYING_POSE if pose is None else np.asarray(pose)
    qpos = np.asarray(cfg["start"]["sim_qpos"], float).copy()
    qpos[robot.qpos_i] = pose
    qpos[2] = 0.15  # [m] trunk above the floor; it drops onto the folded legs
    robot.reset(qpos, np.zeros_like(cfg["start"]["sim_qvel"]))
    su = cfg["start"]["standup"]
    for _ in range(int(round(seconds / cfg["control_dt"]))):
        robot.send(pose, np.full(12, su["kp"]), np.full(12, su["kd"]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("deploy_dir", help="folder with deploy.json and policy.onnx (e.g. data/export/PLS)")
    p.add_argument("--model", default=None, help="Go2 MJCF (default: deploy.json model.file next to examples/)")
    p.add_argument("--seconds", type=float, default=8.0)
    p.add_argument("--vx", type=float, default=0.5)
    p.add_argument("--vy", type=float, default=0.0)
    p.add_argument("--yaw", type=float, default=0.0)
    p.add_argument("--standup", action="store_true", help="start lying down and stand up first")
    p.add_argument("--out", default=None, help="write the trajectory to this .npz")
    a = p.parse_args(argv)
    try:
        r = run(a.deploy_dir, a.model, a.seconds, (a.vx, a.vy, a.yaw), a.standup)
    except (ValueError, FileNotFoundError) as e:  # the export does not fit this loop
        p.error(str(e))
    except FloatingPointError as e:  # the policy or the simulation gave NaN: stopped
        print(f"stopped: {e}", file=sys.stderr)
        return 1
    if a.out:
        np.savez(a.out, **r)
    dx = r["qpos"][-1, 0] - r["qpos"][0, 0]
    print(f"{len(r['t'])} ticks ({r['t'][-1]:.2f} s), fell={r['fell']}, forward {dx:.2f} m, "
          f"trunk height {r['qpos'][-1, 2]:.3f} m")
    return 1 if r["fell"] else 0


if __name__ == "__main__":
    sys.exit(main())
