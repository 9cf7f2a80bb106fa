"""Evaluation protocols of the paper (docs/model.md §10), batched with vmap and deterministic for a seed.

All protocols act with the deterministic policy (tanh mean) and run the training env: on a GPU in MJX
as in training, on a CPU by default with its physics substeps in MuJoCo C (:mod:`vs_paper.cphysics`,
:func:`default_engine`; same env code, policy and random draws, the statistics agree, the bits do
not), which costs a fraction of MJX there; the walking check always in MJX. As in ``train_many``, every mode runs
in one program per protocol: the env's actions are padded to the largest paper mode's size
(:data:`ACTION_SIZE`), the mode and blindness are an argument (``env.Task``) and the policy's actor is
padded with zeros, so the padded dims act on nothing and a process compiles each protocol once.

* :func:`tracking` — 8 headings × 8 s at each speed, DR off; tracking error |c − mean‖v‖| averaged
  over headings (docs/model.md §10.1) and cost of transport (mean of per-step |P/(M g ‖v‖)|).
* :func:`push_trials` — walk at 0.3 m/s, one 0.1 s push of 50-300 N from a random direction at
  t ∈ [2.5, 3.5] s, success = no termination within 5 s (docs/model.md §10.2); binned by
  :func:`vs_paper.stats.push_table`.
* :func:`push_boundary` — RBF-SVM on (force, direction) → success, 90 % contour (docs/model.md §10.3).
* :func:`stiffness_trace` — commanded Kp over time for one push (docs/model.md §10.4).
* :func:`push_rollout` — the state of every step around one push, for the push recording (docs/model.md §10.6).
* :func:`slow_commands` — standing, slow walking (0.05–0.3 m/s and 0.5 m/s, 8 directions), turning in place
  (±0.1, ±0.3 rad/s) and joystick-like changes of the command, 15 s each, DR off; counts falls
  (docs/model.md §10.8).
  :func:`slow_check` is its verdict for one policy, which ``hardware_ready`` requires (no fall).
"""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import os
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from vs_paper import go2, paper, policy_settings, ppo, randomization, shared_jit, stiffness
from vs_paper.env import EnvConfig, Go2Env, Task, eval_config, make_env

GRAVITY = 9.81
NO_SCHEDULE = 10**9  # command resampling / time-out disabled during protocols


#: [actions] the evaluation programs' action size: the largest of the paper's modes (IJS, 24)
ACTION_SIZE = max(stiffness.get_mode(m).action_size for m in paper.MODES)

_ENVS: dict = {}
_RUNS: dict = {}
_CACHE_SIZE = 16  # envs (and their compiled rollouts) kept per process
#: physics engines a protocol env can run on (see :func:`_env_for`)
ENGINES = ("mjx", "c")


@dataclasses.dataclass(frozen=True, eq=False)
class ProtocolEnv:
    """A protocol's env for one mode: the shared padded ``env``, the mode's ``task`` and its own action size.

    ``reset``/``run`` take and give the policy's own (unpadded) parameters; the states are the padded env's.
    """

    env: Go2Env
    task: Task
    action_size: int

    @property
    def dt(self) -> float:
        return self.env.dt

    @property
    def config(self) -> EnvConfig:
        return self.env.config

    def reset(self, n: int, seed: int):
        """``n`` episodes from ``PRNGKey(seed)``: the same pushes and starts as the mode's own env draws from
        that seed (the observation noise, drawn at the padded size, differs)."""
        return _reset_fn(self.env)(jax.random.split(jax.random.PRNGKey(seed), n), self.task)

    def params(self, params: dict) -> dict:
        """The policy's actor inside this env's padded observation and action sizes, zeros elsewhere."""
        obs_idx, _ = self.env.observation_index(self.action_size)
        actor = params["actor"]
        w_in, w_out, b_out = actor["inp"]["w"], actor["out"]["w"], actor["out"]["b"]
        if w_in.shape[0] != len(obs_idx) or w_out.shape[1] != self.action_size:
            raise ValueError(f"policy with {w_in.shape[0]} observations and {w_out.shape[1]} actions does not fit "
                             f"this mode ({len(obs_idx)} observations, {self.action_size} actions): wrong mode?")
        pad = self.env.action_size
        zeros = {"inp": {"w": jnp.zeros((self.env.obs_size, w_in.shape[1]), w_in.dtype)},
                 "out": {"w": jnp.zeros((w_out.shape[0], pad), w_out.dtype), "b": jnp.zeros((pad,), b_out.dtype)}}
        return {"actor": ppo.pad_network(actor, zeros, obs_idx, self.action_size)}

    def run(self, steps: int, record: tuple):
        """``(params, states) -> (final_carry, records)`` of :func:`_lean_rollout` (see :func:`_compiled`)."""
        fn = _compiled(self.env, steps, record)
        return lambda params, states: fn(self.params(params), states, self.task)


