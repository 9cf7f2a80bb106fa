"""Safe by default: hardware readiness is decided by a walking check of the exported params, a resume
cannot drift from its saved configs or lose rows, every policy-folder file is written atomically, and a
corrupt or mismatched file is an error that names it."""
import dataclasses
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest
from test_ppo import ReachEnv

from vs_paper import checkpoint, export, many, metrics, resume, train
from vs_paper.env import EnvConfig
from vs_paper.config import TrainConfig
from vs_paper.resume import ConfigMismatchError

ROOT = Path(__file__).resolve().parent.parent
POLICIES = ROOT / "data" / "policies"
TOY = TrainConfig(num_envs=4, unroll_length=4, num_iterations=3, num_minibatches=2, hidden=8, n_blocks=1,
                  checkpoint_every=100)


def _copy(tmp_path, name="PLS_blind", seed=0):
    dst = tmp_path / f"{name}_seed{seed}"
    shutil.copytree(POLICIES / name / f"seed{seed}", dst)
    return dst


# ---- 1. hardware readiness -------------------------------------------------------------------------
def test_blind_policy_is_ready_only_with_a_passing_check_of_these_params(tmp_path, monkeypatch):
    d = _copy(tmp_path)
    assert export.export_policy(d, tmp_path / "ok", walking_check="require")["hardware_ready"] is True
    # no check: not ready, and the export says how to get one
    (d / "walking_check.json").unlink()
    cfg = export.export_policy(d, tmp_path / "none", walking_check="require")
    assert cfg["hardware_ready"] is False and cfg["walking_check"] is None
    assert any("not shown to walk" in r and "walking_check.json missing" in r and "scripts/walking_check.py" in r
               for r in cfg["hardware_not_ready_because"])
    # a passing check of other params (a resumed or copied-over policy) does not count
    chk = json.loads((POLICIES / "PLS_blind" / "seed0" / "walking_check.json").read_text())
    checkpoint.write_json(d / "walking_check.json", {**chk, "params_sha256": "0" * 64})
    cfg = export.export_policy(d, tmp_path / "stale", walking_check="require")
    assert cfg["hardware_ready"] is False
    assert any("is not a check of the params.npz" in r and "sha256 differs" in r for r in cfg["hardware_not_ready_because"])
    # nor one of these params run with another env config
    checkpoint.write_json(d / "walking_check.json", chk)
    env_cfg = json.loads((d / "env_config.json").read_text())
    checkpoint.write_json(d / "env_config.json", {**env_cfg, "episode_length": env_cfg["episode_length"] + 1})
    assert not export.export_policy(d, tmp_path / "env", walking_check="require")["hardware_ready"]


def test_export_runs_the_walking_check_itself_and_an_untrained_policy_is_not_ready(tmp_path, monkeypatch):
    """What an export of a 1-iteration blind policy now does: it runs the check (here a stand-in with the
    result the real check gave such a policy: 0.001 m/s against 0.5), stores it with the sha256 of the
    files, and says not ready."""
    from vs_paper import evaluate

    d = _copy(tmp_path)
    (d / "walking_check.json").unlink()
    calls = []
    result = {"mode": "PLS", "vx_mean": 0.001, "vel_error": 0.499, "vx_abs_error": 0.499, "speed_error": 0.49,
              "fell": False, "passes": False}
    monkeypatch.setattr(evaluate, "walking_check", lambda *a, **k: calls.append(a) or dict(result))
    cfg = export.export_policy(d, tmp_path / "exp")
    assert len(calls) == 1 and cfg["hardware_ready"] is False
    assert any("fails the 0.5 m/s walking check" in r and "0.499 m/s" in r for r in cfg["hardware_not_ready_because"])
    stored = json.loads((d / "walking_check.json").read_text())
    assert stored == {**result, **checkpoint.policy_fingerprint(d)} == cfg["walking_check"]
    export.export_policy(d, tmp_path / "again")  # the stored check matches: not run again
    assert len(calls) == 1


def test_every_committed_walking_check_is_of_the_committed_files():
    """The committed checks name the sha256 of the params and env config they checked, and match them."""
    dirs = sorted(POLICIES.glob("*/seed*"))
    assert len(dirs) == 21
    for d in dirs:
        chk, why = checkpoint.read_walking_check(d)
        assert chk is not None, why
        assert chk["passes"], d


