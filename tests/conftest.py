import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import functools  # noqa: E402

import pytest  # noqa: E402


@functools.lru_cache(maxsize=None)
def _env(mode: str, kind: str):
    from vs_paper.env import EnvConfig, eval_config, make_env

    return make_env(mode, EnvConfig() if kind == "train" else eval_config())


@pytest.fixture(scope="session")
def get_env():
    """get_env(mode, kind='train'|'eval') -> cached env (building one costs seconds on CPU)."""
    return _env
