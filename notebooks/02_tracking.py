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
# # 02 — Velocity tracking (paper Fig. "combined_speed_tracking")
# 8 headings × 8 s at 0.5, 0.8 and 1.0 m/s, DR off; error = |c − mean ‖v‖| averaged over headings
# (docs/model.md §10.1). Writes `figures/tables/tracking.csv`, `figures/tracking_error.{png,pdf}` and
# the CoT table that notebook 04 draws.

# %% tags=["parameters"]
policy_root: str = "data/policies"
modes: list = ["P20", "P50", "PJS", "PLS", "IJS", "HJLS"]
seconds: float = 8.0  # per heading
figures_dir: str = "figures"
smoke: bool = False

# %%
from vs_paper import pipeline

if smoke:
    policy_root, figures_dir, seconds = "out/smoke/policies", "out/smoke/figures", 0.5
result = pipeline.tracking_and_cot(policy_root, figures_dir, tuple(modes), seconds=seconds)
result[0] if result else None
