"""vs_paper: variable-stiffness locomotion for the Unitree Go2 in MuJoCo MJX (see README.md)."""
import logging as _logging

_logging.getLogger("mujoco").setLevel(_logging.ERROR)

from vs_paper.env import EnvConfig, eval_config, make_env  # noqa: E402
from vs_paper.stiffness import MODES, stiffness_from_action  # noqa: E402

__all__ = ["EnvConfig", "MODES", "eval_config", "make_env", "stiffness_from_action"]
