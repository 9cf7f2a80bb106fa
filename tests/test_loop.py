"""The training loop's driver: reset and checkpoint cadence (counted across resumes), the time budget,
SIGTERM/SIGINT and ``on_iteration``, with fake iterations (no JAX); and ``train`` and ``train_many`` both
hand their loop to it with the run's cadence."""
import dataclasses
import os
import signal

import pytest

from vs_paper.training import loop
from vs_paper.config import TrainConfig

CFG = TrainConfig(num_iterations=7, full_reset_every=3, checkpoint_every=2)


class Fake:
    """Fake iteration callables that log what the driver asks for; each iteration takes ``dt`` seconds
    of a fake clock, ``on_iteration`` ``dt_callback`` seconds."""

    def __init__(self, monkeypatch, dt=10.0, dt_callback=0.0, stop_at=None, during=None):
        self.log, self.rows, self.now = [], [], 0.0
        self.dt, self.dt_callback, self.stop_at, self.during = dt, dt_callback, stop_at, during
        monkeypatch.setattr(loop.time, "time", lambda: self.now)

    def reset(self, state):
        self.log.append("reset")
        return state

    def iterate(self, state):
        self.now += self.dt
        if self.during is not None:
            self.during(state + 1)
        return state + 1, {"x": state + 1}

    def record(self, it, m, wall_s, dt):
        assert m == {"x": it}
        self.log.append(it)
        self.rows.append((it, wall_s, dt))
        return {"it": str(it)}

    def save(self, it, state):
        assert state == it
        self.log.append(f"save {it}")

    def on_iteration(self, it, state):
        self.now += self.dt_callback
        self.log.append(f"on {it}")
        return it == self.stop_at

    def drive(self, start, cfg=CFG, save=True, on_iteration=True):
        return loop.drive(start, start, cfg, self.iterate, self.record, self.reset,
                          save=self.save if save else None, on_iteration=self.on_iteration if on_iteration else None)


def test_reset_and_checkpoint_cadence_fresh_and_resumed(monkeypatch):
    f = Fake(monkeypatch)
    assert f.drive(0, on_iteration=False) == (7, 7, 70.0)
    # a full reset before the first iteration and after every 3rd; a checkpoint after every 2nd and the last
    assert f.log == ["reset", 1, 2, "save 2", 3, "reset", 4, "save 4", 5, 6, "save 6", "reset", 7, "save 7"]
    assert f.rows == [(it, 10.0 * it, 10.0) for it in range(1, 8)]
    # resumed at 4: the same iterations reset and checkpoint (counted across resumes), plus the resume's reset
    f = Fake(monkeypatch)
    assert f.drive(4, on_iteration=False)[1] == 7
    assert f.log == ["reset", 5, 6, "save 6", "reset", 7, "save 7"]
    # nothing left to do: no reset, no iteration, no checkpoint
    f = Fake(monkeypatch)
    assert f.drive(7)[1] == 7 and f.log == []
    # no folder (save None) and no resets (full_reset_every 0)
    f = Fake(monkeypatch)
    assert f.drive(0, dataclasses.replace(CFG, num_iterations=3, full_reset_every=0), save=False)[1] == 3
    assert f.log == ["reset", 1, "on 1", 2, "on 2", 3, "on 3"]


def test_on_iteration_true_stops_with_a_checkpoint_and_its_time_is_no_iterations(monkeypatch):
    f = Fake(monkeypatch, dt_callback=5.0, stop_at=3)
    state, it, wall = f.drive(0)
    assert (state, it, wall) == (3, 3, 45.0)
    assert f.log == ["reset", 1, "on 1", 2, "on 2", "save 2", 3, "on 3", "save 3"]
    assert f.rows == [(1, 10.0, 10.0), (2, 25.0, 10.0), (3, 40.0, 10.0)]  # wall_s has it, dt not


def test_time_budget_stops_after_the_iteration_that_passes_it(monkeypatch):
    f = Fake(monkeypatch)
    assert f.drive(0, dataclasses.replace(CFG, time_budget_s=25.0), on_iteration=False)[1] == 3
    assert f.log == ["reset", 1, 2, "save 2", 3, "save 3"]
    # on a resume the budget counts from the resume
    f = Fake(monkeypatch)
    assert f.drive(1, dataclasses.replace(CFG, time_budget_s=15.0), on_iteration=False)[1] == 3
    assert f.log == ["reset", 2, "save 2", 3, "save 3"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_after_the_current_iteration_with_a_checkpoint(monkeypatch, sig, capsys):
    before = signal.getsignal(sig)
    f = Fake(monkeypatch, during=lambda it: it == 5 and os.kill(os.getpid(), sig))
    assert f.drive(4)[1] == 5
    assert f.log == ["reset", 5, "on 5", "save 5"]  # on_iteration still sees the iteration
    assert signal.getsignal(sig) is before  # the caller's handler again
    assert "checkpointing after this iteration" in capsys.readouterr().err


def test_a_second_ctrl_c_stops_at_once_without_a_checkpoint(monkeypatch):
    before = signal.getsignal(signal.SIGINT)

    def twice(it):
        if it == 2:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)

    f = Fake(monkeypatch, during=twice)
    with pytest.raises(KeyboardInterrupt):
        f.drive(0)
    assert f.log == ["reset", 1, "on 1"]  # iteration 2 never recorded, no checkpoint
    assert signal.getsignal(signal.SIGINT) is before


def test_train_and_train_many_hand_their_loop_to_the_driver(monkeypatch, tmp_path):
    """Both entry points call :func:`loop.drive` with the run's config and start, a checkpoint writer and
    the caller's ``on_iteration`` (so the cadence tested above is theirs); stopped there, before anything
    is compiled."""
    from test_ppo import ReachEnv

    from vs_paper.training import trainer
    from vs_paper.env import EnvConfig

    calls = []

    class Stop(Exception):
        pass

    def spy(state, start, cfg, iterate, record, reset, save=None, on_iteration=None, progress=None):
        calls.append((start, cfg, save is not None, on_iteration is not None, progress))
        raise Stop

    monkeypatch.setattr(loop, "drive", spy)
    cfg = TrainConfig(num_envs=4, unroll_length=4, num_iterations=5, num_minibatches=2, hidden=8, n_blocks=1,
                      checkpoint_every=2, full_reset_every=3, time_budget_s=60.0)
    with pytest.raises(Stop):
        trainer.train("toy", None, cfg, out_dir=tmp_path / "one", progress=True, env=ReachEnv(),
                    on_iteration=lambda it, p: False)
    with pytest.raises(Stop):
        trainer.train_many(["P20", "PLS_blind"], EnvConfig(), cfg, tmp_path / "many", progress=True,
                         on_iteration=lambda it, p: False)
    with pytest.raises(Stop):
        trainer.train("toy", None, cfg, out_dir=None, progress=False, env=ReachEnv())
    assert calls == [(0, cfg, True, True, "train toy"), (0, cfg, True, True, "train 2 policies"),
                     (0, cfg, False, False, None)]