def test_walking_check_script_exits_non_zero_on_a_fail_and_has_help(tmp_path, monkeypatch, capsys):
    r = subprocess.run([sys.executable, "scripts/walking_check.py", "--help"], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and "usage:" in r.stdout and "Exit status" in r.stdout
    import runpy

    from vs_paper import evaluate

    script = runpy.run_path(str(ROOT / "scripts" / "walking_check.py"))
    with pytest.raises(SystemExit) as e:
        script["main"]([str(tmp_path)])
    assert e.value.code == 2 and "not policy folders" in capsys.readouterr().err
    d = _copy(tmp_path)
    for passes, rc in ((False, 1), (True, 0)):
        monkeypatch.setattr(evaluate, "walking_check", lambda *a, passes=passes, **k: {
            "mode": "PLS", "vx_mean": 0.3, "vel_error": 0.2 if not passes else 0.01, "vx_abs_error": 0.2,
            "speed_error": 0.2, "fell": False, "passes": passes})
        assert script["main"]([str(d)]) == rc
        assert json.loads((d / "walking_check.json").read_text())["params_sha256"] == checkpoint.file_sha256(d / "params.npz")
    assert "FAIL: 1 of 1 do not walk" in capsys.readouterr().err


# ---- 2. resume keeps the saved configs ----------------------------------------------------------
def test_resume_with_a_contradicting_config_is_an_error_naming_the_field(tmp_path):
    env = ReachEnv()
    train.train("toy", None, TOY, out_dir=tmp_path, progress=False, env=env)
    saved = {n: (tmp_path / n).read_bytes() for n in ("env_config.json", "train_config.json", "metrics.csv")}
    for change, field in [({"num_envs": 8}, "num_envs"), ({"learning_rate": 3e-4}, "learning_rate")]:
        with pytest.raises(ConfigMismatchError, match=rf"{field} is .* in train_config.json, .* now.*--set {field}="):
            train.train("toy", None, dataclasses.replace(TOY, num_iterations=5, **change), out_dir=tmp_path,
                        resume=True, progress=False, env=env)
    with pytest.raises(ConfigMismatchError, match=r"blind is False in env_config.json, True now"):
        train.train("toy", EnvConfig(blind=True), dataclasses.replace(TOY, num_iterations=5), out_dir=tmp_path,
                    resume=True, progress=False, env=env)
    assert {n: (tmp_path / n).read_bytes() for n in saved} == saved  # refused before anything was written
    # how long a run goes may change (gpu.sh passes its own --iterations each time): not recorded
    r = train.train("toy", None, dataclasses.replace(TOY, num_iterations=4, time_budget_s=600.0), out_dir=tmp_path,
                    resume=True, progress=False, env=env)
    assert r.iterations == 4 and "resume_overrides" not in checkpoint.read_meta(tmp_path)
    assert json.loads((tmp_path / "train_config.json").read_text())["num_iterations"] == 4
    # a named override changes it on purpose, and meta.json keeps every one
    r = train.train("toy", None, dataclasses.replace(TOY, num_iterations=5, learning_rate=3e-4), out_dir=tmp_path,
                    resume=True, progress=False, env=env, override=["learning_rate"])
    assert r.iterations == 5 and json.loads((tmp_path / "train_config.json").read_text())["learning_rate"] == 3e-4
    assert checkpoint.read_meta(tmp_path)["resume_overrides"] == [
        {"at_iteration": 4, "field": "learning_rate", "saved": 1e-4, "now": 3e-4}]
    r = train.train("toy", None, dataclasses.replace(TOY, num_iterations=6, learning_rate=3e-4), out_dir=tmp_path,
                    resume=True, progress=False, env=env)  # the override is the run's config now
    assert r.iterations == 6 and len(checkpoint.read_meta(tmp_path)["resume_overrides"]) == 1
    with pytest.raises(ConfigMismatchError, match=r"override \['lerning_rate'\]: not config fields"):
        train.train("toy", None, TOY, out_dir=tmp_path, resume=True, progress=False, env=env, override=["lerning_rate"])


def test_a_resume_with_another_batch_size_continues_the_env_step_count(tmp_path):
    """env_steps counts what was done: a resume with twice the envs adds its iterations at the new batch
    size to the recorded count (metrics.csv, meta.json, the result), it does not rescale the history."""
    env = ReachEnv()
    train.train("toy", None, TOY, out_dir=tmp_path, progress=False, env=env)  # 3 iterations x 16 steps
    r = train.train("toy", None, dataclasses.replace(TOY, num_iterations=5, num_envs=8), out_dir=tmp_path,
                    resume=True, progress=False, env=env, override=["num_envs"])
    assert r.env_steps == 3 * 16 + 2 * 32 == checkpoint.read_meta(tmp_path)["env_steps"]
    assert [row["env_steps"] for row in metrics.read_metrics(tmp_path)] == [16, 32, 48, 80, 112]
    r = train.train("toy", None, dataclasses.replace(TOY, num_iterations=6, num_envs=8), out_dir=tmp_path,
                    resume=True, progress=False, env=env)  # the override is the run's config now
    assert r.env_steps == 144 and metrics.read_metrics(tmp_path)[-1]["env_steps"] == 144


def test_cli_resume_keeps_saved_configs_and_refuses_contradicting_flags(tmp_path, capsys):
    """`--resume` without `--blind` keeps the saved blind=True; `--num-envs 16` against the saved 4096 is an
    error naming num_envs and the --set that would change it; nothing in the folder changes."""
    d = _copy(tmp_path)
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    with pytest.raises(SystemExit) as e:
        train.main(["--mode", "PLS", "--out", str(d), "--resume", "--iterations", "1031", "--num-envs", "16"])
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert "num_envs is 4096 in train_config.json, 16 now" in err and "--set num_envs=16" in err
    assert "blind is" not in err  # not given: the saved value, no contradiction
    assert {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()} == before
    with pytest.raises(SystemExit):
        train.main(["--policies", "PLS_blind", "--out-root", str(tmp_path / "none"), "--resume", "--num-envs", "0"])
    assert "num_envs=0 (an integer >= 1)" in capsys.readouterr().err


def test_an_arm_resuming_a_committed_policy_may_change_its_arm_fields(tmp_path, monkeypatch):
    """scripts/stiffness_experiment.sh's quick phase resumes copies of committed policies under arms A and
    B: the arm's overrides are named on purpose, so they are allowed (and recorded), nothing else is."""
    arm = {"reward_params.kp_limit_units": "nm_per_rad", "clip_kp": False}
    shutil.copytree(POLICIES / "PLS" / "seed0", tmp_path / "B" / "PLS" / "seed0")
    seen = []
    real = many.start_state

    def check_only(out, *args):
        seen.append(args[-1])
        real(out, *args)
        raise StopIteration  # the check passed; no need to compile the program

    monkeypatch.setattr(many, "start_state", check_only)
    with pytest.raises(StopIteration):
        many.train_many(["PLS"], EnvConfig(), TrainConfig(num_iterations=1031), tmp_path, resume=True,
                         progress=False, arms={"B": arm})
    assert set(seen[0]) == set(arm)
    monkeypatch.setattr(many, "start_state", real)
    with pytest.raises(ConfigMismatchError, match=r"num_envs is 4096 in train_config.json, 8 now"):
        many.train_many(["PLS"], EnvConfig(), TrainConfig(num_envs=8, num_iterations=1031), tmp_path, resume=True,
                         progress=False, arms={"B": arm})


def test_cli_resume_base_takes_each_arms_fields_from_an_arm_that_does_not_override_them(tmp_path):
    import types

    from vs_paper.rewards import RewardParams

    saved_train = TrainConfig(learning_rate=3e-4)
    a_env = EnvConfig(reward_params=RewardParams(kp_limit_units="nm_per_rad"))
    for arm, env_cfg in (("control", EnvConfig()), ("A", a_env)):
        d = tmp_path / arm / "PLS" / "seed0"
        d.mkdir(parents=True)
        checkpoint.write_configs(d, env_cfg, saved_train)
    args = types.SimpleNamespace(mode=None, out=None, out_root=str(tmp_path), policies=["PLS"], seeds=[0], seed=None)
    arms = {"A": {"reward_params.kp_limit_units": "nm_per_rad"}, "control": {}}
    base = resume.resume_base(args, arms)
    assert base["train_config"] == saved_train  # --learning-rate not given: the saved 3e-4, not the default
    assert base["env_config"] == EnvConfig()  # the arm's field from the control arm's folder
    (tmp_path / "control" / "PLS" / "seed0" / "env_config.json").unlink()
    base = resume.resume_base(args, arms)  # only A's folder: its field stays (every arm with it sets it)
    assert base["env_config"].reward_params.kp_limit_units == "nm_per_rad"
    assert resume.resume_base(types.SimpleNamespace(**{**vars(args), "out_root": str(tmp_path / "none")}), arms) == {}


def test_the_report_does_not_show_a_check_of_other_params_as_this_policys(tmp_path):
    from vs_paper import policies

    assert all("walking check" not in " ".join(policies.policy_status(d)["reasons"])
               for d in sorted(POLICIES.glob("*/seed*")))
    d = _copy(tmp_path, "PLS_blind", 1)
    chk = json.loads((d / "walking_check.json").read_text())
    checkpoint.write_json(d / "walking_check.json", {**chk, "params_sha256": "0" * 64})
    assert "walking check of other params (rerun scripts/walking_check.py)" in policies.policy_status(d)["reasons"]
    # a check from before checks recorded their files is shown as it is (the export does not count it)
    checkpoint.write_json(d / "walking_check.json", {k: v for k, v in chk.items() if not k.endswith("sha256")})
    assert not any("walking check" in r for r in policies.policy_status(d)["reasons"])


def test_impossible_train_configs_are_refused_before_a_folder_exists(tmp_path, capsys):
    for args, msg in [(["--num-envs", "0"], "num_envs=0 (an integer >= 1)"),
                      (["--set", "gamma=1.5"], "gamma=1.5 (in (0, 1])"),
                      (["--num-envs", "3", "--unroll-length", "5"], "not divisible by num_minibatches=16"),
                      (["--set", "lr_min=0.1"], "lr_min=0.1 > lr_max=0.01")]:
        with pytest.raises(SystemExit):
            train.main(["--mode", "PLS", "--out", str(tmp_path / "run"), "--iterations", "1"] + args)
        assert msg in capsys.readouterr().err, args
        assert not (tmp_path / "run").exists()
    with pytest.raises(ValueError, match="num_envs=0"):
        TrainConfig(num_envs=0)


# ---- 3. atomic writes, SIGINT, nothing lost ---------------------------------------------------------
def test_every_policy_folder_file_is_written_through_a_rename(tmp_path, monkeypatch):
    """All files a run leaves are written to a temporary file first and renamed over the real one."""
    renamed = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda a, b: renamed.append(Path(b).relative_to(tmp_path)) or real(a, b))
    train.train("toy", None, dataclasses.replace(TOY, checkpoint_every=2), out_dir=tmp_path, progress=False,
                env=ReachEnv())
    written = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    assert written == {Path(n) for n in ("params.npz", "env_config.json", "train_config.json", "meta.json",
                                         "metrics.csv", "checkpoints/ckpt_000002.npz", "checkpoints/ckpt_000003.npz")}
    assert written <= set(renamed)
    assert renamed.count(Path("metrics.csv")) == 3  # one rename per iteration's row


