"""A resume keeps its saved configs: a contradicting flag is an error naming the field, arms change only their
fields, the step count goes on."""
import dataclasses
import json
import shutil
from pathlib import Path

import pytest
from test_ppo import ReachEnv

from vs_paper import checkpoint, metrics
from vs_paper.training import cli, trainer
from vs_paper.env import EnvConfig
from vs_paper.config import TrainConfig
from vs_paper.policy_settings import PolicySettings
from vs_paper.training.resume import ConfigMismatchError

ROOT = Path(__file__).resolve().parent.parent
POLICIES = ROOT / "data" / "policies"
TOY = TrainConfig(num_envs=4, unroll_length=4, num_iterations=3, num_minibatches=2, hidden=8, n_blocks=1,
                  checkpoint_every=100)


def _copy(tmp_path, name="PLS_blind", seed=0):
    dst = tmp_path / f"{name}_seed{seed}"
    shutil.copytree(POLICIES / name / f"seed{seed}", dst)
    return dst


def test_resume_with_a_contradicting_config_is_an_error_naming_the_field(tmp_path):
    env = ReachEnv()
    trainer.train("toy", None, TOY, out_dir=tmp_path, progress=False, env=env)
    saved = {n: (tmp_path / n).read_bytes() for n in ("env_config.json", "train_config.json", "metrics.csv")}
    for change, field in [({"num_envs": 8}, "num_envs"), ({"learning_rate": 3e-4}, "learning_rate")]:
        with pytest.raises(ConfigMismatchError, match=rf"{field} is .* in train_config.json, .* now.*--set {field}="):
            trainer.train("toy", None, dataclasses.replace(TOY, num_iterations=5, **change), out_dir=tmp_path,
                        resume=True, progress=False, env=env)
    assert {n: (tmp_path / n).read_bytes() for n in saved} == saved  # refused before anything was written
    # how long a run goes may change (gpu.sh passes its own --iterations each time): not recorded
    r = trainer.train("toy", None, dataclasses.replace(TOY, num_iterations=4, time_budget_s=600.0), out_dir=tmp_path,
                    resume=True, progress=False, env=env)
    assert r.iterations == 4 and "resume_overrides" not in checkpoint.read_meta(tmp_path)
    assert json.loads((tmp_path / "train_config.json").read_text())["num_iterations"] == 4
    # a named override changes it on purpose, and meta.json keeps every one
    r = trainer.train("toy", None, dataclasses.replace(TOY, num_iterations=5, learning_rate=3e-4), out_dir=tmp_path,
                    resume=True, progress=False, env=env, override=["learning_rate"])
    assert r.iterations == 5 and json.loads((tmp_path / "train_config.json").read_text())["learning_rate"] == 3e-4
    assert checkpoint.read_meta(tmp_path)["resume_overrides"] == [
        {"at_iteration": 4, "field": "learning_rate", "saved": 1e-4, "now": 3e-4}]
    r = trainer.train("toy", None, dataclasses.replace(TOY, num_iterations=6, learning_rate=3e-4), out_dir=tmp_path,
                    resume=True, progress=False, env=env)  # the override is the run's config now
    assert r.iterations == 6 and len(checkpoint.read_meta(tmp_path)["resume_overrides"]) == 1
    with pytest.raises(ConfigMismatchError, match=r"override \['lerning_rate'\]: not config fields"):
        trainer.train("toy", None, TOY, out_dir=tmp_path, resume=True, progress=False, env=env, override=["lerning_rate"])


def test_a_resume_with_another_batch_size_continues_the_env_step_count(tmp_path):
    """env_steps counts what was done: a resume with twice the envs adds its iterations at the new batch
    size to the recorded count (metrics.csv, meta.json, the result), it does not rescale the history."""
    env = ReachEnv()
    trainer.train("toy", None, TOY, out_dir=tmp_path, progress=False, env=env)  # 3 iterations x 16 steps
    r = trainer.train("toy", None, dataclasses.replace(TOY, num_iterations=5, num_envs=8), out_dir=tmp_path,
                    resume=True, progress=False, env=env, override=["num_envs"])
    assert r.env_steps == 3 * 16 + 2 * 32 == checkpoint.read_meta(tmp_path)["env_steps"]
    assert [row["env_steps"] for row in metrics.read_metrics(tmp_path)] == [16, 32, 48, 80, 112]
    r = trainer.train("toy", None, dataclasses.replace(TOY, num_iterations=6, num_envs=8), out_dir=tmp_path,
                    resume=True, progress=False, env=env)  # the override is the run's config now
    assert r.env_steps == 144 and metrics.read_metrics(tmp_path)[-1]["env_steps"] == 144


def test_cli_resume_keeps_saved_configs_and_refuses_contradicting_flags(tmp_path, capsys):
    """`--resume` without `--blind` keeps the saved blind=True; `--num-envs 16` against the saved 4096 is an
    error naming num_envs and the --set that would change it; nothing in the folder changes."""
    d = _copy(tmp_path)
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    with pytest.raises(SystemExit) as e:
        cli.main(["--mode", "PLS", "--out", str(d), "--resume", "--iterations", "1031", "--num-envs", "16"])
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert "num_envs is 4096 in train_config.json, 16 now" in err and "--set num_envs=16" in err
    assert "blind is" not in err  # not given: the saved value, no contradiction
    assert {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()} == before
    with pytest.raises(SystemExit):
        cli.main(["--policies", "PLS_blind", "--out-root", str(tmp_path / "none"), "--resume", "--num-envs", "0"])
    assert "num_envs=0 (an integer >= 1)" in capsys.readouterr().err


