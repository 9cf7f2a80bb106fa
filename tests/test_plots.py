"""Every value in a figure's table is drawn in the figure (counted on the matplotlib objects)."""
import math

import numpy as np
import pandas as pd
import pytest

from vs_paper import paper, plots, tables


@pytest.fixture
def captured(monkeypatch):
    """Keep the figure a plot function would save and close; returns the list of figures."""
    figs = []

    def fake_save(fig, path, note=""):
        fig.note = note
        figs.append(fig)
        return []

    monkeypatch.setattr(plots, "save", fake_save)
    return figs


def _finite_bars(ax) -> int:
    return sum(1 for p in ax.patches if math.isfinite(p.get_height()))


def _speed_df(modes):
    # speeds exactly as pipeline.tracking_and_cot used to hand them over: float32 widened to float64
    return pd.DataFrame([{"mode": m, "speed_mps": float(np.float32(s)), "ours_mean": 0.05 + 0.01 * i,
                          "ours_sd": math.nan, "n_seeds": 1, "n_runs": 8}
                         for m in modes for i, s in enumerate(paper.SPEEDS)])


@pytest.mark.parametrize("draw", [plots.tracking_error, plots.cot])
def test_every_speed_row_is_a_bar(captured, draw):
    df = _speed_df(["PLS", "P20"])
    draw(df, "unused")
    ours = captured[0].axes[1]
    assert _finite_bars(ours) == len(df)  # the 0.8 m/s bar was missing (float32 key vs 0.8)
    heights = sorted(p.get_height() for p in ours.patches if math.isfinite(p.get_height()))
    np.testing.assert_allclose(heights, sorted(df["ours_mean"]))
    assert _finite_bars(captured[0].axes[0]) == 3 * len(paper.MODES)  # the paper's side: all modes


def test_payload_bars(captured):
    df = pd.DataFrame([{"mode": m, "group": g, "kp_0kg": 20.0 + j, "kp_5kg": 23.0 + j}
                       for m in ("PLS", "PJS") for j, g in enumerate(("hip", "thigh", "calf"))])
    plots.payload_stiffness(df, "unused")
    axes = captured[0].axes
    assert sum(_finite_bars(ax) for ax in axes) == 2 * len(df)
    # three seeds: the bars are the means over seeds, every seed a dot on them
    seeds = pd.concat([df.assign(seed=s, kp_5kg=df["kp_5kg"] + s) for s in range(3)])
    plots.payload_stiffness(seeds, "unused")
    ax = captured[1].axes[0]
    heights = sorted(p.get_height() for p in ax.patches)
    np.testing.assert_allclose(heights, sorted([20.0, 21.0, 22.0, 24.0, 25.0, 26.0]))  # 23 + mean(0, 1, 2) = 24
    assert sum(len(c.get_offsets()) for c in ax.collections) == 2 * 3 * 3 and "3 seeds" in ax.get_title()


def test_push_polar_draws_every_trial_and_labels_newtons(captured):
    rng = np.random.default_rng(0)
    n = 300
    t = {"force": rng.uniform(0, 300, n), "angle": rng.uniform(0, 2 * np.pi, n), "success": rng.random(n) < 0.6}
    theta = np.linspace(0, 2 * np.pi, 100)
    plots.push_boundaries({"PLS": t}, {"PLS": (theta, np.full(100, 150.0))}, "unused")
    fig = captured[0]
    ax = fig.axes[0]
    drawn = sum(len(c.get_offsets()) for c in ax.collections)
    assert drawn == int((t["force"] >= 50).sum())  # every trial the paper would plot (F ≥ 50 N)
    assert all(lab.get_text().endswith(" N") for lab in ax.get_yticklabels() if lab.get_text())
    assert ax.get_ylim()[1] == 300


