"""Sample efficiency of committed training runs: the walking check and the tracking test of policy
snapshots, against the env steps each had, beside the targets (2 × the paper's tracking error + 0.01 m/s).

    python benchmarks/sample_efficiency.py data/policies/PLS/seed0 d368fbf:data/policies/PLS/seed0 \\
        1c087c5:data/training/PLS/seed1 b5abd03:data/training/PLS/seed1

A ``REV:DIR`` argument reads the policy folder as committed at git revision REV (its ``params.npz``,
configs and ``meta.json``; ``git show``, so this needs the repository's history), so snapshots that later
commits replaced can be checked again. Every snapshot is evaluated on this machine with the protocols
of ``vs_paper.evaluate`` (DR off, deterministic): the walking check (8 s at 0.5 m/s forward, passes at
|mean v_x − 0.5| ≤ 0.05 m/s without a fall) and the heading test (8 headings × 8 s at 0.5 / 0.8 / 1.0 m/s,
error = |c − mean ‖v‖|, mean over headings). Prints one markdown table, sorted by policy then env steps.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from vs_paper.paper import SPEEDS, TRACKING_ERROR

def targets(mode: str) -> tuple[float, ...]:
    """[m/s] per speed of SPEEDS: 2 × the paper's tracking error of ``mode`` + 0.01 (the issue's bar)."""
    if mode not in TRACKING_ERROR:
        raise SystemExit(f"{mode}: the paper reports no tracking error for it (modes: {', '.join(TRACKING_ERROR)})")
    return tuple(2 * e + 0.01 for e in TRACKING_ERROR[mode])


def materialize(spec: str, tmp: Path) -> tuple[Path, str]:
    """``(folder, revision)`` of a policy argument: a folder as it is (revision "working tree"), or
    ``REV:DIR`` written out of git into ``tmp``; a missing folder or file is an error that says which."""
    from vs_paper.checkpoint import POLICY_FILES

    if ":" not in spec:
        if not Path(spec).is_dir():
            raise SystemExit(f"{spec}: no such policy folder (or write REV:DIR for one as committed at REV)")
        return Path(spec), "working tree"
    rev, _, d = spec.partition(":")
    out = tmp / f"{rev}_{d.strip('/').replace('/', '_')}"
    out.mkdir(parents=True)
    for name in POLICY_FILES:
        r = subprocess.run(["git", "show", f"{rev}:{d.rstrip('/')}/{name}"], capture_output=True)
        if r.returncode:
            raise SystemExit(f"{spec}: git show {rev}:{d.rstrip('/')}/{name} failed: "
                             f"{r.stderr.decode().strip() or 'exit ' + str(r.returncode)}")
        (out / name).write_bytes(r.stdout)
    return out, rev


def evaluate_snapshot(folder: Path) -> dict:
    """Walking check and tracking errors of one policy folder (CPU or whatever JAX runs on)."""
    from vs_paper import evaluate
    from vs_paper.checkpoint import load_policy, read_settings

    params, env_cfg, _, meta = load_policy(folder)
    chk = evaluate.walking_check(read_settings(folder), params, base_config=env_cfg)
    tr = evaluate.tracking(meta["mode"], params, SPEEDS, base_config=env_cfg)
    return {"meta": meta, "walk_error": chk["vel_error"], "walks": chk["passes"],
            "tracking": [r["tracking_error"] for r in tr], "falls": sum(r["falls"] for r in tr)}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("policies", nargs="+", help="policy folders, or REV:DIR for one as committed at git revision REV")
    a = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for spec in a.policies:
            folder, rev = materialize(spec, Path(tmp))
            r = evaluate_snapshot(folder)
            name = spec.partition(":")[2] if ":" in spec else spec
            rows.append((Path(name).parent.name, Path(name).name, r["meta"]["env_steps"], rev, r))
            print(f"{spec}: {r['meta']['env_steps'] / 1e6:.1f} M env steps, walking error {r['walk_error']:.3f}, "
                  f"tracking {' / '.join(f'{e:.4f}' for e in r['tracking'])}", file=sys.stderr, flush=True)
    import jax

    print(f"device: {jax.devices()[0].platform}; jax {jax.__version__}; tracking at "
          f"{' / '.join(map(str, SPEEDS))} m/s, 8 headings × 8 s, DR off; target = 2 × paper + 0.01 m/s")
    print("| policy | seed | env steps | from | walking error [m/s] | walks | tracking error 0.5 / 0.8 / 1.0 [m/s] "
          "| target | falls | all three within target |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for mode, seed, steps, rev, r in sorted(rows, key=lambda x: (x[0], x[1], x[2])):
        t = targets(r["meta"]["mode"])
        ok = all(e <= b for e, b in zip(r["tracking"], t)) and r["falls"] == 0
        print(f"| {mode} | {seed} | {steps / 1e6:.1f} M | {rev} | {r['walk_error']:.3f} | {'yes' if r['walks'] else 'NO'} | "
              f"{' / '.join(f'{e:.4f}' for e in r['tracking'])} | {' / '.join(f'{b:.4f}' for b in t)} | "
              f"{r['falls']} | {'yes' if ok else 'no'} |")


if __name__ == "__main__":
    main()
