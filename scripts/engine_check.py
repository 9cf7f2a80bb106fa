"""Are two evaluations of the same policies statistically the same? For a change that moves results off
their bits (another physics engine, another batching): the new tables against the old ones.

    python scripts/engine_check.py --rev HEAD figures/tables     # old = the tables as committed at HEAD
    python scripts/engine_check.py OLD_TABLES_DIR NEW_TABLES_DIR

Passes when, for every mode,
* each cumulative push bin's success (``push_success.csv`` with the narrow DR, ``push_success_nodr.csv``
  with DR off; pooled over seeds) lies in the old value's Wilson 95 % interval, and
* tracking error and cost of transport (``tracking.csv``, ``cot.csv``; mean over seeds) at each speed lie
  in the old Student-t 95 % interval over seeds.
It also prints, where both sides have the per-trial tables (``*_trials.csv``) for the same draws (the
same forces and directions), the share of trials whose outcome is the same. Exit status 1 if a check
fails, 2 if a table is missing or the two sides do not cover the same modes, bins or speeds.

    python scripts/engine_check.py --verdict [--rev HEAD]   # what `make paper` prints at its end

compares every file ``make paper`` writes (the tracked files under figures/ and data/export/) with its
committed version and prints one line, "N files bitwise, M statistically equal (engine_check), K
different": a changed file is statistically equal when the evaluation tables it is made from changed
and pass the check above (:data:`JUDGED_BY`), different otherwise (a changed file no statistic covers,
a missing or new file); the files that are not bitwise are listed before that line. Exit status 1 if
K > 0. No verdict (exit 0) where data/policies differs from the revision (other policies: TRAIN=1).
"""
from __future__ import annotations

import argparse
import io
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

PUSH = ("push_success", "push_success_nodr")
SPEED = ("tracking", "cot")
#: the folders whose tracked files ``make paper`` rewrites (compared by --verdict)
OUTPUTS = ("figures", "data/export")
#: the evaluation's tables behind each group of files: those engine_check judges, and those the
#: evaluation writes (the others are computed from these)
GROUPS = {"push": (PUSH, tuple(f"figures/tables/{t}{s}.csv" for t in PUSH for s in ("", "_trials"))),
          "speed": (SPEED, tuple(f"figures/tables/{t}.csv" for t in ("tracking", "tracking_raw", "tracking_headings",
                                                                      "cot")))}
#: a file of OUTPUTS (regex on its path) -> its groups. A changed file is statistically equal when its
#: groups' evaluation tables changed (one is enough) and engine_check passes them all; any other changed
#: file is different (a figure that changed while its numbers did not, a table no statistic covers)
JUDGED_BY = (
    (r"figures/tables/push_(success(_nodr)?(_trials)?|boundary)\.(csv|meta\.json)", ("push",)),
    (r"figures/push_boundary_polar\.(png|pdf)", ("push",)),
    (r"figures/notebooks/03_push\.ipynb", ("push",)),
    (r"figures/tables/(tracking|tracking_raw|tracking_headings|cot)\.(csv|meta\.json)", ("speed",)),
    (r"figures/(tracking_error|cot)\.(png|pdf)", ("speed",)),
    (r"figures/notebooks/0[24]_[a-z_]+\.ipynb", ("speed",)),
    (r"figures/vs_paper\.md|figures/notebooks/06_report\.ipynb", ("push", "speed")),
)


def _reader(old: str | None, rev: str | None, new: Path):
    """``read(name, side) -> DataFrame`` of ``<name>.csv`` on the old or new side (``None`` if absent)."""
    def read(name: str, side: str):
        if side == "new":
            p = new / f"{name}.csv"
            return pd.read_csv(p) if p.is_file() else None
        if rev is not None:
            path = (new / f"{name}.csv").resolve().relative_to(_repo_root())
            r = subprocess.run(["git", "show", f"{rev}:{path.as_posix()}"], capture_output=True, text=True,
                               cwd=_repo_root())
            return pd.read_csv(io.StringIO(r.stdout)) if r.returncode == 0 else None
        p = Path(old) / f"{name}.csv"
        return pd.read_csv(p) if p.is_file() else None
    return read


