"""Configs: one way to build them (notebook, CLI, scripts), checked choices, documented fields; one list of
modes; smoke settings in one place."""
import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import pytest

from vs_paper import config, notebook_params, outputs, paper, randomization, rewards, run_config, stiffness
from vs_paper.env import EnvConfig
from vs_paper.config import SMOKE, TrainConfig
from vs_paper.run_config import configs_from
from vs_paper.policies import policy_spec
from vs_paper.policy_settings import OVERRIDE_NAMES, PolicySettings
from vs_paper.training import cli
from vs_paper.training.iteration import TrainResult

ROOT = Path(__file__).resolve().parent.parent


def test_configs_from_sets_train_env_and_nested_fields():
    env, tc, own = configs_from({"num_envs": 64, "learning_rate": 1, "blind": True, "domain_rand.enabled": False,
                                 "push.force": [10, 20], "reward_weights.power": -1e-3,
                                 "reward_params.kp_limit_units": "nm_per_rad"})
    assert tc == dataclasses.replace(TrainConfig(), num_envs=64, learning_rate=1.0)
    assert isinstance(tc.learning_rate, float)  # an int for a float field becomes a float (JSON "1.0")
    # a policy's own settings go to the run's policy defaults, not into the shared env config
    assert own == PolicySettings(blind=True, kp_limit_units="nm_per_rad") and not hasattr(env, "blind")
    assert env.reward_params == EnvConfig().reward_params
    assert env.domain_rand == randomization.off() and env.push.force == (10.0, 20.0)
    assert env.reward_weights["power"] == -1e-3
    assert {k: v for k, v in env.reward_weights.items() if k != "power"} == \
        {k: v for k, v in EnvConfig().reward_weights.items() if k != "power"}


def test_num_timesteps_sets_iterations_from_the_final_sizes():
    _, tc, _ = configs_from({"num_timesteps": 100_000_000})
    assert tc.num_iterations == 100_000_000 // (4096 * 48) == 508
    _, tc, _ = configs_from({"num_timesteps": 10, "num_envs": 2}, {"unroll_length": 5})
    assert tc.num_iterations == 1 and tc.unroll_length == 5


def test_later_layers_win_and_none_keeps_the_earlier_value():
    _, tc, _ = configs_from(SMOKE, {"num_envs": None, "num_timesteps": None, "seed": 3})
    assert (tc.num_envs, tc.num_iterations, tc.seed) == (16, 3, 3)
    _, tc, _ = configs_from(SMOKE, {"num_timesteps": 16 * 8 * 7})  # replaces the smoke iteration count
    assert tc.num_iterations == 7 and tc.num_envs == 16


def test_unknown_fields_and_bad_types_are_clear_errors():
    with pytest.raises(ValueError, match=r"unknown config fields \['num_env'\]"):
        configs_from({"num_env": 3})
    with pytest.raises(ValueError, match="'domain_rand.wind' is not a DomainRandConfig field"):
        configs_from({"domain_rand.wind": 3})
    with pytest.raises(TypeError, match="TrainConfig.num_envs: 'many' is not a int"):
        configs_from({"num_envs": "many"})
    with pytest.raises(TypeError, match="PolicySettings.blind"):
        configs_from({"blind": 1})
    with pytest.raises(TypeError, match="PolicySettings.kp_limit_units: 'N/m' is not one of"):
        configs_from({"reward_params.kp_limit_units": "N/m"})
    with pytest.raises(TypeError, match="EnvConfig.contacts: 'some' is not one of"):
        configs_from({"contacts": "some"})
    with pytest.raises(ValueError, match="has no key 'powr'"):
        configs_from({"reward_weights.powr": 1.0})


def test_every_field_is_reachable():
    names = run_config.override_names()
    assert {f.name for f in dataclasses.fields(TrainConfig)} <= set(names)
    assert {"blind", "saturate_kp", "reward_params.kp_limit_units", "contacts", "domain_rand.noise_lin_vel",
            "push.kick_vel", "reward_params.hip_gate"} <= set(names)
    for n in names:  # each one can be set to its own current value
        if n == "num_timesteps":
            continue
        value = (getattr(PolicySettings(), OVERRIDE_NAMES[n]) if n in OVERRIDE_NAMES else
                 _get(EnvConfig(), n) if config.has_field(EnvConfig, n) else _get(TrainConfig(), n))
        assert configs_from({n: value}) == (EnvConfig(), TrainConfig(), PolicySettings()), n


def _get(cfg, path):
    for p in path.split("."):
        cfg = getattr(cfg, p)
    return cfg


def test_cli_set_reaches_the_configs(monkeypatch, tmp_path):
    seen = {}
    monkeypatch.setattr(cli, "train", lambda mode, e, t, **kw: seen.update(mode=mode, env=e, tc=t) or
                        TrainResult({}, [], None, 0, 0, 0.0))
    cli.main(["--mode", "PLS", "--out", str(tmp_path), "--iterations", "7", "--no-dr", "--blind",
              "--set", "learning_rate=3e-4", "--set", "push.enabled=false", "--set", "command=(0.5, 0, 0)",
              "--set", "saturate_kp=false"])
    assert seen["mode"] == PolicySettings("PLS", blind=True, saturate_kp=False)  # the policy's own, in one record
    assert seen["tc"] == dataclasses.replace(TrainConfig(), num_iterations=7, learning_rate=3e-4)
    assert seen["env"] == dataclasses.replace(EnvConfig(), domain_rand=randomization.off(),
                                              push=dataclasses.replace(EnvConfig().push, enabled=False),
                                              command=(0.5, 0.0, 0.0))


