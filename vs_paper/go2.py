"""Unitree Go2: robot constants and the MuJoCo model used for training (docs/model.md §2).

Joint order everywhere in vs_paper (qpos[7:19], qvel[6:18], actuators 0-11, policy actions) is the
Unitree SDK motor order: FR, FL, RR, RL legs, each (hip, thigh, calf). Joint j belongs to leg j // 3
and to group j % 3.

Sources of the numbers (docs/model.md section in brackets):
  * kinematics, link inertias: MuJoCo Menagerie unitree_go2 (BSD-3-Clause)           [§2.6]
  * default pose [§2.2], hard/soft joint limits [§2.3], torque limits [§2.4],
    timestep, substeps and solver [§2.5], collision spheres and frictions [§2.8]:
    the authors' training setup, as docs/model.md states.
"""
from __future__ import annotations

import os
import typing
from pathlib import Path

import numpy as np

ASSET_DIR = Path(__file__).resolve().parent.parent / "assets"
MODEL_XML = ASSET_DIR / "go2.xml"

LEGS = ("FR", "FL", "RR", "RL")
JOINT_GROUPS = ("hip", "thigh", "calf")
JOINT_NAMES = tuple(f"{leg}_{g}" for leg in LEGS for g in JOINT_GROUPS)
NUM_JOINTS = 12

PHYSICS_DT = 0.005  # [s]
N_SUBSTEPS = 4
CTRL_DT = PHYSICS_DT * N_SUBSTEPS  # [s] 50 Hz policy

# [rad] FR, FL, RR, RL x (hip, thigh, calf); base at z = 0.32 m, identity orientation (docs/model.md §2.2).
DEFAULT_JOINT_POS = np.array(
    [-0.1, 0.8, -1.5, 0.1, 0.8, -1.5, -0.1, 1.0, -1.5, 0.1, 1.0, -1.5], dtype=np.float32
)
DEFAULT_BASE_POS = np.array([0.0, 0.0, 0.32], dtype=np.float32)
DEFAULT_QPOS = np.concatenate([DEFAULT_BASE_POS, [1.0, 0.0, 0.0, 0.0], DEFAULT_JOINT_POS]).astype(np.float32)

# [rad] hard limits per joint (docs/model.md §2.3); the MJCF itself has no joint ranges.
_HIP = (-1.0472, 1.0472)
_FRONT_THIGH = (-1.5708, 3.4907)
_REAR_THIGH = (-0.5236, 4.5379)
_CALF = (-2.7227, -0.83776)
HARD_LIMITS = np.array(
    [_HIP, _FRONT_THIGH, _CALF, _HIP, _FRONT_THIGH, _CALF, _HIP, _REAR_THIGH, _CALF, _HIP, _REAR_THIGH, _CALF],
    dtype=np.float32,
)  # [12, 2]
SOFT_LIMIT_FACTOR = 0.9
_mid = HARD_LIMITS.mean(axis=1)
_half = 0.5 * (HARD_LIMITS[:, 1] - HARD_LIMITS[:, 0]) * SOFT_LIMIT_FACTOR
SOFT_LIMITS = np.stack([_mid - _half, _mid + _half], axis=1).astype(np.float32)  # [12, 2]

TORQUE_LIMITS = np.tile(np.array([23.7, 23.7, 35.55], dtype=np.float32), 4)  # [N·m] per joint

TOTAL_MASS = 15.424408  # [kg] compiled mass of assets/go2.xml (docs/model.md §2.6: 15.4243)
FOOT_RADIUS = 0.0175  # [m]

# Geom groups by name (docs/model.md §2.8, §6 #17, §7).
BASE_GEOMS = ("base_0", "base_1", "base_2")
HIP_GEOMS = tuple(f"{leg}_hip" for leg in LEGS)
THIGH_GEOMS = tuple(f"{leg}_thigh" for leg in LEGS)
CALF_GEOMS = tuple(f"{leg}_calf_{i}" for leg in LEGS for i in (0, 1))
FOOT_GEOMS = LEGS  # the foot spheres are named FR, FL, RR, RL
TERMINATION_GEOMS = BASE_GEOMS + HIP_GEOMS  # floor penetration ends the episode
COLLISION_PENALTY_GEOMS = BASE_GEOMS + HIP_GEOMS + THIGH_GEOMS  # counted within 5 cm of the floor
FOOT_SITES = LEGS
FOOT_BODIES = tuple(f"{leg}_foot" for leg in LEGS)
HIP_BODIES = tuple(f"{leg}_hip" for leg in LEGS)
TRUNK_BODY = "trunk"

