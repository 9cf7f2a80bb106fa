"""What capping MuJoCo's Newton solver changes in what the evaluation reports (issue 47, item 2), on MuJoCo C.

    python scripts/solver_cap.py data/policies/PLS/seed0 data/policies/P50/seed0 --caps 1 2 3 \
        [--trials 2000] [--batch 1000] [--seconds 8] [--json out/solver_cap.json] [--markdown out/solver_cap.md]

For each policy folder, first with the model's own solver (``EnvConfig.solver_iterations`` = None: the MJCF's
6 iterations, the baseline) and then with ``solver_iterations`` = each cap, the report's protocols as
``make paper`` runs them on a CPU (MuJoCo C, :mod:`vs_paper.cphysics`; the policy's own env config, seed and
chunking, so the baseline's trials are those of the committed ``push_success*_trials.csv``):
- the push test with the narrow push-test DR and with DR off (``evaluate.push_trials``, ``--trials`` each);
- the heading test (``evaluate.tracking``: tracking error and cost of transport at ``paper.SPEEDS``).

A capped run draws the same forces, directions, starts and randomized models as the baseline (the same seeds:
only the physics differs), so its trials are paired with the baseline's. The verdicts, each at alpha = 0.05:
- push success, per DR setting over all trials: McNemar's exact test on the paired outcomes (binomial test of
  the discordant pairs); beside it, per cumulative force bin, both success rates with Newcombe's 95 %
  interval of their difference (unpaired, so wider than the paired test needs);
- tracking error and CoT: the mean over speeds and headings of the paired per-heading difference (cap minus
  baseline) with a 95 % percentile bootstrap interval (10,000 resamples of the heading pairs, seed 0).
"changes" where the test rejects (p < 0.05, or the interval excludes 0), else "no measurable change" (which
is not a proof of equality: the intervals say how large a change the trials could have missed).

Each run's time is measured in this process: the protocol's wall time (one compilation of the programs per
cap included, the same programs for every cap) and the CPU seconds spent in MuJoCo C itself (the work the cap
changes); both follow the machine's load while that run ran. Last, MuJoCo C alone for every cap side by side
on the same inputs (:func:`interleaved_timing`), which a shared machine's load slows alike. Exit status 0, or
2 on bad arguments.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ALPHA = 0.05
BOOTSTRAP = 10_000


class CTimer:
    """Seconds of CPU time (this thread) spent inside MuJoCo C's control steps, summed over envs made while
    it is installed (wraps :meth:`CPhysics._host`, which the jitted programs call back)."""

    def __init__(self):
        self.seconds = 0.0

    def install(self):
        from vs_paper import cphysics

        host = cphysics.CPhysics._host
        timer = self

        def timed(self_, *args):
            t0 = time.thread_time()
            try:
                return host(self_, *args)
            finally:
                timer.seconds += time.thread_time() - t0

        cphysics.CPhysics._host = timed
        return host

    @staticmethod
    def uninstall(host):
        from vs_paper import cphysics

        cphysics.CPhysics._host = host


def mcnemar(base: np.ndarray, capped: np.ndarray) -> dict:
    """McNemar's exact test of paired boolean outcomes: ``b`` (base succeeded, capped failed), ``c`` (the
    reverse) and the two-sided p-value of ``b`` among ``b + c`` under Binomial(b + c, 1/2)."""
    from scipy.stats import binomtest

    base, capped = np.asarray(base, bool), np.asarray(capped, bool)
    if base.shape != capped.shape:
        raise ValueError(f"paired outcomes of different sizes: {base.shape} and {capped.shape}")
    b, c = int((base & ~capped).sum()), int((~base & capped).sum())
    p = 1.0 if b + c == 0 else float(binomtest(b, b + c, 0.5).pvalue)
    return {"base_only": b, "capped_only": c, "same_outcome": float(np.mean(base == capped)), "p": p}


def paired_bootstrap(base, capped, n: int = BOOTSTRAP, seed: int = 0) -> tuple[float, float, float]:
    """Mean of ``capped - base`` (paired values) with its 95 % percentile bootstrap interval."""
    d = np.asarray(capped, float) - np.asarray(base, float)
    if d.ndim != 1 or len(d) == 0:
        raise ValueError(f"want a non-empty 1-d list of paired values, got shape {d.shape}")
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), size=(n, len(d)))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(d.mean()), float(lo), float(hi)


def _timed(fn, timer: CTimer):
    c0, t0 = timer.seconds, time.perf_counter()
    out = fn()
    return out, {"wall_s": time.perf_counter() - t0, "c_cpu_s": timer.seconds - c0}


def measure(folder: Path, cap: int | None, trials: int, batch: int, seconds: float, timer: CTimer) -> dict:
    """One policy at one cap (None: the model's own): the push trials (narrow DR, DR off) and the heading test
    on MuJoCo C, with their times."""
    from vs_paper import evaluate, paper
    from vs_paper.checkpoint import load_policy

    params, env_cfg, _, meta = load_policy(folder)
    cfg = env_cfg if cap is None else dataclasses.replace(env_cfg, solver_iterations=int(cap))
    iterations = evaluate._env_for(meta["mode"], cfg, "c").env.mj_model.opt.iterations
    out = {"policy": f"{folder.parent.name}/{folder.name}", "mode": meta["mode"], "seed": meta["seed"],
           "cap": cap, "iterations": int(iterations), "timing": {}}
    for dr, name in ((True, "push_dr"), (False, "push_nodr")):
        t, out["timing"][name] = _timed(lambda: evaluate.push_trials(
            meta["mode"], params, trials, domain_rand=dr, seed=meta["seed"], base_config=cfg, batch=batch,
            engine="c"), timer)
        out[name] = {k: v.tolist() for k, v in t.items()}
    rows, out["timing"]["tracking"] = _timed(lambda: evaluate.tracking(
        meta["mode"], params, paper.SPEEDS, seconds=seconds, base_config=cfg, engine="c"), timer)
    out["tracking"] = [{k: r[k] for k in ("speed_mps", "tracking_error", "cot", "falls", "heading_tracking_error",
                                           "heading_cot")} for r in rows]
    return out


def compare(base: dict, capped: dict) -> dict:
    """The verdicts of ``capped`` against ``base`` (one policy; see the module doc)."""
    from vs_paper import paper, stats

    v = {"policy": capped["policy"], "cap": capped["cap"]}
    for name in ("push_dr", "push_nodr"):
        b, c = base[name], capped[name]
        if not np.array_equal(b["force"], c["force"]) or not np.array_equal(b["angle"], c["angle"]):
            raise ValueError(f"{capped['policy']} cap {capped['cap']}: {name} drew other pushes than the baseline")
        sb, sc, f = (np.asarray(x) for x in (b["success"], c["success"], b["force"]))
        bins = []
        for edge in paper.FORCE_BINS:
            sel = f < edge
            n, kb, kc = int(sel.sum()), int(sb[sel].sum()), int(sc[sel].sum())
            d, lo, hi = stats.newcombe_diff(kc, n, kb, n)
            bins.append({"force_bin": f"<{edge:g}", "n": n, "base": 100 * kb / max(n, 1), "capped": 100 * kc / max(n, 1),
                         "diff": 100 * d, "ci": (100 * lo, 100 * hi)})
        m = mcnemar(sb, sc)
        v[name] = {"bins": bins, **m, "verdict": "changes" if m["p"] < ALPHA else "no measurable change"}
    for key, metric in (("heading_tracking_error", "tracking_error"), ("heading_cot", "cot")):
        pb = np.concatenate([r[key] for r in base["tracking"]])
        pc = np.concatenate([r[key] for r in capped["tracking"]])
        d, lo, hi = paired_bootstrap(pb, pc)
        per_speed = [{"speed_mps": rb["speed_mps"], "base": rb[metric], "capped": rc[metric]}
                     for rb, rc in zip(base["tracking"], capped["tracking"])]
        v[metric] = {"base": float(pb.mean()), "capped": float(pc.mean()), "diff": d, "ci": (lo, hi),
                     "per_speed": per_speed, "verdict": "changes" if lo > 0 or hi < 0 else "no measurable change"}
    v["falls"] = {"base": sum(r["falls"] for r in base["tracking"]), "capped": sum(r["falls"] for r in capped["tracking"])}
    return v


def _fmt_push(p: dict) -> str:
    whole = p["bins"][-1]
    return (f"{whole['base']:.2f} → {whole['capped']:.2f} ({whole['diff']:+.2f} [{whole['ci'][0]:+.2f}, "
            f"{whole['ci'][1]:+.2f}]); {p['same_outcome']:.2%} same, {p['base_only']}/{p['capped_only']}, "
            f"p = {p['p']:.3g}: {p['verdict']}")


def interleaved_timing(caps, n: int = 1000, steps: int = 40, seed: int = 0) -> dict:
    """CPU seconds of MuJoCo C per control step of ``n`` envs for the model's solver and each cap, measured
    side by side: every control step runs each engine (``CPhysics`` of the Go2 model with ``opt.iterations``
    = the cap; None: the model's own) on the same inputs, in an order that rotates, so that a busy CPU slows
    them alike (the protocols' own times above follow the load of the moment). The envs start standing at
    the default pose 2 cm up and follow random joint targets around it (PD gains of the paper's range) with
    randomized masses and friction: contact and solver work, not a trained gait. The first 5 steps are left
    out (the batch's first calls). Returns ``{cap: ms per control step}``."""
    from vs_paper import cphysics, go2

    engines = {}
    for cap in (None, *caps):
        m = go2.load_model()
        if cap is not None:
            m.opt.iterations = int(cap)
        engines[cap] = cphysics.CPhysics(m)
    m = engines[None].model
    rng = np.random.default_rng(seed)
    def f32(x):  # what the env hands the callback
        return np.asarray(x, np.float32)

    q0 = np.tile(m.key_qpos[0], (n, 1))
    q0[:, 2] += 0.02
    start = [f32(np.zeros(n)), f32(q0), f32(np.zeros((n, m.nv))), f32(np.zeros((n, m.nv)))]
    states = {cap: list(start) for cap in engines}
    dr = [f32(m.body_mass * rng.uniform(0.9, 1.1, (n, m.nbody))), f32(rng.uniform(0.4, 1.0, (n, m.ngeom))),
          f32(np.tile(m.opt.gravity, (n, 1)))]
    spent = dict.fromkeys(engines, 0.0)
    order = list(engines)
    for step in range(steps):
        cmd = [f32(m.key_qpos[0][7:] + rng.normal(0, 0.2, (n, 4, 12))), f32(rng.uniform(20, 60, (n, 4, 12))),
               f32(np.full((n, 4, 12), 1.0)), f32(np.zeros((n, 4, 2))), f32(np.ones(n))]
        for cap in order[step % len(order):] + order[:step % len(order)]:
            t0 = time.thread_time()
            out = engines[cap]._host(*states[cap], *cmd, *dr)
            if step >= 5:
                spent[cap] += time.thread_time() - t0
            states[cap] = list(out[:4])
    return {cap: 1000 * t / (steps - 5) for cap, t in spent.items()}


def markdown(runs: list[dict], verdicts: list[dict]) -> str:
    """The verdict table and the timing table."""
    lines = ["| policy | cap | push, narrow DR: success < 300 N [%] base → cap (diff [95 % CI]); same outcome; "
             "base-only/cap-only; McNemar | push, DR off: the same | tracking error [m/s] base → cap, diff [95 % CI] "
             "| CoT base → cap, diff [95 % CI] | tracking falls |", "|---|---|---|---|---|---|---|"]
    for v in verdicts:
        t, c = v["tracking_error"], v["cot"]
        lines.append(f"| {v['policy']} | {v['cap']} | {_fmt_push(v['push_dr'])} | {_fmt_push(v['push_nodr'])} | "
                     f"{t['base']:.4f} → {t['capped']:.4f}, {t['diff']:+.4f} [{t['ci'][0]:+.4f}, {t['ci'][1]:+.4f}]: "
                     f"{t['verdict']} | {c['base']:.4f} → {c['capped']:.4f}, {c['diff']:+.4f} [{c['ci'][0]:+.4f}, "
                     f"{c['ci'][1]:+.4f}]: {c['verdict']} | {v['falls']['base']} → {v['falls']['capped']} |")
    lines += ["", "| policy | cap (iterations) | push narrow DR: wall s / MuJoCo C CPU s | push DR off | tracking | "
              "C CPU s, all three, against the baseline's |", "|---|---|---|---|---|---|"]
    base_c = {r["policy"]: sum(t["c_cpu_s"] for t in r["timing"].values()) for r in runs if r["cap"] is None}
    for r in runs:
        tm = r["timing"]
        c = sum(t["c_cpu_s"] for t in tm.values())
        ratio = c / base_c[r["policy"]] if base_c.get(r["policy"]) else math.nan
        lines.append(f"| {r['policy']} | {'model (' if r['cap'] is None else ''}{r['iterations']}"
                     f"{')' if r['cap'] is None else ''} | "
                     + " | ".join(f"{tm[k]['wall_s']:.1f} / {tm[k]['c_cpu_s']:.1f}" for k in ("push_dr", "push_nodr", "tracking"))
                     + f" | {c:.1f} ({ratio:.2f}×) |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("policy_dirs", nargs="+", type=Path, metavar="POLICY_DIR")
    p.add_argument("--caps", nargs="+", type=int, default=[1, 2, 3], help="solver iteration caps (each >= 1)")
    p.add_argument("--trials", type=int, default=2000, help="push trials per DR setting (the push table's 2000)")
    p.add_argument("--batch", type=int, default=1000, help="push chunk size (the push table's 1000: the same bits)")
    p.add_argument("--seconds", type=float, default=8.0, help="[s] per heading of the heading test (the report's 8)")
    p.add_argument("--json", type=Path, default=None, help="write every trial and verdict here")
    p.add_argument("--markdown", type=Path, default=None, help="write the tables here (also printed)")
    a = p.parse_args(argv)
    from vs_paper import checkpoint

    bad = [str(d) for d in a.policy_dirs if not all((d / n).is_file() for n in checkpoint.POLICY_FILES)]
    if bad:
        p.error(f"not policy folders (each needs {', '.join(checkpoint.POLICY_FILES)}): {', '.join(bad)}")
    if any(c < 1 for c in a.caps):
        p.error(f"--caps {a.caps}: each cap must be an integer >= 1")
    if a.trials < 1 or a.batch < 1 or not (math.isfinite(a.seconds) and a.seconds > 0):
        p.error(f"--trials {a.trials}, --batch {a.batch}, --seconds {a.seconds}: want integers >= 1 and seconds > 0")
    timer = CTimer()
    host = timer.install()
    runs, verdicts = [], []
    try:
        for d in a.policy_dirs:
            base = measure(d, None, a.trials, a.batch, a.seconds, timer)
            runs.append(base)
            for cap in a.caps:
                runs.append(measure(d, cap, a.trials, a.batch, a.seconds, timer))
                verdicts.append(compare(base, runs[-1]))
                print(f"{runs[-1]['policy']} cap {cap}: {json.dumps(runs[-1]['timing'])}", file=sys.stderr, flush=True)
    finally:
        CTimer.uninstall(host)
    timing = interleaved_timing(a.caps, n=a.batch)
    text = markdown(runs, verdicts)
    text += ("\n| MuJoCo C, side by side (" + f"{a.batch} envs, 35 control steps each) | "
             + " | ".join("model (6)" if c is None else f"cap {c}" for c in timing) + " |\n|---|"
             + "---|" * len(timing) + "\n| CPU ms per control step (ratio to the model's) | "
             + " | ".join(f"{t:.1f} ({t / timing[None]:.2f}×)" for t in timing.values()) + " |\n")
    print(text, end="")
    if a.markdown:
        a.markdown.parent.mkdir(parents=True, exist_ok=True)
        a.markdown.write_text(text)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"runs": runs, "verdicts": verdicts, "alpha": ALPHA,
                                      "interleaved_c_ms": {str(k): v for k, v in timing.items()}}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
