"""PPO training of one policy, and the command line ``python -m vs_paper.train`` (docs/model.md §9).

``train(mode, ...)`` trains one stiffness mode and writes a policy folder into ``out_dir`` (the format:
:mod:`vs_paper.checkpoint`), with a checkpoint every ``checkpoint_every`` iterations. It is the trainer,
:func:`vs_paper.many.train_many` (``--policies``: several side by side in one program), with one member.

``resume=True`` continues from the newest checkpoint in ``out_dir`` (envs restart from a full reset,
as the authors' loop does after every evaluation; :mod:`vs_paper.resume`).

Layering: the top of the training modules; it imports run_config, iteration, resume and many, none of them it.
"""
from __future__ import annotations

import os
from typing import Any, Callable, Sequence

from vs_paper import paper, presets, run_config
from vs_paper.config import TrainConfig
from vs_paper.env import EnvConfig
from vs_paper.iteration import TrainResult
from vs_paper.many import train_many
from vs_paper.policies import policy_spec
from vs_paper.resume import ConfigMismatchError


def train(mode, env_config: EnvConfig | None = None, train_config: TrainConfig | None = None,
          out_dir: str | os.PathLike | None = None, resume: bool = False, progress: bool = True,
          env: Any = None, on_iteration: Callable[[int, Any], bool] | None = None,
          override: Sequence[str] = ()) -> TrainResult:
    """Train ``mode`` (a registered name or a :class:`~vs_paper.stiffness.StiffnessMode`) with PPO into
    ``out_dir`` (None: nothing written): :func:`vs_paper.many.train_many` with one member, blind where
    ``env_config.blind`` is. ``env`` may be any env with the same interface (tests use a toy env).
    ``resume``, ``override``, ``on_iteration(it, params)``: as :func:`~vs_paper.many.train_many`'s, with this
    policy's params."""
    env_config = env_config or EnvConfig()
    item = (mode, bool(env_config.blind))
    each = None if on_iteration is None else (lambda it, params: on_iteration(it, next(iter(params.values()))))
    (result,) = train_many([item], env_config, train_config, out_root=None, resume=resume, progress=progress,
                           override=override, on_iteration=each, out_dir=out_dir, env=env).values()
    return result


def main(argv=None) -> None:
    """``python -m vs_paper.train --mode PLS --out data/policies/PLS/seed0 [--resume] [--time-budget 300]``
    or, several policies in one program: ``--policies P20 PLS PLS_blind --out-root data/policies``.
    ``--set FIELD=VALUE`` (repeatable) sets any TrainConfig or EnvConfig field, e.g. ``--set learning_rate=3e-4
    --set domain_rand.enabled=false --set reward_weights.power=-1e-4``; the other flags are shorthands.
    ``--preset authors_code`` starts from the authors' code's values (:mod:`vs_paper.presets`), under them.
    ``--resume`` keeps the run's saved configs: a shorthand flag that contradicts them is an error; a
    ``--set`` changes the field on purpose, and meta.json records it. ``--iterations``, ``--time-budget``,
    ``--checkpoint-every`` and ``--devices`` may always change."""
    import argparse

    from vs_paper.stiffness import MODES

    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("--mode", choices=sorted(MODES))
    p.add_argument("--out")
    p.add_argument("--policies", nargs="+", help=f"train these side by side, e.g. {' '.join(paper.POLICIES)}")
    p.add_argument("--out-root", default="data/policies", help="with --policies: <root>/<name>/seed<N>/")
    # shorthands for --set (None: the TrainConfig / EnvConfig default)
    short = {"unroll_length": int, "checkpoint_every": int, "seed": int, "num_iterations": int, "num_envs": int,
             "num_minibatches": int, "init_std": float, "time_budget_s": float, "devices": int}
    flags = {"num_iterations": "--iterations", "num_minibatches": "--minibatches", "time_budget_s": "--time-budget"}
    for field, typ in short.items():
        p.add_argument(flags.get(field, "--" + field.replace("_", "-")), dest=field, type=typ, default=None,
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
    a = p.parse_args(argv)
    if a.seeds is not None and a.policies is None:
        p.error("--seeds needs --policies (one policy, one seed: --seed)")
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
    if a.seeds is not None and a.seed is not None:
        p.error("give --seed or --seeds, not both")
    if (a.policies is None) == (a.mode is None) or (a.mode is not None and a.out is None):
        p.error("give either --mode and --out (one policy) or --policies (several side by side)")
    over = {f: getattr(a, f) for f in short}
    if a.blind:
        over["blind"] = True
    if a.no_dr:
        over["domain_rand.enabled"] = False
    # a resume starts from the run's saved configs: what is not given now is the saved run's, not the default
    folders = (run_config.run_folders(a.out if a.mode else None, a.out_root, a.policies or (),
                                      a.seeds or [a.seed or 0], arms) if a.resume else None)
    try:
        set_over = run_config.assignments(a.overrides)
        env_cfg, cfg, _ = run_config.run_configs(presets.overrides(a.preset or presets.DEFAULT), over, set_over,
                                                 arms=arms, resume_from=folders, members=bool(a.policies))
    except (TypeError, ValueError) as e:
        p.error(str(e))
    set_names = list(set_over)
    if a.policies:
        if env_cfg.blind:
            p.error("with --policies, name blind policies <MODE>_blind instead of --blind")
        for name in a.policies:
            try:
                policy_spec(name)
            except ValueError as e:
                p.error(f"--policies {name}: {e}")
        try:
            results = train_many(a.policies, env_cfg, cfg, a.out_root, resume=a.resume, seeds=a.seeds, arms=arms,
                                 override=set_names, arm_policies=arm_policies)
        except (ValueError, FileExistsError) as e:
            p.error(str(e))
        for name, r in results.items():
            last = r.metrics[-1] if r.metrics else {}
            name = name if isinstance(name, str) else "/".join(f"seed{x}" if isinstance(x, int) else x for x in name)
            print(f"done {name}: {r.iterations} it, {r.env_steps/1e6:.1f} M steps, {r.wall_s:.0f} s, "
                  f"vel_error {float(last.get('vel_error', float('nan'))):.3f}")
        return
    try:
        r = train(a.mode, env_cfg, cfg, out_dir=a.out, resume=a.resume, progress=True, override=set_names)
    except (ConfigMismatchError, FileExistsError) as e:
        p.error(str(e))
    last = r.metrics[-1] if r.metrics else {}
    print(f"done {a.mode}: {r.iterations} it, {r.env_steps/1e6:.1f} M steps, {r.wall_s:.0f} s, "
          f"episode_return {float(last.get('episode_return', float('nan'))):.3f}, "
          f"vel_error {float(last.get('vel_error', float('nan'))):.3f}")


if __name__ == "__main__":
    main()
