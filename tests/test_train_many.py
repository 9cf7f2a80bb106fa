"""Several policies in one program: padding and masking are exact, and train_many writes, reloads and
resumes each policy in the single-policy format."""
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vs_paper import ppo
from vs_paper.env import EnvConfig, make_env
from vs_paper.checkpoint import load_policy, read_settings
from vs_paper.config import TrainConfig
from vs_paper.training.trainer import train_many
from vs_paper.metrics import read_metrics
from vs_paper.policies import policy_spec
from vs_paper.policy_settings import PolicySettings
from vs_paper.ppo import pad_params, unpad_params


def test_policy_spec():
    assert policy_spec("PLS_blind") == ("PLS", True)
    assert policy_spec("HJLS") == ("HJLS", False)
    with pytest.raises(ValueError, match="valid modes"):
        policy_spec("PLX_blind")


def test_padded_loss_and_gradients_equal_the_unpadded_ones():
    """A 16-action policy inside a 24-action program: same loss, KL, entropy and (cut) gradients."""
    a, pad, o, pr = 16, 24, 52, 63
    env = make_env("PLS", EnvConfig(), action_size=pad)
    obs_idx, priv_idx = env.observation_index(a)
    assert len(obs_idx) == o and len(priv_idx) == pr
    k = jax.random.split(jax.random.PRNGKey(0), 8)
    own = ppo.init_params(k[0], o, pr, a, hidden=32, n_blocks=1, init_std=0.7)
    own["std"] = own["std"] * jnp.linspace(0.5, 1.5, a)
    own["actor"]["out"]["w"] = jax.random.normal(k[6], own["actor"]["out"]["w"].shape) * 0.1
    template = ppo.init_params(k[1], o + pad - a, pr + pad - a, pad, hidden=32, n_blocks=1, init_std=0.3)
    big = pad_params(own, template, obs_idx, priv_idx, a)
    back = unpad_params(big, obs_idx, priv_idx, a)
    jax.tree.map(np.testing.assert_array_equal, back, own)

    n = 64
    obs = jax.random.normal(k[2], (n, o))
    priv = jax.random.normal(k[3], (n, pr))
    obs_p = jnp.zeros((n, o + pad - a)).at[:, obs_idx].set(obs)
    priv_p = jnp.zeros((n, pr + pad - a)).at[:, priv_idx].set(priv)
    mask = jnp.concatenate([jnp.ones(a), jnp.zeros(pad - a)])
    act, logp, mean = ppo.sample_action(own, obs, k[4])
    act_p = jnp.zeros((n, pad)).at[:, :a].set(act)
    mean_p = ppo.policy_mean(big, obs_p)
    np.testing.assert_allclose(mean_p[:, :a], mean, atol=1e-6)
    np.testing.assert_allclose(ppo.log_prob(mean_p, jnp.abs(big["std"]), act_p, mask), logp, rtol=1e-5, atol=1e-5)
    adv, ret, val = jax.random.normal(k[5], (3, n))
    std = jnp.abs(own["std"]) + 1e-6
    b = ppo.Batch(obs, priv, act + 0.1, logp - 0.05, mean, std, val, adv, ret)
    bp = ppo.Batch(obs_p, priv_p, act_p.at[:, :a].add(0.1), logp - 0.05, mean_p,
                   jnp.abs(big["std"]) + 1e-6, val, adv, ret)
    (l1, x1), g1 = jax.value_and_grad(ppo.ppo_loss, has_aux=True)(own, b)
    (l2, x2), g2 = jax.value_and_grad(ppo.ppo_loss, has_aux=True)(big, bp, mask=mask)
    assert float(l2) == pytest.approx(float(l1), rel=1e-5, abs=1e-6)
    for key in ("kl", "entropy", "policy_loss", "value_loss"):
        assert float(x2[key]) == pytest.approx(float(x1[key]), rel=1e-4, abs=1e-6), key
    jax.tree.map(lambda u, v: np.testing.assert_allclose(u, v, rtol=1e-4, atol=1e-6),
                 unpad_params(g2, obs_idx, priv_idx, a), g1)
    assert float(jnp.max(jnp.abs(g2["std"][a:]))) == 0.0  # padded dims learn nothing
    # sampled actions are exactly 0 in padded dims
    act2, _, _ = ppo.sample_action(big, obs_p, k[7], mask)
    assert float(jnp.max(jnp.abs(act2[:, a:]))) == 0.0


