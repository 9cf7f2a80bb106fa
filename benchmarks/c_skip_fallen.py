"""Push trials on MuJoCo C with and without one of the C engine's savings, in one process, alternating: CPU
seconds per trial chunk, the share of MuJoCo C's work the saving saves, and whether the outcomes are bitwise
the same as the other arm's and as the committed trial tables'.

    python benchmarks/c_skip_fallen.py data/policies/PLS/seed0 data/policies/P20/seed0 --reps 3
    python benchmarks/c_skip_fallen.py data/policies/PLS/seed0 --lever share

``--lever skip`` (default): "skip" is ``evaluate.push_trials`` as ``make paper`` runs it
(``CPhysics.restarted_frozen``: a trial the env restarted after its fall is no longer simulated);
"simulate" runs the same trials with that switched off. ``--lever share`` (DR off only, where push_trials
uses it): "share" simulates the envs whose inputs to a control step are bitwise the same once
(``CPhysics.identical_shared``: the trials still walking the nominal trajectory before their pushes),
"simulate" simulates each; the fallen-trial skip is on in both. Per policy folder and DR setting (the
narrow push-test DR, then DR off) both arms run ``--trials``
trials in chunks of ``--batch`` (the policy's own seed and env config, as ``make paper``), after one
untimed warm-up run that compiles the programs. The times are the process's CPU seconds (every thread)
and the CPU seconds inside MuJoCo C's control steps, medians over ``--reps``; the order of the two arms
alternates from rep to rep, so drift of a shared machine hits both. Prints a markdown table; exit status 0
where every outcome is the same, 1 where one differs, 2 on bad arguments.
"""
from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
TABLES = ROOT / "figures" / "tables"
COMMITTED_BATCH = 1000  # make paper's chunk (pipeline.push)


#: lever -> (the CPhysics context manager push_trials enters, the DR settings where it does)
LEVERS = {"skip": ("restarted_frozen", (True, False)), "share": ("identical_shared", (False,))}


@contextlib.contextmanager
def _simulated_on(lever: str = "skip"):
    """Within it, push_trials' C engine runs without ``lever``'s saving: it simulates a fallen trial on
    (skip), or each env of a repeated row (share)."""
    from vs_paper import cphysics

    name = LEVERS[lever][0]
    saving = getattr(cphysics.CPhysics, name)
    setattr(cphysics.CPhysics, name, lambda self: contextlib.nullcontext())
    try:
        yield
    finally:
        setattr(cphysics.CPhysics, name, saving)


def _committed(mode: str, seed: int, dr: bool, n: int, batch: int) -> np.ndarray | None:
    """The first ``n`` outcomes of ``mode`` (the policy folder's parent) and ``seed`` in the committed trial
    table, or None where it has none or these are not its trials (a chunk of another size draws others)."""
    import pandas as pd

    path = TABLES / ("push_success_trials.csv" if dr else "push_success_nodr_trials.csv")
    if not path.exists() or batch != COMMITTED_BATCH or n % batch:
        return None
    d = pd.read_csv(path)
    rows = d[(d["mode"] == mode) & (d["seed"] == seed)]["success"].to_numpy(bool)
    return rows[:n] if len(rows) >= n else None


class StepTimer:
    """CPU seconds (the calling thread's) inside ``mujoco.batch.Batch.step``: MuJoCo C's own stepping, looked
    up when each control step runs, so it also times programs compiled before it was installed."""

    def __init__(self):
        self.seconds = 0.0

    @contextlib.contextmanager
    def installed(self):
        from mujoco import batch

        step = batch.Batch.step

        def timed(b, *args, **kw):
            t0 = time.thread_time()
            try:
                return step(b, *args, **kw)
            finally:
                self.seconds += time.thread_time() - t0

        batch.Batch.step = timed
        try:
            yield self
        finally:
            batch.Batch.step = step


