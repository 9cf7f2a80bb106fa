"""The statistics of the tables and claims: 95 % intervals for success rates (Wilson, Newcombe's
difference), for means (Student t) and for differences of means (Welch), and the push table's cumulative
force bins. Plain NumPy/SciPy on counts and values; no simulation."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from vs_paper import paper


def mean_sd(values) -> tuple[float, float]:
    """Mean and sample standard deviation of ``values`` (NaN sd for one value)."""
    v = np.asarray(values, float)
    return float(np.mean(v)), (float(np.std(v, ddof=1)) if len(v) > 1 else math.nan)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval for k successes in n trials, as fractions."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (mid - half, mid + half)


def push_table(trials: dict, bins: Sequence[float] = paper.FORCE_BINS) -> list[dict]:
    """Success rate [%] over trials with force below each bin edge (cumulative, as in the paper)."""
    rows = []
    for b in bins:
        sel = trials["force"] < b
        n, k = int(sel.sum()), int(trials["success"][sel].sum())
        lo, hi = wilson(k, n)
        rows.append({"force_bin": f"<{b:g}", "ours": 100.0 * k / max(n, 1), "n_trials": n,
                     "ci_low": 100 * lo, "ci_high": 100 * hi})
    return rows


def newcombe_diff(k1: int, n1: int, k2: int, n2: int, z: float = 1.96) -> tuple[float, float, float]:
    """p1 − p2 with Newcombe's hybrid-score 95 % interval (from the two Wilson intervals), as fractions."""
    if n1 == 0 or n2 == 0:
        return (math.nan, math.nan, math.nan)
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson(k1, n1, z)
    l2, u2 = wilson(k2, n2, z)
    d = p1 - p2
    return d, d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2), d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)


def t_interval(x) -> tuple[float, float, float]:
    """Mean of ``x`` with the Student-t 95 % interval (nan bounds for fewer than 2 values)."""
    from scipy import stats

    x = np.asarray(x, float)
    m = float(np.mean(x)) if len(x) else math.nan
    if len(x) < 2:
        return m, math.nan, math.nan
    h = float(stats.t.ppf(0.975, len(x) - 1) * np.std(x, ddof=1) / math.sqrt(len(x)))
    return m, m - h, m + h


def welch_interval(m1: float, s1: float, n1: int, m2: float, s2: float, n2: int) -> tuple[float, float, float]:
    """m1 − m2 with the Welch 95 % interval from means, sds and counts (nan bounds unless n1, n2 ≥ 2)."""
    from scipy import stats

    d = float(m1 - m2)
    if n1 < 2 or n2 < 2 or not (math.isfinite(s1) and math.isfinite(s2)):
        return d, math.nan, math.nan
    va, vb = s1**2 / n1, s2**2 / n2
    se = math.sqrt(va + vb)
    if se == 0:
        return d, d, d
    dof = (va + vb) ** 2 / (va**2 / (n1 - 1) + vb**2 / (n2 - 1))
    h = float(stats.t.ppf(0.975, dof) * se)
    return d, d - h, d + h
