"""vs_paper.robot's loop timing over DDS: state-to-command latency and tick jitter, against robot_sim on ``lo``.

    python benchmarks/robot_latency.py [--export data/export/PLS_blind] [--seconds 20] [--runs 1] [--cpu 1]

Runs ``python -m vs_paper.robot_sim`` (standing) and ``python -m vs_paper.robot --seconds S`` (stand-up,
then S s of policy at zero command), both on one core and, as root, under SCHED_FIFO (as
tests/test_robot_dds.py does), ``--runs`` times, then joins each run's logs and prints a markdown table
per run and one of all runs together:

* **phase**: at a tick's start, the time since robot_sim last wrote a LowState (it writes every 5 ms, a
  Go2 every 2 ms, and neither is in step with the controller's 20 ms ticks; both processes read one
  monotonic clock). It is set when the controller starts and stays put through a run, so it differs
  between runs and, with it, everything below that includes the state's age;
* **in the loop**: from the moment the loop first read a LowState to the tick's command written to DDS
  (``Go2Link.send``): the state's age when the tick starts plus the tick's work;
* **end to end**: from robot_sim writing that LowState to the first LowCmd frame with that tick's targets
  (DDS source timestamps): DDS both ways, the 2 ms poll, the policy. Joined on exact float32 values: the
  state's joint angles, the command's targets;
* **tick jitter**: a tick's start minus its 20 ms schedule; **tick interval at the robot**: between
  first frames of consecutive ticks' commands, as robot_sim received them; **LowCmd interval**: between
  consecutive LowCmd frames (the tick's command, then the same again at every 2 ms poll).
"""
from __future__ import annotations

import argparse
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def run_pair(export: str, seconds: float, cpu: int, out: Path) -> tuple[dict, dict]:
    rt = os.geteuid() == 0
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}

    def spawn(args, prio, log):
        return subprocess.Popen(["taskset", "-c", str(cpu), sys.executable, "-m", *args,
                                 *(["--realtime", str(prio)] if rt else [])],
                                cwd=ROOT, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT)

    sim_txt = out / "sim.txt"
    sim = spawn(["vs_paper.robot_sim", "--start", "standing", "--log", str(out / "sim.npz")], 60, sim_txt)
    t_end = time.monotonic() + 30
    while "waiting for LowCmd" not in sim_txt.read_text():
        if sim.poll() is not None or time.monotonic() > t_end:
            raise SystemExit(f"robot_sim did not start:\n{sim_txt.read_text()}")
        time.sleep(0.05)
    ctl = spawn(["vs_paper.robot", "--net", "lo", export, "--seconds", str(seconds), "--log", str(out / "ctl.npz")],
                50, out / "ctl.txt")
    rc = ctl.wait(timeout=seconds + 60)
    sim.send_signal(signal.SIGTERM)
    sim.wait(timeout=30)
    if rc != 0:
        raise SystemExit(f"vs_paper.robot exited {rc}:\n{(out / 'ctl.txt').read_text()}")
    return dict(np.load(out / "sim.npz")), dict(np.load(out / "ctl.npz"))


def phase(sim: dict, ctl: dict) -> np.ndarray:
    """Per policy tick [s]: its start minus the last LowState write before it (module docstring)."""
    start = ctl["start"][ctl["phase"] == 1]
    i = np.searchsorted(sim["pub_t"], start) - 1
    return start - sim["pub_t"][np.maximum(i, 0)]


def join(sim: dict, ctl: dict) -> dict:
    """Per-quantity samples [s] from the two logs (module docstring)."""
    pub = {}
    for q, wall in zip(sim["pub_q"], sim["pub_wall"]):
        pub.setdefault(q.astype(np.float32).tobytes(), wall)
    cmd = {}
    for q, written in zip(sim["cmd_q"], sim["cmd_written"]):
        cmd.setdefault(q.astype(np.float32).tobytes(), written)
    walk = ctl["phase"] == 1
    e2e, firsts = [], []
    for q, q_des in zip(ctl["q"][walk], ctl["q_des"][walk]):
        a, b = pub.get(q.astype(np.float32).tobytes()), cmd.get(q_des.astype(np.float32).tobytes())
        if b is not None:
            firsts.append(b)
            if a is not None:
                e2e.append(b - a)
    return {"phase (tick start - last LowState written)": phase(sim, ctl),
            "state age at the tick (state first read -> tick start)": (ctl["start"] - ctl["seen"])[walk],
            "tick compute (tick start -> command written)": (ctl["sent"] - ctl["start"])[walk],
            "in the loop (state first read -> command written)": (ctl["sent"] - ctl["seen"])[walk],
            "end to end (LowState written -> LowCmd written)": np.array(e2e),
            "tick jitter (start - schedule)": (ctl["start"] - ctl["t"])[walk],
            "tick interval at the robot": np.diff(np.sort(firsts)),
            "LowCmd interval (all frames)": np.diff(np.sort(sim["cmd_written"]))}


def table(samples: dict) -> str:
    rows = ["| quantity | n | p50 [ms] | p95 [ms] | p99 [ms] | max [ms] |", "|---|---|---|---|---|---|"]
    for name, v in samples.items():
        v = np.asarray(v) * 1e3
        if v.size == 0:
            rows.append(f"| {name} | 0 | — | — | — | — |")
            continue
        p50, p95, p99 = np.percentile(v, [50, 95, 99])
        rows.append(f"| {name} | {v.size} | {p50:.2f} | {p95:.2f} | {p99:.2f} | {v.max():.2f} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--export", default=str(ROOT / "data" / "export" / "PLS_blind"))
    p.add_argument("--seconds", type=float, default=20.0, help="of policy, after the 3 s stand-up")
    p.add_argument("--runs", type=int, default=1, help="controller starts, each with its own phase")
    p.add_argument("--cpu", type=int, default=max(os.sched_getaffinity(0)), help="the one core both run on")
    a = p.parse_args(argv)
    print(f"{platform.node()}: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}; both processes on core {a.cpu}, "
          f"{'SCHED_FIFO' if os.geteuid() == 0 else 'normal priority'}")
    pooled: dict = {}
    for run in range(a.runs):
        with tempfile.TemporaryDirectory() as tmp:
            sim, ctl = run_pair(a.export, a.seconds, a.cpu, Path(tmp))
        samples = join(sim, ctl)
        for k, v in samples.items():
            pooled.setdefault(k, []).append(np.asarray(v))
        print(f"\nrun {run + 1}: {int((ctl['phase'] == 1).sum())} policy ticks ({a.seconds:g} s) of "
              f"{Path(a.export).name}, load average {os.getloadavg()[0]:.1f}; stalls (>20 ms late) of robot_sim: "
              f"{len(sim['stall_s'])}, of the controller (>10 ms between polls): {int(ctl['stalls'])}\n")
        print(table(samples))
    if a.runs > 1:
        print(f"\nall {a.runs} runs together:\n")
        print(table({k: np.concatenate(v) for k, v in pooled.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
