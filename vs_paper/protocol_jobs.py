"""The evaluation steps' jobs: one policy through one protocol, or the push recording, as
:func:`vs_paper.worker_pool.run_jobs` hands them to its worker processes (or runs them in its own process).

A worker imports this module to find a job, and with it the evaluation (JAX, MJX, MuJoCo) but not the
tables and figures (pandas, matplotlib: ≈ 2 CPU-s more for every worker of a run). Every job takes and
returns picklable values.
"""
from __future__ import annotations

import os
from pathlib import Path

from vs_paper import evaluate, go2, paper
from vs_paper.checkpoint import load_policy, read_settings


def tracking(policy_dir, seconds: float):
    """``(seed, rows)``: :func:`vs_paper.evaluate.tracking` of one policy at the paper's speeds."""
    params, env_cfg, _, meta = load_policy(policy_dir)
    return meta["seed"], evaluate.tracking(read_settings(policy_dir), params, paper.SPEEDS, seconds=seconds,
                                           base_config=env_cfg)


def slow_commands(policy_dir, segment_s: float) -> list[dict]:
    """:func:`vs_paper.evaluate.slow_commands` of one policy."""
    params, env_cfg, _, _ = load_policy(policy_dir)
    return evaluate.slow_commands(read_settings(policy_dir), params, base_config=env_cfg, segment_s=segment_s)


def push_trials(policy_dir, n_trials: int, domain_rand: bool, batch: int) -> dict:
    """:func:`vs_paper.evaluate.push_trials` of one policy, with its own seed."""
    params, env_cfg, _, meta = load_policy(policy_dir)
    return evaluate.push_trials(read_settings(policy_dir), params, n_trials, domain_rand=domain_rand,
                                seed=meta["seed"], base_config=env_cfg, batch=batch)


def stiffness_trace(policy_dir) -> dict:
    """:func:`vs_paper.evaluate.stiffness_trace` of one policy."""
    params, env_cfg, _, _ = load_policy(policy_dir)
    return evaluate.stiffness_trace(read_settings(policy_dir), params, base_config=env_cfg)


def push_recording(policy_dirs: dict, path, force: float, angle_deg: float, push_time: float, before: float,
                   after: float, speed: float, every: int, progress=None) -> Path:
    """``path`` (a GIF): the policies ``{mode: policy_dir}`` taking one push, side by side; the arguments
    as :func:`vs_paper.pipeline.record_push` checked them. ``progress(mode)``, if given, runs as each
    mode's rollout is done."""
    from vs_paper import recordings

    dt = go2.CTRL_DT  # [s] per control step: the push step and frame times count these
    rollouts = {}
    for mode, d in policy_dirs.items():
        params, env_cfg, _, _ = load_policy(d)
        rollouts[mode] = evaluate.push_rollout(read_settings(d), params, force, angle_deg, int(round(push_time / dt)),
                                               push_time + after, speed, base_config=env_cfg)
        if progress is not None:
            progress(mode)
    caption = (f"{force:g} N for 0.1 s toward {angle_deg:g} deg at t = {push_time:g} s, {speed:g} m/s, "
               "MJX eval env, DR off")
    return recordings.push_recording(rollouts, Path(path), push_time, caption, start_time=push_time - before,
                                     every=every, dt=dt, azimuth=angle_deg + 90.0)


def push_recording_beside(*args) -> Path:
    """:func:`push_recording` in a worker while the other workers run trials: Mesa's software renderer
    (llvmpipe) on one thread (``LP_NUM_THREADS``, unless set), so it does not take the trials' core. The
    frames are the same bytes on any number of threads (checked on the committed GIF)."""
    os.environ.setdefault("LP_NUM_THREADS", "1")
    return push_recording(*args)
