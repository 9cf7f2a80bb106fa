"""A MuJoCo Go2 that speaks the Go2's DDS: rehearse ``vs_paper.robot`` without a robot, and test it.

``python -m vs_paper.robot_sim`` runs assets/go2.xml (every collision sphere touches the floor, the joints
stop at the Go2's hard limits) in real time at its physics step (5 ms) and, like a Go2 in low-level mode,
on DDS domain 0:

* publishes ``unitree_go::msg::dds_::LowState_`` on ``rt/lowstate`` after every physics step: motor
  slots 0-11 in the Go2's motor order (go2_dds.MOTOR_ORDER), IMU quaternion, gyroscope and
  accelerometer (with a MEMS IMU's noise), ``tick`` = milliseconds since start, and the CRC the SDK checks;
* reads ``LowCmd_`` from ``rt/lowcmd``, drops any whose CRC is wrong (as the robot does) and any not
  filled as Unitree's Go2 examples fill it (:func:`lowcmd_fault`: head 0xFE 0xEF, level_flag 0xFF, no
  gain or torque in the 8 slots without a motor), each counted and reported, and applies the newest
  valid one at every physics step as the motor drivers do:
  tau = clip(tau_ff + kp (q_des - q) + kd (dq_des - dq), +-torque limit) for a motor in mode 1, 0 otherwise;
* sends the remote (``--sticks``, ``--press``) in every LowState's ``wireless_remote`` (Unitree's
  40-byte layout, go2_dds.parse_remote) and, unless ``--no-remote-topic`` (a Go2 with sport mode off may
  not publish it), as ``WirelessController_`` on ``rt/wirelesscontroller``; and sport mode's odometry
  ``SportModeState_`` on ``rt/odommodestate`` (a real Go2 sends that only with sport mode on;
  ``vs_paper.robot --sim`` reads it for a policy that is not blind).

Until the first LowCmd the motors are off (mode 0): the robot starts lying down (``--start lying``,
folded as a Go2 lies) or standing at the default pose (``--start standing``). ``--push`` and
``--stop-publishing-after`` time their events from the first valid LowCmd (the controller's start);
``--press`` and ``--log`` (what happened: trunk trajectory, received commands, rejected frames, an
.npz) too.

On ``lo`` it configures CycloneDDS for unicast discovery, as the SDK does there (go2_dds.dds_config).
A physics step that comes more than 20 ms late (the machine stalled this process) is logged, and the
simulation resumes from then rather than catching up on physics no one could watch or control.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time

import numpy as np

from vs_paper import go2, go2_dds

LYING_POSE = np.array([0.0, 1.25, -2.5] * 4)  # [rad] hip, thigh, calf per leg: folded, as a Go2 lies
STALL_S = 0.020  # [s] a gap this long in the physics loop is logged as a stall of this process
# [rad/s], [m/s^2]: white noise on the IMU's gyroscope and accelerometer, about a MEMS IMU's at 500 Hz, as
# a robot at rest sends (vs_paper.robot tells a new LowState from a repeat by its readings and its tick)
GYRO_NOISE, ACC_NOISE = 0.005, 0.02


class SimGo2:
    """The MuJoCo side: motor slots <-> joints by name, the motor drivers' PD, the IMU.

    ``apply(flat)`` stores the command of slots 0-11 from a LowCmd_ as :class:`go2_dds.Codec` numbers;
    ``step()`` advances one physics step [s] = ``dt`` under it (plus an optional world-frame force [N] on
    the trunk); ``low_state(tick)`` and ``odometry()`` give the messages as Codec numbers, CRC set.
    """

    STATE, CMD, ODOM = (go2_dds.Codec(c) for c in (go2_dds.LowState_, go2_dds.LowCmd_, go2_dds.SportModeState_))

    def __init__(self, start: str = "lying", seed: int = 0):
        import mujoco

        self.mj = mujoco
        self.m = go2.load_model(contacts="all")
        self.d = mujoco.MjData(self.m)
        self.dt = float(self.m.opt.timestep)
        joint = [self.m.joint(f"{name}_joint") for name in go2_dds.MOTOR_ORDER]
        # the Go2's mechanical stops at its hard joint limits (the MJCF has no ranges; training never
        # reached them, but a robot lying down rests on them)
        for j, lim in zip(joint, go2.HARD_LIMITS[[go2.JOINT_NAMES.index(n) for n in go2_dds.MOTOR_ORDER]]):
            self.m.jnt_limited[j.id] = 1
            self.m.jnt_range[j.id] = lim
        self.qpos_i = np.array([j.qposadr[0] for j in joint])
        self.qvel_i = np.array([j.dofadr[0] for j in joint])
        self.act_i = np.array([self.m.actuator(name).id for name in go2_dds.MOTOR_ORDER])
        self.sim_only = [i for i in range(self.m.nu) if i not in set(self.act_i)]  # push motors: kept at 0
        self.tau_max = go2.TORQUE_LIMITS.astype(np.float64)  # [N·m], slot order = go2 joint order
        self.trunk = self.m.body("trunk").id
        self.imu = self.m.site("imu").id
        self.mode = np.zeros(12)
        self.q_des = np.zeros(12)
        self.dq_des = np.zeros(12)
        self.kp = np.zeros(12)
        self.kd = np.zeros(12)
        self.tau_ff = np.zeros(12)
        self.force = np.zeros(3)  # [N] world frame, on the trunk
        self.remote = go2_dds.pack_remote(0.0, 0.0, 0.0, 0.0)  # LowState_.wireless_remote's 40 bytes
        self.t = 0.0  # [s] simulated
        self.rng = np.random.default_rng(seed)
        S, C, OD = self.STATE.index, self.CMD.index, self.ODOM.index
        self._state = self.STATE.flatten(go2_dds.zero(go2_dds.LowState_))
        self._odom = self.ODOM.flatten(go2_dds.zero(go2_dds.SportModeState_))
        self._i_motor = {f: [S[("motor_state", i, f)] for i in range(12)] for f in ("mode", "q", "dq", "tau_est",
                                                                                    "temperature")}
        self._i_remote = [S[("wireless_remote", j)] for j in range(40)]
        self._i_imu = {f: [S[("imu_state", f, j)] for j in range(n)]
                       for f, n in (("quaternion", 4), ("gyroscope", 3), ("accelerometer", 3), ("rpy", 3))}
        self._i_cmd = {f: [C[("motor_cmd", i, f)] for i in range(12)] for f in ("mode", "q", "dq", "tau", "kp", "kd")}
        self._i_odom = {f: [OD[(f, j)] for j in range(3)] for f in ("position", "velocity")}
        self._i_odom["quaternion"] = [OD[("imu_state", "quaternion", j)] for j in range(4)]
        self.reset(start)

    def reset(self, start: str) -> None:
        mj, d = self.mj, self.d
        mj.mj_resetData(self.m, d)
        d.qpos[:] = go2.DEFAULT_QPOS
        if start == "lying":  # settle folded on the floor, holding the pose, then let go (motors off)
            d.qpos[self.qpos_i] = LYING_POSE
            d.qpos[2] = 0.15
            hold = (LYING_POSE, np.full(12, 40.0), np.full(12, 1.0))
            for _ in range(int(1.0 / self.dt)):
                self._pd_step(np.ones(12), *hold, np.zeros(12), np.zeros(12))
        elif start != "standing":
            raise ValueError(f"--start {start!r}: lying or standing")
        d.qvel[:] = 0.0
        mj.mj_forward(self.m, d)

    def apply(self, flat) -> None:
        """Take a LowCmd_ (its Codec numbers, CRC already checked) as the motors' command."""
        fields = (("mode", "mode"), ("q", "q_des"), ("dq", "dq_des"), ("kp", "kp"), ("kd", "kd"), ("tau", "tau_ff"))
        for f, attr in fields:
            setattr(self, attr, np.array([flat[i] for i in self._i_cmd[f]], float))

    def _pd_step(self, on, q_des, kp, kd, dq_des, tau_ff) -> None:
        d = self.d
        q, dq = d.qpos[self.qpos_i], d.qvel[self.qvel_i]
        tau = np.clip(tau_ff + kp * (q_des - q) + kd * (dq_des - dq), -self.tau_max, self.tau_max)
        d.ctrl[self.act_i] = np.where(on == go2_dds.MOTOR_MODE_SERVO, tau, 0.0)
        d.ctrl[self.sim_only] = 0.0
        d.xfrc_applied[self.trunk, :3] = self.force
        self.mj.mj_step(self.m, d)

    def step(self) -> None:
        self._pd_step(self.mode, self.q_des, self.kp, self.kd, self.dq_des, self.tau_ff)
        self.t += self.dt
        if not np.all(np.isfinite(self.d.qpos)):
            raise FloatingPointError(f"the simulation became NaN at t = {self.t:.3f} s")

    def imu_reading(self):
        """(quaternion (w, x, y, z), gyroscope [rad/s], accelerometer [m/s^2]) in the trunk frame."""
        d = self.d
        quat = d.qpos[3:7].copy()
        self.mj.mj_rnePostConstraint(self.m, d)
        acc = np.zeros(6)
        self.mj.mj_objectAcceleration(self.m, d, self.mj.mjtObj.mjOBJ_SITE, self.imu, acc, 1)
        return quat, d.qvel[3:6].copy(), acc[3:]  # free joint: angular velocity is in the body frame

    def low_state(self, tick: int) -> list:
        """The LowState_ now, as Codec numbers with the CRC set: motor slot i is joint MOTOR_ORDER[i]."""
        st = self._state
        quat, gyro, acc = self.imu_reading()
        gyro = gyro + self.rng.normal(0.0, GYRO_NOISE, 3)
        acc = acc + self.rng.normal(0.0, ACC_NOISE, 3)
        w, x, y, z = quat
        rpy = (np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)), np.arcsin(np.clip(2 * (w * y - z * x), -1, 1)),
               np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
        for f, v in (("quaternion", quat), ("gyroscope", gyro), ("accelerometer", acc), ("rpy", rpy)):
            for i, x_ in zip(self._i_imu[f], v):
                st[i] = float(x_)
        d = self.d
        for f, v in (("q", d.qpos[self.qpos_i]), ("dq", d.qvel[self.qvel_i]), ("tau_est", d.ctrl[self.act_i])):
            for i, x_ in zip(self._i_motor[f], v):
                st[i] = float(x_)
        for i, m in zip(self._i_motor["mode"], self.mode):
            st[i] = int(m)
        for i in self._i_motor["temperature"]:
            st[i] = 30
        for i, b in zip(self._i_remote, self.remote):
            st[i] = b
        st[self.STATE.index[("tick",)]] = tick & 0xFFFFFFFF
        st[self.STATE.crc_index] = self.STATE.crc(st)
        return st

    def odometry(self) -> list:
        """Sport mode's SportModeState_ now (Codec numbers): world-frame position and velocity, yaw rate."""
        o, d = self._odom, self.d
        for f, v in (("position", d.qpos[0:3]), ("velocity", d.qvel[0:3]), ("quaternion", d.qpos[3:7])):
            for i, x_ in zip(self._i_odom[f], v):
                o[i] = float(x_)
        o[self.ODOM.index[("yaw_speed",)]] = float(d.qvel[5])  # body z rate: the yaw rate when level
        return o


