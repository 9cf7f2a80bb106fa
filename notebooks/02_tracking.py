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
# # 02 — Velocity tracking (paper Fig. "combined_speed_tracking") and slow commands (ours)
# 8 headings × 8 s at 0.5, 0.8 and 1.0 m/s, DR off; error = |c − mean ‖v‖| averaged over headings
# (docs/model.md §10.1). Writes `figures/tables/tracking.csv`, `figures/tracking_error.{png,pdf}` and
# the CoT table that notebook 04 draws. Then the slow-command protocol (docs/model.md §10.8, not the
# paper's): standing, slow walking, turning in place and joystick-like changes, 15 s each, falls counted,
# into `figures/tables/slow_commands.csv`.

# %% tags=["parameters"]
from typing import Optional

# None = the default of vs_paper.notebook_params.NOTEBOOK_DEFAULTS (smoke or full run); paths from the repo root
policy_root: Optional[str] = None  # default data/policies (smoke: out/smoke/policies)
modes: Optional[list[str]] = None  # default vs_paper.paper.MODES
seconds: Optional[float] = None  # per heading; default 8 (smoke: 0.5)
slow_modes: Optional[list[str]] = None  # the slow-command protocol's; default vs_paper.paper.POLICIES (with PLS_blind)
slow_segment_s: Optional[float] = None  # [s] each of a slow-command run's 6 segments; default 2.5 (smoke: 0.1)
figures_dir: Optional[str] = None  # default figures (smoke: out/smoke/figures)
smoke: bool = False

# %%
from vs_paper import pipeline
from vs_paper.notebook_params import notebook_params

p = notebook_params("02_tracking", smoke, policy_root=policy_root, modes=modes, seconds=seconds,
                    slow_modes=slow_modes, slow_segment_s=slow_segment_s, figures_dir=figures_dir)
result = pipeline.tracking_and_cot(p.policy_root, p.figures_dir, p.modes, seconds=p.seconds)
result[0] if result else None

# %%
pipeline.show_figures(p.figures_dir, "tracking_error");

# %%
pipeline.slow_commands(p.policy_root, p.figures_dir, p.slow_modes, segment_s=p.slow_segment_s)
