#!/usr/bin/env bash
# Unpack what `scripts/gpu.sh collect` or `continue-collect` brought back (policy tarballs: <name>/seed<N>/
# or <arm>/<name>/seed<N>/) into data/policies/, print each policy's iterations and last training metrics. Usage: bash scripts/unpack_gpu.sh <files_at folder> [dest]
# (dest: data/policies, or data/training for runs still short of the budget)
set -euo pipefail
src=$(cd "${1:?folder with the collected .tgz files}" && pwd)
dest=${2:-data/policies}
cd "$(dirname "$0")/.."
mkdir -p "$dest"
for t in "$src"/*.tgz; do
  [ -e "$t" ] || continue
  # each policy folder (the path up to its seed<N>) is replaced whole; its siblings stay
  for top in $(tar tzf "$t" | awk -F/ '{for (i = 1; i <= NF; i++) if ($i ~ /^seed[0-9]+$/) {
                 p = $1; for (j = 2; j <= i; j++) p = p "/" $j; print p; break }}' | sort -u); do
    rm -rf "${dest:?}/$top"
  done
  tar xzf "$t" -C "$dest"
done
[ -f "$src/train.log" ] && mkdir -p out && cp "$src/train.log" out/gpu_train.log
DEST="$dest" python3 - <<'P'
import csv, json, os, pathlib
for m in sorted(pathlib.Path(os.environ["DEST"]).glob("**/seed*/meta.json")):
    meta = json.loads(m.read_text())
    rows = list(csv.DictReader(open(m.parent / "metrics.csv")))
    r = rows[-1] if rows else {}
    print(f"{m.parent}: {meta['iterations']} it, {meta['env_steps']/1e6:.1f} M steps, {meta['device']}, "
          f"commit {meta['commit']}, vel_error {float(r.get('vel_error', 'nan')):.3f}, "
          f"ep_len {float(r.get('episode_length', 'nan')):.0f}, {float(r.get('steps_per_s', 'nan'))/1e3:.0f} k steps/s")
P
