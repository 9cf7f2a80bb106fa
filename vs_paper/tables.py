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


# ---- averaging over seeds, with or without the failed runs ----------------------------------------------
#: the seed-averaged tables the notebooks write, each with the per-seed table it is averaged from
AVERAGED_FROM = {"tracking": "tracking_raw", "cot": "tracking_raw",
                 "push_success": "push_success_trials", "push_success_nodr": "push_success_nodr_trials"}
#: per-seed tables that the report averages itself (no summary CSV is written for them)
AVERAGED_HERE = ("sim2sim", "payload_stiffness")


def sim2sim_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Sim-to-sim rows (mode, seed, scenario, falls, trials, fall_time_s, tracking_error) per mode and
    scenario: falls and trials summed, fall time [s] averaged over the falls, tracking error [m/s] over seeds."""
    rows = rows if "seed" in rows else rows.assign(seed=0)  # tables written before seeds were kept
    out = []
    for (mode, sc), g in rows.groupby(["mode", "scenario"], sort=False):
        ft = g["fall_time_s"].dropna()
        out.append({"mode": mode, "scenario": sc, "falls": int(g["falls"].sum()), "trials": int(g["trials"].sum()),
                    "n_seeds": g["seed"].nunique(), "fall_time_s": float(ft.mean()) if len(ft) else math.nan,
                    "tracking_error": float(g["tracking_error"].mean())})
    return pd.DataFrame(out)


def payload_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Payload rows (mode, seed, group, kp_0kg, kp_5kg [N·m/rad], fell_0kg, fell_5kg) per mode and joint
    group: Kp averaged over seeds, falls summed."""
    rows = rows if "seed" in rows else rows.assign(seed=0)
    out = []
    for (mode, grp), g in rows.groupby(["mode", "group"], sort=False):
        out.append({"mode": mode, "group": grp, "kp_0kg": float(g["kp_0kg"].mean()), "kp_5kg": float(g["kp_5kg"].mean()),
                    "fell_0kg": int(g["fell_0kg"].sum()), "fell_5kg": int(g["fell_5kg"].sum()),
                    "n_seeds": g["seed"].nunique()})
    return pd.DataFrame(out)


def trials_by_mode(rows: pd.DataFrame) -> dict[str, list[dict]]:
    """A push trials table (mode, seed, force [N], angle [rad], success) as :func:`push_success_table`
    takes it: ``{mode: [{force, angle, success} arrays of each seed, by seed]}``."""
    return {m: [{k: g[k].to_numpy() for k in ("force", "angle", "success")} for _, g in gm.groupby("seed")]
            for m, gm in rows.groupby("mode", sort=False)}


def average_over_seeds(name: str, per_seed: pd.DataFrame) -> pd.DataFrame:
    """The seed-averaged table ``name`` from its per-seed rows: the functions the notebooks write the
    tracking, CoT and push tables with, and the report's sim2sim and payload summaries."""
    if name in ("tracking", "cot"):
        metric, ref = ("tracking_error", paper.TRACKING_ERROR) if name == "tracking" else ("cot", paper.COT)
        return speed_table(per_seed, metric, ref)
    if name in ("push_success", "push_success_nodr"):
        return push_success_table(trials_by_mode(per_seed))
    if name == "sim2sim":
        return sim2sim_table(per_seed)
    if name == "payload_stiffness":
        return payload_table(per_seed)
    raise ValueError(f"{name!r} is not a seed-averaged table: one of {sorted(AVERAGED_FROM) + list(AVERAGED_HERE)}")


def drop_runs(rows: pd.DataFrame, runs) -> pd.DataFrame:
    """Per-seed ``rows`` without those of the training runs ``runs`` (``(mode, seed)`` pairs)."""
    if not runs or "seed" not in rows:
        return rows
    keep = [(m, int(s)) not in runs for m, s in zip(rows["mode"], rows["seed"])]
    return rows[keep].reset_index(drop=True)


def failed_members(name: str, tables: Path = TABLES, failed=frozenset()) -> dict[str, list[int]]:
    """``{mode: [seeds]}`` of the runs in ``failed`` that table ``name`` has rows of (a seed-averaged
    table: its per-seed table's rows; without that table, every failed run of a mode it lists)."""
    if not failed:
        return {}
    df = read_table(AVERAGED_FROM.get(name, name), tables)
    if df is None or "seed" not in df:
        df = read_table(name, tables)
        pairs = set() if df is None else {(m, s) for m, s in failed if m in set(df["mode"])}
    else:
        pairs = {(m, int(s)) for m, s in zip(df["mode"], df["seed"])} & set(failed)
    out: dict[str, list[int]] = {}
    for m, s in sorted(pairs):
        out.setdefault(m, []).append(s)
    return out


def read_converged(name: str, tables: Path = TABLES, failed=frozenset()) -> pd.DataFrame | None:
    """Table ``name`` as :func:`read_table` gives it, over the runs not in ``failed`` (``(mode, seed)``
    pairs, :func:`vs_paper.health.failed_runs`). A per-seed table loses their rows. A seed-averaged one
    keeps the rows of every mode without a failed run as written; a mode with one is averaged again
    (:func:`average_over_seeds`) from the per-seed table without it — None where that table is missing.
    The per-trial push forces carry 5 significant digits, so a push within 0.005 N of a bin edge may
    count in the next bin (at most 1 of the 2,000 trials per seed in the committed tables)."""
    source = AVERAGED_FROM.get(name)
    if source is None:
        df = read_table(name, tables)
        return None if df is None else drop_runs(df, failed)
    summary = read_table(name, tables)
    hit = failed_members(name, tables, failed)
    if summary is None or not hit:
        return summary
    raw = read_table(source, tables)
    if raw is None or "seed" not in raw:
        return None
    rest = drop_runs(raw[raw["mode"].isin(hit)], failed)
    redone = average_over_seeds(name, rest) if len(rest) else summary.iloc[0:0]  # every seed failed: no rows
    parts = [redone[redone["mode"] == m] if m in hit else g for m, g in summary.groupby("mode", sort=False)]
    return pd.concat(parts, ignore_index=True)


def averaged(name: str, tables: Path = TABLES, failed=frozenset()) -> pd.DataFrame | None:
    """The seed-averaged view of table ``name`` over the runs not in ``failed``: the written summary
    (tracking, cot, push_success[_nodr]) or the average of a per-seed table (:data:`AVERAGED_HERE`);
    None where the table (or, for a mode with a failed run, its per-seed table) is missing."""
    df = read_converged(name, tables, failed)
    return average_over_seeds(name, df) if df is not None and name in AVERAGED_HERE else df
