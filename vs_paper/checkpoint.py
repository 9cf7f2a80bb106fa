"""The policy folder: what training writes and evaluation, export and resume read (docs/model.md §9).

A policy folder (``data/policies/<NAME>/seed<N>/``) holds::

    params.npz          actor, critic and std (flattened parameter tree, keys = jax keystr paths)
    env_config.json     the EnvConfig, train_config.json the TrainConfig (dataclasses.asdict as JSON)
    meta.json           mode (its name and definition), iterations, env steps, seed, commit, device,
                        observation/action sizes
    metrics.csv         one row per training iteration, columns sorted by name
    checkpoints/        ckpt_<iteration>.npz: params + optimizer state + lr + key (the two newest)
    walking_check.json  scripts/walking_check.py's result for these params (removed when params.npz is
                        rewritten, so a resumed policy never carries its earlier check)

This module is the only one that reads or writes these files, so the format has one home. Folders
written before a reward term existed still load (:func:`load_policy` gives the term weight 0), and so do
folders whose meta.json names its mode only (written before it held the definition).
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import time
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from vs_paper import ppo, stiffness
from vs_paper.config import TrainConfig
from vs_paper.provenance import device_name, git_commit

POLICY_FILES = ("params.npz", "env_config.json", "train_config.json", "meta.json")


# ---- configs <-> JSON ------------------------------------------------------------------------------
def config_to_dict(cfg) -> dict:
    """A (nested) config dataclass as plain JSON types (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def config_from_dict(cls, d: dict, where: str = ""):
    """Rebuild a (nested) frozen config dataclass from :func:`config_to_dict` output.

    Fields missing from ``d`` take their defaults (a field added since the file was written); a key
    that is not a field raises, naming it and ``where`` (the file)."""
    kwargs = {}
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"{where or cls.__name__}: unknown {cls.__name__} fields {unknown}: the file was written by "
                         f"another vs_paper version. Delete these keys from the file if the code dropped them on "
                         f"purpose, or check out the commit in meta.json. Known fields: {sorted(names)}")
    proto = cls()
    for k, v in d.items():
        default = getattr(proto, k)
        if dataclasses.is_dataclass(default) and isinstance(v, dict):
            kwargs[k] = config_from_dict(type(default), v, f"{where}: {k}" if where else k)
        else:
            kwargs[k] = _tuplify(v) if isinstance(v, list) else v
    return cls(**kwargs)


def _tuplify(v):
    return tuple(_tuplify(x) if isinstance(x, list) else x for x in v)


