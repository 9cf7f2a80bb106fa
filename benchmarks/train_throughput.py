"""PPO training throughput for 1 and for 7 policies in one program, and wall time to a walking policy.

    python benchmarks/train_throughput.py --iterations 20 --walk-iterations 300 --check-every 25

Prints two markdown tables from one process on one device:
1. env steps/s of ``train_many`` with 1 policy (PLS) and with the 7 paper policies side by side (median
   over iterations after the first, which compiles), per policy and all together;
2. for PLS alone: the env steps and wall time (compile included) at which the walking check first
   passes (8 s at 0.5 m/s forward, DR off: |mean v_x − 0.5| ≤ 0.05 m/s and no fall), checked every
   ``--check-every`` iterations. ``--walk-iterations 0`` skips it.
With ``--peer-menagerie DIR`` it then runs MuJoCo Playground's Go1 joystick PPO with Playground's defaults
in a subprocess on the same device (``benchmarks/playground_peer.py``; DIR holds menagerie's
``unitree_go1/``) and adds its row to the first table. Run it with ``XLA_PYTHON_CLIENT_PREALLOCATE=false``
(``scripts/gpu.sh bench`` does): this process keeps the GPU memory it took, and the peer needs its own.
"""
from __future__ import annotations

import argparse
import dataclasses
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
    from vs_paper.train import train, train_many

    p = argparse.ArgumentParser()
    p.add_argument("--num-envs", type=int, default=4096, help="per policy")
    p.add_argument("--iterations", type=int, default=20, help="iterations timed per throughput row")
    p.add_argument("--walk-iterations", type=int, default=300)
    p.add_argument("--check-every", type=int, default=25)
    p.add_argument("--peer-menagerie", default=None, help="run the Playground peer too (menagerie folder)")
    p.add_argument("--peer-timesteps", type=int, default=30_000_000)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                   help="TrainConfig / EnvConfig field for every row and the walking-check run (as in "
                        "python -m vs_paper.train), e.g. --set unroll_length=24 to try a sample-efficiency lever")
    a = p.parse_args(argv)
    env_cfg, cfg = configs(a.num_envs, a.iterations, a.overrides)
    if a.peer_menagerie:  # fail now, not after the throughput rows
        sys.path.insert(0, str(Path(__file__).parent))
        from playground_peer import check_menagerie

        try:
            check_menagerie(a.peer_menagerie)
        except ValueError as e:
            raise SystemExit(str(e)) from None
    rows = []
    for names in (("PLS",), PAPER_POLICIES):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.time()
            res = train_many(names, env_cfg, cfg, tmp, progress=False)
            m = next(iter(res.values())).metrics
            sps = float(np.median([r["steps_per_s"] for r in m[1:]])) if len(m) > 1 else float("nan")
            rows.append((len(names), a.num_envs * len(names), sps, sps * len(names), m[0]["wall_s"], time.time() - t0))
    dev = jax.devices()[0]
    print(f"\ndevice: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}; {a.iterations} iterations a row"
          + (f"; overrides: {' '.join(a.overrides)}" if a.overrides else "; default TrainConfig and EnvConfig"))
    print("| policies in the program | envs | env steps/s per policy | env steps/s, all | first iteration (compile) [s] | row wall [s] |")
    print("|---|---|---|---|---|---|")
    for n, envs, sps, tot, first, wall in rows:
        print(f"| {n} | {envs} | {sps:,.0f} | {tot:,.0f} | {first:.0f} | {wall:.0f} |")
    if a.peer_menagerie:
        print(_peer_row(a.peer_menagerie, a.peer_timesteps))
    if a.walk_iterations <= 0:
        return
    walked, it_done = None, 0
    wcfg = dataclasses.replace(cfg, num_iterations=0, checkpoint_every=a.check_every)
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        while it_done < a.walk_iterations and walked is None:
            it_done = min(a.walk_iterations, it_done + a.check_every)
            r = train("PLS", env_cfg, dataclasses.replace(wcfg, num_iterations=it_done), out_dir=tmp,
                      resume=it_done > a.check_every, progress=False)
            chk = evaluate.walking_check("PLS", r.params, base_config=env_cfg)
            print(f"it {it_done}: {r.env_steps / 1e6:.1f} M steps, {time.time() - t0:.0f} s, walking check {chk}")
            if chk["vel_error"] <= 0.05 and not chk["fell"]:
                walked = (r.env_steps, time.time() - t0)
    print("| PLS alone | walking check first passed at [M env steps] | at [s wall, compile and checks included] |")
    print("|---|---|---|")
    w = f"{walked[0] / 1e6:.1f} | {walked[1]:.0f}" if walked else f"not within {it_done} iterations | -"
    print(f"| {a.num_envs} envs | {w} |")


def configs(num_envs: int, iterations: int, overrides=()):
    """``(EnvConfig, TrainConfig)`` of the benchmark: ``num_envs`` per policy, ``iterations`` a row, no
    checkpoints, then the ``FIELD=VALUE`` overrides (``--set``); a bad one exits with the reason."""
    from vs_paper import config
    from vs_paper.train import configs_from

    over = {"num_envs": num_envs, "num_iterations": iterations, "checkpoint_every": 10**9}
    for item in overrides:
        key, eq, value = item.partition("=")
        if not eq:
            raise SystemExit(f"--set {item!r}: write FIELD=VALUE")
        over[key.strip()] = config.parse_value(value)
    try:
        return configs_from(over)
    except (TypeError, ValueError) as e:
        raise SystemExit(f"--set: {e}") from None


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
