"""The paper's claims (:data:`vs_paper.paper.CLAIMS`) tested on our tables: each gets its modes, n, the
weakest of its comparisons with a 95 % interval, and PASS / FAIL / inconclusive / n/a."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from vs_paper import paper
from vs_paper.outputs import TABLES
from vs_paper.stats import newcombe_diff, t_interval, welch_interval
from vs_paper.tables import read_converged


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


def _speed_claim(key, tables, metric, best, table_name, failed=frozenset()) -> ClaimResult:
    """``best`` has the lowest ``metric`` among the variable-stiffness modes at every speed.

    With at least 2 seeds of every mode the verdict is a Welch t-interval over seeds (a seed — one
    training run — is the unit that repeats the paper's experiment), and the paired test over headings
    on these policies is reported beside it; with fewer seeds the per-heading test decides
    (tracking_headings.csv), else the summary ``table_name``.csv gives no interval.
    """
    vic = paper.VARIABLE_MODES
    others = [m for m in vic if m != best]
    per_heading = read_converged("tracking_headings", tables, failed)
    summary = read_converged(table_name, tables, failed)  # tracking.csv / cot.csv: mean ± sd over seeds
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


def evaluate_claims(tables: Path = TABLES, failed=frozenset()) -> dict[str, ClaimResult]:
    """Each of the paper's claims (paper.CLAIMS) tested on our tables, with modes, n and a 95 % CI.

    Intervals are per comparison (no multiplicity correction); a claim PASSes only if every one of its
    comparisons does, FAILs if any comparison contradicts it, and is inconclusive otherwise. ``failed``:
    training runs (``(mode, seed)``, :func:`vs_paper.health.failed_runs`) left out of every table
    (:func:`vs_paper.tables.read_converged`); a claim whose table cannot be averaged again without them
    is n/a.
    """
    tables = Path(tables)
    vic = paper.VARIABLE_MODES
    out = {
        "pls_tracks_best": _speed_claim("pls_tracks_best", tables, "tracking_error", "PLS", "tracking", failed),
        "hjls_lowest_cot": _speed_claim("hjls_lowest_cot", tables, "cot", "HJLS", "cot", failed),
    }
    ps = read_converged("push_success", tables, failed)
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
    pay = read_converged("payload_stiffness", tables, failed)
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


def check_claims(tables: Path = TABLES, failed=frozenset()) -> dict[str, bool | None]:
    """``{claim: True (PASS) | False (FAIL) | None (inconclusive or n/a)}``; details in :func:`evaluate_claims`."""
    return {k: r.ok for k, r in evaluate_claims(tables, failed).items()}
