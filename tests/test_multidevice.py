"""The same train() code path shards the env batch over several devices (2 fake CPU devices here)."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, {root!r}); sys.path.insert(0, {tests!r})
    import jax
    from test_ppo import ReachEnv
    from vs_paper.config import TrainConfig
    from vs_paper.training.trainer import train
    out = {{}}
    for dev in (1, 2):
        cfg = TrainConfig(num_envs=32, unroll_length=10, num_iterations=4, num_minibatches=2, hidden=16, n_blocks=1,
                          init_std=0.5, learning_rate=1e-3, devices=dev)
        r = train("toy", None, cfg, progress=False, env=ReachEnv())
        out[dev] = [m["reward_per_step"] for m in r.metrics]
    print(json.dumps({{"n_devices": len(jax.devices()), "rewards": out}}))
""")


def test_two_devices_match_one():
    # the caller's XLA flags too (make test compiles at LLVM -O0), plus two host devices
    flags = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip()
    env = dict(os.environ, XLA_FLAGS=flags, JAX_PLATFORMS="cpu")
    code = SCRIPT.format(root=str(ROOT), tests=str(ROOT / "tests"))
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["n_devices"] == 2
    one, two = out["rewards"]["1"], out["rewards"]["2"]
    assert len(one) == len(two) == 4
    for a, b in zip(one, two):
        assert abs(a - b) <= 1e-4 + 1e-3 * abs(a), (one, two)
