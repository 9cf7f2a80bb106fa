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
from typing import Optional

# None = the default of vs_paper.notebook_params.NOTEBOOK_DEFAULTS (smoke or full run); paths from the repo root
policy_root: Optional[str] = None  # default data/policies (smoke: out/smoke/policies)
modes: Optional[list[str]] = None  # default vs_paper.paper.MODES
n_trials: Optional[int] = None  # per mode, seed and DR setting; default 2000 (95 pct interval half-width at most 3 points per bin; smoke: 16)
batch: Optional[int] = None  # envs simulated at once; default 1000 (smoke: 16)
figures_dir: Optional[str] = None  # default figures (smoke: out/smoke/figures)
recording: Optional[bool] = None  # render figures/push_clips.gif; default True (skipped, saying why, without offscreen GL)
smoke: bool = False

# %%
from vs_paper import pipeline
from vs_paper.notebook_params import notebook_params

p = notebook_params("03_push", smoke, policy_root=policy_root, modes=modes, n_trials=n_trials, batch=batch,
                    figures_dir=figures_dir, recording=recording)
# the recording (smoke: the same code path on a 0.4 s one) renders beside the trials
out = pipeline.push(p.policy_root, p.figures_dir, p.modes, n_trials=p.n_trials, batch=p.batch,
                    recording=p.recording_times if p.recording else None)

# %%
import pandas as pd

pd.read_csv(p.figures_dir / "tables" / "push_success.csv") if out else None

# %%
pipeline.show_figures(p.figures_dir, "push_boundary_polar", "stiffness_push");