_C = SimGo2.CMD.index
_HEADER = [(_C[("head", 0)], go2_dds.LOWCMD_HEAD[0]), (_C[("head", 1)], go2_dds.LOWCMD_HEAD[1]),
           (_C[("level_flag",)], go2_dds.LEVEL_LOW)]
_UNUSED = [_C[("motor_cmd", i, f)] for i in range(12, go2_dds.NUM_SLOTS) for f in ("kp", "kd", "tau")]


def lowcmd_fault(flat) -> str | None:
    """Why a LowCmd_ (Codec numbers) is not taken, or None: a wrong CRC (the robot drops such a frame),
    or a header or unused slot not as Unitree's Go2 examples fill them (head 0xFE 0xEF, level_flag 0xFF,
    slots 12-19 without gain or torque). Whether a Go2 checks the header is not known; this robot does,
    so that a controller that passes here sends what the examples send."""
    if flat[SimGo2.CMD.crc_index] != SimGo2.CMD.crc(flat):
        return "crc"
    if any(flat[i] != v for i, v in _HEADER):
        return "header"
    if any(flat[i] != 0 for i in _UNUSED):
        return "unused slot"
    return None


def _floats(text: str, n: int, what: str) -> list[float]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != n:
        raise argparse.ArgumentTypeError(f"{what}: want {n} comma-separated numbers, got {text!r}")
    return v


