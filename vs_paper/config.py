"""Frozen config dataclasses: checked choices and typed overrides by field name, and the PPO settings.

Every config (EnvConfig, TrainConfig, DomainRandConfig, ...) is a frozen dataclass changed only with
``dataclasses.replace``. :func:`replace` does that from ``{"field": value}`` or nested
``{"domain_rand.enabled": False}`` overrides, checking names and types, so the notebooks, the CLI's
``--set field=value`` and scripts all change configs the same way.

:class:`TrainConfig` (the PPO settings) and :data:`SMOKE` live here, not in :mod:`vs_paper.training`, so
that the policy-folder reader (:mod:`vs_paper.checkpoint`) needs no training code.
"""
from __future__ import annotations

import ast
import collections.abc
import dataclasses
import functools
import math
import types
import typing
from typing import Any, Literal, Mapping, Union


@functools.cache
def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def type_hints(cls) -> dict[str, Any]:
    """``{field: type}`` of a config dataclass (string annotations resolved)."""
    return _hints(cls)


def check_choices(cfg) -> None:
    """Raise unless every ``Literal``-typed field of the dataclass ``cfg`` holds one of its choices
    (call from ``__post_init__``)."""
    for name, hint in _hints(type(cfg)).items():
        if typing.get_origin(hint) is Literal and getattr(cfg, name) not in typing.get_args(hint):
            raise ValueError(f"{type(cfg).__name__}.{name}={getattr(cfg, name)!r}; valid choices: "
                             f"{list(typing.get_args(hint))}")