class IntEnv(ReachEnv):
    """ReachEnv that sends SIGINT to this process (Ctrl-C) from inside the first step of its run."""

    def __init__(self):
        self.sent = False

    def step(self, s, a):
        def kill(n):
            if int(n) == 0 and not self.sent:
                self.sent = True
                os.kill(os.getpid(), signal.SIGINT)

        jax.debug.callback(kill, s.info["n"])
        return super().step(s, a)


def test_sigint_checkpoints_and_an_interrupted_resume_loses_nothing(tmp_path, monkeypatch):
    before = signal.getsignal(signal.SIGINT)
    cfg = dataclasses.replace(TOY, num_iterations=50)
    res = train.train("toy", None, cfg, out_dir=tmp_path, progress=False, env=IntEnv())
    assert res.iterations == 1 and (tmp_path / "checkpoints" / "ckpt_000001.npz").is_file()  # not a traceback
    assert signal.getsignal(signal.SIGINT) is before
    train.train("toy", None, dataclasses.replace(cfg, num_iterations=3), out_dir=tmp_path, resume=True,
                progress=False, env=ReachEnv())
    # a run cut off after its metrics but before its checkpoint: rows 4-5 past the checkpoint at 3
    for it in (4, 5):
        metrics.append_metrics(tmp_path, {**metrics.read_metrics(tmp_path)[-1], "iteration": it}, first=False)
    snapshot = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    # interrupted at its start: Ctrl-C lands while the resume drops rows 4-5 from metrics.csv
    real = os.replace

    def ctrl_c(a, b):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        train.train("toy", None, dataclasses.replace(cfg, num_iterations=6), out_dir=tmp_path, resume=True,
                    progress=False, env=ReachEnv())
    monkeypatch.setattr(os, "replace", real)
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == snapshot  # nothing lost or half-written
    # interrupted during its first iteration: checkpoints that one, keeps every row
    res = train.train("toy", None, dataclasses.replace(cfg, num_iterations=6), out_dir=tmp_path, resume=True,
                      progress=False, env=IntEnv())
    assert res.iterations == 4
    rows = metrics.read_metrics(tmp_path)
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4] and checkpoint.read_meta(tmp_path)["iterations"] == 4
    old = snapshot[tmp_path / "metrics.csv"].splitlines(keepends=True)
    assert (tmp_path / "metrics.csv").read_bytes().startswith(b"".join(old[:4]))  # rows 1-3 byte for byte
    res = train.train("toy", None, dataclasses.replace(cfg, num_iterations=6), out_dir=tmp_path, resume=True,
                      progress=False, env=ReachEnv())
    assert res.iterations == 6 and [r["iteration"] for r in metrics.read_metrics(tmp_path)] == [1, 2, 3, 4, 5, 6]
    assert not list(tmp_path.rglob("*.tmp"))


