"""The tables of figures/tables/: ours beside the paper's, aggregated over seeds, each CSV written with
its provenance line (``<name>.meta.json``) and rewritten only when its numbers change."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from vs_paper import paper
from vs_paper.outputs import TABLES, strip_volatile, write_if_changed
from vs_paper.stats import mean_sd, push_table, t_interval

SPEED_DECIMALS = 3  # speeds are float32 in the env (0.8 -> 0.800000011920929): round before keying on them


def round_speeds(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with ``speed_mps`` rounded to :data:`SPEED_DECIMALS` (so 0.8 finds float32 0.8000000119)."""
    if "speed_mps" in df.columns:
        df = df.assign(speed_mps=df["speed_mps"].astype(float).round(SPEED_DECIMALS))
    return df


def write_table(df: pd.DataFrame, name: str, note: str, tables: Path = TABLES) -> str:
    """Write ``tables/<name>.csv`` plus ``<name>.meta.json`` with the provenance line ``note``.

    If the CSV and the note (ignoring commit and date) are unchanged, both files are kept as they are.
    Returns the provenance line now on disk: use it for the figure drawn from this table, so that the
    figure, too, stays byte-identical when the numbers are.
    """
    tables = Path(tables)
    csv = round_speeds(df).to_csv(index=False, float_format="%.5g", lineterminator="\n")
    meta_path = tables / f"{name}.meta.json"
    old_note = json.loads(meta_path.read_text())["provenance"] if meta_path.is_file() else None
    csv_changed = write_if_changed(tables / f"{name}.csv", csv)
    if not csv_changed and old_note is not None and strip_volatile(old_note) == strip_volatile(note):
        note = old_note  # same numbers, same setup: keep the commit and date they were first made at
    write_if_changed(meta_path, json.dumps({"provenance": note}, indent=2) + "\n")
    return note


def read_table(name: str, tables: Path = TABLES) -> pd.DataFrame | None:
    """``tables/<name>.csv`` with its speeds rounded (:func:`round_speeds`), or None if it was not written."""
    p = Path(tables) / f"{name}.csv"
    return round_speeds(pd.read_csv(p)) if p.is_file() else None


def speed_table(raw: pd.DataFrame, metric: str, paper_values: dict) -> pd.DataFrame:
    """Aggregate per-seed rows (mode, seed, speed_mps, metric) into the mean over seeds with its sd and
    Student-t 95 % interval over seeds (``ours_ci_low``/``ours_ci_high``, NaN for one seed), beside the paper."""
    rows = []
    for (mode, speed), g in round_speeds(raw).groupby(["mode", "speed_mps"], sort=False):
        m, sd = mean_sd(g[metric])
        _, lo, hi = t_interval(g[metric])
        ref = paper_values.get(mode)
        p = ref[paper.SPEEDS.index(round(speed, 1))] if ref else math.nan
        rows.append({"mode": mode, "speed_mps": speed, "paper": p, "ours_mean": m, "ours_sd": sd,
                     "ours_ci_low": lo, "ours_ci_high": hi,
                     "n_seeds": g["seed"].nunique(), "n_runs": int(g["n_runs"].sum())})
    return pd.DataFrame(rows)


def push_success_table(trials_by_mode: dict[str, list[dict]]) -> pd.DataFrame:
    """Cumulative-bin push success beside the paper: ``ours`` pooled over seeds with its Wilson 95 %
    interval over trials, and the mean of the per-seed rates with its Student-t 95 % interval over seeds
    (``seed_mean``, ``seed_ci_low``/``seed_ci_high``; NaN bounds for one seed)."""
    rows = []
    for mode, per_seed in trials_by_mode.items():
        pooled = {k: np.concatenate([t[k] for t in per_seed]) for k in ("force", "angle", "success")}
        per_seed_rates = [push_table(t) for t in per_seed]
        for i, r in enumerate(push_table(pooled)):
            ref = paper.PUSH_SUCCESS.get(mode)
            rates = [s[i]["ours"] for s in per_seed_rates]
            sd = mean_sd(rates)[1]
            sm, slo, shi = t_interval(rates)
            rows.append({"mode": mode, "force_bin": r["force_bin"], "paper": ref[i] if ref else math.nan,
                         "ours": r["ours"], "ours_sd_over_seeds": sd, "seed_mean": sm, "seed_ci_low": slo,
                         "seed_ci_high": shi, "n_seeds": len(per_seed),
                         "n_trials": r["n_trials"], "n_success": int(round(r["ours"] * r["n_trials"] / 100)),
                         "ci_low": r["ci_low"], "ci_high": r["ci_high"]})
    return pd.DataFrame(rows)
