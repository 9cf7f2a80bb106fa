"""The processes the evaluation steps spread their jobs over (:func:`run_jobs`), kept from one step to the
next of a process (the tracking and slow-command steps of notebook 02 share two).

A worker is a spawned process (not forked: a forked child of a process that has started XLA's threads can
deadlock) in a process group of its own. A notebook's kernel is shut down with signals to its process
group (its manager's SIGINT, then ipykernel's SIGTERM to every child in the group, retried until none is
left): a kept worker in that group would die there with a traceback, and the kernel, waiting for it to
be reaped, would be terminated before its exit handlers run. Outside the group the workers are stopped
by this process: at its exit (:func:`close`), or at once when a step fails or is interrupted (the workers
terminated, the step raises). Where this process dies, its workers end too.
"""
from __future__ import annotations

import atexit
import os
import sys

from tqdm.std import tqdm

#: progress line of a step: what is done of how many, elapsed and remaining time (no bar: it reads the same
#: in a log file as on a terminal)
BAR = "{desc}: {percentage:3.0f}% {n_fmt}/{total_fmt} {unit} [{elapsed} elapsed, {remaining} to go{postfix}]"

#: the pool of this process's last step, kept for its next one; key: what a spawned worker inherits
_POOL: dict = {}


def default_workers() -> int:
    """Processes for the evaluation steps: the usable CPU cores on the CPU backend, else 1 (one GPU).

    One XLA:CPU process runs an MJX rollout on about one core (measured on 2 cores: 1.0 core, and two
    processes side by side ≈ 1.85× the trials per second), so the push and tracking steps spread their
    independent jobs over processes. ``$VS_PAPER_WORKERS`` (an integer >= 1) sets the number instead,
    e.g. 1 where other processes fill the cores already (the smoke pipeline in ``make test``).
    """
    given = os.environ.get("VS_PAPER_WORKERS", "").strip()
    if given:
        if not given.isdigit() or int(given) < 1:
            raise ValueError(f"VS_PAPER_WORKERS={given!r}: an integer >= 1 (processes for the evaluation steps)")
        return int(given)
    import jax

    if jax.default_backend() != "cpu":
        return 1
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def _start() -> None:
    """A worker's start: a process group of its own (the module doc says why), and a thread that ends the
    worker when this process is gone however it went (killed, or shut down before its exit handlers:
    a kept worker otherwise waits for its next job for ever, since it holds its job queue's both ends)."""
    import multiprocessing
    import threading

    os.setpgrp()
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_end_with, args=(parent.sentinel,), daemon=True).start()


def _end_with(sentinel) -> None:
    from multiprocessing.connection import wait

    wait([sentinel])
    os._exit(0)


def pool(workers: int):
    """A process pool of ``workers`` spawned processes: the one the last step used where it has as many
    workers and this process's environment and ``sys.path`` are as they were when it started them (what
    a spawned process inherits)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    key = (workers, tuple(sorted(os.environ.items())), tuple(sys.path))
    if key not in _POOL:
        close()
        _POOL[key] = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_start)
    return _POOL[key]


def close(now: bool = False) -> None:
    """Stop the kept workers: jobs not started are cancelled, running ones end first, or are terminated
    with their workers where ``now``. Also run at this process's exit, while the modules the pool's own
    clean-up needs are still there."""
    for ex in _POOL.values():
        if now:  # the pool's own record of its processes (no public one); the pool then finds them gone
            for p in list((getattr(ex, "_processes", None) or {}).values()):
                p.terminate()
        ex.shutdown(wait=True, cancel_futures=True)
    _POOL.clear()


atexit.register(close)


def failure_kept(fn, *args):
    """``fn(*args)``, or the exception it raised, returned with its traceback as text (``job_traceback``; a
    traceback does not pickle): for a call of :func:`run_jobs` whose failure must not stop the calls beside
    it (a failed call otherwise stops its step)."""
    try:
        return fn(*args)
    except Exception as e:  # noqa: BLE001 - handed back to the caller, which raises it
        import traceback

        e.job_traceback = traceback.format_exc()
        return e


def run_jobs(calls: list, workers: int | None = None, desc: str = "", weights: list | None = None,
             unit: str = "jobs", on_done=None) -> list:
    """``[fn(*args) for fn, *args in calls]``, on ``workers`` (default :func:`default_workers`) spawned
    processes when more than one.

    Each ``fn`` must be importable (a module-level function, e.g. of :mod:`vs_paper.protocol_jobs`) and its
    result picklable. A call's result does not depend on the process that runs it (the same program on the
    same inputs), so the order of ``calls`` only matters for load balance: put the longest first. The
    processes stay for this process's next call (:func:`pool`); a failed call stops them. A progress
    bar (stderr) counts the calls as they finish (``unit``: what one call is, plural), or ``weights`` of
    them in ``unit`` (e.g. each push job's trials), with the elapsed and remaining time. ``on_done(i,
    result)``, if given, runs in this process as call ``i`` finishes (in the order they finish), while the
    workers go on.
    """
    workers = default_workers() if workers is None else int(workers)
    workers = min(workers, len(calls))
    weights = [1] * len(calls) if weights is None else list(weights)
    bar = tqdm(total=sum(weights), desc=desc if workers <= 1 else f"{desc} ({workers} processes)", unit=unit,
               file=sys.stderr, mininterval=1.0, bar_format=BAR)

    def done(i, k, result):
        if weights != [1] * len(calls):
            bar.set_postfix_str(f"{k}/{len(calls)} jobs", refresh=False)
        bar.update(weights[i])
        if on_done is not None:
            on_done(i, result)

    try:
        if workers <= 1:
            out = []
            for i, (fn, *args) in enumerate(calls):
                out.append(fn(*args))
                done(i, i + 1, out[-1])
            return out
        from concurrent.futures import as_completed

        ex = pool(workers)
        futures = [ex.submit(*call) for call in calls]
        index = {f: i for i, f in enumerate(futures)}
        try:
            for k, f in enumerate(as_completed(futures), start=1):
                # a failed job (or on_done) stops the step now, not after the others
                done(index[f], k, f.result())
        except BaseException:  # a failed job or on_done, an interrupt: the others are stopped too
            close(now=True)
            raise
        return [f.result() for f in futures]
    finally:
        bar.close()