def _press(text: str) -> tuple[str, float]:
    key, _, at = text.partition(",")
    if key not in go2_dds.REMOTE_KEY_BITS:
        raise argparse.ArgumentTypeError(f"--press {text!r}: BUTTON is one of {', '.join(go2_dds.REMOTE_KEY_BITS)}")
    return key, _floats(at, 1, "--press AT")[0]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m vs_paper.robot_sim", description=__doc__.split("\n")[0])
    p.add_argument("--net", default="lo", help="network interface for DDS (default lo: this machine only)")
    p.add_argument("--seconds", type=float, default=0.0, help="stop after this long [s] (default: until Ctrl-C)")
    p.add_argument("--start", choices=("lying", "standing"), default="lying")
    p.add_argument("--sticks", default="0,0,0,0", type=lambda s: _floats(s, 4, "--sticks"),
                   help="the remote's sticks lx,ly,rx,ry in [-1, 1] (vs_paper.robot: ly = forward speed)")
    p.add_argument("--press", default=None, type=_press, metavar="BUTTON,AT",
                   help="hold the remote's BUTTON (B, A, ...) from AT s after the first LowCmd on")
    p.add_argument("--no-remote-topic", action="store_true",
                   help="do not publish rt/wirelesscontroller (the remote only in LowState.wireless_remote)")
    p.add_argument("--push", default=None, type=lambda s: _floats(s, 4, "--push"),
                   help="AT,FX,FY,DURATION: a world-frame force [N] on the trunk AT s after the first LowCmd")
    p.add_argument("--stop-publishing-after", type=float, default=None,
                   help="stop sending LowState this long [s] after the first LowCmd (the link-loss test)")
    p.add_argument("--log", default=None, help="write the run to this .npz on exit")
    p.add_argument("--realtime", type=int, default=0, metavar="PRIORITY",
                   help="run under SCHED_FIFO at this priority (1-99; needs root): a robot does not pause")
    a = p.parse_args(argv)
    if not (len(a.sticks) == 4 and all(-1 <= x <= 1 for x in a.sticks)):
        p.error(f"--sticks {a.sticks}: each in [-1, 1]")
    return serve(a)


