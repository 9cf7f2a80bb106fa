"""PPO training throughput for 1 and for 7 policies in one program, and wall time to a walking policy.

    python benchmarks/train_throughput.py --iterations 20 --walk-iterations 300 --check-every 25
    python benchmarks/train_throughput.py --walk-iterations 0 --program "P20 P50 PJS PLS" --impl jax --impl warp

Prints two markdown tables from one process on one device:
1. env steps/s of ``train_many`` with 1 policy (PLS) and with the 7 paper policies side by side (median
   over iterations after the first, which compiles), per policy and all together; ``--program`` names the
   programs instead, ``--impl`` runs each once per MJX implementation of the physics (``jax``, ``warp``:
   ``EnvConfig.physics_impl``) and adds the implementation and each row's speed-up over jax;
2. for PLS alone, trained from scratch in one run: the env steps and training wall time (compile
   included, the checks' own time apart) at which the walking check first passes (8 s at 0.5 m/s
   forward, DR off: |mean v_x − 0.5| ≤ 0.05 m/s and no fall), checked every ``--check-every``
   iterations; one row for the configs of table 1 and one per ``--walk-variant`` (config overrides on
   top, e.g. ``--walk-variant 'unroll_length=24'``), so a lever is measured beside its baseline in the
   same process. ``--walk-iterations 0`` skips it.
With ``--peer-menagerie DIR`` it then runs MuJoCo Playground's Go1 joystick PPO with Playground's defaults
in a subprocess on the same device (``benchmarks/playground_peer.py``; DIR holds menagerie's
``unitree_go1/``) and adds its row to the first table. Run it with ``XLA_PYTHON_CLIENT_PREALLOCATE=false``
(``scripts/gpu.sh bench`` does): this process keeps the GPU memory it took, and the peer needs its own.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np


def main(argv=None):
    from vs_paper import evaluate
    from vs_paper.paper import POLICIES as PAPER_POLICIES
    from vs_paper.training.trainer import train, train_many

    p = argparse.ArgumentParser()
    p.add_argument("--num-envs", type=int, default=4096, help="per policy")
    p.add_argument("--iterations", type=int, default=20, help="iterations timed per throughput row")
    p.add_argument("--walk-iterations", type=int, default=300)
    p.add_argument("--check-every", type=int, default=25)
    p.add_argument("--walk-variant", dest="walk_variants", action="append", default=[], metavar="'F=V [F=V ...]'",
                   help="one more walking-check row with these config overrides on top of --set (repeatable), "
                        "e.g. --walk-variant 'unroll_length=24': a sample-efficiency lever beside its baseline")
    p.add_argument("--program", dest="programs", action="append", default=[], metavar="'P20 P50 ...'",
                   help="the policies of one throughput row's program, or N: the first N of the paper's "
                        "(repeatable; default: PLS alone, then the "
                        "seven paper policies)")
    p.add_argument("--impl", dest="impls", action="append", default=[], choices=["jax", "warp"],
                   help="MJX implementation of the physics (EnvConfig.physics_impl; repeatable: every program "
                        "once per impl, in this order; default jax)")
    p.add_argument("--peer-menagerie", default=None, help="run the Playground peer too (menagerie folder)")
    p.add_argument("--peer-timesteps", type=int, default=30_000_000)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                   help="TrainConfig / EnvConfig field for every row and the walking-check run (as in "
                        "python -m vs_paper.training), e.g. --set unroll_length=24 to try a sample-efficiency lever")
    a = p.parse_args(argv)
    configs(a.num_envs, a.iterations, a.overrides)  # fail now on a bad --set, not after a row
    for v in a.walk_variants:  # fail now, not after the throughput rows
        configs(a.num_envs, a.walk_iterations, [*a.overrides, *v.split()])
    if a.peer_menagerie:  # fail now, not after the throughput rows
        sys.path.insert(0, str(Path(__file__).parent))
        from playground_peer import check_menagerie

        try:
            check_menagerie(a.peer_menagerie)
        except ValueError as e:
            raise SystemExit(str(e)) from None
    # a number N: the first N policies of vs_paper/paper.py's list (a script need not write the list again)
    programs = [PAPER_POLICIES[:int(p)] if p.strip().isdigit() else tuple(p.split()) for p in a.programs] \
        or [("PLS",), PAPER_POLICIES]
    rows = throughput_rows(train_many, programs, a.impls or [None], a.num_envs, a.iterations, a.overrides)
    dev = jax.devices()[0]
    print(f"\ndevice: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}; {a.iterations} iterations a row"
          + (f"; overrides: {' '.join(a.overrides)}" if a.overrides else "; default TrainConfig and EnvConfig"))
    print_throughput(rows, bool(a.impls))
    if a.peer_menagerie:
        print(_peer_row(a.peer_menagerie, a.peer_timesteps))
    if a.walk_iterations <= 0:
        return
    print(f"\nPLS alone, trained once (one compiled program) for at most {a.walk_iterations} iterations, the walking "
          f"check (8 s at 0.5 m/s, DR off) after every {a.check_every}; first row: the configs above, then each "
          "--walk-variant on top of them", flush=True)
    table = ["| PLS alone | walking check first passed at [M env steps] | training wall to it [s, compile included] "
             "| checks [s] | errors at the checks [m/s] |", "|---|---|---|---|---|"]
    for label in ["configs above", *a.walk_variants]:
        extra = [] if label == "configs above" else label.split()
        w_env, w_cfg = configs(a.num_envs, a.walk_iterations, [*a.overrides, *extra])
        r = walk_row(train, evaluate.walking_check, w_env, w_cfg, a.check_every)
        steps = f"{r['env_steps'] / 1e6:.1f}" if r["passed"] else f"not within {r['env_steps'] / 1e6:.1f}"
        table.append(f"| {label} | {steps} | {r['train_s']:.0f} | {r['check_s']:.0f} | "
                     + " ".join(f"{e:.3f}" for e in r["errors"]) + " |")
        print(f"{label}: {steps} M env steps, {r['train_s']:.0f} s training, {r['check_s']:.0f} s checks", flush=True)
    print("\n".join(table))


def throughput_rows(train_many, programs, impls, num_envs: int, iterations: int, overrides=()) -> list[dict]:
    """One row per program (a tuple of policy names) and MJX implementation (``physics_impl``; None: as
    ``overrides`` leave it), in that order: ``train_many``'s median env steps/s over the iterations after
    the first (which compiles), per policy and all together, the first iteration's wall and the row's.
    ``train_many`` is ``vs_paper.train.train_many`` (passed in so a test can count the calls)."""
    rows = []
    for names in programs:
        for impl in impls:
            env_cfg, cfg = configs(num_envs, iterations, [*overrides, *([f"physics_impl={impl}"] if impl else [])])
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.time()
                res = train_many(names, env_cfg, cfg, tmp, progress=False)
                m = next(iter(res.values())).metrics
                sps = float(np.median([r["steps_per_s"] for r in m[1:]])) if len(m) > 1 else float("nan")
                rows.append({"program": names, "impl": env_cfg.physics_impl, "envs": num_envs * len(names), "sps": sps,
                             "total": sps * len(names), "first_s": m[0]["wall_s"], "wall_s": time.time() - t0})
    return rows


def print_throughput(rows: list[dict], by_impl: bool) -> None:
    """The throughput table (``by_impl``: with the implementation's column, and each warp row's speed-up
    over the jax row of the same program)."""
    print("| policies in the program | envs | env steps/s per policy | env steps/s, all "
          "| first iteration (compile) [s] | row wall [s] |" + (" MJX impl | against jax |" if by_impl else ""))
    print("|---|---|---|---|---|---|" + ("---|---|" if by_impl else ""))
    jax_total = {r["program"]: r["total"] for r in rows if r["impl"] == "jax"}
    for r in rows:
        n = len(r["program"])
        label = f"{n} ({' '.join(r['program'])})" if by_impl else f"{n}"
        line = f"| {label} | {r['envs']} | {r['sps']:,.0f} | {r['total']:,.0f} | {r['first_s']:.0f} | {r['wall_s']:.0f} |"
        if by_impl:
            ref = jax_total.get(r["program"])
            line += f" {r['impl']} | {r['total'] / ref:.2f}x |" if ref else f" {r['impl']} | — |"
        print(line)


def walk_row(train, walking_check, env_cfg, cfg, check_every: int) -> dict:
    """Train PLS from scratch in one run (no resumes) and stop at the first passing walking check.

    ``train`` and ``walking_check`` are ``vs_paper.training.trainer.train`` and ``vs_paper.evaluate.walking_check``
    (passed in so a test can run this on a toy env). Returns ``passed``, ``env_steps`` (at the first pass,
    else at the end), ``train_s`` (wall from the call to the pass, compile included, checks excluded),
    ``check_s`` (the checks' wall) and ``errors`` (|mean v_x − 0.5| [m/s] at every check)."""
    out = {"passed": False, "env_steps": 0, "train_s": 0.0, "check_s": 0.0, "errors": []}
    t0 = time.time()

    def on_iteration(it, params):
        if it % check_every:
            return False
        t = time.time()
        chk = walking_check("PLS", params, base_config=env_cfg)
        out["check_s"] += time.time() - t
        out["errors"].append(chk["vel_error"])
        out["env_steps"] = it * cfg.steps_per_iteration
        out["passed"] = chk["passes"]
        out["train_s"] = time.time() - t0 - out["check_s"]
        return out["passed"]

    r = train("PLS", env_cfg, cfg, out_dir=None, progress=False, on_iteration=on_iteration)
    if not out["passed"]:
        out["env_steps"] = r.env_steps
        out["train_s"] = time.time() - t0 - out["check_s"]
    return out


def configs(num_envs: int, iterations: int, overrides=()):
    """``(EnvConfig, TrainConfig)`` of the benchmark: ``num_envs`` per policy, ``iterations`` a row, no
    checkpoints, then the ``FIELD=VALUE`` overrides (``--set``); a bad one exits with the reason."""
    from vs_paper import config
    from vs_paper.policy_settings import PolicySettings
    from vs_paper.run_config import configs_from

    over = {"num_envs": num_envs, "num_iterations": iterations, "checkpoint_every": 10**9}
    for item in overrides:
        key, eq, value = item.partition("=")
        if not eq:
            raise SystemExit(f"--set {item!r}: write FIELD=VALUE")
        over[key.strip()] = config.parse_value(value)
    try:
        env_cfg, cfg, own = configs_from(over)
    except (TypeError, ValueError) as e:
        raise SystemExit(f"--set: {e}") from None
    if own != PolicySettings():  # the benchmark's policies are the paper's, with their default settings
        raise SystemExit(f"--set: the benchmark does not change a policy's own settings ({own})")
    return env_cfg, cfg


def _peer_row(menagerie, timesteps: int) -> str:
    """The Playground peer's row for the table above, from ``playground_peer.py`` in a subprocess (its own
    JAX process: this one's GPU memory is not handed over, so no preallocation there)."""
    script = Path(__file__).with_name("playground_peer.py")
    env = {**os.environ, "XLA_PYTHON_CLIENT_PREALLOCATE": "false"}
    r = subprocess.run([sys.executable, str(script), "--menagerie", str(menagerie), "--num-timesteps", str(timesteps)],
                       capture_output=True, text=True, env=env)
    rows = [ln for ln in r.stdout.splitlines() if ln.startswith("| Playground")]
    if r.returncode != 0 or not rows:
        tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-15:])
        return f"| Playground peer failed (exit {r.returncode}) | - | - | - | - | - |\n{tail}"
    # peer columns: name | envs | sps | env steps | first epoch [s] | wall [s]
    _, name, envs, sps, _, first, wall, _ = [c.strip() for c in rows[0].split("|")]
    return f"| {name} (peer, one policy) | {envs} | {sps} | {sps} | {first} (first epoch) | {wall} |"


if __name__ == "__main__":
    main()
