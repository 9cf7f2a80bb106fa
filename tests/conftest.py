import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
os.environ.setdefault("JAX_PLATFORMS", "cpu")
# the imports below come after these settings, which must be made before anything imports jax

import functools
import json
import weakref
from pathlib import Path

import pytest


# parametrized cases that repeat a default case's code path for another mode: left out of `make test` (CI)
# and run by `make test SLOW=1`, like the tests marked @pytest.mark.slow
_SLOW_CASES = {f"{test}[{mode}]" for mode in ("HJLS", "P20")
               for test in ("test_onnx_matches_jax_policy", "test_obs_built_from_deploy_json_matches_env")}


def _read_durations() -> dict[str, float]:
    path = Path(__file__).with_name("durations.json")
    try:
        return {str(k): float(v) for k, v in json.loads(path.read_text()).items()}
    except (OSError, ValueError, TypeError, AttributeError) as e:
        raise pytest.UsageError(f"{path}: {e} (benchmarks/pytest_compile_profile.py --write-durations writes it)") from e


#: each test module's summed wall time [s] as last measured (benchmarks/pytest_compile_profile.py
#: --write-durations): the order in which pytest-xdist hands the modules out, the longest first
_DURATIONS = _read_durations()


#: the modules whose tests are marked ``alone`` (two real-time processes on one core): scripts/unit.sh runs
#: them after the others, collecting only these files (collecting all of tests/ again took 12 s, serially)
ALONE_MODULES = ("test_robot_dds.py",)


def pytest_collection_modifyitems(items):
    for item in items:
        if item.name in _SLOW_CASES:
            item.add_marker(pytest.mark.slow)
        alone = Path(str(item.fspath)).name in ALONE_MODULES
        if alone:
            item.add_marker(pytest.mark.alone)
        elif item.get_closest_marker("alone") is not None:
            # scripts/unit.sh's second run collects only ALONE_MODULES: such a test would run in neither
            raise pytest.UsageError(f"{item.nodeid} is marked alone outside tests/conftest.py's ALONE_MODULES")
        # one module, one xdist worker (scripts/unit.sh: --dist loadgroup): its module-scoped fixtures (a
        # trained policy, a built env) are made once, not on every worker that ran one of its tests
        item.add_marker(pytest.mark.xdist_group(_group(item)))
    # the smoke pipeline (minutes, one test) first, then the modules longest first (a module not measured
    # yet last), so that no long one starts near the end
    items.sort(key=lambda it: (it.get_closest_marker("pipeline") is None, -_cost(_group(it))))


#: the two browser test files: one xdist group, whose worker drives the browser once for both (session
#: fixtures, and it writes out/web/)
_BROWSER = ("test_web.py", "test_web_ui.py")


def _group(item) -> str:
    """The xdist group of a test: its module's file name, or "browser" for :data:`_BROWSER`."""
    name = Path(str(item.fspath)).name
    return "browser" if name in _BROWSER else name


def _cost(group: str) -> float:
    """The measured seconds of a group's modules (0 for a module not measured yet)."""
    return sum(_DURATIONS.get(f, 0.0) for f in (_BROWSER if group == "browser" else (group,)))


@functools.lru_cache(maxsize=None)
def _env(mode: str, kind: str):
    from vs_paper.env import EnvConfig, eval_config, make_env

    return make_env(mode, EnvConfig() if kind == "train" else eval_config())


@pytest.fixture(scope="session")
def get_env():
    """get_env(mode, kind='train'|'eval') -> cached env (building one costs seconds on CPU)."""
    return _env


_JITTED = weakref.WeakKeyDictionary()


def jitted(env):
    """``(jax.jit(env.reset), jax.jit(env.step))`` for this env object, traced once for the whole session
    (a new ``jax.jit`` of a bound method per test traces and compiles the env step again, ≈ 10 s on CPU)."""
    import jax

    if env not in _JITTED:
        _JITTED[env] = (jax.jit(env.reset), jax.jit(env.step))
    return _JITTED[env]


def copy_policy(tmp_path, name="PLS_blind", seed=0):
    """A copy of the committed policy folder ``data/policies/<name>/seed<seed>`` under ``tmp_path``."""
    import shutil
    from pathlib import Path

    dst = tmp_path / f"{name}_seed{seed}"
    shutil.copytree(Path(__file__).resolve().parent.parent / "data" / "policies" / name / f"seed{seed}", dst)
    return dst


def load_module(path, name: str | None = None):
    """The Python file ``path`` (a script or example, not in a package) as a module, named ``name`` (default:
    the file's stem)."""
    import importlib.util

    path = Path(path)
    spec = importlib.util.spec_from_file_location(name or path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def scratch_repo(repo) -> list[str]:
    """``git init`` the folder ``repo``, commit everything in it, and return the git command prefix that
    runs there (``[*git, "status"]``), with a throwaway author so it runs without a git config."""
    import subprocess

    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(repo)]
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", "scratch"], check=True)
    return git


# the page in headless Chromium, built and driven once for tests/test_web.py and tests/test_web_ui.py
@pytest.fixture(scope="session")
def web_dist(tmp_path_factory):
    import web_browser

    return web_browser.build(tmp_path_factory.mktemp("web") / "dist")


@pytest.fixture(scope="session")
def web_page(web_dist):
    import web_browser

    return web_browser.drive(web_dist)
