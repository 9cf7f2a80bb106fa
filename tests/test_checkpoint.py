"""The policy folder format: committed policies load, new folders are byte-compatible, old configs load."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from vs_paper import checkpoint, metrics, provenance, rewards, stiffness
from vs_paper.env import EnvConfig
from vs_paper.config import TrainConfig

POLICIES = Path(__file__).resolve().parent.parent / "data" / "policies"
COMMITTED = sorted(POLICIES.glob("*/seed0"))


def test_every_committed_policy_loads():
    assert len(COMMITTED) == 7
    for d in COMMITTED:
        params, env_cfg, tcfg, meta = checkpoint.load_policy(d)
        assert isinstance(env_cfg, EnvConfig) and isinstance(tcfg, TrainConfig)
        assert checkpoint.read_settings(d).blind == (d.parent.name == "PLS_blind")
        assert params["actor"]["inp"]["w"].shape == (meta["obs_size"], tcfg.hidden)
        assert params["std"].shape == (meta["action_size"],)


def test_loading_a_policy_draws_no_random_network(monkeypatch):
    """load_policy takes the network's shapes and dtypes from its definition without initializing one (each
    draw would be compiled and run in every process that loads a policy); the values are the file's."""
    import jax

    uniform, drawn = jax.random.uniform, []

    def spy(key, *a, **k):  # a traced key (jax.eval_shape) computes nothing; a concrete one runs the draw
        drawn.append(not isinstance(key, jax.core.Tracer))
        return uniform(key, *a, **k)

    d = COMMITTED[0]
    want = checkpoint.read_npz(d / "params.npz")
    monkeypatch.setattr(jax.random, "uniform", spy)
    params = checkpoint.load_policy(d)[0]
    assert drawn and not any(drawn)
    got = {jax.tree_util.keystr(p): np.asarray(x) for p, x in jax.tree_util.tree_flatten_with_path(params)[0]}
    assert got.keys() == want.keys()
    for k, a in want.items():
        assert got[k].dtype == np.float32 and np.array_equal(got[k], a.astype(np.float32)), k


@pytest.mark.parametrize("name", ["PLS", "P20", "PLS_blind"])
def test_rewritten_folder_is_byte_identical(tmp_path, name):
    """Configs written by this code are the committed files byte for byte, but for the fields added since
    (checkpoint.LEGACY_ENV_FIELDS), which are written at the values the policy ran with, the fields renamed
    since (checkpoint.RENAMED_TRAIN_FIELDS, RENAMED_ENV_FIELDS), written under today's names, and the policy's
    own settings (checkpoint.LEGACY_SETTINGS), which policy.json holds now; params.npz has the same keys/arrays."""
    d = POLICIES / name / "seed0"
    params, env_cfg, tcfg, meta = checkpoint.load_policy(d)
    checkpoint.write_configs(tmp_path, env_cfg, tcfg)
    checkpoint.write_settings(tmp_path, checkpoint.read_settings(d))
    assert checkpoint.read_settings(tmp_path) == checkpoint.read_settings(d)
    for file, legacy, renamed in (("env_config.json", checkpoint.LEGACY_ENV_FIELDS, checkpoint.RENAMED_ENV_FIELDS),
                                  ("train_config.json", checkpoint.LEGACY_TRAIN_FIELDS, checkpoint.RENAMED_TRAIN_FIELDS)):
        written = json.loads((tmp_path / file).read_text())
        committed = json.loads((d / file).read_text())
        assert (json.dumps(committed, indent=2, sort_keys=True) + "\n").encode() == (d / file).read_bytes()
        assert set(renamed) <= set(committed) or not renamed  # the committed files have the old names
        committed = {renamed.get(k, k): v for k, v in committed.items()}
        if file == "env_config.json":
            checkpoint._pop_legacy_settings(committed)
        for path, value in legacy.items():
            *parents, key = path.split(".")
            w, c = written, committed
            for p in parents:
                w, c = w[p], c[p]
            if key not in c:
                assert w.pop(key) == value, path
        assert json.dumps(written, indent=2, sort_keys=True) == json.dumps(committed, indent=2, sort_keys=True), file
    np.savez(tmp_path / "params.npz", **checkpoint.tree_to_arrays(params))
    old, new = np.load(d / "params.npz"), np.load(tmp_path / "params.npz")
    assert sorted(old.files) == sorted(new.files)
    for k in old.files:
        assert old[k].dtype == new[k].dtype and old[k].tobytes() == new[k].tobytes(), k


