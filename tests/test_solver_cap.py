"""scripts/solver_cap.py: the statistics of its verdicts, its argument checks, and its main path on a committed
policy at a tiny size (a few pushes, 0.1 s per heading; the programs' compilation is most of its time)."""
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import load_module

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def sc():
    return load_module(ROOT / "scripts" / "solver_cap.py")


def test_mcnemar_counts_discordant_pairs_and_tests_them(sc):
    base = np.array([True] * 90 + [False] * 10)
    same = sc.mcnemar(base, base)
    assert (same["base_only"], same["capped_only"], same["same_outcome"], same["p"]) == (0, 0, 1.0, 1.0)
    worse = base.copy()
    worse[:12] = False  # 12 trials that the baseline survived fail, none the other way: p = 2 / 2**12
    r = sc.mcnemar(base, worse)
    assert (r["base_only"], r["capped_only"]) == (12, 0) and r["p"] == pytest.approx(2 / 2**12)
    with pytest.raises(ValueError, match="different sizes"):
        sc.mcnemar(base, base[:5])


def test_paired_bootstrap_interval_covers_the_mean_shift(sc):
    rng = np.random.default_rng(1)
    base = rng.normal(0.03, 0.01, 24)
    d, lo, hi = sc.paired_bootstrap(base, base + 0.002)
    assert d == pytest.approx(0.002) and lo == pytest.approx(0.002) and hi == pytest.approx(0.002)
    d, lo, hi = sc.paired_bootstrap(base, base + rng.normal(0, 0.001, 24))
    assert lo < d < hi and lo < 0 < hi  # no shift: the interval covers 0
    with pytest.raises(ValueError, match="non-empty"):
        sc.paired_bootstrap([], [])


@pytest.mark.parametrize("args, message", [(["--caps", "0"], "each cap must be an integer >= 1"),
                                           (["--trials", "0"], "--trials 0"),
                                           (["--seconds", "nan"], "seconds > 0")])
def test_bad_arguments_are_named(sc, args, message, capsys):
    with pytest.raises(SystemExit) as e:
        sc.main([str(ROOT / "data" / "policies" / "PLS" / "seed0"), *args])
    assert e.value.code == 2 and message in capsys.readouterr().err


def test_not_a_policy_folder_is_named(sc, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        sc.main([str(tmp_path)])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "not policy folders (each needs params.npz" in err and str(tmp_path) in err


def test_main_path_caps_the_solver_and_pairs_the_trials(sc, tmp_path, capsys):
    out, md = tmp_path / "cap.json", tmp_path / "cap.md"
    policy = ROOT / "data" / "policies" / "PLS" / "seed0"
    assert sc.main([str(policy), "--caps", "1", "--trials", "3", "--batch", "3", "--seconds", "0.1",
                    "--json", str(out), "--markdown", str(md)]) == 0
    res = json.loads(out.read_text())
    base, capped = res["runs"]
    assert (base["cap"], base["iterations"], capped["cap"], capped["iterations"]) == (None, 6, 1, 1)
    for name in ("push_dr", "push_nodr"):
        assert len(base[name]["success"]) == 3 and base[name]["force"] == capped[name]["force"]
        assert all(50.0 <= f <= 300.0 for f in base[name]["force"])
    for r in (base, capped):
        assert set(r["timing"]) == {"push_dr", "push_nodr", "tracking"}
        # the C engine ran every protocol, and the timer saw it
        assert all(t["c_cpu_s"] > 0 and t["wall_s"] >= t["c_cpu_s"] for t in r["timing"].values())
        assert [t["speed_mps"] for t in r["tracking"]] == pytest.approx([0.5, 0.8, 1.0])
    (v,) = res["verdicts"]
    assert v["cap"] == 1 and v["push_dr"]["verdict"] in ("changes", "no measurable change")
    assert [b["force_bin"] for b in v["push_dr"]["bins"]] == ["<100", "<150", "<200", "<250", "<300"]
    assert v["tracking_error"]["ci"][0] <= v["tracking_error"]["diff"] <= v["tracking_error"]["ci"][1]
    text = md.read_text()
    assert text == capsys.readouterr().out
    assert "| PLS/seed0 | 1 |" in text and "| PLS/seed0 | model (6) |" in text
    assert set(res["interleaved_c_ms"]) == {"None", "1"} and all(t > 0 for t in res["interleaved_c_ms"].values())
    assert "| CPU ms per control step (ratio to the model's) | " in text


def test_interleaved_timing_runs_every_cap_on_the_same_inputs(sc):
    t = sc.interleaved_timing([1, 2], n=4, steps=7)
    assert list(t) == [None, 1, 2] and all(v > 0 for v in t.values())
