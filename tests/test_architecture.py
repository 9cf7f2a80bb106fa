"""The package's shape: its modules import each other without a circle, and the light ones import
without MuJoCo."""
import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "vs_paper"


def import_graph(pkg: Path = PKG) -> dict[str, set[str]]:
    """``{module: vs_paper modules it imports}`` from the AST of ``pkg/*.py``, imports inside functions
    (lazy ones) included. The package ``__init__`` is left out: every submodule import runs it, so its
    own imports are checked by :func:`test_package_init_imports_nothing_heavy` instead."""
    mods = {p.stem for p in pkg.glob("*.py")} - {"__init__"}
    graph = {}
    for path in sorted(pkg.glob("*.py")):
        if path.stem == "__init__":
            continue
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                # a relative import (``from . import x``, ``from .x import y``) is one inside vs_paper
                base = "vs_paper" + (f".{node.module}" if node.module else "") if node.level else node.module or ""
                if base == "vs_paper":  # from vs_paper import checkpoint, paper
                    deps |= {a.name for a in node.names if a.name in mods}
                elif base.startswith("vs_paper."):
                    deps.add(base.split(".")[1])
            elif isinstance(node, ast.Import):
                deps |= {a.name.split(".")[1] for a in node.names if a.name.startswith("vs_paper.")}
        graph[path.stem] = deps - {path.stem}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` as ``[a, b, ..., a]``, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return path[path.index(d):] + [d]
            if d not in state and (c := visit(d)):
                return c
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (c := visit(m)):
            return c
    return None


def test_find_cycle_finds_a_circle_through_a_lazy_import(tmp_path):
    (tmp_path / "a.py").write_text("from vs_paper import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from vs_paper.c import x\n")
    (tmp_path / "c.py").write_text("import vs_paper.a\n")
    (tmp_path / "d.py").write_text("from vs_paper import paper\n")
    g = import_graph(tmp_path)
    assert g == {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}
    assert find_cycle(g) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_vs_paper_import_graph_has_no_cycle():
    g = import_graph()
    assert {"train", "checkpoint", "report", "pipeline", "config"} <= set(g)  # it read the real package
    assert "checkpoint" in g["many"] and "config" in g["checkpoint"]
    assert find_cycle(g) is None, f"import circle: {' -> '.join(find_cycle(g))}"


def test_the_training_modules_are_layered_as_their_docstrings_say():
    """train (one policy, the CLI) on many (the trainer: one or several in one program) on resume, iteration
    and run_config; metrics.csv's module on the policy folder's; the notebooks' parameters under the pipeline."""
    g = import_graph()
    assert {"many", "resume", "iteration", "run_config"} <= g["train"]
    assert {"resume", "iteration", "run_config"} <= g["many"] and "train" not in g["many"]
    assert "run_config" in g["resume"] and not {"train", "many"} & g["resume"]
    assert not {"train", "many", "resume"} & (g["iteration"] | g["run_config"])
    assert "checkpoint" in g["metrics"] and "metrics" not in g["checkpoint"]
    assert "notebook_params" in g["pipeline"] and "pipeline" not in g["notebook_params"]


_BLOCK_MUJOCO = textwrap.dedent("""
    import sys

    class NoMujoco:
        def find_spec(self, name, path=None, target=None):
            if name == "mujoco" or name.startswith(("mujoco.", "mujoco_")):
                raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)")
            return None

    sys.meta_path.insert(0, NoMujoco())
""")


def _run(code: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(PKG.parent), "JAX_PLATFORMS": "cpu"}
    return subprocess.run([sys.executable, "-c", _BLOCK_MUJOCO + textwrap.dedent(code)], env=env,
                          capture_output=True, text=True, timeout=300)


def test_package_init_imports_nothing_heavy():
    """``import vs_paper.paper`` (the paper's numbers) needs neither MuJoCo nor JAX; the package's
    convenience names still resolve on first use, and the blocker really blocks."""
    r = _run("""
        import vs_paper.paper, vs_paper.config
        assert vs_paper.paper.MODES[0] == "P20"
        heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("mujoco", "jax") or m == "vs_paper.env")
        assert not heavy, heavy
        import vs_paper
        assert "MODES" in dir(vs_paper)
        assert vs_paper.MODES["PLS"] == 16  # lazy: imports vs_paper.stiffness (JAX, no MuJoCo) now
        try:
            vs_paper.no_such_name
        except AttributeError as e:
            assert "no_such_name" in str(e)
        else:
            raise SystemExit("vs_paper.no_such_name resolved")
        try:
            import mujoco
        except ModuleNotFoundError:
            print("ok")
    """)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stdout + r.stderr[-3000:]


def test_report_modules_import_without_mujoco():
    """Tables, statistics, claims and the report (figures/vs_paper.md) are pandas and SciPy only."""
    r = _run("""
        from vs_paper import claims, outputs, policies, provenance, report, stats, tables
        assert outputs.keep_notebook_if_same and stats.wilson(5, 10)[0] < 0.5 < stats.wilson(5, 10)[1]
        assert not [m for m in sys.modules if m.split(".")[0] == "mujoco"]
        print("ok")
    """)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stdout + r.stderr[-3000:]


def test_the_robot_side_imports_neither_jax_nor_mujoco():
    """What runs beside a Go2 (vs_paper.robot, its DDS link and the export's reader vs_paper.deploy) needs
    numpy, onnxruntime and cyclonedds only: no JAX, no MuJoCo; vs_paper.export still offers the reader
    under its old names."""
    r = _run(f"""
        import vs_paper.robot, vs_paper.deploy
        p = vs_paper.deploy.DeployedPolicy({str(PKG.parent / "data" / "export" / "PLS_blind")!r}, threads=1)
        assert p.from_sensors({{"q": p.default, "dq": [0.0] * 12, "quat": [1.0, 0, 0, 0], "gyro": [0.0] * 3}},
                              [0.5, 0, 0])["kp"].shape == (12,)
        heavy = sorted({{m.split(".")[0] for m in sys.modules}} & {{"jax", "mujoco", "unitree_interface"}})
        assert not heavy, heavy
        own = ("vs_paper.robot", "vs_paper.deploy", "vs_paper.hostpins", "vs_paper.go2_link", "vs_paper.go2_dds",
               "vs_paper.robot_config")
        assert not [m for m in sys.modules if m.startswith("vs_paper.") and m not in own]
        print("ok")
    """)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stdout + r.stderr[-3000:]
    g = import_graph()
    assert g["deploy"] == set() and g["robot"] == {"deploy", "go2_dds", "go2_link", "robot_config"}
    assert "robot_sim" not in g["deploy"] | g["robot"] | g["go2_link"] and g["go2_link"] <= {"deploy", "go2_dds"}
