"""The benchmark scripts' own helpers: the Playground peer's jax shim and its menagerie check."""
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
