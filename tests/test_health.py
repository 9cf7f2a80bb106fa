"""Training health (vs_paper.health): a diverging run is flagged with its numbers, healthy ones are not,
and of the 21 committed runs exactly P20 seed 0 fails."""
import math

import numpy as np
import pytest

from vs_paper import health
from vs_paper.health import HealthConfig, judge_policies, summarize

A = 12  # action dims of a fixed-stiffness policy


def _history(n=300, entropy=lambda t: 8.7 - 4.0 * t, length=620.0, vel_error=0.18, clipped=0.02):
    """``n`` metrics rows; ``entropy(t)`` [nats] over training progress t in [0, 1]."""
    return [{"iteration": float(i + 1), "entropy": entropy(i / (n - 1)), "episode_length": length,
             "vel_error": vel_error, "floored_reward_frac": clipped} for i in range(n)]


def _noise(h):
    return math.exp(h / A - 0.5 - 0.5 * math.log(2 * math.pi))


def test_summary_takes_the_action_std_from_the_entropy_and_the_final_window():
    rows = _history(entropy=lambda t: 8.7 if t < 0.5 else 4.0)
    s = summarize(rows, A, HealthConfig(window=50))
    assert s.iterations == 300 and s.episode_length == 620.0 and s.vel_error == pytest.approx(0.18)
    assert s.entropy_start == pytest.approx(8.7) and s.entropy_end == pytest.approx(4.0)
    assert s.noise_start == pytest.approx(_noise(8.7)) and s.noise_end == pytest.approx(_noise(4.0))
    assert s.noise_start == pytest.approx(0.5, abs=0.01)  # H = 8.7 nats over 12 dims is std 0.5
    assert math.isnan(summarize(rows, None).noise_end)  # no action size: no noise, no trend criterion


def test_a_diverging_run_fails_with_its_numbers_and_its_healthy_siblings_pass():
    runs = {("P20", 0): summarize(_history(entropy=lambda t: 8.7 + 4.9 * t, length=200.0, vel_error=0.48,
                                           clipped=0.47), A),
            ("P20", 1): summarize(_history(), A),
            ("P20", 2): summarize(_history(length=600.0, vel_error=0.17), A)}
    v = judge_policies(runs)
    assert v[("P20", 1)].status == v[("P20", 2)].status == "converged" and not v[("P20", 1)].reasons
    bad = v[("P20", 0)]
    assert bad.failed and bad.siblings == (1, 2) and len(bad.reasons) == 3
    length, err, noise = bad.reasons
    assert "200 control steps" in length and "0.33 × its siblings' median 610" in length
    assert "0.480 m/s" in err and "2.74 ×" in err
    assert "action noise grew back" in noise and "1.41 × its lowest" in noise and "9.10 → 13.20 nats" in noise


@pytest.mark.parametrize("run, reason", [
    (dict(length=280.0), "episode length"),  # 0.45 × the siblings: falls
    (dict(vel_error=0.30), "velocity error"),  # 1.67 × the siblings
    (dict(entropy=lambda t: 8.7 - 4.0 * t if t < 0.5 else 6.7 + 6.0 * (t - 0.5)), "noise grew back"),  # late
])
def test_each_criterion_alone_fails_a_run(run, reason):
    runs = {("PLS", 0): summarize(_history(**run), A), ("PLS", 1): summarize(_history(), A),
            ("PLS", 2): summarize(_history(), A)}
    v = judge_policies(runs)[("PLS", 0)]
    assert v.failed and len(v.reasons) == 1 and reason in v.reasons[0], v.reasons


def test_a_run_a_little_worse_than_its_siblings_still_converged():
    """The worst of three is not failed: 0.8 × the episode length, 1.3 × the error, a few % noise regrowth."""
    runs = {("PLS", 0): summarize(_history(length=500.0, vel_error=0.234,
                                           entropy=lambda t: 8.7 - 4.0 * t if t < 0.8 else 5.5 + 0.8 * (t - 0.8) / 0.2), A),
            ("PLS", 1): summarize(_history(), A), ("PLS", 2): summarize(_history(), A)}
    v = judge_policies(runs)[("PLS", 0)]
    assert v.status == "converged", v.reasons
    assert 1.0 < v.run.noise_end / v.run.noise_min < 1.10


def test_without_siblings_only_the_trend_decides_and_short_or_missing_runs_are_not_judged():
    grows = summarize(_history(entropy=lambda t: 8.7 + 3.0 * t, length=100.0), A)
    v = judge_policies({("HJLS", 0): grows, ("IJS", 0): summarize(_history(n=3), A), ("PJS", 0): "no metrics.csv"})
    assert v[("HJLS", 0)].failed and len(v[("HJLS", 0)].reasons) == 1  # no sibling: length not compared
    assert v[("IJS", 0)].status == "not judged" and "only 3 iterations" in v[("IJS", 0)].reasons[0]
    assert v[("PJS", 0)].status == "not judged" and v[("PJS", 0)].reasons == ("no metrics.csv",)


def test_the_committed_p20_seed0_fails_and_the_other_20_runs_converged():
    v = health.training_health()
    assert len(v) == 21
    assert sorted(k for k, x in v.items() if x.failed) == [("P20", 0)]
    assert all(x.status == "converged" for k, x in v.items() if k != ("P20", 0))
    p = v[("P20", 0)]
    assert len(p.reasons) == 3 and p.siblings == (1, 2)
    assert p.run.episode_length < 250 and p.run.vel_error > 0.4 and p.run.noise_end / p.run.noise_min > 1.4
    assert health.failed_runs() == frozenset({("P20", 0)})


def test_cli_prints_every_run_and_the_count(capsys):
    assert health.main([]) == 0
    out = capsys.readouterr().out
    assert "P20/seed0        failed" in out and "21 runs under" in out and ": 1 failed" in out
    assert health.main(["--json"]) == 2


def test_window_means_ignore_missing_cells():
    m = health._window_means(np.array([1.0, np.nan, 3.0, 5.0]), 2)
    assert list(m) == [1.0, 3.0, 4.0]
