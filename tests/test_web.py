"""The page in web/ in a real browser (headless Debian Chromium through playwright-core), its physics and
numbers: every export walks, PLS takes a push, the page agrees with vs_paper.sim2sim on the same scenarios
(flat, push, rough terrain, payload), and its numbers are the committed tables'. What a visitor does with
it (keys, the push form, the layout, the Kp readouts, the camera, bad inputs): tests/test_web_ui.py.

``make test`` installs what this needs first (``make web-deps``: ``npm ci`` in web/, Chromium). The page
runs MuJoCo's WebAssembly build (mujoco-js; its MuJoCo version is in the page footer and in
``results.json``), which need not be the Python ``mujoco`` of environment.lock: both are plain MuJoCo on
the same MJCF, and the comparison below measures how far apart they and the two ONNX runtimes land.
Screenshots and the page's raw numbers go to out/web/ (git-ignored).
"""
import json
import os
import math
import subprocess
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from conftest import load_module

from vs_paper import sim2sim
from vs_paper.deploy import DeployedPolicy
from web_browser import OUT, ROOT, SECONDS, WEB, need_tools

EXPORTS = ROOT / "data" / "export"
TABLES = ROOT / "figures" / "tables"
COMMAND = (0.5, 0.0, 0.0)
MODES = sorted(p.parent.name for p in EXPORTS.glob("*/deploy.json"))

# How close the page must come to vs_paper.sim2sim on the same scenario. The two loops do the same
# arithmetic (the page rounds to float32 where the Python clients compute in float32), so the first
# observation is identical bit for bit. The two ONNX runtimes (native vs WebAssembly kernels) then differ
# in the last bits of the action (measured: ≤ 5e-7 on the first tick, all seven exports), and walking is
# chaotic: that difference grows about e-fold every 0.25 s (qpos: ≤ 8e-7 over the first 0.5 s, ~1e-4
# to 1e-2 by 2 s, up to a few cm by 8 s as the gait phases drift apart). So the trajectory is compared
# over the first 0.5 s, 10× above what was measured; any difference in the control law (a scale, a gain,
# a substep, the torque clip, the contacts) shows there at 1e-4 or more. Over the whole 8 s the outcome
# must agree: the same fall or no fall, and mean forward velocity within 0.02 m/s (measured ≤ 3e-3, P20).
EARLY_S = 0.5
QPOS_TOL = 1e-5      # [m, rad] first EARLY_S
ACTION_TOL = 1e-4    # [-] first EARLY_S
KP_TOL = 1e-3        # [N·m/rad] first EARLY_S
VX_TOL = 0.02        # [m/s] mean over the episode
PUSH_DV_TOL = 0.01   # [m/s] the push's change of trunk y velocity (a tick more or less: ≈ 0.13)
WALK_TOL = 0.1       # [m/s] |mean v_x - command| for "it walks"

SCENARIOS = ["rough", "payload"]  # sim2sim's other scenarios, run by the page for PLS


@pytest.fixture(scope="module")
def dist(web_dist):
    return web_dist


@pytest.fixture(scope="module")
def page(web_page):
    """What drive.mjs measured in the browser (its results.json)."""
    return web_page


def _first_obs(export_dir, command) -> np.ndarray:
    """sim2sim's observation at its first control step (start state, zero last action)."""
    pol = DeployedPolicy(export_dir)
    m = sim2sim.load_scenario_model("flat")
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = pol.cfg["start"]["sim_qpos"], pol.cfg["start"]["sim_qvel"]
    mujoco.mj_forward(m, d)
    return pol.build_obs(sim2sim._obs_parts(m, d, command))


def _vx_mean(qpos, qvel) -> float:
    """Mean forward velocity in the trunk frame over the episode [m/s], as the page computes it."""
    vx = []
    for p, v in zip(qpos, qvel):
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, p[3:7])
        vx.append((rot.reshape(3, 3).T @ v[:3])[0])
    return float(np.mean(vx))


@pytest.fixture(scope="module")
def reference():
    """vs_paper.sim2sim on the page's scenarios: each export 8 s at 0.5 m/s; PLS with its push, rough and payload."""
    runs = {m: sim2sim.run(EXPORTS / m, "flat", command=COMMAND, seconds=SECONDS) for m in MODES}
    runs["push"] = sim2sim.run(EXPORTS / "PLS", "push", command=COMMAND, seconds=SECONDS)
    for sc in SCENARIOS:
        runs[sc] = sim2sim.run(EXPORTS / "PLS", sc, command=COMMAND, seconds=SECONDS)
    for r in runs.values():
        r["vx_mean"] = _vx_mean(r["qpos"], r["qvel"])
    return runs


