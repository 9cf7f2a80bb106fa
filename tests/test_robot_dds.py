"""vs_paper.robot (far-unitree-sdk) against vs_paper.robot_sim (cyclonedds): two processes on DDS over ``lo``.

The controller speaks through Unitree's own SDK binding, the robot through our IDL types and CRC: each
side checks the other's CRC, so a wrong message layout or CRC stops the link, and a wrong motor order
makes the walk fail (the cheap negative check of that is tests/test_robot_sim.py). Both processes run
on one core and, as root, under SCHED_FIFO: on a shared VM each core is frozen for ~100 ms at a time
when the machine is busy, and a robot and its controller frozen together is a pause, while one frozen
without the other would be a silent robot (which the controller must, and does, damp on).
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vs_paper import deploy, go2_dds, sim2sim

ROOT = Path(__file__).resolve().parent.parent
PLS, BLIND = ROOT / "data" / "export" / "PLS", ROOT / "data" / "export" / "PLS_blind"
CPU = max(os.sched_getaffinity(0))
ROOT_USER = os.geteuid() == 0


def spawn(module: str, args: list, out: Path, priority: int) -> subprocess.Popen:
    """``python -m module args`` on CPU (taskset: no preexec_fn, which would fork this JAX-threaded
    process in Python), stdout+stderr to ``out``; under SCHED_FIFO at ``priority`` as root."""
    assert shutil.which("taskset"), "taskset (util-linux) is needed to put both processes on one core"
    rt = ["--realtime", str(priority)] if ROOT_USER else []
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(["taskset", "-c", str(CPU), sys.executable, "-m", module, *args, *rt], cwd=ROOT,
                            env=env, stdout=out.open("w"), stderr=subprocess.STDOUT)


def wait_for(path: Path, text: str, proc: subprocess.Popen, timeout: float = 30.0) -> None:
    t_end = time.monotonic() + timeout
    while text not in path.read_text():
        if proc.poll() is not None or time.monotonic() > t_end:
            raise AssertionError(f"{text!r} not printed (exit {proc.poll()}):\n{path.read_text()}")
        time.sleep(0.05)


def stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    return proc.wait(timeout=30)


def session(tmp: Path, sim_args: list, ctl_args: list, timeout: float = 90.0):
    """Start robot_sim, then vs_paper.robot; wait for the controller to exit, then stop the sim.
    Returns (sim log, controller log, controller exit status, controller output)."""
    sim_out, ctl_out = tmp / "sim.txt", tmp / "ctl.txt"
    sim = spawn("vs_paper.robot_sim", [*sim_args, "--log", str(tmp / "sim.npz")], sim_out, 60)
    try:
        wait_for(sim_out, "waiting for LowCmd", sim)
        ctl = spawn("vs_paper.robot", [*ctl_args, "--log", str(tmp / "ctl.npz")], ctl_out, 50)
        try:
            rc = ctl.wait(timeout=timeout)
        finally:
            if ctl.poll() is None:
                ctl.kill()
    finally:
        assert stop(sim) == 0, sim_out.read_text()
    return dict(np.load(tmp / "sim.npz")), dict(np.load(tmp / "ctl.npz")), rc, ctl_out.read_text()


def upright(qpos) -> np.ndarray:
    return np.array([not deploy.fallen(q[3:7]) and q[2] > 0.2 for q in qpos])


@pytest.fixture(scope="module")
def participant():
    """This test process's own DDS participant on lo (one per process: CycloneDDS keeps the domain)."""
    from cyclonedds.domain import Domain, DomainParticipant

    domain = Domain(go2_dds.DOMAIN_ID, go2_dds.dds_config("lo"))
    yield DomainParticipant(go2_dds.DOMAIN_ID)
    del domain


PUSH_AT, STOP_AT = 12.0, 15.0  # [s] after the first LowCmd: stand-up 3 s, walk 8 s, push, 3 s, silence