def test_train_many_writes_resumes_and_reloads(tmp_path):
    cfg = TrainConfig(num_envs=4, unroll_length=4, num_iterations=2, num_epochs=1, num_minibatches=2, hidden=16,
                      n_blocks=1, checkpoint_every=1, full_reset_every=0)
    names = ["P20", "PLS_blind"]
    res = train_many(names, EnvConfig(), cfg, tmp_path, progress=False)
    assert set(res) == set(names)
    for name, size in (("P20", 12), ("PLS_blind", 16)):
        d = tmp_path / name / "seed0"
        params, env_cfg, tcfg, meta = load_policy(d)
        assert meta["iterations"] == 2 and meta["action_size"] == size and meta["program"] == names
        own = read_settings(d)
        assert own == PolicySettings(*policy_spec(name)) and meta["mode"] == own.mode and env_cfg == EnvConfig()
        assert params["std"].shape == (size,)
        env = make_env(own, env_cfg)
        load_policy(d, env)  # sizes match the policy's own env
        assert len(res[name].metrics) == 2
    # resumed with twice the batch (an override on purpose): the env-step count goes on from 2 x 16
    more = train_many(names, EnvConfig(), dataclasses.replace(cfg, num_iterations=3, num_envs=8), tmp_path,
                      resume=True, progress=False, override=["num_envs"])
    for name in names:
        assert more[name].iterations == 3 and more[name].env_steps == 2 * 16 + 32
        meta = json.loads((tmp_path / name / "seed0" / "meta.json").read_text())
        assert meta["iterations"] == 3 and meta["started_at_iteration"] == 2 and meta["env_steps"] == 64
        rows = (tmp_path / name / "seed0" / "metrics.csv").read_text().strip().splitlines()
        assert len(rows) == 1 + 3  # header + iterations 1..3
        assert [r["env_steps"] for r in read_metrics(tmp_path / name / "seed0")] == [16, 32, 64]
    with pytest.raises(FileExistsError):
        train_many(names, EnvConfig(), cfg, tmp_path, progress=False)


@pytest.mark.slow
def test_train_many_seeds_are_the_single_seed_runs(tmp_path):
    """Two seeds in one program: two folders, each with its seed in its configs, each equal to the run
    with train_config.seed set to that seed alone."""
    cfg = TrainConfig(num_envs=4, unroll_length=4, num_iterations=1, num_epochs=1, num_minibatches=2, hidden=16,
                      n_blocks=1, checkpoint_every=1, full_reset_every=0)
    both = train_many(["P20"], EnvConfig(), cfg, tmp_path / "both", progress=False, seeds=(0, 1))
    assert set(both) == {("P20", 0), ("P20", 1)}
    alone = train_many(["P20"], EnvConfig(), dataclasses.replace(cfg, seed=1), tmp_path / "alone", progress=False)
    for s in (0, 1):
        _, _, tcfg, meta = load_policy(tmp_path / "both" / "P20" / f"seed{s}")
        assert tcfg.seed == s and meta["seed"] == s and meta["program_seeds"] == [0, 1]
    jax.tree.map(lambda u, v: np.testing.assert_allclose(u, v, rtol=1e-4, atol=1e-6),
                 both[("P20", 1)].params, alone["P20"].params)
    diff = jax.tree.map(lambda u, v: float(jnp.max(jnp.abs(u - v))), both[("P20", 0)].params, both[("P20", 1)].params)
    assert max(jax.tree.leaves(diff)) > 1e-3  # the seeds are different runs
    # members at different iterations cannot share one program: a clear error, before anything is compiled
    import shutil

    shutil.rmtree(tmp_path / "both" / "P20" / "seed1")
    with pytest.raises(ValueError, match="different iterations"):
        train_many(["P20"], EnvConfig(), dataclasses.replace(cfg, num_iterations=2), tmp_path / "both", resume=True,
                   progress=False, seeds=(0, 1))
    with pytest.raises(ValueError, match="distinct"):
        train_many(["P20"], EnvConfig(), cfg, tmp_path / "x", progress=False, seeds=(1, 1))


