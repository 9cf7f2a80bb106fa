"""Issue 45: standing, slow walking and changing commands. The slow-command protocol counting falls."""
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vs_paper import evaluate, observation, ppo

ROOT = Path(__file__).resolve().parent.parent


# ---- the protocol ------------------------------------------------------------------------------------------
def _falls_when_sent_forward():
    """A PLS actor that stands at a zero command and crumples (every joint target at -1) once vx > 0: the
    command's vx passes through one hidden unit to every target output."""
    p = ppo.init_params(jax.random.PRNGKey(0), 52, 63, 16, actor_out_scale=0.0)
    a = jax.tree.map(jnp.zeros_like, p["actor"])
    vx = observation.slices(16)["command"].start
    a["inp"]["w"] = a["inp"]["w"].at[vx, 0].set(10.0)
    a["out"]["w"] = a["out"]["w"].at[0, :12].set(-5.0)
    return {**p, "actor": a}


@pytest.fixture(scope="module")
def forward_faller():
    return evaluate.slow_commands("PLS", _falls_when_sent_forward(), segment_s=1.0)


def test_the_protocol_counts_falls_and_when_the_command_changed(forward_faller):
    rows = {r["name"]: r for r in forward_faller}
    assert len(rows) == len(evaluate.slow_schedules()) == 1 + 7 * 8 + 4 + 6
    assert not rows["stand"]["fell"] and np.isnan(rows["stand"]["fall_time_s"])
    assert not any(r["fell"] for r in forward_faller if r["kind"] == "turn" or "sideways" in r["name"])
    assert not rows["walk 0.3 m/s at 90 deg"]["fell"]  # vx = 0 exactly: sideways
    assert rows["walk 0.05 m/s at 0 deg"]["fell"] and rows["walk 0.05 m/s at 0 deg"]["fall_time_s"] < 1.0
    # changes: the fall comes in the segment (1 s each here) where vx first turns positive, with its command
    for name, seg, cmd in (("0.5-0 m/s forward", 0, 0.5), ("0-0.1-0.2-0.3-0.1 m/s forward", 1, 0.1),
                           ("0-0.5 m/s forward", 3, 0.5)):
        r = rows[name]
        assert r["fell"] and seg <= r["fall_time_s"] < seg + 1, r
        assert r["fall_command"] == [cmd, 0.0, 0.0]
    s = evaluate.slow_summary(forward_faller)
    assert s["falls"] == sum(r["fell"] for r in forward_faller) and not s["passes"] and not s["standing_fell"]
    assert s["falls_by_kind"]["stand"] == 0 and s["falls_by_kind"]["change"] == 3
    assert s["safe_speed_mps"] is None and s["safe_yaw_rate"] == 0.1  # it fell at 0.5 m/s: no band


def test_the_safe_band_is_the_slowest_speed_above_every_fall():
    runs = [{"kind": "walk", "speed_mps": v, "yaw_rate": 0.0, "fell": v in (0.1, 0.15), "name": f"walk {v}"}
            for v in evaluate.SLOW_SPEEDS]
    runs += [{"kind": "turn", "speed_mps": 0.0, "yaw_rate": w, "fell": w == -0.1, "name": f"turn {w}"}
             for w in (0.1, -0.1, 0.3, -0.3)]
    s = evaluate.slow_summary(runs)
    assert (s["safe_speed_mps"], s["safe_yaw_rate"], s["falls"]) == (0.2, 0.3, 3)
