"""MuJoCo's C simulator as the env's physics: the same env, with each control step's substeps run in C.

:class:`CPhysics` is what a :class:`~vs_paper.env.Go2Env` made with ``physics="c"`` runs for its physics
substeps (``go2.N_SUBSTEPS`` steps under the PD law, ``mjx.step`` in the MJX env): the whole batch in MuJoCo C
(``mujoco.batch.Batch``, one simulation per env), called from inside the jitted program as a named host call
(:mod:`vs_paper.host_call`: ``jax.pure_callback``'s semantics, and the program can be cached across processes;
the name is the model's digest, and envs of one model share one engine, :meth:`CPhysics.shared`). Everything
else — policy, action delay, pushes, randomization draws, terminations, observations, auto-reset — stays the
env's own JAX code, so an episode draws the same pushes, delays and model parameters as with MJX. What differs
is the engine: MuJoCo C in float64 (its state handed back to the env in float32 after each control step) instead
of MJX in float32, with the mass matrix dense (the MJCF's sparse layout is the same physics to rounding, and
slower in C), constraint islands off (MJX has none) and C's own reset of an unstable state off (a NaN reaches
the env, which treats it as a physics NaN; a NaN state is not handed to C at all). Subtree masses follow the
randomized body masses, as MJX computes them. The PD law runs at every substep in numpy, float64: τ =
clip(ms·(Kp(q* − q) − Kd q̇), ±τ_max) as ``control.pd_torque``.

Trajectories agree at first and drift apart chaotically; what a protocol measures agrees within its
statistics (``tests/test_cphysics.py``; ``scripts/engine_check.py`` for the committed policies). On a
CPU a C substep costs a fraction of an MJX one, which is why the push test uses it
(``evaluate.push_trials(engine="c")``); on a GPU MJX's batch is the faster one.

The batch steps a copy of the model without the geoms that can never collide (visual geoms, and with
feet-only contacts every sphere but the feet; :func:`idle_geoms_removed`): MuJoCo C spends about an eighth
of a step on those geoms' kinematics and its broadphase, and they change nothing in the dynamics (the model's
bodies, joints, inertias, actuators and options are those of the full model; the remaining geoms are the
full model's). Their positions, which the env reads (``geom_xpos``: floor distances for terminations and
rewards), are computed from their bodies' frames after each control step in MuJoCo's own order of
operations, so every field handed back has the bits of the full model's (``tests/test_cphysics.py``).

What a control step hands back: the state (``time``, ``qpos``, ``qvel``, ``qacc_warmstart``), ``ctrl``
(the last substep's torques and push force), and the position and velocity quantities the env reads
(``xpos``, ``geom_xpos``, ``site_xpos``, ``subtree_com``, ``cvel``), which, as after ``mjx.step``, are
those of the state before the last substep's integration. Other ``Data`` fields keep their input
values. Per-env model fields are those that ``randomization.apply_model_params`` changes
(:data:`DR_FIELDS`; the test suite checks that it changes no others). Inside
:meth:`CPhysics.restarted_frozen` (the push trials) a trial that the env restarted after its fall is not simulated;
inside :meth:`CPhysics.identical_shared` (the DR-off push trials) envs with bitwise-identical inputs are simulated once.
"""
from __future__ import annotations

import contextlib
import copy
import ctypes
import hashlib
import os
import threading
import weakref

import jax
import jax.numpy as jnp
import numpy as np

from vs_paper import go2, host_call

#: the mjx.Model fields that domain randomization sets per env (randomization.apply_model_params)
DR_FIELDS = ("body_mass", "geom_friction", "opt.gravity")
#: the Data fields a control step hands back (derived ones as after mjx.step)
_DERIVED = ("xpos", "geom_xpos", "site_xpos", "subtree_com", "cvel")
#: host-call name -> the engine that answers it (weak: a name is free again once its engine is gone)
_OWNERS: dict = {}
#: model digest -> the engine :meth:`CPhysics.shared` hands out for it
_SHARED: dict = {}


class _TimeCallback:
    """libmujoco's ``mjcb_time`` global, switched off while any :func:`timers_off` is inside."""

    def __init__(self):
        self.lock = threading.Lock()
        self.users = 0  # timers_off blocks in progress (any thread)
        self.saved = None  # the callback they set aside
        self._ptr = False  # ctypes.c_void_p of the global; None: the library was not found

    def pointer(self):
        if self._ptr is False:
            import mujoco

            try:
                lib = ctypes.CDLL(os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}"))
                self._ptr = ctypes.c_void_p.in_dll(lib, "mjcb_time")
            except (OSError, ValueError):  # another platform's or build's library name: the timers stay on
                self._ptr = None
        return self._ptr


