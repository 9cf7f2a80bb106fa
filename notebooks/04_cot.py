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
# # 04 — Cost of transport (paper Fig. "cot", Eq. 5)
# CoT = Σ|τ·q̇| / (M g ‖v‖), the mean of per-step ratios over the heading runs of notebook 02
# (docs/model.md §10.1), M = 15.4244 kg. This notebook draws the figure from the table notebook 02 wrote.

# %% tags=["parameters"]
figures_dir: str = "figures"
smoke: bool = False

# %%
from vs_paper import pipeline

if smoke:
    figures_dir = "out/smoke/figures"
pipeline.cot_from_tracking(figures_dir)
