"""The authors'-code experiment's table, figure and decision (docs/authors_code.md).

    python scripts/authors_code_table.py [--trials 2000] [--root data/training] [--doc docs/authors_code.md]

Measures each policy of the experiment and its baseline at the same budget with
``scripts/stiffness_table.py``'s protocols (tracking error and CoT at 0.5 / 0.8 / 1.0 m/s, DR off; push
success below 200 / 250 / 300 N with the narrow push-test DR; the walking check; where the stiffness sits),
applies the decision rule written down before the run, and writes:

* ``<root>/authors_code/table.json``: every number, and the decision;
* ``<root>/authors_code/curves.png`` / ``.pdf``: the training curves side by side;
* the results section of ``--doc`` (between its ``authors_code table`` markers).

The baselines, ours at about the same budget, taken out of git into ``out/`` where committed earlier:
``<root>/ours_100M/PLS/seed0`` for PLS; IJS seed 0 as committed at 100.7 M env steps (d368fbf); for P20,
whose seed-0 run failed (vs_paper.health), the mean of seeds 1 and 2 at 91.6 M (1555630).
"""
from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
stiffness_table = importlib.import_module("stiffness_table")  # the sibling script: the protocols and its table

MODES = ("PLS", "P20", "IJS")
#: ours at about the preset's budget: {mode: [(commit, folder at that commit), ...]} (a mean over several)
BASELINES = {"IJS": [("d368fbf", "data/policies/IJS/seed0")],  # 512 iterations, 100.7 M env steps
             "P20": [("1555630", "data/training/P20/seed1"), ("1555630", "data/training/P20/seed2")]}  # 466, 91.6 M
BINS = stiffness_table.BINS
#: the cells of the decision rule: (mode, quantity) for each of the three values of that quantity
RULE_CELLS = (("PLS", "cot"), ("IJS", "cot"), ("P20", "tracking"), ("P20", "cot"), ("P20", "push"))
MARKERS = ("<!-- authors_code table: begin -->", "<!-- authors_code table: end -->")


def git_policy(rev: str, folder: str, dest: Path) -> Path:
    """The policy folder ``folder`` as committed at ``rev``, written into ``dest`` (its files only)."""
    names = subprocess.run(["git", "ls-tree", "--name-only", f"{rev}:{folder}"], cwd=ROOT, capture_output=True,
                           text=True)
    if names.returncode:
        raise FileNotFoundError(f"{folder} at {rev}: {names.stderr.strip()}")
    dest.mkdir(parents=True, exist_ok=True)
    for n in names.stdout.split():
        blob = subprocess.run(["git", "show", f"{rev}:{folder}/{n}"], cwd=ROOT, capture_output=True, check=True)
        (dest / n).write_bytes(blob.stdout)
    return dest


def cells(row: dict | list[dict]) -> dict[str, list[float]]:
    """A measured row's paper cells: ``{"tracking", "cot", "push"}``, each at its three values; for a list of
    rows (seeds of one policy) their mean."""
    rows = row if isinstance(row, list) else [row]
    one = [{"tracking": [t["tracking_error"] for t in sorted(r["tracking"], key=lambda t: t["speed_mps"])],
            "cot": [r["cot"][k] for k in ("0.5", "0.8", "1")], "push": [r["push"][f"<{b}"]["ours"] for b in BINS]}
           for r in rows]
    return {q: [float(np.mean([c[q][i] for c in one])) for i in range(3)] for q in one[0]}


def paper_cells(mode: str) -> dict[str, list[float]]:
    from vs_paper import paper

    return {"tracking": list(paper.TRACKING_ERROR[mode]), "cot": list(paper.COT[mode]),
            "push": [paper.PUSH_SUCCESS[mode][paper.FORCE_BINS.index(b)] for b in BINS]}


