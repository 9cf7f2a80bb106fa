"""vs_paper.robot against vs_paper.robot_sim over DDS on ``lo``, and both against what else may be there.

The controller (vs_paper.go2_link) and the robot both speak our IDL types and CRC (vs_paper.go2_dds);
that those are Unitree's is shown here against Unitree's own SDK (far-unitree-sdk: its CycloneDDS 0.10.2
and its C++ types), in both directions: the SDK reads our LowState and drops one with a wrong CRC, and
the SDK's LowCmd has our CRC and layout. Beside them on the domain: a participant with Unitree's Python
types (``uint8``; the SDK dies of it, our link does not), a second writer of rt/lowcmd (refused before
the stand-up, damped during the walk), the remote's B in LowState only (damps).

Controller and robot run on one core and, as root, under SCHED_FIFO: on a shared VM each core is frozen
for ~100 ms at a time when the machine is busy, and a robot and its controller frozen together is a
pause, while one frozen without the other would be a silent robot (which the controller must, and does,
damp on).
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

from vs_paper import deploy, go2_dds, go2_link, sim2sim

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


def lowcmd(q, kp: float, kd: float) -> go2_dds.LowCmd_:
    """A LowCmd_ as the controller fills it (go2_link.Go2Messages: Unitree's header), CRC set."""
    msgs = go2_link.Go2Messages(deploy.read_deploy_json(BLIND))
    return go2_link.CMD.build(list(msgs.command(q, np.full(12, kp), np.full(12, kd))))


def test_robot_sim_drops_a_lowcmd_with_a_flipped_byte_or_the_sdks_header_and_a_dry_run_sends_nothing(
        tmp_path, participant):
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    sim_out = tmp_path / "sim.txt"
    # lying, as a Go2 waits for its controller. Standing with its motors off it falls, a hip abducted past its
    # limit from 0.26 to 0.35 s after the start: a dry run reading it then stops before its plan, as it must
    # (seen once, with the controller's imports from cached bytecode)
    sim = spawn("vs_paper.robot_sim", ["--log", str(tmp_path / "sim.npz")], sim_out, 60)
    try:
        wait_for(sim_out, "waiting for LowCmd", sim)
        dry = subprocess.run([sys.executable, "-m", "vs_paper.robot", "--net", "lo", "--dry-run", str(BLIND)],
                             cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                             text=True, timeout=60)
        assert dry.returncode == 0 and "nothing is sent" in dry.stdout and "stand-up command 1" in dry.stdout, \
            dry.stdout + dry.stderr
        w = DataWriter(participant, Topic(participant, go2_dds.TOPIC_LOWCMD, go2_dds.LowCmd_))
        time.sleep(1.0)  # discovery
        good = lowcmd(deploy.read_deploy_json(BLIND)["default_joint_pos"], 7.25, 0.5)
        # bytes 40-43 of the C struct: motor_cmd[0].kp (mode at 24, then q, dq, tau); 2: level_flag
        flipped = [go2_dds.flip_byte(good, b) for b in (40, 43, 2)]
        sdk_header = go2_dds.LowCmd_(**{**good.__dict__, "head": [0, 0], "level_flag": 0})  # far-unitree-sdk's
        for m in flipped + [go2_dds.seal(sdk_header), good]:
            w.write(m)
            time.sleep(0.05)
        time.sleep(0.3)
        del w
    finally:
        assert stop(sim) == 0, sim_out.read_text()
    log = np.load(tmp_path / "sim.npz")
    assert log["rejected_why"].tolist() == ["crc"] * 3 + ["header"], sim_out.read_text()
    assert len(log["cmd_t"]) == 1 and np.all(log["cmd_kp"][0] == np.float32(7.25))  # the good one; no dry-run LowCmd
    assert "dropped: crc" in sim_out.read_text() and "dropped: header" in sim_out.read_text()


def test_the_sdks_lowcmd_has_our_crc_and_layout_but_not_unitrees_header(tmp_path, participant):
    """far-unitree-sdk writes what Go2Messages writes in the 12 motor slots, with a CRC our go2_dds
    computes alike, but head and level_flag 0 and slots 12-19 empty: why the controller does not write
    through it (robot_sim drops such a frame)."""
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    rd = DataReader(participant, Topic(participant, go2_dds.TOPIC_LOWCMD, go2_dds.LowCmd_))
    q, kp, kd = [0.1 * i - 0.5 for i in range(12)], [20.0 + i for i in range(12)], [0.5 + 0.05 * i for i in range(12)]
    code = ("import sys, time, json, unitree_interface as u\nq, kp, kd = json.loads(sys.argv[1])\n"
            "r = u.UnitreeInterface.create_go2('lo')\nc = r.create_zero_command()\n"
            "c.q_target, c.dq_target, c.kp, c.kd, c.tau_ff = q, [0.0] * 12, kp, kd, [0.0] * 12\n"
            "r.write_low_command(c)\ntime.sleep(2.0)\n")
    proc = subprocess.run([sys.executable, "-c", code, json.dumps([q, kp, kd])], capture_output=True, text=True,
                          timeout=60)
    frames = rd.take(100)
    assert proc.returncode == 0 and frames, proc.stdout + proc.stderr
    sdk = frames[-1]
    ours = go2_link.CMD.build(list(go2_link.Go2Messages(deploy.read_deploy_json(BLIND)).command(q, kp, kd)))
    assert go2_dds.crc_ok(sdk)  # the SDK's CRC over its C++ struct is go2_dds's over ours
    slots = slice(24, 24 + 36 * 12)  # motor_cmd[0:12] in the C struct (36 bytes each, from byte 24)
    assert go2_dds.c_bytes(sdk)[slots] == go2_dds.c_bytes(ours)[slots]
    assert list(sdk.head) == [0, 0] and sdk.level_flag == 0 and all(m.mode == 0 for m in sdk.motor_cmd[12:])
    assert list(ours.head) == [0xFE, 0xEF] and ours.level_flag == 0xFF


# A participant with Unitree's own Python type files (unitree_sdk2_python's unitree_sdk2py/idl/unitree_go/
# msg/dds_/: every 8-bit field `types.uint8`, XTypes 1.3 UINT8 in cyclonedds 11, where Unitree's C++
# types have octet / BYTE): a reader of rt/lowstate and rt/lowcmd, and a writer of LowStates that would
# damp the controller if they ever reached it (every joint at +3 rad, the remote's B pressed). Its
# type-lookup replies kill CycloneDDS 0.10.2 (far-unitree-sdk) with SIGSEGV.
FOREIGN = '''
import sys, time, types
from dataclasses import dataclass
import cyclonedds.idl as idl, cyclonedds.idl.annotations as annotate, cyclonedds.idl.types as t
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from vs_paper import go2_dds

def struct(name, **fields):
    cls = types.new_class(name, (idl.IdlStruct,), {"typename": f"unitree_go.msg.dds_.{name}"},
                          lambda ns: ns.update(__annotations__=fields))
    return annotate.autoid("sequential")(annotate.final(dataclass(cls)))

u8 = t.uint8
IMU = struct("IMUState_", quaternion=t.array[t.float32, 4], gyroscope=t.array[t.float32, 3],
             accelerometer=t.array[t.float32, 3], rpy=t.array[t.float32, 3], temperature=u8)
Motor = struct("MotorState_", mode=u8, q=t.float32, dq=t.float32, ddq=t.float32, tau_est=t.float32,
               q_raw=t.float32, dq_raw=t.float32, ddq_raw=t.float32, temperature=u8, lost=t.uint32,
               reserve=t.array[t.uint32, 2])
Bms = struct("BmsState_", version_high=u8, version_low=u8, status=u8, soc=u8, current=t.int32, cycle=t.uint16,
             bq_ntc=t.array[u8, 2], mcu_ntc=t.array[u8, 2], cell_vol=t.array[t.uint16, 15])
LowState = struct("LowState_", head=t.array[u8, 2], level_flag=u8, frame_reserve=u8, sn=t.array[t.uint32, 2],
                  version=t.array[t.uint32, 2], bandwidth=t.uint16, imu_state=IMU, motor_state=t.array[Motor, 20],
                  bms_state=Bms, foot_force=t.array[t.int16, 4], foot_force_est=t.array[t.int16, 4],
                  tick=t.uint32, wireless_remote=t.array[u8, 40], bit_flag=u8, adc_reel=t.float32,
                  temperature_ntc1=u8, temperature_ntc2=u8, power_v=t.float32, power_a=t.float32,
                  fan_frequency=t.array[t.uint16, 4], reserve=t.uint32, crc=t.uint32)
MotorCmd = struct("MotorCmd_", mode=u8, q=t.float32, dq=t.float32, tau=t.float32, kp=t.float32, kd=t.float32,
                  reserve=t.array[t.uint32, 3])
BmsCmd = struct("BmsCmd_", off=u8, reserve=t.array[u8, 3])
LowCmd = struct("LowCmd_", head=t.array[u8, 2], level_flag=u8, frame_reserve=u8, sn=t.array[t.uint32, 2],
                version=t.array[t.uint32, 2], bandwidth=t.uint16, motor_cmd=t.array[MotorCmd, 20], bms_cmd=BmsCmd,
                wireless_remote=t.array[u8, 40], led=t.array[u8, 12], fan=t.array[u8, 2], gpio=u8,
                reserve=t.uint32, crc=t.uint32)

domain = Domain(0, go2_dds.dds_config("lo"))
dp = DomainParticipant(0)
readers = [DataReader(dp, Topic(dp, "rt/lowstate", LowState)), DataReader(dp, Topic(dp, "rt/lowcmd", LowCmd))]
writer = DataWriter(dp, Topic(dp, "rt/lowstate", LowState))
bad = go2_dds.zero(go2_dds.LowState_)  # same numbers, same C layout: go2_dds computes its CRC
bad.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0]
for m in bad.motor_state:
    m.q = 3.0
bad.wireless_remote = go2_dds.pack_remote(0.0, 0.0, 0.0, 0.0, 1 << go2_dds.REMOTE_KEY_BITS["B"])
go2_dds.seal(bad)
msg = LowState(**{f: getattr(bad, f) for f in bad.__dataclass_fields__})
print("foreign: up", flush=True)
n, t_end = 0, time.monotonic() + float(sys.argv[1])
while time.monotonic() < t_end:
    writer.write(msg)
    n += sum(len(r.take(50)) for r in readers)
    time.sleep(0.005)
print(f"foreign: done, {n} samples read", flush=True)
'''


def spawn_foreign(tmp: Path, seconds: float) -> tuple[subprocess.Popen, Path]:
    (tmp / "foreign.py").write_text(FOREIGN)
    out = tmp / "foreign.txt"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, str(tmp / "foreign.py"), str(seconds)], cwd=ROOT, env=env,
                            stdout=out.open("w"), stderr=subprocess.STDOUT)
    return proc, out


