"""pipeline helpers: evaluation jobs spread over processes."""
import os

import pytest

from vs_paper import pipeline


def test_pipeline_jobs_run_in_other_processes_in_order():
    calls = [(pow, 2, 10), (os.getpid,), (pow, 3, 2)]
    serial = pipeline._run_jobs(calls, workers=1)
    spread = pipeline._run_jobs(calls, workers=2)
    assert serial[0] == spread[0] == 1024 and serial[2] == spread[2] == 9  # results in call order
    assert serial[1] == os.getpid() and spread[1] != os.getpid()  # workers: spawned processes
    assert pipeline._run_jobs([], workers=2) == []


def test_vs_paper_workers_sets_the_evaluation_processes(monkeypatch):
    monkeypatch.delenv("VS_PAPER_WORKERS", raising=False)
    assert pipeline.default_workers() == len(os.sched_getaffinity(0))  # the CPU backend: every usable core
    monkeypatch.setenv("VS_PAPER_WORKERS", "1")
    assert pipeline.default_workers() == 1
    assert pipeline._run_jobs([(os.getpid,), (os.getpid,)]) == [os.getpid()] * 2  # in this process
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv("VS_PAPER_WORKERS", bad)
        with pytest.raises(ValueError, match=f"VS_PAPER_WORKERS={bad!r}: an integer >= 1"):
            pipeline.default_workers()


def test_show_figures_returns_the_pngs_it_shows_and_names_the_missing(tmp_path, capsys):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1])
    fig.savefig(tmp_path / "cot.png")
    plt.close(fig)
    assert pipeline.show_figures(tmp_path, "cot", "tracking_error") == [tmp_path / "cot.png"]
    assert "tracking_error.png" in capsys.readouterr().out
