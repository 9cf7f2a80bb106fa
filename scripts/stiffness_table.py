"""The stiffness-limit experiment's table (docs/stiffness_experiment.md): for each policy folder, where its
stiffness sits and what that costs and buys.

    python scripts/stiffness_table.py data/policies/PLS/seed0 data/training/cont/B/PLS/seed0 ... \
        [--trials 2000] [--json out/stiffness_table.json] [--markdown out/stiffness_table.md]
    python scripts/stiffness_table.py --merge a.json b.json --json all.json --markdown all.md
    python scripts/stiffness_table.py --decide all.json [--policies PLS IJS] [--arms control B]

Per policy, run with the policy's own env config as the report's protocols run it (its blindness, and its
clipped or unclipped Kp, act as in training; all on whatever JAX runs on; DR off except for the push test):
- the deterministic Kp [N·m/rad] per stiffness group walking forward on flat ground at 0.5 and 1.0 m/s
  (8 s, the first second left out; mean over the group's joints): the table shows the mean over groups and
  their range, the JSON every group;
- the heading test of the tracking figure (``evaluate.tracking``): tracking error and cost of transport at
  0.5, 0.8 and 1.0 m/s;
- push success [%] with the narrow push-test DR in the paper's cumulative force bins (``--trials`` pushes,
  the paper's protocol; ``tables.push_success_table``, Wilson 95 % intervals), the table showing < 200,
  < 250 and < 300 N;
- the policy's action std: its stiffness components (mean, range) and its joint-target components (mean);
- the walking check (8 s at 0.5 m/s; passes within 0.05 m/s and no fall).
Each row names the policy, its commit, arm (meta.json), env steps and the sha256 of the files measured.
Below the table: per arm, the paper's cells (tracking, CoT, push; the report's tables and tolerances,
``vs_paper.tolerances``) within the paper's tolerances, and the paper's PLS and IJS numbers.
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


def group_kp(mode, params, speed: float, env_cfg=None, seconds: float = 8.0, skip_s: float = 1.0) -> list[float]:
    """Mean deterministic Kp [N·m/rad] of each stiffness group (outer product: each row, then each column)
    walking forward at ``speed`` [m/s] on flat ground, DR off, after the first ``skip_s`` seconds, in the
    policy's env config ``env_cfg`` (None: the defaults). ``mode``: a mode, or the policy's PolicySettings."""
    from vs_paper import evaluate, policy_settings, stiffness

    own = policy_settings.of(mode)
    m = stiffness.get_mode(own.mode)
    env = evaluate._env_for(own, env_cfg, command=(speed, 0.0, 0.0))
    steps = int(round(seconds / env.dt))
    _, rec = env.run(steps, ("kp",))(params, env.reset(1, 0))
    kp = np.asarray(rec["kp"])[int(round(skip_s / env.dt)):, 0]  # [T, 12]
    mean = kp.mean(axis=0)
    w = m.membership if m.variable else np.ones((1, 12), np.float32)
    return [float(mean[row > 0].mean()) for row in w]


def _finite_or_none(x):
    """A JSON-safe number: NaN (no paper number, or an interval over one seed) as None."""
    return None if isinstance(x, float) and not np.isfinite(x) else x


def measure(folder: Path, trials: int) -> dict:
    """The table's row of the policy in ``folder``, measured (see the module docstring); ``trials`` pushes."""
    from vs_paper import evaluate, tables
    from vs_paper.checkpoint import load_policy, policy_fingerprint, read_settings
    from vs_paper.provenance import short_commit

    params, env_cfg, _, meta = load_policy(folder)
    own = read_settings(folder)
    mode = own.mode
    # the policy's name, not its mode, keys the paper's numbers: PLS_blind is mode PLS but has none
    name = own.name
    std = np.abs(np.asarray(params["std"]))
    t0 = time.time()
    out = {
        "folder": str(folder), "policy": name, "mode": mode, "seed": int(meta["seed"]),
        "arm": meta.get("arm", "control"), "commit": short_commit(meta["commit"]),
        "env_steps": int(meta["env_steps"]), "iterations": int(meta["iterations"]), **policy_fingerprint(folder),
        "engine": evaluate.default_engine(),  # of the Kp, tracking, CoT and push columns (the walking check: MJX)
        "saturate_kp": own.saturate_kp, "kp_limit_units": own.kp_limit_units,
        "stiffness_std": [float(x) for x in std[12:]], "target_std_mean": float(std[:12].mean()),
        "kp_groups": {str(v): group_kp(own, params, v, env_cfg) for v in SPEEDS_KP},
    }
    # the heading test and the push trials as the report's tables run them (pipeline.py)
    out["tracking"] = evaluate.tracking(own, params, base_config=env_cfg)
    out["cot"] = {f"{r['speed_mps']:g}": r["cot"] for r in out["tracking"]}
    tr = evaluate.push_trials(own, params, n_trials=trials, domain_rand=True, seed=out["seed"], base_config=env_cfg)
    keys = ("paper", "ours", "n_trials", "n_success", "ci_low", "ci_high")
    out["push"] = {r["force_bin"]: {k: _finite_or_none(r[k]) for k in keys}
                   for r in tables.push_success_table({name: [tr]}).to_dict("records")}
    out["push_trials"] = trials
    out["walking_check"] = evaluate.walking_check(own, params, base_config=env_cfg)
    out["eval_s"] = time.time() - t0
    return out


