"""scripts/run_notebook.py: progress on the console, parameters checked before the kernel starts, SIGTERM stops
the kernel and its workers."""
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import load_module

ROOT = Path(__file__).resolve().parent.parent


def test_jobs_report_done_over_total_on_stderr(capsys):
    from vs_paper import worker_pool

    calls = [(pow, 2, k) for k in range(3)] + [(abs, -1)]
    assert worker_pool.run_jobs(calls, workers=1, desc="push trials", weights=[16, 16, 16, 0], unit="trials") == \
        [1, 2, 4, 1]
    err = capsys.readouterr().err
    assert "push trials: 100% 48/48 trials [00:00 elapsed, 00:00 to go, 4/4 jobs]" in err


def test_run_notebook_shows_the_notebooks_stderr_and_no_kernel_warning(tmp_path):
    import nbformat

    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                           "language": "python"}})
    nb.cells = [nbformat.v4.new_code_cell("x = 1", metadata={"tags": ["parameters"]}),
                nbformat.v4.new_code_cell("import sys\nprint('trials 3/4', file=sys.stderr)\nprint('table', x)")]
    nbformat.write(nb, tmp_path / "in.ipynb")
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_notebook.py"), "-k", "python3",
                        str(tmp_path / "in.ipynb"), str(tmp_path / "out.ipynb"), "-p", "x", "2"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "trials 3/4" in r.stderr and "out.ipynb: ran in" in r.stderr
    assert "without encryption" not in r.stderr + r.stdout and "Executing:" not in r.stderr
    out = nbformat.read(tmp_path / "out.ipynb", as_version=4)
    assert any("table 2" in o.get("text", "") for o in out.cells[-1].outputs)  # the notebook keeps its outputs