@functools.lru_cache(maxsize=_CACHE_SIZE)
def _reset_fn(env):
    return shared_jit.jit(jax.vmap(env.reset, in_axes=(0, None)))


def _env_for(mode, base: EnvConfig | None, engine: str | None = None, **changes) -> ProtocolEnv:
    """The protocol's env for ``mode`` (a name or a StiffnessMode, with the default policy settings; or a
    policy's :class:`~vs_paper.policy_settings.PolicySettings`, as every protocol takes it: a blind policy
    is evaluated blind): one padded env per config, engine and process, shared by every mode, so that its
    compiled rollouts are reused (blindness and the other settings are in the task).
    ``engine``: ``"mjx"`` (the training env) or ``"c"`` (the same env on MuJoCo C, :mod:`vs_paper.cphysics`);
    default :func:`default_engine`."""
    engine = engine or default_engine()
    if engine not in ENGINES:
        raise ValueError(f"engine={engine!r}; valid choices: {ENGINES}")
    cfg = dataclasses.replace(eval_config(base, command_interval=NO_SCHEDULE, episode_length=NO_SCHEDULE), **changes)
    own = policy_settings.of(mode)
    m = stiffness.get_mode(own.mode)
    pad = max(ACTION_SIZE, m.action_size)
    key = (pad, repr(cfg), engine)
    env = _ENVS.get(key)
    if env is None:
        if len(_ENVS) >= _CACHE_SIZE:
            _ENVS.clear()
            _RUNS.clear()
        env = _ENVS[key] = make_env(m, cfg, action_size=pad, physics=engine)
    return ProtocolEnv(env, env.task_for(own), m.action_size)


def default_engine() -> str:
    """The protocols' physics engine here: ``$VS_PAPER_ENGINE`` if set (``mjx`` or ``c``), else ``"c"``
    (MuJoCo C, :mod:`vs_paper.cphysics`) on the CPU backend, where a C substep costs a fraction of an MJX
    one, and ``"mjx"`` on a GPU, where MJX's batch is faster. The walking check always runs on MJX."""
    name = os.environ.get("VS_PAPER_ENGINE", "").strip()
    if name and name not in ENGINES:
        raise ValueError(f"VS_PAPER_ENGINE={name!r}; valid choices: {ENGINES}")
    return name or ("c" if jax.default_backend() == "cpu" else "mjx")


def _compiled(env, steps: int, record: tuple):
    """``jit((padded params, states, task) -> (final_carry, records))`` of :func:`_lean_rollout`, one per
    (env, steps, record).

    The policy parameters and the task are arguments, not constants baked into the program: one
    compilation serves every policy, seed and mode of a protocol, and JAX's persistent compilation cache
    (``JAX_COMPILATION_CACHE_DIR``) keeps it across runs and retrained policies.
    """
    key = (id(env), int(steps), tuple(record))
    fn = _RUNS.get(key)
    if fn is None:
        fn = _RUNS[key] = shared_jit.jit(lambda params, states, task: _lean_rollout(env, params, states, steps, record, task))
    return fn


def _records(env, s, record) -> dict:
    """The per-step outputs named in ``record`` of a batch of env states ``s`` (see :func:`rollout`)."""
    out = {}
    if "v_body" in record:
        out["v_body"] = jax.vmap(env.body_velocity)(s.pipeline_state)
    if "power" in record:
        out["power"] = jnp.sum(jnp.abs(s.info["torque"] * s.pipeline_state.qvel[:, 6:]), axis=-1)
    if "kp" in record:
        out["kp"] = s.info["kp"]
    if "qpos" in record:
        out["qpos"] = s.pipeline_state.qpos
    if "push" in record:
        out["push"] = s.info["push_applied"]
    return out


def _lean_rollout(env, params, states, steps: int, record=(), task=None):
    """:func:`rollout` carrying only what ``env.step`` reads (pipeline state, info, actor observation).

    Rewards, reward metrics and the critic observation are not carried, so XLA drops their computation;
    the simulated trajectory is bitwise the same (tests/test_evaluate.py checks it). ``record`` as in
    :func:`rollout`, plus ``"fell"``: whether the episode terminated at any step (a ``[B]`` bool in the
    final carry instead of a ``[steps, B]`` record). ``task``: the env's own by default. Returns
    ``((pipeline_state, info, obs, fell), records)``.
    """
    step = jax.vmap(lambda s, a: env.step(s, a, task))
    template = states  # reward / done / metrics / critic obs: placeholders that env.step does not read

    def body(carry, _):
        ps, info, obs, fell = carry
        s = template.replace(pipeline_state=ps, info=info, obs={**template.obs, "state": obs})
        s = step(s, ppo.policy_mean(params, obs))
        out = _records(env, s, record)
        if "done" in record:
            out["done"] = s.done
        if "terminated" in record:
            out["terminated"] = s.metrics["terminated"]
        fell = fell | (s.metrics["terminated"] > 0)
        return (s.pipeline_state, s.info, s.obs["state"], fell), out

    init = (states.pipeline_state, states.info, states.obs["state"], jnp.zeros(states.reward.shape, bool))
    return jax.lax.scan(body, init, None, length=steps)


