"""pipeline helpers: evaluation jobs spread over processes."""
import os
from pathlib import Path

import numpy as np
import pytest

from vs_paper import evaluate, pipeline, protocol_jobs, worker_pool

ROOT = Path(__file__).resolve().parent.parent


def test_pipeline_jobs_run_in_other_processes_in_order():
    calls = [(pow, 2, 10), (os.getpid,), (pow, 3, 2)]
    serial = worker_pool.run_jobs(calls, workers=1)
    spread = worker_pool.run_jobs(calls, workers=2)
    assert serial[0] == spread[0] == 1024 and serial[2] == spread[2] == 9  # results in call order
    assert serial[1] == os.getpid() and spread[1] != os.getpid()  # workers: spawned processes
    assert worker_pool.run_jobs([], workers=2) == []


def test_on_done_sees_each_result_in_the_calling_process_as_it_finishes():
    seen = []
    calls = [(pow, 2, 3), (os.getpid,), (pow, 3, 2)]
    for workers in (1, 2):
        seen.clear()
        out = worker_pool.run_jobs(calls, workers=workers, on_done=lambda i, r: seen.append((i, r, os.getpid())))
        assert sorted(seen)[0][:2] == (0, 8) and sorted(seen)[2][:2] == (2, 9) and len(seen) == 3
        assert {p for *_, p in seen} == {os.getpid()} and dict((i, r) for i, r, _ in seen) == dict(enumerate(out))
    with pytest.raises(ZeroDivisionError):  # an on_done that fails stops the step
        worker_pool.run_jobs(calls, workers=2, on_done=lambda i, r: 1 / 0)


def test_the_workers_serve_the_next_step_until_one_fails_or_the_environment_changes(monkeypatch):
    """The tracking and slow-command steps of notebook 02 run on the same two workers; a failed step stops
    them, and a changed environment (which a spawned process inherits) starts new ones."""
    calls = [(os.getpid,)] * 6
    first = set(worker_pool.run_jobs(calls, workers=2))
    kept = list(worker_pool._POOL.values())
    again = set(worker_pool.run_jobs(calls, workers=2))
    # either worker may serve all six calls of a step (the other still starting): the same pool, and no
    # third process over both steps
    assert list(worker_pool._POOL.values()) == kept and len(kept) == 1
    assert len(first | again) <= 2 and os.getpid() not in first | again
    first |= again
    with pytest.raises(ZeroDivisionError):
        worker_pool.run_jobs([(divmod, 1, 0), (os.getpid,)], workers=2)
    second = set(worker_pool.run_jobs(calls, workers=2))
    assert not second & first
    monkeypatch.setenv("VS_PAPER_TEST_POOL", "1")
    third = set(worker_pool.run_jobs(calls, workers=2))
    assert not third & second
    assert worker_pool.run_jobs([(os.getenv, "VS_PAPER_TEST_POOL")] * 2, workers=2) == ["1", "1"]
    worker_pool.close()
    assert not worker_pool._POOL


def test_the_workers_have_a_group_of_their_own_and_a_failed_step_stops_them_at_once():
    """A kernel's shutdown signals its process group (a kept worker there died with a traceback): the workers
    are outside it. A step that fails while another job runs stops that job's worker too, at once."""
    import time

    pids = set(worker_pool.run_jobs([(os.getpid,)] * 4, workers=2))
    assert all(os.getpgid(p) == p != os.getpgrp() for p in pids)
    t = time.monotonic()
    with pytest.raises(ZeroDivisionError):
        worker_pool.run_jobs([(time.sleep, 60), (divmod, 1, 0)], workers=2)
    assert time.monotonic() - t < 20 and not worker_pool._POOL
    for p in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(p, 0)


def test_kept_workers_end_when_their_process_is_killed(tmp_path):
    """A kernel killed at its shutdown runs no exit handler: its kept workers must end by themselves."""
    import subprocess
    import sys
    import time

    code = ("import os, sys; from vs_paper import worker_pool; "
            "print(*set(worker_pool.run_jobs([(os.getpid,)] * 4, workers=2)), flush=True); os._exit(0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}).stdout.split()
    pids = [int(p) for p in out]
    assert pids
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.2)
    assert not any(_alive(p) for p in pids)


