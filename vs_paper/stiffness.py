"""Stiffness modes: how the stiffness part of an action sets each joint's Kp and Kd (docs/model.md §3.2-3.4).

An action is ``a ∈ R^(12 + k)``: 12 joint-target components (see :mod:`vs_paper.control`) followed by
``k`` stiffness components. A mode lists, by joint name, which stiffness component sets which joint:

* fixed (P20, P50): k = 0, Kp = const, Kd = 1.0 (the code's d_gain; docs/model.md §3.4).
* grouped (PJS, PLS, IJS): every joint belongs to exactly one group g;
  Kp_j = p_gain · (1 + 0.5·a[12 + g])                                            [N·m/rad]
* outer product (HJLS): groups over legs (rows) and over joint types (columns), each joint in one
  row and one column; l, c = 0.5·a + 0.5 ∈ [0, 1] and Kp_j = p_gain · (0.5 + l_row(j)·c_col(j)).

Variable modes use p_gain = 40 so Kp spans [20, 60] for actions in [−1, 1] (paper; docs/model.md §3.3).
A Gaussian training sample can leave that range: by default Kp saturates at it for the physics; the
authors' code leaves it unbounded (``PolicySettings.saturate_kp``, docs/model.md §12 #35, §13.3). Kd = 0.2·√Kp (paper Eq. 4).
:func:`raw_kp_params` is the one Kp law; everything else (:func:`raw_kp`, :func:`stiffness_from_action`,
the env) goes through it.

Define a new grouping in a few lines::

    my = grouped("FRONT_REAR", {"front": ["FR_hip", "FR_thigh", ...], "rear": [...]})
    register(my)
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal, Mapping, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from vs_paper.config import check_choices
from vs_paper.go2 import JOINT_GROUPS, JOINT_NAMES, LEGS, NUM_JOINTS

P_GAIN_VIC = 40.0  # [N·m/rad] centre of the variable range
KP_RANGE = (20.0, 60.0)  # [N·m/rad] = p_gain · [0.5, 1.5]
KD_FACTOR = 0.2  # Kd = 0.2 · sqrt(Kp)
D_GAIN_FIXED = 1.0  # [N·m·s/rad] fixed-gain baselines


@dataclass(frozen=True, eq=False)
class StiffnessMode:
    """A stiffness grouping. Build with :func:`fixed`, :func:`grouped` or :func:`outer`."""

    name: str
    """Registry name, e.g. "PLS" (what ``make_env`` and the policy folders use)."""
    kind: Literal["fixed", "grouped", "outer"]
    """How stiffness actions set Kp: none (fixed gains), one group per joint, or a row × column product."""
    group_names: tuple[str, ...] = ()
    """Name of each stiffness component (outer: rows then columns)."""
    membership: np.ndarray = field(default_factory=lambda: np.zeros((0, NUM_JOINTS), np.float32), repr=False)
    """[k, 12] 0/1 matrix: stiffness component -> joints it sets (grouped), or rows then columns (outer)."""
    n_rows: int = 0
    """Outer product: the first n_rows components are row groups."""
    fixed_kp: float = 0.0
    """[N·m/rad] Kp of a fixed mode."""
    fixed_kd: float = 0.0
    """[N·m·s/rad] Kd of a fixed mode."""
    p_gain: float = P_GAIN_VIC
    """[N·m/rad] centre of a variable mode's Kp range."""
    kp_range: tuple[float, float] = KP_RANGE
    """[N·m/rad] Kp range of a variable mode: the limit penalty charges Kp outside it, and the physics saturates
    Kp to it unless ``PolicySettings.saturate_kp`` is False."""

    def __post_init__(self):
        check_choices(self)

    @property
    def num_stiffness(self) -> int:
        return int(self.membership.shape[0])

    @property
    def action_size(self) -> int:
        return NUM_JOINTS + self.num_stiffness

    @property
    def variable(self) -> bool:
        return self.kind != "fixed"


def _membership(groups: Mapping[str, Sequence[str]], what: str) -> tuple[tuple[str, ...], np.ndarray]:
    names = tuple(groups)
    w = np.zeros((len(names), NUM_JOINTS), np.float32)
    for gi, g in enumerate(names):
        for j in groups[g]:
            if j not in JOINT_NAMES:
                raise ValueError(f"{what}: unknown joint {j!r} in group {g!r}; joints are {JOINT_NAMES}")
            w[gi, JOINT_NAMES.index(j)] += 1
    cover = w.sum(axis=0)
    if not np.all(cover == 1):
        missing = [JOINT_NAMES[i] for i in np.flatnonzero(cover == 0)]
        twice = [JOINT_NAMES[i] for i in np.flatnonzero(cover > 1)]
        raise ValueError(f"{what}: every joint must be in exactly one group; missing {missing}, repeated {twice}")
    return names, w