def rollout(env, params, states, steps: int, record=("v_body",), task=None):
    """Run the deterministic policy for ``steps`` control steps on a batch of env states.

    Returns ``(final_states, records)`` where records hold ``[steps, B, ...]`` arrays: any of
    ``v_body`` [m/s], ``power`` [W] (Σ|τ q̇|), ``kp`` [N·m/rad], ``done``, ``terminated``, ``qpos``,
    ``push`` [N] (the world-frame xy push force of the step). ``task``: the env's own by default.
    """
    step = jax.vmap(lambda s, a: env.step(s, a, task))

    def body(s, _):
        s = step(s, ppo.policy_mean(params, s.obs["state"]))
        out = _records(env, s, record)
        out["done"] = s.done
        out["terminated"] = s.metrics["terminated"]
        return s, out

    return jax.lax.scan(body, states, None, length=steps)


def _reset(env, n: int, seed: int):
    """``n`` episodes of ``env`` (a ProtocolEnv or an env) from ``PRNGKey(seed)``."""
    if isinstance(env, ProtocolEnv):
        return env.reset(n, seed)
    return jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(seed), n))


def tracking(mode: str, params, speeds: Sequence[float] = paper.SPEEDS, n_headings: int = 8,
             seconds: float = 8.0, base_config: EnvConfig | None = None, seed: int = 0,
             engine: str | None = None) -> list[dict]:
    """Heading test (docs/model.md §10.1). DR off, so one env per (speed, heading) is exact. ``engine``
    as in :func:`push_trials`.

    Returns one dict per speed: ``speed_mps``, ``tracking_error`` [m/s] (|c − mean‖v‖| over headings),
    ``vector_error`` [m/s] (mean ‖cmd_xy − v_xy‖, ours), ``cot`` (mean over headings of the mean
    per-step |P/(M g ‖v‖)|), ``falls`` (episodes that terminated), ``n_runs``, and per heading (in
    heading order, 360°·i/n_headings) ``heading_tracking_error`` and ``heading_cot`` (lists of floats).
    """
    env = _env_for(mode, base_config, engine)
    steps = int(round(seconds / env.dt))
    speeds = np.asarray(speeds, np.float32)
    ang = np.arange(n_headings) * 2 * np.pi / n_headings
    c = np.repeat(speeds, n_headings)
    a = np.tile(ang, len(speeds))
    cmd = np.stack([c * np.cos(a), c * np.sin(a), np.zeros_like(c)], axis=1).astype(np.float32)
    states = _reset(env, len(cmd), seed)
    keys = jax.random.split(jax.random.PRNGKey(0), len(cmd))  # obs noise keys (DR off: no noise)
    states = jax.vmap(env.env.with_command, in_axes=(0, 0, 0, None))(states, jnp.asarray(cmd), keys, env.task)
    _, rec = env.run(steps, ("v_body", "power", "terminated"))(params, states)
    v = np.linalg.norm(np.asarray(rec["v_body"]), axis=-1)  # [T, B] 3-D speed (docs/model.md §10.1)
    p = np.asarray(rec["power"])
    cot_step = np.abs(p / (go2.TOTAL_MASS * GRAVITY * np.maximum(v, 1e-6)))
    vec_err = np.linalg.norm(cmd[None, :, :2] - np.asarray(rec["v_body"])[..., :2], axis=-1)
    falls = np.asarray(rec["terminated"]).sum(axis=0)
    out = []
    for i, s in enumerate(speeds):
        sl = slice(i * n_headings, (i + 1) * n_headings)
        err_h = np.abs(s - v[:, sl].mean(axis=0))
        cot_h = cot_step[:, sl].mean(axis=0)
        out.append({
            "speed_mps": float(s),
            "tracking_error": float(np.mean(err_h)),
            "vector_error": float(vec_err[:, sl].mean()),
            "cot": float(cot_h.mean()),
            "falls": int(falls[sl].sum()),
            "n_runs": n_headings,
            "heading_tracking_error": [float(e) for e in err_h],
            "heading_cot": [float(c) for c in cot_h],
        })
    return out


# the entries of a push-test episode's info that differ between trials when DR is off (see _walk_then_push)
_TRIAL_KEYS = ("rng", "push_at", "push_vec", "push_len", "push_mag", "push_angle")


