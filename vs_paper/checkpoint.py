"""The policy folder: what training writes and evaluation, export and resume read (docs/model.md §9).

A policy folder (``data/policies/<NAME>/seed<N>/``) holds::

    params.npz          actor, critic and std (flattened parameter tree, keys = jax keystr paths)
    env_config.json     the EnvConfig, train_config.json the TrainConfig (dataclasses.asdict as JSON)
    meta.json           mode (its name and definition), iterations, env steps, seed, commit, device,
                        observation/action sizes
    metrics.csv         one row per training iteration, columns sorted by name
    checkpoints/        ckpt_<iteration>.npz: params + optimizer state + lr + key (the two newest)
    walking_check.json  scripts/walking_check.py's result for these params, with the sha256 of the
                        params.npz and env_config.json it checked (removed when params.npz is rewritten,
                        so a resumed policy never carries its earlier check)
    slow_check.json     the same script's slow-command check (standing, slow walking and turning,
                        joystick-like changes), fingerprinted and removed the same way

This module is the only one that reads or writes these files (metrics.csv: :mod:`vs_paper.metrics`), so
the format has one home. Folders
written before a reward term existed still load (:func:`load_policy` gives the term weight 0), and so do
folders whose meta.json names its mode only (written before it held the definition).

Every file here is written atomically (a temporary file beside it, then a rename): a reader, an
interrupted run or a copy of a running job's folder sees the old file or the new one, never part of one.
A file that does not parse is a ValueError naming the file and what is wrong.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
import time
import warnings
import zipfile
import zlib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from vs_paper import config, ppo, stiffness
from vs_paper.config import TrainConfig
from vs_paper.provenance import device_name, git_commit

POLICY_FILES = ("params.npz", "env_config.json", "train_config.json", "meta.json")
#: a policy's own settings (:mod:`vs_paper.policy_settings`); a folder saved before it was written has none
SETTINGS_FILE = "policy.json"


# ---- configs <-> JSON ------------------------------------------------------------------------------
def config_to_dict(cfg) -> dict:
    """A (nested) config dataclass as plain JSON types (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def config_from_dict(cls, d: dict, where: str = ""):
    """Rebuild a (nested) frozen config dataclass from :func:`config_to_dict` output.

    Fields missing from ``d`` take their defaults (a field added since the file was written); a key
    that is not a field, a value of the wrong type or one the config refuses raises ValueError, naming
    the field and ``where`` (the file). Values are kept as written (an int in a float field stays an
    int), so a config read and written again is the same file."""
    where = where or cls.__name__
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a JSON object of {cls.__name__} fields, got {type(d).__name__}")
    kwargs = {}
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"{where}: unknown {cls.__name__} fields {unknown}: the file was written by "
                         f"another vs_paper version. Delete these keys from the file if the code dropped them on "
                         f"purpose, or check out the commit in meta.json. Known fields: {sorted(names)}")
    proto = cls()
    hints = config.type_hints(cls)
    for k, v in d.items():
        default = getattr(proto, k)
        if dataclasses.is_dataclass(default):
            if not isinstance(v, dict):
                raise ValueError(f"{where}: {k} must be an object of {type(default).__name__} fields, got {v!r}")
            kwargs[k] = config_from_dict(type(default), v, f"{where}: {k}")
            continue
        try:
            config.coerce(v, hints[k], f"{where}: {k}")
        except TypeError as e:
            raise ValueError(str(e)) from None
        kwargs[k] = _tuplify(v) if isinstance(v, list) else v
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from None


def _tuplify(v):
    return tuple(_tuplify(x) if isinstance(x, list) else x for x in v)


def _write_atomically(path: Path, write) -> None:
    """``write(file)`` into a temporary file beside ``path``, then replace ``path`` with it: a reader (e.g.
    ``gpu.sh collect`` copying a running job's folder) or an interrupted run sees the old or the new
    file, never part of one. The temporary file is removed if ``write`` fails or is interrupted."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path``, atomically."""
    _write_atomically(path, lambda f: f.write(data))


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
LEGACY_ENV_FIELDS = {"reward_params.move_gate_rule": "norm", "reward_params.com_squared": True,
                     "domain_rand.draw": "episode", "domain_rand.shared_draw": False,
                     "command_zero_share": 0.0, "command_zero_below": 0.0, "physics_impl": "jax"}