def _fail(msg: str):
    print(f"engine_check: {msg}", file=sys.stderr)
    raise SystemExit(2)


def _repo_root() -> Path:
    out = subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True)
    return Path(out.stdout.strip())


def _rows(old: pd.DataFrame, new: pd.DataFrame, keys: list[str], value: str, new_value: str, lo: str, hi: str,
          table: str) -> list[dict]:
    m = old.merge(new, on=keys, how="outer", suffixes=("_old", "_new"), indicator=True)
    if (m["_merge"] != "both").any():
        _fail(f"{table}: the two sides differ in their rows ({keys}):\n"
              f"{m.loc[m['_merge'] != 'both', keys + ['_merge']].to_string(index=False)}")
    out = []
    for _, r in m.iterrows():
        v_new, a, b = r[f"{new_value}_new"], r[f"{lo}_old"], r[f"{hi}_old"]
        ok = bool(np.isfinite(v_new) and a - 1e-9 <= v_new <= b + 1e-9) if np.isfinite(a) and np.isfinite(b) else None
        out.append({"table": table, **{k: r[k] for k in keys}, "old": r[f"{value}_old"], "new": v_new,
                    "interval": (a, b), "ok": ok})
    return out


def check(read) -> tuple[list[dict], list[str]]:
    """All comparisons (dicts with table, keys, old, new, interval, ok) and the per-trial agreement lines."""
    rows, notes = [], []
    for name in PUSH + SPEED:
        old, new = read(name, "old"), read(name, "new")
        if old is None or new is None:
            _fail(f"{name}.csv missing on the {'old' if old is None else 'new'} side")
        if name in PUSH:
            rows += _rows(old, new, ["mode", "force_bin"], "ours", "ours", "ci_low", "ci_high", name)
        else:
            new = new.assign(speed_mps=new["speed_mps"].round(3))
            old = old.assign(speed_mps=old["speed_mps"].round(3))
            rows += _rows(old, new, ["mode", "speed_mps"], "ours_mean", "ours_mean", "ours_ci_low", "ours_ci_high", name)
    for name in PUSH:
        old, new = read(name + "_trials", "old"), read(name + "_trials", "new")
        if old is None or new is None or len(old) != len(new):
            notes.append(f"{name}_trials: not on both sides with the same trials; no per-trial comparison")
            continue
        same_draws = np.allclose(old["force"], new["force"], atol=0.01) and (old["mode"].values == new["mode"].values).all()
        if not same_draws:
            notes.append(f"{name}_trials: the draws differ; no per-trial comparison")
            continue
        agree = old["success"].astype(bool).values == new["success"].astype(bool).values
        per_mode = pd.Series(agree).groupby(old["mode"].values).mean()
        notes.append(f"{name}_trials: {agree.mean():.2%} of {len(agree)} trials have the same outcome "
                     f"(by mode: {', '.join(f'{k} {v:.2%}' for k, v in per_mode.items())})")
    return rows, notes


def _git(*args: str) -> list[str]:
    out = subprocess.run(["git", *args], capture_output=True, text=True, cwd=_repo_root(), check=True).stdout
    return [line for line in out.splitlines() if line]


