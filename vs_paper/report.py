"""Tables of ours-vs-paper, provenance strings, policy discovery, and the generated figures/vs_paper.md."""
from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path

import numpy as np
import pandas as pd

from vs_paper import paper
from vs_paper.train import git_commit

ROOT = Path(__file__).resolve().parent.parent
POLICY_ROOT = ROOT / "data" / "policies"
FIGURES = ROOT / "figures"
TABLES = FIGURES / "tables"


def find_policies(root: str | Path = POLICY_ROOT, modes=paper.MODES) -> dict[str, list[Path]]:
    """``{mode: [policy dirs, by seed]}`` for policies under ``root/<MODE>/seed<N>/`` (modes without one omitted)."""
    root = Path(root)
    out = {}
    for m in modes:
        dirs = sorted(p for p in (root / m).glob("seed*") if (p / "params.npz").is_file())
        if dirs:
            out[m] = dirs
    return out


def missing_policies_message(found: dict, modes=paper.MODES, root=POLICY_ROOT) -> str:
    missing = [m for m in modes if m not in found]
    if not missing:
        return ""
    return (f"No trained policy for {missing} under {root}. Train them with notebooks/01_train.py "
            "(TRAIN=1 make paper, on a GPU) or python -m vs_paper.train; these rows are left out.")


def device_string() -> str:
    import jax

    d = jax.devices()[0]
    return f"{getattr(d, 'device_kind', d.platform)} ({platform.node() or 'host'})"


def provenance(n_seeds: int | str, n_trials: int | str | None = None, extra: str = "") -> str:
    """One line saying how a figure/table was made: commit, seeds, trials, device, date."""
    parts = [f"vs_paper {git_commit()}", f"seeds: {n_seeds}"]
    if n_trials is not None:
        parts.append(f"trials: {n_trials}")
    parts += [f"device: {device_string()}", time.strftime("%Y-%m-%d")]
    if extra:
        parts.append(extra)
    return " | ".join(parts)


def write_table(df: pd.DataFrame, name: str, note: str, tables: Path = TABLES) -> Path:
    """Write ``tables/<name>.csv`` plus ``<name>.meta.json`` with the provenance line."""
    tables.mkdir(parents=True, exist_ok=True)
    path = tables / f"{name}.csv"
    df.to_csv(path, index=False, float_format="%.5g")
    (tables / f"{name}.meta.json").write_text(json.dumps({"provenance": note}, indent=2) + "\n")
    return path


def mean_sd(values) -> tuple[float, float]:
    v = np.asarray(values, float)
    return float(np.mean(v)), (float(np.std(v, ddof=1)) if len(v) > 1 else math.nan)


def speed_table(raw: pd.DataFrame, metric: str, paper_values: dict) -> pd.DataFrame:
    """Aggregate per-seed rows (mode, seed, speed_mps, metric) into mean ± sd with the paper's number."""
    rows = []
    for (mode, speed), g in raw.groupby(["mode", "speed_mps"], sort=False):
        m, sd = mean_sd(g[metric])
        ref = paper_values.get(mode)
        p = ref[paper.SPEEDS.index(round(speed, 1))] if ref else math.nan
        rows.append({"mode": mode, "speed_mps": speed, "paper": p, "ours_mean": m, "ours_sd": sd,
                     "n_seeds": g["seed"].nunique(), "n_runs": int(g["n_runs"].sum())})
    return pd.DataFrame(rows)


def push_success_table(trials_by_mode: dict[str, list[dict]]) -> pd.DataFrame:
    """Cumulative-bin push success with Wilson 95 % intervals, pooled over seeds, beside the paper."""
    from vs_paper.evaluate import push_table

    rows = []
    for mode, per_seed in trials_by_mode.items():
        pooled = {k: np.concatenate([t[k] for t in per_seed]) for k in ("force", "angle", "success")}
        per_seed_rates = [push_table(t) for t in per_seed]
        for i, r in enumerate(push_table(pooled)):
            ref = paper.PUSH_SUCCESS.get(mode)
            sd = mean_sd([s[i]["ours"] for s in per_seed_rates])[1]
            rows.append({"mode": mode, "force_bin": r["force_bin"], "paper": ref[i] if ref else math.nan,
                         "ours": r["ours"], "ours_sd_over_seeds": sd, "n_seeds": len(per_seed),
                         "n_trials": r["n_trials"], "ci_low": r["ci_low"], "ci_high": r["ci_high"]})
    return pd.DataFrame(rows)


