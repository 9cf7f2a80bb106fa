"""The stiffness-limit experiment's table (docs/stiffness_experiment.md): for each policy folder, where its
stiffness sits and what that costs and buys.

    python scripts/stiffness_table.py data/policies/PLS/seed0 data/training/stiffness/quick/A/PLS/seed0 ... \
        [--trials 2000] [--json out/stiffness_table.json] [--markdown out/stiffness_table.md]

Per policy (all on the CPU or whatever JAX runs on; DR off except for the push test):
- the deterministic Kp [N·m/rad] per stiffness group walking forward on flat ground at 0.5 and 1.0 m/s
  (8 s, the first second left out; mean over the group's joints): the table shows the mean over groups and
  their range, the JSON every group;
- the cost of transport at 0.5, 0.8 and 1.0 m/s (the heading test of the tracking figure);
- push success [%] with the narrow push-test DR below 200, 250 and 300 N (``--trials`` pushes, the paper's
  protocol), with Wilson 95 % intervals in the JSON;
- the policy's action std: its stiffness components (mean, range) and its joint-target components (mean);
- the walking check (8 s at 0.5 m/s; passes within 0.05 m/s and no fall).
Each row names the policy's commit, arm (meta.json) and env steps. The paper's PLS and IJS numbers are
printed below the table.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

SPEEDS_KP = (0.5, 1.0)  # [m/s]
BINS = (200, 250, 300)  # [N]


def group_kp(mode: str, params, speed: float, seconds: float = 8.0, skip_s: float = 1.0) -> list[float]:
    """Mean deterministic Kp [N·m/rad] of each stiffness group (outer product: each row, then each column)
    walking forward at ``speed`` [m/s] on flat ground, DR off, after the first ``skip_s`` seconds."""
    from vs_paper import evaluate, stiffness

    m = stiffness.get_mode(mode)
    env = evaluate._env_for(m, None, command=(speed, 0.0, 0.0))
    steps = int(round(seconds / env.dt))
    _, rec = env.run(steps, ("kp",))(params, env.reset(1, 0))
    kp = np.asarray(rec["kp"])[int(round(skip_s / env.dt)):, 0]  # [T, 12]
    mean = kp.mean(axis=0)
    w = m.membership if m.variable else np.ones((1, 12), np.float32)
    return [float(mean[row > 0].mean()) for row in w]


def measure(folder: Path, trials: int) -> dict:
    from vs_paper import evaluate, stats
    from vs_paper.checkpoint import load_policy
    from vs_paper.provenance import short_commit

    params, env_cfg, _, meta = load_policy(folder)
    mode = meta["mode"]
    std = np.abs(np.asarray(params["std"]))
    t0 = time.time()
    out = {
        "folder": str(folder), "mode": mode, "arm": meta.get("arm", "control"), "commit": short_commit(meta["commit"]),
        "env_steps": int(meta["env_steps"]), "iterations": int(meta["iterations"]),
        "engine": evaluate.default_engine(),  # of the Kp, CoT and push columns (the walking check: MJX)
        "clip_kp": env_cfg.clip_kp, "kp_limit_units": env_cfg.reward_params.kp_limit_units,
        "stiffness_std": [float(x) for x in std[12:]], "target_std_mean": float(std[:12].mean()),
        "kp_groups": {str(v): group_kp(mode, params, v) for v in SPEEDS_KP},
    }
    heading = evaluate.tracking(mode, params)  # the paper's heading test: CoT and tracking error per speed
    out["cot"] = {f"{r['speed_mps']:g}": r["cot"] for r in heading}
    out["tracking"] = {f"{r['speed_mps']:g}": r["tracking_error"] for r in heading}
    tr = evaluate.push_trials(mode, params, n_trials=trials, domain_rand=True)
    out["push"] = {r["force_bin"]: {k: r[k] for k in ("ours", "n_trials", "ci_low", "ci_high")}
                   for r in stats.push_table(tr, BINS)}
    out["walking_check"] = evaluate.walking_check(mode, params)
    out["eval_s"] = time.time() - t0
    return out


def _fmt_groups(kp: list[float]) -> str:
    return f"{np.mean(kp):.1f} [{min(kp):.1f}–{max(kp):.1f}]" if len(kp) > 1 else f"{kp[0]:.1f}"


def markdown(rows: list[dict], trials: int) -> str:
    head = ("| policy | arm | commit | env steps | Kp 0.5 m/s | Kp 1.0 m/s | CoT 0.5 / 0.8 / 1.0 | push < 200 / < 250 / "
            "< 300 N [%] | stiffness std | target std | walking check |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        s = r["stiffness_std"]
        wc = r["walking_check"]
        lines.append(
            f"| {r['mode']} | {r['arm']} | {r['commit']} | {r['env_steps'] / 1e6:.1f} M | "
            f"{_fmt_groups(r['kp_groups']['0.5'])} | {_fmt_groups(r['kp_groups']['1.0'])} | "
            + " / ".join(f"{r['cot'][k]:.3f}" for k in ("0.5", "0.8", "1")) + " | "
            + " / ".join(f"{r['push'][f'<{b}']['ours']:.1f}" for b in BINS) + " | "
            + (f"{np.mean(s):.2f} [{min(s):.2f}–{max(s):.2f}]" if s else "—") + f" | {r['target_std_mean']:.2f} | "
            + f"{'passes' if wc['passes'] else 'FAILS'} ({wc['vx_mean']:.3f} m/s{', fell' if wc['fell'] else ''}) |")
    from vs_paper import paper

    lines.append("")
    engines = sorted({r.get("engine", "mjx") for r in rows})
    lines.append(f"Kp: mean over stiffness groups [their range], N·m/rad. Push: {trials} pushes per policy, "
                 f"narrow push-test DR. Physics engine ({'/'.join(engines)}): VS_PAPER_ENGINE. Paper: " + "; ".join(
                     f"{m} CoT {' / '.join(f'{x:.3f}' for x in paper.COT[m])}, push "
                     + " / ".join(f"{paper.PUSH_SUCCESS[m][paper.FORCE_BINS.index(b)]:.1f}" for b in BINS)
                     for m in ("PLS", "IJS")) + ".")
    return "\n".join(lines) + "\n"


def decide(rows: list[dict]) -> dict:
    """The arm the decision rule picks (docs/stiffness_experiment.md): among the arms whose every policy passes
    the walking check, the one with the most CoT (0.5 / 0.8 / 1.0 m/s) and push (< 200 / < 250 / < 300 N)
    cells within the paper's tolerances (vs_paper.tolerances), ties broken by the smaller mean deviation
    (in tolerance units). Returns ``{"arm", "why", "arms": {arm: {"walks", "within", "cells", "mean_deviation"}}}``;
    ``arm`` is None when no arm walks."""
    from vs_paper import paper, tolerances

    arms: dict[str, dict] = {}
    for r in rows:
        a = arms.setdefault(r["arm"], {"walks": True, "within": 0, "cells": 0, "deviations": [], "policies": []})
        a["walks"] &= bool(r["walking_check"]["passes"])
        a["policies"].append(r["mode"])
        if r["mode"] not in paper.COT:
            raise ValueError(f"{r['folder']}: mode {r['mode']} has no paper numbers to compare")
        for i, v in enumerate(paper.SPEEDS):
            key = next(k for k in r["cot"] if float(k) == v)
            a["deviations"].append(tolerances.deviation("cot", r["cot"][key], paper.COT[r["mode"]][i]))
        for b in BINS:
            a["deviations"].append(tolerances.deviation("push", r["push"][f"<{b}"]["ours"],
                                                        paper.PUSH_SUCCESS[r["mode"]][paper.FORCE_BINS.index(b)]))
    for a in arms.values():
        d = a.pop("deviations")
        a["cells"], a["within"], a["mean_deviation"] = len(d), int(sum(x <= 1.0 + 1e-12 for x in d)), float(np.mean(d))
    sets = {k: sorted(v["policies"]) for k, v in arms.items()}
    if len({tuple(x) for x in sets.values()}) > 1:
        raise ValueError(f"the arms were measured on different policies ({sets}): compare like with like")
    ok = [k for k, v in arms.items() if v["walks"]]
    if not ok:
        return {"arm": None, "why": "no arm passes the walking check with every policy", "arms": arms}
    best = min(ok, key=lambda k: (-arms[k]["within"], arms[k]["mean_deviation"]))
    v = arms[best]
    why = (f"{best}: {v['within']} of {v['cells']} CoT and push cells within the paper's tolerances, mean deviation "
           f"{v['mean_deviation']:.2f} × the tolerance, every policy walking; "
           + "; ".join(f"{k}: {w['within']} of {w['cells']}, {w['mean_deviation']:.2f}"
                       + ("" if w["walks"] else ", fails the walking check") for k, w in arms.items() if k != best))
    return {"arm": best, "why": why, "arms": arms}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("folders", nargs="*", type=Path, help="policy folders (params.npz, meta.json, configs)")
    p.add_argument("--trials", type=int, default=2000, help="pushes per policy (default 2000, the paper's)")
    p.add_argument("--json", type=Path, help="write every number here")
    p.add_argument("--markdown", type=Path, help="write the table here")
    p.add_argument("--decide", type=Path, metavar="TABLE_JSON",
                   help="measure nothing: print the arm the decision rule picks from a --json table of earlier runs")
    a = p.parse_args(argv)
    if a.decide:
        try:
            d = decide(json.loads(a.decide.read_text()))
        except (OSError, ValueError, KeyError) as e:
            p.error(f"--decide {a.decide}: {e}")
        print(json.dumps(d, indent=1))
        print(d["why"])
        return 0 if d["arm"] else 1
    if not a.folders:
        p.error("give policy folders to measure (or --decide TABLE_JSON)")
    if a.trials < 1:
        p.error("--trials must be >= 1")
    for f in a.folders:
        if not (f / "params.npz").is_file() or not (f / "meta.json").is_file():
            p.error(f"{f}: not a policy folder (no params.npz or meta.json)")
    rows = []
    for i, f in enumerate(a.folders, 1):
        rows.append(measure(f, a.trials))
        print(f"[{i}/{len(a.folders)}] {f}: {rows[-1]['eval_s']:.0f} s", file=sys.stderr, flush=True)
    text = markdown(rows, a.trials)
    print(text)
    from vs_paper.checkpoint import write_json

    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        write_json(a.json, rows)
    if a.markdown:
        a.markdown.parent.mkdir(parents=True, exist_ok=True)
        tmp = a.markdown.with_name(a.markdown.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(a.markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