def test_unitrees_python_types_on_the_domain_kill_the_sdks_cyclonedds(tmp_path):
    """The negative control of the next test: far-unitree-sdk's CycloneDDS 0.10.2 beside the same
    participant dies (SIGSEGV in its type-lookup reply handling, after "ddsi_xt_type_init_impl with
    invalid type object"): the crash the controller no longer has in it."""
    foreign, _ = spawn_foreign(tmp_path, 8.0)
    try:
        sdk = subprocess.run([sys.executable, "-c", "import time, unitree_interface as u\n"
                              "r = u.UnitreeInterface.create_go2('lo')\ntime.sleep(4.0)\nprint('alive')"],
                             capture_output=True, text=True, timeout=60)
    finally:
        foreign.kill()
        foreign.wait()
    assert sdk.returncode == -signal.SIGSEGV and "alive" not in sdk.stdout, (sdk.returncode, sdk.stdout, sdk.stderr)
    assert "invalid type object" in sdk.stdout + sdk.stderr


@pytest.fixture(scope="module")
def foreign_session(tmp_path_factory):
    """PLS_blind from lying, walking at 0.5 m/s, the remote only in LowState (no rt/wirelesscontroller,
    as with sport mode off), FOREIGN on the domain from the stand-up on, B pressed at PRESS_AT."""
    tmp = tmp_path_factory.mktemp("foreign")
    sim_out, ctl_out = tmp / "sim.txt", tmp / "ctl.txt"
    sim = spawn("vs_paper.robot_sim", ["--start", "lying", "--sticks", "0,0.5,0,0", "--no-remote-topic", "--press",
                                       f"B,{PRESS_AT}", "--log", str(tmp / "sim.npz")], sim_out, 60)
    foreign = None
    try:
        wait_for(sim_out, "waiting for LowCmd", sim)
        ctl = spawn("vs_paper.robot", ["--net", "lo", str(BLIND), "--seconds", "30", "--log", str(tmp / "ctl.npz")],
                    ctl_out, 50)
        try:
            wait_for(ctl_out, "standing up", ctl)
            foreign, foreign_out = spawn_foreign(tmp, PRESS_AT - 1.0)
            rc = ctl.wait(timeout=90)
            foreign_rc = foreign.wait(timeout=30)
        finally:
            for p in (ctl, foreign):
                if p is not None and p.poll() is None:
                    p.kill()
    finally:
        assert stop(sim) == 0, sim_out.read_text()
    return (dict(np.load(tmp / "sim.npz")), dict(np.load(tmp / "ctl.npz")), rc, ctl_out.read_text(), foreign_rc,
            foreign_out.read_text())


