"""MuJoCo Menagerie's Go2 MJX model (unitree_go2/scene_mjx.xml + go2_mjx.xml) beside ours, for the
benchmarks: loaded without its visual meshes, so only those two XML files need to be present.

* :func:`load` compiles menagerie's scene with every mesh geom and mesh asset deleted (visual only there:
  they neither collide nor carry mass, the bodies have explicit inertials); ``feet_only`` also stops
  every geom but the four foot spheres from colliding, as our training model does (``go2.load_model``).
* :func:`solver_options` reads the ``<option>`` solver settings of a compiled model, so ours can take
  menagerie's (:func:`with_options`).
* :func:`map_state` carries states of our model over to menagerie's by joint name (the joint order
  differs: ours is the SDK's FR, FL, RR, RL, menagerie's the body tree's FL, FR, RL, RR; both bases
  have the same frame and inertia), with the position servos' targets at the joints' positions.
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

FILES = ("scene_mjx.xml", "go2_mjx.xml")
FOOT_GEOMS = ("FL", "FR", "RL", "RR")
#: MjOption fields that make up "the solver settings" (the time step and integrator are left alone)
SOLVER_FIELDS = ("solver", "iterations", "ls_iterations", "tolerance", "ls_tolerance", "cone", "impratio")


def check_folder(folder) -> Path:
    """``folder`` resolved, or a SystemExit naming the missing file (menagerie's ``unitree_go2/``)."""
    if folder is None:
        raise SystemExit("--menagerie-go2 needs a folder holding menagerie's unitree_go2 " + " and ".join(FILES))
    folder = Path(folder).resolve()
    for name in FILES:
        if not (folder / name).is_file():
            raise SystemExit(f"{folder / name} not found: --menagerie-go2 wants menagerie's unitree_go2 folder "
                             f"(only {' and '.join(FILES)} are read)")
    return folder


def load(folder, feet_only: bool = False):
    """menagerie's Go2 MJX scene as a ``mujoco.MjModel``, its mesh geoms and meshes deleted before compiling."""
    import mujoco

    folder = check_folder(folder)
    spec = mujoco.MjSpec.from_file(str(folder / FILES[0]))
    for g in list(spec.geoms):
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(g)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    if feet_only:  # the feet touch the floor only (not each other), as in our model
        for g in spec.geoms:
            if g.name in FOOT_GEOMS:
                g.conaffinity = 0
            elif g.name != "floor":
                g.contype = g.conaffinity = 0
    model = spec.compile()
    missing = [n for n in FOOT_GEOMS if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) < 0]
    if missing:
        raise SystemExit(f"{folder / FILES[1]}: no foot geoms {missing}; is this menagerie's unitree_go2?")
    return model


def solver_options(model) -> dict:
    """The :data:`SOLVER_FIELDS` of a compiled model's options, as plain Python numbers."""
    return {k: (int(v) if isinstance(v, (int, np.integer)) or hasattr(v, "value") else float(v))
            for k, v in ((k, getattr(model.opt, k)) for k in SOLVER_FIELDS)}


def with_options(model, options: dict):
    """A copy of ``model`` with ``options`` (:func:`solver_options`) set."""
    m = copy.copy(model)
    for k, v in options.items():
        setattr(m.opt, k, v)
    return m


def map_state(src, dst, qpos, qvel):
    """States ``qpos [B, src.nq]``, ``qvel [B, src.nv]`` of model ``src`` as ``(qpos, qvel, ctrl)`` of ``dst``.

    Joints are matched by name (the free joints by type); ``ctrl`` [B, dst.nu] holds each hinge actuator's
    joint position clipped to its control range (menagerie's actuators are position servos: this
    holds the pose), 0 for any other actuator. Raises, naming it, if a hinge joint of ``dst`` has no namesake in ``src``."""
    import mujoco

    qpos, qvel = np.asarray(qpos), np.asarray(qvel)
    out_q = np.tile(dst.qpos0, (len(qpos), 1)).astype(qpos.dtype)
    out_v = np.zeros((len(qvel), dst.nv), qvel.dtype)
    free = mujoco.mjtJoint.mjJNT_FREE
    for j in range(dst.njnt):
        if dst.jnt_type[j] == free:
            s = int(np.flatnonzero(src.jnt_type == free)[0])
            nq, nv = 7, 6
        else:
            name = mujoco.mj_id2name(dst, mujoco.mjtObj.mjOBJ_JOINT, j)
            s = mujoco.mj_name2id(src, mujoco.mjtObj.mjOBJ_JOINT, name)
            if s < 0:
                raise ValueError(f"joint {name!r} of the menagerie model has no namesake in ours")
            nq = nv = 1
        qa, qs, va, vs = dst.jnt_qposadr[j], src.jnt_qposadr[s], dst.jnt_dofadr[j], src.jnt_dofadr[s]
        out_q[:, qa:qa + nq] = qpos[:, qs:qs + nq]
        out_v[:, va:va + nv] = qvel[:, vs:vs + nv]
    joints = dst.actuator_trnid[:, 0]
    hinge = (dst.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT) & (dst.jnt_type[joints] == mujoco.mjtJoint.mjJNT_HINGE)
    ctrl = np.where(hinge, out_q[:, dst.jnt_qposadr[joints]], 0.0)
    lo, hi = dst.actuator_ctrlrange[:, 0], dst.actuator_ctrlrange[:, 1]
    ctrl = np.where(dst.actuator_ctrllimited.astype(bool), np.clip(ctrl, lo, hi), ctrl)
    return out_q, out_v, ctrl.astype(qpos.dtype)
