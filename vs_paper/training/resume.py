"""Resuming a run: its saved configs against the ones given now and the state it starts from (docs/model.md
§9.4; the configs a resume from the command line starts from: :func:`vs_paper.run_config.saved_base`).

Layering: below train and many, which both start their runs with :func:`start_state`.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import jax.numpy as jnp

from vs_paper import checkpoint, metrics
from vs_paper.config import TrainConfig
from vs_paper.policy_settings import OVERRIDE_NAMES
from vs_paper.run_config import override_names, override_values


#: TrainConfig fields a resume may change without naming them: how long and how the run is driven, not
#: what it learns (gpu.sh passes its own --iterations, --time-budget and --checkpoint-every each time)
RUN_CONTROL = ("num_iterations", "time_budget_s", "checkpoint_every", "devices")


def config_changes(saved, given) -> dict[str, tuple]:
    """``{dotted field: (saved value, given value)}`` where two configs (or tuples of configs, e.g.
    ``(EnvConfig, TrainConfig)``) differ, in the names of ``--set`` (``domain_rand.enabled``,
    ``reward_weights.power``)."""
    a, b = (override_values(*(cs if isinstance(cs, tuple) else (cs,))) for cs in (saved, given))
    return {k: (a.get(k), b.get(k)) for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)}


class ConfigMismatchError(ValueError):
    """A resume given settings that contradict the run's saved configs."""


def _check_resume(out: Path, env_config, cfg: TrainConfig, settings, override) -> list[dict]:
    """The saved run's configs against the ones given now: a difference is a ValueError naming the field,
    unless the field is in :data:`RUN_CONTROL` or in ``override`` (changed on purpose). Returns the
    overridden fields as meta.json records them."""
    if not ((out / "env_config.json").is_file() and (out / "train_config.json").is_file()):
        return []
    saved = checkpoint.read_configs(out)
    if settings is not None:
        saved = (*saved, checkpoint.read_settings(out, settings.mode))
    # a folder saved before policy.json has the policy's own settings in env_config.json
    own_file = checkpoint.SETTINGS_FILE if (out / checkpoint.SETTINGS_FILE).is_file() else "env_config.json"
    changes = config_changes(saved, (env_config, cfg) + (() if settings is None else (settings,)))
    refused = {k: v for k, v in changes.items() if k not in RUN_CONTROL and k not in override}
    if refused:
        files = {k: "train_config.json" if k.split(".")[0] in {f.name for f in dataclasses.fields(TrainConfig)}
                 else own_file if k in OVERRIDE_NAMES else "env_config.json" for k in refused}
        raise ConfigMismatchError(
            f"resuming {out} with settings that contradict the saved run: "
            + "; ".join(f"{k} is {a!r} in {files[k]}, {b!r} now" for k, (a, b) in refused.items())
            + ". A resume keeps the run's saved configs: leave these settings out, or change them on purpose "
            "(recorded in meta.json) with " + " ".join(f"--set {k}={b!r}" for k, (a, b) in refused.items())
            + f" (train(..., override={sorted(refused)}))")
    return [{"field": k, "saved": a, "now": b} for k, (a, b) in changes.items() if k in override]


def start_state(out: Path | None, params, tx, cfg: TrainConfig, key, resume: bool, env_config, settings=None,
                override=()):
    """(params, opt_state, lr, key, start iteration, metrics rows, resume overrides) for a run writing into
    ``out``: fresh, from the newest checkpoint, or from a committed ``params.npz`` (fresh Adam state).

    A resume keeps the saved configs and the policy's saved settings (:func:`_check_resume`); the
    overrides returned are every resume's so far, for meta.json. Writes the configs (and ``settings``, a
    :class:`~vs_paper.policy_settings.PolicySettings`, as policy.json; None: a toy env's, none) unless the
    saved ones are the same."""
    opt_state = tx.init(params)
    lr = jnp.float32(cfg.learning_rate)
    start_it, rows, overrides = 0, [], []
    if out is None:
        return params, opt_state, lr, key, start_it, rows, overrides
    unknown = sorted(k for k in override if k not in override_names())
    if unknown:
        raise ConfigMismatchError(f"override {unknown}: not config fields; valid: {override_names()}")
    ck = checkpoint.latest_checkpoint(out)
    committed = (out / "params.npz").is_file() and (out / "meta.json").is_file()
    if not resume and (ck is not None or (out / "params.npz").is_file()):
        raise FileExistsError(f"{out} already holds a policy or checkpoints; pass resume=True to continue or pick a new out_dir")
    if resume and (ck is not None or committed):
        changed = _check_resume(out, env_config, cfg, settings, set(override))  # before any state is loaded
        if ck is not None:
            state, start_it = checkpoint.load_checkpoint(ck, {"params": params, "opt": opt_state, "lr": lr, "key": key})
            params, opt_state, lr, key = state["params"], state["opt"], state["lr"], state["key"]
        else:  # a committed policy (params only, no optimizer state): continue with a fresh Adam state
            params = checkpoint.load_params(out, params)
            start_it = int(checkpoint.read_meta(out)["iterations"])
        rows = metrics.metrics_until(out, start_it)
        if ck is None and rows:
            lr = jnp.float32(float(rows[-1]["lr"]))
        prior = checkpoint.read_meta(out).get("resume_overrides", []) if (out / "meta.json").is_file() else []
        overrides = prior + [{"at_iteration": start_it, **c} for c in changed]
    out.mkdir(parents=True, exist_ok=True)
    same = resume and (out / "env_config.json").is_file() and (out / "train_config.json").is_file() and not (
        config_changes(checkpoint.read_configs(out), (env_config, cfg)))
    if not same:
        checkpoint.write_configs(out, env_config, cfg)
    if settings is not None and not (resume and (out / checkpoint.SETTINGS_FILE).is_file()
                                     and checkpoint.read_settings(out) == settings):
        checkpoint.write_settings(out, settings)
    return params, opt_state, lr, key, start_it, rows, overrides