def test_push_polar_has_no_empty_half(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(0)
    t = {"force": rng.uniform(0, 300, 200), "angle": rng.uniform(0, 2 * np.pi, 200), "success": rng.random(200) < 0.5}
    th = np.linspace(0, 2 * np.pi, 100)
    long_note = "vs_paper abc1234 | seeds: {'PLS': 1} | trials: 2000 per mode and seed | device: cpu (vm) | " * 2
    plots.push_boundaries({"PLS": t}, {"PLS": (th, np.full(100, 150.0))}, tmp_path / "p", long_note)
    img = np.asarray(Image.open(tmp_path / "p.png").convert("L"))
    w, h = img.shape[1], img.shape[0]
    assert w < 1.6 * h  # the note wraps instead of stretching the canvas sideways
    right = img[:, w // 2:] < 250
    assert right.mean() > 0.05  # the right half has content, not just white space


def test_learning_curves_explain_the_sawtooth(captured):
    df = pd.DataFrame({"env_steps": np.arange(100) * 1e5, "episode_return": np.arange(100.0),
                       "reward_per_step": np.ones(100), "vel_error": np.ones(100)})
    plots.learning_curves({"PLS/seed0": df, "P20/seed0": df}, "unused", "policies: ...")
    fig = captured[0]
    assert "fully reset" in fig.note and "50 iterations" in fig.note
    assert "band" not in fig.note  # one seed each: no band to explain
    assert len(fig.axes[0].lines) == 2 and len(fig.axes[0].lines[0].get_xdata()) == len(df)


def test_saved_figure_is_byte_identical_when_unchanged(tmp_path):
    df = tables.speed_table(pd.DataFrame([{"mode": "PLS", "seed": 0, "speed_mps": float(np.float32(s)),
                                           "tracking_error": 0.05, "n_runs": 8} for s in paper.SPEEDS]),
                            "tracking_error", paper.TRACKING_ERROR)
    plots.tracking_error(df, tmp_path / "t", "note")
    a = [(tmp_path / f"t.{e}").read_bytes() for e in ("png", "pdf")]
    plots.tracking_error(df, tmp_path / "t", "note")
    assert a == [(tmp_path / f"t.{e}").read_bytes() for e in ("png", "pdf")]


def test_learning_curves_band_over_seeds(captured):
    """Two seeds of a policy: one mean line and a band from the lower to the higher seed, on the
    iterations both reached; a single-seed policy stays one line."""
    it = np.arange(1, 31)
    base = {"iteration": it, "env_steps": it * 1000, "vel_error": np.zeros(30)}
    lo = pd.DataFrame({**base, "episode_return": np.ones(30), "reward_per_step": np.ones(30)})
    hi = pd.DataFrame({**base, "episode_return": 3 * np.ones(30), "reward_per_step": 3 * np.ones(30)})
    plots.learning_curves({"PLS/seed0": lo, "PLS/seed1": hi.iloc[:20], "P20/seed0": lo}, "unused")
    ax = captured[-1].axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert set(lines) == {"PLS (2 seeds)", "P20/seed0"}
    np.testing.assert_allclose(lines["PLS (2 seeds)"].get_ydata(), 2.0)  # the mean of 1 and 3
    assert len(lines["PLS (2 seeds)"].get_xdata()) == 20  # the iterations both seeds have
    (band,) = ax.collections
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.min() == pytest.approx(1.0) and ys.max() == pytest.approx(3.0)
    assert "the band spans the lowest to the highest seed" in captured[-1].note


def test_interval_over_seeds_is_cut_at_zero(captured):
    """A 95 % t interval over 3 seeds can reach below 0 for a widely spread tracking error; the bar's
    error line stops at 0 (a tracking error or CoT is never negative), the upper end stays, and the
    panel says what the error bars are."""
    df = pd.DataFrame([{"mode": "P20", "speed_mps": s, "ours_mean": 0.1, "ours_sd": 0.1, "ours_ci_low": -0.15,
                        "ours_ci_high": 0.35, "n_seeds": 3, "n_runs": 24} for s in paper.SPEEDS])
    plots.tracking_error(df, "unused")
    ours = captured[0].axes[1]
    (bars,) = [c for c in ours.containers if getattr(c, "errorbar", None) is not None]
    segs = bars.errorbar.lines[2][0].get_segments()
    assert len(segs) == 3
    for seg in segs:
        assert min(seg[:, 1]) == pytest.approx(0.0) and max(seg[:, 1]) == pytest.approx(0.35)
    assert "95 % t interval" in ours.get_title()