def _write_atomically(path: Path, write) -> None:
    """``write(file)`` into a temporary file beside ``path``, then replace ``path`` with it: a reader (e.g.
    ``gpu.sh collect`` copying a running job's folder) sees the old or the new file, never part of one."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        write(f)
    os.replace(tmp, path)


def write_json(path: Path, obj) -> None:
    """Write ``obj`` as JSON, atomically."""
    _write_atomically(path, lambda f: f.write((json.dumps(obj, indent=2, sort_keys=True) + "\n").encode()))


def write_configs(out: Path, env_config, train_config) -> None:
    """``env_config.json`` and ``train_config.json`` (an env without an EnvConfig, e.g. a toy env: ``{}``)."""
    write_json(out / "env_config.json", config_to_dict(env_config) if dataclasses.is_dataclass(env_config) else {})
    write_json(out / "train_config.json", config_to_dict(train_config))


#: EnvConfig fields added since policies were first saved -> the value that the code before them ran with.
#: A saved env_config.json without the field gets this value, not today's default, so that it keeps meaning
#: what it meant when it was written.
LEGACY_ENV_FIELDS = {"clip_kp": True, "reward_params.kp_limit_units": "p_gain"}


def _env_config_from_dict(d: dict, where: str):
    """The saved EnvConfig; reward terms added to the code since it was saved get weight 0 (and a warning),
    fields added since then their :data:`LEGACY_ENV_FIELDS` value."""
    from vs_paper import rewards
    from vs_paper.env import EnvConfig

    d = json.loads(json.dumps(d))  # a deep copy: the caller's dict stays as read
    for path, value in LEGACY_ENV_FIELDS.items():
        *parents, name = path.split(".")
        node = d
        for key in parents:
            node = node.setdefault(key, {}) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.setdefault(name, value)
    if "reward_weights" in d:
        w = dict(d["reward_weights"])
        unknown = sorted(set(w) - set(rewards.REGISTRY))
        if unknown:
            raise ValueError(f"{where}: reward_weights has terms {unknown} that vs_paper.rewards.REGISTRY no longer "
                             "has. If the term was removed on purpose and the policy should still load, delete it "
                             "from reward_weights in that file; otherwise check out the commit in meta.json.")
        for name in rewards.REGISTRY:
            if name not in w:
                warnings.warn(f"{where}: no weight for reward term {name!r} (added after this policy was saved); "
                              "it gets weight 0", stacklevel=3)
                w[name] = 0.0  # appended: the saved order is the summation order of the reward
        d["reward_weights"] = w
    return config_from_dict(EnvConfig, d, where)


# ---- parameter trees <-> npz ------------------------------------------------------------------------
def tree_to_arrays(tree) -> dict[str, np.ndarray]:
    """``{keystr path: array}`` of a pytree (the ``.npz`` keys, e.g. ``"['actor']['inp']['w']"``)."""
    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    return {jax.tree_util.keystr(p): np.asarray(v) for p, v in leaves}


def arrays_to_tree(template, arrays: dict[str, np.ndarray], what: str = "checkpoint"):
    """Fill ``template``'s structure with saved arrays; raises on missing names or shape mismatch."""
    paths, treedef = jax.tree_util.tree_flatten_with_path(template)
    out = []
    for p, leaf in paths:
        name = jax.tree_util.keystr(p)
        if name not in arrays:
            raise ValueError(f"{what} lacks {name}: it was written for a different network or env")
        a = arrays[name]
        if tuple(a.shape) != tuple(np.shape(leaf)):
            raise ValueError(f"{what}: {name} has shape {a.shape}, the env/network expects {np.shape(leaf)}. "
                             "The checkpoint belongs to another mode or architecture.")
        out.append(jnp.asarray(a, dtype=jnp.asarray(leaf).dtype))
    return jax.tree_util.tree_unflatten(treedef, out)


# ---- checkpoints ----------------------------------------------------------------------------------------
def latest_checkpoint(out: Path) -> Path | None:
    ck = sorted((Path(out) / "checkpoints").glob("ckpt_*.npz"))
    return ck[-1] if ck else None


def load_checkpoint(path: Path, template: dict) -> tuple[dict, int]:
    """``(state, iteration)``: ``template`` = ``{"params", "opt", "lr", "key"}`` filled from ``path``."""
    saved = dict(np.load(path))
    return arrays_to_tree(template, saved, f"checkpoint {path}"), int(saved["iteration"])


def save_checkpoint(out: Path, it: int, params, opt_state, lr, key, cfg, mode, env,
                    extra: dict | None = None) -> None:
    """Write the resumable checkpoint, the policy's ``params.npz`` and ``meta.json``.

    ``cfg``: the TrainConfig; ``mode``: a StiffnessMode or a registered mode's name (meta.json then holds
    its definition, :func:`mode_definition`; any other name, e.g. a test's toy env, only the name);
    ``env``: anything with the policy's ``observation_size`` and ``action_size``; ``extra``: more meta."""
    out = Path(out)
    ck_dir = out / "checkpoints"
    ck_dir.mkdir(exist_ok=True)
    arrays = tree_to_arrays({"params": params, "opt": opt_state, "lr": lr, "key": key})
    np.savez(ck_dir / f"ckpt_{it:06d}.npz", iteration=np.int64(it), **arrays)
    for old in sorted(ck_dir.glob("ckpt_*.npz"))[:-2]:  # keep the two newest
        old.unlink()
    _write_atomically(out / "params.npz", lambda f: np.savez(f, **tree_to_arrays(params)))
    # the check was of the previous params: the report and the export would otherwise show it for these
    (out / "walking_check.json").unlink(missing_ok=True)
    write_json(out / "meta.json", {
        "mode": getattr(mode, "name", mode), **mode_definition(mode),
        "iterations": it, "env_steps": it * cfg.steps_per_iteration, "seed": cfg.seed,
        "commit": git_commit(), "device": device_name(), "obs_size": env.observation_size["state"][0],
        "privileged_size": env.observation_size["privileged_state"][0], "action_size": env.action_size,
        "saved_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **(extra or {}),
    })


