"""Where the test suite's time goes: a pytest plugin that records, per test, its wall time and what JAX
reports of its tracing, lowering and XLA compiling (``jax.monitoring`` duration events), one JSON file per
pytest-xdist worker; run as a script, it sums those files up.

    PYTHONPATH=.:benchmarks XLA_FLAGS="--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false" \\
        .venv/bin/python -m pytest -p pytest_compile_profile -n 3 --dist loadgroup -m "not slow and not alone" tests
    .venv/bin/python benchmarks/pytest_compile_profile.py          # the totals, per module, the slowest tests
    .venv/bin/python benchmarks/pytest_compile_profile.py --write-durations tests/durations.json

The last writes each test module's summed wall time, which tests/conftest.py orders the modules by (the
longest first, each on one pytest-xdist worker; see scripts/unit.sh).

``COMPILE_PROFILE_DIR`` (default ``out/compile_profile``) is where the files go; a new session empties it.
Tests that run their work in a subprocess (notebooks, spawned workers, detached jobs) show wall time only.
"""
from __future__ import annotations

import collections
import json
import os
import sys
import time
from pathlib import Path

import pytest

COMPILE = "/jax/core/compile/backend_compile_duration"
TRACE = ("/jax/core/compile/jaxpr_trace_duration", "/jax/core/compile/jaxpr_to_mlir_module_duration")
SAVED = "/jax/compilation_cache/compile_time_saved_sec"

_seconds: collections.Counter = collections.Counter()
_counts: collections.Counter = collections.Counter()
_rows: list[dict] = []
_listening = [False]


def _folder() -> Path:
    return Path(os.environ.get("COMPILE_PROFILE_DIR", "out/compile_profile"))


def _listen() -> None:
    if _listening[0] or "jax" not in sys.modules:  # jax is imported by the first test that needs it
        return
    import jax.monitoring

    def on_duration(event: str, duration: float, **_) -> None:
        _seconds[event] += duration
        _counts[event] += 1

    jax.monitoring.register_event_duration_secs_listener(on_duration)
    _listening[0] = True


def _worker(config) -> str | None:
    """This process's pytest-xdist worker id (``gw0``), None in the controller or without xdist. From the
    config, not the environment: a pytest started by a test inherits that worker's variables."""
    return getattr(config, "workerinput", {}).get("workerid")


def pytest_sessionstart(session):
    if _worker(session.config) is None:  # the controller (or a session without xdist)
        folder = _folder()
        folder.mkdir(parents=True, exist_ok=True)
        for f in folder.glob("rows_*.json"):
            f.unlink()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _listen()
    seconds, counts, t0 = dict(_seconds), dict(_counts), time.perf_counter()
    yield
    _listen()
    _rows.append({"test": item.nodeid, "wall": time.perf_counter() - t0,
                  "seconds": {k: v - seconds.get(k, 0.0) for k, v in _seconds.items() if v - seconds.get(k, 0.0)},
                  "counts": {k: v - counts.get(k, 0) for k, v in _counts.items() if v - counts.get(k, 0)}})


def pytest_sessionfinish(session):
    worker = _worker(session.config) or "main"
    if worker == "main" and not _rows:
        return  # the xdist controller runs no tests
    folder = _folder()
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"rows_{worker}.json").write_text(json.dumps(_rows))


def _read_rows(folder: Path) -> list[dict]:
    """Every test's row in the rows_*.json under ``folder``, or SystemExit naming the folder."""
    rows = [r for f in sorted(folder.glob("rows_*.json")) for r in json.loads(f.read_text())]
    if not rows:
        raise SystemExit(f"{folder}: no rows_*.json (run pytest with -p pytest_compile_profile first)")
    return rows


def summary(folder: Path, top: int = 25) -> str:
    rows = _read_rows(folder)

    def trace(r):
        return sum(r["seconds"].get(k, 0.0) for k in TRACE)

    lines = [f"{len(rows)} tests, {sum(r['wall'] for r in rows):.0f} s of test wall time in all; in the test "
             f"processes: XLA compile {sum(r['seconds'].get(COMPILE, 0.0) for r in rows):.0f} s "
             f"({sum(r['counts'].get(COMPILE, 0) for r in rows)} programs), tracing and lowering "
             f"{sum(trace(r) for r in rows):.0f} s, compile time the cache saved "
             f"{sum(r['seconds'].get(SAVED, 0.0) for r in rows):.0f} s", "",
             "| module | tests | wall [s] | compile [s] | trace + lower [s] |", "|---|---|---|---|---|"]
    mods: dict[str, list[float]] = collections.defaultdict(lambda: [0, 0.0, 0.0, 0.0])
    for r in rows:
        m = mods[r["test"].split("::")[0]]
        m[0] += 1
        m[1] += r["wall"]
        m[2] += r["seconds"].get(COMPILE, 0.0)
        m[3] += trace(r)
    for name, (n, wall, comp, tr) in sorted(mods.items(), key=lambda kv: -kv[1][1])[:top]:
        lines.append(f"| {name} | {n} | {wall:.1f} | {comp:.1f} | {tr:.1f} |")
    lines += ["", "| test | wall [s] | compile [s] | programs | trace + lower [s] |", "|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: -r["wall"])[:top]:
        lines.append(f"| {r['test']} | {r['wall']:.1f} | {r['seconds'].get(COMPILE, 0.0):.1f} | "
                     f"{r['counts'].get(COMPILE, 0)} | {trace(r):.1f} |")
    return "\n".join(lines)


def module_durations(folder: Path) -> dict[str, float]:
    """Each test module's summed test wall time [s] in the rows under ``folder``, as ``{"test_env.py": 294.9}``,
    the longest first."""
    rows = _read_rows(folder)
    mods: collections.Counter = collections.Counter()
    for r in rows:
        mods[Path(r["test"].split("::")[0]).name] += r["wall"]
    return {m: round(s, 1) for m, s in mods.most_common()}


def main(argv: list[str]) -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", nargs="?", type=Path, default=_folder(), help="where the rows_*.json are")
    ap.add_argument("--write-durations", type=Path, metavar="JSON",
                    help="write each module's summed wall time there (tests/durations.json) instead of the summary")
    a = ap.parse_args(argv)
    if a.write_durations is None:
        print(summary(a.folder))
        return
    tmp = a.write_durations.with_name(a.write_durations.name + ".tmp")
    tmp.write_text(json.dumps(module_durations(a.folder), indent=1) + "\n")
    tmp.replace(a.write_durations)
    print(f"wrote {a.write_durations}")


if __name__ == "__main__":
    main(sys.argv[1:])
