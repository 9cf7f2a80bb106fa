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
from typing import Optional

# None = the default of vs_paper.notebook_params.NOTEBOOK_DEFAULTS (smoke or full run); paths from the repo root
figures_dir: Optional[str] = None  # default figures (smoke: out/smoke/figures)
smoke: bool = False

# %%
from vs_paper import pipeline
from vs_paper.notebook_params import notebook_params

p = notebook_params("04_cot", smoke, figures_dir=figures_dir)
pipeline.cot_from_tracking(p.figures_dir)

# %%
pipeline.show_figures(p.figures_dir, "cot");
