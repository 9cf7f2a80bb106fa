"""The training command line, ``python -m vs_paper.training`` (docs/model.md §9): one policy (``--mode
PLS --out DIR``) or several side by side in one program (``--policies P20 PLS PLS_blind``), over
:func:`vs_paper.training.trainer.train_many`. Its steps: :func:`parser`, :func:`_arms` (the ``--arm``
and ``--arm-policies`` groups), :func:`_configs` (preset, shorthands and ``--set``, over a resumed run's
saved configs), then :func:`_run_program` or :func:`_run_one`.
"""
from __future__ import annotations

import argparse
import dataclasses

import jax

from vs_paper import paper, presets, run_config, warp_physics
from vs_paper.config import TrainConfig
from vs_paper.policies import policy_spec
from vs_paper.training.resume import ConfigMismatchError
from vs_paper.training.trainer import train, train_many

#: shorthand flags for ``--set FIELD=VALUE`` (None: the TrainConfig / EnvConfig default), with their types
SHORTHANDS = {"unroll_length": int, "checkpoint_every": int, "seed": int, "num_iterations": int, "num_envs": int,
              "num_minibatches": int, "init_std": float, "time_budget_s": float, "devices": int}
_FLAG = {"num_iterations": "--iterations", "num_minibatches": "--minibatches", "time_budget_s": "--time-budget"}


def parser() -> argparse.ArgumentParser:
    """The command line's flags (``--help`` shows :func:`main`'s docstring)."""
    from vs_paper.stiffness import MODES

    p = argparse.ArgumentParser(prog="python -m vs_paper.training", description=main.__doc__)
    p.add_argument("--mode", choices=sorted(MODES))
    p.add_argument("--out")
    p.add_argument("--policies", nargs="+", help=f"train these side by side, e.g. {' '.join(paper.POLICIES)}")
    p.add_argument("--out-root", default="data/policies", help="with --policies: <root>/<name>/seed<N>/")
    for field, typ in SHORTHANDS.items():
        p.add_argument(_FLAG.get(field, "--" + field.replace("_", "-")), dest=field, type=typ, default=None,
                       help=f"= --set {field}=VALUE (default {getattr(TrainConfig, field)})")
    p.add_argument("--blind", action="store_true", help="zero the base linear velocity observation")
    p.add_argument("--no-dr", action="store_true", help="train without domain randomization")
    p.add_argument("--preset", choices=sorted(presets.PRESETS), default=None,
                   help="start from a named set of overrides (the flags below and --set go on top): "
                        "'authors_code' = the authors' code as it ran for the paper (docs/model.md §12); default 'ours'")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                   help="any TrainConfig / EnvConfig field, nested ones dotted (domain_rand.enabled=false)")
    p.add_argument("--seeds", type=int, nargs="+", help="with --policies: every policy once per seed, in one program")
    p.add_argument("--arm", dest="arms", nargs="+", action="append", metavar=("NAME", "FIELD=VALUE"),
                   help="with --policies: also train every policy under the arm NAME with these overrides (repeat "
                        "for more arms; a bare NAME is the run's own config), into <out-root>/NAME/<policy>/seed<N>/, "
                        "e.g. --arm control --arm A reward_params.kp_limit_units=nm_per_rad")
    p.add_argument("--arm-policies", dest="arm_policies", nargs="+", action="append", metavar=("NAME", "POLICY"),
                   help="with --arm: the arm NAME trains only these of --policies (repeat per arm; an arm not "
                        "named trains every policy), e.g. --arm-policies A PLS IJS")
    p.add_argument("--resume", action="store_true")
    return p


def _arms(p: argparse.ArgumentParser, a: argparse.Namespace):
    """``(arms, arm_policies)`` from ``--arm`` / ``--arm-policies`` (None where not given); p.error on misuse."""
    arms = None
    if a.arms:
        if a.policies is None:
            p.error("--arm needs --policies")
        arms = {}
        for name, *items in a.arms:
            if name in arms:
                p.error(f"--arm {name} given twice")
            try:
                arms[name] = run_config.assignments(items, f"--arm {name}")
            except ValueError as e:
                p.error(str(e))
    arm_policies = None
    if a.arm_policies:
        if not arms:
            p.error("--arm-policies needs --arm")
        arm_policies = {}
        for name, *pols in a.arm_policies:
            if name in arm_policies or name not in arms:
                p.error(f"--arm-policies {name}: name each arm of --arm once ({', '.join(arms)})")
            if not pols:
                p.error(f"--arm-policies {name}: name the policies it trains")
            arm_policies[name] = pols
    return arms, arm_policies


