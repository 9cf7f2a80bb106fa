"""Tables of ours-vs-paper, provenance strings, policy discovery, the paper's claims with their
statistics, and the generated figures/vs_paper.md.

Outputs are rewritten only when their content changes: a table, figure, report or executed notebook
whose numbers are unchanged keeps its old file (and so its old commit and date), so that ``make paper``
on unchanged numbers leaves ``git status`` clean. ``python -m vs_paper.report keep-if-same NEW DEST``
does this for an executed notebook (the Makefile calls it).
"""
from __future__ import annotations

import json
import math
import os
import platform
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from vs_paper import paper

ROOT = Path(__file__).resolve().parent.parent
POLICY_ROOT = ROOT / "data" / "policies"
FIGURES = ROOT / "figures"
TABLES = FIGURES / "tables"

SPEED_DECIMALS = 3  # speeds are float32 in the env (0.8 -> 0.800000011920929): round before keying on them
MIN_ENV_STEPS = 200_000_000  # below this a policy is flagged under-trained (the paper: ~393 M per policy)


def git_commit() -> str:
    from vs_paper.checkpoint import git_commit as _gc  # lazy: keeps `python -m vs_paper.report` light

    return _gc()


def short_commit(commit: str) -> str:
    """``commit`` as shown in tables: a full 40-hex SHA (what a GPU job records, passed in from outside
    the device copy, which has no .git) shortened to git's 7 characters, like the locally trained
    policies' ``git rev-parse --short``; anything else (short SHA, ``+dirty``, ``?``) unchanged."""
    return commit[:7] if re.fullmatch(r"[0-9a-f]{40}", commit or "") else commit


# ---- rewriting only what changed ---------------------------------------------------------------------
#: commit hashes and dates/times inside generated text: they change on every run, the numbers need not
_VOLATILE = re.compile(
    r"\b\d{4}-\d{2}-\d{2}(?:[T ]\d{2}:\d{2}(?::\d{2}(?:\.\d+)?)?(?:Z|[+-]\d{2}:?\d{2}| UTC)?)?"
    r"|\b(?:vs_paper|[Cc]ommit) (?:[0-9a-f]{7,40}(?:\+dirty)?|unknown)"
)


def strip_volatile(text: str) -> str:
    """``text`` with commit hashes and timestamps replaced by a placeholder (for "did it change?")."""
    return _VOLATILE.sub("<volatile>", text)


def write_if_changed(path: Path, data: str | bytes, volatile_ok: bool = False) -> bool:
    """Write ``data`` to ``path`` unless the file already holds the same content; returns True if written.

    ``volatile_ok``: also keep the old file when the two differ only in commit hashes / timestamps.
    An unchanged file is touched, so make still sees it as up to date.
    """
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    if path.is_file():
        old = path.read_bytes()
        same = old == raw
        if not same and volatile_ok:
            try:
                same = strip_volatile(old.decode()) == strip_volatile(raw.decode())
            except UnicodeDecodeError:
                same = False
        if same:
            os.utime(path)
            return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(raw)
    return True


def relative_to_repo(text: str, root: str | Path = ROOT) -> str:
    """``text`` with the absolute path of the checkout ``root`` written relative to it (``figures/x.png``,
    ``.venv/lib/...``): an executed notebook then shows no machine's folder, and notebooks executed in two
    clones compare equal."""
    root = str(Path(root).resolve())
    return text.replace(root + "/", "").replace(root, ".")


def _notebook_content(text: str) -> str:
    """An executed notebook (its JSON text) reduced to what it computed: no execution metadata, timings or
    stderr."""
    nb = json.loads(text)
    nb.get("metadata", {}).pop("papermill", None)
    for c in nb.get("cells", []):
        c.get("metadata", {}).pop("execution", None)
        c.get("metadata", {}).pop("papermill", None)
        c.pop("execution_count", None)
        c.pop("id", None)  # jupytext and papermill's injected-parameters cell draw random cell ids
        # stderr = progress bars (with rates and times) and library warnings
        c["outputs"] = [{k: v for k, v in o.items() if k != "execution_count"} for o in c.get("outputs", [])
                        if not (o.get("output_type") == "stream" and o.get("name") == "stderr")]
    return strip_volatile(json.dumps(nb, sort_keys=True))


