"""Walking check of committed policies (8 s at 0.5 m/s forward, DR off: |mean v_x − 0.5| ≤ 0.05 m/s and
no fall), written to each policy folder's walking_check.json and printed as a table.

    python scripts/walking_check.py data/policies/*/seed0
"""
import json
import sys
from pathlib import Path

from vs_paper import evaluate, report
from vs_paper.checkpoint import load_policy

rows = []
for d in map(Path, sys.argv[1:]):
    params, env_cfg, _, meta = load_policy(d)
    chk = evaluate.walking_check(meta["mode"], params, base_config=env_cfg)
    (d / "walking_check.json").write_text(json.dumps(chk, indent=2, sort_keys=True) + "\n")
    rows.append((d, meta, chk))
print("| policy | env steps | device | commit | mean v_x [m/s] | error [m/s] | fell | passes |")
print("|---|---|---|---|---|---|---|---|")
for d, meta, c in rows:
    commit = report.short_commit(meta["commit"])  # a GPU job records the full SHA
    print(f"| {d.parent.name}/{d.name} | {meta['env_steps'] / 1e6:.1f} M | {meta['device']} | {commit} | "
          f"{c['vx_mean']:.3f} | {c['vel_error']:.3f} | {c['fell']} | {'yes' if c['passes'] else 'NO'} |")
