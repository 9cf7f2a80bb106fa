"""The benchmark scripts' own helpers: the Playground peer's jax shim and its menagerie check, train_throughput's overrides."""
import importlib.util
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

_PEER = Path(__file__).resolve().parent.parent / "benchmarks" / "playground_peer.py"


def _peer():
    spec = importlib.util.spec_from_file_location("playground_peer", _PEER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_device_put_replicated_stacks_one_copy_per_device():
    peer = _peer()
    x = {"w": jnp.arange(6.0).reshape(2, 3), "n": jnp.int32(4)}
    devs = jax.local_devices()
    out = peer.device_put_replicated(x, devs)
    assert out["w"].shape == (len(devs), 2, 3) and out["n"].shape == (len(devs),)
    for i in range(len(devs)):
        np.testing.assert_array_equal(np.asarray(out["w"][i]), np.asarray(x["w"]))
    assert int(out["n"][0]) == 4
    # what brax does with it: a pmap over the leading axis
    y = jax.pmap(lambda t: t["w"].sum() + t["n"])(out)
    np.testing.assert_allclose(np.asarray(y), 19.0)


def test_menagerie_check_says_what_is_missing(tmp_path):
    peer = _peer()
    with pytest.raises(ValueError, match="pass --menagerie"):
        peer.check_menagerie(None)
    with pytest.raises(ValueError, match="go1.xml"):
        peer.check_menagerie(tmp_path)
    (tmp_path / "unitree_go1" / "assets").mkdir(parents=True)
    (tmp_path / "unitree_go1" / "go1.xml").write_text("<mujoco/>")
    assert peer.check_menagerie(tmp_path) == tmp_path.resolve()


def _throughput():
    path = _PEER.with_name("train_throughput.py")
    spec = importlib.util.spec_from_file_location("train_throughput", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_train_throughput_overrides():
    """--set reaches the configs of every row and of the walking-check run; a bad one stops the script
    before any GPU time is spent, saying why."""
    env_cfg, cfg = _throughput().configs(4096, 20, ["unroll_length=24", "num_minibatches=8", "push.enabled=false"])
    assert (cfg.num_envs, cfg.num_iterations, cfg.unroll_length, cfg.num_minibatches) == (4096, 20, 24, 8)
    assert env_cfg.push.enabled is False
    with pytest.raises(SystemExit, match="unknown config fields"):
        _throughput().configs(4096, 20, ["unrol_length=24"])
    with pytest.raises(SystemExit, match="FIELD=VALUE"):
        _throughput().configs(4096, 20, ["unroll_length"])