def decide(preset: dict[str, dict], ours: dict[str, dict | list[dict]]) -> dict:
    """The rule of docs/authors_code.md: each cell of :data:`RULE_CELLS` goes to whichever of the preset's and
    our policy is strictly closer to the paper; the preset wins with more cells and all of its policies
    passing the walking check. ``preset``/``ours``: ``{mode: measured row}``. Returns ``{"winner", "why",
    "cells": [{"mode", "quantity", "i", "paper", "preset", "ours", "to"}], "preset_walks"}``."""
    out, score = [], {"authors_code": 0, "ours": 0}
    for mode, q in RULE_CELLS:
        ref, a, b = paper_cells(mode)[q], cells(preset[mode])[q], cells(ours[mode])[q]
        for i in range(3):
            da, db = abs(a[i] - ref[i]), abs(b[i] - ref[i])
            to = "authors_code" if da < db else "ours" if db < da else "tie"
            score[to] = score.get(to, 0) + 1
            out.append({"mode": mode, "quantity": q, "i": i, "paper": ref[i], "preset": a[i], "ours": b[i], "to": to})
    walks = {m: bool(r["walking_check"]["passes"]) for m, r in preset.items()}  # one seed each
    wins = score["authors_code"] > score["ours"] and all(walks.values())
    n = len(out)
    why = (f"authors_code is closer to the paper on {score['authors_code']} of {n} cells, ours on {score['ours']}"
           + (f", {score['tie']} tied" if score.get("tie") else "") + "; the preset's policies "
           + ("all pass the walking check" if all(walks.values()) else
              "fail the walking check: " + ", ".join(m for m, w in walks.items() if not w)))
    return {"winner": "authors_code" if wins else "ours", "why": why, "cells": out, "preset_walks": walks}


def comparison(preset: dict, ours: dict, decision: dict) -> str:
    """The comparison table: per mode and quantity, the preset's, ours and the paper's values."""
    fmt = {"tracking": "{:.3f}", "cot": "{:.3f}", "push": "{:.1f}"}
    label = {"tracking": "tracking error [m/s] at 0.5 / 0.8 / 1.0", "cot": "CoT at 0.5 / 0.8 / 1.0",
             "push": "push success [%] < 200 / < 250 / < 300 N"}
    to = {(c["mode"], c["quantity"], c["i"]): c["to"] for c in decision["cells"]}
    lines = ["| policy | quantity | `authors_code` | ours (same budget) | paper |", "|---|---|---|---|---|"]
    for mode in MODES:
        p, o, ref = cells(preset[mode]), cells(ours[mode]), paper_cells(mode)
        for q in ("tracking", "cot", "push"):
            def show(vals, who):
                return " / ".join(("**" + fmt[q].format(v) + "**") if to.get((mode, q, i)) == who else fmt[q].format(v)
                                  for i, v in enumerate(vals))
            lines.append(f"| {mode} | {label[q]} | {show(p[q], 'authors_code')} | {show(o[q], 'ours')} | "
                         + " / ".join(fmt[q].format(v) for v in ref[q]) + " |")
    for who, rows in (("authors_code", preset), ("ours", ours)):
        lines.append(f"| walking check | {who} | " + ", ".join(
            f"{m} {'passes' if r['walking_check']['passes'] else 'FAILS'} ({r['walking_check']['vx_mean']:.3f} m/s)"
            for m, rs in rows.items() for r in (rs if isinstance(rs, list) else [rs])) + " | | |")
    return "\n".join(lines) + "\n"


def write_doc(doc: Path, text: str) -> None:
    """Put ``text`` between the doc's :data:`MARKERS` (appended with them if it has none), atomically."""
    s = doc.read_text()
    block = f"{MARKERS[0]}\n{text}{MARKERS[1]}"
    if MARKERS[0] in s and MARKERS[1] in s:
        s = s[:s.index(MARKERS[0])] + block + s[s.index(MARKERS[1]) + len(MARKERS[1]):]
    else:
        s = s.rstrip("\n") + "\n\n" + block + "\n"
    tmp = doc.with_name(doc.name + ".tmp")
    tmp.write_text(s)
    tmp.replace(doc)