@pytest.fixture(scope="module")
def comparison(page, reference):
    """The page's numbers beside sim2sim's, also written to out/web/comparison.json for the record."""
    rows = {}
    for key in [*MODES, "push", *SCENARIOS]:
        w = _page_run(page, key)
        ref = reference[key]
        n = min(len(w["qpos"]), len(ref["qpos"]))
        early = int(round(EARLY_S / 0.02))
        rows[key] = {
            "page_vx": w["vx_mean"], "sim2sim_vx": ref["vx_mean"], "page_fell": w["fell"], "sim2sim_fell": ref["fell"],
            "qpos_early": float(np.abs(np.array(w["qpos"][:early]) - ref["qpos"][:early]).max()),
            "action_early": float(np.abs(np.array(w["action"][:early]) - ref["action"][:early]).max()),
            "kp_early": float(np.abs(np.array(w["kp"][:early]) - ref["kp"][:early]).max()),
            "qpos_end": float(np.abs(np.array(w["qpos"][n - 1]) - ref["qpos"][n - 1]).max()),
        }
    (OUT / "comparison.json").write_text(json.dumps({"page_mujoco": page["info"]["mujoco"],
                                                     "python_mujoco": mujoco.__version__, "rows": rows}, indent=1))
    return rows


def _page_run(page, key):
    """The page's episode for a reference key: an export's walk, PLS's push, or PLS in a scenario."""
    if key == "push":
        return page["push_sim2sim"]
    return page["scenarios"][key] if key in SCENARIOS else page["walks"][key]


def _random_cases(cfg, rng, n):
    """Robot states and actions well beyond a walk's, so every clip in the law is reached."""
    start, size = np.asarray(cfg["start"]["sim_qpos"]), cfg["action"]["size"]
    cases = []
    for _ in range(n):
        qpos = start.copy()
        qpos[2] += rng.normal(0.0, 0.1)
        quat = rng.normal(size=4) if rng.random() < 0.3 else np.array([1.0, *rng.normal(0.0, 0.2, 3)])
        qpos[3:7] = quat / np.linalg.norm(quat)
        qpos[7:] += rng.normal(0.0, 0.6, 12)
        cases.append({"qpos": qpos.tolist(), "qvel": rng.normal(0.0, 3.0, 18).tolist(),
                      "command": rng.uniform(-1.0, 1.0, 3).tolist(),
                      "last_action": rng.normal(0.0, 2.0, size).astype(np.float32).tolist(),
                      "action": rng.normal(0.0, 2.0, size).astype(np.float32).tolist()})
    return cases


def test_control_law_matches_the_python_clients():
    """src/deploy.js (the page's law, run by node) against DeployedPolicy + sim2sim's observation and PD, case by
    case: observation, q_target, kp, kd bit for bit (float32), torques exactly (float64), the fall test."""
    node, _ = need_tools()
    rng = np.random.default_rng(30)
    inputs = {m: {"cfg": json.loads((EXPORTS / m / "deploy.json").read_text()),
                  "cases": None} for m in MODES}
    for m in MODES:
        inputs[m]["cases"] = _random_cases(inputs[m]["cfg"], rng, 150)
    p = subprocess.run([node, str(WEB / "test" / "conformance.mjs")], input=json.dumps(inputs), capture_output=True,
                       text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    page = json.loads(p.stdout)
    clipped = {"target": 0, "kp": 0, "tau": 0, "fallen": 0}
    for m in MODES:
        cfg = inputs[m]["cfg"]
        pol = DeployedPolicy(EXPORTS / m)
        lim, soft = np.asarray(cfg["torque_limits"]), np.asarray(cfg["soft_joint_limits"], np.float32)
        for case, got in zip(inputs[m]["cases"], page[m]):
            qpos, qvel = np.asarray(case["qpos"]), np.asarray(case["qvel"])
            pol.last_action = np.asarray(case["last_action"], np.float32)
            obs = pol.build_obs(sim2sim._obs_parts(None, SimpleNamespace(qpos=qpos, qvel=qvel), case["command"]))
            q_t, kp, kd = pol.gains_and_targets(np.asarray(case["action"], np.float32))
            tau = np.clip(kp * (q_t - qpos[7:]) - kd * qvel[6:], -lim, lim)
            np.testing.assert_array_equal(np.asarray(got["obs"], np.float32), obs, err_msg=f"{m}: observation")
            np.testing.assert_array_equal(np.asarray(got["q_target"], np.float32), q_t, err_msg=f"{m}: q_target")
            np.testing.assert_array_equal(np.asarray(got["kp"], np.float32), kp, err_msg=f"{m}: kp")
            np.testing.assert_array_equal(np.asarray(got["kd"], np.float32), kd, err_msg=f"{m}: kd")
            np.testing.assert_array_equal(np.asarray(got["tau"]), tau, err_msg=f"{m}: torque")
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, qpos[3:7])
            assert got["fallen"] == bool(rot[8] < 0.3 or qpos[2] < 0.12)
            clipped["target"] += int(np.isin(q_t, soft).sum())
            clipped["kp"] += int(np.isin(kp, cfg["action"]["stiffness"].get("kp_range", [])).sum())
            clipped["tau"] += int((np.abs(tau) == lim).sum())
            clipped["fallen"] += got["fallen"]
    assert min(clipped.values()) > 50, f"the cases do not reach every clip: {clipped}"


