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
from pathlib import Path

import pandas as pd

from vs_paper import pipeline

if smoke:
    figures_dir = "out/smoke/figures"
if train:
    result, out = pipeline.train_policy(mode, seed, num_timesteps, num_envs, out, resume, blind, smoke, figures_dir)
    print(pd.read_csv(Path(out) / "metrics.csv").tail(3)[["iteration", "env_steps", "episode_return", "vel_error"]])

# %%
pipeline.learning_curves("out/smoke/policies" if smoke else "data/policies", figures_dir)
