#!/usr/bin/env bash
# `make unit`: the pytest suite, split over two pytest processes side by side where the machine has two or
# more cores (a test mostly runs XLA:CPU on one core; CI has two), else one. SLOW=1 runs every test;
# without it the tests marked slow are left out (see tests/conftest.py and pyproject.toml's markers).
# AFTER_FIRST (optional, e.g. `make smoke`): a command run once the first process's tests are done, while
# the second process may still run (make test: the smoke pipeline beside the longer half of the tests).
# Exit status: the first failure's (pytest's 5, no tests collected, counts as a failure).
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
sel=(-m "not slow")
[ "${SLOW:-0}" = 1 ] && sel=()
# the second process's files: about half of the suite's time (fresh clone, 2 cores, c9c4474: 9 min 21 s for
# these plus test_report.py against 7 min 40 s for the rest, so test_report.py, ≈ 1 min, moved over; at 4e2d1e5,
# fresh clone on a slower day: 9 min 44 s for the rest against 9 min 56 s for these plus test_checkpoint.py,
# after which test_env.py traced env.step once per env instead of once per test, ≈ 1 min less in the rest,
# so test_checkpoint.py is back with the rest; at 2874976 with -O0, 2-core VM, empty compilation cache: 8 min 54 s
# for these against 8 min 27 s for the rest, and `make test` runs the smoke pipeline, ≈ 4.5 min, after the
# rest, so test_export.py and test_multidevice.py, ≈ 1.5 min, moved over; at 6cd46b3, fresh clone, this VM:
# 6 min 0 s for the rest plus 4 min 40 s of smoke against 8 min 24 s for these, so test_report.py, ≈ 1 min,
# moved over again; tests/test_web.py, the page in headless Chromium, ≈ 1 min, joined these, and then
# test_custom_mode.py, ≈ 3.5 CPU-min on an empty cache: a training run, every evaluation step, two workers)
second=(tests/test_evaluate.py tests/test_train_many.py tests/test_export.py tests/test_multidevice.py
        tests/test_report.py tests/test_web.py tests/test_web_ui.py tests/test_custom_mode.py)
cores=$(nproc 2>/dev/null || echo 1)
report() {  # rc, what
  [ "$1" -eq 5 ] && echo "make unit: pytest collected no tests ($2)" >&2
  return 0
}
after() {  # run AFTER_FIRST, if set; its exit status
  [ -z "${AFTER_FIRST:-}" ] && return 0
  bash -c "$AFTER_FIRST"; local r=$?
  [ $r -ne 0 ] && echo "make unit: '$AFTER_FIRST' failed (exit $r)" >&2
  return $r
}
if [ "${JOBS:-$cores}" -lt 2 ]; then
  "$PY" -m pytest -q "${sel[@]}" tests; rc=$?; report $rc "tests"
  [ $rc -ne 0 ] && exit $rc
  after; exit $?
fi
ignore=(); for f in "${second[@]}"; do ignore+=(--ignore "$f"); done
mkdir -p out
log=out/unit_second.log
"$PY" -m pytest -q -p no:cacheprovider "${sel[@]}" "${second[@]}" > "$log" 2>&1 &
pid=$!
echo "pytest, two processes: this one runs tests/ except ${second[*]}; the other writes $log (shown at the end)"
"$PY" -m pytest -q "${sel[@]}" tests "${ignore[@]}"; ra=$?
rs=0; [ $ra -eq 0 ] && { after; rs=$?; }
wait $pid; rb=$?
echo "---- second pytest process (${second[*]}), exit $rb:"
cat "$log"
report $ra "tests/ without the second process's files"; report $rb "${second[*]}"
[ $ra -ne 0 ] && exit $ra
[ $rb -ne 0 ] && exit $rb
exit $rs
