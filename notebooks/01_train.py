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
# A full run (TrainConfig's defaults, the paper's budget: 2000 iterations of 4096 envs x 48 steps, 393 M env
# steps) wants a GPU.

# %% tags=["parameters"]
from typing import Optional

# None = the default of vs_paper.notebook_params.NOTEBOOK_DEFAULTS / vs_paper.training (smoke or full run)
mode: str = "PLS"  # stiffness mode to train
seed: int = 0
num_timesteps: Optional[int] = None  # env steps; default the full run's 393 M (smoke: 3 tiny iterations)
num_envs: Optional[int] = None  # default 4096 (smoke: 16)
blind: bool = False  # zero the base linear velocity observation (hardware policies)
overrides: dict = {}  # any TrainConfig / EnvConfig field, e.g. {"learning_rate": 3e-4, "domain_rand.enabled": False}
train: bool = True  # False: only redraw the learning curves from policy_root
out: Optional[str] = None  # policy folder; default <policy_root>/<mode>[_blind]/seed<seed>
resume: bool = True  # continue from out/ when it already holds a checkpoint
smoke: bool = False  # tiny CPU run (CI): a few iterations, results under out/smoke/
policy_root: Optional[str] = None  # default data/policies (smoke: out/smoke/policies)
figures_dir: Optional[str] = None  # default figures (smoke: out/smoke/figures)

# %%
import pandas as pd

from vs_paper import config, pipeline, run_config
from vs_paper.notebook_params import notebook_params

p = notebook_params("01_train", smoke, mode=mode, seed=seed, num_timesteps=num_timesteps, num_envs=num_envs,
                    blind=blind, overrides=overrides, train=train, out=out, resume=resume,
                    policy_root=policy_root, figures_dir=figures_dir)
if p.train:
    env_config, train_config, policy = run_config.configs_from(
        config.SMOKE if p.smoke else None,
        {"num_timesteps": p.num_timesteps, "num_envs": p.num_envs, "seed": p.seed, "blind": p.blind}, p.overrides)
    # a resume keeps the run's saved configs; the overrides change them on purpose (meta.json records it)
    result, out = pipeline.train_policy(p.mode, env_config, train_config, p.out, p.resume, p.policy_root,
                                        p.figures_dir, override=list(p.overrides), policy=policy)
    print(pd.read_csv(out / "metrics.csv").tail(3)[["iteration", "env_steps", "episode_return", "vel_error"]])

# %%
pipeline.learning_curves(p.policy_root, p.figures_dir)

# %%
pipeline.show_figures(p.figures_dir, "learning_curves");
