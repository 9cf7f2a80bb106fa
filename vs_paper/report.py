"""figures/vs_paper.md: our numbers beside the paper's, in markdown, from the tables in figures/tables/,
the policies' own records and the claims (:mod:`vs_paper.claims`).

The report's parts each have a module: output folders and rewriting only what changed
(:mod:`vs_paper.outputs`), commit/device/provenance lines (:mod:`vs_paper.provenance`), the policies
(:mod:`vs_paper.policies`), the tables (:mod:`vs_paper.tables`), their statistics
(:mod:`vs_paper.stats`) and the claims; import each from its own module. ``python -m vs_paper.report
keep-if-same NEW DEST`` replaces an executed notebook only if more than its timings and metadata changed
(the Makefile calls it).
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pandas as pd

from vs_paper import health, paper
from vs_paper.claims import evaluate_claims
from vs_paper.outputs import FIGURES, POLICY_ROOT, TABLES, keep_notebook_if_same, write_if_changed
from vs_paper.policies import MIN_ENV_STEPS, find_policies, policy_status
from vs_paper.provenance import device_string, git_commit
from vs_paper.tables import AVERAGED_FROM, averaged, failed_members, read_table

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


@dataclass(frozen=True)
class _Layout:
    """How one seed-averaged table is drawn: its columns, the columns that name a row, a row's cells, and
    the one cell that gives the same row over the converged seeds (a mode with a failed training run)."""

    header: tuple[str, ...]
    keys: tuple[str, ...]
    cells: Callable[[pd.Series], list[str]]
    brief: Callable[[pd.Series], str]


def _table_md(df: pd.DataFrame, layout: _Layout, converged: pd.DataFrame | None = None,
              failed: dict[str, list[int]] | None = None) -> str:
    """``df``'s rows as a markdown table. With ``failed`` (``{mode: failed seeds}``) a last column gives
    each such mode's row over its converged seeds (from ``converged``; "—" where it could not be
    averaged again), "= all seeds" for the other modes."""
    header = list(layout.header) + (["converged seeds only"] if failed else [])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    conv = ({} if converged is None else
            {tuple(r[k] for k in layout.keys): r for _, r in converged.iterrows()})
    for _, r in df.iterrows():
        cells = layout.cells(r)
        if failed:
            c = conv.get(tuple(r[k] for k in layout.keys))
            cells.append("= all seeds" if r["mode"] not in failed else
                         "—" if converged is None else "no converged seed" if c is None else layout.brief(c))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _speed_ci(r: pd.Series) -> str:
    lo, hi = r.get("ours_ci_low", math.nan), r.get("ours_ci_high", math.nan)
    # both quantities are ≥ 0; a t interval over 3 widely spread seeds can reach below (the CSV keeps it)
    ci = (f" [{_num(max(lo, 0.0), 'sig3')}, {_num(hi, 'sig3')}]" if math.isfinite(lo) and math.isfinite(hi)
          else " (1 seed: no CI)")
    return f"{_num(r['ours_mean'], 'sig3')}{ci}"


SPEED = _Layout(
    ("mode", "speed [m/s]", "paper", "ours: mean over seeds [t 95 % CI over seeds, cut at 0]",
     "n seeds × runs per seed", "Δ ours − paper"), ("mode", "speed_mps"),
    lambda r: [str(r["mode"]), _speed(r["speed_mps"]), _num(r["paper"], ".4g"), _speed_ci(r),
               f"{r['n_seeds']} × {int(r['n_runs'] // max(r['n_seeds'], 1))}", _num(r["ours_mean"] - r["paper"], "+sig3")],
    lambda r: f"{_speed_ci(r)} over {r['n_seeds']} seeds, Δ {_num(r['ours_mean'] - r['paper'], '+sig3')}")


def _speed_md(df: pd.DataFrame, converged: pd.DataFrame | None = None, failed: dict | None = None) -> str:
    """Tracking error or CoT rows, 3 significant digits (what repeats across machines)."""
    return _table_md(df, SPEED, converged, failed)


def _push_seeds(r: pd.Series) -> str:
    lo, hi = r.get("seed_ci_low", math.nan), r.get("seed_ci_high", math.nan)
    return (f"{r['seed_mean']:.1f} [{max(lo, 0.0):.1f}, {min(hi, 100.0):.1f}]" if math.isfinite(lo) and math.isfinite(hi)
            else "1 seed: no CI")


def _push_layout(with_paper: bool) -> _Layout:
    paper_of = (lambda r: r["paper"]) if with_paper else (lambda r: math.nan)
    return _Layout(
        ("mode", "force bin [N]", "paper", "ours, pooled [Wilson 95 % CI over trials]",
         "mean of seeds [t 95 % CI over seeds, cut to 0–100]", "n trials (seeds)", "Δ ours − paper [pp]"),
        ("mode", "force_bin"),
        lambda r: [str(r["mode"]), str(r["force_bin"]), _num(paper_of(r), ".2f"),
                   f"{r['ours']:.1f} [{r['ci_low']:.1f}, {r['ci_high']:.1f}]", _push_seeds(r),
                   f"{int(r['n_trials'])} ({int(r['n_seeds'])})", _num(r["ours"] - paper_of(r), "+.1f")],
        lambda r: (f"pooled {r['ours']:.1f} [{r['ci_low']:.1f}, {r['ci_high']:.1f}], seeds {_push_seeds(r)}, "
                   f"{int(r['n_trials'])} ({int(r['n_seeds'])})"
                   + (f", Δ {_num(r['ours'] - paper_of(r), '+.1f')}" if with_paper else "")))


def _push_md(df: pd.DataFrame, with_paper: bool, converged: pd.DataFrame | None = None,
             failed: dict | None = None) -> str:
    """Push success rows in %, 1 decimal; the paper column and Δ only where the paper has the number."""
    return _table_md(df, _push_layout(with_paper), converged, failed)


SIM2SIM = _Layout(
    ("mode", "scenario", "falls / trials (seeds)", "fall time [s], mean of falls", "tracking error [m/s], mean over seeds"),
    ("mode", "scenario"),
    lambda r: [str(r["mode"]), str(r["scenario"]), f"{int(r['falls'])} / {int(r['trials'])} ({int(r['n_seeds'])})",
               _num(r["fall_time_s"], ".2f"), _num(r["tracking_error"], "sig3")],
    lambda r: f"{int(r['falls'])} / {int(r['trials'])} ({int(r['n_seeds'])}), {_num(r['tracking_error'], 'sig3')} m/s")

PAYLOAD = _Layout(
    ("mode", "group", "Kp 0 kg", "Kp +5 kg", "Δ", "falls 0 kg / 5 kg (seeds)"), ("mode", "group"),
    lambda r: [str(r["mode"]), str(r["group"]), _num(r["kp_0kg"], "sig3"), _num(r["kp_5kg"], "sig3"),
               _num(r["kp_5kg"] - r["kp_0kg"], "+sig3"), f"{int(r['fell_0kg'])} / {int(r['fell_5kg'])} ({int(r['n_seeds'])})"],
    lambda r: (f"{_num(r['kp_0kg'], 'sig3')} → {_num(r['kp_5kg'], 'sig3')} (Δ {_num(r['kp_5kg'] - r['kp_0kg'], '+sig3')}), "
               f"falls {int(r['fell_0kg'])} / {int(r['fell_5kg'])} ({int(r['n_seeds'])})"))


def _failed_note(name: str, failed: dict[str, list[int]], converged: pd.DataFrame | None) -> list[str]:
    """The line above a seed-averaged table that averages in a failed training run: which, and where
    its cells without them are."""
    if not failed:
        return []
    who = "; ".join(f"{m} seed{'s' if len(s) > 1 else ''} {', '.join(map(str, s))}" for m, s in failed.items())
    where = ("the last column gives those modes over their converged seeds only" if converged is not None else
             f"their cells over the converged seeds need figures/tables/{AVERAGED_FROM.get(name, name)}.csv, "
             "which is missing")
    return [f"**Averages in a failed training run** ({who}; see Training health): {where}.", ""]


def _seed_section(name: str, tables: Path, failed: frozenset, layout: _Layout) -> list[str] | None:
    """A seed-averaged table as markdown lines, with the converged-seed column where a mode of it has
    a failed run; None where the table was not generated."""
    df = averaged(name, tables)
    if df is None:
        return None
    hit = failed_members(name, tables, failed)
    conv = averaged(name, tables, failed) if hit else None
    return _failed_note(name, hit, conv) + [_table_md(df, layout, conv, hit)]


def _policies_md(policy_root: Path, verdicts: dict) -> list[str]:
    from vs_paper.evaluate import WALK_TOLERANCE

    found = find_policies(policy_root, None)  # the paper's policies and any other under policy_root
    out = ["## Policies these numbers come from", ""]
    if not found:
        return out + [f"_no trained policy under {policy_root}_", ""]
    out += ["| policy | env steps | trained on | at commit | walking check (8 s at 0.5 m/s, DR off) | status |",
            "|---|---|---|---|---|---|"]
    flagged = 0
    for name, dirs in found.items():
        for d in dirs:
            s = policy_status(d)
            wc = s["walking_check"]
            wtxt = ("not run" if wc is None else
                    f"mean v_x {_num(wc['vx_mean'], 'sig3')} m/s, error {_num(wc['vel_error'], 'sig3')} m/s "
                    f"(≤ {WALK_TOLERANCE:g} to pass), "
                    f"{'fell' if wc.get('fell') else 'no fall'}: **{'pass' if wc.get('passes') else 'FAIL'}**")
            status = ("**under-trained**: " + "; ".join(s["reasons"])) if s["under_trained"] else "ok"
            v = verdicts.get((name, int(d.name.removeprefix("seed"))))
            if v is not None and v.failed:
                status += "; **training failed** (Training health)"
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
    return out + [""] + _health_md(verdicts)


def _health_md(verdicts: dict) -> list[str]:
    """The training-health table (:mod:`vs_paper.health`): every run's verdict with its numbers."""
    if not any(v.run is not None for v in verdicts.values()):
        return []  # no metrics.csv anywhere: nothing to judge
    cfg = health.HealthConfig()
    failed = [f"{n} seed {s}" for (n, s), v in verdicts.items() if v.failed]
    out = ["### Training health", "",
           f"From each run's metrics.csv (vs_paper/health.py), means over its last {cfg.window} iterations. A run "
           f"**failed** when its episodes are shorter than {cfg.min_length_ratio:g} × its sibling seeds' median "
           f"(they end in falls), its training velocity error is above {cfg.max_vel_error_ratio:g} × theirs, or "
           f"its action noise has grown back above {cfg.max_noise_regrowth:g} × its lowest {cfg.window}-iteration "
           "mean (PPO's entropy bonus pushes the noise up all the time; a policy that learns holds it down). "
           "The action std is the geometric mean over the policy's action dims, from the logged entropy. "
           + (f"Failed: {', '.join(failed)}. Every seed-averaged table below that averages a failed run in "
              "says so and gives the cells over the converged seeds in its last column; the claims are tested "
              "again without it." if failed else "No run failed."), "",
           "| policy | verdict | iterations | episode length [control steps] | velocity error [m/s] | "
           "action std: start → lowest → end | reward clipped to 0 | reasons |",
           "|---|---|---|---|---|---|---|---|"]
    for r in health.health_rows(verdicts):
        verdict = f"**{r['verdict']}**" if r["verdict"] == health.FAILED else r["verdict"]
        out.append(f"| {r['policy']} | {verdict} | {r['iterations']} | {r['episode length']} | "
                   f"{r['vel error [m/s]']} | {r['action std start → lowest → end']} | {r['reward clipped to 0']} | "
                   f"{r['reasons'] or '—'} |")
    return out + [""]