def measure(policy_dir: str, dr: bool, trials: int, batch: int, reps: int, lever: str = "skip") -> dict:
    """One row: medians of the process CPU seconds and MuJoCo C's CPU seconds per arm (``lever``'s name for
    the arm with the saving, "simulate" for the one without), and the bit checks."""
    from vs_paper import evaluate
    from vs_paper.checkpoint import load_policy, read_settings

    params, env_cfg, _, meta = load_policy(policy_dir)
    own = read_settings(policy_dir)
    timer = StepTimer()

    def run():
        return evaluate.push_trials(own, params, trials, domain_rand=dr, seed=meta["seed"], base_config=env_cfg,
                                    batch=batch, engine="c")

    with timer.installed():
        first = run()  # compiles the programs every later call reuses
        out = {lever: [], "simulate": []}
        for rep in range(reps):
            for arm in ((lever, "simulate") if rep % 2 == 0 else ("simulate", lever)):
                timer.seconds = 0.0
                t0 = time.process_time()
                with _simulated_on(lever) if arm == "simulate" else contextlib.nullcontext():
                    got = run()
                out[arm].append((time.process_time() - t0, timer.seconds, got["success"]))
    outcomes = [s for arm in out.values() for _, _, s in arm]
    committed = _committed(Path(policy_dir).resolve().parent.name, meta["seed"], dr, trials, batch)
    med = {arm: (float(np.median([t for t, _, _ in v])), float(np.median([c for _, c, _ in v]))) for arm, v in out.items()}
    return {"policy": policy_dir, "dr": dr, "trials": trials, "failed": int((~first["success"]).sum()), "lever": lever,
            "cpu": med, "same": all(np.array_equal(s, first["success"]) for s in outcomes),
            "committed": None if committed is None else bool(np.array_equal(committed, first["success"]))}


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.3f}" if b > 0 else "—"


def markdown(rows: list[dict]) -> str:
    k = rows[0]["lever"] if rows else "skip"
    head = (f"| policy | DR | trials | fell | CPU-s simulate | CPU-s {k} | {k} / simulate | MuJoCo C simulate | "
            f"MuJoCo C {k} | C {k} / simulate | outcomes the same | as committed |\n|" + "---|" * 12)
    lines = [head]
    for r in rows:
        (ts, cs), (tk, ck) = r["cpu"]["simulate"], r["cpu"][r["lever"]]
        committed = {None: "not its trials", True: "yes", False: "**no**"}[r["committed"]]
        lines.append(f"| {r['policy']} | {'narrow' if r['dr'] else 'off'} | {r['trials']} | {r['failed']} | "
                     f"{ts:.1f} | {tk:.1f} | {_ratio(tk, ts)} | {cs:.1f} | {ck:.1f} | {_ratio(ck, cs)} | "
                     f"{'yes' if r['same'] else '**no**'} | {committed} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("policies", nargs="+", help="policy folders (data/policies/MODE/seedN)")
    p.add_argument("--trials", type=int, default=1000, help="trials per DR setting and run (default 1000)")
    p.add_argument("--batch", type=int, default=1000, help="trials per chunk, as make paper (default 1000)")
    p.add_argument("--reps", type=int, default=3, help="timed runs of each arm, alternating (default 3)")
    p.add_argument("--lever", choices=sorted(LEVERS), default="skip",
                   help="the saving to time: skip (fallen trials) or share (repeated rows, DR off); default skip")
    a = p.parse_args(argv)
    if a.trials < 1 or a.batch < 1 or a.reps < 1:
        p.error("--trials, --batch and --reps must be at least 1")
    for d in a.policies:
        if not (Path(d) / "meta.json").exists():
            p.error(f"{d}: no policy folder (no meta.json)")
    rows = [measure(d, dr, a.trials, a.batch, a.reps, a.lever) for d in a.policies for dr in LEVERS[a.lever][1]]
    print(markdown(rows))
    return 0 if all(r["same"] and r["committed"] is not False for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
