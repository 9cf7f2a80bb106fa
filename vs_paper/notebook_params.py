"""The notebooks' parameters: each one's defaults (full and smoke run), the types its ``parameters`` cell
declares, and the check of what a run is given against both, before any work starts.

Layering: below :mod:`vs_paper.pipeline`, whose notebooks call :func:`notebook_params` first.
"""
from __future__ import annotations

import ast
import functools
import math
import types
import typing
from pathlib import Path

from vs_paper import outputs, paper, stiffness

#: each notebook's parameters: (full run, smoke run). A parameter a notebook leaves at None takes the
#: value here, so ``papermill -p smoke True -p figures_dir X`` keeps X. Paths are from the repo root.
NOTEBOOK_DEFAULTS: dict[str, dict[str, tuple]] = {
    "01_train": {},  # full run: TrainConfig's defaults (config.py); smoke: config.SMOKE's 3 iterations
    "02_tracking": {"modes": (paper.MODES, paper.MODES), "seconds": (8.0, 0.5),
                    # the slow-command protocol: every policy, 6 segments of 2.5 s (smoke: 0.1 s, the same code path)
                    "slow_modes": (paper.POLICIES, paper.POLICIES), "slow_segment_s": (2.5, 0.1)},
    "03_push": {"modes": (paper.MODES, paper.MODES), "n_trials": (2000, 16), "batch": (1000, 16), "recording": (True, True),
                # the push recording's timing [s]: the default one, and a 0.4 s one on the same code path in smoke runs
                "recording_times": ({}, {"push_time": 0.2, "before": 0.2, "after": 0.2})},
    "04_cot": {},
    "05_sim2real_export": {"modes": (paper.POLICIES, paper.POLICIES), "seconds": (8.0, 0.3), "video": (True, True),
                           # the GIF's length [s]: a 0.4 s one on the same code path in smoke runs
                           "video_seconds": (4.0, 0.4),
                           "export_root": ("data/export", "out/smoke/export")},
    "06_report": {},
}
_PATHS = {"policy_root": ("data/policies", "out/smoke/policies"), "figures_dir": ("figures", "out/smoke/figures")}
_PATH_PARAMS = ("policy_root", "figures_dir", "export_root", "out")


def notebook_params(notebook: str, smoke: bool = False, **given) -> types.SimpleNamespace:
    """The parameters of ``notebook`` (e.g. ``"02_tracking"``), checked before any work starts.

    Each ``given`` one must be declared in the notebook's ``parameters`` cell and have its declared type
    (:func:`declared_parameters`; ints pass for floats, a list or tuple for a list) and a sensible value
    (mode names that exist, counts >= 1, durations > 0); else a ValueError names the parameter. Those
    that are not None are used as given, the others come from :data:`NOTEBOOK_DEFAULTS` (smoke or full).
    Relative paths are made absolute from the repo root, so a notebook runs from any working directory
    (``make lab``)."""
    declared = declared_parameters(notebook)
    given = {"smoke": smoke, **given}
    for name, value in given.items():
        given[name] = _check_parameter(notebook, name, value, declared)
    smoke = given.pop("smoke")
    table = {**_PATHS, **NOTEBOOK_DEFAULTS[notebook]}
    unknown = sorted(set(given) - set(table) - set(_PATH_PARAMS) - set(declared))
    if unknown:
        raise ValueError(f"{notebook}: no defaults for {unknown}; known: {sorted(table)}")
    out = {k: v[1 if smoke else 0] for k, v in table.items()}
    out.update({k: v for k, v in given.items() if v is not None or k not in out})  # e.g. out=None: the default
    for k in _PATH_PARAMS:
        if out.get(k):
            out[k] = outputs.ROOT / Path(out[k]) if not Path(out[k]).is_absolute() else Path(out[k])
    for name in ("modes", "slow_modes"):
        if name in out:
            out[name] = tuple(out[name])
            if given.get(name) is not None:
                _check_policy_names(notebook, out[name], out["policy_root"], name)
    return types.SimpleNamespace(smoke=smoke, **out)