def parse_value(text: str):
    """A command-line value: a Python literal (``3``, ``1e-4``, ``(0.3, 1.0)``, ``None``), ``true``/``false``/
    ``none`` in any case, or else the string itself."""
    low = text.strip().lower()
    if low in ("true", "false", "none", "null"):
        return {"true": True, "false": False}.get(low)
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def coerce(value, hint, where: str):
    """``value`` as the type ``hint`` (ints for floats, lists for tuples), or a TypeError naming ``where``."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    bad = TypeError(f"{where}: {value!r} is not a {_name(hint)}")
    if hint is Any:
        return value
    if origin in (Union, types.UnionType):
        for a in args:
            try:
                return coerce(value, a, where)
            except TypeError:
                pass
        raise bad
    if hint is type(None):
        if value is None:
            return None
        raise bad
    if origin is Literal:
        if value in args:
            return value
        raise TypeError(f"{where}: {value!r} is not one of {list(args)}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise bad
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise bad
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise bad
    if hint is str:
        if isinstance(value, str):
            return value
        raise bad
    if origin is list or hint is list:
        if not isinstance(value, (list, tuple)):
            raise bad
        return [coerce(v, args[0], where) for v in value] if args else list(value)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise bad
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0], where) for v in value)
        if len(args) != len(value):
            raise bad
        return tuple(coerce(v, a, where) for v, a in zip(value, args))
    if origin in (dict, collections.abc.Mapping) or hint in (dict, collections.abc.Mapping):
        if not isinstance(value, Mapping):
            raise bad
        kt, vt = args or (Any, Any)
        return {coerce(k, kt, where): coerce(v, vt, f"{where}[{k!r}]") for k, v in value.items()}
    if isinstance(hint, type) and isinstance(value, hint):
        return value
    raise bad


def _name(hint) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def field_names(cls, prefix: str = "") -> list[str]:
    """Every settable name of a config class, nested configs dotted (``domain_rand.enabled``)."""
    out = []
    for f in dataclasses.fields(cls):
        hint = _hints(cls)[f.name]
        if dataclasses.is_dataclass(hint):
            out += field_names(hint, f"{prefix}{f.name}.")
        else:
            out.append(prefix + f.name)
    return out


def has_field(cls, path: str) -> bool:
    head, _, rest = path.partition(".")
    names = {f.name for f in dataclasses.fields(cls)}
    if head not in names:
        return False
    hint = _hints(cls)[head]
    if not rest:
        return not dataclasses.is_dataclass(hint)
    if typing.get_origin(hint) in (dict, collections.abc.Mapping):
        return "." not in rest
    return dataclasses.is_dataclass(hint) and has_field(hint, rest)


def replace(cfg, overrides: Mapping[str, Any]):
    """``cfg`` with ``overrides`` (``{"field": v}``, ``{"nested.field": v}``) applied by ``dataclasses.replace``.

    Raises ValueError for a name that is not a field (listing the valid ones) and TypeError for a value
    of the wrong type."""
    for path, value in overrides.items():
        cfg = _replace_one(cfg, path.split("."), value, path)
    return cfg


def _replace_one(cfg, parts: list[str], value, path: str):
    cls = type(cfg)
    names = {f.name for f in dataclasses.fields(cls)}
    head = parts[0]
    if head not in names:
        raise ValueError(f"{path!r} is not a {cls.__name__} field; valid: {field_names(cls)}")
    hint = _hints(cls)[head]
    if dataclasses.is_dataclass(hint):
        if len(parts) == 1:
            raise ValueError(f"{path!r} is a nested config: set its fields, e.g. {field_names(hint, path + '.')[:3]}")
        return dataclasses.replace(cfg, **{head: _replace_one(getattr(cfg, head), parts[1:], value, path)})
    if len(parts) == 2 and typing.get_origin(hint) in (dict, collections.abc.Mapping):
        old = getattr(cfg, head)  # one entry of a mapping, e.g. reward_weights.power
        if parts[1] not in old:
            raise ValueError(f"{path!r}: {cls.__name__}.{head} has no key {parts[1]!r}; keys: {sorted(old)}")
        return dataclasses.replace(cfg, **{head: coerce({**old, parts[1]: value}, hint, f"{cls.__name__}.{head}")})
    if len(parts) > 1:
        raise ValueError(f"{path!r}: {cls.__name__}.{head} has no fields")
    return dataclasses.replace(cfg, **{head: coerce(value, hint, f"{cls.__name__}.{head}")})


@functools.cache
def field_docs(cls) -> dict[str, str]:
    """``{field: docstring}`` of a dataclass whose fields carry attribute docstrings (a string literal on
    the line after the field), as Sphinx and IDEs read them."""
    import inspect
    import textwrap

    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    out = {}
    for node, nxt in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
            out[node.target.id] = inspect.cleandoc(nxt.value.value)
    return out


# ---- the PPO settings ------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """PPO settings (docs/model.md §9). Defaults are the paper's except where noted."""

    num_envs: int = 4096
    """Parallel envs (per policy in train_many)."""
    unroll_length: int = 48
    """[steps] rollout length per env per iteration."""
    num_iterations: int = 2000
    """PPO iterations (rollout + update) of the whole run, counted across resumes. The full run, wherever
    the project says so (CLI, notebook 01, ``TRAIN=1 make paper``): the paper's ≈ 2000 (393 M env steps at
    the default batch); the committed policies are shorter (data/policies/README.md)."""
    num_epochs: int = 5
    """Passes over each rollout batch."""
    num_minibatches: int = 16
    """Minibatches per epoch. Ours; paper 4 (more gradient steps per sample for short device budgets)."""
    gamma: float = 0.99
    """Discount per control step."""
    gae_lambda: float = 0.95
    """GAE λ."""
    clip: float = 0.2
    """PPO ratio clip ε."""
    value_trust_radius: float = 0.2
    """How far [return units] an update may move the value from the rollout's before its loss stops pulling
    (PPO's value clipping; saved as ``value_clip`` before)."""
    vf_coef: float = 1.0
    """Weight of the value loss."""
    ent_coef: float = 0.01
    """Weight of the entropy bonus."""
    learning_rate: float = 1e-4
    """Initial learning rate; then KL-adaptive (docs/model.md §9.3)."""
    lr_min: float = 1e-5
    """Lower bound of the adaptive learning rate."""
    lr_max: float = 1e-2
    """Upper bound of the adaptive learning rate."""
    desired_kl: float = 0.01
    """KL target of the adaptive learning rate rule."""
    max_grad_norm: float = 1.0
    """Global gradient-norm clip."""
    init_std: float = 0.5
    """Initial action standard deviation. Ours; paper 1.0."""
    hidden: int = 256
    """Width of the actor and critic layers."""
    n_blocks: int = 2
    """Residual blocks: 2 -> 6 linear layers."""
    actor_out_scale: float = 0.01
    """Scale of the actor's last layer at init. Ours: small, so training starts at the default pose; 1.0 =
    PyTorch's default init (authors' code)."""
    critic_input: Literal["current", "stale"] = "current"
    """What the critic sees: "current" = each step's privileged observation (ours, the paper); "stale" =
    the privileged observation of each env's last full reset, for every step until the next one (authors'
    code, docs/model.md §12 #23)."""
    seed: int = 0
    """Seed of parameters, env resets and rollouts."""
    checkpoint_every: int = 50
    """[iterations] between checkpoints (and at the end)."""
    full_reset_every: int = 50
    """[iterations] between resets of all envs (authors' loop, docs/model.md §9.4); 0 = never."""
    time_budget_s: float | None = None
    """[s] stop (and checkpoint) after this much wall time; None = no limit."""
    devices: int = 1
    """Local devices to shard the env batch over; 0 = all."""

    def __post_init__(self):
        check_choices(self)
        bad = [f"{k}={getattr(self, k)!r} ({why})" for k, ok, why in _TRAIN_CHECKS if not ok(getattr(self, k))]
        if bad:
            raise ValueError("TrainConfig: impossible settings: " + "; ".join(bad))

    def check(self) -> "TrainConfig":
        """Raise ValueError for settings that do not fit together (each field alone is checked when the
        config is made; these are checked once all overrides are in, before a run creates anything)."""
        if self.lr_min > self.lr_max:
            raise ValueError(f"TrainConfig: lr_min={self.lr_min:g} > lr_max={self.lr_max:g}")
        if (self.num_envs * self.unroll_length) % self.num_minibatches:
            raise ValueError(f"TrainConfig: num_envs·unroll_length = {self.num_envs * self.unroll_length} is not "
                             f"divisible by num_minibatches={self.num_minibatches}")
        return self

    @property
    def steps_per_iteration(self) -> int:
        return self.num_envs * self.unroll_length


