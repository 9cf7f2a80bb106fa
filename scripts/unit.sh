#!/usr/bin/env bash
# `make unit` / `make test`: the pytest suite in one pytest session spread over the machine's cores by
# pytest-xdist (--dist loadgroup --no-loadscope-reorder: each worker takes the next test module when it is
# free, in tests/conftest.py's order, the longest first by tests/durations.json, so no hand-balanced split;
# the two browser test files are one group, whose worker drives the page once for both), printing a
# running count of the total ([ 57/423]) as the tests finish, every worker's results in one stream.
# SLOW=1 runs the tests marked slow too. PIPELINE=1 (make test) adds the smoke pipeline
# (tests/test_smoke_pipeline.py: every notebook on tiny sizes), collected first so that its ≈ 3 minutes
# start at once beside the other tests. The tests marked alone (the robot over DDS: two real-time processes
# on one core) run after the others, with the machine to themselves. JOBS: workers (default: the usable
# cores plus one, since a worker waits part of the time on subprocesses, the browser and the disk: on the
# 2-core VM 3 workers took 722 s where 2 took 806 s, benchmarks/RESULTS.md; 1: no xdist).
# Exit status: pytest's (5, no tests collected, is a failure: a broken tests/ must not pass).
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
marks=()
[ "${SLOW:-0}" = 1 ] || marks+=("not slow")
[ "${PIPELINE:-0}" = 1 ] || marks+=("not pipeline")
join() { local IFS='|'; local m="$*"; echo "${m//|/ and }"; }
cores=$(nproc 2>/dev/null || echo 1)
jobs=${JOBS:-$((cores + 1))}
par=()
[ "$jobs" -gt 1 ] && par=(-n "$jobs" --dist loadgroup --no-loadscope-reorder)
t0=$(date +%s)
# 1. everything but the tests marked alone, over every core
sel="$(join "${marks[@]}" "not alone")"
echo "pytest on $jobs worker(s): $sel"
# the 20 slowest steps (setup, call, teardown) at the end, so that a test that got slow shows in every log
"$PY" -m pytest -q -o console_output_style=count --durations=20 --durations-min=10 "${par[@]}" -m "$sel" tests
rc=$?
# 2. the timing-bound ones (two real-time processes on one core) with the machine to themselves; only
# their modules are collected (tests/conftest.py's ALONE_MODULES; all of tests/ took 12 s more)
sel="$(join "${marks[@]}" "alone")"
alone=$("$PY" -c 'import sys; sys.path.insert(0, "tests"); import conftest; print(*conftest.ALONE_MODULES)') || exit 1
echo "pytest, one worker, nothing beside it: $sel ($alone)"
"$PY" -m pytest -q -o console_output_style=count -m "$sel" $(printf 'tests/%s ' $alone)
ra=$?
echo "pytest: exit $rc, then $ra, after $(( $(date +%s) - t0 )) s"
for r in $rc $ra; do [ $r -eq 5 ] && echo "make unit: pytest collected no tests" >&2; done
[ $rc -ne 0 ] && exit $rc
exit $ra