class Dds:
    """The robot's DDS endpoints on ``net``, moving Codec numbers (cyclonedds' per-field (de)serializer
    costs ~1 ms a message in Python; the Codec's bytes are tested identical to it). ``write_*`` publish;
    ``take_cmds()`` -> [(arrival [s, monotonic], written [s, Unix time, the sender's clock], LowCmd_
    numbers)] of every frame since the last call."""

    def __init__(self, net: str):
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import Domain, DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.domain = Domain(go2_dds.DOMAIN_ID, go2_dds.dds_config(net))  # must outlive the participant
        dp = self.dp = DomainParticipant(go2_dds.DOMAIN_ID)
        self.state_w = DataWriter(dp, Topic(dp, go2_dds.TOPIC_LOWSTATE, go2_dds.LowState_))
        self.odom_w = DataWriter(dp, Topic(dp, go2_dds.TOPIC_ODOM, go2_dds.SportModeState_))
        self.remote_w = DataWriter(dp, Topic(dp, go2_dds.TOPIC_WIRELESS, go2_dds.WirelessController_))
        # every frame between two physics steps (the SDK sends every 2 ms), each to be CRC-checked
        self.cmd_r = DataReader(dp, Topic(dp, go2_dds.TOPIC_LOWCMD, go2_dds.LowCmd_),
                                qos=Qos(Policy.History.KeepLast(64), Policy.Reliability.BestEffort))

    def write_state(self, flat) -> None:
        go2_dds.write_cdr(self.state_w, SimGo2.STATE.cdr(flat))

    def write_odom(self, flat) -> None:
        go2_dds.write_cdr(self.odom_w, SimGo2.ODOM.cdr(flat))

    def write_remote(self, lx, ly, rx, ry, keys=0) -> None:
        go2_dds.write_cdr(self.remote_w, REMOTE.cdr([lx, ly, rx, ry, keys]))

    def take_cmds(self) -> list:
        now = time.monotonic()
        return [(now, info.source_timestamp * 1e-9, SimGo2.CMD.from_cdr(data))
                for data, info in go2_dds.take_cdr(self.cmd_r, 64)]


REMOTE = go2_dds.Codec(go2_dds.WirelessController_)


def _apply_commands(dds, sim, log: dict) -> float | None:
    """Take every LowCmd that arrived, drop those :func:`lowcmd_fault` finds fault with (each counted,
    the first of each kind reported), apply the others in order; the arrival time of the first applied."""
    first = None
    for arrived, written, cmd in dds.take_cmds():
        if fault := lowcmd_fault(cmd):
            if not any(f == fault for f in log["rejected_why"]):
                print(f"robot_sim: LowCmd dropped: {fault} not as the robot / Unitree's examples have it", flush=True)
            log["rejected_t"].append(arrived)
            log["rejected_why"].append(fault)
            continue
        first = first or arrived
        sim.apply(cmd)
        log["cmd_t"].append(arrived)
        log["cmd_written"].append(written)
        log["cmd_q"].append(sim.q_des.astype(np.float32))
        log["cmd_kp"].append(sim.kp.astype(np.float32))
        log["cmd_kd"].append(sim.kd.astype(np.float32))
    return first


