"""examples/deploy_loop.py (deploy.json + ONNX + MuJoCo + vs_paper.deploy only) against vs_paper.sim2sim,
committed PLS policy."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import load_module

from vs_paper import deploy, export, sim2sim

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "deploy_loop.py"
POLICY = ROOT / "data" / "policies" / "PLS" / "seed0"
SECONDS, COMMAND = 4.0, (0.5, 0.0, 0.0)

# Runs the example as __main__ (python -I: no PYTHONPATH, no cwd on sys.path) with JAX and every vs_paper
# module but vs_paper.deploy (and vs_paper.hostpins, which ``import vs_paper`` runs: the standard library only)
# made unimportable: the loop needs only what a robot's computer has.
_ISOLATED = """
import importlib.abc, runpy, sys
class OnlyDeploy(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "jax" or (name.startswith("vs_paper.") and name not in ("vs_paper.deploy", "vs_paper.hostpins")):
            raise ImportError(f"examples/deploy_loop.py must not depend on {name}")
sys.meta_path.insert(0, OnlyDeploy())
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def _example():
    return load_module(EXAMPLE, "deploy_loop")


@pytest.fixture(scope="module")
def pls_export(tmp_path_factory):
    assert (POLICY / "params.npz").is_file(), f"committed policy {POLICY} missing (git checkout data/policies)"
    out = tmp_path_factory.mktemp("export_PLS")
    export.export_policy(POLICY, out)
    return out


@pytest.fixture(scope="module")
def both_runs(pls_export, tmp_path_factory):
    work = tmp_path_factory.mktemp("isolated_cwd")
    npz = work / "traj.npz"
    p = subprocess.run([sys.executable, "-I", "-c", _ISOLATED, str(EXAMPLE), str(pls_export),
                        "--seconds", str(SECONDS), "--vx", str(COMMAND[0]), "--out", str(npz)],
                       cwd=work, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, f"deploy_loop.py failed (rc {p.returncode}):\n{p.stdout}\n{p.stderr}"
    ref = sim2sim.run(pls_export, "flat", command=COMMAND, seconds=SECONDS)
    return dict(np.load(npz)), ref


def test_example_loop_matches_sim2sim(both_runs):
    ex, ref = both_runs
    assert ex["qpos"].shape == ref["qpos"].shape == (int(SECONDS / 0.02), 19)
    # same model, same start, same float32 policy path: identical up to rounding over 200 ticks
    np.testing.assert_allclose(ex["action"], ref["action"], atol=1e-6)
    np.testing.assert_allclose(ex["kp"], ref["kp"], atol=1e-5)
    np.testing.assert_allclose(ex["qpos"], ref["qpos"], atol=1e-6)
    np.testing.assert_allclose(ex["qvel"], ref["qvel"], atol=1e-5)


def test_committed_policy_walks_forward_in_both(both_runs):
    for r in both_runs:
        assert not r["fell"]
        assert r["qpos"][:, 2].min() > 0.2  # trunk height [m]
        dx = r["qpos"][-1, 0] - r["qpos"][0, 0]
        assert dx > 0.25 * COMMAND[0] * SECONDS * 2, f"only {dx:.2f} m forward in {SECONDS} s at 0.5 m/s"
        assert abs(r["qpos"][-1, 1]) < 0.5 * dx  # mostly forward, not sideways


def test_standup_then_policy(pls_export):
    dl = _example()
    pol = dl.DeployedPolicy(pls_export)
    robot = dl.SimRobot(ROOT / pol.cfg["model"]["file"], pol.cfg)
    dl.lie_down(robot, pol.cfg)
    lying = robot.read()
    assert lying["base_pos"][2] < 0.2 and np.abs(lying["q"] - pol.default).max() > 0.5
    dl.stand_up(robot, pol.cfg)
    s = robot.read()
    assert np.abs(s["q"] - pol.default).max() < 0.15, s["q"] - pol.default
    assert s["base_pos"][2] > 0.25 and not dl.fallen(s["quat"])
    r = dl.run(pls_export, seconds=2.0, command=COMMAND, standup=True)
    assert not r["fell"] and r["qpos"][-1, 0] - r["qpos"][0, 0] > 0.3


def test_example_rejects_wrong_model_and_format(pls_export, tmp_path):
    dl = _example()
    pol = dl.DeployedPolicy(pls_export)
    other = tmp_path / "go2_edited.xml"
    other.write_text((ROOT / "assets" / "go2.xml").read_text() + "\n<!-- edited -->\n")
    with pytest.raises(ValueError, match="not the model the policy was trained on"):
        dl.SimRobot(other, pol.cfg)
    bad = tmp_path / "old"
    bad.mkdir()
    old = (pls_export / "deploy.json").read_text().replace(deploy.FORMAT, "vs_paper.deploy/1")
    (bad / "deploy.json").write_text(old)
    with pytest.raises(ValueError, match="format"):
        dl.DeployedPolicy(bad)


@pytest.mark.parametrize("blind", [False, True])
def test_observation_from_sensors_matches_the_simulator_s(pls_export, tmp_path, blind):
    """DeployedPolicy.from_sensors' observation (gravity from the IMU quaternion, as on a robot) is the one
    sim2sim builds from MuJoCo's rotation matrix; a blind policy sees zero base velocity."""
    d = tmp_path / "exp"
    shutil.copytree(pls_export, d)
    cfg = json.loads((d / "deploy.json").read_text())
    cfg["observation"]["blind"] = blind
    (d / "deploy.json").write_text(json.dumps(cfg))
    pol = deploy.DeployedPolicy(d)
    rng = np.random.default_rng(0)
    quat = rng.normal(size=4)
    state = {"q": pol.default + rng.normal(0, 0.1, 12), "dq": rng.normal(0, 2, 12), "quat": quat / np.linalg.norm(quat),
             "gyro": rng.normal(0, 1, 3), "lin_vel": rng.normal(0, 1, 3)}
    pol.last_action = rng.uniform(-1, 1, cfg["action"]["size"]).astype(np.float32)
    import mujoco

    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, state["quat"])
    rot = rot.reshape(3, 3)
    parts = {"base_lin_vel": state["lin_vel"], "base_ang_vel": state["gyro"], "projected_gravity": rot.T @ [0, 0, -1.0],
             "joint_pos_minus_default": state["q"] - pol.default, "joint_vel": state["dq"], "command": COMMAND}
    got, want = pol.build_obs(pol.sensor_parts(state, COMMAND)), pol.build_obs(parts)
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert np.all(got[:3] == 0.0) == blind
    if not blind:
        with pytest.raises(ValueError, match="not blind"):
            pol.sensor_parts({k: v for k, v in state.items() if k != "lin_vel"}, COMMAND)