def fixed(name: str, kp: float, kd: float = D_GAIN_FIXED) -> StiffnessMode:
    """A fixed-gain position mode (no stiffness actions)."""
    return StiffnessMode(name=name, kind="fixed", fixed_kp=float(kp), fixed_kd=float(kd))


def grouped(name: str, groups: Mapping[str, Sequence[str]], p_gain: float = P_GAIN_VIC) -> StiffnessMode:
    """One stiffness action per group; ``groups`` maps group name -> joint names covering all 12 once."""
    names, w = _membership(groups, name)
    return StiffnessMode(name=name, kind="grouped", group_names=names, membership=w, p_gain=p_gain,
                         kp_range=(0.5 * p_gain, 1.5 * p_gain))


def outer(name: str, rows: Mapping[str, Sequence[str]], cols: Mapping[str, Sequence[str]],
          p_gain: float = P_GAIN_VIC) -> StiffnessMode:
    """Outer-product grouping: Kp_j = p_gain·(0.5 + l_row(j)·c_col(j)); rows and cols each cover all joints."""
    rn, rw = _membership(rows, f"{name} rows")
    cn, cw = _membership(cols, f"{name} columns")
    return StiffnessMode(name=name, kind="outer", group_names=rn + cn, membership=np.concatenate([rw, cw]),
                         n_rows=len(rn), p_gain=p_gain, kp_range=(0.5 * p_gain, 1.5 * p_gain))


#: the fields of a mode's definition (:func:`definition`): what meta.json stores of the mode it was trained with
DEFINITION_FIELDS = ("name", "kind", "group_names", "membership", "n_rows", "fixed_kp", "fixed_kd", "p_gain", "kp_range")


def definition(mode: str | StiffnessMode) -> dict:
    """``mode`` in JSON types (membership as 0/1 lists): what a policy's meta.json records, so that the
    policy loads in a process where the mode is not registered (:func:`from_definition`)."""
    m = get_mode(mode)
    return {"name": m.name, "kind": m.kind, "group_names": list(m.group_names),
            "membership": np.asarray(m.membership).astype(int).tolist(), "n_rows": int(m.n_rows),
            "fixed_kp": float(m.fixed_kp), "fixed_kd": float(m.fixed_kd), "p_gain": float(m.p_gain),
            "kp_range": [float(x) for x in m.kp_range]}


def from_definition(d: dict, where: str = "mode definition") -> StiffnessMode:
    """The :class:`StiffnessMode` of a :func:`definition`, checked as :func:`fixed`, :func:`grouped` and
    :func:`outer` check a new grouping; a missing or malformed field raises ValueError naming ``where``."""
    missing = [k for k in DEFINITION_FIELDS if k not in d]
    if missing:
        raise ValueError(f"{where}: the stiffness mode definition lacks {missing}; it has {sorted(d)}")
    name, kind, k, n_rows = d["name"], d["kind"], len(d["group_names"]), d["n_rows"]
    try:
        w = np.asarray(d["membership"], np.float32) if k else np.zeros((0, NUM_JOINTS), np.float32)
    except (TypeError, ValueError):  # ragged or not numbers
        w = np.zeros((0,))
    if (w.shape != (k, NUM_JOINTS) or not np.isin(w, (0.0, 1.0)).all() or not isinstance(n_rows, int)
            or not 0 <= n_rows <= k):
        raise ValueError(f"{where}: mode {name!r} has {k} group names, a {w.shape[0]}-row membership and n_rows "
                         f"{n_rows!r}; want one 0/1 row of {NUM_JOINTS} joints per group and 0 <= n_rows <= groups")
    def groups(rows, names):
        return {g: [JOINT_NAMES[j] for j in np.flatnonzero(r)] for g, r in zip(names, rows)}
    names = tuple(d["group_names"])
    if kind == "fixed":
        if k:
            raise ValueError(f"{where}: fixed mode {name!r} has stiffness groups {list(names)}")
        m = fixed(name, d["fixed_kp"], d["fixed_kd"])
    elif kind == "grouped":
        m = grouped(name, groups(w, names), d["p_gain"])
    elif kind == "outer":
        m = outer(name, groups(w[:n_rows], names[:n_rows]), groups(w[n_rows:], names[n_rows:]), d["p_gain"])
    else:
        raise ValueError(f"{where}: mode {name!r} has kind {kind!r}; valid: fixed, grouped, outer")
    return dataclasses.replace(m, fixed_kp=float(d["fixed_kp"]), fixed_kd=float(d["fixed_kd"]),
                               p_gain=float(d["p_gain"]), kp_range=tuple(float(x) for x in d["kp_range"]))


