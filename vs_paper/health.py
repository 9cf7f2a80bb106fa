"""Training health: whether a committed training run converged or failed, judged from its own
``metrics.csv`` and those of its siblings (the same policy name, other seeds).

A failed run is one that did not learn what its siblings learned under the same settings. Averaged in
with them it widens every interval over seeds and moves the means, so the report (figures/vs_paper.md)
names it and gives the seed-averaged cells over the converged seeds beside the all-seed ones
(:func:`vs_paper.tables.read_converged`). The verdict is computed on the fly from the committed files
(nothing is stored beside the policies); ``python -m vs_paper.health [ROOT]`` prints it.

A run **fails** when any one of these holds (:class:`HealthConfig` holds the thresholds):

* its final episode length [control steps] is below ``min_length_ratio`` (0.5) × its siblings' median:
  its episodes end in falls where theirs do not;
* its final training velocity error [m/s] is above ``max_vel_error_ratio`` (1.5) × its siblings' median;
* its exploration noise grew back: the geometric-mean action std at the end is above
  ``max_noise_regrowth`` (1.10) × its lowest ``window``-iteration mean. PPO's entropy bonus pushes every
  std up all the time; a policy that learns pulls it down and keeps it down.

"Final" is the mean over the last ``window`` (50) iterations. On the 21 committed runs (seeds 0–2 of 7
policies) the 20 others lie far inside all three: episode length ≥ 0.83 × their siblings' median,
velocity error ≤ 1.03 ×, noise regrowth ≤ 1.03 ×; P20 seed 0 has 0.31 ×, 2.7 × and 1.49 ×. The
thresholds sit between, with room on both sides: a run must be clearly worse than its siblings, not
merely the worst of three. The sibling criteria need at least one sibling; the trend needs none.

The geometric-mean std is taken from the logged entropy, ``exp(H/A − ½·ln(2πe))`` for a diagonal
Gaussian with ``A`` action dims (``meta.json``'s ``action_size``), not from the logged ``std`` column:
when several policies train in one program their actions are padded to the largest size (24) and
``std`` averages the padded dims too (fixed at the initial 0.5), which hides most of a 12-dim policy's
change. The entropy counts only the policy's own dims.

Layering: above :mod:`vs_paper.metrics` (imported where a file is read), beside :mod:`vs_paper.policies`.
"""
from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from vs_paper.outputs import POLICY_ROOT

#: ½·ln(2πe): a unit Gaussian's entropy per dimension [nats]
_GAUSS_ENTROPY = 0.5 + 0.5 * math.log(2 * math.pi)

CONVERGED, FAILED, UNJUDGED = "converged", "failed", "not judged"


@dataclass(frozen=True)
class HealthConfig:
    """The thresholds of the verdict (the module's docstring says why these values)."""

    window: int = 50
    """[iterations] averaged for the final values and for the noise trend."""
    min_iterations: int = 100
    """[iterations] fewer than this (e.g. a smoke run): no verdict, the trend is not yet a trend."""
    min_length_ratio: float = 0.5
    """[-] final episode length below this × the siblings' median: failed."""
    max_vel_error_ratio: float = 1.5
    """[-] final velocity error above this × the siblings' median: failed."""
    max_noise_regrowth: float = 1.10
    """[-] final geometric-mean action std above this × its lowest window mean: failed."""


@dataclass(frozen=True)
class RunSummary:
    """One run's numbers from its metrics.csv (means over ``window`` iterations)."""

    iterations: int  # the last row's iteration
    episode_length: float  # [control steps] final mean length of the episodes that ended
    vel_error: float  # [m/s] final |command − body velocity| in the plane, training conditions
    entropy_start: float  # [nats] first window
    entropy_end: float  # [nats] last window
    noise_start: float  # [-] geometric-mean action std, first window (NaN without action size)
    noise_min: float  # [-] its lowest window mean over training
    noise_end: float  # [-] last window
    floored_reward_frac: float  # [-] share of steps whose total reward was floored at 0, last window


@dataclass(frozen=True)
class Verdict:
    """The health of one run: ``status`` converged / failed / not judged, and why."""

    policy: str
    seed: int
    status: str
    reasons: tuple[str, ...] = ()  # failed: each criterion met, with its numbers; not judged: why not
    run: RunSummary | None = None
    siblings: tuple[int, ...] = ()  # the seeds it was compared with

    @property
    def failed(self) -> bool:
        return self.status == FAILED


