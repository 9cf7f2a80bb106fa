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
# # 06 — Report: our numbers beside the paper's
# Generates `figures/vs_paper.md` from the tables the other notebooks wrote and the policies' own
# records (env steps, device, walking check): each of the paper's claims gets its modes, n, a 95 %
# interval and PASS / FAIL / inconclusive / n/a. Rewritten only when a number changes.

# %% tags=["parameters"]
from typing import Optional

# None = the default of vs_paper.notebook_params.NOTEBOOK_DEFAULTS (smoke or full run); paths from the repo root
figures_dir: Optional[str] = None  # default figures (smoke: out/smoke/figures)
policy_root: Optional[str] = None  # default data/policies (smoke: out/smoke/policies)
smoke: bool = False

# %%
from IPython.display import Markdown

from vs_paper import report
from vs_paper.notebook_params import notebook_params

p = notebook_params("06_report", smoke, figures_dir=figures_dir, policy_root=policy_root)
Markdown(report.write_vs_paper(p.figures_dir / "vs_paper.md", p.figures_dir / "tables", p.policy_root))