#: which robot spheres collide with the floor (see :func:`load_model`)
Contacts = typing.Literal["feet", "all"]
CONTACT_MODES = typing.get_args(Contacts)


def load_model(contacts: str = "feet", xml_path: str | os.PathLike | None = None):
    """Compile the Go2 MJCF into a ``mujoco.MjModel``.

    Args:
      contacts: ``"feet"`` keeps floor contact only for the four foot spheres (the training model: the
        other 19 spheres enter rewards and terminations only as analytic floor distances, docs/model.md §13.10);
        ``"all"`` lets all 23 spheres collide with the floor, as in the authors' MJCF.
      xml_path: another MJCF with the same bodies and geoms (e.g. a terrain scene); default
        ``assets/go2.xml``.
    """
    import mujoco

    if contacts not in CONTACT_MODES:
        raise ValueError(f"contacts={contacts!r}; valid choices: {CONTACT_MODES}")
    path = Path(xml_path) if xml_path is not None else MODEL_XML
    if not path.is_file():
        raise FileNotFoundError(
            f"Go2 model not found at {path}. It ships with the repository in assets/; "
            "run from a full checkout (git clone) rather than a copied vs_paper/ folder."
        )
    model = mujoco.MjModel.from_xml_path(str(path))
    check_model(model)
    if contacts == "feet":
        feet = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in FOOT_GEOMS}
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        for g in range(model.ngeom):
            if g not in feet and g != floor and model.geom_bodyid[g] != 0:
                model.geom_contype[g] = 0
                model.geom_conaffinity[g] = 0
    return model


def check_model(model) -> None:
    """Raise if ``model`` does not have the joint order and actuators vs_paper relies on."""
    import mujoco

    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[i, 0]) for i in range(12)]
    expected = [f"{n}_joint" for n in JOINT_NAMES]
    if model.nu != 14 or names != expected:
        raise ValueError(
            f"model actuators {names} (nu={model.nu}) do not match the vs_paper joint order {expected} "
            "+ f_x, f_y push motors; build scenes on top of assets/go2.xml"
        )
    for n in FOOT_GEOMS + COLLISION_PENALTY_GEOMS + CALF_GEOMS:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) < 0:
            raise ValueError(f"model lacks geom {n!r}")


def ids(model, kind: str, names) -> np.ndarray:
    """Ids of named objects (kind: 'geom', 'body', 'site'); raises on an unknown name."""
    import mujoco

    obj = {"geom": mujoco.mjtObj.mjOBJ_GEOM, "body": mujoco.mjtObj.mjOBJ_BODY, "site": mujoco.mjtObj.mjOBJ_SITE}[kind]
    out = []
    for n in names:
        i = mujoco.mj_name2id(model, obj, n)
        if i < 0:
            raise ValueError(f"no {kind} named {n!r} in the model")
        out.append(i)
    return np.array(out, dtype=np.int32)


def subtree_matrix(model) -> np.ndarray:
    """``[nbody, nbody]`` float32 0/1: row ``b`` marks the bodies of ``b``'s subtree (``b`` and its
    descendants), so ``subtree_matrix(m) @ body_mass`` is ``body_subtreemass``. C MuJoCo and MuJoCo Warp
    divide the subtree CoM by that model field, which MJX's JAX physics does not read: an engine that
    randomizes ``body_mass`` keeps it in step from this (:mod:`vs_paper.cphysics`, :mod:`vs_paper.warp_physics`)."""
    s = np.eye(model.nbody, dtype=np.float32)
    for c in range(model.nbody - 1, 0, -1):  # a parent's id is below its children's
        s[model.body_parentid[c]] += s[c]
    return s


#: lines mujoco.mjx prints (with print, not logging or warnings) when the optional warp-lang GPU backend
#: is absent; vs_paper uses the JAX backend only, so they are noise in every log and executed notebook
_WARP_NOISE = ("Failed to import warp:", "Failed to import mujoco_warp:")


def import_mjx():
    """``mujoco.mjx``, imported without the warp notice it prints (:data:`_WARP_NOISE`); anything else it
    prints still reaches the user."""
    import contextlib
    import io
    import sys

    if "mujoco.mjx" not in sys.modules:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            import mujoco.mjx  # noqa: F401  (mujoco/mjx/warp/__init__.py prints the lines above)
        for line in buf.getvalue().splitlines():
            if not line.startswith(_WARP_NOISE):
                print(line)
    return sys.modules["mujoco.mjx"]