#: the same for TrainConfig (train_config.json)
LEGACY_TRAIN_FIELDS = {"critic_input": "current"}


def _with_legacy(d: dict, legacy: dict) -> dict:
    """A deep copy of a saved config dict with each missing field of ``legacy`` (dotted) at its legacy value."""
    d = json.loads(json.dumps(d))  # a deep copy: the caller's dict stays as read
    for path, value in legacy.items():
        *parents, name = path.split(".")
        node = d
        for key in parents:
            node = node.setdefault(key, {}) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.setdefault(name, value)
    return d


#: a policy's own settings as a folder saved before policy.json held them: where each was, and the value the
#: code before it ran with where the file has none
LEGACY_SETTINGS = {"blind": ("blind", False), "saturate_kp": ("clip_kp", True),
                   "kp_limit_units": ("reward_params.kp_limit_units", "p_gain")}


def _pop_legacy_settings(d: dict) -> dict:
    """Take the :data:`LEGACY_SETTINGS` out of a saved env_config.json's dict (deep-copied): ``{field: value}``
    of those it had."""
    out = {}
    for field, (path, _) in LEGACY_SETTINGS.items():
        *parents, name = path.split(".")
        node = d
        for key in parents:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, dict) and name in node:
            out[field] = node.pop(name)
    return out


def _env_config_from_dict(d: dict, where: str):
    """The saved EnvConfig; reward terms added to the code since it was saved get weight 0 (and a warning),
    fields added since then their :data:`LEGACY_ENV_FIELDS` value. A policy's own settings that older files
    hold there (:data:`LEGACY_SETTINGS`) are left out: :func:`read_settings` reads them."""
    from vs_paper import rewards
    from vs_paper.env import EnvConfig

    if isinstance(d, dict):
        d = _with_legacy(_renamed(d, RENAMED_ENV_FIELDS), LEGACY_ENV_FIELDS)
        _pop_legacy_settings(d)
    if "reward_weights" in d:
        if not isinstance(d["reward_weights"], dict):
            raise ValueError(f"{where}: reward_weights must be an object of term weights, got {d['reward_weights']!r}")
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
    """Fill ``template``'s structure (arrays, or ``jax.ShapeDtypeStruct`` leaves as ``jax.eval_shape`` gives
    them) with saved arrays of its dtypes; raises on missing names or shape mismatch."""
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
        out.append(jnp.asarray(a, dtype=leaf.dtype))  # leaf: an array or a jax.ShapeDtypeStruct
    return jax.tree_util.tree_unflatten(treedef, out)


