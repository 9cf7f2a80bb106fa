#!/usr/bin/env bash
# `python -m vs_paper.jobs` (docs/gpu.md) on the borrowed GPU machine, with what that machine's limits need
# and a workstation does not: the carried .whl/ wheels installed outside the repo copy, the run folder
# outside it too (every device call copies the working tree over the repo folder), calls of at most 10
# minutes (start returns once the job runs; collect waits a bounded time), results to the call's $OUT.
#   start | retrain (ARM=) | continue (JOB=, ARM=) | experiment | driven: a vs_paper.jobs job, COMMIT= needed
#     (docs/gpu.md, docs/stiffness_experiment.md, docs/authors_code.md); RESUME=1 [ROOT=]: from shipped copies
#   collect (WAIT=) | stop: jobs wait + collect into $OUT, SIGTERM; bench | profile | paper (COMMIT= needed;
#   DETACH=1: then paper-collect, WAIT=): scripts/gpu_card.py
# Env: COMMIT, POLICIES, SEEDS, ITERATIONS, BUDGET [s], CKPT, RESUME, ROOT, EXTRA (more train flags), WAIT [s],
# BENCH_S (start: time the env for at most BENCH_S s while the job compiles; 0: not); the card's: gpu_card.py.
set -uo pipefail
cmd=${1:?start, retrain, continue, experiment, driven, collect, stop, bench, profile, paper or paper-collect}
export RUN=${RUN:-/root/vs_run} SITE=${SITE:-/root/vs_site}
[ -d $SITE ] || python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target $SITE .whl/*.whl || exit 1
export PYTHONPATH="$SITE:$PWD" PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=$RUN/jax_cache
# the policies of vs_paper/paper.py's list whose mode is in $1 (a tuple of vs_paper.paper)
policies() { python3 -c "from vs_paper import paper; print(*(p for p in paper.POLICIES if p.split('_')[0] in $1))"; }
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
paper_alive() { [ -f $RUN/paper.pid ] && kill -0 "$(cat $RUN/paper.pid)" 2>/dev/null; }
case $cmd in
start|continue|experiment|driven)
  : "${COMMIT:?set COMMIT to the commit this tree was made from}"; card; already && exit 0 ;;
esac
case $cmd in
start)
  POLICIES=${POLICIES:-$(policies paper.MODES)}
  SEEDS=${SEEDS:-${SEED:-0}}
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
  # while the job compiles on the CPU cores the GPU is idle: time the env
  [ "${BENCH_S:-150}" -gt 0 ] && python3 scripts/gpu_card.py env_timing
  started ;;
retrain)  # the arm's flags from scratch (its init std too), as `start` flags
  flags=$(python3 -m vs_paper.arms "${ARM:?set ARM to the arm the experiment chose: control, A or B}" --set --from-scratch) || exit 1
  POLICIES=$(policies paper.VARIABLE_MODES) SEEDS="0 1 2" ITERATIONS=1030 BUDGET=${BUDGET:-1500} \
    EXTRA="$flags ${EXTRA:-}" BENCH_S=${BENCH_S:-0} exec bash "$0" start ;;
continue)  # job 1 ran on 2026-12-23; jobs 2 and 3 are superseded (vs_paper/experiments.py)
  jobs continue $RUN --job "${JOB:?set JOB to a job of the continuation, docs/stiffness_experiment.md}" ${ARM:+--arm $ARM} \
    --commit "$COMMIT" ${ITERATIONS:+--iterations $ITERATIONS} --budget ${BUDGET:-1500} ${EXTRA:+-- $EXTRA} || exit 1
  started ;;
experiment|driven)  # experiment: the authors'-code one; driven: PLS and PLS_blind with zero and slow commands
  name=$([ "$cmd" = driven ] && echo driven || echo authors_code)
  jobs experiment $RUN --name $name --commit "$COMMIT" --budget ${BUDGET:-1500} ${ITERATIONS:+--iterations $ITERATIONS} \
    $([ "${RESUME:-0}" = 1 ] && echo "--from ${ROOT:-data/training}") ${EXTRA:+-- $EXTRA} || exit 1
  started ;;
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
  ls -la "$OUT" ;;
stop)
  bench_alive && kill -TERM "$(cat $RUN/bench.pid)" && echo "bench stopped"
  paper_alive && kill -TERM -- -"$(cat $RUN/paper.pid)" && echo "make paper stopped"
  [ ! -f $RUN/job.json ] || jobs stop $RUN ;;
bench|profile|paper) card; exec python3 scripts/gpu_card.py $cmd ;;
paper-collect) exec python3 scripts/gpu_card.py paper_collect ;;
*) echo "gpu.sh: unknown command $cmd" >&2; exit 2 ;;
esac
