"""PPO pieces: GAE against a Python loop, the loss on hand-made data, and learning a toy task."""
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from vs_paper import ppo
from vs_paper.env import State
from vs_paper.config import TrainConfig
from vs_paper.training.trainer import train


def gae_loop(r, v, d, last, gamma, lam):
    T, B = r.shape
    adv = np.zeros_like(r)
    nxt_adv = np.zeros(B)
    for t in reversed(range(T)):
        nv = last if t == T - 1 else v[t + 1]
        delta = r[t] + gamma * nv * (1 - d[t]) - v[t]
        nxt_adv = delta + gamma * lam * (1 - d[t]) * nxt_adv
        adv[t] = nxt_adv
    return adv, adv + v


def test_gae_matches_python_loop():
    rng = np.random.default_rng(0)
    T, B = 7, 3
    r, v = rng.normal(size=(T, B)), rng.normal(size=(T, B))
    d = (rng.random((T, B)) < 0.3).astype(float)
    last = rng.normal(size=B)
    adv, ret = ppo.compute_gae(jnp.asarray(r), jnp.asarray(v), jnp.asarray(d), jnp.asarray(last), 0.99, 0.95)
    ea, er = gae_loop(r, v, d, last, 0.99, 0.95)
    np.testing.assert_allclose(adv, ea, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ret, er, rtol=1e-5, atol=1e-6)


def test_gae_truncation_zeroes_that_step():
    r = jnp.ones((3, 1))
    v = jnp.zeros((3, 1))
    trunc = jnp.array([[0.0], [1.0], [0.0]])
    adv, ret = ppo.compute_gae(r, v, trunc, jnp.zeros(1), 0.9, 1.0, truncation=trunc)
    assert float(adv[1, 0]) == 0.0 and float(ret[1, 0]) == 0.0
    assert float(adv[0, 0]) == pytest.approx(1.0)  # the episode ended at step 1: no bootstrap past it


def _batch(params, adv, ratio_shift=0.0):
    obs = jnp.array([[0.1, -0.2], [0.3, 0.4]])
    mean = ppo.policy_mean(params, obs)
    std = jnp.abs(params["std"])
    act = mean + 0.5
    logp = ppo.log_prob(mean, std, act) - ratio_shift
    return ppo.Batch(obs, obs, act, logp, mean, std, jnp.zeros(2), jnp.asarray(adv), jnp.zeros(2))


def test_loss_on_hand_made_data():
    params = ppo.init_params(jax.random.PRNGKey(0), 2, 2, 1, hidden=8, n_blocks=1)
    # ratio 1: policy loss = −mean(adv); value loss = mean((V − 0)²); KL 0
    b = _batch(params, [1.0, 3.0])
    loss, aux = ppo.ppo_loss(params, b, vf_coef=0.0, ent_coef=0.0)
    assert float(aux["policy_loss"]) == pytest.approx(-2.0, rel=1e-5)
    assert float(aux["kl"]) == pytest.approx(0.0, abs=1e-6)
    # ratio e^1 > 1.2 with positive advantage: clipped at 1.2
    b = _batch(params, [1.0, 1.0], ratio_shift=1.0)
    _, aux = ppo.ppo_loss(params, b)
    assert float(aux["policy_loss"]) == pytest.approx(-1.2, rel=1e-5)
    assert float(aux["clip_frac"]) == 1.0
    # entropy of a unit Gaussian in 1-D
    assert float(ppo.entropy(jnp.ones(1))) == pytest.approx(0.5 * np.log(2 * np.pi * np.e))


def test_value_trust_radius_and_kl():
    params = ppo.init_params(jax.random.PRNGKey(1), 2, 2, 1, hidden=8, n_blocks=1)
    b = _batch(params, [0.0, 0.0])
    v = ppo.value(params, b.privileged_obs)
    b = b._replace(value=v - 1.0, ret=v + 1.0)  # new value is 1 away from old: held to 0.2
    _, aux = ppo.ppo_loss(params, b)
    assert float(aux["value_loss"]) == pytest.approx(1.8**2, rel=1e-4)
    kl = ppo.kl_gaussian(jnp.zeros(1), jnp.ones(1), jnp.ones(1), jnp.ones(1))
    assert float(kl) == pytest.approx(0.5)
    assert float(ppo.adapt_lr(1e-3, 0.05)) == pytest.approx(1e-3 / 1.5)
    assert float(ppo.adapt_lr(1e-3, 0.001)) == pytest.approx(1.5e-3)
    assert float(ppo.adapt_lr(1e-3, 0.01)) == pytest.approx(1e-3)


