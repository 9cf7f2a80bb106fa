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
# # 03 — Push recovery (paper Table "force_push_comparison", Figs. "comparison_force_push", "push_test_stiff")
# Walk at 0.3 m/s; one 0.1 s push of 50–300 N from a random direction at t ∈ [2.5, 3.5] s; success =
# no fall within 5 s (docs/model.md §10.2). Main table with the narrow push-test DR, a second with DR
# off; the RBF-SVM 90 % recovery boundary; commanded stiffness around a 190 N push at 225°; and, where an
# offscreen GL context exists, `push_clips.gif`: every mode taking the same 200 N side push (§10.6).

# %% tags=["parameters"]
policy_root: str = "data/policies"
modes: list = ["P20", "P50", "PJS", "PLS", "IJS", "HJLS"]
n_trials: int = 2000  # per mode, seed and DR setting (95 pct interval half-width at most 3 points per bin)
batch: int = 1000  # envs simulated at once
figures_dir: str = "figures"
clip: bool = True  # render figures/push_clips.gif (skipped, saying why, without offscreen GL)
smoke: bool = False

# %%
from vs_paper import pipeline, report

if smoke:
    policy_root, figures_dir, n_trials, batch = "out/smoke/policies", "out/smoke/figures", 16, 16
out = pipeline.push(policy_root, figures_dir, tuple(modes), n_trials=n_trials, batch=batch)

# %%
import pandas as pd

pd.read_csv(f"{figures_dir}/tables/push_success.csv") if out else None

# %%
if clip:  # smoke: the same code path on a 0.4 s clip
    times = dict(push_time=0.2, before=0.2, after=0.2) if smoke else {}
    pipeline.push_clips(policy_root, figures_dir, tuple(modes), **times)