_TIME_CALLBACK = _TimeCallback()


@contextlib.contextmanager
def timers_off():
    """MuJoCo C without its profiling timers (``mjData.timer``) while inside, in this process.

    MuJoCo times each stage of a step through the ``mjcb_time`` callback, and the Python bindings install
    one (a clock read, with a check for a Python callback) that a step calls 32 times: 8 % of the C
    engine's step, measured at 1000 envs. The timers' values go to ``mjData.timer`` only, which nothing
    here reads; every other field keeps its bits (``tests/test_cphysics.py``). Nested and concurrent uses
    share one switch: the callback comes back when the last of them ends."""
    cb = _TIME_CALLBACK
    ptr = cb.pointer()
    if ptr is None:
        yield
        return
    with cb.lock:
        if cb.users == 0:
            cb.saved, ptr.value = ptr.value, None
        cb.users += 1
    try:
        yield
    finally:
        with cb.lock:
            cb.users -= 1
            if cb.users == 0:
                ptr.value = cb.saved


def model_digest(m, drop_idle_geoms: bool = True) -> str:
    """sha256 (16 hex digits) of a compiled model's MJB bytes and ``drop_idle_geoms``: what a control step
    of :class:`CPhysics` depends on besides its inputs."""
    import mujoco

    buf = np.zeros(mujoco.mj_sizeModel(m), np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return hashlib.sha256(buf.tobytes() + bytes([drop_idle_geoms])).hexdigest()[:16]


def _free_name(digest: str) -> str:
    """The host-call name of an engine of this model: ``vs_paper_cphysics_<digest>``, the same in every
    process (so its programs are the same programs, and cached as such), or with a suffix where another
    live engine of the same model holds it."""
    base, k = f"vs_paper_cphysics_{digest}", 0
    while True:
        name = base if k == 0 else f"{base}_{k}"
        owner = _OWNERS.get(name)
        if owner is None or owner() is None:
            return name
        k += 1


def c_model(mj_model):
    """The env's compiled ``mj_model`` as the C engine runs it: dense mass matrix, no constraint islands,
    no automatic reset of an unstable state (see the module doc)."""
    import mujoco

    m = copy.copy(mj_model)
    m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ISLAND | mujoco.mjtDisableBit.mjDSBL_AUTORESET
    return m


#: MjModel arrays that follow from which geoms a model has (counts, addresses, bounding volumes, names, the
#: per-body union of the geoms' collision bits): they differ between the full model and the one without its
#: idle geoms, and the dynamics reads none of them beyond the broadphase's choice of body pairs to look at
_GEOM_STRUCTURE = ("body_bvhadr", "body_bvhnum", "body_conaffinity", "body_contype", "body_geomadr", "body_geomnum",
                   "bvh_aabb", "bvh_child", "bvh_depth", "bvh_nodeid", "names", "names_map", "paths")


def _arrays(m) -> dict:
    import numpy as np

    out = {}
    for k in dir(m):
        if k.startswith("_"):
            continue
        try:
            v = getattr(m, k)
        except (AttributeError, RuntimeError, TypeError, ValueError):  # a property not exposed for this model
            continue
        if isinstance(v, np.ndarray):
            out[k] = v
    return out


def _options(m) -> dict:
    """``{name: value}`` of a model's ``opt`` (its public fields, no methods)."""
    return {k: getattr(m.opt, k) for k in dir(m.opt) if not k.startswith("_") and not callable(getattr(m.opt, k))}


def idle_geoms_removed(model):
    """``(reduced model, kept geom ids)``: ``model`` (a compiled Go2 model as :func:`c_model` makes it)
    without the geoms that can never collide (contype = conaffinity = 0, not on the world body), or ``None``
    where such a copy cannot be shown to be the same model in everything else (then the full model runs).

    The copy is compiled from ``go2.MODEL_XML`` (a compiled model cannot lose geoms), checked to be
    ``model``'s source, and given ``model``'s options, geom properties and ``dof_length`` (the compiler
    derives it from the geoms' extent; the dynamics do not read it). Every other array must then be equal,
    ``_GEOM_STRUCTURE`` aside."""
    import mujoco
    import numpy as np

    idle = (model.geom_contype == 0) & (model.geom_conaffinity == 0) & (model.geom_bodyid != 0)
    if not idle.any():
        return None
    spec = mujoco.MjSpec.from_file(str(go2.MODEL_XML))
    source = spec.compile()
    same = ("geom_type", "geom_bodyid", "geom_size", "geom_pos", "geom_quat", "body_mass", "body_inertia",
            "jnt_type", "dof_armature", "actuator_gear")
    if source.ngeom != model.ngeom or any(not np.array_equal(getattr(source, k), getattr(model, k)) for k in same):
        return None  # another MJCF: no source to rebuild it from
    for g in [g for g, i in zip(list(spec.geoms), idle) if i]:
        spec.delete(g)
    reduced = spec.compile()
    keep = np.flatnonzero(~idle)
    for k, v in _options(model).items():
        setattr(reduced.opt, k, v)
    full, red = _arrays(model), _arrays(reduced)
    for k, v in full.items():
        if k.startswith("geom_") and k in red and v.shape[:1] == (model.ngeom,):
            red[k][...] = v[keep]
    reduced.dof_length[:] = model.dof_length
    red = _arrays(reduced)
    for k, v in full.items():
        if k in _GEOM_STRUCTURE or k.startswith("name_"):
            continue
        w = v[keep] if k.startswith("geom_") and v.shape[:1] == (model.ngeom,) else v
        if k not in red or red[k].shape != w.shape or not np.array_equal(red[k], w, equal_nan=True):
            return None
    if any(np.any(v != getattr(reduced.opt, k)) for k, v in _options(model).items()):
        return None
    return reduced, keep


def _first_of_identical(ids, arrays):
    """``(first, (repeats, their_first))``: of the envs ``ids`` (int ``[k]``), those whose row is the first
    with its bytes across ``arrays`` (each ``[n, ...]``), and every other one with the env it repeats
    (``None`` for the second item when no row repeats another)."""
    rows = np.concatenate([np.ascontiguousarray(a[ids]).reshape(len(ids), -1).view(np.uint8) for a in arrays], 1)
    _, first, inverse = np.unique(rows.view(np.dtype((np.void, rows.shape[1]))).ravel(), return_index=True,
                                  return_inverse=True)
    if len(first) == len(ids):
        return ids, None
    rep = first[inverse.ravel()]  # per row of ``ids``, the position of the first row with its bytes
    again = np.flatnonzero(rep != np.arange(len(ids)))
    return np.sort(ids[first]), (ids[again], ids[rep[again]])


class CPhysics:
    """``substeps(sys, data, old_cmd, new_cmd, delay, motor_strength) -> data``: the MJX substeps' drop-in
    (vmapped over envs), simulated by MuJoCo C, one ``Batch`` per batch size."""

    def __init__(self, mj_model, drop_idle_geoms: bool = True):
        #: the full model (its fields and sizes are what the env sees); the batches step ``_run`` (the
        #: same without its idle geoms, :func:`idle_geoms_removed`) where ``drop_idle_geoms``
        self.model = c_model(mj_model)
        reduced = idle_geoms_removed(self.model) if drop_idle_geoms else None
        self._run, self._keep = reduced if reduced is not None else (self.model, None)
        if self._keep is not None:
            m = self.model
            self._idle = np.setdiff1d(np.arange(m.ngeom), self._keep)
            # the idle geoms' frames: body position + body rotation · geom offset (mj_local2Global's order)
            self._idle_body = m.geom_bodyid[self._idle]
            self._idle_pos = np.array(m.geom_pos[self._idle])
        self.nq, self.nv, self.nu = self.model.nq, self.model.nv, self.model.nu
        self._batches: dict = {}
        self._lim = np.asarray(go2.TORQUE_LIMITS, np.float64)
        # [nbody, nbody] 1 where body c is in body b's subtree: C divides by the subtree masses that
        # mj_setConst derived from the nominal masses, MJX sums the randomized ones
        self._subtree = go2.subtree_matrix(self.model).astype(np.float64)
        #: per body c, the bodies whose subtree holds it (itself and its ancestors)
        self._holders = [np.flatnonzero(col) for col in self._subtree.T]
        self._freeze_restarted = False  # see restarted_frozen
        self._share_identical = False  # see identical_shared
        #: the name the jitted programs call this engine by (module doc of :mod:`vs_paper.host_call`)
        self.digest = model_digest(self.model, drop_idle_geoms)
        self.host_name = _free_name(self.digest)
        me = weakref.ref(self)
        _OWNERS[self.host_name] = me
        host_call.register(self.host_name, lambda *a: me()._host(*a))  # looked up per call (and patchable)

    @classmethod
    def shared(cls, mj_model, drop_idle_geoms: bool = True) -> "CPhysics":
        """The process's one engine for this model (made on first use): every env of the same model steps
        through it, so their programs call it by the model's own name in any process and job order."""
        key = model_digest(c_model(mj_model), drop_idle_geoms)
        c = _SHARED.get(key)
        if c is None:
            c = _SHARED[key] = cls(mj_model, drop_idle_geoms)
        return c

    @contextlib.contextmanager
    def restarted_frozen(self):
        """Within it, a control step does not simulate an env whose ``time`` is behind the batch's latest: it
        hands that env's state back as it came (``time``, ``qpos``, ``qvel``, warm start), with the derived
        fields of its last simulated step.

        In a rollout whose envs start together at one time (the push trials' chunks), an env falls behind
        only when the env auto-reset it after a termination. A protocol that asks only whether each env
        ever terminated (``fell`` of :func:`vs_paper.evaluate.push_trials`) never reads what such an env
        does next, and each env is its own simulation in C, so every other env keeps its bits: the saving
        is the steps after a fall. Not for a protocol that measures after a reset."""
        self._freeze_restarted = True
        try:
            yield self
        finally:
            self._freeze_restarted = False

    @contextlib.contextmanager
    def identical_shared(self):
        """Within it, envs whose inputs to a control step are bitwise the same (state, commands, push, motor
        strength and model parameters) are simulated once: the first of them runs in C, the others get its
        outputs. Each env is its own simulation in C and depends on nothing else, so every output keeps its
        bits; the saving is the repeated work, e.g. the DR-off push trials that walk the same nominal
        trajectory until their pushes come (the env computes the same bits for the same inputs in any
        position of the batch). With distinct inputs it only costs the comparison, ≈ 1 ms a step at
        1000 envs."""
        self._share_identical = True
        try:
            yield self
        finally:
            self._share_identical = False

    def _batch(self, n: int):
        from mujoco import batch

        b = self._batches.get(n)
        if b is None:
            if len(self._batches) >= 8:
                self._batches.clear()
            b = batch.Batch(self._run, n, nthread=1)  # the calling thread: one core per evaluation process
            views = {k: b.bind(k) for k in ("time", "qpos", "qvel", "qacc_warmstart", "ctrl") + _DERIVED
                     + (("xmat",) if self._keep is not None else ())}
            views.update({k: b.expand(k) for k in DR_FIELDS + ("body_subtreemass",)})
            b = self._batches[n] = (b, views)
        return b

    def subtree_mass(self, mass):
        """``[n, nbody]`` subtree masses of per-env body masses ``[n, nbody]``: each a sum in body order.

        Not ``mass @ subtree.T``: OpenBLAS picks its kernel by the CPU it detects, and for a batch of 1 or 3
        (the DR-off walk, the traces) the kernels sum in different orders, so another host could get another
        last bit (docs/model.md §10.7). Body order is what its dgemm gave for batches of 16 and more
        (narrow-DR chunks, tracking), on every core type tried."""
        out = np.zeros(mass.shape[:-1] + (self.model.nbody,), np.float64)
        for c, holders in enumerate(self._holders):
            out[..., holders] += mass[..., c:c + 1]
        return out

    def _host(self, time, qpos, qvel, warm, q_t, kp, kd, push, ms, mass, friction, gravity):
        """One control step of the batch on the host. Inputs have leading batch dims (vmap's ``expand_dims``:
        size 1 where unbatched; commands ``[..., substeps, k]``); outputs are float32 with those of ``qpos``."""
        lead = qpos.shape[:-1]
        n = int(np.prod(lead, dtype=np.int64))
        def flat(x, k=0):
            return np.broadcast_to(x, lead + x.shape[len(lead):]).reshape((n,) + x.shape[len(lead):])
        b, v = self._batch(n)
        qpos, qvel, warm = flat(qpos), flat(qvel), flat(warm)
        # a NaN state stays NaN without reaching C (which would warn, and log to MUJOCO_LOG.TXT in the cwd)
        bad = ~(np.isfinite(qpos).all(1) & np.isfinite(qvel).all(1) & np.isfinite(warm).all(1))
        v["time"][:] = flat(time)
        v["qpos"][:] = np.where(bad[:, None], self.model.qpos0, qpos)
        v["qvel"][:] = np.where(bad[:, None], 0.0, qvel)
        v["qacc_warmstart"][:] = np.where(bad[:, None], 0.0, warm)
        v["body_mass"][:] = flat(mass)
        v["body_subtreemass"][:] = self.subtree_mass(v["body_mass"])
        friction = flat(friction)
        v["geom_friction"][..., 0] = friction if self._keep is None else friction[:, self._keep]
        v["opt.gravity"][:] = flat(gravity)
        q_t, kp, kd, push, ms = flat(q_t), flat(kp), flat(kd), flat(push), flat(ms)[:, None]
        ids = None
        if self._freeze_restarted:
            behind = v["time"] < v["time"].max()
            if behind.any():
                ids = np.flatnonzero(~behind)
        copies = None
        if self._share_identical:
            inputs = (flat(time), qpos, qvel, warm, q_t, kp, kd, push, ms, flat(mass), friction, flat(gravity))
            ids, copies = _first_of_identical(np.arange(n) if ids is None else ids, [np.asarray(x) for x in inputs])
        with timers_off():
            for k in range(q_t.shape[1]):
                tau = kp[:, k] * (q_t[:, k] - v["qpos"][:, 7:]) - kd[:, k] * v["qvel"][:, 6:]
                v["ctrl"][:, :12] = np.clip(tau * ms, -self._lim, self._lim)
                v["ctrl"][:, 12:] = push[:, k]
                b.step(ids)
        def f32(x):
            return np.asarray(x, np.float32).reshape(lead + x.shape[1:])
        out = [np.array(v[k]) for k in ("time", "qpos", "qvel", "qacc_warmstart", "ctrl") + _DERIVED]
        if self._keep is not None:
            g = 5 + _DERIVED.index("geom_xpos")
            out[g] = self._geom_xpos(v["xpos"], v["xmat"], out[g])
        if copies is not None:  # each repeat takes the outputs of the first env with its inputs
            for x in out:
                x[copies[0]] = x[copies[1]]
        out[1][bad] = np.nan
        return tuple(f32(x) for x in out)

    def _geom_xpos(self, xpos, xmat, kept):
        """``[n, ngeom, 3]`` geom positions of the full model: the kept geoms' from C (``kept``), the idle
        ones' from their bodies' frames (``xpos`` ``[n, nbody, 3]``, ``xmat`` ``[n, nbody, 9]``) as
        mj_local2Global computes them: ((R[i,0]·p0 + R[i,1]·p1) + R[i,2]·p2) + xpos[i], each operation
        rounded in float64 (no FMA: MuJoCo C's wheel is compiled without it), so the bits are C's."""
        n = xpos.shape[0]
        out = np.empty((n, self.model.ngeom, 3), np.float64)
        out[:, self._keep] = kept
        b, p = self._idle_body, self._idle_pos
        R = xmat[:, b].reshape(n, len(b), 3, 3)
        for i in range(3):
            out[:, self._idle, i] = R[..., i, 0] * p[:, 0] + R[..., i, 1] * p[:, 1] + R[..., i, 2] * p[:, 2] + xpos[:, b, i]
        return out

    def substeps(self, sys, data, old_cmd, new_cmd, delay, motor_strength):
        """``Go2Env._substeps`` for one env in MuJoCo C (vmap it: the batch reaches C in one call)."""
        use_old = (jnp.arange(go2.N_SUBSTEPS) < delay)[:, None]
        cmds = [jnp.where(use_old, o, n) for o, n in zip(old_cmd, new_cmd)]  # each [substeps, k]
        names = ("time", "qpos", "qvel", "qacc_warmstart", "ctrl") + _DERIVED
        shapes = tuple(jax.ShapeDtypeStruct(getattr(data, k).shape, jnp.float32) for k in names)
        out = host_call.call(
            self.host_name, shapes, data.time, data.qpos, data.qvel, data.qacc_warmstart, *cmds,
            jnp.asarray(motor_strength, jnp.float32), sys.body_mass, sys.geom_friction[..., 0], sys.opt.gravity,
            vmap_method="expand_dims")
        return data.replace(**dict(zip(names, out)))