# ---- 5. corrupt and mismatched files --------------------------------------------------------------------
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
    yield "env_config.json", _edit(lambda c: c.update(blind="yes")), "blind: 'yes' is not a bool"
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
    src = _copy(tmp_path, "PLS_blind", 1)
    for i, (name, breaker, message) in enumerate(_mutations(rng)):
        d = tmp_path / f"case{i}"
        shutil.copytree(src, d)
        (d / name).write_bytes(breaker((d / name).read_bytes()))
        with pytest.raises(ValueError) as e:
            checkpoint.load_policy(d)
        assert str(d) in str(e.value) and message in str(e.value), (name, message, str(e.value))


def test_params_with_nan_are_refused(tmp_path):
    d = _copy(tmp_path, "PLS_blind", 1)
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
            export.DeployedPolicy(d)
        assert "deploy.json" in str(e.value) and str(d) in str(e.value) and message in str(e.value), \
            (message, str(e.value))
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "deploy_loop.py"), str(tmp_path / "case0"),
                        "--seconds", "0.1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "deploy.json: action.size 20 and stiffness_slice [12, 20] do not fit" in r.stderr
    assert "Traceback" not in r.stderr


# ---- 6. NaN in the stiffness mapping --------------------------------------------------------------
def test_nan_stiffness_is_an_error_in_the_numpy_loop():
    d = ROOT / "data" / "export" / "PLS_blind"
    a = np.zeros(16, np.float32)
    a[13] = np.nan
    with pytest.raises(FloatingPointError, match=r"non-finite stiffness components \[0.0, nan, 0.0, 0.0\]"):
        export.DeployedPolicy(d).gains_and_targets(a)
    a[13], a[2] = 0.0, np.nan
    with pytest.raises(FloatingPointError, match="joint-target components"):
        export.DeployedPolicy(d).gains_and_targets(a)
    q, kp, kd = export.DeployedPolicy(d).gains_and_targets(np.zeros(16, np.float32))
    assert np.isfinite(kp).all() and np.isfinite(kd).all()


