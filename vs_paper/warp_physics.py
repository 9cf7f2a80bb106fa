"""MJX's Warp implementation of the physics (``EnvConfig.physics_impl="warp"``, issue 47): what differs from
MJX's JAX implementation for the env, kept here so that the default (JAX) path of :mod:`vs_paper.env` is
the code it always was.

MJX 3.17.0 steps a model put with ``mjx.put_model(m, impl="warp")`` and data put with ``mjx.put_data(m, d,
impl="warp", naconmax=..., njmax=...)`` through its own vendored copy of MuJoCo Warp
(``mujoco.mjx.third_party.mujoco_warp``, not the PyPI ``mujoco-warp`` package); it needs ``warp-lang`` (its
``warp`` extra pins 1.18.0) and, for speed, a CUDA GPU. Three things differ for the env:

* the contact buffer is one for all worlds (``naconmax`` counts the contacts of every env of the program
  together), so the env must know how many envs one program steps (``worlds``);
* the contact and constraint-count fields of ``mjx.Data`` are not per env (``DATA_NON_VMAP``): merging two
  batched states with ``jax.tree.map(jnp.where, ...)`` would give them a batch axis, so the env merges
  with ``mjx.Data.where``, which keeps them;
* a world whose contacts or constraint rows exceed the buffers is flagged in ``data._impl.overflow`` (and
  loses contacts) where the JAX implementation never overflows: the env treats it as a physics failure
  (as a NaN: the step is void, the episode ends), so a too-small buffer shows in the ``nan`` metric. The
  same field also flags a solver that stopped at its iteration caps, which is no failure (:data:`LOST`).

Per-env domain randomization works by vmapping over model fields, as with JAX: MJX's Warp vmap rule
batches a model field only where ``mujoco.mjx.warp.types._BATCH_DIM["Model"]`` says it may be batched;
:func:`check_batchable` refuses a randomized field that may not (none of today's: geom friction, body mass
and gravity all may).
"""
from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np

#: set to 1 to let ``physics_impl="warp"`` run on Warp's CPU device (slow: tests only)
CPU_ENV = "VS_PAPER_WARP_CPU"
#: the warp-lang MJX 3.17.0 pins (``mujoco-mjx[warp]``) and scripts/gpu_wheels.sh WARP=1 downloads
WARP_LANG = "warp-lang==1.18.0"


def check_available() -> None:
    """Raise one RuntimeError saying why unless MJX's Warp physics can run here: a CUDA device that jax
    sees (or ``$VS_PAPER_WARP_CPU=1``: Warp's CPU device, for tests), and warp-lang importable."""
    from vs_paper import go2

    platforms = sorted({d.platform for d in jax.devices()})
    if "gpu" not in platforms and os.environ.get(CPU_ENV) != "1":
        raise RuntimeError(
            f"EnvConfig.physics_impl='warp' runs MJX's Warp physics on an NVIDIA GPU, and jax sees no CUDA "
            f"device here (platforms {platforms}): use physics_impl='jax' (the default) on this machine "
            f"(tests may run Warp's slow CPU device with {CPU_ENV}=1)")
    go2.import_mjx()
    import mujoco.mjx.warp as mjxw

    if not mjxw.WARP_INSTALLED:
        raise RuntimeError(f"EnvConfig.physics_impl='warp' needs {WARP_LANG} (MJX 3.17.0's pin), which is not "
                           "importable here: install it (GPU machine: scripts/warp.sh, docs/gpu.md)")


def gpu_default(devices: int | None = None) -> tuple[str, str]:
    """``(physics_impl, why)`` for a new training run that names none: ``"warp"`` where jax's backend is a
    CUDA GPU, the run uses one device (``devices``: TrainConfig.devices, None = its default 1) and
    warp-lang imports and sees a CUDA device; ``"jax"`` elsewhere (a CPU run is the program it always was).

    Why Warp: the 7-policy program trained at 2.32x the env steps/s of MJX's JAX physics on an H200 and at
    2.55x on an H100 (the 4-policy one at 2.13x and 2.34x), and benchmarks/warp_check.py found the same
    physics on both cards: both conditions of the decision rule in benchmarks/RESULTS.md."""
    if jax.default_backend() != "gpu":
        return "jax", f"jax's backend is {jax.default_backend()}"
    if (devices if devices is not None else 1) != 1:
        return "jax", f"devices={devices}: MJX's Warp physics runs on one device"
    try:
        check_available()
    except RuntimeError as e:  # its one message: no warp-lang here
        return "jax", str(e)
    import warp as wp

    if not wp.is_cuda_available():
        return "jax", f"{WARP_LANG} sees no CUDA device (it may need a newer NVIDIA driver than this one)"
    return "warp", "MJX's Warp physics, the GPU default: 2.3x (H200) to 2.5x (H100) the env steps/s of jax"


