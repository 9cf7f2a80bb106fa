"""The paper's tolerances: each rule at its boundary, the cell count over the tables, and the report's
paragraph that states it."""
import math

import pandas as pd
import pytest

from vs_paper import tolerances


def test_each_rule_at_its_boundary():
    assert tolerances.within("tracking", 2 * 0.02 + 0.01, 0.02)
    assert not tolerances.within("tracking", 2 * 0.02 + 0.0101, 0.02)
    assert tolerances.within("tracking", 0.001, 0.02)  # below the paper's error: within
    assert tolerances.within("push", 85.0, 90.0) and tolerances.within("push", 95.0, 90.0)
    assert not tolerances.within("push", 84.9, 90.0)
    assert tolerances.within("cot", 0.85, 1.0) and tolerances.within("cot", 1.15, 1.0)
    assert not tolerances.within("cot", 0.849, 1.0) and not tolerances.within("cot", 1.151, 1.0)
    assert tolerances.deviation("push", 80.0, 90.0) == pytest.approx(2.0)
    assert math.isnan(tolerances.deviation("cot", math.nan, 0.6)) and not tolerances.within("cot", math.nan, 0.6)
    with pytest.raises(ValueError, match="unknown quantity"):
        tolerances.deviation("speed", 1.0, 1.0)


def _tables():
    tr = pd.DataFrame({"mode": ["PLS", "PLS"], "speed_mps": [0.5, 1.0], "paper": [0.0132, 0.0191],
                       "ours_mean": [0.03, 0.06]})  # 0.03 ≤ 0.0364 in; 0.06 > 0.0482 out
    cot = pd.DataFrame({"mode": ["PLS"], "speed_mps": [0.5], "paper": [0.654], "ours_mean": [0.50]})  # out
    ps = pd.DataFrame({"mode": ["PLS", "PLS", "PLS"], "force_bin": ["<100", "<300", "<350"],
                       "paper": [100.0, 85.65, math.nan], "ours": [99.0, 78.0, 50.0]})  # in, out, not compared
    return {"tracking": tr, "cot": cot, "push_success": ps}


def test_cells_count_every_compared_cell_and_the_summary_lists_those_outside():
    cs = tolerances.cells(_tables())
    assert len(cs) == 5 and sum(c.within for c in cs) == 2
    out = sorted((c.quantity, c.key) for c in cs if not c.within)
    assert out == [("cot", "0.5"), ("push", "<300"), ("tracking", "1")]
    md = tolerances.summary_md(cs)
    assert md.startswith("**2 of 5 compared cells are within the paper's tolerances**")
    assert "- push PLS at <300 N: ours 78.0, paper 85.7 (1.53 × the tolerance)" in md
    assert md.count("\n- ") == 3
    assert "no cell" in tolerances.summary_md([])
    bad = _tables()
    bad["cot"] = bad["cot"].drop(columns=["paper"])
    with pytest.raises(ValueError, match="table cot: no column 'paper'"):
        tolerances.cells(bad)


def test_the_report_counts_its_own_cells(tmp_path):
    from vs_paper import report

    for name, df in _tables().items():
        df.to_csv(tmp_path / f"{name}.csv", index=False)
    md = "\n".join(report._tolerance_md(tmp_path))
    assert "## Within the paper's tolerances" in md and "**2 of 5 compared cells" in md