def mode_definition(mode) -> dict:
    """``{"mode_definition": ...}`` (:func:`vs_paper.stiffness.definition`) for meta.json, so that the policy
    loads where its mode is not registered (a grouping of a user's own script); ``{}`` for a name that is
    not a registered mode."""
    if isinstance(mode, stiffness.StiffnessMode) or mode in stiffness.MODES:
        return {"mode_definition": stiffness.definition(mode)}
    return {}


def load_params(out: Path, template: dict) -> dict:
    """``out/params.npz`` into ``template``'s structure."""
    return arrays_to_tree(template, dict(np.load(Path(out) / "params.npz")), f"policy {out}")


def read_meta(out: Path) -> dict:
    return json.loads((Path(out) / "meta.json").read_text())


def load_policy(policy_dir: str | os.PathLike, env=None):
    """Load a trained policy directory. Returns ``(params, env_config, train_config, meta)``.

    A mode that meta.json defines (``mode_definition``) and this process has not registered is registered
    now, so ``make_env(meta["mode"])`` and the evaluation find it; a registered mode of the same name must
    be the same definition. With ``env`` given, checks that the policy's mode and observation/action sizes
    match it.
    """
    d = Path(policy_dir)
    missing = [n for n in POLICY_FILES if not (d / n).is_file()]
    if missing:
        raise FileNotFoundError(f"{d} is not a policy directory (missing {missing}); policies live in "
                                "data/policies/<MODE>/seed<N>/ or are written by vs_paper.train.train")
    meta = read_meta(d)
    if "mode_definition" in meta:  # older folders (all committed ones) name a mode of the registry only
        stiffness.ensure_registered(meta["mode_definition"], str(d / "meta.json"))
    env_cfg = _env_config_from_dict(json.loads((d / "env_config.json").read_text()), str(d / "env_config.json"))
    tcfg = config_from_dict(TrainConfig, json.loads((d / "train_config.json").read_text()), str(d / "train_config.json"))
    if env is not None:
        want = (env.mode.name, env.observation_size["state"][0], env.action_size)
        have = (meta["mode"], meta["obs_size"], meta["action_size"])
        if want != have:
            raise ValueError(f"policy {d} is for (mode, obs, action) = {have} but the env is {want}; "
                             "build the env with the policy's mode (make_env(meta['mode']))")
    template = ppo.init_params(jax.random.PRNGKey(0), meta["obs_size"], meta["privileged_size"],
                               meta["action_size"], tcfg.hidden, tcfg.n_blocks)
    return load_params(d, template), env_cfg, tcfg, meta


# ---- metrics.csv ------------------------------------------------------------------------------------------
def append_metrics(out: Path, row: dict, first: bool) -> None:
    """Append one iteration's row to ``out/metrics.csv`` (``first``: start the file, with its header)."""
    _append_csv(Path(out) / "metrics.csv", row, first)


def metrics_until(out: Path, iteration: int) -> list[dict]:
    """Rows of ``out/metrics.csv`` up to ``iteration``; rewrites the file without later rows (a run cut
    off between writing metrics and its next checkpoint)."""
    path = Path(out) / "metrics.csv"
    if not path.exists():
        return []
    with open(path) as f:
        rows = [{k: float(v) if v != "" else math.nan for k, v in r.items()} for r in csv.DictReader(f)]
    rows = [r for r in rows if r["iteration"] <= iteration]
    for i, r in enumerate(rows):
        _append_csv(path, r, first=(i == 0))
    return rows


def _append_csv(path: Path, row: dict, first: bool) -> None:
    keys = sorted(row)
    new = first or not path.exists()
    if not new:
        with open(path, newline="") as f:
            header = next(csv.reader(f), [])
        if header != keys:  # a metric added or dropped since the file began (e.g. a resumed run's new arm)
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
            keys = sorted(set(header) | set(row))

            def write(f):
                import io

                text = io.StringIO()
                w = csv.DictWriter(text, fieldnames=keys, restval="")
                w.writeheader()
                w.writerows(rows + [row])
                f.write(text.getvalue().encode())

            _write_atomically(path, write)
            return
    with open(path, "w" if first else "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        if new:
            w.writeheader()
        w.writerow(row)