@pytest.fixture(scope="module")
def walk_session(tmp_path_factory):
    """PLS (needs the base velocity: --sim, odometry from robot_sim) from lying: stand up, walk at 0.5 m/s
    from the remote's stick (ly = 0.5), 150 N from the right at PUSH_AT, robot silent from STOP_AT."""
    tmp = tmp_path_factory.mktemp("walk")
    return session(tmp, ["--start", "lying", "--sticks", "0,0.5,0,0", "--push", f"{PUSH_AT},0,-150,0.1",
                         "--stop-publishing-after", str(STOP_AT)],
                   ["--net", "lo", "--sim", str(PLS)])


def test_pls_walks_8_s_at_0_5_m_s_over_dds_as_in_sim2sim(walk_session):
    sim, ctl, rc, out = walk_session
    assert "stood up" in out, out
    h = ctl["t"][ctl["phase"] == 1][0]  # the hand-over [s, monotonic]
    i0 = np.searchsorted(sim["t"], h)
    w = (sim["sim_t"] >= sim["sim_t"][i0]) & (sim["sim_t"] < sim["sim_t"][i0] + 8.0)
    assert w.sum() >= 8.0 / sim["dt"] - 2
    vx = sim["qvel"][w, 0].mean()
    ref = sim2sim.run(PLS, "flat", command=(0.5, 0.0, 0.0), seconds=8.0)
    assert not ref["fell"]
    vx_ref = ref["qvel"][:, 0].mean()
    print(f"mean v_x over DDS {vx:.4f} m/s, sim2sim {vx_ref:.4f} m/s; sim stalls {len(sim['stall_s'])}, "
          f"controller stalls {int(ctl['stalls'])}")
    assert abs(vx - vx_ref) < 0.1
    assert upright(sim["qpos"][w]).all()
    assert len(sim["rejected_t"]) == 0  # every LowCmd the SDK sent had the CRC robot_sim computes


def test_a_150_n_push_is_recovered(walk_session):
    sim, ctl, rc, out = walk_session
    t = sim["t"] - sim["first_cmd_t"]
    during = (t >= PUSH_AT) & (t < PUSH_AT + 0.5)
    assert sim["qvel"][during, 1].min() < -0.2  # the push happened: the trunk moved toward -y
    after = (t >= PUSH_AT) & (t < STOP_AT)
    assert after.sum() > 2.5 / sim["dt"] and upright(sim["qpos"][after]).all()


def test_the_controller_damps_within_100_ms_when_the_robot_goes_silent(walk_session):
    sim, ctl, rc, out = walk_session
    assert rc == 3 and str(ctl["damped_because"]).startswith("no new LowState for"), (rc, out)
    silent = sim["pub_t"][-1]
    assert silent - sim["first_cmd_t"] >= STOP_AT - 0.01  # not before (no false alarm while walking)
    kd = json.loads((PLS / "deploy.json").read_text())["start"]["standup"]["kd"]
    damp = np.flatnonzero((sim["cmd_kp"] == 0).all(1) & np.isclose(sim["cmd_kd"], kd).all(1))
    assert damp.size, "no damping command reached the robot"
    first = damp[0]
    arrived = sim["cmd_t"][first]
    assert arrived > silent
    # time the shared core was frozen meanwhile (robot_sim logs its late steps; the controller, on the same
    # core, was frozen with it): a VM pause, not the controller's latency
    frozen = sum(d for t, d in zip(sim["stall_t"], sim["stall_s"]) if silent < t <= arrived + 1e-3)
    print(f"damping reached the robot {1e3 * (arrived - silent):.1f} ms after its last LowState "
          f"({1e3 * frozen:.0f} ms of that the core was frozen)")
    assert arrived - silent - frozen <= 0.100
    assert (damp == np.arange(first, len(sim["cmd_t"]))).all()  # and stayed damping