def keep_notebook_if_same(new: str | Path, dest: str | Path, root: str | Path = ROOT) -> bool:
    """Write the executed notebook ``new`` to ``dest``, with paths inside the checkout ``root`` made relative
    (:func:`relative_to_repo`), unless ``dest`` has the same content (see :func:`_notebook_content`);
    returns True if ``dest`` was replaced."""
    new, dest = Path(new), Path(dest)
    text = relative_to_repo(new.read_text(), root)
    if dest.is_file() and _notebook_content(relative_to_repo(dest.read_text(), root)) == _notebook_content(text):
        os.utime(dest)
        return False
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(text)
    return True


# ---- policies ----------------------------------------------------------------------------------------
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


def policy_status(policy_dir: Path) -> dict:
    """Training facts of one policy dir (meta.json, walking_check.json) and whether it is under-trained."""
    d = Path(policy_dir)
    meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
    wc = json.loads((d / "walking_check.json").read_text()) if (d / "walking_check.json").is_file() else None
    steps = meta.get("env_steps")
    reasons = []
    if wc is None:
        reasons.append("no walking check")
    elif not wc.get("passes", False):
        reasons.append("walking check failed")
    if steps is None or steps < MIN_ENV_STEPS:
        reasons.append(f"{(steps or 0) / 1e6:.1f} M < {MIN_ENV_STEPS / 1e6:.0f} M env steps")
    return {"policy": f"{d.parent.name}/{d.name}", "env_steps": steps, "device": meta.get("device", "?"),
            "commit": short_commit(meta.get("commit", "?")), "walking_check": wc, "under_trained": bool(reasons),
            "reasons": reasons}


def training_note(found: dict[str, list[Path]]) -> str:
    """How the policies in ``found`` (:func:`find_policies`) were trained, one clause per set of equal
    facts (env steps, device, commit of meta.json), e.g. ``seed0 of all 7 policies: 202.5 M env steps on
    1x H100 at ced7495; seed1, seed2 of all 7 policies: ...`` — 21 policies in two clauses, not 21.
    A policy folder without meta.json counts as ``? env steps on ? at ?``."""
    names = list(found)
    groups: dict[tuple, dict[str, list[str]]] = {}  # facts -> seed -> policies
    for m, dirs in found.items():
        for d in dirs:
            meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
            steps = meta.get("env_steps")
            facts = (f"{steps / 1e6:.1f} M" if steps is not None else "?", meta.get("device", "?"),
                     short_commit(meta.get("commit", "?")))
            groups.setdefault(facts, {}).setdefault(d.name, []).append(m)
    clauses = []
    for (steps, device, commit), by_seed in groups.items():
        by_set: dict[tuple, list[str]] = {}  # seeds sharing the same policies are said once
        for seed, ms in by_seed.items():
            by_set.setdefault(tuple(ms), []).append(seed)
        for ms, seeds in by_set.items():
            who = f"all {len(names)} policies" if len(names) > 1 and list(ms) == names else " ".join(ms)
            clauses.append(f"{', '.join(seeds)} of {who}: {steps} env steps on {device} at {commit}")
    return "; ".join(clauses)


def device_string() -> str:
    import jax

    d = jax.devices()[0]
    return f"{getattr(d, 'device_kind', d.platform)} ({platform.node() or 'host'})"


def provenance(n_seeds: int | str | dict, n_trials: int | str | None = None, extra: str = "") -> str:
    """One line saying how a figure/table was made: commit, seeds, trials, device, date.

    ``n_seeds``: a count, a text, or ``{mode: seeds}`` (written "3 per mode" when all are equal)."""
    if isinstance(n_seeds, dict):
        counts = set(n_seeds.values())
        n_seeds = (f"{counts.pop()} per mode" if len(counts) == 1
                   else ", ".join(f"{m} {n}" for m, n in n_seeds.items()))
    parts = [f"vs_paper {git_commit()}", f"seeds: {n_seeds}"]
    if n_trials is not None:
        parts.append(f"trials: {n_trials}")
    parts += [f"device: {device_string()}", time.strftime("%Y-%m-%d")]
    if extra:
        parts.append(extra)
    return " | ".join(parts)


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