def _sim2sim_md(tables: Path, failed: frozenset = frozenset()) -> list[str]:
    """The sim2sim and payload tables, one row per mode and scenario (joint group), summed (falls) or
    averaged (the rest) over seeds."""
    out = ["## Sim-to-sim: exported policy in plain MuJoCo (paper §IV-E has no numbers)", ""]
    sim = _seed_section("sim2sim", tables, failed, SIM2SIM)
    if sim is None:
        return out + ["_not generated yet (notebook 05)_", ""]
    out += [_meta_line(tables, "sim2sim"), ""] + sim
    out += ["", "Mean commanded Kp [N·m/rad] per joint group, flat ground, 0 vs +5 kg on the trunk "
            "(after the first second), mean over seeds:", ""]
    pay = _seed_section("payload_stiffness", tables, failed, PAYLOAD)
    return out + (pay if pay is not None else ["_no variable-stiffness policy exported yet_"]) + [""]


def _band(x, unit: str) -> str:
    """A safe band's lower end, or "none" (no speed shown safe) for a missing one."""
    return "none" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:g} {unit}"


def _gate(policy_dir: Path, passes: bool) -> str:
    """What the policy's own slow_check.json (the gate of hardware_ready) says, beside the table's run."""
    from vs_paper.checkpoint import read_slow_check

    chk, why = read_slow_check(policy_dir)
    if chk is None:
        return "none" if "missing" in why else "stale (rerun scripts/walking_check.py)"
    word = "pass" if chk["passes"] else "FAIL"
    return word if chk["passes"] == passes else f"{word} (differs from this run)"