# ---- checkpoints ----------------------------------------------------------------------------------------
def latest_checkpoint(out: Path) -> Path | None:
    ck = sorted((Path(out) / "checkpoints").glob("ckpt_*.npz"))
    return ck[-1] if ck else None


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` file ``path``; a file that is not one (truncated, corrupt, not a zip,
    holding pickled objects) is a ValueError naming it."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as e:
        if isinstance(e, FileNotFoundError):
            raise
        size = path.stat().st_size if path.is_file() else 0
        raise ValueError(f"{path}: not a readable .npz file ({type(e).__name__}: {e}; {size} bytes). It is "
                         "truncated or corrupt: copy it again from where it was trained (compare sizes and "
                         "sha256) or retrain") from None


def load_checkpoint(path: Path, template: dict) -> tuple[dict, int]:
    """``(state, iteration)``: ``template`` = ``{"params", "opt", "lr", "key"}`` filled from ``path``."""
    saved = read_npz(path)
    if "iteration" not in saved or saved["iteration"].shape != ():
        raise ValueError(f"{path}: no scalar 'iteration' entry; not a checkpoint written by vs_paper.training")
    return arrays_to_tree(template, saved, f"checkpoint {path}"), int(saved["iteration"])


def save_checkpoint(out: Path, it: int, params, opt_state, lr, key, cfg, mode, env,
                    extra: dict | None = None, env_steps: int | None = None) -> None:
    """Write the resumable checkpoint, the policy's ``params.npz`` and ``meta.json``.

    ``cfg``: the TrainConfig; ``mode``: a StiffnessMode or a registered mode's name (meta.json then holds
    its definition, :func:`mode_definition`; any other name, e.g. a test's toy env, only the name);
    ``env``: anything with the policy's ``observation_size`` and ``action_size``; ``extra``: more meta;
    ``env_steps``: the run's env steps so far (default: ``it`` iterations of ``cfg``'s batch)."""
    out = Path(out)
    ck_dir = out / "checkpoints"
    ck_dir.mkdir(exist_ok=True)
    arrays = tree_to_arrays({"params": params, "opt": opt_state, "lr": lr, "key": key})
    _write_atomically(ck_dir / f"ckpt_{it:06d}.npz", lambda f: np.savez(f, iteration=np.int64(it), **arrays))
    for old in sorted(ck_dir.glob("ckpt_*.npz"))[:-2]:  # keep the two newest
        old.unlink()
    # the checks were of the previous params: the report and the export would otherwise show them for these
    for name in CHECK_FILES.values():
        (out / name).unlink(missing_ok=True)
    _write_atomically(out / "params.npz", lambda f: np.savez(f, **tree_to_arrays(params)))
    write_json(out / "meta.json", {
        "mode": getattr(mode, "name", mode), **mode_definition(mode),
        "iterations": it, "env_steps": it * cfg.steps_per_iteration if env_steps is None else int(env_steps),
        "seed": cfg.seed,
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
    """``out/params.npz`` into ``template``'s structure; non-finite parameters are a ValueError."""
    path = Path(out) / "params.npz"
    arrays = read_npz(path)
    bad = [k for k, a in arrays.items() if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a))]
    if bad:
        raise ValueError(f"{path}: non-finite values (NaN/inf) in {bad}: the run diverged before it was saved; "
                         "resume from an earlier checkpoint or retrain")
    return arrays_to_tree(template, arrays, f"policy {path}")


def read_json(path: Path, what: str = "object") -> dict:
    """The JSON object in ``path``; invalid JSON or another top-level type is a ValueError naming the file
    (and the line and column)."""
    path = Path(path)
    try:
        obj = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not a text file ({e})") from None
    if not isinstance(obj, dict):
        raise ValueError(f"{path}: expected a JSON {what}, got a {type(obj).__name__}")
    return obj


#: meta.json entries every reader needs, with their types
META_FIELDS = {"mode": str, "iterations": int, "env_steps": int, "seed": int, "obs_size": int,
               "privileged_size": int, "action_size": int}


def read_meta(out: Path) -> dict:
    """``out/meta.json``, checked for the entries of :data:`META_FIELDS`."""
    path = Path(out) / "meta.json"
    meta = read_json(path)
    missing = [k for k in META_FIELDS if k not in meta]
    if missing:
        raise ValueError(f"{path}: missing {missing}; a policy's meta.json is written by vs_paper.training")
    for k, t in META_FIELDS.items():
        if not isinstance(meta[k], t) or isinstance(meta[k], bool) or (t is int and meta[k] < 0):
            raise ValueError(f"{path}: {k} = {meta[k]!r}, expected a{'n' if t is int else ''} "
                             f"{'integer >= 0' if t is int else t.__name__}")
    return meta


def load_policy(policy_dir: str | os.PathLike, env=None):
    """Load a trained policy directory. Returns ``(params, env_config, train_config, meta)``; the policy's
    own settings: :func:`read_settings`.

    A mode that meta.json defines (``mode_definition``) and this process has not registered is registered
    now, so ``make_env(meta["mode"])`` and the evaluation find it; a registered mode of the same name must
    be the same definition. With ``env`` given, checks that the policy's mode and observation/action sizes
    match it. A file that is missing, does not parse or does not fit the others is an error naming it.
    """
    d = Path(policy_dir)
    missing = [n for n in POLICY_FILES if not (d / n).is_file()]
    if missing:
        raise FileNotFoundError(f"{d} is not a policy directory (missing {missing}); policies live in "
                                "data/policies/<MODE>/seed<N>/ or are written by vs_paper.training.trainer.train")
    meta = read_meta(d)
    if "mode_definition" in meta:  # older folders (all committed ones) name a mode of the registry only
        stiffness.ensure_registered(meta["mode_definition"], str(d / "meta.json"))
    env_cfg, tcfg = read_configs(d)
    read_settings(d)  # its own settings (policy.json, or from the older files) checked here too
    try:
        mode = stiffness.get_mode(meta["mode"])
    except ValueError:  # neither defined nor registered: an error where the mode is used, not here
        mode = None
    if mode is not None and mode.action_size != meta["action_size"]:
        raise ValueError(f"{d / 'meta.json'}: action_size {meta['action_size']} but mode {mode.name} has "
                         f"{mode.action_size} action components")
    if env is not None:
        want = (env.mode.name, env.observation_size["state"][0], env.action_size)
        have = (meta["mode"], meta["obs_size"], meta["action_size"])
        if want != have:
            raise ValueError(f"policy {d} is for (mode, obs, action) = {have} but the env is {want}; "
                             "build the env with the policy's mode (make_env(meta['mode']))")
    # shapes and dtypes only: an initialized network would compile and run a dozen random draws in every
    # process that loads a policy (≈ 6 s of XLA compilation each), for values nobody reads
    template = jax.eval_shape(lambda: ppo.init_params(jax.random.PRNGKey(0), meta["obs_size"], meta["privileged_size"],
                                                      meta["action_size"], tcfg.hidden, tcfg.n_blocks))
    return load_params(d, template), env_cfg, tcfg, meta


def write_settings(out: Path, settings) -> None:
    """``policy.json``: the policy's own :class:`~vs_paper.policy_settings.PolicySettings`."""
    write_json(Path(out) / SETTINGS_FILE, settings.to_dict())


def read_settings(out: Path, mode=None):
    """The :class:`~vs_paper.policy_settings.PolicySettings` of the policy folder ``out``: its policy.json,
    or, in a folder saved before that file (every committed policy), its mode from meta.json (else ``mode``)
    and the rest from env_config.json and meta.json as that code wrote them (:data:`LEGACY_SETTINGS`)."""
    from vs_paper import policy_settings

    out = Path(out)
    if (out / SETTINGS_FILE).is_file():
        return policy_settings.from_dict(_renamed(read_json(out / SETTINGS_FILE), RENAMED_SETTINGS),
                                         str(out / SETTINGS_FILE))
    env = read_json(out / "env_config.json")
    meta = read_json(out / "meta.json") if (out / "meta.json").is_file() else {}
    found = _pop_legacy_settings(json.loads(json.dumps(env))) if isinstance(env, dict) else {}
    if "blind" not in found and "blind" in meta:
        found["blind"] = meta["blind"]
    d = {"mode": meta.get("mode", mode), **{f: found.get(f, legacy) for f, (_, legacy) in LEGACY_SETTINGS.items()}}
    if d["mode"] is None:
        raise ValueError(f"{out}: no meta.json and no policy.json, so no mode to read the policy's settings for")
    return policy_settings.from_dict(d, str(out / "env_config.json"))


#: TrainConfig fields saved under another name by earlier code: old name -> today's (same meaning, same value)
RENAMED_TRAIN_FIELDS = {"value_clip": "value_trust_radius"}
#: the same for EnvConfig (env_config.json) and for a policy's own settings (policy.json)
RENAMED_ENV_FIELDS = {"clip_reward": "floor_reward"}
RENAMED_SETTINGS = {"clip_kp": "saturate_kp"}


def _renamed(d, renamed: dict):
    """``d`` with each old key of ``renamed`` under its new name (a dict that has both is left to fail)."""
    if not isinstance(d, dict):
        return d
    return {renamed.get(k, k) if renamed.get(k) not in d else k: v for k, v in d.items()}


def read_configs(out: Path):
    """``(EnvConfig, TrainConfig)`` saved in ``out`` (env_config.json, train_config.json)."""
    out = Path(out)
    env_cfg = _env_config_from_dict(read_json(out / "env_config.json"), str(out / "env_config.json"))
    train = _renamed(read_json(out / "train_config.json"), RENAMED_TRAIN_FIELDS)
    tcfg = config_from_dict(TrainConfig, _with_legacy(train, LEGACY_TRAIN_FIELDS) if isinstance(train, dict) else train,
                            str(out / "train_config.json"))
    return env_cfg, tcfg


# ---- the walking check of a policy's params --------------------------------------------------------
def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def policy_fingerprint(out: Path) -> dict:
    """What a walking check checked: sha256 of ``params.npz``, of ``env_config.json`` (the observation
    and the model the params were run with) and, in a folder that has one, of ``policy.json`` (the
    policy's own settings: blindness, Kp clipping)."""
    out = Path(out)
    return {name: file_sha256(out / f) for name, f in FINGERPRINT_FILES.items()
            if name != "policy_sha256" or (out / f).is_file()}


#: a check's record of the files it checked -> the file
FINGERPRINT_FILES = {"params_sha256": "params.npz", "env_config_sha256": "env_config.json",
                     "policy_sha256": SETTINGS_FILE}


#: the checks of a policy's params kept in its folder: check name -> file (scripts/walking_check.py writes both)
CHECK_FILES = {"walking": "walking_check.json", "slow": "slow_check.json"}


def write_check(out: Path, check: str, result: dict) -> dict:
    """Write ``out/<check>_check.json`` (:data:`CHECK_FILES`): ``result`` with the fingerprint of the files it
    checked. Returns what was written."""
    rec = {**result, **policy_fingerprint(out)}
    write_json(Path(out) / CHECK_FILES[check], rec)
    return rec


def write_walking_check(out: Path, result: dict) -> dict:
    """Write ``out/walking_check.json``: ``result`` (:func:`vs_paper.evaluate.walking_check`) with the
    fingerprint of the files it checked. Returns what was written."""
    return write_check(out, "walking", result)


def write_slow_check(out: Path, result: dict) -> dict:
    """Write ``out/slow_check.json``: ``result`` (:func:`vs_paper.evaluate.slow_check`) with the fingerprint
    of the files it checked. Returns what was written."""
    return write_check(out, "slow", result)


def read_walking_check(out: Path) -> tuple[dict | None, str]:
    """``(check, "")`` when ``out/walking_check.json`` is a check of the params and env config in ``out``
    now; ``(None, why not)`` when there is none, it does not parse, or it checked other files."""
    return read_check(out, "walking")


def read_slow_check(out: Path) -> tuple[dict | None, str]:
    """:func:`read_walking_check` for ``out/slow_check.json``."""
    return read_check(out, "slow")


def read_check(out: Path, check: str) -> tuple[dict | None, str]:
    """``(check, "")`` when ``out/<check>_check.json`` (:data:`CHECK_FILES`) is a check of the params and env
    config in ``out`` now; ``(None, why not)`` when there is none, it does not parse, or it checked other files."""
    path = Path(out) / CHECK_FILES[check]
    if not path.is_file():
        return None, f"no {check} check of these params ({path.name} missing)"
    try:
        chk = read_json(path)
    except ValueError as e:
        return None, str(e)
    if not isinstance(chk.get("passes"), bool):
        return None, f"{path}: no boolean 'passes' entry"
    now = policy_fingerprint(out)
    stale = [k for k, v in now.items() if chk.get(k) != v]
    if stale:
        what = " and ".join(FINGERPRINT_FILES[k] for k in stale)
        return None, (f"{path} is not a check of the {what} in {Path(out)} now "
                      f"({'no sha256 recorded' if all(k not in chk for k in stale) else 'sha256 differs'})")
    return chk, ""