def mean_sd(values) -> tuple[float, float]:
    v = np.asarray(values, float)
    return float(np.mean(v)), (float(np.std(v, ddof=1)) if len(v) > 1 else math.nan)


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
    from vs_paper.evaluate import push_table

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


# ---- statistics for the claims -------------------------------------------------------------------------
def newcombe_diff(k1: int, n1: int, k2: int, n2: int, z: float = 1.96) -> tuple[float, float, float]:
    """p1 − p2 with Newcombe's hybrid-score 95 % interval (from the two Wilson intervals), as fractions."""
    from vs_paper.evaluate import wilson

    if n1 == 0 or n2 == 0:
        return (math.nan, math.nan, math.nan)
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson(k1, n1, z)
    l2, u2 = wilson(k2, n2, z)
    d = p1 - p2
    return d, d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2), d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)


def t_interval(x) -> tuple[float, float, float]:
    """Mean of ``x`` with the Student-t 95 % interval (nan bounds for fewer than 2 values)."""
    from scipy import stats

    x = np.asarray(x, float)
    m = float(np.mean(x)) if len(x) else math.nan
    if len(x) < 2:
        return m, math.nan, math.nan
    h = float(stats.t.ppf(0.975, len(x) - 1) * np.std(x, ddof=1) / math.sqrt(len(x)))
    return m, m - h, m + h


def welch_interval(m1: float, s1: float, n1: int, m2: float, s2: float, n2: int) -> tuple[float, float, float]:
    """m1 − m2 with the Welch 95 % interval from means, sds and counts (nan bounds unless n1, n2 ≥ 2)."""
    from scipy import stats

    d = float(m1 - m2)
    if n1 < 2 or n2 < 2 or not (math.isfinite(s1) and math.isfinite(s2)):
        return d, math.nan, math.nan
    va, vb = s1**2 / n1, s2**2 / n2
    se = math.sqrt(va + vb)
    if se == 0:
        return d, d, d
    dof = (va + vb) ** 2 / (va**2 / (n1 - 1) + vb**2 / (n2 - 1))
    h = float(stats.t.ppf(0.975, dof) * se)
    return d, d - h, d + h


@dataclass(frozen=True)
class ClaimResult:
    """One claim checked on our data. ``verdict``: PASS, FAIL, inconclusive or "n/a (why)"."""

    key: str
    verdict: str
    modes: tuple[str, ...] = ()
    test: str = ""
    n: str = ""
    weakest: str = "—"  # the comparison closest to contradicting the claim: estimate [95 % CI]
    #: with several seeds per mode: the verdict of the trial/heading-level test on these very policies
    #: (training variance left out) with its weakest comparison; "" when that test is the verdict itself
    these_policies: str = ""

    @property
    def ok(self) -> bool | None:
        return {"PASS": True, "FAIL": False}.get(self.verdict)


def _decide(comparisons: list[tuple[str, float, float, float]]) -> tuple[str, tuple | None]:
    """Each comparison is (label, estimate, lo, hi) of a quantity the claim says is > 0.

    PASS: every 95 % interval lies above 0; FAIL: some interval lies below 0; else inconclusive
    (also when an interval cannot be computed). Returns (verdict, the comparison with the lowest bound).
    """
    if not comparisons:
        return "inconclusive", None
    finite = [c for c in comparisons if math.isfinite(c[2]) and math.isfinite(c[3])]
    worst = min(finite, key=lambda c: c[2]) if finite else comparisons[0]
    if any(c[3] < 0 for c in finite):
        return "FAIL", min(finite, key=lambda c: c[3])
    if len(finite) == len(comparisons) and all(c[2] > 0 for c in finite):
        return "PASS", worst
    return "inconclusive", worst


def _fmt_cmp(c, scale: float = 1.0, unit: str = "", digits: str = ".3g") -> str:
    if c is None:
        return "—"
    label, d, lo, hi = c
    if not math.isfinite(lo):
        return f"{label}: {d * scale:{digits}}{unit} (no interval: too few units)"
    return f"{label}: {d * scale:{digits}}{unit} [{lo * scale:{digits}}, {hi * scale:{digits}}]"


