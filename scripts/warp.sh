#!/usr/bin/env bash
# MuJoCo Warp on the borrowed GPU machine (issue 47; docs/gpu.md "MuJoCo Warp"). warp-lang's wheel (149 MB)
# is more than one device call carries (64 MiB), so it travels in pieces, one folder each, one carried per
# call to a machine that is still held (it keeps /root between calls made within its idle time):
#
#   bash scripts/warp.sh split                  # here (gpu_wheels.sh WARP=1 runs it): each wheel of
#                                               # .whl_warp/full/ cut into .whl_warp/p1/, p2/, ... (PIECE
#                                               # each), a sha256 MANIFEST in every piece folder
#   bash scripts/warp.sh piece                  # there, carrying ".whl" ".whl_warp/pK": keeps the piece in
#                                               # $PARTS; after the last one verifies, joins, installs
#   bash scripts/warp.sh check                  # there: warp on the card, one env step under physics_impl=warp
#   COMMIT=<sha> bash scripts/warp.sh run       # there: check, benchmarks/warp_check.py, then the 4- and
#                                               # 7-policy training throughput under jax and warp, into $OUT
#   COMMIT=<sha> bash scripts/warp.sh physics   # there: check and warp_check alone (NOTE= what shares the card)
#   COMMIT=<sha> bash scripts/warp.sh throughput  # there: check and the throughput table alone (a card of its own)
#
# Env: PIECE (split: a size as split -b takes it, default 36M), PARTS (default /root/vs_warp_parts), SITE
# (gpu.sh's, /root/vs_site), RUN (/root/vs_run: the compilation cache). run: T_CHECK, T_BENCH [s], BENCH_IT (iterations a throughput row), PROGRAMS (policies a program, default "4 7"), CHECK_ENVS, CHECK_STEPS, POLICY (the
# closed-loop policy of warp_check, default data/policies/PLS/seed0 where shipped).
set -uo pipefail
cmd=${1:?split, piece, install, check, physics, throughput or run}
PARTS=${PARTS:-/root/vs_warp_parts}
S=${SITE:-/root/vs_site}
RUN=${RUN:-/root/vs_run}
# why 580: PyPI's warp-lang 1.18 is built with CUDA 13.4, which needs an R580 driver (Warp's install guide)
DRIVER_MIN=580

manifest_wheels() { sed -n 's/^# wheel \([^ ]*\) \([0-9]*\) pieces$/\1 \2/p' "$1"; }