class ReachEnv:
    """Toy task: move a point to a random target on a line (reward 1 at the target)."""

    observation_size = {"state": (2,), "privileged_state": (2,)}
    action_size = 1

    def reset(self, rng):
        t = jax.random.uniform(rng, (), minval=-1, maxval=1)
        x = jnp.zeros(())
        obs = jnp.stack([x, t])
        info = {"x": x, "t": t, "n": jnp.int32(0), "rng": rng, "truncation": jnp.zeros(())}
        return State(pipeline_state=None, obs={"state": obs, "privileged_state": obs}, reward=jnp.zeros(()),
                     done=jnp.zeros(()), metrics={"vel_error": jnp.zeros(())}, info=info)

    def step(self, s, a):
        x = jnp.clip(s.info["x"] + 0.2 * jnp.clip(a[0], -1, 1), -2, 2)
        r = jnp.exp(-10 * jnp.square(x - s.info["t"]))
        n = s.info["n"] + 1
        done = n >= 20
        new = self.reset(jax.random.fold_in(s.info["rng"], n))
        x = jnp.where(done, new.info["x"], x)
        t = jnp.where(done, new.info["t"], s.info["t"])
        obs = jnp.stack([x, t])
        info = {"x": x, "t": t, "n": jnp.where(done, 0, n), "rng": s.info["rng"],
                "truncation": done.astype(jnp.float32) * 0}
        return s.replace(obs={"state": obs, "privileged_state": obs}, reward=r, done=done.astype(jnp.float32),
                         metrics={"vel_error": jnp.abs(x - t)}, info=info)


def test_ppo_learns_toy_task(tmp_path):
    cfg = TrainConfig(num_envs=64, unroll_length=20, num_iterations=60, num_minibatches=4, hidden=32,
                      n_blocks=1, init_std=0.5, learning_rate=1e-3, checkpoint_every=30)
    res = train("toy", None, cfg, out_dir=tmp_path, progress=False, env=ReachEnv())
    first = np.mean([m["reward_per_step"] for m in res.metrics[:5]])
    last = np.mean([m["reward_per_step"] for m in res.metrics[-5:]])
    assert last > first + 0.2, (first, last)
    assert last > 0.6
    # resume continues from the checkpoint rather than starting over
    res2 = train("toy", None, dataclasses.replace(cfg, num_iterations=62), out_dir=tmp_path, resume=True,
                 progress=False, env=ReachEnv())
    assert res2.iterations == 62 and len(res2.metrics) == 62
    with pytest.raises(FileExistsError, match="resume=True"):
        train("toy", None, cfg, out_dir=tmp_path, progress=False, env=ReachEnv())


class TermEnv(ReachEnv):
    """ReachEnv that sends SIGTERM to this process from inside its first step (a detached job told to stop)."""

    def step(self, s, a):
        import os
        import signal

        jax.debug.callback(lambda n: os.kill(os.getpid(), signal.SIGTERM) if int(n) == 0 else None, s.info["n"])
        return super().step(s, a)


def test_sigterm_checkpoints_and_stops(tmp_path):
    import signal

    before = signal.getsignal(signal.SIGTERM)
    cfg = TrainConfig(num_envs=4, unroll_length=4, num_iterations=50, num_minibatches=2, hidden=8, n_blocks=1,
                      checkpoint_every=100)
    res = train("toy", None, cfg, out_dir=tmp_path, progress=False, env=TermEnv())
    assert res.iterations == 1  # stopped after the iteration in which the signal came, not killed
    assert (tmp_path / "checkpoints" / "ckpt_000001.npz").is_file()
    assert json.loads((tmp_path / "meta.json").read_text())["iterations"] == 1
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is the caller's again


def test_on_iteration_sees_each_iteration_and_can_stop_the_run(tmp_path):
    """The callback gets every iteration's count and the current params; True stops the run after that
    iteration with a checkpoint, like the time budget (the walking-check benchmark stops this way)."""
    cfg = TrainConfig(num_envs=4, unroll_length=4, num_iterations=50, num_minibatches=2, hidden=8, n_blocks=1,
                      checkpoint_every=100)
    seen = []

    def on_iteration(it, params):
        seen.append((it, np.asarray(params["std"]).copy()))
        return it == 3

    res = train("toy", None, cfg, out_dir=tmp_path, progress=False, env=ReachEnv(), on_iteration=on_iteration)
    assert [it for it, _ in seen] == [1, 2, 3]
    np.testing.assert_array_equal(seen[-1][1], np.asarray(res.params["std"]))  # the current params, not stale
    assert not np.array_equal(seen[0][1], seen[-1][1])
    assert res.iterations == 3 and len(res.metrics) == 3 and res.env_steps == 3 * 16
    assert (tmp_path / "checkpoints" / "ckpt_000003.npz").is_file()
    assert json.loads((tmp_path / "meta.json").read_text())["iterations"] == 3
