"""Walking check of trained policies: 8 s at 0.5 m/s forward, DR off; a policy passes when
|mean v_x - 0.5| <= 0.05 m/s and it does not fall.

Each result is written to the policy folder's walking_check.json, with the sha256 of the params.npz and
env_config.json it checked (the export marks a policy hardware-ready only with a passing check of the
files it exports), and printed as a table. Exits 1 if any policy fails, 2 on bad arguments.

    python scripts/walking_check.py data/policies/*/seed0
"""
import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="Exit status: 0 all pass, 1 at least one fails, 2 bad arguments.")
    p.add_argument("policy_dirs", nargs="+", type=Path, metavar="POLICY_DIR",
                   help="policy folders (params.npz, env_config.json, train_config.json, meta.json)")
    a = p.parse_args(argv)
    from vs_paper import checkpoint, evaluate, provenance

    not_policies = [str(d) for d in a.policy_dirs if not all((d / n).is_file() for n in checkpoint.POLICY_FILES)]
    if not_policies:
        p.error(f"not policy folders (each needs {', '.join(checkpoint.POLICY_FILES)}): {', '.join(not_policies)}")
    rows = []
    for d in a.policy_dirs:
        try:
            params, env_cfg, _, meta = checkpoint.load_policy(d)
        except ValueError as e:
            p.error(str(e))
        chk = checkpoint.write_walking_check(d, evaluate.walking_check(meta["mode"], params, base_config=env_cfg))
        rows.append((d, meta, chk))
    print("| policy | env steps | device | commit | mean v_x [m/s] | error [m/s] | fell | passes |")
    print("|---|---|---|---|---|---|---|---|")
    for d, meta, c in rows:
        commit = provenance.short_commit(meta.get("commit", "?"))  # a GPU job records the full SHA
        print(f"| {d.parent.name}/{d.name} | {meta['env_steps'] / 1e6:.1f} M | {meta.get('device', '?')} | {commit} | "
              f"{c['vx_mean']:.3f} | {c['vel_error']:.3f} | {c['fell']} | {'yes' if c['passes'] else 'NO'} |")
    failed = [f"{d.parent.name}/{d.name}" for d, _, c in rows if not c["passes"]]
    if failed:
        print(f"FAIL: {len(failed)} of {len(rows)} do not walk: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