def folders(root: Path, baselines: dict = BASELINES) -> tuple[dict[str, Path], dict[str, list[Path]]]:
    """``(preset folders, baseline folders)`` by mode; a missing folder is a FileNotFoundError naming it."""
    preset = {m: root / "authors_code" / m / "seed0" for m in MODES}
    ours = {"PLS": [root / "ours_100M" / "PLS" / "seed0"]}
    for m, specs in baselines.items():
        ours[m] = [git_policy(rev, folder, ROOT / "out" / "authors_code_baseline" / rev / folder) for rev, folder in specs]
    missing = [str(f) for f in (*preset.values(), *(x for v in ours.values() for x in v)) if not (f / "params.npz").is_file()]
    if missing:
        raise FileNotFoundError(f"not trained yet (no params.npz): {', '.join(missing)}")
    return preset, ours


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--trials", type=int, default=2000, help="pushes per policy (default 2000, the paper's)")
    p.add_argument("--root", type=Path, default=ROOT / "data" / "training", help="where the experiment was unpacked")
    p.add_argument("--doc", type=Path, default=ROOT / "docs" / "authors_code.md")
    a = p.parse_args(argv)
    if a.trials < 1:
        p.error("--trials must be >= 1")
    try:
        preset_dirs, ours_dirs = folders(a.root)
    except (FileNotFoundError, subprocess.CalledProcessError) as e:
        p.error(str(e))
    preset = {m: stiffness_table.measure(f, a.trials) for m, f in preset_dirs.items()}
    ours = {m: [stiffness_table.measure(f, a.trials) for f in fs] for m, fs in ours_dirs.items()}
    # the stiffness table and its tolerance counts group rows by arm: here the arm is the preset
    for r in preset.values():
        r["arm"] = "authors_code"
    for r in (r for rs in ours.values() for r in rs):
        r["arm"] = "ours"
    d = decide(preset, ours)
    from vs_paper import evaluate
    from vs_paper.checkpoint import write_json

    out = a.root / "authors_code"
    write_json(out / "table.json", {"trials": a.trials, "engine": evaluate.default_engine(), "decision": d,
                                    "rows": [{"who": "authors_code", **r} for r in preset.values()]
                                    + [{"who": "ours", **r} for rs in ours.values() for r in rs]})
    curves(preset_dirs, ours_dirs, out / "curves")
    stiff = stiffness_table.markdown([*preset.values(), *(r for rs in ours.values() for r in rs)], a.trials)
    text = (comparison(preset, ours, d) + f"\n**Decision: {d['winner']}.** {d['why']}. Bold: the value closer to "
            f"the paper in a cell of the rule.\n\nWhere the stiffness sits:\n\n{stiff}\n![training curves]"
            f"(../{out.relative_to(ROOT).as_posix() if out.is_relative_to(ROOT) else out}/curves.png)\n")
    write_doc(a.doc, text)
    print(text)
    return 0


def curves(preset: dict[str, Path], ours: dict[str, list[Path]], path: Path) -> list[Path]:
    """The training curves of the preset's and our policies side by side (:func:`vs_paper.plots.preset_curves`)."""
    import pandas as pd

    from vs_paper import plots
    from vs_paper.checkpoint import read_meta

    runs, notes = {}, []
    for who, dirs in (("authors_code", {m: [f] for m, f in preset.items()}), ("ours", ours)):
        for m, fs in dirs.items():
            for f in fs:
                df = pd.read_csv(f / "metrics.csv")
                meta = read_meta(f)
                runs[(who, f"{m} seed{meta['seed']}")] = df[df["env_steps"] <= 101e6]
                notes.append(f"{who} {m} seed {meta['seed']}: commit {meta['commit']}, {meta.get('device', '?')}")
    return plots.preset_curves(runs, path, note="; ".join(notes))


if __name__ == "__main__":
    raise SystemExit(main())
