"""A policy's own settings: what may differ between the policies that one training program steps side by
side, in one record (docs/model.md §9.5). The shared :class:`~vs_paper.env.EnvConfig` holds only what all
members of a program share; each member's :class:`PolicySettings` becomes its :class:`~vs_paper.env.Task`
(:meth:`vs_paper.env.Go2Env.task_for`) and is saved in its folder as ``policy.json``
(:func:`vs_paper.checkpoint.read_settings` reads it, or derives it from the files of a folder saved before).

A run's overrides (``--set``, an arm's fields, a preset) name these fields as they are named here, except
``kp_limit_units``, which they name ``reward_params.kp_limit_units`` (:data:`OVERRIDE_NAMES`): it is a
reward setting, and that is where a reader of the reward looks for it.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal, Mapping

from vs_paper import config


@dataclass(frozen=True)
class PolicySettings:
    """One policy's own settings; ``mode`` None in a run's defaults, which each member completes."""

    mode: Any = None
    """The stiffness mode (:mod:`vs_paper.stiffness`): a registered mode's name, or a
    :class:`~vs_paper.stiffness.StiffnessMode` of a user's script; how the policy's actions set Kp and Kd."""
    blind: bool = False
    """Zero the base linear velocity observation (hardware policies; docs/model.md §11). A blind policy is
    named ``<MODE>_blind`` (:func:`vs_paper.policies.policy_name`)."""
    saturate_kp: bool = True
    """Saturate a variable mode's Kp at its range ([20, 60] N·m/rad) before the PD law (ours, docs/model.md
    §12 #35). False = the authors' code: Kp unbounded, so a Gaussian action sample can take it outside the
    range, and a Kp ≤ 0 ends the episode as a termination with that step's reward 0 and the robot back at
    the start state (their NaN path, made explicit: no NaN enters the state; metric ``kp_nonpositive``)."""
    kp_limit_units: Literal["nm_per_rad", "p_gain"] = "p_gain"
    """Units of the Kp part of the ``limits`` reward term: "nm_per_rad" = Kp's excess over its range in
    N·m/rad, as the authors' code charges it; "p_gain" = that excess divided by p_gain (1/40 of theirs for
    p_gain 40), what the committed policies were trained with (docs/model.md §12 #39)."""

    def __post_init__(self):
        config.check_choices(self)
        for name in ("blind", "saturate_kp"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"PolicySettings.{name}={getattr(self, name)!r}: want true or false")

    @property
    def name(self) -> str:
        """The policy's (folder) name: ``PLS``, ``PLS_blind``."""
        from vs_paper.policies import policy_name

        return policy_name(self.mode_name, self.blind)

    @property
    def mode_name(self) -> str:
        if self.mode is None:
            raise ValueError("these PolicySettings are a run's defaults: give them a mode (dataclasses.replace)")
        return getattr(self.mode, "name", self.mode)

    def to_dict(self) -> dict:
        """As ``policy.json`` holds them (the mode by its name)."""
        return {**{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}, "mode": self.mode_name}


#: the run's override names of the fields (``--set``, arms, presets, meta.json's ``arm_overrides``) -> field
OVERRIDE_NAMES = {"blind": "blind", "saturate_kp": "saturate_kp", "reward_params.kp_limit_units": "kp_limit_units"}


def split_overrides(overrides: Mapping[str, Any]) -> tuple[dict, dict]:
    """``(the rest, {field: value})``: the overrides that name a :class:`PolicySettings` field, taken out."""
    mine = {OVERRIDE_NAMES[k]: v for k, v in overrides.items() if k in OVERRIDE_NAMES}
    return {k: v for k, v in overrides.items() if k not in OVERRIDE_NAMES}, mine


def with_overrides(settings: PolicySettings, overrides: Mapping[str, Any]) -> PolicySettings:
    """``settings`` with ``overrides`` (override names, :data:`OVERRIDE_NAMES`) applied, types checked."""
    _, mine = split_overrides(overrides)
    return config.replace(settings, mine) if mine else settings


def as_overrides(settings: PolicySettings) -> dict:
    """The fields but ``mode`` under their override names: what :func:`with_overrides` takes back."""
    return {k: getattr(settings, f) for k, f in OVERRIDE_NAMES.items()}


def from_dict(d: Any, where: str) -> PolicySettings:
    """A saved ``policy.json``'s settings, or an error naming ``where`` and the field."""
    if not isinstance(d, dict):
        raise ValueError(f"{where}: want an object of policy settings, got {type(d).__name__}")
    unknown = sorted(set(d) - {f.name for f in dataclasses.fields(PolicySettings)})
    if unknown:
        raise ValueError(f"{where}: unknown policy settings {unknown}; valid: "
                         f"{[f.name for f in dataclasses.fields(PolicySettings)]}")
    if not isinstance(d.get("mode"), str):
        raise ValueError(f"{where}: mode is {d.get('mode')!r}, not a mode's name")
    try:
        return PolicySettings(**d)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from None


def of(policy) -> PolicySettings:
    """``policy`` as settings: a :class:`PolicySettings` as it is, a mode (a registered mode's name or a
    :class:`~vs_paper.stiffness.StiffnessMode`) with the default settings."""
    if isinstance(policy, PolicySettings):
        return policy
    return PolicySettings(mode=policy)
