"""A stiffness grouping of one's own, defined only in a user's script, gets through the whole pipeline:
its policy's meta.json carries the mode's definition, so a fresh process (and the evaluation workers it
spawns) rebuilds the mode that it never registered."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vs_paper import stiffness
from vs_paper.go2 import JOINT_NAMES

ROOT = Path(__file__).resolve().parent.parent
FRONT = [j for j in JOINT_NAMES if j.startswith("F")]
REAR = [j for j in JOINT_NAMES if j.startswith("R")]


@pytest.fixture
def registry():
    """Modes a test registers are taken out again afterwards (the registry is per process)."""
    before = dict(stiffness._REGISTRY)
    yield
    for name in set(stiffness._REGISTRY) - set(before):
        del stiffness._REGISTRY[name], stiffness.MODES[name]


@pytest.mark.parametrize("name", ["P20", "P50", "PJS", "PLS", "IJS", "HJLS"])
def test_definition_round_trips_through_json(name):
    m = stiffness.get_mode(name)
    d = json.loads(json.dumps(stiffness.definition(m)))
    back = stiffness.from_definition(d)
    assert stiffness.definition(back) == d and back.action_size == m.action_size
    a = np.random.default_rng(0).normal(0, 1.5, m.action_size).astype(np.float32)
    for x, y in zip(stiffness.stiffness_from_action(back, a), stiffness.stiffness_from_action(m, a)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_bad_definitions_name_the_file_and_the_field(registry):
    d = stiffness.definition(stiffness.grouped("FRONT_REAR", {"front": FRONT, "rear": REAR}))
    where = "runs/x/meta.json"
    with pytest.raises(ValueError, match="runs/x/meta.json.*lacks \\['kp_range'\\]"):
        stiffness.from_definition({k: v for k, v in d.items() if k != "kp_range"}, where)
    with pytest.raises(ValueError, match="runs/x/meta.json.*2 group names, a 1-row membership"):
        stiffness.from_definition({**d, "membership": d["membership"][:1]}, where)
    with pytest.raises(ValueError, match="runs/x/meta.json.*a 0-row membership"):
        stiffness.from_definition({**d, "membership": [[1, 0], [0, 1, 1]]}, where)  # ragged
    twice = [[1] * 12, d["membership"][1]]  # the rear joints in both groups
    with pytest.raises(ValueError, match="exactly one group.*repeated"):
        stiffness.from_definition({**d, "membership": twice}, where)
    with pytest.raises(ValueError, match="kind 'spring'"):
        stiffness.from_definition({**d, "kind": "spring"}, where)
    # a mode of that name registered with another grouping: refused, not silently replaced
    stiffness.register(stiffness.grouped("FRONT_REAR", {"a": FRONT[:3] + REAR[:3], "b": FRONT[3:] + REAR[3:]}))
    with pytest.raises(ValueError, match="runs/x/meta.json.*differs from the registered mode"):
        stiffness.ensure_registered(d, where)
    with pytest.raises(ValueError, match="differs from the registered mode"):
        stiffness.ensure_registered({**stiffness.definition("PLS"), "p_gain": 30.0}, where)
    assert stiffness.ensure_registered(stiffness.definition("PLS")) is stiffness.get_mode("PLS")


_USER_SCRIPT = """
    import sys
    from vs_paper import stiffness
    from vs_paper.config import TrainConfig
    from vs_paper.env import EnvConfig
    from vs_paper.training.trainer import train

    front_rear = stiffness.register(stiffness.grouped("FRONT_REAR", {"front": FRONT, "rear": REAR}))
    cfg = TrainConfig(num_envs=4, unroll_length=4, num_iterations=1, num_epochs=1, num_minibatches=2,
                      checkpoint_every=1)
    train(front_rear, EnvConfig(), cfg, out_dir=sys.argv[1] + "/FRONT_REAR/seed0", progress=False)