def _slow_md(tables: Path, policy_root: Path) -> list[str]:
    """The slow-command table (docs/model.md §10.8): falls per policy and kind of run, the slowest safe speed
    and turning rate, each family's sums, and each policy's gate record (slow_check.json)."""
    from vs_paper.evaluate import SLOW_KINDS

    out = ["## Slow commands: standing, slow walking and turning, joystick-like changes (ours, not the paper's)", ""]
    t = read_table("slow_commands", tables)
    if t is None:
        return out + ["_not generated yet (notebook 02)_", ""]
    r0 = t.iloc[0]
    out += [_meta_line(tables, "slow_commands"), "",
            f"Falls of the {int(r0['runs'])} runs of each policy, DR off, each as long as the line above says "
            "(`make paper`: 15 s in 6 segments of 2.5 s; docs/model.md §10.8): standing, "
            f"walking at 0.05–0.3 and 0.5 m/s in 8 directions ({int(r0['runs_walk'])}), turning in place at ±0.1 "
            f"and ±0.3 rad/s ({int(r0['runs_turn'])}), and the command changing from segment to segment "
            f"({int(r0['runs_change'])}: 0 → 0.1 → 0.2 → 0.3 → 0.1, 0.5 → 0 and 0 → 0.5 m/s, forward and "
            "sideways). Safe from: the slowest speed (turning rate) from which no faster run fell, the lower end of "
            "the export's command deadband. `hardware_ready` needs no fall (the policy's slow_check.json, last "
            "column).", "",
            "| policy | falls / runs | " + " | ".join(SLOW_KINDS) + " | safe from [m/s] | safe from [rad/s] | "
            "slow_check.json |", "|---" * (len(SLOW_KINDS) + 5) + "|"]
    for mode, g in t.groupby("mode", sort=False):
        for _, r in g.iterrows():
            cells = [f"{int(r[f'falls_{k}'])}/{int(r[f'runs_{k}'])}" for k in SLOW_KINDS]
            seed = f"seed{int(r['seed'])}"
            out.append(f"| {mode}/{seed} | {int(r['falls'])} / {int(r['runs'])} | {' | '.join(cells)} | "
                       f"{_band(r['safe_speed_mps'], 'm/s')} | {_band(r['safe_yaw_rate'], 'rad/s')} | "
                       f"{_gate(Path(policy_root) / mode / seed, bool(r['passes']))} |")
        cells = [f"{int(g[f'falls_{k}'].sum())}/{int(g[f'runs_{k}'].sum())}" for k in SLOW_KINDS]
        worst = [None if g[c].isna().any() else float(g[c].max()) for c in ("safe_speed_mps", "safe_yaw_rate")]
        out.append(f"| **{mode}, {len(g)} seed(s)** | **{int(g['falls'].sum())} / {int(g['runs'].sum())}** | "
                   f"{' | '.join(cells)} | {_band(worst[0], 'm/s')} | {_band(worst[1], 'rad/s')} | "
                   f"{int(g['passes'].sum())} of {len(g)} pass |")
    return out + ["", "A family's row sums its seeds' falls; its safe band is the one every seed meets.", ""]