def push_trials(mode: str, params, n_trials: int = 2000, domain_rand: bool = True, seed: int = 0,
                base_config: EnvConfig | None = None, batch: int = 1000, force_range=(50.0, 300.0),
                engine: str | None = None) -> dict:
    """Push-recovery trials (docs/model.md §10.2). Returns arrays ``force`` [N], ``angle`` [rad], ``success``.

    ``engine``: the physics, ``"mjx"`` or ``"c"`` (the same env, policy, pushes and randomization draws
    on MuJoCo C: :mod:`vs_paper.cphysics`); default :func:`default_engine` (C on a CPU). The two agree
    within the trials' statistics, not bit for bit (``scripts/engine_check.py``).

    ``domain_rand=True`` uses the narrow push-test ranges with training noise and delay (the paper's
    "with DR" table); False switches all randomization off. Each trial walks 5 s (250 control steps)
    with one push at its step ``push_at`` ∈ [125, 175]; success = no termination in those 5 s.

    With DR off every trial walks the same nominal trajectory until its push (same start, model and
    command, no noise, no delay), so that walk is simulated once (:func:`_walk_then_push`) and the
    trials start from its state at the earliest push step: half the control steps. A DR-off trial's
    outcome can therefore differ from simulating each trial from its reset (as before 2026-12-15) at
    float-rounding level (XLA:CPU rounding depends on the batch layout; the shared walk is a batch of
    one), not systematically; the trials' forces and directions are the same draws as before.

    On MuJoCo C a trial is not simulated after its fall (:meth:`~vs_paper.cphysics.CPhysics.restarted_frozen`):
    its outcome is decided, and every other trial keeps its bits.
    """
    dr = randomization.PUSH_TEST_DR if domain_rand else randomization.off()
    push = dataclasses.replace(randomization.PUSH_TEST, force=tuple(force_range))
    env = _env_for(mode, base_config, engine, domain_rand=dr, push=push, command=(0.3, 0.0, 0.0))
    steps = int(round(5.0 / env.dt))
    finish = _from_reset(env, params, steps) if domain_rand else _walk_then_push(env, params, steps)
    force, angle, success = [], [], []
    done_trials = 0
    # MuJoCo C skips a trial's steps after its fall (the outcome is latched, cphysics.restarted_frozen)
    # and, with DR off, simulates the trials still walking the nominal trajectory (no push yet) once
    c = env.env.c_physics
    with contextlib.ExitStack() as cm:
        if c is not None:
            cm.enter_context(c.restarted_frozen())
            if not domain_rand:
                cm.enter_context(c.identical_shared())
        # chunks of ``batch`` trials with their own reset seed, as before: a trial's position in its chunk
        # is part of its (bitwise) result on XLA:CPU, so the chunking is kept exactly
        while done_trials < n_trials:
            n = min(batch, n_trials - done_trials)
            states = _reset(env, n, seed * 100_003 + done_trials)
            force.append(np.asarray(states.info["push_mag"]))
            angle.append(np.asarray(states.info["push_angle"]))
            success.append(~np.asarray(finish(states)[3]))
            done_trials += n
    return {"force": np.concatenate(force), "angle": np.concatenate(angle), "success": np.concatenate(success)}


def _from_reset(env, params, steps: int):
    """``finish(states)`` as :func:`_walk_then_push` gives it, for trials simulated from their reset
    ``states`` ``[B]``: the final carry of :func:`_lean_rollout` after ``steps`` (one program per config and
    chunk shape, reused by every mode and policy)."""
    run = env.run(steps, ())

    def finish(states):
        return run(params, states)[0]

    return finish


@functools.partial(jax.jit, static_argnums=1)
def _advance_rng(keys, n: int):
    """PRNG keys ``[B, 2]`` as ``n`` calls of ``env.step`` leave them (each keeps the first of 7 splits)."""
    return jax.vmap(lambda k: jax.lax.fori_loop(0, n, lambda _, k: jax.random.split(k, 7)[0], k))(keys)


def _walk_then_push(env, params, steps: int):
    """DR-off push trials from one shared pre-push walk: ``finish(states)`` for reset ``states`` ``[B]``
    returns the final carry ``(pipeline_state, info, obs, fell)`` of :func:`_lean_rollout` after ``steps``.

    With randomization off a trial's episode differs from another's only in ``_TRIAL_KEYS``: its PRNG
    key (which then draws nothing that acts: no noise, delay, kicks or command resampling) and its
    push. Before the earliest push step ``t0`` all trials therefore follow the same trajectory: it is
    simulated once for a single env whose push never comes, and each trial continues from that state
    with its own push entries and its key advanced by ``t0`` steps (so that even an auto-reset after a
    fall draws what it drew before) for the remaining ``steps - t0`` control steps. A fall during the
    shared walk fails every trial.
    """
    cfg = env.config
    pc = cfg.push
    t0 = int(pc.first_step[0])
    # the shortcut is exact only where nothing random acts before the push
    if cfg.domain_rand.enabled or pc.interval != 0 or pc.kick_interval > 0 or cfg.command is None or not 0 < t0 < steps:
        raise ValueError("a shared pre-push walk needs DR off, one push, no kicks, a fixed command and "
                         f"0 < first push step ({t0}) < steps ({steps})")
    start = _reset(env, 1, 0)
    start = start.replace(info={**start.info, "push_at": jnp.full_like(start.info["push_at"], -1)})  # never
    (ps, info, obs, walk_fell), _ = env.run(t0, ())(params, start)
    rest = env.run(steps - t0, ())

    def finish(states):
        n = states.reward.shape[0]
        ps_n, info_n, obs_n = jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + x.shape[1:]), (ps, info, obs))
        info_n = {**info_n, **{k: states.info[k] for k in _TRIAL_KEYS}, "rng": _advance_rng(states.info["rng"], t0)}
        s = states.replace(pipeline_state=ps_n, info=info_n, obs={**states.obs, "state": obs_n})
        (ps_f, info_f, obs_f, fell), _ = rest(params, s)
        return ps_f, info_f, obs_f, fell | walk_fell

    return finish


