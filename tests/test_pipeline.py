"""pipeline helpers: evaluation jobs spread over processes."""
import os

from vs_paper import pipeline


def test_pipeline_jobs_run_in_other_processes_in_order():
    calls = [(pow, 2, 10), (os.getpid,), (pow, 3, 2)]
    serial = pipeline._run_jobs(calls, workers=1)
    spread = pipeline._run_jobs(calls, workers=2)
    assert serial[0] == spread[0] == 1024 and serial[2] == spread[2] == 9  # results in call order
    assert serial[1] == os.getpid() and spread[1] != os.getpid()  # workers: spawned processes
    assert pipeline._run_jobs([], workers=2) == []
