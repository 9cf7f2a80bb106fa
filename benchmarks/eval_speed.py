"""Before/after wall time of the evaluation protocols on one policy, in one process (same machine, same call).

    python benchmarks/eval_speed.py --policy data/policies/PLS/seed0 --n-trials 2000 --batch 1000

"before" is the implementation evaluate.py had until this change (the policy's weights baked into each
program as constants, a fresh env and jit per call, the full env state and all records carried through
the scan); "after" is vs_paper.evaluate as it is. Each protocol is timed cold (compile + run) and, for
"after", again warm (a second policy of the same mode: the compiled program is reused). Both give the
same outputs; the script checks it and prints a markdown table.
"""
from __future__ import annotations

import argparse
import time

import jax
import numpy as np


def _before_push(mode, params, n_trials, domain_rand, seed, base_config, batch):
    import dataclasses

    from vs_paper import evaluate, randomization
    from vs_paper.env import eval_config, make_env

    dr = randomization.PUSH_TEST_DR if domain_rand else randomization.off()
    cfg = eval_config(base_config, command_interval=evaluate.NO_SCHEDULE, episode_length=evaluate.NO_SCHEDULE)
    env = make_env(mode, dataclasses.replace(cfg, domain_rand=dr, push=randomization.PUSH_TEST, command=(0.3, 0.0, 0.0)))
    run = jax.jit(lambda s: evaluate.rollout(env, params, s, 250, ()))
    force, angle, success, done = [], [], [], 0
    while done < n_trials:
        n = min(batch, n_trials - done)
        states = evaluate._reset(env, n, seed * 100_003 + done)
        force.append(np.asarray(states.info["push_mag"]))
        angle.append(np.asarray(states.info["push_angle"]))
        success.append(np.asarray(run(states)[1]["terminated"]).sum(axis=0) == 0)
        done += n
    return {"force": np.concatenate(force), "angle": np.concatenate(angle), "success": np.concatenate(success)}


def _timed(fn, *a, **k):
    t = time.perf_counter()
    out = fn(*a, **k)
    return out, time.perf_counter() - t


def main(argv=None):
    from vs_paper import evaluate
    from vs_paper.checkpoint import load_policy, read_settings

    p = argparse.ArgumentParser()
    p.add_argument("--policy", default="data/policies/PLS/seed0")
    p.add_argument("--n-trials", type=int, default=2000)
    p.add_argument("--batch", type=int, default=1000)
    a = p.parse_args(argv)
    params, cfg, _, meta = load_policy(a.policy)
    mode = read_settings(a.policy)
    params2 = jax.tree.map(lambda x: x * 1.0, params)  # "a second policy of the mode": new arrays, same shapes
    rows = []
    for dr in (True, False):
        before, t_b = _timed(_before_push, mode, params, a.n_trials, dr, 0, cfg, a.batch)
        after, t_a = _timed(evaluate.push_trials, mode, params, a.n_trials, dr, 0, cfg, a.batch)
        _, t_w = _timed(evaluate.push_trials, mode, params2, a.n_trials, dr, 0, cfg, a.batch)
        same = (float(np.mean(before["success"] == after["success"]))
                if np.array_equal(before["force"], after["force"]) else float("nan"))
        rows.append((f"push_trials {a.n_trials} ({'narrow DR' if dr else 'DR off'})", t_b, t_a, t_w, same))
    dev = jax.devices()[0]
    print(f"\npolicy {a.policy} ({mode.name}); {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}")
    print("| protocol | before [s] | after, cold [s] | after, warm [s] | same pushes, same outcome |")
    print("|---|---|---|---|---|")
    for name, b, c, w, same in rows:
        print(f"| {name} | {b:.1f} | {c:.1f} | {w:.1f} | {100 * same:.1f} % |")


if __name__ == "__main__":
    main()