def test_sdk_reads_our_lowstate_slot_by_slot_and_drops_a_wrong_crc(tmp_path, participant):
    """Our LowState_, written with cyclonedds, read by far-unitree-sdk: each motor slot as published. A
    state with a CRC off by one, or computed over the wire (CDR) bytes instead of the C struct (a wrong
    layout), is dropped by the SDK; the next good one is read."""
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    reader = tmp_path / "read.py"
    reader.write_text(
        "import json, sys, time\nimport unitree_interface as u\n"
        "r = u.UnitreeInterface.create_go2('lo')\nprint('ready', flush=True)\nlast = None\n"
        "t_end = time.monotonic() + float(sys.argv[1])\n"
        "while time.monotonic() < t_end:\n"
        "    q = [round(x, 4) for x in r.read_low_state().motor.q]\n"
        "    if q != last: print('q', json.dumps(q), flush=True); last = q\n"
        "    time.sleep(0.005)\n")
    out = tmp_path / "read.txt"
    proc = subprocess.Popen([sys.executable, str(reader), "6"], stdout=out.open("w"), stderr=subprocess.STDOUT)
    w = DataWriter(participant, Topic(participant, go2_dds.TOPIC_LOWSTATE, go2_dds.LowState_))
    wait_for(out, "ready", proc)

    def state(base: float, crc: str):
        m = go2_dds.zero(go2_dds.LowState_)
        m.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0]
        for i in range(go2_dds.NUM_SLOTS):
            m.motor_state[i].q = base + i + 0.25
        go2_dds.seal(m)
        if crc == "off by one":
            m.crc = (m.crc + 1) & 0xFFFFFFFF
        elif crc == "over CDR":
            body = m.serialize()[4:-4]
            m.crc = go2_dds.crc32_core(body[:len(body) // 4 * 4])
        return m

    for base, crc in ((0.0, "good"), (100.0, "off by one"), (200.0, "over CDR"), (300.0, "good")):
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            w.write(state(base, crc))
            time.sleep(0.01)
    proc.wait(timeout=30)
    text = out.read_text()
    seen = [json.loads(line[2:]) for line in text.splitlines() if line.startswith("q [")]
    firsts = {round(q[0] - 0.25) for q in seen}
    assert seen[0] == [i + 0.25 for i in range(12)] or seen[0] == [0.0] * 12, text
    assert [i + 0.25 for i in range(12)] in seen and [300 + i + 0.25 for i in range(12)] in seen, text
    assert not firsts & {100, 200}, f"the SDK accepted a LowState with a wrong CRC:\n{text}"
    assert "low_state CRC Error (GO2)" in text


def test_robot_sim_drops_a_lowcmd_with_a_flipped_byte_and_a_dry_run_sends_nothing(tmp_path, participant):
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    sim_out = tmp_path / "sim.txt"
    sim = spawn("vs_paper.robot_sim", ["--start", "standing", "--log", str(tmp_path / "sim.npz")], sim_out, 60)
    try:
        wait_for(sim_out, "waiting for LowCmd", sim)
        dry = subprocess.run([sys.executable, "-m", "vs_paper.robot", "--net", "lo", "--dry-run", str(BLIND)],
                             cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                             text=True, timeout=60)
        assert dry.returncode == 0 and "nothing is sent" in dry.stdout and "stand-up command 1" in dry.stdout, \
            dry.stdout + dry.stderr
        w = DataWriter(participant, Topic(participant, go2_dds.TOPIC_LOWCMD, go2_dds.LowCmd_))
        time.sleep(1.0)  # discovery
        good = go2_dds.zero(go2_dds.LowCmd_)
        for i in range(12):
            good.motor_cmd[i].mode, good.motor_cmd[i].kp, good.motor_cmd[i].kd = 1, 7.25, 0.5
            good.motor_cmd[i].q = float(deploy.read_deploy_json(BLIND)["default_joint_pos"][i])
        go2_dds.seal(good)
        # bytes 40-43 of the C struct: motor_cmd[0].kp (mode at 24, then q, dq, tau); 2: level_flag
        flipped = [go2_dds.flip_byte(good, b) for b in (40, 43, 2)]
        for m in flipped + [good]:
            w.write(m)
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        assert stop(sim) == 0, sim_out.read_text()
    log = np.load(tmp_path / "sim.npz")
    assert len(log["rejected_t"]) == 3, sim_out.read_text()
    assert len(log["cmd_t"]) == 1 and np.all(log["cmd_kp"][0] == np.float32(7.25))  # the good one; no dry-run LowCmd
    assert "dropped for a wrong CRC" in sim_out.read_text()
