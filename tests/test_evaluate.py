"""Evaluation protocols on a standing (untrained) policy and on synthetic trials."""
import math

import jax
import numpy as np
import pytest

from vs_paper import evaluate, ppo, report


@pytest.fixture(scope="module")
def standing():
    # actor output scale 0 -> action 0 -> default pose with Kp 40: the robot stands still
    return ppo.init_params(jax.random.PRNGKey(0), 52, 63, 16, actor_out_scale=0.0)


def test_tracking_of_a_standing_policy(standing):
    rows = evaluate.tracking("PLS", standing, speeds=(0.5,), n_headings=2, seconds=2.0)
    r = rows[0]
    assert r["n_runs"] == 2 and r["falls"] == 0
    assert 0.42 < r["tracking_error"] <= 0.5  # it stands (after settling from z 0.32), so error ≈ c
    assert r["cot"] >= 0 and math.isfinite(r["cot"])


def test_push_trials_and_table(standing):
    t = evaluate.push_trials("PLS", standing, n_trials=6, batch=3, domain_rand=False)
    assert t["force"].shape == (6,) and ((t["force"] >= 50) & (t["force"] <= 300)).all()
    assert ((t["angle"] >= 0) & (t["angle"] <= 2 * np.pi)).all()
    again = evaluate.push_trials("PLS", standing, n_trials=6, batch=3, domain_rand=False)
    np.testing.assert_array_equal(t["success"], again["success"])  # deterministic for a seed
    np.testing.assert_allclose(t["force"], again["force"])


def test_push_table_bins_are_cumulative():
    trials = {"force": np.array([60.0, 120, 180, 240, 290, 299]), "angle": np.zeros(6),
              "success": np.array([True, True, True, False, True, False])}
    rows = evaluate.push_table(trials)
    assert [r["n_trials"] for r in rows] == [1, 2, 3, 4, 6]
    assert rows[-1]["ours"] == pytest.approx(400 / 6)
    assert rows[0]["ci_low"] < 100 and rows[0]["ci_high"] == pytest.approx(100)
    lo, hi = evaluate.wilson(90, 100)
    assert lo == pytest.approx(0.8256, abs=1e-3) and hi == pytest.approx(0.9448, abs=1e-3)


def test_svm_boundary_follows_the_data():
    rng = np.random.default_rng(0)
    f = rng.uniform(50, 300, 600)
    a = rng.uniform(0, 2 * np.pi, 600)
    limit = 150 + 100 * np.abs(np.cos(a))  # strong along the walking axis, weak from the side
    th, r = evaluate.push_boundary({"force": f, "angle": a, "success": f < limit})
    front = np.nanmean(r[(np.abs(np.cos(th)) > 0.9)])
    side = np.nanmean(r[(np.abs(np.cos(th)) < 0.3)])
    assert front > side + 40


def test_stiffness_trace_shapes(standing):
    tr = evaluate.stiffness_trace("PLS", standing, seconds=0.4, push_step=5)
    assert tr["kp"].shape == (20, 12) and tr["t"][0] == pytest.approx(0.02)
    np.testing.assert_allclose(tr["kp"][~np.isnan(tr["kp"][:, 0])], 40.0, atol=1e-4)


def test_report_tables_and_claims(tmp_path):
    import pandas as pd

    raw = pd.DataFrame([{"mode": m, "seed": s, "speed_mps": v, "tracking_error": e, "cot": 0.5, "n_runs": 8}
                        for m, e in (("PLS", 0.01), ("PJS", 0.02), ("IJS", 0.03), ("HJLS", 0.04))
                        for s in (0, 1) for v in (0.5, 0.8, 1.0)])
    tr = report.speed_table(raw, "tracking_error", {"PLS": (0.0132, 0.01448, 0.0191)})
    row = tr[(tr["mode"] == "PLS") & (tr["speed_mps"] == 0.5)].iloc[0]
    assert row["paper"] == pytest.approx(0.0132) and row["ours_mean"] == pytest.approx(0.01) and row["n_seeds"] == 2
    report.write_table(tr, "tracking", "test", tmp_path)
    claims = report.check_claims(tmp_path)
    assert claims["pls_tracks_best"] is True and claims["hjls_lowest_cot"] is None
    text = report.write_vs_paper(tmp_path / "vs_paper.md", tmp_path)
    assert "| PLS | 0.5 | 0.0132 |" in text and "PASS" in text
