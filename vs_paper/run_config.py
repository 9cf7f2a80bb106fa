"""A training run's ``(EnvConfig, TrainConfig)`` built from layers of overrides: one way for the
notebook, the CLI and scripts.

Layering: below resume, many and train, which all build their configs with it.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from vs_paper import config
from vs_paper.config import TrainConfig
from vs_paper.env import EnvConfig


#: the length of a run can be given either way; a later override of one replaces the other
_LENGTH = ("num_iterations", "num_timesteps")


def override_names() -> list[str]:
    """Every name :func:`configs_from` accepts: TrainConfig and EnvConfig fields (nested ones dotted,
    e.g. ``domain_rand.enabled``) and ``num_timesteps``."""
    return config.field_names(TrainConfig) + config.field_names(EnvConfig) + ["num_timesteps"]


def configs_from(*overrides: Mapping[str, Any] | None, env_config: EnvConfig | None = None,
                 train_config: TrainConfig | None = None) -> tuple[EnvConfig, TrainConfig]:
    """``(EnvConfig, TrainConfig)`` with override dicts applied in order (a later one wins; None values
    are skipped, so an unset notebook parameter keeps the earlier value).

    Keys: any TrainConfig field (``num_envs``), any EnvConfig field (``blind``), nested fields dotted
    (``domain_rand.enabled``, ``push.enabled``), or ``num_timesteps`` [env steps], which sets
    ``num_iterations = max(1, num_timesteps // (num_envs · unroll_length))`` with the final sizes.
    E.g. ``configs_from(SMOKE if smoke else None, {"seed": 1})``. Unknown names raise ValueError,
    values of the wrong type TypeError.
    """
    merged: dict[str, Any] = {}
    for layer in overrides:
        for k, v in (layer or {}).items():
            if v is None:
                continue
            if k in _LENGTH:
                for n in _LENGTH:
                    merged.pop(n, None)
            merged[k] = v
    steps = merged.pop("num_timesteps", None)
    env_names = {f.name for f in dataclasses.fields(EnvConfig)}
    env_over = {k: v for k, v in merged.items() if k.split(".")[0] in env_names}
    train_over = {k: v for k, v in merged.items() if k not in env_over}
    unknown = [k for k in train_over if k.split(".")[0] not in {f.name for f in dataclasses.fields(TrainConfig)}]
    if unknown:
        raise ValueError(f"unknown config fields {unknown}; valid: {override_names()}")
    tcfg = config.replace(train_config or TrainConfig(), train_over)
    if steps is not None:
        steps = config.coerce(steps, int, "num_timesteps")
        tcfg = dataclasses.replace(tcfg, num_iterations=max(1, steps // tcfg.steps_per_iteration))
    return config.replace(env_config or EnvConfig(), env_over), tcfg
