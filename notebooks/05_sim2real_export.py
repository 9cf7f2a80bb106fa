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
from typing import Optional

# None = the default of vs_paper.notebook_params.NOTEBOOK_DEFAULTS (smoke or full run); paths from the repo root
policy_root: Optional[str] = None  # default data/policies (smoke: out/smoke/policies)
modes: Optional[list[str]] = None  # default vs_paper.paper.POLICIES (the six modes and PLS_blind)
export_root: Optional[str] = None  # default data/export (smoke: out/smoke/export)
seconds: Optional[float] = None  # per scenario; default 8 (smoke: 0.3)
video: Optional[bool] = None  # default True
video_seconds: Optional[float] = None  # the GIF's length; default 4 (smoke: 0.4)
figures_dir: Optional[str] = None  # default figures (smoke: out/smoke/figures)
smoke: bool = False

# %%
from vs_paper import pipeline
from vs_paper.notebook_params import notebook_params

p = notebook_params("05_sim2real_export", smoke, policy_root=policy_root, modes=modes,
                    export_root=export_root, seconds=seconds, video=video, video_seconds=video_seconds,
                    figures_dir=figures_dir)
pipeline.sim2real(p.policy_root, p.figures_dir, p.export_root, p.modes, seconds=p.seconds, video=p.video,
                  video_seconds=p.video_seconds)

# %%
pipeline.show_figures(p.figures_dir, "payload_stiffness");
