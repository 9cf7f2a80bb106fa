"""vs_paper: variable-stiffness locomotion for the Unitree Go2 in MuJoCo MJX (see README.md, docs/model.md).

Importing the package sets the host pins (:mod:`vs_paper.hostpins`) and imports no other submodule:
``import vs_paper.paper`` (the paper's numbers) or the report modules need neither MuJoCo nor JAX. The
names below are imported on first use (``vs_paper.make_env``).
"""
import importlib as _importlib
import logging as _logging

from vs_paper import hostpins as _hostpins

# before any submodule imports numpy or jax: the same bits on every x86-64-v3 host (vs_paper/hostpins.py)
_hostpins.apply()
_logging.getLogger("mujoco").setLevel(_logging.ERROR)

#: name -> the submodule that defines it
_LAZY = {"EnvConfig": "env", "eval_config": "env", "make_env": "env", "MODES": "stiffness",
         "stiffness_from_action": "stiffness"}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(_importlib.import_module(f"vs_paper.{_LAZY[name]}"), name)
        globals()[name] = value  # later lookups skip this function
        return value
    raise AttributeError(f"module 'vs_paper' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