def _missing(modes, have) -> str | None:
    miss = [m for m in modes if m not in set(have)]
    if not miss:
        return None
    return f"n/a (mode{'s' if len(miss) > 1 else ''} {', '.join(miss)} not trained)"


def _read(name: str, tables: Path):
    p = Path(tables) / f"{name}.csv"
    return round_speeds(pd.read_csv(p)) if p.is_file() else None


def _speed_claim(key, tables, metric, best, table_name) -> ClaimResult:
    """``best`` has the lowest ``metric`` among the variable-stiffness modes at every speed.

    With at least 2 seeds of every mode the verdict is a Welch t-interval over seeds (a seed — one
    training run — is the unit that repeats the paper's experiment), and the paired test over headings
    on these policies is reported beside it; with fewer seeds the per-heading test decides
    (tracking_headings.csv), else the summary ``table_name``.csv gives no interval.
    """
    vic = paper.VARIABLE_MODES
    others = [m for m in vic if m != best]
    per_heading = _read("tracking_headings", tables)
    summary = _read(table_name, tables)  # tracking.csv / cot.csv: mean ± sd over seeds
    have = per_heading if per_heading is not None else summary
    generic = (f"Welch t-interval over seeds of {metric}(X) − {metric}({best}) (with one seed: the paired "
               "t-interval over the 8 headings)")
    if have is None:
        return ClaimResult(key, f"n/a ({table_name} table not generated)", vic, generic)
    if (miss := _missing(vic, have["mode"])):
        return ClaimResult(key, miss, vic, generic)
    heading = None
    if per_heading is not None:
        comps = []
        for speed, g in per_heading.groupby("speed_mps"):
            piv = g.groupby(["heading_deg", "mode"])[metric].mean().unstack("mode")
            for x in others:
                comps.append((f"{x} − {best} at {speed:g} m/s", *t_interval(piv[x] - piv[best])))
        seeds = per_heading.groupby("mode")["seed"].nunique().min()
        heading = (f"paired t-interval over headings of {metric}(X) − {metric}({best}), seed-mean per heading",
                   f"{per_heading['heading_deg'].nunique()} headings (seeds per mode ≥ {seeds})", *_decide(comps))
    seeds_min = int(summary[summary["mode"].isin(vic)]["n_seeds"].min()) if summary is not None else 0
    if summary is not None and (seeds_min >= 2 or heading is None):
        comps = []
        for speed, g in summary.groupby("speed_mps"):
            s = g.set_index("mode")
            for x in others:
                comps.append((f"{x} − {best} at {speed:g} m/s",
                              *welch_interval(s.at[x, "ours_mean"], s.at[x, "ours_sd"], int(s.at[x, "n_seeds"]),
                                              s.at[best, "ours_mean"], s.at[best, "ours_sd"], int(s.at[best, "n_seeds"]))))
        verdict, worst = _decide(comps)
        test = f"Welch t-interval over seeds of {metric}(X) − {metric}({best}) (each seed: its mean over the headings)"
        also = f"{heading[2]} ({heading[0]}; {_fmt_cmp(heading[3])})" if heading else ""
        return ClaimResult(key, verdict, vic, test, f"{seeds_min} seed(s) per mode", _fmt_cmp(worst), also)
    test, n, verdict, worst = heading
    return ClaimResult(key, verdict, vic, test, n, _fmt_cmp(worst))


def _push_counts(ps: pd.DataFrame):
    if "n_success" not in ps.columns:
        ps = ps.assign(n_success=(ps["ours"] * ps["n_trials"] / 100).round().astype(int))
    return {(r["mode"], r["force_bin"]): (int(r["n_success"]), int(r["n_trials"])) for _, r in ps.iterrows()}


_NEWCOMBE = "Newcombe hybrid-score 95 % CI of the success-rate difference (pooled trials)"
_WELCH_PUSH = ("Welch t-interval over seeds of the success-rate difference (each seed: its own rate in the bin; "
               "narrow-DR table)")