def test_mujoco_wasm_matches_python_mujoco():
    """The physics alone, no policy: the page's Sim (MuJoCo WebAssembly) and Python's mujoco on assets/go2.xml,
    PD toward the same sinusoidal joint targets, then a 150 N push that topples it onto its trunk spheres, 8 s.
    The two MuJoCo versions may differ (mujoco-js vs environment.lock); on this scenario they agree to ≈ 1e-15
    until the push and to ≈ 2e-8 after the fall (each contact change amplifies rounding), so 1e-6 allows
    for that and not for a different step."""
    node, _ = need_tools()
    cfg = json.loads((EXPORTS / "PLS" / "deploy.json").read_text())
    spec = {"deploy": cfg, "ticks": 400, "kp": 40.0, "kd": 1.26, "amplitude": 0.15,
            "push": {"start": 150, "stop": 155, "force": [0.0, -150.0, 0.0]}}
    p = subprocess.run([node, str(WEB / "test" / "physics.mjs")], input=json.dumps(spec), capture_output=True,
                       text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    page = json.loads(p.stdout)
    m = sim2sim.load_scenario_model("flat")
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = cfg["start"]["sim_qpos"], cfg["start"]["sim_qvel"]
    mujoco.mj_forward(m, d)
    q0, lim, trunk = np.asarray(cfg["default_joint_pos"]), np.asarray(cfg["torque_limits"]), m.body("trunk").id
    ref = []
    for k in range(spec["ticks"]):
        target = q0 + spec["amplitude"] * np.sin(0.05 * k + np.arange(12))
        d.xfrc_applied[trunk, :3] = spec["push"]["force"] if 150 <= k < 155 else 0.0
        for _ in range(cfg["physics_substeps"]):
            d.ctrl[:12] = np.clip(spec["kp"] * (target - d.qpos[7:]) - spec["kd"] * d.qvel[6:], -lim, lim)
            mujoco.mj_step(m, d)
        ref.append(d.qpos.copy())
    ref = np.asarray(ref)
    assert abs(ref[160, 1] - ref[149, 1]) > 0.02 and ref[-1, 2] < 0.1  # pushed sideways, then down
    err = np.abs(np.asarray(page["qpos"]) - ref).max(axis=1)
    assert err[:150].max() < 1e-12 and err.max() < 1e-6, (page["version"], mujoco.__version__, err.max())


def test_page_reports_its_versions(page):
    info = page["info"]
    assert info["manifest"]["modes"] and set(info["manifest"]["modes"]) == set(MODES)
    assert info["mujoco"] and info["mujoco"][0].isdigit()  # mj_versionString() of the WebAssembly build
    assert info["manifest"]["versions"]["mujoco-js"] and page["chromium"]
    assert page["first_state"]["ready"] and page["first_state"]["mode"] == "PLS" and page["first_state"]["error"] is None
    # no uncaught exception and no failed request on the good page (WebGL performance notes are fine)
    assert not [c for c in page["console_good"] if c.startswith(("pageerror", "error"))], page["console_good"]


@pytest.mark.parametrize("mode", MODES)
def test_every_export_walks_in_the_browser(page, mode):
    w = page["walks"][mode]
    assert "load_error" not in w, w.get("load_error")
    assert not w["fell"], f"{mode} fell at {w['fall_time']} s"
    assert w["ticks"] == int(round(SECONDS / 0.02))
    assert abs(w["vx_mean"] - COMMAND[0]) <= WALK_TOL, f"{mode}: mean v_x {w['vx_mean']:.3f} m/s"
    assert w["page"]["status"] == "walking" and w["page"]["error_box"] is None
    # live Kp bars: one per joint, showing the last tick's Kp
    bars = sorted(w["kp_bars"], key=lambda b: b["index"])
    assert [b["text"] for b in bars] == [f"{k:.1f}" for k in w["kp"][-1]]
    assert (OUT / f"walk_{mode}.png").stat().st_size > 20_000


def test_pls_recovers_from_a_150_newton_push(page):
    r = page["push_sim2sim"]  # 150 N toward -y for 0.1 s at t = 3 s, then 5 s more
    assert r["push_window"] == [150, 155]
    assert not r["fell"] and r["ticks"] == 400
    # the same through the page's controls: keys for 0.5 m/s, the push form and button, the indicator
    ui = page["ui_push"]
    assert ui["before"]["command"] == [0.5, 0, 0] and ui["before"]["status"] == "walking"
    assert ui["during"]["pushing"] and ui["during"]["status"] == "pushed" and "150 N" in ui["during"]["status_box"]
    after = ui["after"]
    assert after["status"] == "recovered" and not after["fell"], after["status_box"]
    assert after["status_box"].startswith("recovered from the 150 N push")
    # it kept walking forward through the push, not standing or sliding sideways only
    assert after["qpos"][0] - ui["before"]["qpos"][0] > 0.5
    # then 500 N for 0.3 s (Space key): it falls, the indicator says so, the robot lies damped (kp = 0)
    fell = ui["fell"]
    assert fell["status"] == "fell" and fell["fell"] and fell["status_box"].startswith("fell at t = "), fell["status_box"]
    assert fell["kp"] == [0] * 12 and all(math.isfinite(q) for q in fell["qpos"])


def test_rough_terrain_is_sim2sims():
    """web/rough_terrain.json holds sim2sim's rough-terrain step geoms (scripts/web_rough_terrain.py made it)."""
    mod = load_module(ROOT / "scripts" / "web_rough_terrain.py")
    t = json.loads((WEB / "rough_terrain.json").read_text())
    assert t == mod.terrain(0), "web/rough_terrain.json is stale: rerun .venv/bin/python scripts/web_rough_terrain.py"
    # the patch the page repeats (its tile) holds every step's centre: each step has one place in each repeat
    import re

    centres = [list(map(float, re.search(r'pos="([^"]+)"', line).group(1).split()))[:2] for line in t["lines"]]
    (x0, x1), (y0, y1) = t["tile"]["x"], t["tile"]["y"]
    assert all(x0 <= x < x1 and y0 <= y < y1 for x, y in centres)
    assert min(x for x, _ in centres) < x0 + 0.05 and max(x for x, _ in centres) > x1 - 0.05  # and is no larger


def test_page_scenarios_are_sim2sims_models(page):
    rough, payload = page["scenarios"]["rough"]["page"], page["scenarios"]["payload"]["page"]
    flat = page["walks"]["PLS"]["page"]
    m = sim2sim.load_scenario_model("payload")
    assert payload["trunk_mass"] == pytest.approx(m.body_mass[m.body("trunk").id], abs=1e-12)
    steps = len(json.loads((WEB / "rough_terrain.json").read_text())["lines"])
    assert rough["ngeom"] == sim2sim.load_scenario_model("rough").ngeom == flat["ngeom"] + steps
    assert rough["scenario"] == "rough" and payload["scenario"] == "payload" and rough["error"] is None


@pytest.mark.parametrize("key", [*MODES, "push", *SCENARIOS])
def test_page_matches_sim2sim(page, reference, comparison, key):
    w = _page_run(page, key)
    mode = "PLS" if key in ("push", *SCENARIOS) else key
    np.testing.assert_array_equal(np.asarray(w["first_obs"], np.float32), _first_obs(EXPORTS / mode, COMMAND),
                                  err_msg=f"{key}: the first observation differs from sim2sim's")
    c = comparison[key]
    assert c["qpos_early"] <= QPOS_TOL, c
    assert c["action_early"] <= ACTION_TOL, c
    assert c["kp_early"] <= KP_TOL, c
    assert w["fell"] == reference[key]["fell"]
    assert abs(c["page_vx"] - c["sim2sim_vx"]) <= VX_TOL, c
    if key == "push":  # the push itself: same ticks, direction and size (≈ -0.63 m/s in y; measured 1e-3 apart)
        dv_page = w["qvel"][154][1] - w["qvel"][149][1]
        dv_ref = reference[key]["qvel"][154, 1] - reference[key]["qvel"][149, 1]
        assert dv_ref < -0.4 and abs(dv_page - dv_ref) <= PUSH_DV_TOL, (dv_page, dv_ref)


def _csv(name):
    import csv

    with open(TABLES / f"{name}.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("mode", MODES)
def test_page_shows_the_papers_numbers_and_ours(page, dist, mode):
    for t in ("tracking", "push_success", "cot", "sim2sim"):  # copied, not retyped
        assert (dist / "tables" / f"{t}.csv").read_bytes() == (TABLES / f"{t}.csv").read_bytes()
    shown = {}
    for row in page["walks"][mode]["numbers"]:
        shown.setdefault(row["section"], []).append(row["cells"])
    tracking = [r for r in _csv("tracking") if r["mode"] == mode]
    push = [r for r in _csv("push_success") if r["mode"] == mode]
    cot = [r for r in _csv("cot") if r["mode"] == mode]
    assert [c[1] for c in shown.get("tracking error [m/s]", [])] == [f"{float(r['paper']):.3f}" for r in tracking]
    assert [c[2].split(" ± ")[0] for c in shown.get("tracking error [m/s]", [])] == \
        [f"{float(r['ours_mean']):.3f}" for r in tracking]
    assert [c[1:] for c in shown.get("push success [%]", [])] == \
        [[f"{float(r['paper']):.1f}", f"{float(r['ours']):.1f}"] for r in push]
    assert [c[1] for c in shown.get("cost of transport", [])] == [f"{float(r['paper']):.3f}" for r in cot]
    falls = {}
    for r in _csv("sim2sim"):
        if r["mode"] == mode:
            f, n = falls.get(r["scenario"], (0, 0))
            falls[r["scenario"]] = (f + int(r["falls"]), n + int(r["trials"]))
    assert {c[0]: c[2] for c in shown["plain MuJoCo (sim2sim), falls"]} == {s: f"{f} / {n}" for s, (f, n) in falls.items()}
    if mode in {r["mode"] for r in _csv("tracking")}:
        assert tracking and push and cot
    else:  # not a mode of the paper: ours only, and the page says so
        assert not tracking and "tracking error [m/s]" not in shown


def test_screenshots_show_the_robot(page):
    import matplotlib.image as mpimg

    img = mpimg.imread(OUT / "push_PLS.png")[..., :3]
    assert img.shape[0] >= 800 and img.shape[1] >= 1200
    canvas = img[150:600, 40:880]  # the 3D view: floor, robot and push arrow, not one flat colour
    assert canvas.std() > 0.05 and not math.isnan(float(canvas.std()))
    red = (canvas[..., 0] > 0.7) & (canvas[..., 1] < 0.3) & (canvas[..., 2] < 0.3)
    assert red.sum() > 200, "no push arrow in the screenshot taken while the push acts"


def test_go2_meshes_script_without_pypi_keeps_the_spheres(tmp_path):
    """web/go2_meshes.sh where PyPI cannot be reached: exit 0 with a message saying the page keeps the spheres,
    nothing written (make demo and make web-deps go on)."""
    import shutil as sh

    (tmp_path / "web").mkdir()
    for f in ("go2_meshes.sh", "go2_meshes.txt", "meshes.mjs"):
        sh.copy(WEB / f, tmp_path / "web" / f)
    env = {**os.environ, "PIP_CONFIG_FILE": os.devnull, "PIP_INDEX_URL": "http://127.0.0.1:9/simple",
           "PIP_RETRIES": "0", "PIP_TIMEOUT": "2", "PIP_NO_CACHE_DIR": "1"}
    r = subprocess.run(["bash", str(tmp_path / "web" / "go2_meshes.sh")], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert "could not download" in r.stderr and "simulated spheres" in r.stderr, r.stderr
    assert not (tmp_path / "web" / ".go2_meshes").exists()