def ensure_registered(d: dict, where: str = "mode definition") -> StiffnessMode:
    """The mode of the :func:`definition` ``d``: registered now if its name is not; if a mode of that name
    is registered, it must be this very definition (else ValueError naming ``where``)."""
    m = from_definition(d, where)
    if m.name not in _REGISTRY:
        return register(m)
    if definition(_REGISTRY[m.name]) != definition(m):
        raise ValueError(f"{where}: mode {m.name!r} differs from the registered mode of that name "
                         f"(saved {definition(m)}, registered {definition(_REGISTRY[m.name])}); register the "
                         "saved one under another name, or load in a process that does not register its own")
    return _REGISTRY[m.name]


_BY_LEG = {leg: [f"{leg}_{g}" for g in JOINT_GROUPS] for leg in LEGS}
_BY_TYPE = {g: [f"{leg}_{g}" for leg in LEGS] for g in JOINT_GROUPS}

_REGISTRY: dict[str, StiffnessMode] = {}


def register(mode: StiffnessMode) -> StiffnessMode:
    """Add a mode to :data:`MODES` so that ``make_env(mode.name)`` finds it."""
    _REGISTRY[mode.name] = mode
    MODES[mode.name] = mode.action_size
    return mode


#: mode name -> policy action dimension
MODES: dict[str, int] = {}
for _m in (
    fixed("P20", 20.0),
    fixed("P50", 50.0),
    grouped("PJS", _BY_TYPE),  # 15: hip, thigh, calf
    grouped("PLS", _BY_LEG),  # 16: FR, FL, RR, RL
    grouped("IJS", {j: [j] for j in JOINT_NAMES}),  # 24
    outer("HJLS", _BY_LEG, _BY_TYPE),  # 19: legs (4) then joint types (3)
):
    register(_m)


def get_mode(mode: str | StiffnessMode) -> StiffnessMode:
    """Look a mode up by name (or pass a mode through); raises with the valid names otherwise."""
    if isinstance(mode, StiffnessMode):
        return mode
    if mode not in _REGISTRY:
        raise ValueError(f"unknown stiffness mode {mode!r}; valid modes: {sorted(_REGISTRY)}")
    return _REGISTRY[mode]


def raw_kp(mode: str | StiffnessMode, action):
    """Kp before saturating at the mode's range, ``[..., 12]`` [N·m/rad]; used by the limit penalty."""
    m = get_mode(mode)
    action = jnp.asarray(action, jnp.float32)
    if action.shape[-1] != m.action_size:
        raise ValueError(f"mode {m.name} takes actions of size {m.action_size} (12 targets + "
                         f"{m.num_stiffness} stiffness), got shape {action.shape}")
    return raw_kp_params(mode_params(m), action)


def stiffness_from_action(mode: str | StiffnessMode, action, saturate: bool = True):
    """Joint gains from a raw policy action.

    Args:
      mode: mode name (see :data:`MODES`) or a :class:`StiffnessMode`.
      action: ``[..., 12 + k]`` raw action (targets first, stiffness last).
      saturate: saturate a variable mode's Kp at its ``kp_range`` (ours); False = the authors' unbounded Kp
        (see :func:`gains_from_raw`).
    Returns:
      ``(kp, kd)``, each ``[..., 12]`` in joint order: Kp [N·m/rad], Kd [N·m·s/rad].
    """
    m = get_mode(mode)
    return gains_from_raw(mode_params(m), raw_kp(m, action), saturate)