_ARM_B = {"reward_params.kp_limit_units": "nm_per_rad", "saturate_kp": False, "init_std": 1.0}


def _tiny(**kw):
    return TrainConfig(num_envs=4, unroll_length=4, num_iterations=1, num_epochs=1, num_minibatches=2, hidden=16,
                       n_blocks=1, checkpoint_every=1, full_reset_every=0, **kw)


def test_train_many_arms_write_each_arms_configs(tmp_path):
    """Two arms of one policy in one program: a folder per arm with that arm's configs and meta.json; the
    unclipped arm logs kp_nonpositive (the clipped one does not); an arm that changes a field the program shares is refused before
    any folder is made."""
    res = train_many(["PLS"], EnvConfig(), _tiny(), tmp_path / "arms", progress=False,
                     arms={"control": {}, "B": _ARM_B})
    assert set(res) == {("control", "PLS", 0), ("B", "PLS", 0)}
    _, e, t, meta = load_policy(tmp_path / "arms" / "B" / "PLS" / "seed0")
    own = read_settings(tmp_path / "arms" / "B" / "PLS" / "seed0")  # the policy's own settings: policy.json
    assert own == PolicySettings("PLS", saturate_kp=False, kp_limit_units="nm_per_rad") and t.init_std == 1.0
    assert meta["arm"] == "B" and meta["arm_overrides"] == _ARM_B and meta["program_arms"] == ["control", "B"]
    _, e_control, t, meta = load_policy(tmp_path / "arms" / "control" / "PLS" / "seed0")
    assert read_settings(tmp_path / "arms" / "control" / "PLS" / "seed0") == PolicySettings("PLS")
    assert t.init_std == TrainConfig().init_std and e == e_control == EnvConfig()  # one shared env config
    header = (tmp_path / "arms" / "B" / "PLS" / "seed0" / "metrics.csv").read_text().splitlines()[0]
    assert "kp_nonpositive" in header.split(",")
    header = (tmp_path / "arms" / "control" / "PLS" / "seed0" / "metrics.csv").read_text().splitlines()[0]
    assert "kp_nonpositive" not in header.split(",")  # a clipping policy has no Kp <= 0 path
    for bad, field in (({"num_envs": 8}, "num_envs"), ({"push.enabled": False}, "push.enabled"),
                       ({"blind": True}, "blind")):
        with pytest.raises(ValueError, match=field):
            train_many(["PLS"], EnvConfig(), _tiny(), tmp_path / "bad", progress=False, arms={"x": bad})
    with pytest.raises(ValueError, match="arm name"):
        train_many(["PLS"], EnvConfig(), _tiny(), tmp_path / "bad", progress=False, arms={"../x": {}})
    assert not (tmp_path / "bad").exists()


def test_train_many_arm_policies_restrict_an_arm_to_some_policies(tmp_path):
    """``arm_policies`` trains an arm on some of the program's policies only (job 1 of the continuation:
    every mode under B, two of them under A too); each member is the one the full cross product trains
    (same keys); an unknown arm or policy is refused before any folder is made."""
    full = train_many(["P20", "PLS"], EnvConfig(), _tiny(), tmp_path / "full", progress=False,
                      arms={"A": {"saturate_kp": False}, "B": _ARM_B})
    part = train_many(["P20", "PLS"], EnvConfig(), _tiny(), tmp_path / "part", progress=False,
                      arms={"A": {"saturate_kp": False}, "B": _ARM_B}, arm_policies={"A": ["PLS"]})
    assert set(part) == {("A", "PLS", 0), ("B", "P20", 0), ("B", "PLS", 0)}
    assert not (tmp_path / "part" / "A" / "P20").exists()
    for k in part:
        jax.tree.map(lambda u, v: np.testing.assert_allclose(u, v, rtol=1e-4, atol=1e-6), part[k].params,
                     full[k].params)
    for bad, msg in (({"C": ["PLS"]}, "not one of the program's arms"), ({"A": ["IJS"]}, "distinct policies"),
                     ({"A": []}, "distinct policies")):
        with pytest.raises(ValueError, match=msg):
            train_many(["P20", "PLS"], EnvConfig(), _tiny(), tmp_path / "bad", progress=False,
                       arms={"A": {}, "B": _ARM_B}, arm_policies=bad)
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_train_many_arm_is_the_run_of_its_configs_alone(tmp_path):
    """An arm's member learns what a run with the arm's configs alone learns (same keys: arms of one
    policy and seed share their random streams, a paired comparison)."""
    both = train_many(["PLS"], EnvConfig(), _tiny(), tmp_path / "both", progress=False,
                      arms={"control": {}, "B": _ARM_B})
    alone = train_many(["PLS"], EnvConfig(), _tiny(init_std=1.0), tmp_path / "alone", progress=False,
                       policy=PolicySettings(saturate_kp=False, kp_limit_units="nm_per_rad"))
    jax.tree.map(lambda u, v: np.testing.assert_allclose(u, v, rtol=1e-4, atol=1e-6),
                 both[("B", "PLS", 0)].params, alone["PLS"].params)