def _window_means(values: np.ndarray, window: int) -> np.ndarray:
    """Means of every ``window`` consecutive values (NaNs left out); one mean if there are fewer."""
    w = min(window, len(values))
    kernel = np.ones(w)
    ok = np.isfinite(values)
    sums = np.convolve(np.where(ok, values, 0.0), kernel, "valid")
    counts = np.convolve(ok.astype(float), kernel, "valid")
    with np.errstate(invalid="ignore", divide="ignore"):
        return sums / counts


def summarize(rows: Sequence[Mapping[str, float]], action_size: int | None,
              cfg: HealthConfig = HealthConfig()) -> RunSummary:
    """A run's :class:`RunSummary` from its metrics rows (:func:`vs_paper.metrics.read_metrics`, one per
    iteration, in order). ``action_size``: the policy's action dims (None: noise left NaN). A column the
    rows lack gives NaN."""
    def col(name):
        return np.array([r.get(name, math.nan) for r in rows], float)

    def last(name):
        return float(_window_means(col(name), cfg.window)[-1])

    ent = _window_means(col("entropy"), cfg.window)
    # entropy per dim is ½·ln(2πe) + mean log std: the window means of ln(geometric-mean std)
    noise = np.exp(ent / action_size - _GAUSS_ENTROPY) if action_size else np.full_like(ent, math.nan)
    finite = noise[np.isfinite(noise)]
    return RunSummary(
        iterations=int(rows[-1]["iteration"]), episode_length=last("episode_length"), vel_error=last("vel_error"),
        entropy_start=float(ent[0]), entropy_end=float(ent[-1]), noise_start=float(noise[0]),
        noise_min=float(finite.min()) if len(finite) else math.nan, noise_end=float(noise[-1]),
        floored_reward_frac=last("floored_reward_frac"))


def _median(values) -> float:
    v = [x for x in values if math.isfinite(x)]
    return float(np.median(v)) if v else math.nan


def judge(run: RunSummary, siblings: Sequence[RunSummary], cfg: HealthConfig = HealthConfig()) -> tuple[str, ...]:
    """The criteria ``run`` meets against its ``siblings`` (other seeds of its policy), each with its
    numbers; empty: converged. Each criterion is one-sided (worse than the siblings, never better)."""
    reasons = []
    length = _median(s.episode_length for s in siblings)
    if math.isfinite(length) and run.episode_length < cfg.min_length_ratio * length:
        reasons.append(f"final episode length {run.episode_length:.0f} control steps, "
                       f"{run.episode_length / length:.2f} × its siblings' median {length:.0f} "
                       f"(< {cfg.min_length_ratio:g} ×): its episodes end in falls")
    err = _median(s.vel_error for s in siblings)
    if math.isfinite(err) and run.vel_error > cfg.max_vel_error_ratio * err:
        reasons.append(f"final velocity error {run.vel_error:.3f} m/s, {run.vel_error / err:.2f} × its "
                       f"siblings' median {err:.3f} (> {cfg.max_vel_error_ratio:g} ×)")
    if math.isfinite(run.noise_min) and run.noise_end > cfg.max_noise_regrowth * run.noise_min:
        reasons.append(f"action noise grew back: geometric-mean action std {run.noise_end:.3f} at the end, "
                       f"{run.noise_end / run.noise_min:.2f} × its lowest {cfg.window}-iteration mean "
                       f"{run.noise_min:.3f} (> {cfg.max_noise_regrowth:g} ×); entropy "
                       f"{run.entropy_start:.2f} → {run.entropy_end:.2f} nats")
    return tuple(reasons)


def judge_policies(runs: Mapping[tuple[str, int], RunSummary | str],
                   cfg: HealthConfig = HealthConfig()) -> dict[tuple[str, int], Verdict]:
    """A :class:`Verdict` for every ``(policy, seed)`` of ``runs`` (its summary, or a string: why it has
    none). Siblings are the other seeds of the same policy that have a summary of at least
    ``cfg.min_iterations`` iterations."""
    judged = {k: r for k, r in runs.items() if isinstance(r, RunSummary) and r.iterations >= cfg.min_iterations}
    out = {}
    for (name, seed), run in runs.items():
        if isinstance(run, str):
            out[(name, seed)] = Verdict(name, seed, UNJUDGED, (run,))
            continue
        if (name, seed) not in judged:
            out[(name, seed)] = Verdict(name, seed, UNJUDGED, (f"only {run.iterations} iterations "
                                                              f"(< {cfg.min_iterations})",), run)
            continue
        sib = {s: r for (n, s), r in judged.items() if n == name and s != seed}
        reasons = judge(run, list(sib.values()), cfg)
        out[(name, seed)] = Verdict(name, seed, FAILED if reasons else CONVERGED, reasons, run, tuple(sorted(sib)))
    return out