def _copy(tmp_path, name="PLS"):
    dst = tmp_path / name
    shutil.copytree(POLICIES / name / "seed0", dst)
    return dst


def _edit_env_config(d, fn):
    cfg = json.loads((d / "env_config.json").read_text())
    fn(cfg)
    (d / "env_config.json").write_text(json.dumps(cfg))


def test_policy_saved_before_a_reward_term_existed_loads_with_weight_zero(tmp_path):
    d = _copy(tmp_path)
    _edit_env_config(d, lambda c: c["reward_weights"].pop("stand_still"))
    with pytest.warns(UserWarning, match="'stand_still'"):
        _, env_cfg, _, _ = checkpoint.load_policy(d)
    assert env_cfg.reward_weights["stand_still"] == 0.0
    assert set(env_cfg.reward_weights) == set(rewards.REGISTRY)
    # the other weights, and their (summation) order, are the file's
    saved = json.loads((d / "env_config.json").read_text())["reward_weights"]
    assert list(env_cfg.reward_weights)[:-1] == list(saved)
    assert all(env_cfg.reward_weights[k] == v for k, v in saved.items())


def test_policy_saved_before_the_kp_options_loads_as_it_was_trained(tmp_path, monkeypatch):
    """A saved env_config.json without clip_kp or reward_params.kp_limit_units (every policy saved before
    they existed) reads with the values its code ran with, whatever today's defaults are; a folder saved
    before policy.json gets its settings from env_config.json and meta.json, and its env config without them."""
    import dataclasses

    from vs_paper import policy_settings

    d = _copy(tmp_path)
    _edit_env_config(d, lambda c: (c.pop("clip_kp", None), c["reward_params"].pop("kp_limit_units", None)))
    # today's defaults moved to the authors' arm: the old file must not follow them
    monkeypatch.setattr(policy_settings, "PolicySettings", dataclasses.make_dataclass(
        "PolicySettings", [("saturate_kp", bool, dataclasses.field(default=False)),
                           ("kp_limit_units", str, dataclasses.field(default="nm_per_rad"))],
        bases=(policy_settings.PolicySettings,), frozen=True))
    own = checkpoint.read_settings(d)
    assert (own.mode, own.blind, own.saturate_kp, own.kp_limit_units) == ("PLS", False, True, "p_gain")
    assert policy_settings.PolicySettings().saturate_kp is False  # the stand-in defaults were in force
    _, env_cfg, _, _ = checkpoint.load_policy(d)
    assert env_cfg == EnvConfig()  # nothing of the policy's own left in the shared config
    # an unclipped arm's folder of before (data/training/cont/B): its own settings, from the same files
    _edit_env_config(d, lambda c: (c.update(clip_kp=False, blind=True), c["reward_params"].update(kp_limit_units="nm_per_rad")))
    monkeypatch.undo()
    assert checkpoint.read_settings(d) == policy_settings.PolicySettings("PLS", True, False, "nm_per_rad")
    checkpoint.write_settings(d, policy_settings.PolicySettings("PLS", False, True, "p_gain"))  # policy.json wins
    assert checkpoint.read_settings(d) == policy_settings.PolicySettings("PLS")


def test_metrics_csv_takes_a_new_metric_on_resume(tmp_path):
    """A resumed run that logs a metric the file has no column for (kp_nonpositive of an unclipped arm)
    rewrites the file with the column added, instead of writing the row under the wrong header."""
    metrics.append_metrics(tmp_path, {"iteration": 1, "loss": 0.5}, first=True)
    metrics.append_metrics(tmp_path, {"iteration": 2, "loss": 0.25, "kp_nonpositive": 0.125}, first=False)
    rows = metrics.metrics_until(tmp_path, 2)
    assert rows[1] == {"iteration": 2, "loss": 0.25, "kp_nonpositive": 0.125}
    assert rows[0]["loss"] == 0.5 and np.isnan(rows[0]["kp_nonpositive"])
    assert (tmp_path / "metrics.csv").read_text().splitlines()[0] == "iteration,kp_nonpositive,loss"


def test_reward_term_the_code_no_longer_has_is_a_clear_error(tmp_path):
    d = _copy(tmp_path)
    _edit_env_config(d, lambda c: c["reward_weights"].update(old_term=1.0))
    with pytest.raises(ValueError, match=r"\['old_term'\].*delete it from reward_weights"):
        checkpoint.load_policy(d)


