"""The package's shape: the training modules' layers, and the light modules import without MuJoCo
(no import circle: tests/test_house.py)."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from test_house import import_graphs

PKG = Path(__file__).resolve().parent.parent / "vs_paper"


def import_graph() -> dict[str, set[str]]:
    """``{module: vs_paper modules it imports}`` with the ``vs_paper.`` left off, imports inside functions
    (lazy ones) included (tests/test_house.py builds both graphs and checks the module-level one for circles)."""
    top, lazy = import_graphs()
    return {m.removeprefix("vs_paper."): {d.removeprefix("vs_paper.") for d in top[m] | lazy[m]}
            for m in top if m != "vs_paper"}


def test_the_training_modules_are_layered_as_their_docstrings_say():
    """cli (the command line) on the trainer (one or several in one program) on resume, iteration and
    run_config; metrics.csv's module on the policy folder's; the notebooks' parameters know no pipeline."""
    g = import_graph()
    assert {"training.trainer", "run_config"} <= g["training.cli"]
    assert {"training.resume", "training.iteration", "run_config"} <= g["training.trainer"]
    assert "training.cli" not in g["training.trainer"]
    assert "run_config" in g["training.resume"] and not {"training.cli", "training.trainer"} & g["training.resume"]
    assert not {"training.cli", "training.trainer", "training.resume"} & (g["training.iteration"] | g["run_config"])
    assert "checkpoint" in g["metrics"] and "metrics" not in g["checkpoint"]
    assert "pipeline" not in g["notebook_params"]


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