def paper_cells(rows: list[dict]) -> dict:
    """Per arm, the compared cells of the report (``vs_paper.tolerances.cells`` on the tables that
    ``tables.speed_table`` makes of the rows' heading tests, tracking and CoT as the mean over the arm's seeds,
    and on the rows' push tables; policies without paper numbers, e.g. PLS_blind, have no cells).
    Rows measured before the heading test was kept (no ``tracking``) are left out.

    Returns ``{arm: {"policies": [...], "within": {quantity: [within, cells]}, "cells": [cell dicts]}}``."""
    import dataclasses

    import pandas as pd

    from vs_paper import paper, tables, tolerances

    out = {}
    for arm in dict.fromkeys(r["arm"] for r in rows if "tracking" in r):
        mine = [r for r in rows if r["arm"] == arm and "tracking" in r]
        raw = pd.DataFrame([{"mode": r["policy"], "seed": r["seed"],
                             **{k: v for k, v in t.items() if not k.startswith("heading_")}}
                            for r in mine for t in r["tracking"]])
        push = pd.DataFrame([{"mode": r["policy"], "force_bin": b, **v} for r in mine for b, v in r["push"].items()])
        dfs = {"tracking": tables.speed_table(raw, "tracking_error", paper.TRACKING_ERROR),
               "cot": tables.speed_table(raw, "cot", paper.COT), "push_success": push.astype({"paper": float})}
        cs = tolerances.cells(dfs)
        out[arm] = {"policies": sorted({r["policy"] for r in mine}),
                    "within": {q: [sum(c.within for c in cs if c.quantity == q), sum(c.quantity == q for c in cs)]
                               for q in tolerances.QUANTITIES},
                    "cells": [{**dataclasses.asdict(c), "within": c.within} for c in cs]}
    return out


def _fmt_groups(kp: list[float]) -> str:
    return f"{np.mean(kp):.1f} [{min(kp):.1f}–{max(kp):.1f}]" if len(kp) > 1 else f"{kp[0]:.1f}"


def _name(r: dict) -> str:
    """The row's policy name (rows written before it was recorded: the mode)."""
    return r.get("policy", r["mode"])