PRESS_AT = 9.0  # [s] after the first LowCmd: 3 s stand-up, 6 s of walking beside the foreign participant


def test_a_participant_with_unitrees_python_types_crashes_nothing_while_it_walks(foreign_session):
    sim, ctl, rc, out, foreign_rc, foreign_out = foreign_session
    assert foreign_rc == 0 and "foreign: done" in foreign_out, foreign_out  # it was there all along
    assert rc == 3 and "Traceback" not in out and "stood up" in out, (rc, out)
    walk = (ctl["phase"] == 1)
    assert walk.sum() >= 4.0 / 0.02  # walked until the press, not damped by the foreign LowStates (q = 3 rad)
    t = sim["t"] - sim["first_cmd_t"]
    during = (t > 3.5) & (t < PRESS_AT)
    assert upright(sim["qpos"][during]).all() and sim["qpos"][during][-1, 0] - sim["qpos"][during][0, 0] > 1.5
    assert len(sim["rejected_t"]) == 0


def test_the_remotes_b_in_lowstate_alone_damps(foreign_session):
    sim, ctl, rc, out, _, _ = foreign_session
    assert str(ctl["damped_because"]) == "the remote's B button", out
    pressed = sim["first_cmd_t"] + PRESS_AT
    kd = deploy.read_deploy_json(BLIND)["start"]["standup"]["kd"]
    damp = np.flatnonzero((sim["cmd_kp"] == 0).all(1) & np.isclose(sim["cmd_kd"], kd).all(1))
    assert damp.size and (damp == np.arange(damp[0], len(sim["cmd_t"]))).all()  # damping, and only damping after
    arrived = sim["cmd_t"][damp[0]]
    frozen = sum(d for t, d in zip(sim["stall_t"], sim["stall_s"]) if pressed < t <= arrived + 1e-3)
    assert 0 < arrived - pressed and arrived - pressed - frozen <= 0.100, (arrived - pressed, frozen)