def test_unknown_config_field_names_the_key_and_the_file(tmp_path):
    d = _copy(tmp_path)
    _edit_env_config(d, lambda c: c["domain_rand"].update(wind=3.0))
    with pytest.raises(ValueError, match=r"env_config.json: domain_rand: unknown DomainRandConfig fields \['wind'\]"):
        checkpoint.load_policy(d)


def test_not_a_policy_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing"):
        checkpoint.load_policy(tmp_path)


def test_metrics_until_cuts_rows_after_the_checkpoint(tmp_path):
    for i in range(1, 5):
        metrics.append_metrics(tmp_path, {"iteration": i, "loss": 0.5 * i}, first=(i == 1))
    rows = metrics.metrics_until(tmp_path, 2)
    assert [r["iteration"] for r in rows] == [1.0, 2.0]
    # the kept rows keep their text: an int stays an int
    assert (tmp_path / "metrics.csv").read_text().splitlines() == ["iteration,loss", "1,0.5", "2,1.0"]


def test_a_resume_leaves_a_committed_metrics_file_byte_for_byte(tmp_path):
    """No row is dropped, so the file is not touched: no 179699712 -> 179699712.0 rewrite (236 lines of
    PLS_blind/seed0 changed that way before); with one dropped, the others are kept byte for byte."""
    d = _copy(tmp_path, "PLS_blind")
    before = (d / "metrics.csv").read_bytes()
    assert b",179699712," in before
    rows = metrics.metrics_until(d, 1030)
    assert len(rows) == 1030 and (d / "metrics.csv").read_bytes() == before
    metrics.metrics_until(d, 1029)
    kept = before[: before.rstrip(b"\r\n").rindex(b"\n") + 1]
    assert (d / "metrics.csv").read_bytes() == kept
    # a new row is appended after the old bytes, which are not parsed and written again
    row = {k: v for k, v in rows[-1].items()}
    row["iteration"], row["env_steps"] = 1030, 202506240
    metrics.append_metrics(d, row, first=False)
    after = (d / "metrics.csv").read_bytes()
    assert after.startswith(kept) and after.endswith(b"\r\n") and after.count(b"\n") == before.count(b"\n")
    assert metrics.read_metrics(d)[-1] == {**rows[-1], "iteration": 1030.0, "env_steps": 202506240.0}
    assert not [p for p in d.iterdir() if p.name.endswith(".tmp")]


def test_a_new_metric_column_keeps_the_old_rows_text(tmp_path):
    metrics.append_metrics(tmp_path, {"iteration": 1, "loss": 0.25}, first=True)
    metrics.append_metrics(tmp_path, {"iteration": 2, "loss": 0.5, "new": 3.0}, first=False)
    assert (tmp_path / "metrics.csv").read_text().splitlines() == ["iteration,loss,new", "1,0.25,", "2,0.5,3.0"]
    rows = metrics.read_metrics(tmp_path)
    assert np.isnan(rows[0]["new"]) and rows[1]["new"] == 3.0


def test_commit_override(monkeypatch):
    monkeypatch.setenv("VS_PAPER_COMMIT", "abc1234")
    assert provenance.git_commit() == "abc1234"


def test_save_checkpoint_writes_the_committed_files_and_keys(tmp_path):
    """What save_checkpoint writes is what the committed folders hold (train_many adds four meta keys)."""
    import types

    import jax

    from vs_paper.training.iteration import make_optimizer

    d = POLICIES / "PLS" / "seed0"
    params, env_cfg, tcfg, meta = checkpoint.load_policy(d)
    sizes = types.SimpleNamespace(observation_size={"state": (meta["obs_size"],),
                                                    "privileged_state": (meta["privileged_size"],)},
                                  action_size=meta["action_size"])
    checkpoint.write_configs(tmp_path, env_cfg, tcfg)
    (tmp_path / "walking_check.json").write_text('{"passes": true}')  # of earlier params: must go
    checkpoint.save_checkpoint(tmp_path, meta["iterations"], params, make_optimizer(tcfg).init(params), np.float32(1e-3),
                               jax.random.PRNGKey(0), tcfg, "PLS", sizes)
    assert {p.name for p in tmp_path.iterdir()} == {"checkpoints", *checkpoint.POLICY_FILES}
    new = checkpoint.read_meta(tmp_path)
    # the committed folders predate mode_definition (they load by the mode's name)
    assert set(new) == set(meta) - {"program", "program_seeds", "blind", "started_at_iteration"} | {"mode_definition"}
    assert new["mode_definition"] == stiffness.definition("PLS")
    assert all(new[k] == meta[k] for k in ("mode", "iterations", "env_steps", "seed", "obs_size", "action_size"))
    assert sorted(np.load(tmp_path / "params.npz").files) == sorted(np.load(d / "params.npz").files)
    (ck,) = (tmp_path / "checkpoints").glob("ckpt_*.npz")
    state, it = checkpoint.load_checkpoint(ck, {"params": params, "opt": make_optimizer(tcfg).init(params),
                                                "lr": np.float32(0), "key": jax.random.PRNGKey(1)})
    assert it == meta["iterations"] and float(state["lr"]) == pytest.approx(1e-3)