def test_train_many_on_iteration_sees_each_policys_params_and_can_stop(tmp_path):
    """As train's: the callback gets every iteration's count and each policy's own current params (keyed
    as the result); True stops every policy there, with a checkpoint."""
    cfg = TrainConfig(num_envs=4, unroll_length=4, num_iterations=5, num_epochs=1, num_minibatches=2, hidden=16,
                      n_blocks=1, checkpoint_every=100, full_reset_every=0)
    seen = []

    def on_iteration(it, params):
        seen.append((it, {k: np.asarray(p["std"]).copy() for k, p in params.items()}))
        return it == 2

    res = train_many(["P20", "PLS_blind"], EnvConfig(), cfg, tmp_path, progress=False, on_iteration=on_iteration)
    assert [it for it, _ in seen] == [1, 2]
    assert {k: v.shape for k, v in seen[-1][1].items()} == {"P20": (12,), "PLS_blind": (16,)}  # unpadded
    for name in ("P20", "PLS_blind"):
        np.testing.assert_array_equal(seen[-1][1][name], np.asarray(res[name].params["std"]))  # not stale
        assert res[name].iterations == 2 and len(res[name].metrics) == 2
        d = tmp_path / name / "seed0"
        assert sorted(p.name for p in (d / "checkpoints").iterdir()) == ["ckpt_000002.npz"]
        assert json.loads((d / "meta.json").read_text())["iterations"] == 2


def test_train_is_train_many_with_one_member(tmp_path):
    """``train(blind PLS settings, out_dir=...)`` is the one-member program of ``PLS_blind``: the same
    params bit for bit and the same meta (but the time it was saved); a program of several members takes
    no ``out_dir`` or ``env``, and ``out_root=None`` writes nothing."""
    from vs_paper.training.trainer import train

    one = train(PolicySettings("PLS", blind=True), EnvConfig(), _tiny(), out_dir=tmp_path / "one", progress=False)
    many = train_many(["PLS_blind"], EnvConfig(), _tiny(), tmp_path / "many", progress=False)["PLS_blind"]
    jax.tree.map(np.testing.assert_array_equal, one.params, many.params)
    meta = [json.loads(p.read_text()) for p in (tmp_path / "one" / "meta.json",
                                                 tmp_path / "many" / "PLS_blind" / "seed0" / "meta.json")]
    for m in meta:
        m.pop("saved_utc")
    assert meta[0] == meta[1] and meta[0]["blind"] is True and meta[0]["program"] == ["PLS_blind"]
    with pytest.raises(ValueError, match="one policy and one seed"):
        train_many(["P20", "PLS"], EnvConfig(), _tiny(), tmp_path / "x", progress=False, out_dir=tmp_path / "y")
    # the same program again (compiled once): nothing written, the same params
    none = train_many(["PLS_blind"], EnvConfig(), _tiny(), None, progress=False)["PLS_blind"]
    assert none.out_dir is None and none.iterations == 1 and not (tmp_path / "x").exists()
    jax.tree.map(np.testing.assert_array_equal, none.params, many.params)
