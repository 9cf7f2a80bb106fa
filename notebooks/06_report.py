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
# Generates `figures/vs_paper.md` from the tables the other notebooks wrote, with a pass/fail for each
# of the paper's claims.

# %% tags=["parameters"]
figures_dir: str = "figures"
smoke: bool = False

# %%
from pathlib import Path

from IPython.display import Markdown

from vs_paper import report

if smoke:
    figures_dir = "out/smoke/figures"
Markdown(report.write_vs_paper(Path(figures_dir) / "vs_paper.md", Path(figures_dir) / "tables"))