def test_a_renamed_train_field_is_read_under_its_old_name_and_written_under_its_new(tmp_path):
    d = _copy(tmp_path)
    assert "value_clip" in json.loads((d / "train_config.json").read_text())  # as committed
    _, tcfg = checkpoint.read_configs(d)
    assert tcfg.value_trust_radius == 0.2 and not hasattr(tcfg, "value_clip")
    cfg = json.loads((d / "train_config.json").read_text())
    cfg["value_clip"] = 0.3
    (d / "train_config.json").write_text(json.dumps(cfg))
    assert checkpoint.read_configs(d)[1].value_trust_radius == 0.3
    checkpoint.write_configs(d, *checkpoint.read_configs(d))
    saved = json.loads((d / "train_config.json").read_text())
    assert saved["value_trust_radius"] == 0.3 and "value_clip" not in saved
    cfg["value_trust_radius"] = 0.1  # both names: not guessed
    (d / "train_config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match="unknown TrainConfig fields \\['value_clip'\\]"):
        checkpoint.read_configs(d)


def test_kp_saturation_and_the_reward_floor_saved_under_their_clip_names_load_and_a_clip_override_is_refused(tmp_path):
    """Files of earlier code say clip_kp (policy.json, or env_config.json before policy.json) and clip_reward
    (env_config.json): they read as saturate_kp and floor_reward; an override under an old name is an error
    that names the new one, not a silent no-op."""
    from vs_paper import run_config
    from vs_paper.policy_settings import PolicySettings

    d = _copy(tmp_path)
    env = json.loads((d / "env_config.json").read_text())
    assert env["clip_reward"] is True and "floor_reward" not in env  # as committed (before clip_kp existed)
    env["clip_reward"], env["clip_kp"] = False, False
    (d / "env_config.json").write_text(json.dumps(env))
    assert checkpoint.read_configs(d)[0].floor_reward is False
    assert checkpoint.read_settings(d).saturate_kp is False
    (d / checkpoint.SETTINGS_FILE).write_text(json.dumps({"mode": "PLS", "blind": False, "clip_kp": False,
                                                           "kp_limit_units": "nm_per_rad"}))
    assert checkpoint.read_settings(d) == PolicySettings("PLS", saturate_kp=False, kp_limit_units="nm_per_rad")
    for old, new in (("clip_kp", "saturate_kp"), ("clip_reward", "floor_reward")):
        with pytest.raises(ValueError, match=f"{old} is now {new}"):
            run_config.configs_from({old: False})
    assert run_config.configs_from({"saturate_kp": False}).policy.saturate_kp is False
    assert run_config.configs_from({"floor_reward": False}).env.floor_reward is False


def test_a_renamed_metric_is_read_under_its_new_name(tmp_path):
    """A committed metrics.csv has clipped_reward_frac; a run resumed across the rename has both columns,
    each row's value in one of them: every row reads as floored_reward_frac."""
    d = _copy(tmp_path)
    rows = metrics.read_metrics(d)
    assert "clipped_reward_frac" in (d / "metrics.csv").read_text().splitlines()[0]
    assert all("clipped_reward_frac" not in r and np.isfinite(r["floored_reward_frac"]) for r in rows)
    before = (d / "metrics.csv").read_bytes()
    metrics.append_metrics(d, {**rows[-1], "iteration": rows[-1]["iteration"] + 1, "floored_reward_frac": 0.25},
                           first=False)  # the file keeps its old column: the row goes in there
    assert (d / "metrics.csv").read_bytes().startswith(before)
    assert metrics.read_metrics(d)[-1]["floored_reward_frac"] == 0.25
    header = "clipped_reward_frac,floored_reward_frac,iteration"
    (d / "metrics.csv").write_text(f"{header}\n0.5,,1\n,0.25,2\n")  # resumed across the rename elsewhere
    assert [r["floored_reward_frac"] for r in metrics.read_metrics(d)] == [0.5, 0.25]
    assert [r["floored_reward_frac"] for r in metrics.metrics_until(d, 1)] == [0.5]