def test_a_second_writer_of_lowcmd_is_refused_before_the_stand_up(tmp_path, participant):
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    w = DataWriter(participant, Topic(participant, go2_dds.TOPIC_LOWCMD, go2_dds.LowCmd_))
    try:
        sim, ctl, rc, out = session(tmp_path, ["--start", "lying"], ["--net", "lo", str(BLIND), "--seconds", "2"])
    finally:
        del w
    assert rc == 2 and "refused: something else writes rt/lowcmd" in out and "LowCmd_" in out, out
    assert len(sim["cmd_t"]) == 0 and len(sim["rejected_t"]) == 0  # the controller sent nothing at all
    assert len(ctl["t"]) == 0


def test_a_second_writer_of_lowcmd_during_the_walk_damps(tmp_path, participant):
    """The held-out check's two controllers: a second one starts writing its own targets mid-walk. The
    robot gets both streams (as a Go2 would: DDS does not arbitrate), until the controller damps."""
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    sim_out, ctl_out = tmp_path / "sim.txt", tmp_path / "ctl.txt"
    sim = spawn("vs_paper.robot_sim", ["--start", "lying", "--sticks", "0,0.5,0,0", "--log", str(tmp_path / "sim.npz")],
                sim_out, 60)
    other = lowcmd(np.asarray(deploy.read_deploy_json(BLIND)["default_joint_pos"]) + 0.3, 20.0, 0.9)
    try:
        wait_for(sim_out, "waiting for LowCmd", sim)
        ctl = spawn("vs_paper.robot", ["--net", "lo", str(BLIND), "--seconds", "30", "--log", str(tmp_path / "ctl.npz")],
                    ctl_out, 50)
        try:
            wait_for(ctl_out, "stood up", ctl)
            w = DataWriter(participant, Topic(participant, go2_dds.TOPIC_LOWCMD, go2_dds.LowCmd_))
            t_end = time.monotonic() + 2.0
            while time.monotonic() < t_end and ctl.poll() is None:
                w.write(other)
                time.sleep(0.002)
            rc = ctl.wait(timeout=30)
            del w
        finally:
            if ctl.poll() is None:
                ctl.kill()
    finally:
        assert stop(sim) == 0, sim_out.read_text()
    sim_log, out = dict(np.load(tmp_path / "sim.npz")), ctl_out.read_text()
    assert rc == 3 and "a second writer on rt/lowcmd" in out and "LowCmd_" in out, out
    intruder = np.flatnonzero(np.isclose(sim_log["cmd_kp"], 20.0).all(1))
    assert intruder.size > 10, "the second writer's frames never reached the robot"  # the conflict was real
    kd = deploy.read_deploy_json(BLIND)["start"]["standup"]["kd"]
    damp = np.flatnonzero((sim_log["cmd_kp"] == 0).all(1) & np.isclose(sim_log["cmd_kd"], kd).all(1))
    first_in = sim_log["cmd_t"][intruder[0]]
    # DDS announces the new writer with, or before, its first sample, so the damping may reach the robot in
    # the same instant as the intruder's first frame (a fresh clone saw 0.0 s): within 0.5 s of it is the check
    assert damp.size and sim_log["cmd_t"][damp[0]] - first_in <= 0.5, (damp.size, first_in)


