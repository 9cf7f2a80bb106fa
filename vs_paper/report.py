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
from pathlib import Path

import pandas as pd

from vs_paper import paper
from vs_paper.claims import evaluate_claims
from vs_paper.outputs import FIGURES, POLICY_ROOT, TABLES, keep_notebook_if_same, write_if_changed
from vs_paper.policies import MIN_ENV_STEPS, find_policies, policy_status
from vs_paper.provenance import device_string, git_commit
from vs_paper.tables import read_table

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

    found = find_policies(policy_root, None)  # the paper's policies and any other under policy_root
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
    s = read_table("sim2sim", tables)
    if s is None:
        return out + ["_not generated yet (notebook 05)_", ""]
    s = s if "seed" in s else s.assign(seed=0)
    out += [_meta_line(tables, "sim2sim"), "",
            "| mode | scenario | falls / trials (seeds) | fall time [s], mean of falls | tracking error [m/s], mean over seeds |",
            "|---|---|---|---|---|"]
    for (mode, sc), g in s.groupby(["mode", "scenario"], sort=False):
        ft = g["fall_time_s"].dropna()
        out.append(f"| {mode} | {sc} | {int(g['falls'].sum())} / {int(g['trials'].sum())} ({g['seed'].nunique()}) | "
                   f"{_num(float(ft.mean()) if len(ft) else math.nan, '.2f')} | "
                   f"{_num(float(g['tracking_error'].mean()), 'sig3')} |")
    p = read_table("payload_stiffness", tables)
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


def _tolerance_md(tables: Path) -> list[str]:
    """The cells within the paper's tolerances, counted here from the tables (:mod:`vs_paper.tolerances`)."""
    from vs_paper import tolerances

    dfs = {name: df for name in ("tracking", "cot", "push_success") if (df := read_table(name, tables)) is not None}
    return ["## Within the paper's tolerances", "", tolerances.summary_md(tolerances.cells(dfs)), ""]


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
    parts += _tolerance_md(tables)
    for name, title, kind in (
        ("tracking", "Velocity tracking error [m/s] (P Fig. combined_speed_tracking)", "speed"),
        ("cot", "Cost of transport (P Fig. cot)", "speed"),
        ("push_success", "Push recovery success [%], narrow DR (P Table force_push_comparison)", "push"),
        ("push_success_nodr", "Push recovery success [%], all randomization off (ours only: the paper reports "
                              "only the DR version, so no paper column or Δ)", "push_nodr"),
    ):
        df = read_table(name, tables)
        parts += [f"## {title}", ""]
        if df is None:
            parts += ["_not generated yet (its notebook has not run, or no policies exist)_", ""]
            continue
        if (line := _meta_line(tables, name)):
            parts += [line, ""]
        parts += [_speed_md(df) if kind == "speed" else _push_md(df, with_paper=(kind == "push")), ""]
    parts += _slow_md(tables, Path(policy_root))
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
