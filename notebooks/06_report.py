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
figures_dir: str = "figures"
policy_root: str = "data/policies"
smoke: bool = False

# %%
from pathlib import Path

from IPython.display import Markdown

from vs_paper import report

if smoke:
    figures_dir, policy_root = "out/smoke/figures", "out/smoke/policies"
Markdown(report.write_vs_paper(Path(figures_dir) / "vs_paper.md", Path(figures_dir) / "tables", Path(policy_root)))
