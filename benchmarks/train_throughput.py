"""PPO training throughput and wall time to a walking policy, in one process.

    python benchmarks/train_throughput.py --mode PLS --num-envs 4096 --iterations 300 --check-every 25

Prints a table: compile time (first iteration), training env steps/s after it, and the env steps and
wall time (compile included) at which the walking check first passes (8 s at 0.5 m/s forward, DR off:
|mean v_x − 0.5| ≤ 0.05 m/s and no fall). The Playground peer is not run here (see RESULTS.md).
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time

import jax
import numpy as np


def main(argv=None):
    from vs_paper import evaluate
    from vs_paper.env import EnvConfig
    from vs_paper.train import TrainConfig, train

    p = argparse.ArgumentParser()
    p.add_argument("--mode", default="PLS")
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--iterations", type=int, default=300)
    p.add_argument("--check-every", type=int, default=25)
    p.add_argument("--minibatches", type=int, default=16)
    a = p.parse_args(argv)
    cfg = TrainConfig(num_envs=a.num_envs, num_minibatches=a.minibatches, checkpoint_every=10**9)
    env_cfg = EnvConfig()
    t0 = time.time()
    walked = None
    it_done, rows = 0, []
    with tempfile.TemporaryDirectory() as tmp:
        while it_done < a.iterations and walked is None:
            it_done = min(a.iterations, it_done + a.check_every)
            r = train(a.mode, env_cfg, dataclasses.replace(cfg, num_iterations=it_done, checkpoint_every=a.check_every),
                      out_dir=tmp, resume=it_done > a.check_every, progress=False)
            rows += r.metrics[len(rows):]
            chk = evaluate.walking_check(a.mode, r.params)
            print(f"it {it_done}: {r.env_steps / 1e6:.1f} M steps, {time.time() - t0:.0f} s, walking check {chk}")
            if chk["vel_error"] <= 0.05 and not chk["fell"]:
                walked = (r.env_steps, time.time() - t0)
    sps = np.median([m["steps_per_s"] for m in rows[1:]]) if len(rows) > 1 else float("nan")
    compile_s = rows[0]["wall_s"] if rows else float("nan")
    dev = jax.devices()[0]
    print(f"\ndevice: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}; mode {a.mode}; "
          f"{a.num_envs} envs")
    print("| first iteration (compile) [s] | train env steps/s | walking at [M steps] | walking at [s wall] |")
    print("|---|---|---|---|")
    w = f"{walked[0] / 1e6:.1f} | {walked[1]:.0f}" if walked else "not within the run | -"
    print(f"| {compile_s:.0f} | {sps:,.0f} | {w} |")


if __name__ == "__main__":
    main()