def _tolerance_md(tables: Path, failed: frozenset = frozenset()) -> list[str]:
    """The cells within the paper's tolerances, counted here from the tables (:mod:`vs_paper.tolerances`),
    and again over the converged seeds where a table averages a failed run in."""
    from vs_paper import tolerances

    names = ("tracking", "cot", "push_success")
    dfs = {name: df for name in names if (df := read_table(name, tables)) is not None}
    out = ["## Within the paper's tolerances", "", tolerances.summary_md(tolerances.cells(dfs)), ""]
    hit = {m: s for name in dfs for m, s in failed_members(name, tables, failed).items()}
    if not hit:
        return out
    conv = {name: df for name in dfs if (df := averaged(name, tables, failed)) is not None}
    before = {(c.quantity, c.mode, c.key): c for c in tolerances.cells(dfs)}
    after = tolerances.cells(conv)
    who = "; ".join(f"{m} without seed{'s' if len(s) > 1 else ''} {', '.join(map(str, s))}" for m, s in hit.items())
    out += [f"Over the converged seeds only ({who}, whose training failed): **{sum(c.within for c in after)} of "
            f"{len(after)} compared cells are within**" + ("" if len(conv) == len(dfs) else
                                                        " (a table whose per-seed rows are missing left out)")
            + ". Cells whose verdict changes:", ""]
    fmt = {"tracking": ".4f", "cot": ".3f", "push": ".1f"}
    unit = {"tracking": " m/s", "cot": " m/s", "push": " N"}
    for c in after:
        b = before.get((c.quantity, c.mode, c.key))
        if b is not None and b.within != c.within:
            f = fmt[c.quantity]
            out.append(f"- {c.quantity} {c.mode} at {c.key}{unit[c.quantity]}: all seeds {b.ours:{f}} ({b.deviation:.2f} × the "
                       f"tolerance), converged seeds {c.ours:{f}} ({c.deviation:.2f} ×): "
                       f"{'now within' if c.within else 'now outside'}")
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


