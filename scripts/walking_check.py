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

``--sweep 0.1,0.2,0.3,0.4,0.5`` runs neither check and writes nothing: the walking check's run at each of
those forward speeds, printed as mean v_x per speed, and "tracks from", the slowest swept speed from which
every faster one is tracked as the walking check asks (within 0.05 m/s, no fall). The slow check counts
falls only: a policy that stands still under a slow command passes it.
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


def _speeds(text: str) -> list[float]:
    try:
        speeds = sorted({float(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: want forward speeds in m/s, comma-separated, e.g. 0.1,0.3,0.5") from None
    if not speeds or speeds[0] <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: want forward speeds > 0 m/s, comma-separated")
    return speeds


def _sweep(dirs, speeds, load) -> None:
    """Print, per policy folder, the walking check's mean v_x at each of ``speeds`` [m/s] and where it tracks
    from (``load(d)``: ``(own settings, params, env_config, meta)``): the slowest speed from which every faster
    run passes as the walking check does."""
    from vs_paper import evaluate

    print("Forward-speed sweep (8 s each, DR off; mean v_x [m/s], fell; tracks from: the slowest speed from which "
          "every faster one is within 0.05 m/s without a fall)\n")
    print("| policy | " + " | ".join(f"{v:g}" for v in speeds) + " | tracks from [m/s] |")
    print("|---|" + "---|" * (len(speeds) + 1))
    for d in dirs:
        own, params, env_cfg, _ = load(d)
        runs = [evaluate.walking_check(own, params, speed=v, base_config=env_cfg) for v in speeds]
        tracks = [r["passes"] for r in runs]
        first = next((i for i in range(len(speeds)) if all(tracks[i:])), None)
        cells = ["fell" if r["fell"] else f"{r['vx_mean']:.2f}" for r in runs]
        print(f"| {d} | " + " | ".join(cells) + f" | {'—' if first is None else f'{speeds[first]:g}'} |", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="Exit status: 0 all pass, 1 at least one fails, 2 bad arguments.")
    p.add_argument("policy_dirs", nargs="+", type=Path, metavar="POLICY_DIR",
                   help="policy folders (params.npz, env_config.json, train_config.json, meta.json)")
    p.add_argument("--only", choices=CHECKS, default=None, help="run only this check (default: both)")
    p.add_argument("--sweep", type=_speeds, default=None, metavar="V1,V2,...",
                   help="instead of the checks: mean v_x at each forward speed [m/s], and where it tracks from "
                        "(writes nothing)")
    a = p.parse_args(argv)
    if a.sweep is not None and a.only is not None:
        p.error("--sweep runs neither check: give it without --only")
    checks = CHECKS if a.only is None else (a.only,)
    from vs_paper import checkpoint, evaluate

    not_policies = [str(d) for d in a.policy_dirs if not all((d / n).is_file() for n in checkpoint.POLICY_FILES)]
    if not_policies:
        p.error(f"not policy folders (each needs {', '.join(checkpoint.POLICY_FILES)}): {', '.join(not_policies)}")

    def load(d):
        try:
            params, env_cfg, _, meta = checkpoint.load_policy(d)
            return checkpoint.read_settings(d), params, env_cfg, meta
        except ValueError as e:
            p.error(str(e))

    if a.sweep is not None:
        _sweep(a.policy_dirs, a.sweep, load)
        return 0
    rows = {c: [] for c in checks}
    for d in a.policy_dirs:
        own, params, env_cfg, meta = load(d)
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
