"""Peer benchmark: MuJoCo Playground's ``Go1JoystickFlatTerrain`` PPO (brax) with its own defaults.

    python benchmarks/playground_peer.py --menagerie /path/to/mujoco_menagerie [--num-timesteps 50000000]

Prints one markdown row: the device, brax's own training env steps/s (``training/sps``, rollouts and
updates without the evaluation episodes; median over the training epochs after the first, whose time
includes compilation), the wall time to the end of the first epoch (compile included) and in all. Every training setting is
Playground's default for the task (``locomotion_params.brax_ppo_config``: 8,192 envs, unroll 20,
32 minibatches of 256 envs, 4 updates per batch) except ``num_timesteps`` and ``num_evals``, which only
bound the run, and the MJX backend: Playground 0.2.0 defaults the task to MuJoCo Warp (``impl="warp"``),
whose ``warp-lang`` wheel this project does not install, so the peer runs on MJX's JAX backend
(``--impl jax``, the backend vs_paper uses).

Needs ``playground`` (0.2.0), ``brax`` (0.14.2), ``ml_collections``, ``mediapy`` on the path, and a folder
holding menagerie's ``unitree_go1/`` (go1.xml, scene.xml, assets/): Playground otherwise ``git clone``s
the whole menagerie when the env is first made, which fails offline. brax 0.14.2's PPO calls
``jax.device_put_replicated``, removed in jax 0.10 (google/brax#671); this script puts a replacement
in its place when it is missing (:func:`device_put_replicated`).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ENV_NAME = "Go1JoystickFlatTerrain"


def device_put_replicated(x, devices):
    """``x`` (a pytree) copied onto each of ``devices``, stacked along a new leading axis sharded over them:
    what the removed ``jax.device_put_replicated`` returned, so that brax's ``pmap``-ed PPO runs."""
    import jax
    import jax.numpy as jnp
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    devices = list(devices)
    sharding = NamedSharding(Mesh(devices, ("d",)), PartitionSpec("d"))

    def put(a):
        a = jnp.asarray(a)
        shards = [jax.device_put(a[None], d) for d in devices]
        return jax.make_array_from_single_device_arrays((len(devices),) + a.shape, sharding, shards)

    return jax.tree.map(put, x)


def check_menagerie(path) -> Path:
    """The menagerie folder, or a ValueError that says what is missing and where to get it."""
    if not path:
        raise ValueError("no menagerie folder: pass --menagerie DIR (or set MENAGERIE_DIR) to a folder holding "
                         "menagerie's unitree_go1/ (git clone https://github.com/google-deepmind/mujoco_menagerie)")
    p = Path(path).expanduser().resolve()
    need = [p / "unitree_go1" / "go1.xml", p / "unitree_go1" / "assets"]
    missing = [str(x) for x in need if not x.exists()]
    if missing:
        raise ValueError(f"{p} is not a menagerie folder with the Go1 model: missing {', '.join(missing)}")
    return p


def main(argv=None) -> dict:
    a = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    a.add_argument("--menagerie", default=os.environ.get("MENAGERIE_DIR"),
                   help="folder holding menagerie's unitree_go1/ (default $MENAGERIE_DIR)")
    a.add_argument("--num-timesteps", type=int, default=50_000_000, help="env steps to train (bounds the run)")
    a.add_argument("--num-evals", type=int, default=5,
                   help="evaluations: one before training, then one after each training epoch (>= 3)")
    a.add_argument("--impl", default="jax", help="MJX backend of the env (Playground's default is warp)")
    a.add_argument("--num-envs", type=int, default=None, help="default: Playground's (8192)")
    a.add_argument("--batch-size", type=int, default=None, help="default: Playground's (256)")
    a.add_argument("--num-minibatches", type=int, default=None, help="default: Playground's (32)")
    args = a.parse_args(argv)
    if args.num_evals < 3:
        raise SystemExit(f"--num-evals {args.num_evals}: want at least 3 (an evaluation before training, a first "
                         "epoch that includes compilation, and at least one timed epoch)")
    try:
        menagerie = check_menagerie(args.menagerie)
    except ValueError as e:
        raise SystemExit(str(e)) from None

    import functools

    import jax
    from etils import epath

    if not hasattr(jax, "device_put_replicated"):
        jax.device_put_replicated = device_put_replicated
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo
    from mujoco_playground import registry, wrapper
    from mujoco_playground._src import mjx_env
    from mujoco_playground.config import locomotion_params

    mjx_env.MENAGERIE_PATH = epath.Path(menagerie)  # never clone: the Go1 model is read from here
    env_cfg = registry.get_default_config(ENV_NAME)
    env_cfg.impl = args.impl
    env = registry.load(ENV_NAME, config=env_cfg)
    cfg = locomotion_params.brax_ppo_config(ENV_NAME)
    cfg.num_timesteps = args.num_timesteps
    cfg.num_evals = args.num_evals
    for k in ("num_envs", "batch_size", "num_minibatches"):
        if getattr(args, k) is not None:
            setattr(cfg, k, getattr(args, k))
    params = dict(cfg)
    net = params.pop("network_factory")
    params.pop("num_resets_per_eval", None)  # used by Playground's own runner, not brax's train()
    stamps = []

    def progress(step, metrics):
        stamps.append((time.perf_counter(), int(step), float(metrics.get("training/sps", float("nan")))))
        print(f"  {int(step):>11,} env steps  {stamps[-1][0] - t0:7.1f} s  training/sps "
              f"{stamps[-1][2]:,.0f}  eval reward {float(metrics.get('eval/episode_reward', float('nan'))):.2f}",
              flush=True)

    t0 = time.perf_counter()
    ppo.train(environment=env, eval_env=registry.load(ENV_NAME, config=env_cfg), progress_fn=progress,
              network_factory=functools.partial(ppo_networks.make_ppo_networks, **net),
              randomization_fn=registry.get_domain_randomizer(ENV_NAME), wrap_env_fn=wrapper.wrap_for_brax_training,
              **params)
    wall = time.perf_counter() - t0
    sps = [s for _, _, s in stamps[2:] if s == s]  # stamps[0]: before training; [1]: the compiling epoch
    dev = jax.devices()[0]
    row = {"device": getattr(dev, "device_kind", dev.platform), "num_envs": cfg.num_envs,
           "env_steps": stamps[-1][1] if stamps else 0, "sps": statistics.median(sps) if sps else float("nan"),
           "first_epoch_s": (stamps[1][0] - t0) if len(stamps) > 1 else float("nan"), "wall_s": wall}
    print(f"\ndevice: {row['device']}; jax {jax.__version__}; Playground {ENV_NAME}, brax PPO, Playground's defaults "
          f"except num_timesteps={cfg.num_timesteps:,}, num_evals={cfg.num_evals}, impl={env_cfg.impl}")
    print("| peer | envs | training env steps/s (brax training/sps, median after the first epoch) | "
          "env steps | to the end of the first epoch (compile) [s] | wall [s] |")
    print("|---|---|---|---|---|---|")
    print(f"| Playground {ENV_NAME} PPO | {row['num_envs']:,} | {row['sps']:,.0f} | {row['env_steps']:,} | "
          f"{row['first_epoch_s']:.0f} | {row['wall_s']:.0f} |")
    return row


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