@pytest.mark.slow  # about a minute on the 2-core VM (CPU-bound: 20 Python starts beside the burners)
def test_twenty_dry_runs_under_a_cpu_burner_all_exit_cleanly(tmp_path):
    """The held-out check's exit abort (1 in 30 dry runs under load: cyclonedds-cxx's
    ``EntityDelegate::prevent_callbacks`` assertion, rc 134, when far-unitree-sdk's C++ readers were
    destroyed at exit while a LowState callback ran) came from the SDK binding, which the controller no
    longer loads. 20 dry runs, four at a time, with every core kept busy by a spinning process."""
    sim_out = tmp_path / "sim.txt"
    sim = spawn("vs_paper.robot_sim", [], sim_out, 60)  # lying: standing with its motors off, it falls (above)
    burners = []
    results = []
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    try:
        wait_for(sim_out, "waiting for LowCmd", sim)
        burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(os.cpu_count() or 1)]
        t0 = time.monotonic()
        for _ in range(5):
            runs = [subprocess.Popen([sys.executable, "-m", "vs_paper.robot", "--net", "lo", "--dry-run", str(BLIND)],
                                     cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                    for _ in range(4)]
            results += [(p.wait(timeout=120), *p.communicate()) for p in runs]
        wall = time.monotonic() - t0
    finally:
        for b in burners:
            b.kill()
            b.wait()
        assert stop(sim) == 0, sim_out.read_text()
    print(f"20 dry runs in {wall:.0f} s beside {len(burners)} CPU burners")
    bad = [(rc, out[-300:], err[-300:]) for rc, out, err in results if rc != 0 or "nothing is sent" not in out]
    assert not bad and len(results) == 20, bad
    assert not any("Assertion" in err or "Traceback" in err for _, _, err in results)