def push_boundary(trials: dict, level: float = 0.9, n_grid: int = 100, seed: int = 0):
    """RBF-SVM recovery boundary (docs/model.md §10.3).

    Fits an RBF SVM (C=0.4, gamma=0.1) on standardized [r, sin θ, cos θ] of trials with r ≥ 50 N plus
    100 synthetic successes with r < 50 N, and maps its decision value to P(success) by Platt scaling
    (a sigmoid fitted on 5-fold cross-validated decision values, then the SVM refitted on all data:
    what ``SVC(probability=True)`` did inside libsvm; that option is deprecated in scikit-learn 1.9).
    Returns ``(theta [n_grid], radius [n_grid])``: for each direction the largest force whose
    P(success) stays ≥ ``level`` (NaN if none).
    """
    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    rng = np.random.default_rng(seed)
    keep = trials["force"] >= 50.0
    r = np.concatenate([trials["force"][keep], rng.uniform(0, 50, 100)])
    th = np.concatenate([trials["angle"][keep], rng.uniform(0, 2 * np.pi, 100)])
    y = np.concatenate([trials["success"][keep], np.ones(100, bool)]).astype(int)
    theta = np.linspace(0, 2 * np.pi, n_grid)
    if y.min() == y.max():  # every trial succeeded (or failed): no boundary inside the tested range
        return theta, np.full(n_grid, np.nan if y.min() == 0 else r.max())
    X = np.stack([r, np.sin(th), np.cos(th)], axis=1)
    svm = make_pipeline(StandardScaler(), SVC(kernel="rbf", C=0.4, gamma=0.1))
    folds = min(5, int(np.bincount(y).min()))
    if folds >= 2:
        clf = CalibratedClassifierCV(svm, method="sigmoid", cv=folds, ensemble=False).fit(X, y)
        prob = lambda Z: clf.predict_proba(Z)[:, 1]  # noqa: E731 - one of two bodies of one name
    else:  # a single trial of one class: no cross-validation possible, Platt fit on in-sample values
        from sklearn.linear_model import LogisticRegression

        svm.fit(X, y)
        platt = LogisticRegression().fit(svm.decision_function(X)[:, None], y)
        prob = lambda Z: platt.predict_proba(svm.decision_function(Z)[:, None])[:, 1]  # noqa: E731 - one of two bodies
    radii = np.linspace(0, r.max(), n_grid)
    R, T = np.meshgrid(radii, theta)
    p = prob(np.stack([R.ravel(), np.sin(T.ravel()), np.cos(T.ravel())], axis=1)).reshape(R.shape)
    boundary = np.full(n_grid, np.nan)
    for i in range(n_grid):
        ok = p[i] >= level
        if ok[0]:
            first_bad = np.argmin(ok) if not ok.all() else n_grid
            boundary[i] = radii[first_bad - 1]
    return theta, boundary


def _one_push(mode: str, params, force: float, angle_deg: float, push_step: int, seconds: float, speed: float,
              base_config: EnvConfig | None, record: tuple):
    """One env, DR off, no auto-reset: ``force`` [N] toward world angle ``angle_deg`` for 0.1 s from control
    step ``push_step`` while commanded (``speed``, 0, 0) [m/s], for ``seconds``. Returns ``t`` ``[T]`` [s]
    (end of each control step), the ``record`` outputs of the env (``[T, ...]`` numpy arrays) and the
    index of the step that terminated, or None."""
    push = dataclasses.replace(randomization.PUSH_TEST, first_step=(push_step, push_step), force=(force, force),
                               angle=math.radians(angle_deg))
    env = _env_for(mode, base_config, push=push, command=(speed, 0.0, 0.0), auto_reset=False)
    steps = int(round(seconds / env.dt))
    if not 0 <= push_step < steps:
        raise ValueError(f"push_step={push_step} outside the {steps} simulated steps ({seconds} s)")
    _, rec = env.run(steps, (*record, "terminated"))(params, _reset(env, 1, 0))
    term = np.asarray(rec["terminated"])[:, 0] > 0
    out = {k: np.array(rec[k])[:, 0] for k in record}  # writable copies: callers edit rows after a fall
    return (np.arange(steps) + 1) * env.dt, out, (int(np.argmax(term)) if term.any() else None)


