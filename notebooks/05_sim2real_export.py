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
# # 05 — Sim-to-real export and sim-to-sim (paper §IV-E)
# Exports every seed-0 policy to `data/export/<MODE>/{policy.onnx, deploy.json}` and runs each in plain
# MuJoCo from `deploy.json` alone: flat, +5 kg payload, rough steps, a side push. Draws the payload
# stiffness figure (the paper's "payload raises stiffness") and, where an offscreen GL context exists,
# a short GIF. The blind PLS export is the one meant for hardware (marked ready once it walks).

# %% tags=["parameters"]
policy_root: str = "data/policies"
modes: list = ["P20", "P50", "PJS", "PLS", "IJS", "HJLS", "PLS_blind"]
export_root: str = "data/export"
seconds: float = 8.0
video: bool = True
figures_dir: str = "figures"
smoke: bool = False

# %%
from vs_paper import pipeline

if smoke:
    policy_root, figures_dir, export_root, seconds = "out/smoke/policies", "out/smoke/figures", "out/smoke/export", 0.3
pipeline.sim2real(policy_root, figures_dir, export_root, tuple(modes), seconds=seconds, video=video)
