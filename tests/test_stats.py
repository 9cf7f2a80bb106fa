"""The statistics of the tables and claims, against published values and by hand."""
import math

import numpy as np
import pytest

from vs_paper import stats


def test_push_table_bins_are_cumulative():
    trials = {"force": np.array([60.0, 120, 180, 240, 290, 299]), "angle": np.zeros(6),
              "success": np.array([True, True, True, False, True, False])}
    rows = stats.push_table(trials)
    assert [r["n_trials"] for r in rows] == [1, 2, 3, 4, 6]
    assert rows[-1]["ours"] == pytest.approx(400 / 6)
    assert rows[0]["ci_low"] < 100 and rows[0]["ci_high"] == pytest.approx(100)
    lo, hi = stats.wilson(90, 100)
    assert lo == pytest.approx(0.8256, abs=1e-3) and hi == pytest.approx(0.9448, abs=1e-3)


def test_newcombe_interval_matches_the_published_example():
    # Newcombe (1998), Stat. Med. 17:873, method 10: 56/70 vs 48/80 -> 0.2000 (0.0524, 0.3339)
    d, lo, hi = stats.newcombe_diff(56, 70, 48, 80)
    assert d == pytest.approx(0.2) and lo == pytest.approx(0.0524, abs=1e-4) and hi == pytest.approx(0.3339, abs=1e-4)


def test_t_interval():
    m, lo, hi = stats.t_interval([1.0, 2.0, 3.0])
    assert m == 2.0 and hi - m == pytest.approx(4.303 * 1 / math.sqrt(3), rel=1e-3)
    assert math.isnan(stats.t_interval([1.0])[1])


def test_welch_interval_is_scipys():
    from scipy import stats as sps

    a, b = np.array([0.91, 0.88, 0.95, 0.90]), np.array([0.80, 0.86, 0.79])
    d, lo, hi = stats.welch_interval(a.mean(), a.std(ddof=1), len(a), b.mean(), b.std(ddof=1), len(b))
    ci = sps.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert d == pytest.approx(a.mean() - b.mean()) and (lo, hi) == pytest.approx((ci.low, ci.high))
    assert math.isnan(stats.welch_interval(1.0, 0.1, 1, 0.5, 0.1, 3)[1])  # one unit: no interval
    assert stats.welch_interval(1.0, 0.0, 2, 0.5, 0.0, 2) == (0.5, 0.5, 0.5)  # no spread at all
