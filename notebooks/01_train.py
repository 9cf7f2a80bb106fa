# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 — Train a stiffness mode with PPO
# Trains one mode (P20, P50, PJS, PLS, IJS, HJLS or your own grouping registered in
# `vs_paper.stiffness`) and plots its learning curve; then redraws `figures/learning_curves` from every
# committed policy. `make paper` runs it with `train=False` (plots only); `TRAIN=1 make paper` trains.
# A full run wants a GPU: ~4096 envs, tens of millions of steps.

# %% tags=["parameters"]
mode: str = "PLS"  # stiffness mode to train
seed: int = 0
num_timesteps: int = 100_000_000  # env steps for a full run
num_envs: int = 4096
train: bool = True  # False: only redraw the learning curves from data/policies
out: str = ""  # policy folder; default data/policies/<mode>/seed<seed>
resume: bool = True  # continue from out/ when it already holds a checkpoint
blind: bool = False  # zero the base linear velocity observation (hardware policies)
smoke: bool = False  # tiny CPU run (CI): a few iterations, results under out/smoke/
figures_dir: str = "figures"

# %%
import dataclasses
from pathlib import Path

import pandas as pd

from vs_paper import pipeline, plots
from vs_paper.env import EnvConfig
from vs_paper.train import TrainConfig, train as run_training

if smoke:
    num_envs, unroll, iters = 16, 8, 3
    out = out or "out/smoke/policies/%s/seed%d" % (mode, seed)
    figures_dir = "out/smoke/figures"
else:
    unroll = TrainConfig.unroll_length
    iters = max(1, num_timesteps // (num_envs * unroll))
    out = out or "data/policies/%s/seed%d" % (mode + ("_blind" if blind else ""), seed)
cfg = TrainConfig(num_envs=num_envs, unroll_length=unroll, num_iterations=iters, seed=seed, num_minibatches=16,
                  init_std=0.5, checkpoint_every=max(1, min(50, iters)))
env_cfg = EnvConfig(blind=blind)
print(cfg)

# %%
if train:
    result = run_training(mode, env_cfg, cfg, out_dir=out, resume=resume and Path(out, "params.npz").exists())
    df = pd.read_csv(Path(out) / "metrics.csv")
    plots.learning_curves({f"{mode}/seed{seed}": df}, Path(figures_dir) / f"learning_curve_{mode}",
                          note=f"{result.env_steps:,} env steps, {result.wall_s:.0f} s")
    print(df.tail(3)[["iteration", "env_steps", "episode_return", "episode_length", "vel_error"]])

# %%
policy_root = Path(out).parent.parent if smoke else Path("data/policies")
pipeline.learning_curves(policy_root, figures_dir)