split_wheels() {  # here: .whl_warp/full/*.whl -> .whl_warp/p<k>/<wheel>.part<k> and MANIFEST in each
  local src=.whl_warp/full dest=.whl_warp size=${PIECE:-36M} w name n k
  ls $src/*.whl > /dev/null 2>&1 || { echo "no wheel in $src (run WARP=1 bash scripts/gpu_wheels.sh)" >&2; return 1; }
  rm -rf $dest/p[0-9]* && : > $dest/MANIFEST
  for w in $src/*.whl; do
    name=$(basename "$w")
    split -b $size -d -a 2 "$w" "$dest/$name.part"
    n=$(ls $dest/$name.part* | wc -l)
    echo "# wheel $name $n pieces" >> $dest/MANIFEST
    (cd $src && sha256sum "$name") >> $dest/MANIFEST
    k=0
    for p in $(ls $dest/$name.part* | sort); do  # part00, part01, ... -> p1, p2, ...
      k=$((k + 1)); mkdir -p $dest/p$k
      mv "$p" "$dest/p$k/$name.part$k"
      (cd $dest/p$k && sha256sum "$name.part$k") >> $dest/MANIFEST
    done
  done
  for d in $dest/p[0-9]*; do cp $dest/MANIFEST $d/; done
  du -sh $dest/p[0-9]* && cat $dest/MANIFEST
}

driver() {  # the card and its driver; a driver older than DRIVER_MIN cannot run PyPI's warp-lang on CUDA
  local v major
  v=$(nvidia-smi --query-gpu=name,driver_version --format=csv,noheader 2>/dev/null | head -1)
  echo "card, driver: ${v:-none (no nvidia-smi)}"
  major=${v##*, }; major=${major%%.*}
  if [[ "$major" =~ ^[0-9]+$ ]] && [ "$major" -lt $DRIVER_MIN ]; then
    echo "WARNING: driver ${v##*, } is older than R$DRIVER_MIN: PyPI's warp-lang (CUDA 13.4) will not run on this GPU" >&2
  fi
  return 0
}

install_wheels() {  # $PARTS holds every piece: verify, join, verify, install into $S beside gpu.sh's wheels
  local name n k
  (cd $PARTS && grep -v '^#' MANIFEST | grep '\.part[0-9]*$' | sha256sum -c --quiet) || { echo "a piece is corrupt" >&2; return 1; }
  while read -r name n; do
    rm -f $PARTS/$name
    for k in $(seq 1 $n); do cat $PARTS/$name.part$k >> $PARTS/$name; done
  done < <(manifest_wheels $PARTS/MANIFEST)
  (cd $PARTS && grep -v '^#' MANIFEST | grep '\.whl$' | sha256sum -c --quiet) || { echo "the joined wheel is corrupt" >&2; return 1; }
  if [ ! -d $S ]; then  # gpu.sh installs .whl/ only into a missing $S: do it first, or it never would
    [ -n "$(ls .whl/*.whl 2>/dev/null)" ] || { echo "no $S yet: carry .whl with this call" >&2; return 1; }
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target $S .whl/*.whl || return 1
  fi
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target $S $PARTS/*.whl \
    && touch $S/.warp_installed && echo "installed into $S: $(cd $PARTS && ls *.whl)"
}

piece() {  # keep the carried piece(s) in $PARTS; install once every piece of every wheel is there
  local d name n k missing=""
  driver
  ls -d .whl_warp/p[0-9]* > /dev/null 2>&1 || { echo "no .whl_warp/p<k>/ in this call: carry one" >&2; return 1; }
  mkdir -p $PARTS
  for d in .whl_warp/p[0-9]*; do
    cmp -s $d/MANIFEST $PARTS/MANIFEST 2>/dev/null || { rm -f $PARTS/*; cp $d/MANIFEST $PARTS/; }  # another wheel set
    cp $d/*.part* $PARTS/ && echo "kept $(cd $d && ls *.part*)"
  done
  while read -r name n; do
    for k in $(seq 1 $n); do [ -f $PARTS/$name.part$k ] || missing="$missing p$k"; done
  done < <(manifest_wheels $PARTS/MANIFEST)
  if [ -n "$missing" ]; then echo "still to carry:$missing"; return 0; fi
  [ -f $S/.warp_installed ] && cmp -s $PARTS/MANIFEST $S/.warp_installed_manifest 2>/dev/null && { echo "installed already"; return 0; }
  install_wheels && cp $PARTS/MANIFEST $S/.warp_installed_manifest
}

check() {  # warp on the card, then one vmapped env step under physics_impl=warp
  [ -f $S/.warp_installed ] || { echo "warp-lang is not installed in $S: carry the pieces first (warp.sh piece)" >&2; return 1; }
  driver
  export PYTHONPATH="$S:$PWD"
  python3 - <<'EOF'
import time, jax, jax.numpy as jnp, warp as wp
from vs_paper.env import EnvConfig, make_env
wp.init()
print("warp", wp.__version__, "devices", [str(d) for d in wp.get_devices()], "jax", jax.__version__, jax.devices())
env = make_env("PLS", EnvConfig(physics_impl="warp"), worlds=64)
s = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 64))
t = time.time(); s = jax.jit(jax.vmap(env.step))(s, jnp.zeros((64, env.action_size))); jax.block_until_ready(s.reward)
print(f"one env step under physics_impl=warp (64 envs, compile included): {time.time() - t:.1f} s; base z {float(s.pipeline_state.qpos[0, 2]):.4f}")
EOF
}

setup_run() {  # what physics and throughput need: warp installed and working, the env of their python
  : "${COMMIT:?set COMMIT to the commit this tree was made from}"
  : "${OUT:?set OUT (the device call sets it)}"
  check || return 1
  export PYTHONPATH="$S:$PWD" PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false JAX_COMPILATION_CACHE_DIR=$RUN/jax_cache
}

physics() {  # the same-physics check into $OUT/warp_check.{txt,json}; NOTE= a line on what shares the card
  local pol=${POLICY:-data/policies/PLS/seed0}
  [ -f $pol/params.npz ] || { echo "no $pol/params.npz shipped: warp_check's statistics run random actions"; pol=""; }
  echo "commit $COMMIT${NOTE:+ ($NOTE)}" | tee $OUT/warp_check.txt
  timeout ${T_CHECK:-220} python3 benchmarks/warp_check.py --envs ${CHECK_ENVS:-4096} --steps ${CHECK_STEPS:-500} \
    ${pol:+--policy $pol} --json $OUT/warp_check.json >> $OUT/warp_check.txt 2>&1
  local rc=$?
  echo "warp_check exit $rc"; grep -v -i "^warp\|module \|linesearch\|to disable the print" $OUT/warp_check.txt | tail -30
  return $rc
}

throughput() {  # the 4- and 7-policy training throughput under jax and warp into $OUT/warp_throughput.txt
  echo "commit $COMMIT" > $OUT/warp_throughput.txt
  timeout ${T_BENCH:-330} python3 benchmarks/train_throughput.py --iterations ${BENCH_IT:-10} --walk-iterations 0 \
    $(for n in ${PROGRAMS:-4 7}; do echo --program $n; done) --impl jax --impl warp \
    >> $OUT/warp_throughput.txt 2>&1
  local rc=$?
  echo "train_throughput exit $rc"; grep '^|\|^device' $OUT/warp_throughput.txt
  return $rc
}

case $cmd in
split) split_wheels ;;
piece) piece ;;
install) install_wheels ;;
check) check ;;
physics) setup_run && physics ;;
throughput) setup_run && throughput ;;
run) setup_run || exit 1; physics; rc=$?; throughput && [ $rc = 0 ] ;;
*) echo "warp.sh: unknown command $cmd" >&2; exit 2 ;;
esac
