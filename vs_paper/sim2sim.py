"""Sim-to-sim: run an exported policy (ONNX + deploy.json) in plain MuJoCo, as a robot loop would.

The loop reads only ``deploy.json`` through :class:`vs_paper.deploy.DeployedPolicy`: 50 Hz policy,
PD at the physics rate (200 Hz) with the torque clip, observations built from simulator state the
way the robot builds them from its IMU and encoders. It uses the C simulator (``mujoco``), all 23
collision spheres, so it is a second, independent physics path next to the MJX training env.

Scenarios: ``flat``; ``payload`` (+5 kg on the trunk; training saw up to +3 kg); ``rough`` (random
steps up to 4 cm, never seen in training); ``push`` (one 0.1 s, 150 N push from the side at t = 3 s).
"""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from vs_paper import go2
from vs_paper.deploy import DeployedPolicy

SCENARIOS = ("flat", "payload", "rough", "push")


def rough_terrain_xml(seed: int = 0, n: int = 400, max_height: float = 0.04, extent: float = 6.0) -> str:
    """The Go2 MJCF with random flat boxes (steps of up to ``max_height`` m) around the start."""
    rng = np.random.default_rng(seed)
    boxes = []
    for i in range(n):
        x, y = rng.uniform(-1.0, extent), rng.uniform(-extent / 2, extent / 2)
        if abs(x) < 0.5 and abs(y) < 0.4:  # keep the start area flat
            continue
        sx, sy = rng.uniform(0.1, 0.35, 2)
        h = rng.uniform(0.005, max_height)
        boxes.append(f'<geom name="step{i}" type="box" pos="{x:.3f} {y:.3f} {h / 2:.4f}" size="{sx:.3f} {sy:.3f} '
                     f'{h / 2:.4f}" rgba="0.45 0.4 0.35 1" friction="1 0.02 0.01" condim="3"/>')
    xml = go2.MODEL_XML.read_text()
    anchor = '<geom name="floor"'
    if anchor not in xml:
        raise ValueError("assets/go2.xml has no floor geom to put the terrain on")
    return xml.replace(anchor, "\n    ".join(boxes) + "\n    " + anchor, 1)


def load_scenario_model(scenario: str, seed: int = 0) -> mujoco.MjModel:
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; valid: {SCENARIOS}")
    if scenario != "rough":
        m = go2.load_model(contacts="all")
    else:
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "go2_rough.xml"
            p.write_text(rough_terrain_xml(seed))
            m = go2.load_model(contacts="all", xml_path=p)
    if scenario == "payload":
        m.body_mass[m.body("trunk").id] += 5.0
    return m


def _trunk_rot(d) -> np.ndarray:
    """Trunk orientation ``[3, 3]`` (body -> world) from the free joint's quaternion, as an IMU reports it.
    (``d.xmat`` after ``mj_step`` is the orientation before the step's integration, 5 ms old.)"""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, d.qpos[3:7])
    return rot.reshape(3, 3)


def _obs_parts(m, d, command) -> dict:
    rot = _trunk_rot(d)
    return {
        "base_lin_vel": rot.T @ d.qvel[0:3],
        "base_ang_vel": d.qvel[3:6].copy(),
        "projected_gravity": rot.T @ np.array([0.0, 0.0, -1.0]),
        "joint_pos_minus_default": d.qpos[7:] - go2.DEFAULT_JOINT_POS,
        "joint_vel": d.qvel[6:].copy(),
        "command": np.asarray(command, np.float64),
    }


def run(deploy_dir: str | os.PathLike, scenario: str = "flat", command=(0.5, 0.0, 0.0), seconds: float = 8.0,
        seed: int = 0, clip_targets: bool = True, render: tuple[int, int] | None = None) -> dict:
    """One episode from ``deploy.json``'s ``start.sim_qpos``. Returns ``fell``, ``fall_time`` [s],
    ``tracking_error`` [m/s] (|c − mean‖v_xy‖|), per control step ``t`` ``[T]`` [s], ``kp`` ``[T, 12]``,
    ``action`` ``[T, action_size]`` and the state after the step ``qpos`` ``[T, 19]``, ``qvel`` ``[T, 18]``,
    and, with ``render=(width, height)``, RGB ``frames`` at 25 Hz (raises if no offscreen GL context
    can be created)."""
    pol = DeployedPolicy(deploy_dir)
    m = load_scenario_model(scenario, seed)
    renderer = mujoco.Renderer(m, render[1], render[0]) if render else None
    scene_opt = mujoco.MjvOption()
    scene_opt.sitegroup[:] = 0  # hide sites; show visual (1) and collision (3) geoms
    scene_opt.geomgroup[1] = scene_opt.geomgroup[3] = 1
    d = mujoco.MjData(m)
    d.qpos[:] = pol.cfg["start"]["sim_qpos"]
    d.qvel[:] = pol.cfg["start"]["sim_qvel"]
    mujoco.mj_forward(m, d)
    n_sub = int(round(pol.cfg["control_dt"] / m.opt.timestep))
    lim = np.asarray(pol.cfg["torque_limits"])
    steps = int(round(seconds / pol.cfg["control_dt"]))
    kps, acts, qpos, qvel, speeds, frames = [], [], [], [], [], []
    fell, fall_time = False, math.nan
    trunk = m.body("trunk").id
    push_window = (150, 155)  # 0.1 s at t = 3 s
    for k in range(steps):
        out = pol.step(_obs_parts(m, d, command), clip_targets=clip_targets)
        q_t, kp, kd = out["q_target"], out["kp"], out["kd"]
        if scenario == "push" and push_window[0] <= k < push_window[1]:
            d.xfrc_applied[trunk, :3] = [0.0, -150.0, 0.0]
        else:
            d.xfrc_applied[trunk, :3] = 0.0
        for _ in range(n_sub):
            d.ctrl[:12] = np.clip(kp * (q_t - d.qpos[7:]) - kd * d.qvel[6:], -lim, lim)
            mujoco.mj_step(m, d)
        if not np.all(np.isfinite(d.qpos)):
            raise FloatingPointError(f"MuJoCo state became NaN at step {k} ({scenario})")
        kps.append(kp)
        acts.append(out["action"])
        qpos.append(d.qpos.copy())
        qvel.append(d.qvel.copy())
        rot = _trunk_rot(d)
        speeds.append(np.linalg.norm((rot.T @ d.qvel[0:3])[:2]))
        if rot[2, 2] < 0.3 or d.qpos[2] < 0.12:
            fell, fall_time = True, (k + 1) * pol.cfg["control_dt"]
            break
        if renderer is not None and k % 2 == 0:
            renderer.update_scene(d, camera=_tracking_camera(d), scene_option=scene_opt)
            frames.append(renderer.render())
    c = float(np.linalg.norm(command[:2]))
    res = {"scenario": scenario, "fell": fell, "fall_time": fall_time, "kp": np.asarray(kps),
           "action": np.asarray(acts), "qpos": np.asarray(qpos), "qvel": np.asarray(qvel),
           "t": (np.arange(len(kps)) + 1) * pol.cfg["control_dt"],
           "tracking_error": float(abs(c - np.mean(speeds))) if speeds else math.nan}
    if renderer is not None:
        res["frames"] = frames
        renderer.close()
    return res


def _tracking_camera(d):
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = d.qpos[:3]
    cam.distance, cam.azimuth, cam.elevation = 1.6, 135.0, -20.0
    return cam