# ---- a mode as arrays: one program can step several modes side by side (vmap over modes) ----------
class ModeParams(NamedTuple):
    """A stiffness mode as arrays, padded to ``S`` stiffness components; see :func:`mode_params`.

    Padded components set no joint and are masked out of the action (``act_mask`` 0), so a mode padded
    to a larger action behaves exactly as the unpadded one.
    """

    membership: jax.Array  # [S, 12] 0/1: component -> joints it sets (outer: rows then columns)
    row: jax.Array  # [S] 1 for the outer product's row components
    act_mask: jax.Array  # [12 + S] 1 for the mode's own action components
    grouped: jax.Array  # [] 1 for grouped modes
    outer: jax.Array  # [] 1 for outer-product modes
    variable: jax.Array  # [] 1 for modes whose actions set Kp (grouped or outer), 0 for fixed gains
    fixed_kp: jax.Array  # [] [N·m/rad] (fixed modes)
    fixed_kd: jax.Array  # [] [N·m·s/rad] (fixed modes)
    p_gain: jax.Array  # [] [N·m/rad] (fixed modes: = fixed_kp, so Kp / p_gain = 1)
    kp_range: jax.Array  # [2] [N·m/rad] allowed Kp (fixed modes: [fixed_kp, fixed_kp])


def mode_params(mode: str | StiffnessMode, action_size: int | None = None) -> ModeParams:
    """:class:`ModeParams` of ``mode`` for actions of ``action_size`` (default: the mode's own)."""
    m = get_mode(mode)
    a = m.action_size if action_size is None else int(action_size)
    if a < m.action_size:
        raise ValueError(f"mode {m.name} needs actions of size >= {m.action_size}, asked to pad to {a}")
    s = a - NUM_JOINTS
    w = np.zeros((s, NUM_JOINTS), np.float32)
    w[: m.num_stiffness] = m.membership
    row = np.zeros(s, np.float32)
    row[: m.n_rows] = 1.0
    mask = np.zeros(a, np.float32)
    mask[: m.action_size] = 1.0
    fixed = m.kind == "fixed"
    p_gain = m.fixed_kp if fixed else m.p_gain
    rng = (m.fixed_kp, m.fixed_kp) if fixed else m.kp_range
    def f(x):
        return jnp.asarray(x, jnp.float32)
    return ModeParams(membership=f(w), row=f(row), act_mask=f(mask), grouped=f(m.kind == "grouped"),
                      outer=f(m.kind == "outer"), variable=f(m.variable), fixed_kp=f(m.fixed_kp),
                      fixed_kd=f(m.fixed_kd), p_gain=f(p_gain), kp_range=f(rng))


def raw_kp_params(mp: ModeParams, action):
    """Kp of ``action`` ``[..., 12 + S]`` before any saturation, ``[..., 12]`` [N·m/rad]: the one Kp law
    (grouped, outer product or fixed), for a mode given as :class:`ModeParams`."""
    s = action[..., NUM_JOINTS:] * mp.act_mask[NUM_JOINTS:]
    grouped = mp.p_gain * (1.0 + 0.5 * (s @ mp.membership))
    u = 0.5 * s + 0.5
    rows = (u * mp.row) @ mp.membership
    cols = (u * (1.0 - mp.row) * mp.act_mask[NUM_JOINTS:]) @ mp.membership
    outer_kp = mp.p_gain * (0.5 + rows * cols)
    fixed = jnp.broadcast_to(mp.fixed_kp, grouped.shape)
    return jnp.where(mp.grouped > 0, grouped, jnp.where(mp.outer > 0, outer_kp, fixed))


def gains_from_raw(mp: ModeParams, raw, saturate: bool | jax.Array = True):
    """``(kp, kd)``, each ``[..., 12]``, from the raw Kp ``[..., 12]`` [N·m/rad] of :func:`raw_kp_params`.

    Variable modes: Kp saturated at ``kp_range`` when ``saturate`` (ours, docs/model.md §12 #35), and
    Kd = 0.2·√max(Kp, 0). Unbounded (the authors' code), a Kp ≤ 0 gets Kd 0 here instead of their NaN;
    the env ends such an episode (``PolicySettings.saturate_kp``). Fixed modes: the mode's Kp and Kd. ``saturate``: a
    bool, or a ``[]`` array (1 saturates; the env's per-policy ``Task.saturate_kp``)."""
    variable = mp.variable > 0
    kp = jnp.where(variable & (jnp.asarray(saturate) > 0), jnp.clip(raw, mp.kp_range[0], mp.kp_range[1]), raw)
    kd = jnp.where(variable, KD_FACTOR * jnp.sqrt(jnp.maximum(kp, 0.0)), mp.fixed_kd)
    return kp, kd


def stiffness_from_params(mp: ModeParams, action, saturate: bool = True):
    """:func:`stiffness_from_action` for a mode given as :class:`ModeParams`: ``(kp, kd)``, each ``[..., 12]``."""
    return gains_from_raw(mp, raw_kp_params(mp, action), saturate)