@functools.cache
def declared_parameters(notebook: str) -> dict[str, typing.Any]:
    """``{name: type}`` of the ``parameters`` cell of ``notebooks/<notebook>.py``, from its annotations
    (``n_trials: Optional[int] = None``): the one declaration that ``papermill --help-notebook`` lists
    and :func:`notebook_params` checks against."""
    path = outputs.ROOT / "notebooks" / f"{notebook}.py"
    src = path.read_text()
    marker = '# %% tags=["parameters"]'
    if marker not in src:
        raise ValueError(f"{path}: no cell tagged parameters ({marker})")
    cell = src.split(marker, 1)[1].split("\n# %%", 1)[0]
    names = {"Optional": typing.Optional, "list": list, "dict": dict, "str": str, "int": int, "float": float,
             "bool": bool}
    out = {}
    for node in ast.parse(cell).body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            # S307: a type annotation of our own notebooks, evaluated with no builtins and only the type names
            out[node.target.id] = eval(compile(ast.Expression(node.annotation), str(path), "eval"),  # noqa: S307
                                       {"__builtins__": {}}, names)
        elif isinstance(node, ast.Assign):
            raise ValueError(f"{path}: parameter {ast.unparse(node.targets[0])} has no type annotation")
    return out


def _type_name(hint) -> str:
    return str(hint).replace("typing.", "").replace("<class '", "").replace("'>", "")


def _positive(v) -> bool:
    return v > 0 and math.isfinite(v)


#: value checks beyond the type: (test, what the value must be)
_VALUE_CHECKS = {
    "n_trials": (_positive, "an integer >= 1"), "batch": (_positive, "an integer >= 1"),
    "num_envs": (_positive, "an integer >= 1"), "num_timesteps": (_positive, "an integer >= 1"),
    "seconds": (_positive, "a number of seconds > 0"),
    "video_seconds": (_positive, "a number of seconds > 0"), "seed": (lambda v: v >= 0, "an integer >= 0"),
    "slow_segment_s": (_positive, "a number of seconds > 0"),
}


def _check_parameter(notebook: str, name: str, value, declared: dict):
    """``value`` as parameter ``name`` of ``notebook`` declares it, or a ValueError naming it."""
    from vs_paper import config

    where = f"{notebook} parameter {name}"
    if name not in declared:
        raise ValueError(f"{where}: not declared in the parameters cell of notebooks/{notebook}.py "
                         f"(declared: {sorted(declared)})")
    hint = declared[name]
    try:
        value = config.coerce(value, hint, where)
    except TypeError:
        hint_txt = _type_name(hint)
        tip = (" (papermill -p passes a single value: give a list with -y, e.g. -y 'modes: [PLS, HJLS]')"
               if "list" in hint_txt and isinstance(value, str) else "")
        raise ValueError(f"{where} = {value!r} ({type(value).__name__}): the notebook declares {hint_txt}{tip}") from None
    if value is None:
        return value
    if name in _VALUE_CHECKS and not _VALUE_CHECKS[name][0](value):
        raise ValueError(f"{where} = {value!r}: want {_VALUE_CHECKS[name][1]}")
    if name == "mode":
        try:
            stiffness.get_mode(value)
        except ValueError as e:
            raise ValueError(f"{where}: {value!r} is not a known mode ({e})") from None
    if name in ("modes", "slow_modes") and not value:
        raise ValueError(f"{where}: empty; give at least one, e.g. {list(paper.MODES[:2])}")
    return value


def _check_policy_names(notebook: str, modes, policy_root: Path, param: str = "modes") -> None:
    """Each of ``modes`` must be a policy of a registered mode (``PLS``, ``PLS_blind``) or have a folder
    under ``policy_root`` (a grouping of one's own, defined in its meta.json)."""
    from vs_paper.policies import policy_spec

    for m in modes:
        if Path(policy_root, m).is_dir():
            continue
        try:
            policy_spec(m)
        except ValueError as e:
            raise ValueError(f"{notebook} parameter {param}: {m!r} is not a known policy and has no folder under "
                             f"{policy_root} ({e})") from None
