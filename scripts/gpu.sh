#!/usr/bin/env bash
# `python -m vs_paper.jobs` (docs/gpu.md) on the borrowed GPU machine, with what that machine's limits need
# and a workstation does not: the carried .whl/ wheels installed outside the repo copy, the run folder
# outside it too (every device call copies the working tree over the repo folder), calls of at most 10
# minutes (start returns once the job runs; collect waits a bounded time), results to the call's $OUT.
#
#   COMMIT=<sha> bash scripts/gpu.sh start     # jobs start $RUN: every policy of POLICIES x SEEDS to
#                                              # ITERATIONS within BUDGET s (RESUME=1: from ROOT's copies)
#   COMMIT=<sha> ARM=B bash scripts/gpu.sh retrain   # start, from scratch, the five variable-stiffness
#                                              # policies x seeds 0-2 to 1030 iterations at an arm of vs_paper/arms.py
#   COMMIT=<sha> JOB=1 bash scripts/gpu.sh continue  # jobs continue $RUN --job JOB [--arm ARM]: the
#                                              # continuation (docs/stiffness_experiment.md)
#   COMMIT=<sha> BUDGET=<s> bash scripts/gpu.sh experiment  # jobs experiment $RUN: the authors'-code
#                                              # experiment (docs/authors_code.md; RESUME=1: from ROOT)
#   COMMIT=<sha> bash scripts/gpu.sh driven    # jobs experiment $RUN --name driven: PLS and PLS_blind, seed 0,
#                                              # from scratch with zero and slow commands, one program,
#                                              # 765 iterations = 150.4 M env steps each (docs/gpu.md; RESUME=1)
#   WAIT=270 bash scripts/gpu.sh collect       # jobs wait (<= WAIT s), then jobs collect: the policies to
#                                              # $OUT/<top>_<k>.tgz, 4 a tarball, and the log; here:
#                                              # bash scripts/unpack_gpu.sh <files_at> [data/policies]
#   bash scripts/gpu.sh stop                   # jobs stop: SIGTERM, the job checkpoints and exits; then collect
#   bash scripts/gpu.sh bench | profile | paper   # benchmarks and `make paper` on the card (below)
#
# Env: COMMIT (the device copy has no .git: what meta.json records), POLICIES, SEEDS, ITERATIONS, BUDGET
# [s], CKPT (checkpoint every N iterations), RESUME=1 and ROOT (data/policies, or data/training for runs
# short of the budget), EXTRA (more train flags), WAIT [s], BENCH_S (start: time the env for at most BENCH_S
# s while the job compiles; 0: not). bench: BENCH_IT, WALK_IT and WALK_VARIANTS ("unroll_length=24;
# num_minibatches=8": one walking row per lever, beside the baseline), BENCH_SET (overrides for every row),
# PEER_STEPS, DETACH=1 (run it detached; collect brings back its table). profile: ENVS, T_PROFILE, T_ENV,
# PROFILE_POLICY. paper: T_PAPER.
set -uo pipefail
cmd=${1:?start, retrain, continue, experiment, driven, collect, stop, bench, profile or paper}
RUN=${RUN:-/root/vs_run}
POLICIES=${POLICIES:-"P20 P50 PJS PLS IJS HJLS PLS_blind"}
SEEDS=${SEEDS:-${SEED:-0}}
S=${SITE:-/root/vs_site}
if [ ! -d $S ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target $S .whl/*.whl || exit 1
fi
export PYTHONPATH="$S:$PWD" PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=$RUN/jax_cache
jobs() { python3 -m vs_paper.jobs "$@"; }
card() { nvidia-smi --query-gpu=name,memory.total,memory.used --format=csv,noheader; }
running() { head -1 <<< "$1" | grep -q ': running'; }  # $1: what `jobs status` printed
# exit 0 only while the job runs, so that `gpu.sh start && WAIT=... gpu.sh collect` chains safely
started() {
  sleep ${WAIT:-60}
  local st; st=$(jobs status $RUN); echo "$st"
  running "$st" || { echo "the job exited already: see the log above" >&2; exit 1; }
}
already() { running "$(jobs status $RUN 2>/dev/null)" && echo "a job is running already"; }
# a detached bench (bench DETACH=1) is no vs_paper.jobs job: its pid file, alive?
bench_alive() { [ -f $RUN/bench.pid ] && kill -0 "$(cat $RUN/bench.pid)" 2>/dev/null; }
case $cmd in
start)
  : "${COMMIT:?set COMMIT to the commit this tree was made from}"
  card
  already && exit 0
  res=()
  if [ "${RESUME:-0}" = 1 ]; then  # the run folder gets copies of the shipped policies, which it continues
    for n in $POLICIES; do for s in $SEEDS; do
      src=${ROOT:-data/policies}/$n/seed$s
      [ -f $src/params.npz ] && mkdir -p $RUN/policies/$n && rm -rf $RUN/policies/$n/seed$s && cp -r $src $RUN/policies/$n/
    done; done
    res=(--resume)
  fi
  jobs start $RUN --commit "$COMMIT" -- --policies $POLICIES --seeds $SEEDS --iterations ${ITERATIONS:-100000} \
    --time-budget ${BUDGET:-1200} --checkpoint-every ${CKPT:-20} "${res[@]}" ${EXTRA:-} || exit 1
  if [ "${BENCH_S:-150}" -gt 0 ]; then  # while the job compiles on the CPU cores the GPU is idle: time the env
    timeout ${BENCH_S:-150} python3 benchmarks/env_throughput.py --num-envs 4096 --modes PLS --tasks 7 --steps 40 \
      > $RUN/bench_env.txt 2>&1
    grep -v -i warp $RUN/bench_env.txt | tail -8
    [ -n "${OUT:-}" ] && cp $RUN/bench_env.txt "$OUT/"
  fi
  started
  ;;
retrain)  # the arm's flags from scratch (its init std too), as `start` flags
  flags=$(python3 -m vs_paper.arms "${ARM:?set ARM to the arm the experiment chose: control, A or B}" --set --from-scratch) || exit 1
  POLICIES="PJS PLS IJS HJLS PLS_blind" SEEDS="0 1 2" ITERATIONS=1030 BUDGET=${BUDGET:-1500} \
    EXTRA="$flags ${EXTRA:-}" BENCH_S=${BENCH_S:-0} exec bash "$0" start
  ;;
continue)
  : "${COMMIT:?set COMMIT to the commit this tree was made from}"
  card
  already && exit 0
  jobs continue $RUN --job "${JOB:?set JOB to 1 (seed 0, arms B and A; ran 2026-12-23; jobs 2 and 3 are superseded)}" \
    ${ARM:+--arm $ARM} --commit "$COMMIT" --iterations ${ITERATIONS:-1284} --budget ${BUDGET:-1500} ${EXTRA:+-- $EXTRA} || exit 1
  started
  ;;
experiment|driven)  # a named experiment of vs_paper/jobs.py: experiment = the authors'-code one (docs/authors_code.md),
  # driven = the retrain of PLS and PLS_blind with zero and slow commands (docs/gpu.md); RESUME=1: continue ROOT's
  # (data/training) copies
  : "${COMMIT:?set COMMIT to the commit this tree was made from}"
  card
  already && exit 0
  name=$([ "$cmd" = driven ] && echo driven || echo authors_code)
  jobs experiment $RUN --name $name --commit "$COMMIT" --budget ${BUDGET:-1500} ${ITERATIONS:+--iterations $ITERATIONS} \
    $([ "${RESUME:-0}" = 1 ] && echo "--from ${ROOT:-data/training}") ${EXTRA:+-- $EXTRA} || exit 1
  started
  ;;
collect|continue-collect|experiment-collect)
  : "${OUT:?set OUT to the folder to pack the policies into (the device call sets it)}"
  if bench_alive; then  # wait for the detached bench as jobs wait does for a training job
    end=$(( $(date +%s) + ${WAIT:-240} ))
    while [ $(date +%s) -lt $end ] && bench_alive; do sleep 5; done
  else
    jobs wait $RUN --seconds ${WAIT:-240}
  fi
  jobs collect $RUN "$OUT" --per-file 4
  [ -f $RUN/train_throughput.txt ] && cp $RUN/train_throughput.txt "$OUT/" && grep -v -i warp $RUN/train_throughput.txt | tail -25
  ls -la "$OUT"
  ;;
stop)
  bench_alive && kill -TERM "$(cat $RUN/bench.pid)" && echo "bench stopped"
  [ ! -f $RUN/job.json ] || jobs stop $RUN
  ;;
bench)
  card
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
  if [ "${DETACH:-0}" = 1 ]; then  # longer than a call: collect copies its table back
    { already || bench_alive; } && { echo "a job or bench is running already: stop it first"; exit 1; }
    mkdir -p $RUN
    XLA_PYTHON_CLIENT_PREALLOCATE=false setsid nohup timeout ${T_BENCH:-1500} "${bench[@]}" \
      > $RUN/train_throughput.txt 2>&1 < /dev/null &
    echo $! > $RUN/bench.pid
    echo "bench pid $! detached: bring its table back with collect"
    sleep ${WAIT:-20}
    grep -v -i warp $RUN/train_throughput.txt | tail -8
  else
    XLA_PYTHON_CLIENT_PREALLOCATE=false timeout ${T_BENCH:-540} "${bench[@]}" > $OUT/train_throughput.txt 2>&1
    echo "exit $?"; grep -v -i warp $OUT/train_throughput.txt | tail -25
  fi
  ;;
profile)  # benchmarks/env_profile.py (mjx.step variants, the env beside the physics), then env_throughput.py
  card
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
paper)  # `make paper` with the machine's python and jax (no .venv); GPU=1: the protocols run on MJX
  card
  if [ -d .whl_paper ] && [ ! -f $S/.paper_installed ]; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target $S .whl_paper/*.whl \
      && touch $S/.paper_installed || exit 1
  fi
  [ -f $S/.paper_installed ] || { echo "no notebook stack here: carry .whl_paper (PAPER=1 scripts/gpu_wheels.sh), in this call or an earlier one" >&2; exit 1; }
  [ -n "$(ls data/policies/*/seed*/params.npz 2>/dev/null)" ] || { echo "no data/policies in this tree: ship it (device_slim.sh on data/policies)" >&2; exit 1; }
  t0=$(date +%s)
  timeout ${T_PAPER:-560} make paper PY=python3 STAMP= GPU_STAMP= GPU=1 PYTHONPATH="$S:$PWD" > $OUT/paper.log 2>&1
  rc=$?
  echo "make paper: exit $rc after $(( $(date +%s) - t0 )) s on $(nvidia-smi --query-gpu=name --format=csv,noheader | head -1)" | tee $OUT/paper_time.txt
  tail -c 3000 $OUT/paper.log | tr '\r' '\n' | grep -v '^$' | tail -15
  tar czf $OUT/paper_tables.tgz figures/tables figures/vs_paper.md 2>/dev/null
  ;;
*) echo "gpu.sh: unknown command $cmd" >&2; exit 2 ;;
esac