def read_run(policy_dir: Path, cfg: HealthConfig = HealthConfig()) -> RunSummary | str:
    """The :class:`RunSummary` of ``policy_dir``'s metrics.csv (action size from its meta.json), or a
    string saying why there is none."""
    from vs_paper.metrics import read_metrics  # imports JAX (checkpoint's writer): only when a file is read

    d = Path(policy_dir)
    if not (d / "metrics.csv").is_file():
        return "no metrics.csv"
    rows = read_metrics(d)
    if not rows:
        return "metrics.csv has no rows"
    meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
    return summarize(rows, meta.get("action_size"), cfg)


def training_health(root: str | Path = POLICY_ROOT, names=None,
                    cfg: HealthConfig = HealthConfig()) -> dict[tuple[str, int], Verdict]:
    """``{(policy, seed): Verdict}`` for every ``<root>/<policy>/seed<N>/`` (of the policies ``names``;
    None: all), in :func:`vs_paper.policies.find_policies`' order."""
    from vs_paper.policies import find_policies

    found = find_policies(root, names)
    runs = {(name, int(d.name.removeprefix("seed"))): read_run(d, cfg) for name, dirs in found.items() for d in dirs}
    return judge_policies(runs, cfg)


def failed_runs(root: str | Path = POLICY_ROOT, cfg: HealthConfig = HealthConfig()) -> frozenset[tuple[str, int]]:
    """The ``(policy, seed)`` pairs under ``root`` whose training failed."""
    return frozenset(k for k, v in training_health(root, None, cfg).items() if v.failed)


def health_rows(verdicts: Mapping[tuple[str, int], Verdict]) -> list[dict]:
    """One flat dict per run (the CLI's table and the report's): numbers rounded for reading."""
    rows = []
    for (name, seed), v in verdicts.items():
        r = v.run

        def num(x, f):
            return format(x, f) if r is not None and math.isfinite(x) else "—"

        rows.append({"policy": f"{name}/seed{seed}", "verdict": v.status,
                     "iterations": str(r.iterations) if r else "—",
                     "episode length": num(r.episode_length if r else math.nan, ".0f"),
                     "vel error [m/s]": num(r.vel_error if r else math.nan, ".3f"),
                     "action std start → lowest → end": (f"{num(r.noise_start, '.3f')} → {num(r.noise_min, '.3f')} → "
                                                          f"{num(r.noise_end, '.3f')}" if r else "—"),
                     "entropy start → end [nats]": (f"{num(r.entropy_start, '.2f')} → {num(r.entropy_end, '.2f')}"
                                                    if r else "—"),
                     "reward clipped to 0": num(100 * r.floored_reward_frac if r else math.nan, ".1f") + " %",
                     "reasons": "; ".join(v.reasons)})
    return rows


def main(argv=None) -> int:
    """``python -m vs_paper.health [ROOT]``: the training health of every policy under ROOT (default
    data/policies), one line per run; exit status 0 (a failed run is a finding, not an error)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) > 1 or (argv and argv[0].startswith("-")):
        print(main.__doc__, file=sys.stderr)
        return 2
    root = Path(argv[0]) if argv else POLICY_ROOT
    try:
        rows = health_rows(training_health(root))
    except (OSError, ValueError) as e:
        print(e, file=sys.stderr)
        return 1
    for r in rows:
        print(f"{r['policy']:<16} {r['verdict']:<10} it {r['iterations']:>5}  length {r['episode length']:>4}  "
              f"vel err {r['vel error [m/s]']}  std {r['action std start → lowest → end']}  "
              f"clipped {r['reward clipped to 0']:>7}" + (f"\n    {r['reasons']}" if r["reasons"] else ""))
    n_failed = sum(r["verdict"] == FAILED for r in rows)
    print(f"{len(rows)} runs under {root}: {n_failed} failed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
