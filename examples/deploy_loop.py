"""Robot-side reference loop for a vs_paper export, on ``deploy.json`` + ``policy.onnx`` alone, in plain MuJoCo.

It imports numpy, onnxruntime, mujoco and :mod:`vs_paper.deploy` (the export's reader, which needs no
JAX): the same control law ``vs_paper.robot`` runs on a Go2 over Unitree's SDK. Its parts:

* :class:`vs_paper.deploy.DeployedPolicy` -- deploy.json + ONNX: sensor readings -> observation ->
  network -> (q_target, kp, kd), once per control tick (20 ms).
* :func:`stand_up` -- from the current joint angles to the default pose at fixed, moderate gains, then
  hand over to the policy (deploy.json ``start.standup``, :func:`vs_paper.deploy.standup_targets`).
* :class:`SimRobot` -- plain MuJoCo on assets/go2.xml standing in for the robot. ``read()`` returns
  what the Go2's low-level state gives (joint q, dq in SDK motor order, IMU quaternion and gyroscope);
  ``send()`` runs the motor PD at the physics rate for one control tick, as the motor drivers do.

Run from the repository root::

    python examples/deploy_loop.py data/export/PLS --seconds 8 --vx 0.5 [--standup] [--out traj.npz]

On a Go2 run ``python -m vs_paper.robot`` instead (README "On a Go2"). This loop warns on an export
whose deploy.json does not say ``"hardware_ready": true``, sends a command slower than deploy.json's
``command_deadband`` as standing (saying so, as ``vs_paper.robot`` does), refuses a deploy.json whose
observation or action layout does not fit the ONNX network, and stops on a non-finite action (one NaN stiffness
component would make every Kp and Kd NaN; on the robot: damp, kp = 0, kd = start.standup.kd).
"""
from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # vs_paper from a checkout, no install needed
from vs_paper.deploy import DeployedPolicy, apply_deadband, fallen, rotation_matrix, standup_targets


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
    q_des, kp, kd = standup_targets(robot.read()["q"], cfg)
    for q in q_des:
        robot.send(q, kp, kd)


def run(deploy_dir, model_xml=None, seconds: float = 8.0, command=(0.5, 0.0, 0.0), standup: bool = False,
        lying_pose=None) -> dict:
    """Walk for ``seconds``. With ``standup``, first lie the robot down at ``lying_pose`` [12] and stand up.

    Returns per control tick ``t`` [s], ``qpos`` ``[T, 19]`` and ``qvel`` ``[T, 18]`` after the tick,
    ``action``, ``kp`` and ``fell``.
    """
    policy = DeployedPolicy(deploy_dir)
    cfg = policy.cfg
    if not cfg.get("hardware_ready"):  # fine in simulation; on a robot this export must not run
        print("deploy.json: not hardware-ready: " + "; ".join(cfg.get("hardware_not_ready_because", ["?"])),
              file=sys.stderr)
    command, held = apply_deadband(cfg, command)  # as vs_paper.robot: slower than shown safe -> standing
    if held:
        print(f"deploy.json: {held}", file=sys.stderr)
    model_xml = model_xml or Path(__file__).resolve().parent.parent / cfg["model"]["file"]
    robot = SimRobot(model_xml, cfg)
    if standup:
        lie_down(robot, cfg, lying_pose)
        stand_up(robot, cfg)
    policy.reset()  # hand-over
    log = {k: [] for k in ("qpos", "qvel", "action", "kp")}
    fell = False
    for _ in range(int(round(seconds / cfg["control_dt"]))):
        out = policy.from_sensors(robot.read(), command)
        robot.send(out["q_target"], out["kp"], out["kd"])
        for k, v in (("qpos", robot.d.qpos), ("qvel", robot.d.qvel), ("action", out["action"]), ("kp", out["kp"])):
            log[k].append(np.array(v))
        if fallen(robot.read()["quat"]):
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