def _publish(a, dds, sim, log: dict, k: int, since: float, publishing: bool) -> None:
    """Physics step ``k``'s messages: the LowState (until --stop-publishing-after), the remote in it and
    on its topic (every 10th step), the odometry (every 4th)."""
    keys = 0
    if a.press is not None and 0 <= a.press[1] <= since:
        keys = 1 << go2_dds.REMOTE_KEY_BITS[a.press[0]]
    sim.remote = go2_dds.pack_remote(*a.sticks, keys)
    if publishing:
        tick = int(round(sim.t * 1e3))
        st = sim.low_state(tick)
        log["pub_t"].append(time.monotonic())
        log["pub_wall"].append(time.time())  # the clock DDS source timestamps use
        dds.write_state(st)
        log["pub_tick"].append(tick)
        log["pub_q"].append(np.array(sim.d.qpos[sim.qpos_i], np.float32))
    if k % 4 == 0:
        dds.write_odom(sim.odometry())
    if k % 10 == 0 and not a.no_remote_topic:
        dds.write_remote(*a.sticks, keys)


def serve(a) -> int:
    if a.realtime:
        from vs_paper.robot import realtime

        realtime(a.realtime, say=lambda m: print(f"robot_sim: {m}", file=sys.stderr))
    sim = SimGo2(a.start)
    dds = Dds(a.net)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    # t, sim_t [s] (monotonic, simulated), qpos, qvel per physics step; pub_*: each LowState sent (monotonic and
    # Unix time, tick, motor q); cmd_*: each valid LowCmd (arrival, written by its sender, q, kp, kd);
    # rejected_t, rejected_why: frames dropped and why (lowcmd_fault); stall_t, stall_s: late steps (the
    # machine stalled us)
    log = {k: [] for k in ("t", "sim_t", "qpos", "qvel", "pub_t", "pub_wall", "pub_tick", "pub_q", "cmd_t",
                           "cmd_written", "cmd_q", "cmd_kp", "cmd_kd", "rejected_t", "rejected_why", "stall_t",
                           "stall_s")}
    publishing = True
    t0 = time.monotonic()
    first_cmd = None  # monotonic time of the first valid LowCmd
    next_t, k = t0, 0
    print(f"robot_sim: Go2 on DDS domain 0 via {a.net}, {a.start}, physics {sim.dt * 1e3:.0f} ms; "
          "waiting for LowCmd on rt/lowcmd", flush=True)
    while not stop and not (a.seconds and time.monotonic() - t0 >= a.seconds):
        now = time.monotonic()
        if now < next_t:
            time.sleep(next_t - now)
            now = time.monotonic()
        if now - next_t > STALL_S:
            # this step is late: the machine stalled this process. The simulated world stood still with
            # it, so resume from now instead of catching up on physics that no one could see or control
            log["stall_t"].append(now)
            log["stall_s"].append(now - next_t)
            next_t = now
        applied = _apply_commands(dds, sim, log)  # every step, before the next: not in an `or`
        first_cmd = first_cmd or applied
        since = time.monotonic() - first_cmd if first_cmd else -1.0
        if a.push is not None:
            at, fx, fy, dur = a.push
            sim.force[:] = (fx, fy, 0.0) if at <= since < at + dur else 0.0
        sim.step()
        k += 1
        if publishing and a.stop_publishing_after is not None and since >= a.stop_publishing_after:
            publishing = False
            print(f"robot_sim: stopped publishing LowState ({since:.3f} s after the first LowCmd)", flush=True)
        _publish(a, dds, sim, log, k, since, publishing)
        log["t"].append(time.monotonic())
        log["sim_t"].append(sim.t)
        log["qpos"].append(sim.d.qpos.copy())
        log["qvel"].append(sim.d.qvel.copy())
        next_t += sim.dt
    why = {f: log["rejected_why"].count(f) for f in ("crc", "header", "unused slot")}
    print(f"robot_sim: {len(log['cmd_t'])} LowCmd applied, {why['crc']} dropped for a wrong CRC, "
          f"{why['header'] + why['unused slot']} for their header or unused slots, "
          f"{len(log['stall_t'])} stalls of this process over {STALL_S * 1e3:.0f} ms; "
          f"trunk at x = {sim.d.qpos[0]:.2f} m, z = {sim.d.qpos[2]:.2f} m", flush=True)
    if a.log:
        out = {k: np.asarray(v) for k, v in log.items()}
        out["first_cmd_t"] = np.float64(first_cmd if first_cmd else np.nan)
        out["dt"] = np.float64(sim.dt)
        np.savez(a.log, **out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