def stiffness_trace(mode: str, params, force: float = 190.0, angle_deg: float = 225.0, push_step: int = 150,
                    seconds: float = 5.0, base_config: EnvConfig | None = None) -> dict:
    """Kp of every joint over time around one push (docs/model.md §10.4); DR off, 1 env, walking at 0.3 m/s.

    Returns ``t`` [s] ``[T]``, ``kp`` ``[T, 12]`` [N·m/rad], ``fell`` (bool), ``fall_time`` [s] or NaN.
    """
    t, rec, fall = _one_push(mode, params, force, angle_deg, push_step, seconds, 0.3, base_config, ("kp",))
    kp = rec["kp"]
    if fall is not None:  # after a fall (no auto-reset) the trace is meaningless
        kp[fall + 1:] = np.nan
    return {"t": t, "kp": kp, "fell": fall is not None, "fall_time": math.nan if fall is None else float(t[fall])}


def push_rollout(mode: str, params, force: float = 200.0, angle_deg: float = 90.0, push_step: int = 150,
                 seconds: float = 6.0, speed: float = 0.3, base_config: EnvConfig | None = None) -> dict:
    """One push as in :func:`stiffness_trace` (DR off, 1 env, no auto-reset), keeping the whole state.

    ``force`` [N] toward world angle ``angle_deg`` (90° = +y, the robot's left) for 0.1 s from control
    step ``push_step``, command (``speed``, 0, 0) [m/s]. Returns per control step ``t`` ``[T]`` [s],
    ``qpos`` ``[T, 19]``, ``push`` ``[T, 2]`` [N] (the force acting during the step), and ``fell``
    (bool: terminated within ``seconds``), ``fall_time`` [s] or NaN. After a fall the rows repeat the
    state of the fall step: the env's other collision spheres do not touch the floor (feet-only contacts,
    docs/model.md §13.10), so the trunk would sink through it.
    """
    if not (math.isfinite(force) and force > 0):
        raise ValueError(f"force={force!r} N: must be a finite number > 0")
    if not math.isfinite(angle_deg):
        raise ValueError(f"angle_deg={angle_deg!r}: must be finite")
    t, rec, fall = _one_push(mode, params, force, angle_deg, push_step, seconds, speed, base_config, ("qpos", "push"))
    qpos = rec["qpos"]
    if fall is not None:
        qpos[fall + 1:] = qpos[fall]
    return {"t": t, "qpos": qpos, "push": rec["push"], "fell": fall is not None,
            "fall_time": math.nan if fall is None else float(t[fall])}


#: [m/s] the walking check passes at |mean v_x − c| ≤ this, without a fall
WALK_TOLERANCE = 0.05


def walking_check(mode: str, params, speed: float = 0.5, seconds: float = 8.0,
                  base_config: EnvConfig | None = None) -> dict:
    """Issue check: 8 s at 0.5 m/s forward, DR off.

    Returns ``vel_error`` = |mean v_x − c| [m/s] (the pass criterion, ≤ WALK_TOLERANCE), ``speed_error`` =
    |mean ‖v‖ − c| (the paper's metric), ``vx_abs_error`` = mean |v_x − c| (includes the start), ``fell``
    and ``passes`` (``vel_error`` ≤ WALK_TOLERANCE and no fall).
    """
    env = _env_for(mode, base_config, "mjx", command=(speed, 0.0, 0.0))  # the training physics, on any device
    steps = int(round(seconds / env.dt))
    states = _reset(env, 1, 0)
    _, rec = env.run(steps, ("v_body", "terminated"))(params, states)
    v = np.asarray(rec["v_body"])[:, 0]
    vel_error, fell = float(abs(v[:, 0].mean() - speed)), bool(np.asarray(rec["terminated"]).any())
    return {"mode": policy_settings.of(mode).mode_name, "vx_mean": float(v[:, 0].mean()), "vel_error": vel_error,
            "vx_abs_error": float(np.abs(v[:, 0] - speed).mean()),
            "speed_error": float(abs(np.linalg.norm(v, axis=-1).mean() - speed)),
            "fell": fell, "passes": vel_error <= WALK_TOLERANCE and not fell}


