"""Every policy-folder file is written through a rename, and SIGINT checkpoints: an interrupted run loses
nothing."""
import dataclasses
import os
import signal
from pathlib import Path

import jax
import pytest
from test_ppo import ReachEnv

from vs_paper import checkpoint, metrics
from vs_paper.training import trainer
from vs_paper.config import TrainConfig

ROOT = Path(__file__).resolve().parent.parent
TOY = TrainConfig(num_envs=4, unroll_length=4, num_iterations=3, num_minibatches=2, hidden=8, n_blocks=1,
                  checkpoint_every=100)


def test_every_policy_folder_file_is_written_through_a_rename(tmp_path, monkeypatch):
    """All files a run leaves are written to a temporary file first and renamed over the real one."""
    renamed = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda a, b: renamed.append(Path(b).relative_to(tmp_path)) or real(a, b))
    trainer.train("toy", None, dataclasses.replace(TOY, checkpoint_every=2), out_dir=tmp_path, progress=False,
                env=ReachEnv())
    written = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    assert written == {Path(n) for n in ("params.npz", "env_config.json", "train_config.json", "meta.json",
                                         "metrics.csv", "checkpoints/ckpt_000002.npz", "checkpoints/ckpt_000003.npz")}
    assert written <= set(renamed)
    assert renamed.count(Path("metrics.csv")) == 3  # one rename per iteration's row


class IntEnv(ReachEnv):
    """ReachEnv that sends SIGINT to this process (Ctrl-C) from inside the first step of its run."""

    def __init__(self):
        self.sent = False

    def step(self, s, a):
        def kill(n):
            if int(n) == 0 and not self.sent:
                self.sent = True
                os.kill(os.getpid(), signal.SIGINT)

        jax.debug.callback(kill, s.info["n"])
        return super().step(s, a)


def test_sigint_checkpoints_and_an_interrupted_resume_loses_nothing(tmp_path, monkeypatch):
    before = signal.getsignal(signal.SIGINT)
    cfg = dataclasses.replace(TOY, num_iterations=50)
    res = trainer.train("toy", None, cfg, out_dir=tmp_path, progress=False, env=IntEnv())
    assert res.iterations == 1 and (tmp_path / "checkpoints" / "ckpt_000001.npz").is_file()  # not a traceback
    assert signal.getsignal(signal.SIGINT) is before
    trainer.train("toy", None, dataclasses.replace(cfg, num_iterations=3), out_dir=tmp_path, resume=True,
                progress=False, env=ReachEnv())
    # a run cut off after its metrics but before its checkpoint: rows 4-5 past the checkpoint at 3
    for it in (4, 5):
        metrics.append_metrics(tmp_path, {**metrics.read_metrics(tmp_path)[-1], "iteration": it}, first=False)
    snapshot = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    # interrupted at its start: Ctrl-C lands while the resume drops rows 4-5 from metrics.csv
    real = os.replace

    def ctrl_c(a, b):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        trainer.train("toy", None, dataclasses.replace(cfg, num_iterations=6), out_dir=tmp_path, resume=True,
                    progress=False, env=ReachEnv())
    monkeypatch.setattr(os, "replace", real)
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == snapshot  # nothing lost or half-written
    # interrupted during its first iteration: checkpoints that one, keeps every row
    res = trainer.train("toy", None, dataclasses.replace(cfg, num_iterations=6), out_dir=tmp_path, resume=True,
                      progress=False, env=IntEnv())
    assert res.iterations == 4
    rows = metrics.read_metrics(tmp_path)
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4] and checkpoint.read_meta(tmp_path)["iterations"] == 4
    old = snapshot[tmp_path / "metrics.csv"].splitlines(keepends=True)
    assert (tmp_path / "metrics.csv").read_bytes().startswith(b"".join(old[:4]))  # rows 1-3 byte for byte
    res = trainer.train("toy", None, dataclasses.replace(cfg, num_iterations=6), out_dir=tmp_path, resume=True,
                      progress=False, env=ReachEnv())
    assert res.iterations == 6 and [r["iteration"] for r in metrics.read_metrics(tmp_path)] == [1, 2, 3, 4, 5, 6]
    assert not list(tmp_path.rglob("*.tmp"))