def _push_seeds(ps: pd.DataFrame) -> dict:
    """``{(mode, bin): (n_seeds, mean, sd)}`` of the per-seed success rates (fractions) from
    push_success.csv; a row without an sd over seeds (one seed, or an older table) counts 1 seed."""
    if not {"seed_mean", "ours_sd_over_seeds", "n_seeds"} <= set(ps.columns):
        return {}
    return {(r["mode"], r["force_bin"]): (int(r["n_seeds"]) if math.isfinite(r["ours_sd_over_seeds"]) else 1,
                                          r["seed_mean"] / 100, r["ours_sd_over_seeds"] / 100)
            for _, r in ps.iterrows()}


def evaluate_claims(tables: Path = TABLES) -> dict[str, ClaimResult]:
    """Each of the paper's claims (paper.CLAIMS) tested on our tables, with modes, n and a 95 % CI.

    Intervals are per comparison (no multiplicity correction); a claim PASSes only if every one of its
    comparisons does, FAILs if any comparison contradicts it, and is inconclusive otherwise.
    """
    tables = Path(tables)
    vic = paper.VARIABLE_MODES
    out = {
        "pls_tracks_best": _speed_claim("pls_tracks_best", tables, "tracking_error", "PLS", "tracking"),
        "hjls_lowest_cot": _speed_claim("hjls_lowest_cot", tables, "cot", "HJLS", "cot"),
    }
    ps = _read("push_success", tables)
    for key, need, pairs, bins in (
        ("vic_beats_p20_push", vic + ("P20",), [(x, "P20") for x in vic], ("<200", "<250", "<300")),
        ("ijs_most_robust", paper.MODES, [("IJS", x) for x in paper.MODES if x != "IJS"], ("<250", "<300")),
    ):
        if ps is None:
            out[key] = ClaimResult(key, "n/a (push table not generated)", need, _NEWCOMBE)
            continue
        if (miss := _missing(need, ps["mode"])):
            out[key] = ClaimResult(key, miss, need, _NEWCOMBE)
            continue
        cnt = _push_counts(ps)
        comps = [(f"{a} − {b} at {fb} N", *newcombe_diff(*cnt[(a, fb)], *cnt[(b, fb)])) for a, b in pairs for fb in bins]
        verdict, worst = _decide(comps)
        n = f"{min(cnt[(m, bins[-1])][1] for m in need)}+ trials per mode in {bins[-1]} N"
        seeds = _push_seeds(ps)
        n_seeds = min((v[0] for (m, _), v in seeds.items() if m in need), default=0)
        if n_seeds >= 2:  # the seed decides; the pooled trials are these policies
            sc = [(f"{a} − {b} at {fb} N", *welch_interval(*seeds[(a, fb)][1:], seeds[(a, fb)][0],
                                                           *seeds[(b, fb)][1:], seeds[(b, fb)][0]))
                  for a, b in pairs for fb in bins]
            sv, sw = _decide(sc)
            out[key] = ClaimResult(key, sv, need, _WELCH_PUSH,
                                   f"{n_seeds} seeds per mode ({n})",
                                   _fmt_cmp(sw, 100, " pp", ".1f"),
                                   f"{verdict} ({_NEWCOMBE}; {_fmt_cmp(worst, 100, ' pp', '.1f')})")
            continue
        out[key] = ClaimResult(key, verdict, need, _NEWCOMBE + " (narrow-DR table)", n,
                               _fmt_cmp(worst, 100, " pp", ".1f"))
    pay = _read("payload_stiffness", tables)
    key = "payload_raises_stiffness"
    test = ("one-sample t-interval over the trained policies (mode × seed) of mean Kp(+5 kg) − mean Kp(0 kg) "
            "(one sim2sim rollout each)")
    if pay is None:
        out[key] = ClaimResult(key, "n/a (payload table not generated)", vic, test)
    else:
        pay = pay if "seed" in pay else pay.assign(seed=0)  # tables written before seeds were kept
        runs = {(m, s): float(g["kp_5kg"].mean() - g["kp_0kg"].mean())
                for (m, s), g in pay.groupby(["mode", "seed"]) if m in vic}
        d = {m: float(np.mean([v for (mm, _), v in runs.items() if mm == m])) for m, _ in runs}
        if (miss := _missing(vic, d)):
            part = "; ".join(f"{m}: {v:+.3g} N·m/rad" for m, v in d.items())
            out[key] = ClaimResult(key, miss, vic, test, f"{len(d)} mode(s)",
                                   (part + " (one rollout, no interval)") if part else "—")
        else:
            verdict, worst = _decide([("mean over policies", *t_interval(list(runs.values())))])
            seeds = pay[pay["mode"].isin(vic)].groupby("mode")["seed"].nunique()
            out[key] = ClaimResult(key, verdict, vic, test,
                                   f"{len(runs)} policies ({len(d)} modes × {seeds.min()}"
                                   f"{'' if seeds.min() == seeds.max() else f'–{seeds.max()}'} seed(s)) × 1 rollout",
                                   _fmt_cmp(worst, 1, " N·m/rad"))
    return {k: out[k] for k in paper.CLAIMS}