# ---- slow commands: standing, slow walking and turning, joystick-like changes (docs/model.md §10.8) ----------
#: [s] one segment of a slow-command schedule: a run holds one command per segment
SLOW_SEGMENT_S = 2.5
#: segments per run: 15 s
SLOW_SEGMENTS = 6
#: [m/s] the slow walking speeds, each in SLOW_HEADINGS directions; 0.5 m/s (the walking check's speed) is the
#: top of the range, so that a policy that falls at every slow speed still gets a band that starts somewhere
SLOW_SPEEDS = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.5)
SLOW_HEADINGS = 8
#: [rad/s] the turning-in-place rates, each both ways
SLOW_YAW_RATES = (0.1, 0.3)
#: [m/s] the joystick-like changes, one value per segment, each forward (vx) and sideways (vy)
SLOW_CHANGES = {"0-0.1-0.2-0.3-0.1": (0.0, 0.1, 0.2, 0.3, 0.1, 0.1),
                "0.5-0": (0.5, 0.5, 0.5, 0.0, 0.0, 0.0),
                "0-0.5": (0.0, 0.0, 0.0, 0.5, 0.5, 0.5)}


def slow_schedules() -> list[dict]:
    """The runs of :func:`slow_commands`, in order: one dict each with ``kind`` ("stand", "walk", "turn",
    "change"), ``name``, ``speed_mps`` [m/s] (walk; the largest of a change), ``heading_deg`` (walk: the
    direction of the command in the body frame, 0 = forward, 90 = left; change: 0 forward, 90 sideways),
    ``yaw_rate`` [rad/s] (turn) and ``schedule``: ``[SLOW_SEGMENTS, 3]`` commands (vx, vy [m/s], ω [rad/s]),
    one per segment of :data:`SLOW_SEGMENT_S`."""
    def held(c):
        return np.tile(np.asarray(c, np.float32), (SLOW_SEGMENTS, 1))

    runs = [{"kind": "stand", "name": "stand", "speed_mps": 0.0, "heading_deg": 0.0, "yaw_rate": 0.0,
             "schedule": held((0.0, 0.0, 0.0))}]
    for s in SLOW_SPEEDS:
        for h in range(SLOW_HEADINGS):
            a = 2 * math.pi * h / SLOW_HEADINGS
            # rounded: cos 90° is 6e-17, not 0, and a command that is 0 should read 0
            runs.append({"kind": "walk", "name": f"walk {s:g} m/s at {math.degrees(a):g} deg", "speed_mps": s,
                         "heading_deg": math.degrees(a), "yaw_rate": 0.0,
                         "schedule": held((round(s * math.cos(a), 6), round(s * math.sin(a), 6), 0.0))})
    for w in SLOW_YAW_RATES:
        for sign in (1.0, -1.0):
            runs.append({"kind": "turn", "name": f"turn {sign * w:+g} rad/s", "speed_mps": 0.0, "heading_deg": 0.0,
                         "yaw_rate": sign * w, "schedule": held((0.0, 0.0, sign * w))})
    for name, values in SLOW_CHANGES.items():
        if len(values) != SLOW_SEGMENTS:
            raise ValueError(f"SLOW_CHANGES[{name!r}] has {len(values)} values, want one per segment ({SLOW_SEGMENTS})")
        for axis, heading in ((0, 0.0), (1, 90.0)):
            sched = np.zeros((SLOW_SEGMENTS, 3), np.float32)
            sched[:, axis] = values
            runs.append({"kind": "change", "name": f"{name} m/s {'forward' if axis == 0 else 'sideways'}",
                         "speed_mps": max(values), "heading_deg": heading, "yaw_rate": 0.0, "schedule": sched})
    return runs


@functools.lru_cache(maxsize=_CACHE_SIZE)
def _with_command_fn(env):
    """``jit((states [B], command [B, 3], task) -> states)``: :meth:`Go2Env.with_command` over a batch (DR off:
    the observation noise key draws nothing)."""
    def f(states, command, task):
        keys = jax.random.split(jax.random.PRNGKey(0), command.shape[0])
        return jax.vmap(env.with_command, in_axes=(0, 0, 0, None))(states, command, keys, task)

    return jax.jit(f)


def _commanded_run(env: ProtocolEnv, params, schedule: np.ndarray, seed: int, segment_steps: int) -> np.ndarray:
    """Run ``schedule`` ``[B, K, 3]`` (one command per segment of ``segment_steps`` control steps) on ``B``
    episodes from ``seed``; each segment continues the last one's state with the next command (its observation
    shows it from the segment's first step, as a resampled command in training). Returns ``terminated``
    ``[K * segment_steps, B]`` (bool: the episode ended at that step; an auto-reset starts a new one)."""
    b, k = schedule.shape[:2]
    set_cmd = _with_command_fn(env.env)
    run = env.run(segment_steps, ("terminated",))  # one program for every segment, policy and mode
    states = _reset(env, b, seed)
    ended = []
    for i in range(k):
        states = set_cmd(states, jnp.asarray(schedule[:, i]), env.task)
        (ps, info, obs, _), rec = run(params, states)
        # the next segment goes on from here (the reward, done and critic entries are not read by a step)
        states = states.replace(pipeline_state=ps, info=info, obs={**states.obs, "state": obs})
        ended.append(np.asarray(rec["terminated"]) > 0)
    return np.concatenate(ended, axis=0)


