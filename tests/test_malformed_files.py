"""A corrupt or mismatched policy file, metrics file or deploy.json is an error naming the file (and the field
or line); NaN stiffness is an error."""
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import copy_policy

from vs_paper import checkpoint, deploy, metrics

ROOT = Path(__file__).resolve().parent.parent
POLICIES = ROOT / "data" / "policies"


def _mutations(rng):
    """(file, how to break it, what the error must say): a sample of malformed files for the loaders."""
    npz_cut = [int(f) for f in rng.uniform(0.05, 0.95, 3) * 100]
    yield "params.npz", lambda b: b[:len(b) * npz_cut[0] // 100], "not a readable .npz"
    yield "params.npz", lambda b: b[:len(b) * npz_cut[1] // 100], "not a readable .npz"
    yield "params.npz", lambda b: b"", "not a readable .npz"
    yield "params.npz", lambda b: bytes(rng.integers(0, 256, 4096, dtype=np.uint8)), "not a readable .npz"
    for name in ("env_config.json", "train_config.json", "meta.json"):
        yield name, lambda b: b[: len(b) // 2], "not valid JSON"
        yield name, lambda b: b"[1, 2]", "expected a JSON object"
        yield name, lambda b: b"\xff\xfe\x00", "not a text file"
    yield "env_config.json", _edit(lambda c: c.update(blind="yes")), "blind='yes': want true or false"
    yield "env_config.json", _edit(lambda c: c["domain_rand"].update(enabled=3)), "domain_rand: enabled: 3 is not a bool"
    yield "env_config.json", _edit(lambda c: c.update(contacts="some")), "contacts"
    yield "env_config.json", _edit(lambda c: c.update(push=5)), "push must be an object"
    yield "env_config.json", _edit(lambda c: c["reward_weights"].update(power="big")), "reward_weights"
    yield "train_config.json", _edit(lambda c: c.update(num_envs=0)), "num_envs=0 (an integer >= 1)"
    yield "train_config.json", _edit(lambda c: c.update(hidden="256")), "hidden: '256' is not a int"
    yield "train_config.json", _edit(lambda c: c.update(gamma=None)), "gamma: None is not a float"
    yield "meta.json", _edit(lambda c: c.pop("obs_size")), "missing ['obs_size']"
    yield "meta.json", _edit(lambda c: c.update(action_size="16")), "action_size = '16'"
    yield "meta.json", _edit(lambda c: c.update(action_size=15)), "action_size 15 but mode PLS has 16"
    yield "meta.json", _edit(lambda c: c.update(obs_size=50)), "has shape"


def _edit(fn):
    def apply(b):
        c = json.loads(b)
        fn(c)
        return json.dumps(c).encode()
    return apply


def test_fuzz_malformed_policy_files_give_errors_naming_the_file(tmp_path):
    rng = np.random.default_rng(28)
    src = copy_policy(tmp_path, "PLS_blind", 1)
    for i, (name, breaker, message) in enumerate(_mutations(rng)):
        d = tmp_path / f"case{i}"
        shutil.copytree(src, d)
        (d / name).write_bytes(breaker((d / name).read_bytes()))
        with pytest.raises(ValueError) as e:
            checkpoint.load_policy(d)
        assert str(d) in str(e.value) and message in str(e.value), (name, message, str(e.value))


@pytest.mark.parametrize("settings, message", [
    ({"mode": "PLS", "blind": "yes"}, "blind='yes': want true or false"),
    ({"mode": "PLS", "kp_limit_units": "N/m"}, "kp_limit_units='N/m'; valid choices"),
    ({"mode": "PLS", "clip": True}, "unknown policy settings ['clip']"),
    ({"blind": True}, "mode is None, not a mode's name"),
    ([1], "expected a JSON object"),
])
def test_a_malformed_policy_json_is_an_error_naming_it(tmp_path, settings, message):
    d = copy_policy(tmp_path, "PLS_blind", 1)
    (d / "policy.json").write_text(json.dumps(settings))
    with pytest.raises(ValueError) as e:
        checkpoint.load_policy(d)
    assert str(d / "policy.json") in str(e.value) and message in str(e.value), str(e.value)


def test_params_with_nan_are_refused(tmp_path):
    d = copy_policy(tmp_path, "PLS_blind", 1)
    arrays = checkpoint.read_npz(d / "params.npz")
    key = sorted(arrays)[0]
    arrays[key] = np.full_like(arrays[key], np.nan)
    np.savez(d / "params.npz", **arrays)
    with pytest.raises(ValueError, match=r"params.npz: non-finite values \(NaN/inf\) in \[" + re.escape(repr(key))):
        checkpoint.load_policy(d)


@pytest.mark.parametrize("text, message", [
    (b"", "empty (no header)"),
    (b"loss,wall_s\r\n1.0,2.0\r\n", "line 1 is not a metrics.csv header"),
    (b"iteration,loss\r\n1,0.5\r\n2,0.4\r\n3", "line 4 has 1 fields, the header 2"),
    (b"iteration,loss\r\n1,0.5\r\n2,abc\r\n", "line 3, column 'loss': 'abc' is not a number"),
    (b"iteration,loss\r\n2,0.5\r\n1,0.4\r\n", "line 3: iteration 1 after 2"),
])
def test_malformed_metrics_are_errors_naming_file_and_line(tmp_path, text, message):
    (tmp_path / "metrics.csv").write_bytes(text)
    for read in (metrics.read_metrics, lambda d: metrics.metrics_until(d, 10)):
        with pytest.raises(ValueError, match="metrics.csv: " + message.replace("(", r"\(").replace(")", r"\)")):
            read(tmp_path)
    assert (tmp_path / "metrics.csv").read_bytes() == text


def test_fuzz_deploy_json_against_the_onnx_is_checked_before_any_tick(tmp_path):
    """A deploy.json whose layout does not fit the network (or itself) is refused, naming the file and the
    entry, by the one reader (vs_paper.deploy.DeployedPolicy, which sim2sim, vs_paper.robot and
    examples/deploy_loop.py use), before any control tick; the example's CLI says so without a traceback."""
    src = tmp_path / "src"
    shutil.copytree(ROOT / "data" / "export" / "PLS_blind", src)
    cases = [
        (lambda c: c["action"].update(size=20, stiffness_slice=[12, 20]), "action.size"),
        (lambda c: c["action"].update(stiffness_slice=[12, 14]), "stiffness_slice [12, 14]"),
        (lambda c: c["action"].update(target_slice=[0, 10]), "target_slice"),
        (lambda c: c["action"]["stiffness"]["membership"].pop(), "stiffness_slice"),
        (lambda c: c["observation"].update(size=50), "observation.size"),
        (lambda c: c["observation"]["layout"][1].update(start=4), "observation.layout"),
        (lambda c: c["action"].pop("stiffness"), "stiffness"),
    ]
    for i, (fn, message) in enumerate(cases):
        d = tmp_path / f"case{i}"
        shutil.copytree(src, d)
        cfg = json.loads((d / "deploy.json").read_text())
        fn(cfg)
        (d / "deploy.json").write_text(json.dumps(cfg))
        with pytest.raises(ValueError) as e:
            deploy.DeployedPolicy(d)
        assert "deploy.json" in str(e.value) and str(d) in str(e.value) and message in str(e.value), \
            (message, str(e.value))
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "deploy_loop.py"), str(tmp_path / "case0"),
                        "--seconds", "0.1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "deploy.json: action.size 20 and stiffness_slice [12, 20] do not fit" in r.stderr
    assert "Traceback" not in r.stderr


def test_nan_stiffness_is_an_error_in_the_numpy_loop():
    d = ROOT / "data" / "export" / "PLS_blind"
    a = np.zeros(16, np.float32)
    a[13] = np.nan
    with pytest.raises(FloatingPointError, match=r"non-finite stiffness components \[0.0, nan, 0.0, 0.0\]"):
        deploy.DeployedPolicy(d).gains_and_targets(a)
    a[13], a[2] = 0.0, np.nan
    with pytest.raises(FloatingPointError, match="joint-target components"):
        deploy.DeployedPolicy(d).gains_and_targets(a)
    q, kp, kd = deploy.DeployedPolicy(d).gains_and_targets(np.zeros(16, np.float32))
    assert np.isfinite(kp).all() and np.isfinite(kd).all()