# ---- 4. typed notebook parameters -----------------------------------------------------------------
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.py"))


def test_papermill_lists_every_declared_parameter_with_its_type(tmp_path):
    import jupytext
    import papermill

    from vs_paper import notebook_params

    assert len(NOTEBOOKS) == 6
    for nb in NOTEBOOKS:
        declared = notebook_params.declared_parameters(nb.stem)
        path = tmp_path / f"{nb.stem}.ipynb"
        jupytext.write(jupytext.read(nb), path)
        listed = papermill.inspect_notebook(str(path))
        assert list(listed) == list(declared) and len(declared) >= 2, nb.name
        for name, hint in declared.items():
            assert listed[name]["inferred_type_name"] == notebook_params._type_name(hint), (nb.name, name)


def test_every_notebook_hands_each_parameter_to_notebook_params():
    """So each one is checked before the notebook does any work. The notebooks call it as
    ``pipeline.notebook_params`` (their executed copies in figures/notebooks/ record that call)."""
    import ast

    from vs_paper import notebook_params, pipeline

    assert pipeline.notebook_params is notebook_params.notebook_params
    for nb in NOTEBOOKS:
        calls = [n for n in ast.walk(ast.parse(nb.read_text())) if isinstance(n, ast.Call)
                 and getattr(n.func, "attr", None) == "notebook_params"]
        assert len(calls) == 1, nb.name
        (call,) = calls
        assert call.func.value.id == "pipeline", nb.name
        passed = {"smoke"} | {k.arg for k in call.keywords}
        declared = set(notebook_params.declared_parameters(nb.stem))
        assert [a.id for a in call.args[1:]] == ["smoke"] and passed == declared, nb.name