def _real(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _count(lo: int):
    return lambda x: isinstance(x, int) and not isinstance(x, bool) and x >= lo


# (field, test, what it must be): checked when a TrainConfig is made, so a run is refused before it
# creates its folder or compiles anything
_TRAIN_CHECKS = [
    *((k, _count(1), "an integer >= 1") for k in ("num_envs", "unroll_length", "num_iterations", "num_epochs",
                                                  "num_minibatches", "hidden", "checkpoint_every")),
    *((k, _count(0), "an integer >= 0") for k in ("n_blocks", "seed", "full_reset_every", "devices")),
    *((k, lambda x: _real(x) and x > 0, "a number > 0") for k in ("learning_rate", "lr_min", "lr_max", "desired_kl",
                                                                  "max_grad_norm", "init_std", "clip")),
    *((k, lambda x: _real(x) and x >= 0, "a number >= 0") for k in ("value_trust_radius", "vf_coef", "ent_coef",
                                                                   "actor_out_scale")),
    *((k, lambda x: _real(x) and 0 < x <= 1, "in (0, 1]") for k in ("gamma", "gae_lambda")),
    ("time_budget_s", lambda x: x is None or (_real(x) and x >= 0), "None or a number of seconds >= 0"),
]


#: the smoke run (make test, CI): a few tiny iterations that exercise every code path on a CPU
SMOKE = {"num_envs": 16, "unroll_length": 8, "num_iterations": 3, "checkpoint_every": 3}