def verdict(rev: str = "HEAD") -> dict:
    """The files ``make paper`` writes against ``rev``: ``{"bitwise": [...], "statistical": [...],
    "different": [...], "why": {table_or_file: reason}}`` (paths from the repository root)."""
    committed = set(_git("ls-tree", "-r", "--name-only", rev, "--", *OUTPUTS))
    changed = set(_git("diff", "--name-only", rev, "--", *OUTPUTS))
    new = set(_git("ls-files", "--others", "--exclude-standard", "--", *OUTPUTS))
    why = {}
    try:
        rows, _ = check(_reader(None, rev, _repo_root() / "figures" / "tables"))
        failed = {r["table"] for r in rows if r["ok"] is False}
        why.update({t: "outside the old 95 % intervals" for t in failed})
    except SystemExit:  # a table missing on one side: no statistic for any of them
        failed = set(PUSH + SPEED)
        why.update({t: "missing on one side" for t in failed})
    out = {"bitwise": sorted(committed - changed), "statistical": [], "different": [], "why": why}
    for path in sorted(changed | new):
        groups = next((g for pattern, g in JUDGED_BY if re.fullmatch(pattern, path)), ())
        ok = (path in committed and (_repo_root() / path).is_file() and bool(groups)
              and any(set(GROUPS[g][1]) & changed for g in groups)
              and not any(set(GROUPS[g][0]) & failed for g in groups))
        out["statistical" if ok else "different"].append(path)
    return out


def print_verdict(v: dict) -> int:
    for path in v["statistical"]:
        print(f"statistically equal: {path}")
    for path in v["different"]:
        print(f"different: {path}")
    for table, reason in sorted(v["why"].items()):
        print(f"engine_check: {table}.csv {reason}")
    print(f"{len(v['bitwise'])} files bitwise, {len(v['statistical'])} statistically equal (engine_check), "
          f"{len(v['different'])} different")
    return 1 if v["different"] else 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("old", nargs="?", help="folder of the old tables (or use --rev)")
    p.add_argument("new", nargs="?", help="folder of the new tables, e.g. figures/tables")
    p.add_argument("--rev", help="read the old tables from git at this revision, at the new folder's path")
    p.add_argument("--verdict", action="store_true",
                   help="every file make paper writes against --rev (default HEAD): one line, bitwise / statistically "
                        "equal / different")
    a = p.parse_args(argv)
    if a.verdict:
        if a.old or a.new:
            _fail("--verdict takes no folders (it compares figures/ and data/export/ with --rev)")
        rev = a.rev or "HEAD"
        try:
            retrained = _git("diff", "--name-only", rev, "--", "data/policies") + _git(
                "ls-files", "--others", "--exclude-standard", "--", "data/policies")
            v = None if retrained else verdict(rev)
        except (OSError, subprocess.CalledProcessError) as e:  # a copy without .git (or without git)
            print(f"engine_check: no verdict, git cannot compare with {rev} here ({e})")
            return 0
        if v is None:  # other policies (TRAIN=1): their results are not the committed ones' to compare
            print(f"engine_check: no verdict, data/policies differs from {rev} ({len(retrained)} files)")
            return 0
        return print_verdict(v)
    if a.rev is not None and a.new is None:  # `--rev REV NEW`: argparse fills the first positional
        a.old, a.new = None, a.old
    if a.new is None:
        _fail("give the new tables' folder")
    if (a.old is None) == (a.rev is None):
        _fail("give OLD_TABLES_DIR or --rev REV (not both)")
    new = Path(a.new)
    if not new.is_dir():
        _fail(f"{new}: no such folder")
    rows, notes = check(_reader(a.old, a.rev, new))
    print("| table | mode | bin / speed | old | new | old 95 % interval | within |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        key = r.get("force_bin", r.get("speed_mps"))
        lo, hi = r["interval"]
        mark = {True: "yes", False: "**NO**", None: "— (no interval)"}[r["ok"]]
        print(f"| {r['table']} | {r['mode']} | {key} | {r['old']:.4g} | {r['new']:.4g} | [{lo:.4g}, {hi:.4g}] | {mark} |")
    for n in notes:
        print(n)
    bad = [r for r in rows if r["ok"] is False]
    where = [f"{r['table']} {r['mode']} {r.get('force_bin', r.get('speed_mps'))}" for r in bad]
    print(f"\n{len(rows) - len(bad)} of {len(rows)} values within the old interval"
          + (f"; outside: {', '.join(where)}" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