@pytest.mark.parametrize("notebook, given, message", [
    ("03_push", {"modes": "PLS"}, "03_push parameter modes = 'PLS' (str): the notebook declares Optional[list[str]] "
                                  "(papermill -p passes a single value: give a list with -y"),
    ("03_push", {"n_trials": "abc"}, "03_push parameter n_trials = 'abc' (str): the notebook declares Optional[int]"),
    ("03_push", {"n_trials": 0}, "03_push parameter n_trials = 0: want an integer >= 1"),
    ("03_push", {"batch": 2.5}, "03_push parameter batch = 2.5 (float)"),
    ("02_tracking", {"modes": ["PLS", "PLX"]}, "02_tracking parameter modes: 'PLX' is not a known policy and has no folder"),
    ("02_tracking", {"modes": []}, "02_tracking parameter modes: empty"),
    ("02_tracking", {"seconds": -1.0}, "02_tracking parameter seconds = -1.0: want a number of seconds > 0"),
    ("05_sim2real_export", {"video": "yes"}, "05_sim2real_export parameter video = 'yes'"),
    ("01_train", {"mode": "PLX"}, "01_train parameter mode: 'PLX' is not a known mode"),
    ("01_train", {"seed": -1}, "01_train parameter seed = -1"),
    ("01_train", {"overrides": "lr=1"}, "01_train parameter overrides = 'lr=1' (str): the notebook declares dict"),
    ("06_report", {"smoke": "True"}, "06_report parameter smoke = 'True' (str): the notebook declares bool"),
])
def test_bad_notebook_parameters_are_errors_naming_them(notebook, given, message):
    from vs_paper import pipeline

    smoke = given.pop("smoke", False)
    with pytest.raises(ValueError) as e:
        pipeline.notebook_params(notebook, smoke, **given)
    assert message in str(e.value)


def test_good_notebook_parameters_pass_in_their_declared_types():
    from vs_paper import paper, pipeline

    p = pipeline.notebook_params("02_tracking", False, modes=["PLS", "PLS_blind"], seconds=2)
    assert p.modes == ("PLS", "PLS_blind") and p.seconds == 2.0 and isinstance(p.seconds, float)
    assert pipeline.notebook_params("03_push", True, modes=None).modes == paper.MODES


def test_a_string_for_a_list_stops_the_notebook_before_any_work(tmp_path):
    """`-p modes PLS` used to run 03_push on the modes 'P', 'L', 'S', print "no trained policy" and exit 0."""
    import jupytext

    src = tmp_path / "03.in.ipynb"
    jupytext.write(jupytext.read(ROOT / "notebooks" / "03_push.py"), src)
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_notebook.py"), "--cwd", str(ROOT), "-k", "python3",
                        str(src), str(tmp_path / "03.ipynb"), "-p", "smoke", "True", "-p", "modes", "PLS"],
                       capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode != 0
    assert "03_push parameter modes = 'PLS' (str)" in r.stdout + r.stderr
    assert "push trials" not in r.stderr  # stopped in its first code cell, before any trial