def check_claims(tables: Path = TABLES) -> dict[str, bool | None]:
    """``{claim: True (PASS) | False (FAIL) | None (inconclusive or n/a)}``; details in :func:`evaluate_claims`."""
    return {k: r.ok for k, r in evaluate_claims(tables).items()}


# ---- figures/vs_paper.md ---------------------------------------------------------------------------------
def _num(x, fmt: str) -> str:
    """``x`` formatted, or "—" for a missing number; fmt "sig3"/"+sig3" = 3 significant digits, zeros kept."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if fmt.endswith("sig3"):
        s = format(x, ("+" if fmt.startswith("+") else "") + "#.3g")
        return s[:-1] if s.endswith(".") else s
    return format(x, fmt)


def _speed(s: float) -> str:
    return f"{s:.1f}" if round(s, 1) == s else f"{s:g}"


def _speed_md(df: pd.DataFrame) -> str:
    """Tracking error or CoT rows, 3 significant digits (what repeats across machines)."""
    lines = ["| mode | speed [m/s] | paper | ours: mean over seeds [t 95 % CI over seeds, cut at 0] | n seeds × runs per seed "
             "| Δ ours − paper |",
             "|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        lo, hi = r.get("ours_ci_low", math.nan), r.get("ours_ci_high", math.nan)
        # both quantities are ≥ 0; a t interval over 3 widely spread seeds can reach below (the CSV keeps it)
        ci = (f" [{_num(max(lo, 0.0), 'sig3')}, {_num(hi, 'sig3')}]" if math.isfinite(lo) and math.isfinite(hi)
              else " (1 seed: no CI)")
        lines.append(f"| {r['mode']} | {_speed(r['speed_mps'])} | {_num(r['paper'], '.4g')} | "
                     f"{_num(r['ours_mean'], 'sig3')}{ci} | {r['n_seeds']} × {int(r['n_runs'] // max(r['n_seeds'], 1))} | "
                     f"{_num(r['ours_mean'] - r['paper'], '+sig3')} |")
    return "\n".join(lines)


def _push_md(df: pd.DataFrame, with_paper: bool) -> str:
    """Push success rows in %, 1 decimal; the paper column and Δ only where the paper has the number."""
    lines = ["| mode | force bin [N] | paper | ours, pooled [Wilson 95 % CI over trials] | "
             "mean of seeds [t 95 % CI over seeds, cut to 0–100] | n trials (seeds) | Δ ours − paper [pp] |",
             "|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        p = r["paper"] if with_paper else math.nan
        lo, hi = r.get("seed_ci_low", math.nan), r.get("seed_ci_high", math.nan)
        seeds = (f"{r['seed_mean']:.1f} [{max(lo, 0.0):.1f}, {min(hi, 100.0):.1f}]" if math.isfinite(lo) and math.isfinite(hi)
                 else "1 seed: no CI")
        lines.append(f"| {r['mode']} | {r['force_bin']} | {_num(p, '.2f')} | {r['ours']:.1f} "
                     f"[{r['ci_low']:.1f}, {r['ci_high']:.1f}] | {seeds} | {int(r['n_trials'])} ({int(r['n_seeds'])}) | "
                     f"{_num(r['ours'] - p, '+.1f')} |")
    return "\n".join(lines)


def _policies_md(policy_root: Path) -> list[str]:
    from vs_paper.evaluate import WALK_TOLERANCE

    found = find_policies(policy_root, paper.POLICIES)
    out = ["## Policies these numbers come from", ""]
    if not found:
        return out + [f"_no trained policy under {policy_root}_", ""]
    out += ["| policy | env steps | trained on | at commit | walking check (8 s at 0.5 m/s, DR off) | status |",
            "|---|---|---|---|---|---|"]
    flagged = 0
    for dirs in found.values():
        for d in dirs:
            s = policy_status(d)
            wc = s["walking_check"]
            wtxt = ("not run" if wc is None else
                    f"mean v_x {_num(wc['vx_mean'], 'sig3')} m/s, error {_num(wc['vel_error'], 'sig3')} m/s "
                    f"(≤ {WALK_TOLERANCE:g} to pass), "
                    f"{'fell' if wc.get('fell') else 'no fall'}: **{'pass' if wc.get('passes') else 'FAIL'}**")
            status = ("**under-trained**: " + "; ".join(s["reasons"])) if s["under_trained"] else "ok"
            flagged += s["under_trained"]
            steps = "?" if s["env_steps"] is None else f"{s['env_steps'] / 1e6:.1f} M"
            out.append(f"| {s['policy']} | {steps} | {s['device']} | {s['commit']} | {wtxt} | {status} |")
    missing = [m for m in paper.POLICIES if m not in found]
    out.append("")
    if missing:
        out.append(f"Not trained yet: {', '.join(missing)}.")
    if flagged:
        out.append(f"{flagged} policy(ies) are under-trained (walking check failed or fewer than "
                   f"{MIN_ENV_STEPS / 1e6:.0f} M env steps; the paper trains ~393 M): their numbers show the "
                   "pipeline working, they do not reproduce the paper.")
    return out + [""]


def _sim2sim_md(tables: Path) -> list[str]:
    """The sim2sim and payload tables, one row per mode and scenario (joint group), summed (falls) or
    averaged (the rest) over seeds."""
    out = ["## Sim-to-sim: exported policy in plain MuJoCo (paper §IV-E has no numbers)", ""]
    s = _read("sim2sim", tables)
    if s is None:
        return out + ["_not generated yet (notebook 05)_", ""]
    s = s if "seed" in s else s.assign(seed=0)
    out += [_meta_line(tables, "sim2sim"), "",
            "| mode | scenario | falls / trials (seeds) | fall time [s], mean of falls | tracking error [m/s], mean over seeds |",
            "|---|---|---|---|---|"]
    for (mode, sc), g in s.groupby(["mode", "scenario"], sort=False):
        ft = g["fall_time_s"].dropna()
        out.append(f"| {mode} | {sc} | {int(g['falls'].sum())} / {int(g['trials'].sum())} ({g['seed'].nunique()}) | "
                   f"{_num(float(ft.mean()) if len(ft) else math.nan, '.2f')} | {_num(float(g['tracking_error'].mean()), 'sig3')} |")
    p = _read("payload_stiffness", tables)
    out += ["", "Mean commanded Kp [N·m/rad] per joint group, flat ground, 0 vs +5 kg on the trunk "
            "(after the first second), mean over seeds:", ""]
    if p is None:
        return out + ["_no variable-stiffness policy exported yet_", ""]
    p = p if "seed" in p else p.assign(seed=0)
    out += ["| mode | group | Kp 0 kg | Kp +5 kg | Δ | falls 0 kg / 5 kg (seeds) |", "|---|---|---|---|---|---|"]
    for (mode, grp), g in p.groupby(["mode", "group"], sort=False):
        k0, k5 = float(g["kp_0kg"].mean()), float(g["kp_5kg"].mean())
        out.append(f"| {mode} | {grp} | {_num(k0, 'sig3')} | {_num(k5, 'sig3')} | {_num(k5 - k0, '+sig3')} | "
                   f"{int(g['fell_0kg'].sum())} / {int(g['fell_5kg'].sum())} ({g['seed'].nunique()}) |")
    return out + [""]


def _meta_line(tables: Path, name: str) -> str:
    meta = Path(tables) / f"{name}.meta.json"
    return f"_{json.loads(meta.read_text())['provenance']}_" if meta.is_file() else ""


REPEATABILITY = (
    "## Repeatability\n\n"
    "On one machine every table here is bitwise repeatable (tests/test_report.py checks it). Across two "
    "2-core CPU machines the deterministic tables (tracking, CoT) differed in the 4th significant digit and "
    "about 11 of 2,000 push outcomes flipped (float reductions in XLA differ by CPU; a fall is a threshold "
    "on a chaotic trajectory). So this page rounds what it reports to what is stable: 3 significant digits "
    "for errors, CoT and Kp, 1 decimal for percentages. The CSVs in figures/tables keep 5 digits.\n"
)


def write_vs_paper(path: Path = FIGURES / "vs_paper.md", tables: Path = TABLES,
                   policy_root: Path = POLICY_ROOT) -> str:
    """Generate the paper-vs-ours report from the tables in ``tables`` and the policies under ``policy_root``.

    The file is rewritten only if something other than its commit/date line changed. Returns the text on disk.
    """
    tables = Path(tables)
    parts = ["# vs_paper: our numbers beside the paper's", "",
             f"Generated by notebooks/06_report.py. Commit {git_commit()}, device {device_string()}, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. Each table's own provenance line is in "
             "figures/tables/<name>.meta.json. How each number is measured: docs/model.md §10.", ""]
    parts += _policies_md(Path(policy_root))
    for name, title, kind in (
        ("tracking", "Velocity tracking error [m/s] (P Fig. combined_speed_tracking)", "speed"),
        ("cot", "Cost of transport (P Fig. cot)", "speed"),
        ("push_success", "Push recovery success [%], narrow DR (P Table force_push_comparison)", "push"),
        ("push_success_nodr", "Push recovery success [%], all randomization off (ours only: the paper reports "
                              "only the DR version, so no paper column or Δ)", "push_nodr"),
    ):
        df = _read(name, tables)
        parts += [f"## {title}", ""]
        if df is None:
            parts += ["_not generated yet (its notebook has not run, or no policies exist)_", ""]
            continue
        if (line := _meta_line(tables, name)):
            parts += [line, ""]
        parts += [_speed_md(df) if kind == "speed" else _push_md(df, with_paper=(kind == "push")), ""]
    parts += _sim2sim_md(tables)
    parts += ["## The paper's claims, tested on our numbers", "",
              "PASS: every comparison the claim makes has its 95 % interval on the claimed side of 0; FAIL: some "
              "interval lies on the other side; inconclusive: neither (overlapping intervals, or too few units "
              "for an interval). Intervals are per comparison, without multiplicity correction; the column "
              "'weakest comparison' shows the one closest to contradicting the claim. With several seeds per "
              "mode the verdict is decided over seeds (a seed is one training run, the unit that repeats the "
              "paper's experiment); the last column gives the trial- or heading-level test on these very "
              "policies, which leaves the variance between training runs out.", "",
              "| claim | modes | test | n | weakest comparison: estimate [95 % CI] | verdict | on these policies only |",
              "|---|---|---|---|---|---|---|"]
    for k, r in evaluate_claims(tables).items():
        parts.append(f"| {paper.CLAIMS[k]} | {', '.join(r.modes)} | {r.test or '—'} | {r.n or '—'} | {r.weakest} | "
                     f"**{r.verdict}** | {r.these_policies or '—'} |")
    parts += ["", REPEATABILITY]
    text = "\n".join(parts)
    path = Path(path)
    write_if_changed(path, text, volatile_ok=True)
    return path.read_text()


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) == 3 and argv[0] == "keep-if-same":
        replaced = keep_notebook_if_same(argv[1], argv[2])
        print(f"{argv[2]}: {'updated' if replaced else 'unchanged (kept)'}")
        return 0
    print("usage: python -m vs_paper.report keep-if-same NEW.ipynb DEST.ipynb\n"
          "  copies NEW over DEST unless they differ only in execution metadata, timings, stderr, commit or date",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