@pytest.mark.parametrize("args, msg", [(["--set", "lerning_rate=1"], "unknown config fields"),
                                       (["--set", "num_envs=lots"], "is not a int"),
                                       (["--set", "num_envs"], "FIELD=VALUE")])
def test_cli_rejects_bad_sets(args, msg, capsys, tmp_path):
    with pytest.raises(SystemExit):
        cli.main(["--mode", "PLS", "--out", str(tmp_path)] + args)
    assert msg in capsys.readouterr().err


def test_literal_choices_are_checked_at_construction():
    with pytest.raises(ValueError, match=r"EnvConfig.contacts='some'; valid choices: \['feet', 'all'\]"):
        EnvConfig(contacts="some")
    with pytest.raises(ValueError, match="StiffnessMode.kind='sigmoid'"):
        stiffness.StiffnessMode(name="X", kind="sigmoid")


def test_config_fields_are_documented():
    """Every field of every config carries a description (attribute docstring)."""
    for cls in (TrainConfig, EnvConfig, randomization.DomainRandConfig, randomization.PushConfig,
                rewards.RewardParams, stiffness.StiffnessMode):
        docs = config.field_docs(cls)
        missing = [f.name for f in dataclasses.fields(cls) if not docs.get(f.name)]
        assert not missing, (cls.__name__, missing)


# ---- one list of modes -------------------------------------------------------------------------------
def test_the_modes_are_listed_in_paper_py_alone():
    """The Makefile, the scripts, the jobs and the plots read vs_paper/paper.py's list (`make train` trains
    its modes; gpu.sh's default policies: tests/test_scripts.py) and write none of their own."""
    listed = re.compile(r"[\"']P20[\"'],\s*[\"']P50|P20 P50 PJS")  # a list in Python or in a shell line
    for path in [ROOT / "Makefile", *sorted((ROOT / "scripts").glob("*.sh")), *sorted((ROOT / "vs_paper").rglob("*.py"))]:
        if path.name != "paper.py":
            assert not listed.search(path.read_text()), path
    r = subprocess.run(["make", "-n", "train", f"PY={sys.executable}", "STAMP="], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert f"for m in {' '.join(paper.MODES)}; do" in r.stdout, r.stdout + r.stderr
    assert set(paper.COLORS) == set(paper.POLICIES) and paper.FIXED_MODES == ("P20", "P50")
    assert all(policy_spec(n)[0] in stiffness.MODES for n in paper.POLICIES)
    assert sorted(paper.STIFFNESS_TRACE_MODES) == sorted(paper.MODES)
    assert set(paper.VARIABLE_MODES) == {m for m in paper.MODES if stiffness.get_mode(m).variable}


def test_notebooks_hold_no_mode_lists_or_smoke_settings():
    for nb in sorted((ROOT / "notebooks").glob("*.py")):
        text = "\n".join(line.split("#")[0] for line in nb.read_text().splitlines())  # code, not comments
        assert "out/smoke" not in text, nb.name  # smoke paths: notebook_params.NOTEBOOK_DEFAULTS
        assert not re.search(r'\["P20"', text), nb.name  # mode lists: vs_paper.paper
        assert "if smoke:" not in text, nb.name
        assert re.sub(r"\W", "_", nb.stem) in notebook_params.NOTEBOOK_DEFAULTS or nb.stem in notebook_params.NOTEBOOK_DEFAULTS


# ---- notebook parameters -------------------------------------------------------------------------------
def test_smoke_keeps_injected_parameters_and_paths_are_from_the_repo_root():
    p = notebook_params.notebook_params("03_push", True, figures_dir="elsewhere/figs", n_trials=None)
    assert p.figures_dir == outputs.ROOT / "elsewhere" / "figs"  # injected: kept, from the repo root
    assert p.policy_root == outputs.ROOT / "out" / "smoke" / "policies" and p.n_trials == 16
    full = notebook_params.notebook_params("03_push", False)
    assert (full.policy_root, full.figures_dir, full.n_trials, full.modes) == (outputs.POLICY_ROOT, outputs.FIGURES,
                                                                               2000, paper.MODES)
    assert notebook_params.notebook_params("05_sim2real_export", False).modes == paper.POLICIES
    assert notebook_params.notebook_params("02_tracking", False, figures_dir="/abs/x").figures_dir == Path("/abs/x")
    p = notebook_params.notebook_params("01_train", True, out=None, policy_root=None, num_timesteps=None)
    assert p.out is None and p.num_timesteps is None and p.policy_root == outputs.ROOT / "out/smoke/policies"
    full = notebook_params.notebook_params("01_train", False, num_timesteps=None)  # the full run: TrainConfig's 2000 iterations
    assert full.num_timesteps is None and configs_from({"num_timesteps": full.num_timesteps}).train.num_iterations == 2000
    with pytest.raises(ValueError, match="04_cot parameter seconds: not declared in the parameters cell"):
        notebook_params.notebook_params("04_cot", False, seconds=3.0)
