"""When a number of ours counts as the paper's: the tolerance of each compared quantity, and the count of
compared cells (mode × speed or force bin) within it.

The tolerances are ours, chosen before the comparison and stated in the report (docs/model.md §1):

* tracking error [m/s]: ours ≤ 2 × paper + 0.01 (a lower error than the paper's is within);
* push success [%]: |ours − paper| ≤ 5 percentage points (pooled over seeds and trials);
* cost of transport: |ours / paper − 1| ≤ 15 %.

Tracking and CoT compare the mean over seeds; every cell with a paper number is compared (6 modes × 3
speeds × 2 quantities + 6 modes × 5 force bins = 66).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

#: the quantities compared, each with its table, our column and the cell's key column
QUANTITIES = {
    "tracking": ("tracking", "ours_mean", "speed_mps"),
    "cot": ("cot", "ours_mean", "speed_mps"),
    "push": ("push_success", "ours", "force_bin"),
}
#: the tolerance, in words (the report prints these)
RULES = {
    "tracking": "tracking error ≤ 2 × paper + 0.01 m/s",
    "push": "push success within 5 points",
    "cot": "CoT within 15 %",
}
TRACKING_FACTOR, TRACKING_SLACK = 2.0, 0.01  # [-], [m/s]
PUSH_POINTS = 5.0  # [percentage points]
COT_FRACTION = 0.15  # [-]


def deviation(quantity: str, ours: float, paper: float) -> float:
    """How far ``ours`` is from ``paper`` in units of the tolerance: within it when ≤ 1 (NaN: not
    comparable). Tracking is one-sided (an error below the paper's counts as within: ≤ 0)."""
    if not (math.isfinite(ours) and math.isfinite(paper)):
        return math.nan
    if quantity == "tracking":
        return (ours - paper) / ((TRACKING_FACTOR - 1.0) * paper + TRACKING_SLACK)
    if quantity == "push":
        return abs(ours - paper) / PUSH_POINTS
    if quantity == "cot":
        return abs(ours / paper - 1.0) / COT_FRACTION
    raise ValueError(f"unknown quantity {quantity!r}: one of {sorted(QUANTITIES)}")


def within(quantity: str, ours: float, paper: float) -> bool:
    """True when ``ours`` is within the paper's tolerance for ``quantity`` (False when not comparable)."""
    d = deviation(quantity, ours, paper)
    return math.isfinite(d) and d <= 1.0 + 1e-12


@dataclass(frozen=True)
class Cell:
    quantity: str
    mode: str
    key: str  # "0.5" [m/s] or "<200" [N]
    paper: float
    ours: float
    deviation: float  # in tolerance units (≤ 1: within)

    @property
    def within(self) -> bool:
        return math.isfinite(self.deviation) and self.deviation <= 1.0 + 1e-12


def cells(tables: dict[str, pd.DataFrame]) -> list[Cell]:
    """Every compared cell of ``tables`` (``{"tracking": df, "cot": df, "push_success": df}``, as in
    figures/tables/); a table that is missing contributes none. Rows without a paper number are left out."""
    out = []
    for q, (name, col, key) in QUANTITIES.items():
        df = tables.get(name)
        if df is None:
            continue
        for c in ("mode", "paper", col, key):
            if c not in df.columns:
                raise ValueError(f"table {name}: no column {c!r} (columns: {list(df.columns)})")
        for _, r in df.iterrows():
            if not math.isfinite(float(r["paper"])):
                continue
            k = f"{float(r[key]):g}" if q != "push" else str(r[key])
            out.append(Cell(q, str(r["mode"]), k, float(r["paper"]), float(r[col]),
                            deviation(q, float(r[col]), float(r["paper"]))))
    return out


def summary_md(cs: list[Cell]) -> str:
    """The report's paragraph: N of M cells within the tolerances, the rules, and each cell outside."""
    if not cs:
        return "No table with the paper's numbers was generated, so no cell is compared."
    inside = sum(c.within for c in cs)
    lines = [f"**{inside} of {len(cs)} compared cells are within the paper's tolerances** "
             f"({'; '.join(RULES[q] for q in QUANTITIES)}; tracking and CoT on the mean over seeds, push pooled "
             f"over seeds). Outside ({len(cs) - inside}):", ""]
    unit = {"tracking": " m/s", "cot": " m/s", "push": " N"}
    fmt = {"tracking": ".4f", "cot": ".3f", "push": ".1f"}
    for c in cs:
        if not c.within:
            lines.append(f"- {c.quantity} {c.mode} at {c.key}{unit[c.quantity]}: ours {c.ours:{fmt[c.quantity]}}, "
                         f"paper {c.paper:{fmt[c.quantity]}} ({c.deviation:.2f} × the tolerance)")
    return "\n".join(lines)
