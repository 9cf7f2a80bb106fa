"""vs_paper: variable-stiffness locomotion for the Unitree Go2 in MuJoCo MJX (see README.md, docs/model.md).

Importing the package imports no submodule: ``import vs_paper.paper`` (the paper's numbers) or the report
modules need neither MuJoCo nor JAX. The names below are imported on first use (``vs_paper.make_env``).
"""
import importlib as _importlib
import logging as _logging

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
