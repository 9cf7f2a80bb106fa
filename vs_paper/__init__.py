"""vs_paper: variable-stiffness locomotion for the Unitree Go2 in MuJoCo MJX (see README.md, docs/model.md)."""
import contextlib as _contextlib
import io as _io
import logging as _logging

_logging.getLogger("mujoco").setLevel(_logging.ERROR)

#: lines mujoco.mjx prints (with print, not logging or warnings) when the optional warp-lang GPU backend
#: is absent; vs_paper uses the JAX backend only, so they are noise in every log and executed notebook
_WARP_NOISE = ("Failed to import warp:", "Failed to import mujoco_warp:")


def _import_mjx_quietly() -> None:
    buf = _io.StringIO()
    with _contextlib.redirect_stdout(buf):
        import mujoco.mjx  # noqa: F401  (mujoco/mjx/warp/__init__.py prints the lines above)
    for line in buf.getvalue().splitlines():  # anything else mjx prints still reaches the user
        if not line.startswith(_WARP_NOISE):
            print(line)


_import_mjx_quietly()

from vs_paper.env import EnvConfig, eval_config, make_env  # noqa: E402
from vs_paper.stiffness import MODES, stiffness_from_action  # noqa: E402

__all__ = ["EnvConfig", "MODES", "eval_config", "make_env", "stiffness_from_action"]
