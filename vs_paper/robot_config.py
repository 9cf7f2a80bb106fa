"""The deploy.json fields ``vs_paper.robot`` reads, each checked before anything is sent to a robot.

:func:`check` raises ``ValueError("<file>: <field> <what is wrong>")`` for the first field that is
missing, of the wrong type, not finite, of the wrong length or out of order (a range whose low end is
above its high end), so that ``vs_paper.robot`` refuses a bad file with one line naming the file and the
field, instead of a traceback from deep in the control loop or, worse, a wrong gain on the robot. The
layouts of the observation and the action against the network are :func:`vs_paper.deploy.check_deploy`'s.
"""
from __future__ import annotations

import math

N_JOINTS = 12


class _Bad(Exception):
    pass


def _get(cfg: dict, field: str):
    v = cfg
    for part in field.split("."):
        if not isinstance(v, dict) or part not in v:
            raise _Bad(f"{field} is missing")
        v = v[part]
    return v


def _number(v, field: str, lo: float | None = None, lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _Bad(f"{field} is {v!r}, not a finite number")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise _Bad(f"{field} is {v!r}, must be {'>' if lo_open else '>='} {lo:g}")
    return float(v)


def _numbers(v, field: str, n: int | None = N_JOINTS) -> list[float]:
    if not isinstance(v, list) or (n is not None and len(v) != n):
        raise _Bad(f"{field} must be a list of {n} numbers, got {v!r}"[:200])
    return [_number(x, f"{field}[{i}]") for i, x in enumerate(v)]


def _range(v, field: str, zero_inside: bool = False) -> None:
    lo, hi = _numbers(v, field, 2)
    if lo > hi:
        raise _Bad(f"{field} [{lo:g}, {hi:g}] is reversed: low end above high end")
    if zero_inside and not lo <= 0.0 <= hi:
        raise _Bad(f"{field} [{lo:g}, {hi:g}] must contain 0 (the sticks at rest)")


def _ranges(v, field: str) -> None:
    if not isinstance(v, list) or len(v) != N_JOINTS:
        raise _Bad(f"{field} must be {N_JOINTS} [low, high] pairs, got {v!r}"[:200])
    for i, pair in enumerate(v):
        _range(pair, f"{field}[{i}]")
        if pair[0] == pair[1]:
            raise _Bad(f"{field}[{i}] {pair} is empty")


def _joints(cfg: dict) -> None:
    order = _get(cfg, "joint_order")
    if not (isinstance(order, list) and len(order) == N_JOINTS and all(isinstance(n, str) for n in order)
            and len(set(order)) == N_JOINTS):
        raise _Bad(f"joint_order must be {N_JOINTS} distinct joint names, got {order!r}"[:200])
    index = _get(cfg, "sdk_motor_index")
    if not isinstance(index, dict):
        raise _Bad(f"sdk_motor_index must map each joint to its motor slot, got {index!r}"[:200])
    for name in order:
        slot = index.get(name)
        if isinstance(slot, bool) or not isinstance(slot, int) or not 0 <= slot < N_JOINTS:
            raise _Bad(f"sdk_motor_index.{name} is {slot!r}, not a motor slot 0-{N_JOINTS - 1}")
    if sorted(index[n] for n in order) != list(range(N_JOINTS)):
        raise _Bad(f"sdk_motor_index {index} is not a permutation of 0-{N_JOINTS - 1}"[:200])
    _numbers(_get(cfg, "default_joint_pos"), "default_joint_pos")
    _ranges(_get(cfg, "hard_joint_limits"), "hard_joint_limits")
    _ranges(_get(cfg, "soft_joint_limits"), "soft_joint_limits")


def _stiffness(cfg: dict) -> None:
    st = _get(cfg, "action.stiffness")
    kind = _get(cfg, "action.stiffness.kind")
    if kind == "fixed":
        for k in ("kp", "kd"):
            _number(_get(cfg, f"action.stiffness.{k}"), f"action.stiffness.{k}", lo=0.0)
        return
    if kind not in ("grouped", "outer"):
        raise _Bad(f"action.stiffness.kind is {kind!r}, not fixed, grouped or outer")
    _number(_get(cfg, "action.stiffness.p_gain"), "action.stiffness.p_gain", lo=0.0, lo_open=True)
    _number(_get(cfg, "action.stiffness.kd_factor"), "action.stiffness.kd_factor", lo=0.0)
    _range(_get(cfg, "action.stiffness.kp_range"), "action.stiffness.kp_range")
    if st["kp_range"][0] < 0:
        raise _Bad(f"action.stiffness.kp_range {st['kp_range']} reaches below 0 N·m/rad")
    rows = _get(cfg, "action.stiffness.membership")
    if not isinstance(rows, list) or not rows:
        raise _Bad(f"action.stiffness.membership must be a list of rows, got {rows!r}"[:200])
    for i, row in enumerate(rows):
        _numbers(row, f"action.stiffness.membership[{i}]")


def _check(cfg: dict) -> None:
    _number(_get(cfg, "control_dt"), "control_dt", lo=0.0, lo_open=True)
    _joints(cfg)
    for k in ("vx", "vy", "yaw_rate"):
        _range(_get(cfg, f"command_limits.{k}"), f"command_limits.{k}", zero_inside=True)
    _number(_get(cfg, "start.standup.kp"), "start.standup.kp", lo=0.0)
    _number(_get(cfg, "start.standup.kd"), "start.standup.kd", lo=0.0, lo_open=True)  # damping needs kd > 0
    _number(_get(cfg, "start.standup.duration_s"), "start.standup.duration_s", lo=0.0, lo_open=True)
    _number(_get(cfg, "start.standup.hold_s"), "start.standup.hold_s", lo=0.0)
    if not isinstance(_get(cfg, "observation.blind"), bool):
        raise _Bad(f"observation.blind is {cfg['observation']['blind']!r}, not true or false")
    if not isinstance(cfg.get("hardware_ready", False), bool):
        raise _Bad(f"hardware_ready is {cfg['hardware_ready']!r}, not true or false")
    _numbers(_get(cfg, "action.target_scale"), "action.target_scale")
    _stiffness(cfg)
    band = _get(cfg, "command_deadband")
    if not isinstance(band, dict):
        raise _Bad(f"command_deadband is {band!r}, not an object with speed_mps and yaw_rate"[:200])
    for k in ("speed_mps", "yaw_rate"):  # null: no slow speed was shown safe, the part is sent as given
        v = _get(cfg, f"command_deadband.{k}")
        if v is not None:
            _number(v, f"command_deadband.{k}", lo=0.0)


def check(cfg, where) -> None:
    """Raise ``ValueError("<where>: <field> ...")`` unless every field vs_paper.robot reads is usable."""
    if not isinstance(cfg, dict):
        raise ValueError(f"{where}: not a JSON object")
    try:
        _check(cfg)
    except _Bad as e:
        raise ValueError(f"{where}: {e}") from None