def check_batchable(fields) -> None:
    """Raise a ValueError naming each of ``fields`` (mjx.Model field names, dotted for options:
    ``opt.gravity``) that MJX's Warp vmap rule does not batch: randomizing it per env would fail or be
    lost."""
    import mujoco.mjx.warp.types as wtypes

    batch = wtypes._BATCH_DIM["Model"]  # MJX's own table of per-world model fields
    bad = [f for f in fields if not batch.get(f.replace(".", "__"), False)]
    if bad:
        raise ValueError(f"EnvConfig.physics_impl='warp': domain randomization changes model fields {bad} per "
                         "env, which MJX's Warp implementation cannot batch; switch domain_rand off or use "
                         "physics_impl='jax'")


def buffer_sizes(m, worlds: int) -> tuple[int, int]:
    """``(naconmax, njmax)`` for ``worlds`` envs of model ``m``: every colliding robot geom is a sphere whose
    only possible contact is the floor plane (the robot's own pairs are excluded), so one contact per such
    geom per world, each with the rows of its friction cone (pyramidal: 2 (condim − 1), elliptic: condim).
    Exact bounds rather than MuJoCo Warp's heuristic defaults: its solver's work grows with njmax."""
    import mujoco

    if not (isinstance(worlds, int) and worlds >= 1):
        raise ValueError(f"worlds={worlds!r}: want the number of envs one program steps (an int >= 1)")
    robot = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0 and (m.geom_contype[g] or m.geom_conaffinity[g])]
    if any(m.geom_type[g] != mujoco.mjtGeom.mjGEOM_SPHERE for g in robot):
        raise ValueError("physics_impl='warp' sizes its contact buffer for a robot of colliding spheres only")
    condim = m.geom_condim[robot] if robot else np.zeros(0, int)
    rows = condim if m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else np.where(condim > 1, 2 * (condim - 1), 1)
    return worlds * len(robot), max(int(rows.sum()), 1)


#: the model field MuJoCo Warp reads with ``body_mass`` for the subtree centres of mass (and C MuJoCo does):
#: :func:`with_subtree_mass` keeps it equal to the randomized masses' subtree sums
SUBTREE_MASS = "body_subtreemass"


def with_subtree_mass(sys, subtree):
    """``sys`` with ``body_subtreemass`` = ``subtree @ body_mass`` (``subtree``: :func:`vs_paper.go2.subtree_matrix`).

    MuJoCo Warp divides each subtree's mass-weighted position by ``body_subtreemass``, a model field set
    once by ``put_model``, where MJX's JAX ``com_pos`` sums ``body_mass`` itself. With randomized masses and
    the field left alone, Warp's ``subtree_com`` (the env's CoM) is off while the dynamics are not: the
    ``com`` reward term was the one term apart in a JAX/Warp comparison (3.3e-4 per step at most)."""
    return sys.tree_replace({SUBTREE_MASS: jnp.asarray(subtree) @ sys.body_mass})


def put(m, d, worlds: int):
    """``(mjx.Model, mjx.Data)`` of ``m`` and ``d`` on MJX's Warp implementation for ``worlds`` envs.

    The model warns (a line printed from the GPU) only of the :data:`LOST` overflows: MuJoCo Warp's default
    also prints a line for every world whose solver stopped at its iteration caps, which the model's
    Newton 6/6 reaches in most steps (27,000 lines in one 4,096-env warp_check on an H200, more than 16 MiB
    from one throughput run), burying a training log."""
    from mujoco import mjx

    naconmax, njmax = buffer_sizes(m, worlds)
    mx = mjx.put_model(m, impl="warp")
    mx = mx.replace(opt=mx.opt.replace(_impl=mx.opt._impl.replace(warn_overflow=LOST)))
    return mx, mjx.put_data(m, d, impl="warp", naconmax=naconmax, njmax=njmax)


def select(cond, a, b):
    """``a`` where ``cond`` else ``b``, for two states of one env (``mjx.Data.where``: the fields shared by
    all worlds keep ``b``'s)."""
    return b.where(cond, a)


#: the bits of MuJoCo Warp's ``OverflowType`` that mean a full buffer (lost contacts or constraint rows):
#: NEFC, NJMAX_NNZ, BROADPHASE, NARROWPHASE, CCD, HFIELD, NVMAX, EPA_HORIZON. The others are not lost
#: physics: ITERATIONS (1 << 9) and LS_ITERATIONS (1 << 10) say the solver stopped at its iteration caps,
#: as MJX's JAX solver does without a word (the model's Newton 6/6), and the sensor bits have no sensor here.
LOST = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 4) | (1 << 5) | (1 << 7) | (1 << 8)


def overflowed(data) -> jax.Array:
    """[] bool: this world lost contacts or constraint rows to a full buffer in the last substeps (the
    :data:`LOST` bits of MJX Warp's per-world overflow flags; a solver that hit its iteration cap is not)."""
    return (jnp.asarray(data._impl.overflow) & LOST) != 0