def test_a_resume_that_contradicts_the_policys_own_settings_names_the_setting(tmp_path, monkeypatch):
    """The committed PLS_blind (saved before policy.json: its settings are read from env_config.json) resumed
    as a sighted or unclipped policy is refused before anything is written; the same settings resume, and
    the folder then holds its policy.json."""
    d = _copy(tmp_path)
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    for own, msg in ((PolicySettings("PLS"), "blind is True in env_config.json, False now"),
                     (PolicySettings("PLS", blind=True, saturate_kp=False), "saturate_kp is True in env_config.json, False now")):
        with pytest.raises(ConfigMismatchError, match=msg):
            trainer.train(own, EnvConfig(), TrainConfig(num_iterations=1031), out_dir=d, resume=True, progress=False)
    assert {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()} == before

    class Stop(Exception):
        pass

    def stop(*args, **kwargs):
        raise Stop

    monkeypatch.setattr(trainer.loop, "drive", stop)  # the check passed and the start written: no need to compile
    with pytest.raises(Stop):
        trainer.train(PolicySettings("PLS", blind=True), EnvConfig(), TrainConfig(num_iterations=1031),
                      out_dir=d, resume=True, progress=False)
    assert checkpoint.read_settings(d) == PolicySettings("PLS", blind=True)
    assert json.loads((d / "policy.json").read_text())["blind"] is True


def test_an_arm_resuming_a_committed_policy_may_change_its_arm_fields(tmp_path, monkeypatch):
    """The continuation's job 1 (vs_paper.jobs continue) resumes copies of committed policies under arms A and
    B: the arm's overrides are named on purpose, so they are allowed (and recorded), nothing else is."""
    arm = {"reward_params.kp_limit_units": "nm_per_rad", "saturate_kp": False}
    shutil.copytree(POLICIES / "PLS" / "seed0", tmp_path / "B" / "PLS" / "seed0")
    seen = []
    real = trainer.start_state

    def check_only(out, *args):
        seen.append(args[-1])
        real(out, *args)
        raise StopIteration  # the check passed; no need to compile the program

    monkeypatch.setattr(trainer, "start_state", check_only)
    with pytest.raises(StopIteration):
        trainer.train_many(["PLS"], EnvConfig(), TrainConfig(num_iterations=1031), tmp_path, resume=True,
                         progress=False, arms={"B": arm})
    assert set(seen[0]) == set(arm)
    monkeypatch.setattr(trainer, "start_state", real)
    with pytest.raises(ConfigMismatchError, match=r"num_envs is 4096 in train_config.json, 8 now"):
        trainer.train_many(["PLS"], EnvConfig(), TrainConfig(num_envs=8, num_iterations=1031), tmp_path, resume=True,
                         progress=False, arms={"B": arm})


def test_cli_resume_base_takes_each_arms_fields_from_an_arm_that_does_not_override_them(tmp_path):
    from vs_paper import run_config
    saved_train = TrainConfig(learning_rate=3e-4)
    a_own = PolicySettings("PLS", kp_limit_units="nm_per_rad")
    for arm, own in (("control", PolicySettings("PLS")), ("A", a_own)):
        d = tmp_path / arm / "PLS" / "seed0"
        d.mkdir(parents=True)
        checkpoint.write_configs(d, EnvConfig(), saved_train)
        checkpoint.write_settings(d, own)
    arms = {"A": {"reward_params.kp_limit_units": "nm_per_rad"}, "control": {}}
    folders = run_config.run_folders(out_root=tmp_path, policies=["PLS"], seeds=[0], arms=arms)
    assert folders == {"A": [tmp_path / "A" / "PLS" / "seed0"], "control": [tmp_path / "control" / "PLS" / "seed0"]}
    base = run_config.saved_base(folders, arms, members=True)
    assert base["train_config"] == saved_train  # --learning-rate not given: the saved 3e-4, not the default
    assert base["policy"] == PolicySettings()  # the arm's field from the control arm's folder
    run = run_config.run_configs({"num_iterations": 7}, arms=arms, resume_from=folders, members=True)
    assert run.train_config.learning_rate == 3e-4 and run.train_config.num_iterations == 7
    assert run.arms["A"][2].kp_limit_units == "nm_per_rad" and run.arms["control"][2] == PolicySettings()
    (tmp_path / "control" / "PLS" / "seed0" / "env_config.json").unlink()
    base = run_config.saved_base(folders, arms, members=True)  # only A's folder: its field stays (every arm sets it)
    assert base["policy"].kp_limit_units == "nm_per_rad"
    assert run_config.saved_base(run_config.run_folders(out_root=tmp_path / "none", policies=["PLS"], arms=arms),
                                 arms, members=True) == {}
    with pytest.raises(ValueError, match="--arm A 'saturate_kp': write FIELD=VALUE"):
        run_config.assignments(["saturate_kp"], "--arm A")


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
            cli.main(["--mode", "PLS", "--out", str(tmp_path / "run"), "--iterations", "1"] + args)
        assert msg in capsys.readouterr().err, args
        assert not (tmp_path / "run").exists()
    with pytest.raises(ValueError, match="num_envs=0"):
        TrainConfig(num_envs=0)
