"""The checks a policy needs before a robot (docs/model.md §10.5, §10.8), run on trained policies:

* walking: 8 s at 0.5 m/s forward, DR off; passes when |mean v_x - 0.5| <= 0.05 m/s and it does not fall;
* slow: the slow-command protocol (standing, slow walking at 0.05-0.5 m/s in 8 directions, turning in place,
  joystick-like changes, 15 s each, DR off); passes when no run falls. Its slowest safe speed and turning
  rate become the command deadband of the export.

Each result is written to the policy folder's walking_check.json / slow_check.json, with the sha256 of the
params.npz and env_config.json it checked (the export marks a policy hardware-ready only with passing
checks of the files it exports), and printed as a table. Exits 1 if any policy fails a check, 2 on bad
arguments.

    python scripts/walking_check.py data/policies/*/seed0
    python scripts/walking_check.py --only slow data/policies/*/seed*
"""
import argparse
import sys
from pathlib import Path

CHECKS = ("walking", "slow")


def _walking_table(rows) -> list[str]:
    from vs_paper import provenance

    out = ["| policy | env steps | device | commit | mean v_x [m/s] | error [m/s] | fell | passes |",
           "|---|---|---|---|---|---|---|---|"]
    for d, meta, c in rows:
        commit = provenance.short_commit(meta.get("commit", "?"))  # a GPU job records the full SHA
        out.append(f"| {d.parent.name}/{d.name} | {meta['env_steps'] / 1e6:.1f} M | {meta.get('device', '?')} | {commit} | "
                   f"{c['vx_mean']:.3f} | {c['vel_error']:.3f} | {c['fell']} | {'yes' if c['passes'] else 'NO'} |")
    return out


def _slow_table(rows) -> list[str]:
    out = ["| policy | falls / runs | stand | walk | turn | change | safe from [m/s] | safe from [rad/s] | passes |",
           "|---|---|---|---|---|---|---|---|---|"]
    for d, _, c in rows:
        f, n = c["falls_by_kind"], c["runs_by_kind"]
        band = ["—" if c[k] is None else f"{c[k]:g}" for k in ("safe_speed_mps", "safe_yaw_rate")]
        out.append(f"| {d.parent.name}/{d.name} | {c['falls']} / {c['runs']} | "
                   + " | ".join(f"{f[k]}/{n[k]}" for k in ("stand", "walk", "turn", "change"))
                   + f" | {band[0]} | {band[1]} | {'yes' if c['passes'] else 'NO'} |")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="Exit status: 0 all pass, 1 at least one fails, 2 bad arguments.")
    p.add_argument("policy_dirs", nargs="+", type=Path, metavar="POLICY_DIR",
                   help="policy folders (params.npz, env_config.json, train_config.json, meta.json)")
    p.add_argument("--only", choices=CHECKS, default=None, help="run only this check (default: both)")
    a = p.parse_args(argv)
    checks = CHECKS if a.only is None else (a.only,)
    from vs_paper import checkpoint, evaluate

    not_policies = [str(d) for d in a.policy_dirs if not all((d / n).is_file() for n in checkpoint.POLICY_FILES)]
    if not_policies:
        p.error(f"not policy folders (each needs {', '.join(checkpoint.POLICY_FILES)}): {', '.join(not_policies)}")
    rows = {c: [] for c in checks}
    for d in a.policy_dirs:
        try:
            params, env_cfg, _, meta = checkpoint.load_policy(d)
            own = checkpoint.read_settings(d)
        except ValueError as e:
            p.error(str(e))
        if "walking" in rows:
            chk = checkpoint.write_walking_check(d, evaluate.walking_check(own, params, base_config=env_cfg))
            rows["walking"].append((d, meta, chk))
        if "slow" in rows:
            chk = checkpoint.write_slow_check(d, evaluate.slow_check(own, params, base_config=env_cfg))
            rows["slow"].append((d, meta, chk))
    tables = {"walking": ("Walking check (8 s at 0.5 m/s forward, DR off)", _walking_table),
              "slow": ("Slow-command check (falls per kind of run, DR off; safe from: the slowest speed and turning "
                       "rate from which no faster run fell)", _slow_table)}
    failed = []
    for c in checks:
        title, table = tables[c]
        print("\n".join([title, "", *table(rows[c]), ""]))
        failed += [f"{d.parent.name}/{d.name} ({c})" for d, _, chk in rows[c] if not chk["passes"]]
    if failed:
        print(f"FAIL: {len(failed)} check(s) of {len(a.policy_dirs)} policies failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
