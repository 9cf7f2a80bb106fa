#!/usr/bin/env bash
# `make unit` / `make test`: the pytest suite in one pytest session spread over the machine's cores by
# pytest-xdist (--dist loadgroup: each worker takes the next test when it is free, so no hand-balanced
# split; the two browser test files share one worker, which drives the page once for both), printing a running count of the total ([ 57/323]) as the tests finish, both workers' results in
# one stream. SLOW=1 runs the tests marked slow too. PIPELINE=1 (make test) adds the smoke pipeline
# (tests/test_smoke_pipeline.py: every notebook on tiny sizes), collected first so that its ≈ 4 minutes
# start at once beside the other tests. JOBS: workers (default: the usable cores; 1: no xdist).
# Exit status: pytest's (5, no tests collected, is a failure: a broken tests/ must not pass).
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
marks=()
[ "${SLOW:-0}" = 1 ] || marks+=("not slow")
[ "${PIPELINE:-0}" = 1 ] || marks+=("not pipeline")
sel=()
if [ ${#marks[@]} -gt 0 ]; then m=${marks[0]}; [ ${#marks[@]} -gt 1 ] && m="$m and ${marks[1]}"; sel=(-m "$m"); fi
cores=$(nproc 2>/dev/null || echo 1)
jobs=${JOBS:-$cores}
par=()
[ "$jobs" -gt 1 ] && par=(-n "$jobs" --dist loadgroup)
echo "pytest on $jobs worker(s)${sel:+, ${sel[1]}}"
t0=$(date +%s)
"$PY" -m pytest -q -o console_output_style=count "${par[@]}" "${sel[@]}" tests
rc=$?
echo "pytest: exit $rc after $(( $(date +%s) - t0 )) s"
[ $rc -eq 5 ] && echo "make unit: pytest collected no tests" >&2
exit $rc