def _alive(pid: int) -> bool:
    """Running (a zombie counts as ended: an orphan is reaped by whatever process 1 is, which in a
    container may never reap it)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def _trials(seed, n=300):
    rng = np.random.default_rng(seed)
    force, angle = rng.uniform(50, 300, n), rng.uniform(0, 2 * np.pi, n)
    return {"force": force, "angle": angle, "success": force + 40 * np.cos(angle) < 220}


def test_push_boundaries_are_fitted_as_each_modes_narrow_dr_jobs_come_in():
    """The push step fits a mode's boundary when its last narrow-DR job is in (beside the other jobs): the
    same boundary, bit for bit, as fitted after all jobs on the trials pooled in seed order."""
    labels = [(dr, mode, seed) for mode in ("A", "B") for seed in (0, 1) for dr in (True, False)] + [("trace",)]
    results = [_trials(i) for i in range(len(labels))]
    fitted = {}
    on_done = pipeline._boundary_fitter(labels[:-1], fitted)
    for i in (4, 0, 3, 1, 8, 6):  # B seed 0 narrow, A seed 0 narrow, A seed 1 off, ..., the trace, B seed 1
        on_done(i, results[i])
        if i == 1:
            assert not fitted  # A's second narrow-DR job (index 2) not in yet
    on_done(2, results[2])
    assert list(fitted) == ["B", "A"]  # in the order they completed; push() writes them in mode order
    for mode, (a, b) in (("A", (0, 2)), ("B", (4, 6))):
        th, r = evaluate.push_boundary(pipeline._pooled([results[a], results[b]]))
        np.testing.assert_array_equal(fitted[mode][0], th)
        np.testing.assert_array_equal(fitted[mode][1], r)
        assert np.isfinite(r).any()


def test_a_failed_recording_comes_back_from_its_worker_and_fails_the_push_step_after_its_tables(tmp_path, monkeypatch):
    """The recording runs among the push trials: its failure is handed back (with its traceback), the jobs
    beside it go on, and the push step writes its tables and figures before it raises."""
    failed, eight = worker_pool.run_jobs([(worker_pool.failure_kept, divmod, 1, 0), (pow, 2, 3)], workers=2)
    assert isinstance(failed, ZeroDivisionError) and "ZeroDivisionError" in failed.job_traceback and eight == 8

    def jobs(calls, workers, desc, weights, unit, on_done):  # the trials made up; the recording's job as it is
        out = [fn(*args) if fn is worker_pool.failure_kept else _trials(i) for i, (fn, *args) in enumerate(calls)]
        for i, r in enumerate(out):
            on_done(i, r)
        return out

    def broken(*args):
        raise OSError("no GL context")

    monkeypatch.setattr(pipeline.worker_pool, "run_jobs", jobs)
    monkeypatch.setattr(pipeline, "_push_recording_args", lambda *a, **k: (broken, tmp_path / "push_clips.gif"))
    monkeypatch.setattr(protocol_jobs, "push_recording_beside", lambda fn, *a: fn(*a))
    with pytest.raises(RuntimeError, match=r"push_clips.gif failed; the push tables .* OSError\('no GL context'\)"):
        pipeline.push(ROOT / "data" / "policies", tmp_path, modes=("PLS",), trace_modes=(), workers=2,
                      recording={})
    for name in ("push_success", "push_success_nodr", "push_success_trials", "push_boundary"):
        assert (tmp_path / "tables" / f"{name}.csv").stat().st_size > 0
    assert not (tmp_path / "push_clips.gif").exists()


def test_vs_paper_workers_sets_the_evaluation_processes(monkeypatch):
    monkeypatch.delenv("VS_PAPER_WORKERS", raising=False)
    assert worker_pool.default_workers() == len(os.sched_getaffinity(0))  # the CPU backend: every usable core
    monkeypatch.setenv("VS_PAPER_WORKERS", "1")
    assert worker_pool.default_workers() == 1
    assert worker_pool.run_jobs([(os.getpid,), (os.getpid,)]) == [os.getpid()] * 2  # in this process
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv("VS_PAPER_WORKERS", bad)
        with pytest.raises(ValueError, match=f"VS_PAPER_WORKERS={bad!r}: an integer >= 1"):
            worker_pool.default_workers()


def test_show_figures_returns_the_pngs_it_shows_and_names_the_missing(tmp_path, capsys):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1])
    fig.savefig(tmp_path / "cot.png")
    plt.close(fig)
    assert pipeline.show_figures(tmp_path, "cot", "tracking_error") == [tmp_path / "cot.png"]
    assert "tracking_error.png" in capsys.readouterr().out
