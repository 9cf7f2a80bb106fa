"""The notebooks' typed parameters: declared once, listed by papermill, checked before any work."""
import os
import subprocess
import sys
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parent.parent


NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.py"))


def test_papermill_lists_every_declared_parameter_with_its_type(tmp_path):
    import jupytext
    import papermill

    from vs_paper import notebook_params

    assert len(NOTEBOOKS) == 6
    for nb in NOTEBOOKS:
        declared = notebook_params.declared_parameters(nb.stem)
        path = tmp_path / f"{nb.stem}.ipynb"
        jupytext.write(jupytext.read(nb), path)
        listed = papermill.inspect_notebook(str(path))
        assert list(listed) == list(declared) and len(declared) >= 2, nb.name
        for name, hint in declared.items():
            assert listed[name]["inferred_type_name"] == notebook_params._type_name(hint), (nb.name, name)


def test_every_notebook_hands_each_parameter_to_notebook_params():
    """So each one is checked before the notebook does any work: one call of
    ``vs_paper.notebook_params.notebook_params``, imported by that name."""
    import ast

    from vs_paper import notebook_params

    for nb in NOTEBOOKS:
        tree = ast.parse(nb.read_text())
        assert any(isinstance(n, ast.ImportFrom) and n.module == "vs_paper.notebook_params"
                   and [a.name for a in n.names] == ["notebook_params"] for n in ast.walk(tree)), nb.name
        calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
                 and getattr(n.func, "id", None) == "notebook_params"]
        assert len(calls) == 1, nb.name
        (call,) = calls
        passed = {"smoke"} | {k.arg for k in call.keywords}
        declared = set(notebook_params.declared_parameters(nb.stem))
        assert [a.id for a in call.args[1:]] == ["smoke"] and passed == declared, nb.name


@pytest.mark.parametrize("notebook, given, message", [
    ("03_push", {"modes": "PLS"}, "03_push parameter modes = 'PLS' (str): the notebook declares Optional[list[str]] "
                                  "(papermill -p passes a single value: give a list with -y"),
    ("03_push", {"n_trials": "abc"}, "03_push parameter n_trials = 'abc' (str): the notebook declares Optional[int]"),
    ("03_push", {"n_trials": 0}, "03_push parameter n_trials = 0: want an integer >= 1"),
    ("03_push", {"batch": 2.5}, "03_push parameter batch = 2.5 (float)"),
    ("02_tracking", {"modes": ["PLS", "PLX"]}, "02_tracking parameter modes: 'PLX' is not a known policy and has no folder"),
    ("02_tracking", {"modes": []}, "02_tracking parameter modes: empty"),
    ("02_tracking", {"seconds": -1.0}, "02_tracking parameter seconds = -1.0: want a number of seconds > 0"),
    ("05_sim2real_export", {"video": "yes"}, "05_sim2real_export parameter video = 'yes'"),
    ("01_train", {"mode": "PLX"}, "01_train parameter mode: 'PLX' is not a known mode"),
    ("01_train", {"seed": -1}, "01_train parameter seed = -1"),
    ("01_train", {"overrides": "lr=1"}, "01_train parameter overrides = 'lr=1' (str): the notebook declares dict"),
    ("06_report", {"smoke": "True"}, "06_report parameter smoke = 'True' (str): the notebook declares bool"),
])
def test_bad_notebook_parameters_are_errors_naming_them(notebook, given, message):
    from vs_paper.notebook_params import notebook_params

    smoke = given.pop("smoke", False)
    with pytest.raises(ValueError) as e:
        notebook_params(notebook, smoke, **given)
    assert message in str(e.value)


def test_good_notebook_parameters_pass_in_their_declared_types():
    from vs_paper import paper
    from vs_paper.notebook_params import notebook_params

    p = notebook_params("02_tracking", False, modes=["PLS", "PLS_blind"], seconds=2)
    assert p.modes == ("PLS", "PLS_blind") and p.seconds == 2.0 and isinstance(p.seconds, float)
    assert notebook_params("03_push", True, modes=None).modes == paper.MODES


def test_a_string_for_a_list_stops_the_notebook_before_any_work(tmp_path):
    """`-p modes PLS` used to run 03_push on the modes 'P', 'L', 'S', print "no trained policy" and exit 0."""
    import jupytext

    src = tmp_path / "03.in.ipynb"
    jupytext.write(jupytext.read(ROOT / "notebooks" / "03_push.py"), src)
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_notebook.py"), "--cwd", str(ROOT), "-k", "python3",
                        str(src), str(tmp_path / "03.ipynb"), "-p", "smoke", "True", "-p", "modes", "PLS"],
                       capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode != 0
    assert "03_push parameter modes = 'PLS' (str)" in r.stdout + r.stderr
    assert "push trials" not in r.stderr  # stopped in its first code cell, before any trial