def test_run_notebook_starts_without_papermills_optional_imports():
    """gcsfs and rfc3987_syntax are installed (the lock has them) but the runner does not load them: its
    start-up is about 3 s shorter per notebook (the notebook run above still validates and writes)."""
    code = ("import importlib.util, runpy, sys\n"
            "m = runpy.run_path(sys.argv[1])\n"
            "assert all(importlib.util.find_spec(n) for n in m['SKIPPED_IMPORTS']), 'not installed'\n"
            "sys.argv = ['run_notebook.py', '--help']\n"
            "try:\n    m['main']()\nexcept SystemExit:\n    pass\n"
            "print([n for n in m['SKIPPED_IMPORTS'] if sys.modules.get(n) is not None], 'papermill' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code, str(ROOT / "scripts" / "run_notebook.py")], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == "[] True"


def test_run_notebook_refuses_an_unknown_parameter_before_the_kernel_starts(tmp_path, capsys):
    """A misspelt parameter (-p, -y or -f) is an error naming the closest declared one, before any cell runs
    (papermill alone warns and runs the notebook's full default job)."""
    import time

    import nbformat

    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                           "language": "python"}})
    nb.cells = [nbformat.v4.new_code_cell("n_trials = 1\nmodes = None", metadata={"tags": ["parameters"]}),
                nbformat.v4.new_code_cell(f"open({str(tmp_path / 'ran')!r}, 'w').write('x')")]
    nbformat.write(nb, tmp_path / "in.ipynb")
    (tmp_path / "p.yaml").write_text("modes: [PLS]\nmode: PLS\n")
    base = [sys.executable, str(ROOT / "scripts" / "run_notebook.py"), "-k", "python3", str(tmp_path / "in.ipynb"),
            str(tmp_path / "out.ipynb")]
    # the command line once (exit status 2, no kernel), then the same check in this process for -y and -f
    t0 = time.time()
    r = subprocess.run(base + ["-p", "n_trails", "10"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "declares no parameter 'n_trails' (did you mean 'n_trials'?)" in r.stderr
    assert "its parameters: n_trials, modes" in r.stderr and time.time() - t0 < 60
    script = load_module(ROOT / "scripts" / "run_notebook.py")
    for extra, bad, hint in ((["-p", "n_trials", "2", "-y", "{modess: [PLS]}"], "modess", "modes"),
                             (["-f", str(tmp_path / "p.yaml")], "mode", "modes")):
        with pytest.raises(SystemExit) as stop:
            script.check_parameters(base[2:] + extra)
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert f"declares no parameter {bad!r} (did you mean {hint!r}?)" in err and "its parameters: n_trials, modes" in err
    assert not (tmp_path / "ran").exists() and not (tmp_path / "out.ipynb").exists()
    r = subprocess.run(base + ["-p", "n_trials", "2", "-y", "modes: [PLS]"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "ran").exists()


def test_run_notebook_stopped_by_sigterm_stops_the_kernel_and_its_workers(tmp_path):
    """``timeout`` or a cancelled job sends SIGTERM: the kernel and the processes it started (the trials'
    workers) must not keep running after the runner is gone."""
    import nbformat
    import psutil

    pid_file = tmp_path / "worker.pid"
    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                           "language": "python"}})
    nb.cells = [nbformat.v4.new_code_cell(
        "import subprocess, sys, time\n"
        "w = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(300)'])\n"
        f"open({str(pid_file)!r}, 'w').write(str(w.pid))\n"
        "time.sleep(300)")]
    nbformat.write(nb, tmp_path / "in.ipynb")
    runner = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "run_notebook.py"), "-k", "python3",
                               str(tmp_path / "in.ipynb"), str(tmp_path / "out.ipynb")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(1200):
            if pid_file.exists() and pid_file.read_text():
                break
            time.sleep(0.1)
        worker = psutil.Process(int(pid_file.read_text()))
        kernel = worker.parent()
        runner.send_signal(signal.SIGTERM)
        _, err = runner.communicate(timeout=60)
        assert runner.returncode == 128 + signal.SIGTERM and "stopped by signal" in err
        gone, alive = psutil.wait_procs([worker, kernel], timeout=10)
        assert not alive, f"still running after the runner: {alive}"
    finally:
        runner.kill()
        if pid_file.exists() and pid_file.read_text() and psutil.pid_exists(int(pid_file.read_text())):
            psutil.Process(int(pid_file.read_text())).kill()  # a failed run leaves no sleeper behind


def test_run_notebook_converts_a_notebook_source_beside_the_output(tmp_path):
    """A jupytext ``.py`` input (notebooks/*.py) is converted in the script's process to ``<output>.in.ipynb``
    and papermill is handed that; an ``.ipynb`` input and the values of options are left alone."""
    import nbformat

    script = load_module(ROOT / "scripts" / "run_notebook.py")
    src = ROOT / "notebooks" / "03_push.py"
    out = tmp_path / "out" / "03_push.ipynb"
    argv = ["--cwd", "x.py", "--inject-paths", "-k", "python3", str(src), str(out), "-p", "script", "a.py", "-y",
            "modes: [PLS]", "--autosave-cell-every", "10"]
    assert [argv[i] for i in script.positionals(argv)] == [str(src), str(out)]
    got = script.convert_source(argv)
    dest = tmp_path / "out" / "03_push.in.ipynb"
    assert got == [*argv[:5], str(dest), *argv[6:]]
    nb = nbformat.read(dest, as_version=4)
    assert any("parameters" in c.metadata.get("tags", []) for c in nb.cells)
    assert sorted(p.name for p in dest.parent.iterdir()) == ["03_push.in.ipynb"]  # no temporary file left
    ipynb = ["-k", "python3", str(dest), str(out)]
    assert script.convert_source(ipynb) == ipynb
    with pytest.raises(SystemExit, match="no notebook source .*nope.py"):
        script.convert_source(["-k", "python3", str(tmp_path / "nope.py"), str(out)])
    with pytest.raises(SystemExit, match="needs an output notebook"):
        script.convert_source([str(src)])