def _configs(p: argparse.ArgumentParser, a: argparse.Namespace, arms):
    """``(EnvConfig, TrainConfig, the policies' default PolicySettings, names set with --set)``: the preset
    (then the shorthand flags and
    ``--set`` on top; a resume starts from the run's saved configs (what is not given now is the saved
    run's, not the default). p.error names a bad field."""
    over = {f: getattr(a, f) for f in SHORTHANDS}
    if a.blind:
        over["blind"] = True
    if a.no_dr:
        over["domain_rand.enabled"] = False
    folders = (run_config.run_folders(a.out if a.mode else None, a.out_root, a.policies or (),
                                      a.seeds or [a.seed or 0], arms) if a.resume else None)
    try:
        set_over = run_config.assignments(a.overrides)
        preset = presets.overrides(a.preset or presets.DEFAULT)
        env_cfg, cfg, policy, _ = run_config.run_configs(_physics_layer(a, preset, set_over), preset, over, set_over,
                                                         arms=arms, resume_from=folders, members=bool(a.policies))
    except (TypeError, ValueError) as e:
        p.error(str(e))
    return env_cfg, cfg, policy, list(set_over)


def _physics_layer(a: argparse.Namespace, *layers) -> dict:
    """The lowest override layer: ``physics_impl="warp"`` for a new run on a GPU that can run it
    (:func:`vs_paper.warp_physics.gpu_default`), with a line saying which physics and why; ``{}`` for a
    resume (it keeps its saved physics), where a preset or ``--set`` names the physics, and on a CPU."""
    if a.resume or any("physics_impl" in layer for layer in layers) or jax.default_backend() != "gpu":
        return {}
    impl, why = warp_physics.gpu_default(a.devices)
    print(f"physics_impl={impl}: {why}" + (" (--set physics_impl=jax: MJX's JAX physics)" if impl == "warp" else ""),
          flush=True)
    return {"physics_impl": impl} if impl == "warp" else {}


def _done_line(name, r, extra: str = "") -> str:
    last = r.metrics[-1] if r.metrics else {}
    return (f"done {name}: {r.iterations} it, {r.env_steps/1e6:.1f} M steps, {r.wall_s:.0f} s, {extra}"
            f"vel_error {float(last.get('vel_error', float('nan'))):.3f}")


def _run_program(p, a, env_cfg, cfg, policy, set_names, arms, arm_policies) -> None:
    """``--policies``: every named policy (x seeds x arms) in one program; one line per member at the end."""
    if policy.blind:
        p.error("with --policies, name blind policies <MODE>_blind instead of --blind")
    for name in a.policies:
        try:
            policy_spec(name)
        except ValueError as e:
            p.error(f"--policies {name}: {e}")
    try:
        results = train_many(a.policies, env_cfg, cfg, a.out_root, resume=a.resume, seeds=a.seeds, arms=arms,
                             override=set_names, arm_policies=arm_policies, policy=policy)
    except (ValueError, FileExistsError) as e:
        p.error(str(e))
    for name, r in results.items():
        name = name if isinstance(name, str) else "/".join(f"seed{x}" if isinstance(x, int) else x for x in name)
        print(_done_line(name, r))


def _run_one(p, a, env_cfg, cfg, policy, set_names) -> None:
    """``--mode M --out DIR``: one policy."""
    try:
        r = train(dataclasses.replace(policy, mode=a.mode), env_cfg, cfg, out_dir=a.out, resume=a.resume,
                  progress=True, override=set_names)
    except (ConfigMismatchError, FileExistsError) as e:
        p.error(str(e))
    last = r.metrics[-1] if r.metrics else {}
    print(_done_line(a.mode, r, f"episode_return {float(last.get('episode_return', float('nan'))):.3f}, "))


def main(argv=None) -> None:
    """``python -m vs_paper.training --mode PLS --out data/policies/PLS/seed0 [--resume] [--time-budget 300]``
    or, several policies in one program: ``--policies P20 PLS PLS_blind --out-root data/policies``.
    ``--set FIELD=VALUE`` (repeatable) sets any TrainConfig or EnvConfig field, e.g. ``--set learning_rate=3e-4
    --set domain_rand.enabled=false --set reward_weights.power=-1e-4``; the other flags are shorthands.
    ``--preset authors_code`` starts from the authors' code's values (:mod:`vs_paper.presets`), under them.
    ``--resume`` keeps the run's saved configs: a shorthand flag that contradicts them is an error; a
    ``--set`` changes the field on purpose, and meta.json records it. ``--iterations``, ``--time-budget``,
    ``--checkpoint-every`` and ``--devices`` may always change."""
    p = parser()
    a = p.parse_args(argv)
    if a.seeds is not None and a.policies is None:
        p.error("--seeds needs --policies (one policy, one seed: --seed)")
    arms, arm_policies = _arms(p, a)
    if a.seeds is not None and a.seed is not None:
        p.error("give --seed or --seeds, not both")
    if (a.policies is None) == (a.mode is None) or (a.mode is not None and a.out is None):
        p.error("give either --mode and --out (one policy) or --policies (several side by side)")
    env_cfg, cfg, policy, set_names = _configs(p, a, arms)
    if a.policies:
        _run_program(p, a, env_cfg, cfg, policy, set_names, arms, arm_policies)
    else:
        _run_one(p, a, env_cfg, cfg, policy, set_names)
