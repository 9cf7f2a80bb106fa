"""Randomizer ranges, the off switch, delay and push sampling."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import jitted

from vs_paper import randomization as R
from vs_paper.observation import noise_half_widths

NOMINAL = {"friction": 5.0, "gravity_z": -9.81, "trunk_mass": 6.921, "hip_mass": np.full(4, 0.678, np.float32)}


def _many(fn, n=2000):
    return jax.vmap(fn)(jax.random.split(jax.random.PRNGKey(0), n))


def test_model_params_within_paper_ranges():
    cfg = R.DomainRandConfig()
    p = _many(lambda k: R.sample_model_params(k, cfg, NOMINAL))
    checks = {"friction": (0.3, 1.25), "gravity_z": (-10.81, -8.81), "trunk_mass": (5.921, 9.921),
              "kp_factor": (0.8, 1.3), "kd_factor": (0.5, 1.5), "motor_strength": (0.9, 1.1)}
    for k, (lo, hi) in checks.items():
        v = np.asarray(p[k])
        assert v.min() >= lo - 1e-5 and v.max() <= hi + 1e-5, k
        assert v.max() - v.min() > 0.9 * (hi - lo), k  # the whole range is used
    hm = np.asarray(p["hip_mass"])
    assert hm.shape == (2000, 4) and hm.min() >= 0.178 - 1e-5 and hm.max() <= 1.178 + 1e-5
    # independent draws (the authors' code correlated friction, gravity and payload; docs/model.md §8.1)
    assert abs(np.corrcoef(np.asarray(p["friction"]), np.asarray(p["trunk_mass"]))[0, 1]) < 0.1


def test_off_switch_gives_nominal_and_no_noise_no_delay():
    off = R.off()
    assert off.enabled is False
    p = R.sample_model_params(jax.random.PRNGKey(0), off, NOMINAL)
    assert float(p["friction"]) == pytest.approx(5.0) and float(p["kp_factor"]) == 1.0
    assert int(R.sample_delay(jax.random.PRNGKey(0), off)) == 0
    assert np.all(np.asarray(R.obs_noise(jax.random.PRNGKey(0), off, noise_half_widths(off, 16))) == 0)
    sys_like = object()
    assert R.apply_model_params(sys_like, p, off, 1, jnp.arange(4)) is sys_like


def test_delay_is_0_to_15_ms():
    d = np.asarray(_many(lambda k: R.sample_delay(k, R.DomainRandConfig())))
    assert set(np.unique(d)) == {0, 1, 2, 3}  # substeps of 5 ms


def test_obs_noise_half_widths():
    n = np.asarray(_many(lambda k: R.obs_noise(k, R.DomainRandConfig(), noise_half_widths(R.DomainRandConfig(), 16))))
    assert n.shape[1] == 52
    half = np.abs(n).max(axis=0)
    np.testing.assert_allclose(half[0:3], 0.2, rtol=0.02)  # 0.1 m/s × scale 2
    np.testing.assert_allclose(half[3:6], 0.05, rtol=0.02)  # 0.2 rad/s × 0.25
    np.testing.assert_allclose(half[9:21], 0.01, rtol=0.02)
    np.testing.assert_allclose(half[21:33], 0.15, rtol=0.02)  # 1.5 rad/s × 0.1
    assert np.all(half[33:] == 0)  # no noise on actions and command


def test_push_sampling_training_and_test():
    vec, n, mag, ang = _many(lambda k: R.sample_push(k, R.PushConfig(), 0.02))
    mag, n = np.asarray(mag), np.asarray(n)
    assert mag.min() >= 50 and mag.max() <= 150
    impulse_steps = np.floor(np.array([8.0, 15.0])[:, None] / mag / 0.02)
    assert np.all(n >= impulse_steps[0]) and np.all(n <= impulse_steps[1])
    np.testing.assert_allclose(np.linalg.norm(np.asarray(vec), axis=1), mag, rtol=1e-5)
    vec, n, mag, ang = _many(lambda k: R.sample_push(k, R.PUSH_TEST, 0.02))
    assert np.all(np.asarray(n) == 5) and np.asarray(mag).max() <= 300
    first = np.asarray(_many(lambda k: R.sample_first_push_step(k, R.PUSH_TEST)))
    assert first.min() == 125 and first.max() == 175  # t ∈ [2.5, 3.5] s
    fixed = dataclasses.replace(R.PUSH_TEST, angle=np.deg2rad(225.0))
    v, *_ = R.sample_push(jax.random.PRNGKey(0), fixed, 0.02)
    assert np.asarray(v)[0] < 0 and np.asarray(v)[1] < 0  # force toward −x, −y: a push from the front-left


def test_env_pushes_follow_the_schedule(get_env):
    env = get_env("PLS", "train")
    reset, step = jitted(env)
    s = reset(jax.random.PRNGKey(0))
    assert int(s.info["push_at"]) == 300
    s = s.replace(info={**s.info, "step": jnp.int32(300), "push_at": jnp.int32(300)})
    out = step(s, jnp.zeros(env.action_size))
    assert float(jnp.linalg.norm(out.info["push_applied"])) >= 50.0  # push starts at step 300
    assert int(out.info["push_at"]) == 600  # next one 6 s later