def slow_commands(mode: str, params, base_config: EnvConfig | None = None, seed: int = 0,
                  engine: str | None = None, segment_s: float = SLOW_SEGMENT_S) -> list[dict]:
    """The slow-command protocol (docs/model.md §10.8): every run of :func:`slow_schedules` in one batch,
    DR off, from the default pose, ``SLOW_SEGMENTS`` segments of ``segment_s`` [s]. ``engine`` as in
    :func:`push_trials`.

    Returns one dict per run: the schedule's ``kind``, ``name``, ``speed_mps``, ``heading_deg``,
    ``yaw_rate``, and ``fell`` (bool: the episode terminated), ``fall_time_s`` [s] (the first, NaN without
    a fall) and ``fall_command`` (vx, vy, ω at that time, or None).
    """
    if not (math.isfinite(segment_s) and segment_s > 0):
        raise ValueError(f"segment_s={segment_s!r}: want a number of seconds > 0")
    env = _env_for(mode, base_config, engine)
    runs = slow_schedules()
    schedule = np.stack([r["schedule"] for r in runs])
    steps = max(1, int(round(segment_s / env.dt)))
    ended = _commanded_run(env, params, schedule, seed, steps)
    out = []
    for j, r in enumerate(runs):
        fell = bool(ended[:, j].any())
        t = int(np.argmax(ended[:, j])) if fell else None
        out.append({**{k: v for k, v in r.items() if k != "schedule"}, "fell": fell,
                    "fall_time_s": math.nan if t is None else (t + 1) * env.dt,
                    "fall_command": None if t is None else [round(float(c), 6) for c in r["schedule"][t // steps]]})
    return out


#: the kinds of slow-command runs (:func:`slow_schedules`), in report order
SLOW_KINDS = ("stand", "walk", "turn", "change")


def _slowest_safe(rows: list[dict], kind: str, key: str, values) -> float | None:
    """The smallest of ``values`` from which every faster run of ``kind`` (``abs(row[key])`` >= it) stood,
    or None where a run at the largest fell."""
    safe = None
    for v in sorted(values, reverse=True):
        if any(r["fell"] for r in rows if r["kind"] == kind and abs(abs(r[key]) - v) < 1e-6):
            break
        safe = v
    return safe


def slow_summary(rows: list[dict]) -> dict:
    """The verdict of :func:`slow_commands` runs ``rows``: ``runs``, ``falls``, per kind ``runs_by_kind`` and
    ``falls_by_kind``, ``fell`` (the names of the runs that fell), ``standing_fell``, ``safe_speed_mps`` [m/s]
    (the slowest walking speed from which no faster one fell in any direction: commands below it are not
    shown safe; None where the fastest fell), ``safe_yaw_rate`` [rad/s] (the same for turning, both ways)
    and ``passes`` (no run fell)."""
    fell = [r["name"] for r in rows if r["fell"]]
    return {
        "runs": len(rows), "falls": len(fell),
        "runs_by_kind": {k: sum(r["kind"] == k for r in rows) for k in SLOW_KINDS},
        "falls_by_kind": {k: sum(r["fell"] and r["kind"] == k for r in rows) for k in SLOW_KINDS},
        "fell": fell,
        "standing_fell": any(r["fell"] for r in rows if r["kind"] == "stand"),
        "safe_speed_mps": _slowest_safe(rows, "walk", "speed_mps", SLOW_SPEEDS),
        "safe_yaw_rate": _slowest_safe(rows, "turn", "yaw_rate", SLOW_YAW_RATES),
        "passes": not fell,
    }


def slow_check(mode: str, params, base_config: EnvConfig | None = None, engine: str | None = None) -> dict:
    """The slow-command check of a policy (docs/model.md §10.8): :func:`slow_summary` of
    :func:`slow_commands`, with the ``mode``, the ``engine`` it ran on and the ``protocol`` it ran
    (segments, speeds, headings, yaw rates, changes). Passes when no run fell; :mod:`vs_paper.export`
    requires that for ``hardware_ready`` and writes the safe band into deploy.json."""
    engine = engine or default_engine()
    rows = slow_commands(mode, params, base_config, engine=engine)
    protocol = {"segment_s": SLOW_SEGMENT_S, "segments": SLOW_SEGMENTS, "speeds_mps": list(SLOW_SPEEDS),
                "headings": SLOW_HEADINGS, "yaw_rates": list(SLOW_YAW_RATES),
                "changes_mps": {k: list(v) for k, v in SLOW_CHANGES.items()}, "domain_rand": False}
    return {"mode": policy_settings.of(mode).mode_name, "engine": engine, "protocol": protocol, **slow_summary(rows)}