"""

_FRESH_PROCESS = """
    import json, sys
    from pathlib import Path
    from vs_paper import pipeline, report, stiffness

    pol, out = Path(sys.argv[1]), Path(sys.argv[2])
    assert "FRONT_REAR" not in stiffness.MODES  # this process never registered it
    modes = ("FRONT_REAR",)
    pipeline.learning_curves(pol, out, modes)
    pipeline.tracking_and_cot(pol, out, modes, seconds=0.5)  # the smoke run's sizes: its compiled programs
    pipeline.cot_from_tracking(out)
    # three jobs (pushes with DR, without, the trace) on two spawned workers: each rebuilds the mode itself
    pipeline.push(pol, out, modes, n_trials=16, batch=16, trace_modes=modes, workers=2)
    pipeline.sim2real(pol, out, out / "export", modes, seconds=0.3, scenarios=("flat", "payload"), video=False)
    report.write_vs_paper(out / "vs_paper.md", out / "tables", pol)
    print(json.dumps(stiffness.definition("FRONT_REAR")))
"""


def _python(code: str, *args) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "JAX_PLATFORMS": "cpu", "MPLBACKEND": "Agg"}
    prelude = f"FRONT, REAR = {FRONT!r}, {REAR!r}\n"
    r = subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code), *map(str, args)], env=env,
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-5000:]
    return r


def test_a_grouping_of_ones_own_goes_through_the_pipeline(tmp_path):
    pol, out = tmp_path / "policies", tmp_path / "figures"
    _python(_USER_SCRIPT, pol)
    meta = json.loads((pol / "FRONT_REAR" / "seed0" / "meta.json").read_text())
    assert meta["mode"] == "FRONT_REAR" and meta["action_size"] == 14
    assert meta["mode_definition"]["group_names"] == ["front", "rear"]
    saved = meta["mode_definition"]

    r = _python(_FRESH_PROCESS, pol, out)
    assert json.loads(r.stdout.strip().splitlines()[-1]) == saved  # the definition it rebuilt
    assert "push trials and traces (2 processes)" in r.stderr  # the jobs ran in spawned workers
    tables = out / "tables"
    tr = pd.read_csv(tables / "tracking.csv")
    assert list(tr["mode"].unique()) == ["FRONT_REAR"] and tr["paper"].isna().all()
    ps = pd.read_csv(tables / "push_success.csv")
    assert list(ps["mode"].unique()) == ["FRONT_REAR"] and ps["paper"].isna().all() and (ps["n_trials"] <= 16).all()
    assert set(pd.read_csv(tables / "payload_stiffness.csv")["mode"]) == {"FRONT_REAR"}  # a variable mode
    for fig in ("learning_curves", "tracking_error", "cot", "push_boundary_polar", "stiffness_push",
                "payload_stiffness"):
        assert (out / f"{fig}.png").stat().st_size > 0, fig
    deployed = json.loads((out / "export" / "FRONT_REAR" / "deploy.json").read_text())
    assert deployed["action"]["stiffness"]["membership"] == saved["membership"]
    md = (out / "vs_paper.md").read_text()
    assert "| FRONT_REAR | 0.5 | — |" in md  # tracking and CoT rows: no paper number, no Δ
    assert "| FRONT_REAR | <300 | — |" in md
    assert "| FRONT_REAR/seed0 |" in md  # the policy table lists it
    assert "| FRONT_REAR | flat |" in md  # sim2sim


def test_old_meta_without_definition_loads_by_name(tmp_path):
    """The committed policies' meta.json names the mode only: they load from the registry, and a name that
    is not registered (and not defined) says so where the mode is used."""
    from vs_paper import checkpoint

    committed = ROOT / "data" / "policies" / "PLS" / "seed0"
    assert "mode_definition" not in checkpoint.read_meta(committed)
    params, _, _, meta = checkpoint.load_policy(committed)
    assert meta["mode"] == "PLS" and params["actor"]["out"]["w"].shape[1] == 16
    d = tmp_path / "X" / "seed0"
    d.mkdir(parents=True)
    for f in checkpoint.POLICY_FILES:
        (d / f).write_bytes((committed / f).read_bytes())
    (d / "meta.json").write_text(json.dumps({**meta, "mode": "NOT_REGISTERED"}))
    _, _, _, meta = checkpoint.load_policy(d)
    with pytest.raises(ValueError, match="unknown stiffness mode 'NOT_REGISTERED'"):
        stiffness.get_mode(meta["mode"])
