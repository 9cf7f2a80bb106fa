#!/usr/bin/env bash
# Training on the GPU machine (device tool), fault-tolerant: one detached job, short collect calls.
#
#   bash scripts/gpu.sh start    # install the carried .whl wheels, launch train_many detached (setsid),
#                                # time the env while the job compiles, print the job's first lines
#   bash scripts/gpu.sh collect  # wait WAIT s (or until the job ends), copy each policy to $OUT/<name>.tgz
#                                # (every seed of SEEDS in it; the job keeps running)
#   bash scripts/gpu.sh stop     # SIGTERM: the job checkpoints after its current iteration and exits; then collect
#   bash scripts/unpack_gpu.sh <files_at>   # here: unpack into data/policies/ (then commit)
#   bash scripts/gpu.sh bench    # benchmarks in one call on one card (nothing else on it): train throughput for
#                                # 1 and 7 policies, plus the Playground peer where .whl_peer/ (carried too)
#                                # has its wheels and menagerie_go1.tar.xz (PEER=1 scripts/gpu_wheels.sh);
#                                # each table to $OUT. DETACH=1: the same as a detached job (one process,
#                                # one card, longer than a call may run); collect brings its table back
#   bash scripts/gpu.sh experiment          # the stiffness-limit experiment, detached (scripts/stiffness_experiment.sh:
#                                           # PHASES, QUICK_IT, SCRATCH_IT, *_S budgets); needs data/policies/{PLS,IJS}/seed0
#                                           # and {P20,P50}/seed{1,2} shipped (device_slim.sh on those)
#   bash scripts/gpu.sh experiment-collect  # wait WAIT s (or until it ends), then each phase's policies to $OUT/*.tgz
#                                           # (unpack here into data/training/stiffness/)
#   ARM=B bash scripts/gpu.sh retrain       # the variable-stiffness policies retrained at the chosen arm
#                                           # (docs/stiffness_experiment.md): PJS PLS IJS HJLS PLS_blind, seeds
#                                           # 0-2, to 1030 iterations, in one detached program (= start with the
#                                           # arm's --set flags); RESUME=1 ROOT=data/training/retrain continues
#                                           # what an earlier session's collect brought back. Collect with
#                                           # POLICIES="PJS PLS IJS HJLS PLS_blind" SEEDS="0 1 2" gpu.sh collect
#   JOB=1 bash scripts/gpu.sh continue      # the continuation (docs/stiffness_experiment.md, "Continuation"):
#                                           # python -m vs_paper.jobs continue: every committed policy of one
#                                           # seed resumed to ITERATIONS (1284) in one detached program under
#                                           # $RUN/policies/<arm>/<policy>/seed<N>/. JOB=1: seed 0, all seven
#                                           # under arm B plus PLS and IJS under arm A; JOB=2|3 ARM=...: seed
#                                           # 1|2 under ARM. Ship data/policies/*/seed<N> (device_slim.sh on those)
#   bash scripts/gpu.sh continue-collect    # wait WAIT s (or until it ends), then vs_paper.jobs collect: the
#                                           # policies to $OUT/<arm>_<k>.tgz, ≤ 4 a tarball (≤ 16 MiB), and the
#                                           # log; here: bash scripts/unpack_gpu.sh <files_at> data/training/cont
#   bash scripts/gpu.sh profile  # env_profile.py at 4096 envs (T_PROFILE s: mjx.step variants: sparse/dense/auto
#                                # mass matrix, shared/batched DR model fields, menagerie's solver options and its Go2
#                                # MJX model where .whl_go2/ is carried (MENAGERIE_GO2=<unitree_go2 folder>
#                                # scripts/gpu_wheels.sh); then the control step, solver caps, stages), then
#                                # env_throughput.py (T_ENV s); needs data/policies/PLS/seed0, or
#                                # PROFILE_POLICY=<folder> where device_slim.sh left seed0 out; ≈ 5 min in all
#   bash scripts/gpu.sh paper    # `make paper` on the GPU (MJX protocols, one process) with the machine's own jax:
#                                # installs .whl_paper/ (PAPER=1 scripts/gpu_wheels.sh) where carried; the tree
#                                # must hold data/policies (a call of its own: 64 MiB); wall time to $OUT/paper_time.txt,
#                                # the tables and report to $OUT/paper_tables.tgz (check: scripts/engine_check.py)
#
# The job writes outside the repo copy ($RUN), because every device call re-copies the working tree over
# the repo folder. Env: COMMIT (required: the device copy has no .git), POLICIES, SEEDS (e.g. "1 2": every
# policy once per seed, all in one program), BUDGET [s], ITERATIONS, RESUME=1 (continue from
# $ROOT/<name>/seed<N>/ as shipped; ROOT defaults to data/policies, runs still short of the budget live in
# data/training), WAIT, BENCH_S (0: no env timing), EXTRA (more train flags); for bench: WALK_IT (adds
# the walking-check rows: PLS alone, trained once for at most WALK_IT iterations, checked every 25; 305 =
# 60 M env steps, ≈ 3 min of training at the 325 k env steps/s measured on an H200, plus compile and
# checks: with the peer as well that is more than one call, so use DETACH=1), WALK_VARIANTS (more walking
# rows, each with its overrides on top, separated by ';', e.g. WALK_VARIANTS="unroll_length=24;
# num_minibatches=8 unroll_length=24") and BENCH_SET (config overrides for every row, e.g.
# BENCH_SET="--set unroll_length=24").
set -uo pipefail
cmd=${1:?start, collect, stop, bench, profile, paper, experiment, experiment-collect, retrain, continue or continue-collect}
RUN=${RUN:-/root/vs_run}
POLICIES=${POLICIES:-"P20 P50 PJS PLS IJS HJLS PLS_blind"}
SEEDS=${SEEDS:-${SEED:-0}}
S=${SITE:-/root/vs_site}
if [ ! -d $S ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target $S .whl/*.whl || exit 1
fi
export PYTHONPATH="$S:$PWD" PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=$RUN/jax_cache
# an arm of vs_paper/arms.py as train flags, a --set per override (retrain runs from scratch: B's init std too)
arm_flags() { python3 -m vs_paper.arms "$1" --set --from-scratch; }
case $cmd in
retrain)
  flags=$(arm_flags "${ARM:?set ARM to the arm the experiment chose: control, A or B}") || exit 1
  POLICIES="PJS PLS IJS HJLS PLS_blind" SEEDS="0 1 2" ITERATIONS=1030 BUDGET=${BUDGET:-1500} \
    ROOT=${ROOT:-data/training/retrain} EXTRA="$flags ${EXTRA:-}" BENCH_S=${BENCH_S:-0} exec bash "$0" start
  ;;
continue)
  : "${COMMIT:?set COMMIT to the commit this tree was made from}"
  nvidia-smi --query-gpu=name,memory.total,memory.used --format=csv,noheader
  if python3 -m vs_paper.jobs status $RUN 2>/dev/null | head -1 | grep -q ': running'; then echo "a job is running already"; exit 0; fi
  python3 -m vs_paper.jobs continue $RUN --job "${JOB:?set JOB to 1 (seed 0, arms B and A), 2 (seed 1) or 3 (seed 2)}" \
    ${ARM:+--arm $ARM} --commit "$COMMIT" --iterations ${ITERATIONS:-1284} --budget ${BUDGET:-1500} ${EXTRA:+-- $EXTRA} || exit 1
  sleep ${WAIT:-60}
  python3 -m vs_paper.jobs status $RUN
  python3 -m vs_paper.jobs status $RUN | head -1 | grep -q ': running' || { echo "the job exited already: see the log above" >&2; exit 1; }
  ;;
continue-collect)
  python3 -m vs_paper.jobs wait $RUN --seconds ${WAIT:-240}
  python3 -m vs_paper.jobs collect $RUN "$OUT" --per-file 4
  ;;
start)
  : "${COMMIT:?set COMMIT to the commit this tree was made from}"
  nvidia-smi --query-gpu=name,memory.total,memory.used --format=csv,noheader
  if [ -f $RUN/pid ] && kill -0 "$(cat $RUN/pid)" 2>/dev/null; then echo "job already running"; exit 0; fi
  mkdir -p $RUN/policies
  res=""
  if [ "${RESUME:-0}" = 1 ]; then
    for n in $POLICIES; do for s in $SEEDS; do
      [ -f ${ROOT:-data/policies}/$n/seed$s/params.npz ] && mkdir -p $RUN/policies/$n && rm -rf $RUN/policies/$n/seed$s \
        && cp -r ${ROOT:-data/policies}/$n/seed$s $RUN/policies/$n/
    done; done
    res="--resume"
  fi
  echo "$COMMIT" > $RUN/commit
  VS_PAPER_COMMIT=$COMMIT setsid nohup python3 -m vs_paper.train --policies $POLICIES --seeds $SEEDS \
    --out-root $RUN/policies --iterations ${ITERATIONS:-100000} --time-budget ${BUDGET:-1200} \
    --checkpoint-every ${CKPT:-20} $res ${EXTRA:-} > $RUN/train.log 2>&1 < /dev/null &
  echo $! > $RUN/pid
  echo "$SEEDS" > $RUN/seeds
  echo "job pid $(cat $RUN/pid), seeds $SEEDS, budget ${BUDGET:-1200} s"
  if [ "${BENCH_S:-150}" -gt 0 ]; then
    # while the job compiles on the CPU cores the GPU is idle: time the env then (short, bounded)
    timeout ${BENCH_S:-150} python3 benchmarks/env_throughput.py --num-envs 4096 --modes PLS --tasks 7 \
      --steps 40 > $RUN/bench_env.txt 2>&1
    grep -v -i warp $RUN/bench_env.txt | tail -8
  fi
  sleep ${WAIT:-20}
  tail -c 1500 $RUN/train.log | tr '\r' '\n' | tail -5
  [ -f $RUN/bench_env.txt ] && cp $RUN/bench_env.txt "$OUT/"
  kill -0 "$(cat $RUN/pid)" 2>/dev/null || { echo "the job exited already: see the log above" >&2; exit 1; }
  ;;
experiment)
  : "${COMMIT:?set COMMIT to the commit this tree was made from}"
  nvidia-smi --query-gpu=name,memory.total,memory.used --format=csv,noheader
  if [ -f $RUN/pid ] && kill -0 "$(cat $RUN/pid)" 2>/dev/null; then echo "a job is running already"; exit 0; fi
  mkdir -p $RUN
  echo "$COMMIT" > $RUN/commit
  COMMIT=$COMMIT RUN=$RUN setsid nohup bash scripts/stiffness_experiment.sh > $RUN/experiment.log 2>&1 < /dev/null &
  echo $! > $RUN/pid
  echo "experiment pid $(cat $RUN/pid), phases ${PHASES:-quick finish scratch}"
  sleep ${WAIT:-20}
  cat $RUN/phases.log 2>/dev/null; for f in $RUN/*.log; do echo "-- $f"; tail -c 600 $f | tr '\r' '\n' | tail -3; done
  ;;
experiment-collect)
  end=$(( $(date +%s) + ${WAIT:-240} ))
  while [ $(date +%s) -lt $end ] && kill -0 "$(cat $RUN/pid 2>/dev/null)" 2>/dev/null; do sleep 5; done
  kill -0 "$(cat $RUN/pid 2>/dev/null)" 2>/dev/null && echo "job running" || echo "job ended"
  cat $RUN/phases.log 2>/dev/null
  logs=()
  for ph in quick finish scratch; do
    [ -f $RUN/$ph.log ] && { echo "-- $ph"; tail -c 1500 $RUN/$ph.log | tr '\r' '\n' | grep -v '^$' | tail -4; logs+=($ph.log); }
  done
  # one tarball per phase (scratch: per arm, so each stays well under 16 MiB); no optimizer checkpoints
  for d in quick finish scratch/control scratch/A scratch/B; do
    [ -n "$(find $RUN/$d -name params.npz 2>/dev/null | head -1)" ] && \
      tar czf "$OUT/${d//\//_}.tgz" -C $RUN --exclude=checkpoints --exclude='*.tmp' $d
  done
  [ ${#logs[@]} -gt 0 ] && tar czf "$OUT/logs.tgz" -C $RUN phases.log "${logs[@]}" 2>/dev/null
  ls -la "$OUT"
  ;;
stop)
  pid=$(cat $RUN/pid 2>/dev/null)
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid"
    for _ in $(seq 120); do kill -0 "$pid" 2>/dev/null || break; sleep 1; done
  fi
  kill -0 "$pid" 2>/dev/null && echo "job still running" || echo "job stopped"
  ;;
bench)
  nvidia-smi --query-gpu=name,memory.total,memory.used --format=csv,noheader
  peer=""
  if [ -f .whl_peer/menagerie_go1.tar.xz ]; then
    if [ ! -f $S/.peer_installed ]; then
      python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target $S .whl_peer/*.whl \
        && touch $S/.peer_installed || exit 1
    fi
    mkdir -p $RUN/menagerie && tar -xJf .whl_peer/menagerie_go1.tar.xz -C $RUN/menagerie && peer="--peer-menagerie $RUN/menagerie"
  else
    echo "no .whl_peer/menagerie_go1.tar.xz (carry .whl_peer, made by PEER=1 scripts/gpu_wheels.sh): the Playground peer is left out"
  fi
  variants=()
  if [ -n "${WALK_VARIANTS:-}" ]; then
    IFS=';' read -ra vs <<< "$WALK_VARIANTS"
    for v in "${vs[@]}"; do variants+=(--walk-variant "$v"); done
  fi
  # no preallocation: the peer runs in a second process on the same card after our rows
  bench=(python3 benchmarks/train_throughput.py --iterations ${BENCH_IT:-20} --walk-iterations ${WALK_IT:-0}
         --peer-timesteps ${PEER_STEPS:-30000000} $peer ${BENCH_SET:-} "${variants[@]}")
  if [ "${DETACH:-0}" = 1 ]; then
    if [ -f $RUN/pid ] && kill -0 "$(cat $RUN/pid)" 2>/dev/null; then echo "a job is running already: stop it first"; exit 1; fi
    mkdir -p $RUN
    XLA_PYTHON_CLIENT_PREALLOCATE=false setsid nohup timeout ${T_BENCH:-1500} "${bench[@]}" \
      > $RUN/train_throughput.txt 2>&1 < /dev/null &
    echo $! > $RUN/pid
    echo "bench pid $(cat $RUN/pid) detached: bring its table back with collect (it copies train_throughput.txt)"
    sleep ${WAIT:-20}
    grep -v -i warp $RUN/train_throughput.txt | tail -8
  else
    XLA_PYTHON_CLIENT_PREALLOCATE=false timeout ${T_BENCH:-540} "${bench[@]}" > $OUT/train_throughput.txt 2>&1
    echo "exit $?"; grep -v -i warp $OUT/train_throughput.txt | tail -25
  fi
  ;;
profile)
  nvidia-smi --query-gpu=name,memory.total,memory.used --format=csv,noheader
  mg=""
  if [ -f .whl_go2/unitree_go2/scene_mjx.xml ]; then
    mg="--menagerie-go2 .whl_go2/unitree_go2"
  else
    echo "no .whl_go2/unitree_go2/ (carry .whl_go2, made by MENAGERIE_GO2=<folder> scripts/gpu_wheels.sh): menagerie's rows are left out"
  fi
  # each table is printed as soon as it is measured: a time limit keeps the ones before it
  timeout ${T_PROFILE:-200} python3 benchmarks/env_profile.py --num-envs ${ENVS:-4096} $mg \
    ${PROFILE_POLICY:+--policy $PROFILE_POLICY} > $OUT/env_profile.txt 2>&1
  echo "exit $?"; grep -v -i warp $OUT/env_profile.txt | tail -60
  timeout ${T_ENV:-80} python3 benchmarks/env_throughput.py --num-envs 4096 --modes PLS --tasks 7 --steps 40 \
    > $OUT/env_throughput.txt 2>&1
  echo "exit $?"; grep -v -i warp $OUT/env_throughput.txt | tail -10
  ;;
paper)
  nvidia-smi --query-gpu=name,memory.total,memory.used --format=csv,noheader
  if [ -d .whl_paper ] && [ ! -f $S/.paper_installed ]; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target $S .whl_paper/*.whl \
      && touch $S/.paper_installed || exit 1
  fi
  [ -f $S/.paper_installed ] || { echo "no notebook stack here: carry .whl_paper (PAPER=1 scripts/gpu_wheels.sh), in this call or an earlier one" >&2; exit 1; }
  [ -n "$(ls data/policies/*/seed*/params.npz 2>/dev/null)" ] || { echo "no data/policies in this tree: ship it (device_slim.sh on data/policies)" >&2; exit 1; }
  t0=$(date +%s)
  # the machine's python and jax (no .venv); GPU=1: jax picks the GPU, the protocols run on MJX
  timeout ${T_PAPER:-560} make paper PY=python3 STAMP= GPU_STAMP= GPU=1 PYTHONPATH="$S:$PWD" > $OUT/paper.log 2>&1
  rc=$?
  echo "make paper: exit $rc after $(( $(date +%s) - t0 )) s on $(nvidia-smi --query-gpu=name --format=csv,noheader | head -1)" | tee $OUT/paper_time.txt
  tail -c 3000 $OUT/paper.log | tr '\r' '\n' | grep -v '^$' | tail -15
  tar czf $OUT/paper_tables.tgz figures/tables figures/vs_paper.md 2>/dev/null
  ;;
collect)
  end=$(( $(date +%s) + ${WAIT:-240} ))
  while [ $(date +%s) -lt $end ] && kill -0 "$(cat $RUN/pid 2>/dev/null)" 2>/dev/null; do sleep 5; done
  kill -0 "$(cat $RUN/pid 2>/dev/null)" 2>/dev/null && echo "job running" || echo "job ended"
  tail -c 3000 $RUN/train.log | tr '\r' '\n' | grep -v '^$' | tail -12
  seeds=$(cat $RUN/seeds 2>/dev/null || echo "$SEEDS")
  for n in $POLICIES; do
    dirs=""
    for s in $seeds; do [ -f $RUN/policies/$n/seed$s/params.npz ] && dirs="$dirs $n/seed$s"; done
    [ -n "$dirs" ] && tar czf "$OUT/$n.tgz" -C $RUN/policies --exclude=checkpoints --exclude='*.tmp' $dirs
  done
  [ -f $RUN/train.log ] && tail -c 200000 $RUN/train.log > "$OUT/train.log"
  [ -f $RUN/train_throughput.txt ] && cp $RUN/train_throughput.txt "$OUT/" && grep -v -i warp $RUN/train_throughput.txt | tail -25
  ls -la "$OUT"
  ;;
esac