def _claims_md(tables: Path, failed: frozenset) -> list[str]:
    """The claims table; where a claim's modes include a failed training run, a last column tests it
    again over the converged seeds only (:func:`vs_paper.claims.evaluate_claims` with ``failed``)."""
    out = ["## The paper's claims, tested on our numbers", "",
           "PASS: every comparison the claim makes has its 95 % interval on the claimed side of 0; FAIL: some "
           "interval lies on the other side; inconclusive: neither (overlapping intervals, or too few units "
           "for an interval). Intervals are per comparison, without multiplicity correction; the column "
           "'weakest comparison' shows the one closest to contradicting the claim. With several seeds per "
           "mode the verdict is decided over seeds (a seed is one training run, the unit that repeats the "
           "paper's experiment); the column 'on these policies only' gives the trial- or heading-level test on "
           "these very policies, which leaves the variance between training runs out."]
    header = ["claim", "modes", "test", "n", "weakest comparison: estimate [95 % CI]", "verdict",
              "on these policies only"]
    failed_modes = {m for m, _ in failed}
    again = evaluate_claims(tables, failed) if failed else {}
    if again:
        who = ", ".join(f"{m} seed {s}" for m, s in sorted(failed))
        out[-1] += (f" The last column tests each claim that involves a failed training run ({who}) again without "
                    "it: verdict, weakest comparison.")
        header.append("converged seeds only")
    out += ["", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for k, r in evaluate_claims(tables).items():
        row = (f"| {paper.CLAIMS[k]} | {', '.join(r.modes)} | {r.test or '—'} | {r.n or '—'} | {r.weakest} | "
               f"**{r.verdict}** | {r.these_policies or '—'} |")
        if again:
            a = again[k]
            these = f"; on these policies only: {a.these_policies.split(' (')[0]}" if a.these_policies else ""
            row += (f" **{a.verdict}** ({a.weakest}; {a.n or '—'}{these}) |" if failed_modes & set(r.modes)
                    else " = all seeds |")
        out.append(row)
    return out


SECTIONS = (  # the seed-averaged tables of the report: name, title, how a row is drawn
    ("tracking", "Velocity tracking error [m/s] (P Fig. combined_speed_tracking)", SPEED),
    ("cot", "Cost of transport (P Fig. cot)", SPEED),
    ("push_success", "Push recovery success [%], narrow DR (P Table force_push_comparison)", _push_layout(True)),
    ("push_success_nodr", "Push recovery success [%], all randomization off (ours only: the paper reports only "
                          "the DR version, so no paper column or Δ)", _push_layout(False)),
)


def write_vs_paper(path: Path = FIGURES / "vs_paper.md", tables: Path = TABLES,
                   policy_root: Path = POLICY_ROOT) -> str:
    """Generate the paper-vs-ours report from the tables in ``tables`` and the policies under ``policy_root``.

    A training run that failed (:mod:`vs_paper.health`, judged from the policies' metrics.csv) is named in
    the policy section, and every seed-averaged table and claim that averages it in gives its numbers over
    the converged seeds beside the all-seed ones. The file is rewritten only if something other than its
    commit/date line changed. Returns the text on disk.
    """
    tables = Path(tables)
    verdicts = health.training_health(policy_root)
    failed = frozenset(k for k, v in verdicts.items() if v.failed)
    parts = ["# vs_paper: our numbers beside the paper's", "",
             f"Generated by notebooks/06_report.py. Commit {git_commit()}, device {device_string()}, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. Each table's own provenance line is in "
             "figures/tables/<name>.meta.json. How each number is measured: docs/model.md §10.", ""]
    parts += _policies_md(Path(policy_root), verdicts)
    parts += _tolerance_md(tables, failed)
    for name, title, layout in SECTIONS:
        parts += [f"## {title}", ""]
        lines = _seed_section(name, tables, failed, layout)
        if lines is None:
            parts += ["_not generated yet (its notebook has not run, or no policies exist)_", ""]
            continue
        if (line := _meta_line(tables, name)):
            parts += [line, ""]
        parts += lines + [""]
    parts += _slow_md(tables, Path(policy_root))
    parts += _sim2sim_md(tables, failed)
    parts += _claims_md(tables, failed)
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