def _main_table(rows: list[dict]) -> list[str]:
    head = ("| policy | arm | commit | env steps | Kp 0.5 m/s | Kp 1.0 m/s | CoT 0.5 / 0.8 / 1.0 | push < 200 / < 250 / "
            "< 300 N [%] | stiffness std | target std | walking check |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        s = r["stiffness_std"]
        wc = r["walking_check"]
        lines.append(
            f"| {_name(r)} | {r['arm']} | {r['commit']} | {r['env_steps'] / 1e6:.1f} M | "
            f"{_fmt_groups(r['kp_groups']['0.5'])} | {_fmt_groups(r['kp_groups']['1.0'])} | "
            + " / ".join(f"{r['cot'][k]:.3f}" for k in ("0.5", "0.8", "1")) + " | "
            + " / ".join(f"{r['push'][f'<{b}']['ours']:.1f}" for b in BINS) + " | "
            + (f"{np.mean(s):.2f} [{min(s):.2f}–{max(s):.2f}]" if s else "—") + f" | {r['target_std_mean']:.2f} | "
            + f"{'passes' if wc['passes'] else 'FAILS'} ({wc['vx_mean']:.3f} m/s{', fell' if wc['fell'] else ''}) |")
    return lines


def _tracking_table(rows: list[dict]) -> list[str]:
    """Tracking error and the paper's beside it, and push success in the two lower bins (rows with both)."""
    from vs_paper import paper

    lines = ["| policy | arm | tracking error 0.5 / 0.8 / 1.0 [m/s] | paper | falls | push < 100 / < 150 N [%] |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        if "tracking" not in r or "<100" not in r["push"]:
            continue
        ref = paper.TRACKING_ERROR.get(_name(r))
        lines.append(f"| {_name(r)} | {r['arm']} | " + " / ".join(f"{t['tracking_error']:.4f}" for t in r["tracking"])
                     + " | " + (" / ".join(f"{x:.4f}" for x in ref) if ref else "—")
                     + f" | {sum(t['falls'] for t in r['tracking'])} | "
                     + " / ".join(f"{r['push'][b]['ours']:.1f}" for b in ("<100", "<150")) + " |")
    note = ("Tracking error: |c − mean ‖v‖| averaged over the 8 headings of the report's heading test, DR off; "
            "falls: terminations in its 24 runs (the report's `falls`).")
    return lines + ["", note] if len(lines) > 2 else []


def _cells_table(cells: dict) -> list[str]:
    """Per arm, the paper's cells within its tolerances (:func:`paper_cells`)."""
    from vs_paper import tolerances

    if not cells:
        return []
    lines = ["| arm | policies | tracking | CoT | push | all |", "|---|---|---|---|---|---|"]
    for arm, c in cells.items():
        w = c["within"]
        lines.append(f"| {arm} | {' '.join(c['policies'])} | "
                     + " | ".join(f"{w[q][0]} of {w[q][1]}" for q in tolerances.QUANTITIES)
                     + f" | {sum(x[0] for x in w.values())} of {sum(x[1] for x in w.values())} |")
    return ["", "Cells within the paper's tolerances (" + "; ".join(tolerances.RULES[q] for q in tolerances.QUANTITIES)
            + "), per arm, as the report counts them:", "", *lines]


def _trials(rows: list[dict]) -> str:
    n = sorted({r.get("push_trials", r["push"]["<300"]["n_trials"]) for r in rows})
    return "/".join(str(x) for x in n)


def markdown(rows: list[dict], trials: int | None = None) -> str:
    """The table of ``rows`` (:func:`measure`'s), the tracking table, the paper's cells per arm and the notes;
    ``trials``: pushes per policy (None: as the rows record them)."""
    from vs_paper import paper

    lines = _main_table(rows)
    engines = sorted({r.get("engine", "mjx") for r in rows})
    lines += ["", f"Kp: mean over stiffness groups [their range], N·m/rad. Push: {trials or _trials(rows)} pushes per "
              f"policy, narrow push-test DR. Physics engine ({'/'.join(engines)}): VS_PAPER_ENGINE. Paper: " + "; ".join(
                  f"{m} CoT {' / '.join(f'{x:.3f}' for x in paper.COT[m])}, push "
                  + " / ".join(f"{paper.PUSH_SUCCESS[m][paper.FORCE_BINS.index(b)]:.1f}" for b in BINS)
                  for m in ("PLS", "IJS")) + "."]
    tracking = _tracking_table(rows)
    if tracking:
        lines += ["", *tracking]
    lines += _cells_table(paper_cells(rows))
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
        name = _name(r)
        a["policies"].append(name)
        if name not in paper.COT:
            raise ValueError(f"{r['folder']}: policy {name} has no paper numbers to compare")
        for i, v in enumerate(paper.SPEEDS):
            key = next(k for k in r["cot"] if float(k) == v)
            a["deviations"].append(tolerances.deviation("cot", r["cot"][key], paper.COT[name][i]))
        for b in BINS:
            a["deviations"].append(tolerances.deviation("push", r["push"][f"<{b}"]["ours"],
                                                        paper.PUSH_SUCCESS[name][paper.FORCE_BINS.index(b)]))
    for a in arms.values():
        d = a.pop("deviations")
        a["cells"], a["within"], a["mean_deviation"] = len(d), int(sum(x <= 1.0 + 1e-12 for x in d)), float(np.mean(d))
    sets = {k: sorted(v["policies"]) for k, v in arms.items()}
    if len({tuple(x) for x in sets.values()}) > 1:
        raise ValueError(f"the arms were measured on different policies ({sets}): compare like with like "
                         "(--policies picks the ones to compare)")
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


def _write(rows: list[dict], text: str, json_path: Path | None, md_path: Path | None) -> None:
    from vs_paper.checkpoint import write_json

    if json_path:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        write_json(json_path, rows)
    if md_path:
        md_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = md_path.with_name(md_path.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(md_path)


def _read_tables(p: argparse.ArgumentParser, flag: str, paths: list[Path]) -> list[dict]:
    rows = []
    for path in paths:
        try:
            rows += json.loads(path.read_text())
        except (OSError, ValueError) as e:
            p.error(f"{flag} {path}: {e}")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("folders", nargs="*", type=Path, help="policy folders (params.npz, meta.json, configs)")
    p.add_argument("--trials", type=int, default=2000, help="pushes per policy (default 2000, the paper's)")
    p.add_argument("--json", type=Path, help="write every number here")
    p.add_argument("--markdown", type=Path, help="write the table here")
    p.add_argument("--merge", type=Path, nargs="+", metavar="TABLE_JSON",
                   help="measure nothing: the table of the rows of these --json tables, in order")
    p.add_argument("--decide", type=Path, metavar="TABLE_JSON",
                   help="measure nothing: print the arm the decision rule picks from a --json table of earlier runs")
    p.add_argument("--policies", nargs="+", metavar="NAME", help="--decide: compare the arms on these policies only")
    p.add_argument("--arms", nargs="+", metavar="ARM", help="--decide: compare these arms only")
    a = p.parse_args(argv)
    if a.decide:
        rows = _read_tables(p, "--decide", [a.decide])
        try:
            rows = [r for r in rows if (not a.policies or _name(r) in a.policies) and (not a.arms or r["arm"] in a.arms)]
            if not rows:
                raise ValueError("no row of these policies and arms")
            d = decide(rows)
        except (ValueError, KeyError) as e:
            p.error(f"--decide {a.decide}: {e}")
        print(json.dumps(d, indent=1))
        print(d["why"])
        return 0 if d["arm"] else 1
    if a.merge:
        rows = _read_tables(p, "--merge", a.merge)
        text = markdown(rows)
        print(text)
        _write(rows, text, a.json, a.markdown)
        return 0
    if not a.folders:
        p.error("give policy folders to measure (or --merge / --decide TABLE_JSON)")
    if a.trials < 1:
        p.error("--trials must be >= 1")
    for f in a.folders:
        if not (f / "params.npz").is_file() or not (f / "meta.json").is_file():
            p.error(f"{f}: not a policy folder (no params.npz or meta.json)")
    rows = []
    for i, f in enumerate(a.folders, 1):
        rows.append(measure(f, a.trials))
        print(f"[{i}/{len(a.folders)}] {f}: {rows[-1]['eval_s']:.0f} s", file=sys.stderr, flush=True)
        _write(rows, "", a.json, None)  # every policy's row kept as soon as it is measured
    text = markdown(rows, a.trials)
    print(text)
    _write(rows, text, a.json, a.markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