# ---- 7. progress on the console ---------------------------------------------------------------------
def test_jobs_report_done_over_total_on_stderr(capsys):
    from vs_paper import pipeline

    calls = [(pow, 2, k) for k in range(3)] + [(abs, -1)]
    assert pipeline._run_jobs(calls, workers=1, desc="push trials", weights=[16, 16, 16, 0], unit="trials") == \
        [1, 2, 4, 1]
    err = capsys.readouterr().err
    assert "push trials: 100% 48/48 trials [00:00 elapsed, 00:00 to go, 4/4 jobs]" in err


def test_run_notebook_shows_the_notebooks_stderr_and_no_kernel_warning(tmp_path):
    import nbformat

    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                           "language": "python"}})
    nb.cells = [nbformat.v4.new_code_cell("x = 1", metadata={"tags": ["parameters"]}),
                nbformat.v4.new_code_cell("import sys\nprint('trials 3/4', file=sys.stderr)\nprint('table', x)")]
    nbformat.write(nb, tmp_path / "in.ipynb")
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_notebook.py"), "-k", "python3",
                        str(tmp_path / "in.ipynb"), str(tmp_path / "out.ipynb"), "-p", "x", "2"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "trials 3/4" in r.stderr and "out.ipynb: ran in" in r.stderr
    assert "without encryption" not in r.stderr + r.stdout and "Executing:" not in r.stderr
    out = nbformat.read(tmp_path / "out.ipynb", as_version=4)
    assert any("table 2" in o.get("text", "") for o in out.cells[-1].outputs)  # the notebook keeps its outputs


def test_run_notebook_stopped_by_sigterm_stops_the_kernel_and_its_workers(tmp_path):
    """``timeout`` or a cancelled job sends SIGTERM: the kernel and the processes it started (the trials'
    workers) must not keep running after the runner is gone."""
    import nbformat
    import psutil

    pid_file = tmp_path / "worker.pid"
    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                           "language": "python"}})
    nb.cells = [nbformat.v4.new_code_cell(
        "import subprocess, sys, time\n"
        "w = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(300)'])\n"
        f"open({str(pid_file)!r}, 'w').write(str(w.pid))\n"
        "time.sleep(300)")]
    nbformat.write(nb, tmp_path / "in.ipynb")
    runner = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "run_notebook.py"), "-k", "python3",
                               str(tmp_path / "in.ipynb"), str(tmp_path / "out.ipynb")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(1200):
            if pid_file.exists() and pid_file.read_text():
                break
            time.sleep(0.1)
        worker = psutil.Process(int(pid_file.read_text()))
        kernel = worker.parent()
        runner.send_signal(signal.SIGTERM)
        _, err = runner.communicate(timeout=60)
        assert runner.returncode == 128 + signal.SIGTERM and "stopped by signal" in err
        gone, alive = psutil.wait_procs([worker, kernel], timeout=10)
        assert not alive, f"still running after the runner: {alive}"
    finally:
        runner.kill()
        if pid_file.exists() and pid_file.read_text() and psutil.pid_exists(int(pid_file.read_text())):
            psutil.Process(int(pid_file.read_text())).kill()  # a failed run leaves no sleeper behind


# ---- 8. the small items --------------------------------------------------------------------------
def test_readme_numbers_are_the_committed_files():
    text = " ".join((ROOT / "README.md").read_text().split())
    blind = json.loads((POLICIES / "PLS_blind" / "seed0" / "walking_check.json").read_text())
    assert f"mean {blind['vx_mean']:.3f} m/s for a 0.5 m/s command, no fall" in text and not blind["fell"]
    checks = {d: json.loads((d / "walking_check.json").read_text()) for d in sorted(POLICIES.glob("*/seed*"))}
    assert f"**All {len(checks)} pass the walking check**" in text and all(c["passes"] for c in checks.values())
    from vs_paper.evaluate import WALK_TOLERANCE

    margin = WALK_TOLERANCE - checks[POLICIES / "P20" / "seed0"]["vel_error"]
    assert f"P20 seed 0 by {margin * 1000:.0f} mm/s" in text
    assert f"with the {len(checks)} committed policies" in text


def test_make_help_lists_the_targets():
    r = subprocess.run(["make", "-s", "help"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    for target in ("make paper", "make test", "make lab", "make notebook-help"):
        assert target in r.stdout