# ---- figures/vs_paper.md ---------------------------------------------------------------------------------
def _read(name: str, tables: Path):
    p = tables / f"{name}.csv"
    return pd.read_csv(p) if p.is_file() else None


def _verdict(ok) -> str:
    return "n/a (missing data)" if ok is None else ("PASS" if ok else "FAIL")


def check_claims(tables: Path = TABLES) -> dict[str, bool | None]:
    """Each of the paper's claims (paper.CLAIMS) evaluated on our tables; None where data is missing."""
    out: dict[str, bool | None] = {k: None for k in paper.CLAIMS}
    tr = _read("tracking", tables)
    vic = list(paper.VARIABLE_MODES)
    if tr is not None and set(vic) <= set(tr["mode"]):
        out["pls_tracks_best"] = all(
            g.set_index("mode").loc[vic, "ours_mean"].idxmin() == "PLS" for _, g in tr.groupby("speed_mps"))
    cot = _read("cot", tables)
    if cot is not None and set(vic) <= set(cot["mode"]):
        out["hjls_lowest_cot"] = all(
            g.set_index("mode").loc[vic, "ours_mean"].idxmin() == "HJLS" for _, g in cot.groupby("speed_mps"))
    ps = _read("push_success", tables)
    if ps is not None and set(vic + ["P20"]) <= set(ps["mode"]):
        t = ps.pivot(index="mode", columns="force_bin", values="ours")
        out["vic_beats_p20_push"] = all((t.loc[vic, b] > t.loc["P20", b]).all() for b in ("<200", "<250", "<300"))
        if set(paper.MODES) <= set(t.index):
            out["ijs_most_robust"] = all(t[b].idxmax() == "IJS" for b in ("<250", "<300"))
    pay = _read("payload_stiffness", tables)
    if pay is not None and len(pay):
        out["payload_raises_stiffness"] = bool((pay["kp_5kg"] > pay["kp_0kg"]).all())
    return out


def _md_table(df: pd.DataFrame, key_cols, paper_col="paper", ours="ours_mean", sd="ours_sd", n="n_seeds") -> str:
    lines = ["| " + " | ".join(key_cols) + " | paper | ours (mean ± sd, n) | Δ |",
             "|" + "---|" * (len(key_cols) + 3)]
    for _, r in df.iterrows():
        s = r.get(sd, math.nan)
        sd_txt = "" if (s is None or (isinstance(s, float) and math.isnan(s))) else f" ± {s:.4g}"
        nn = r.get(n, "")
        ours_txt = f"{r[ours]:.4g}{sd_txt} (n={nn})"
        d = r[ours] - r[paper_col]
        lines.append("| " + " | ".join(str(r[c]) for c in key_cols) + f" | {r[paper_col]:.4g} | {ours_txt} | {d:+.4g} |")
    return "\n".join(lines)


def write_vs_paper(path: Path = FIGURES / "vs_paper.md", tables: Path = TABLES) -> str:
    """Generate the paper-vs-ours report from the tables in ``tables``."""
    parts = ["# vs_paper: our numbers beside the paper's", "",
             f"Generated by notebooks/06_report.py. Commit {git_commit()}, device {device_string()}, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. Each table's own provenance line is in "
             "figures/tables/<name>.meta.json.", ""]
    for name, title, keys, kw in (
        ("tracking", "Velocity tracking error [m/s] (P Fig. combined_speed_tracking)", ["mode", "speed_mps"], {}),
        ("cot", "Cost of transport (P Fig. cot)", ["mode", "speed_mps"], {}),
        ("push_success", "Push recovery success [%], narrow DR (P Table force_push_comparison)",
         ["mode", "force_bin"], dict(ours="ours", sd="ours_sd_over_seeds", n="n_trials")),
        ("push_success_nodr", "Push recovery success [%], all randomization off (ours only; paper: n/a)",
         ["mode", "force_bin"], dict(ours="ours", sd="ours_sd_over_seeds", n="n_trials")),
    ):
        df = _read(name, tables)
        parts += [f"## {title}", ""]
        if df is None:
            parts += ["_not generated yet (its notebook has not run, or no policies exist)_", ""]
            continue
        meta = tables / f"{name}.meta.json"
        if meta.is_file():
            parts += [f"_{json.loads(meta.read_text())['provenance']}_", ""]
        parts += [_md_table(df, keys, **kw), ""]
    parts += ["## The paper's claims, checked on our numbers", "", "| claim | verdict |", "|---|---|"]
    for k, ok in check_claims(tables).items():
        parts.append(f"| {paper.CLAIMS[k]} | {_verdict(ok)} |")
    text = "\n".join(parts) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return text
