"""A training run's configs, built in one place for the CLI (and so the GPU jobs), the notebooks and
:func:`vs_paper.training.trainer.train_many`.

* :func:`configs_from`: ``(EnvConfig, TrainConfig, PolicySettings)`` from layers of overrides (a
  notebook's parameters, ``--set``, an arm's fields); the PolicySettings are the run's defaults for its
  policies' own settings (:mod:`vs_paper.policy_settings`), which each policy completes with its mode;
* :func:`assignments`: ``FIELD=VALUE`` texts (``--set``, ``--arm NAME FIELD=VALUE``) as overrides;
* :func:`arm_configs`: each arm's configs, checked against what one program can vary between members;
* :func:`saved_base`: the configs a resume starts from, read from the run's folders;
* :func:`run_configs`: all of it, as the CLI asks for a run.

Layering: below resume, many and train, which all build their configs with it.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

from vs_paper import checkpoint, config, policy_settings
from vs_paper.config import TrainConfig
from vs_paper.env import EnvConfig
from vs_paper.policy_settings import OVERRIDE_NAMES, PolicySettings


#: the length of a run can be given either way; a later override of one replaces the other
_LENGTH = ("num_iterations", "num_timesteps")


def override_names() -> list[str]:
    """Every name :func:`configs_from` accepts: TrainConfig and EnvConfig fields (nested ones dotted,
    e.g. ``domain_rand.enabled``), a policy's own settings (:data:`vs_paper.policy_settings.OVERRIDE_NAMES`)
    and ``num_timesteps``."""
    return (config.field_names(TrainConfig) + config.field_names(EnvConfig) + list(OVERRIDE_NAMES)
            + ["num_timesteps"])


class Configs(NamedTuple):
    """A run's configs: the env's and PPO's, and the defaults of its policies' own settings (no mode)."""

    env: EnvConfig
    train: TrainConfig
    policy: PolicySettings


#: override names that earlier code took -> today's: the fields vs_paper.checkpoint reads under their old names
RENAMED = {**checkpoint.RENAMED_TRAIN_FIELDS, **checkpoint.RENAMED_ENV_FIELDS, **checkpoint.RENAMED_SETTINGS}


def configs_from(*overrides: Mapping[str, Any] | None, env_config: EnvConfig | None = None,
                 train_config: TrainConfig | None = None, policy: PolicySettings | None = None) -> Configs:
    """:class:`Configs` with override dicts applied in order (a later one wins; None values are skipped,
    so an unset notebook parameter keeps the earlier value) over ``env_config``, ``train_config`` and
    ``policy`` (default: the defaults).

    Keys: any TrainConfig field (``num_envs``), any EnvConfig field (``contacts``), nested fields dotted
    (``domain_rand.enabled``, ``push.enabled``), a policy's own setting (``blind``, ``saturate_kp``,
    ``reward_params.kp_limit_units``), or ``num_timesteps`` [env steps], which sets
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
    merged, own = policy_settings.split_overrides(merged)
    env_names = {f.name for f in dataclasses.fields(EnvConfig)}
    env_over = {k: v for k, v in merged.items() if k.split(".")[0] in env_names}
    train_over = {k: v for k, v in merged.items() if k not in env_over}
    unknown = [k for k in train_over if k.split(".")[0] not in {f.name for f in dataclasses.fields(TrainConfig)}]
    renamed = {k: RENAMED[k] for k in unknown if k in RENAMED}
    if renamed:
        raise ValueError("renamed config fields: " + ", ".join(f"{k} is now {v}" for k, v in renamed.items()))
    if unknown:
        raise ValueError(f"unknown config fields {unknown}; valid: {override_names()}")
    tcfg = config.replace(train_config or TrainConfig(), train_over)
    if steps is not None:
        steps = config.coerce(steps, int, "num_timesteps")
        tcfg = dataclasses.replace(tcfg, num_iterations=max(1, steps // tcfg.steps_per_iteration))
    return Configs(config.replace(env_config or EnvConfig(), env_over), tcfg,
                   config.replace(policy or PolicySettings(), own))


def assignments(items: Sequence[str], flag: str = "--set") -> dict[str, Any]:
    """``["FIELD=VALUE", ...]`` as ``{field: value}`` (values parsed as :func:`vs_paper.config.parse_value`
    does: ``3e-4``, ``false``, ``nm_per_rad``); an item without ``=`` is a ValueError naming ``flag``."""
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ValueError(f"{flag} {item!r}: write FIELD=VALUE")
        out[key.strip()] = config.parse_value(value)
    return out


#: TrainConfig fields besides ``seed`` that may differ between the members of one program (each member's
#: parameters are initialized on their own)
PER_MEMBER_TRAIN_FIELDS = ("init_std",)


def arm_configs(arms: Mapping[str, Mapping[str, Any]] | None, env_config: EnvConfig, train_config: TrainConfig,
                policy: PolicySettings | None = None) -> dict[str | None, tuple[EnvConfig, TrainConfig, PolicySettings, dict]]:
    """``{arm: (EnvConfig, TrainConfig, PolicySettings, overrides)}`` of
    :func:`vs_paper.training.trainer.train_many`'s ``arms``, each arm's overrides (as :func:`configs_from`
    takes them) applied to the run's configs and policy defaults; ``{None: (env_config, train_config,
    policy, {})}`` without arms. One program steps every member with one env and one PPO, so an arm may
    change only a policy's own settings (but ``blind``: a policy's name says that, ``PLS_blind``) and
    :data:`PER_MEMBER_TRAIN_FIELDS`; anything else raises, naming the arm and the field."""
    policy = policy or PolicySettings()
    if not arms:
        return {None: (env_config, train_config, policy, {})}
    out = {}
    allowed = (set(OVERRIDE_NAMES) - {"blind"}) | set(PER_MEMBER_TRAIN_FIELDS)
    for arm, over in arms.items():
        if not arm or not str(arm).replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"arm name {arm!r}: use letters, digits, '_' and '-' (it names a folder)")
        over = dict(over or {})
        bad = sorted(k for k in over if k not in allowed)
        if bad:
            raise ValueError(f"arm {arm!r} sets {bad}, which one program cannot vary between its policies; "
                             f"an arm may set {sorted(allowed)} (run other changes as separate programs)")
        out[str(arm)] = (*configs_from(over, env_config=env_config, train_config=train_config, policy=policy), over)
    return out


def flat_fields(d: dict, prefix: str = "") -> dict:
    """A config's nested dict (:func:`vs_paper.checkpoint.config_to_dict`) as ``{dotted field: value}``."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flat_fields(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def override_values(*cfgs) -> dict:
    """``{override name: value}`` of configs and policy settings, as :func:`configs_from` names them: a
    config's fields dotted (:func:`flat_fields`), a :class:`PolicySettings`' under
    :data:`vs_paper.policy_settings.OVERRIDE_NAMES` (its mode left out)."""
    out = {}
    for c in cfgs:
        out.update(policy_settings.as_overrides(c) if isinstance(c, PolicySettings)
                   else flat_fields(checkpoint.config_to_dict(c)))
    return out


def run_folders(out: str | Path | None = None, out_root: str | Path | None = None, policies: Sequence[str] = (),
                seeds: Sequence[int] = (0,), arms: Mapping[str, Any] | None = None) -> dict[str | None, list[Path]]:
    """The policy folders of a run, per arm: ``{None: [out]}`` for one policy, else
    ``{arm: [<out_root>/[<arm>/]<policy>/seed<N>, ...]}`` (arm None without arms)."""
    if out is not None:
        return {None: [Path(out)]}
    return {arm: [Path(out_root) / (arm or "") / n / f"seed{s}" for s in seeds for n in policies]
            for arm in (list(arms) if arms else [None])}


def saved_base(folders: Mapping[str | None, Sequence[Path]], arms: Mapping[str, Mapping[str, Any]] | None = None,
               members: bool = False) -> dict:
    """``{"env_config", "train_config", "policy"}`` that a resume starts from: the configs (and the policy
    settings, without the mode) saved in the first of the run's ``folders`` (:func:`run_folders`) that has
    them, so that a setting not given keeps its saved value;
    ``{}`` without a saved run. ``members=True`` (a program of several policies): blindness and seed are
    each member's own (train_many sets them), and so are an arm's overrides: a field one arm overrides is
    taken from a folder of an arm that does not (an arm without overrides saved the run's own configs)."""
    over = {arm: dict((arms or {}).get(arm) or {}) for arm in folders}
    saved = {}
    for arm in sorted(folders, key=lambda x: len(over[x])):
        d = next((d for d in folders[arm] if (d / "env_config.json").is_file() and (d / "train_config.json").is_file()),
                 None)
        if d is not None:
            own = dataclasses.replace(checkpoint.read_settings(d, mode=""), mode=None)
            saved[arm] = (*checkpoint.read_configs(d), own)
    if not saved:
        return {}
    first = next(iter(saved))
    env_saved, train_saved, own_saved = saved[first]
    for field in over[first]:
        donor = next((arm for arm in saved if field not in over[arm]), None)
        if donor is not None:
            value = override_values(*saved[donor])[field]
            env_saved, train_saved, own_saved = configs_from({field: value}, env_config=env_saved,
                                                             train_config=train_saved, policy=own_saved)
    return {"env_config": env_saved, "train_config": train_saved,
            "policy": dataclasses.replace(own_saved, blind=False) if members else own_saved}


class RunConfigs(NamedTuple):
    """A run's configs: the shared ones, its policies' default settings and each arm's (:func:`arm_configs`)."""

    env_config: EnvConfig
    train_config: TrainConfig
    policy: PolicySettings
    arms: dict


def run_configs(*overrides: Mapping[str, Any] | None, arms: Mapping[str, Mapping[str, Any]] | None = None,
                resume_from: Mapping[str | None, Sequence[Path]] | None = None, members: bool = False) -> RunConfigs:
    """The configs of a run as the CLI asks for one: ``overrides`` layered (:func:`configs_from`) over the
    defaults, or over the configs saved in ``resume_from`` (:func:`saved_base`) for a resume; checked
    (:meth:`TrainConfig.check`); and each arm's (:func:`arm_configs`). ``members``: a program of several
    policies (blindness is each policy's own, from its name). Raises ValueError or TypeError naming the field."""
    base = saved_base(resume_from, arms, members) if resume_from is not None else {}
    env_cfg, cfg, policy = configs_from(*overrides, **base)
    cfg.check()
    return RunConfigs(env_cfg, cfg, policy, arm_configs(arms, env_cfg, cfg, policy))
