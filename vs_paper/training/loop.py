"""The training loop's driver: when to reset, checkpoint and stop, defined once for ``train`` and
``train_many`` (docs/model.md §9.4).

:func:`drive` knows nothing of PPO, JAX or the policy folder: the caller hands it "one iteration",
"record its metrics", "full reset" and "save a checkpoint" as callables over a state it does not look into.
Iterations are counted across resumes (a run resumed at iteration 30 runs 31, 32, ...), and so is the
cadence: with ``full_reset_every = checkpoint_every = 50`` the envs reset before iterations 51, 101, ...
and checkpoints are written after 50, 100, ..., whatever iteration the run was resumed at.
"""
from __future__ import annotations

import signal
import sys
import threading
import time
from typing import Any, Callable, Mapping


class StopFlag:
    """``.set`` turns True on SIGTERM (a detached job told to stop) or SIGINT (Ctrl-C, a notebook's
    interrupt), so the loop checkpoints after the current iteration and returns instead of dying
    mid-write. A second SIGINT before that raises KeyboardInterrupt (no checkpoint of the iteration in
    flight; the files on disk stay whole: every write is atomic). Only where a handler can be installed
    (the main thread); else a no-op. The handlers before are restored on exit."""

    def __init__(self):
        self.set, self._old = False, {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._old[sig] = signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, frame):
        if self.set and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.set = True
        print(f"\n{signal.Signals(signum).name}: checkpointing after this iteration, then stopping"
              + (" (Ctrl-C again: stop now, without that checkpoint)" if signum == signal.SIGINT else ""),
              file=sys.stderr, flush=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}


def drive(state: Any, start: int, cfg, iterate: Callable[[Any], tuple[Any, Any]],
          record: Callable[[int, Any, float, float], Mapping[str, str] | None],
          reset: Callable[[Any], Any], save: Callable[[int, Any], None] | None = None,
          on_iteration: Callable[[int, Any], bool] | None = None,
          progress: str | None = None) -> tuple[Any, int, float]:
    """Run iterations ``start + 1 .. cfg.num_iterations``; returns ``(state, last iteration, wall_s)``.

    ``cfg``: anything with the :class:`~vs_paper.config.TrainConfig` fields ``num_iterations``,
    ``full_reset_every`` (0: never), ``checkpoint_every`` and ``time_budget_s`` [s] (None: no budget).

    * ``reset(state) -> state``: a full reset of every env, once before the first iteration (a resumed
      run too) and before iteration ``it + 1`` whenever ``it`` is a multiple of ``full_reset_every``.
    * ``iterate(state) -> (state, metrics)``: one iteration.
    * ``record(it, metrics, wall_s, dt)``: keep iteration ``it``'s metrics (``wall_s`` [s] since the loop
      began, ``dt`` [s] this iteration's own time); returns the progress bar's postfix, or None.
    * ``on_iteration(it, state) -> bool``: runs after ``record``; True stops the run after ``it``. Its own
      time counts in the next ``wall_s``, not in the next ``dt``.
    * ``save(it, state)``: a checkpoint after iteration ``it`` when ``it`` is a multiple of
      ``checkpoint_every``, after the last iteration, and when the run stops early.

    The run stops early, after the current iteration and with a checkpoint, when ``time_budget_s`` has
    passed, on SIGTERM or SIGINT (:class:`StopFlag`), or when ``on_iteration`` returns True.
    ``progress``: a text progress bar on stderr with this description; None: none.
    """
    if start < cfg.num_iterations:
        state = reset(state)  # before the clock starts: its compile time is no iteration's
    bar = None
    if progress is not None:
        from tqdm.std import tqdm  # text on stderr: tqdm.auto warns in a kernel without ipywidgets

        bar = tqdm(total=cfg.num_iterations, initial=start, desc=progress, unit="it")
    t0 = t_last = time.time()
    it = start
    try:
        with StopFlag() as stop:
            while it < cfg.num_iterations:
                if it > start and cfg.full_reset_every and it % cfg.full_reset_every == 0:
                    state = reset(state)
                state, metrics = iterate(state)
                it += 1
                now = time.time()
                postfix = record(it, metrics, now - t0, now - t_last)
                t_last = now
                if bar is not None:
                    bar.update(1)
                    if postfix:
                        bar.set_postfix(postfix)
                stop_now = (cfg.time_budget_s is not None and now - t0 > cfg.time_budget_s) or stop.set
                if on_iteration is not None:
                    stop_now = bool(on_iteration(it, state)) or stop_now
                    t_last = time.time()  # the callback's time is not the next iteration's
                if save is not None and (it % cfg.checkpoint_every == 0 or it == cfg.num_iterations or stop_now):
                    save(it, state)
                if stop_now:
                    break
    finally:
        if bar is not None:
            bar.close()
    return state, it, time.time() - t0
