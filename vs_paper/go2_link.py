"""The controller's end of a Go2's low-level DDS link: LowState in, LowCmd out, and who else writes LowCmd.

:class:`Go2Link` is what ``vs_paper.robot`` drives a Go2 (or ``vs_paper.robot_sim``) through, on
``cyclonedds`` with the message types of :mod:`vs_paper.go2_dds` (Unitree's IDL, byte for byte and
CRC-checked both ways against Unitree's own SDK in tests/test_robot_dds.py). It is not Unitree's SDK
binding (far-unitree-sdk), for four reasons found on that binding (docs/robot.md): it cannot set the
LowCmd header Unitree's examples set; it does not expose LowState.wireless_remote, where the remote's
buttons come with every state; its CycloneDDS 0.10.2 dies (SIGSEGV) when any participant on the domain
answers a type lookup with XTypes 1.3 kinds, e.g. Unitree's own Python types (``uint8``) on a newer
cyclonedds; and its C++ layer aborts at exit now and then (``prevent_callbacks``).

What it does per call, all without blocking:

* ``read()``: the newest LowState whose CRC is right (one with a wrong CRC is dropped and counted, as
  the SDK does), in deploy.json's joint order, or None before the first;
* ``send(q, kp, kd)``: one LowCmd, header and unused slots as Unitree's examples fill them, CRC set; the
  controller calls it at every 2 ms poll, the rate at which Unitree's examples re-send;
* ``remote()``: sticks from LowState.wireless_remote, buttons from it OR'ed with rt/wirelesscontroller's
  (that topic may not exist with sport mode off);
* ``other_writers()``: every other DDS writer on rt/lowcmd the domain has announced (a second
  controller, or sport mode still running), whatever its type.

``write=False`` (a dry run) creates no LowCmd writer at all, so a dry run beside a running controller is
not a second writer.
"""
from __future__ import annotations

import numpy as np

from vs_paper import go2_dds
from vs_paper.deploy import rotation_matrix

STATE = go2_dds.Codec(go2_dds.LowState_)
CMD = go2_dds.Codec(go2_dds.LowCmd_)
REMOTE = go2_dds.Codec(go2_dds.WirelessController_)
ODOM = go2_dds.Codec(go2_dds.SportModeState_)
ROBOT_SLOTS = 12  # motor slots a Go2 has a motor in; the other 8 of the 20 get the examples' "stop" fill


def motor_slots(cfg: dict) -> np.ndarray:
    """``[12]``: the motor slot of each joint of deploy.json's joint_order (``sdk_motor_index``)."""
    try:
        slots = np.array([cfg["sdk_motor_index"][n] for n in cfg["joint_order"]])
    except (KeyError, TypeError) as e:
        raise ValueError(f"deploy.json: sdk_motor_index has no motor for joint {e}") from None
    if sorted(slots.tolist()) != list(range(ROBOT_SLOTS)):
        raise ValueError(f"deploy.json: sdk_motor_index {cfg['sdk_motor_index']} is not a permutation of 0-11")
    return slots


def lowcmd_template() -> list:
    """A LowCmd_ as Codec numbers, filled as Unitree's Go2 examples' InitLowCmd: head 0xFE 0xEF,
    level_flag 0xFF, every slot mode 1 at PosStopF / VelStopF with kp = kd = tau = 0 (CRC not set)."""
    flat = CMD.flatten(go2_dds.zero(go2_dds.LowCmd_))
    for i, b in enumerate(go2_dds.LOWCMD_HEAD):
        flat[CMD.index[("head", i)]] = b
    flat[CMD.index[("level_flag",)]] = go2_dds.LEVEL_LOW
    for i in range(go2_dds.NUM_SLOTS):
        for f, v in (("mode", go2_dds.MOTOR_MODE_SERVO), ("q", go2_dds.POS_STOP_F), ("dq", go2_dds.VEL_STOP_F)):
            flat[CMD.index[("motor_cmd", i, f)]] = v
    return flat


class Go2Messages:
    """The messages' numbers (:class:`vs_paper.go2_dds.Codec`) <-> the controller's arrays in deploy.json's
    joint order, without DDS: ``state(flat)`` reads a LowState_, ``command(q, kp, kd)`` fills a LowCmd_
    (header and unused slots as :func:`lowcmd_template`, CRC set). tests/test_robot_sim.py drives the
    MuJoCo Go2 through these in lockstep."""

    def __init__(self, cfg: dict):
        self.slots = motor_slots(cfg)
        self._cmd = lowcmd_template()
        self._i_cmd = {f: [CMD.index[("motor_cmd", int(s), f)] for s in self.slots] for f in ("q", "kp", "kd")}
        for f in ("dq", "tau"):  # the robot's own slots: no velocity target, no feed-forward torque
            for s in self.slots:
                self._cmd[CMD.index[("motor_cmd", int(s), f)]] = 0.0
        idx = STATE.index
        self._i = {"q": [idx[("motor_state", int(s), "q")] for s in self.slots],
                   "dq": [idx[("motor_state", int(s), "dq")] for s in self.slots],
                   "tau": [idx[("motor_state", int(s), "tau_est")] for s in self.slots],
                   "quat": [idx[("imu_state", "quaternion", j)] for j in range(4)],
                   "gyro": [idx[("imu_state", "gyroscope", j)] for j in range(3)],
                   "acc": [idx[("imu_state", "accelerometer", j)] for j in range(3)]}
        self._i_remote = [idx[("wireless_remote", j)] for j in range(40)]
        self._i_tick = idx[("tick",)]

    def state(self, flat) -> dict:
        """q, dq, tau ``[12]`` [rad, rad/s, N·m], quat (w, x, y, z), gyro [rad/s], acc [m/s^2], tick [ms]
        and remote (lx, ly, rx, ry, keys) of a LowState_."""
        state = {k: np.array([flat[i] for i in ix], np.float64) for k, ix in self._i.items()}
        state["tick"] = int(flat[self._i_tick])
        state["remote"] = go2_dds.parse_remote([flat[i] for i in self._i_remote])
        return state

    def command(self, q, kp, kd) -> list:
        """A LowCmd_: targets q [rad], gains kp [N·m/rad], kd [N·m·s/rad] ``[12]`` (joint order), CRC set.
        The list returned is reused by the next call."""
        flat = self._cmd
        for f, v in (("q", q), ("kp", kp), ("kd", kd)):
            for i, x in zip(self._i_cmd[f], np.asarray(v, np.float64)):
                flat[i] = float(x)
        flat[CMD.crc_index] = CMD.crc(flat)
        return flat


class Go2Link:
    """A Go2's rt/lowstate, rt/lowcmd, rt/wirelesscontroller (and rt/odommodestate with ``odometry``,
    robot_sim's) on DDS domain 0 via network interface ``net``, in deploy.json's joint order."""

    def __init__(self, net: str, cfg: dict, odometry: bool = False, write: bool = True):
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import Domain, DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.domain = Domain(go2_dds.DOMAIN_ID, go2_dds.dds_config(net))  # must outlive the participant
        dp = self.dp = DomainParticipant(go2_dds.DOMAIN_ID)
        # the QoS of Unitree's SDK: readers best effort and keep the newest only, the LowCmd writer reliable
        newest = Qos(Policy.History.KeepLast(1), Policy.Reliability.BestEffort)
        def topic(name, cls):
            return Topic(dp, name, cls)
        self.state_r = DataReader(dp, topic(go2_dds.TOPIC_LOWSTATE, go2_dds.LowState_), qos=newest)
        self.remote_r = DataReader(dp, topic(go2_dds.TOPIC_WIRELESS, go2_dds.WirelessController_), qos=newest)
        self.odom_r = (DataReader(dp, topic(go2_dds.TOPIC_ODOM, go2_dds.SportModeState_), qos=newest)
                       if odometry else None)
        self.cmd_w = (DataWriter(dp, topic(go2_dds.TOPIC_LOWCMD, go2_dds.LowCmd_),
                                 qos=Qos(Policy.History.KeepLast(1), Policy.Reliability.Reliable(0)))
                      if write else None)
        self.pubs_r = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
        self._writers: dict = {}  # DCPSPublication key -> "participant ..., type ..." for rt/lowcmd, alive
        self._own = str(self.cmd_w.guid) if self.cmd_w is not None else None
        self.msg = Go2Messages(cfg)
        self._state = None  # the last good LowState's Codec numbers
        self._keys_topic = 0  # rt/wirelesscontroller's buttons, last received
        self._remote = (0.0, 0.0, 0.0, 0.0, 0)  # the newest good LowState's wireless_remote
        self._odom = None
        self.crc_dropped = 0  # LowStates dropped for a wrong CRC

    def read(self):
        """The newest good LowState as a dict: q, dq, tau ``[12]`` [rad, rad/s, N·m], quat (w, x, y, z),
        gyro [rad/s], acc [m/s^2], tick [ms], remote (lx, ly, rx, ry, keys) (and lin_vel [m/s], body
        frame, with ``odometry`` once it has come, else None); None before the first."""
        for data, _ in go2_dds.take_cdr(self.state_r, 4):
            flat = STATE.from_cdr(data)
            if flat[STATE.crc_index] == STATE.crc(flat):
                self._state = flat
            else:
                self.crc_dropped += 1
        if self._state is None:
            return None
        state = self.msg.state(self._state)
        self._remote = state["remote"]
        if self.odom_r is not None:
            for data, _ in go2_dds.take_cdr(self.odom_r, 4):
                o = ODOM.from_cdr(data)
                self._odom = np.array([o[ODOM.index[("velocity", j)]] for j in range(3)])
            state["lin_vel"] = None if self._odom is None else rotation_matrix(state["quat"]).T @ self._odom
        return state

    def send(self, q, kp, kd) -> None:
        """One LowCmd: targets q [rad], gains kp [N·m/rad], kd [N·m·s/rad] ``[12]`` (joint order)."""
        go2_dds.write_cdr(self.cmd_w, CMD.cdr(self.msg.command(q, kp, kd)))

    def remote(self):
        """``(lx, ly, rx, ry, keys)``: the sticks of the newest LowState's wireless_remote, its button bits
        OR'ed with those last received on rt/wirelesscontroller (go2_dds.REMOTE_KEY_BITS)."""
        for data, _ in go2_dds.take_cdr(self.remote_r, 4):
            self._keys_topic = int(REMOTE.from_cdr(data)[REMOTE.index[("keys",)]])
        lx, ly, rx, ry, keys = self._remote
        return lx, ly, rx, ry, keys | self._keys_topic

    def other_writers(self) -> list[str]:
        """Every DDS writer on rt/lowcmd, other than this link's own, that the domain has announced and
        not yet withdrawn: ``["participant <guid>, type <type name>", ...]``."""
        from cyclonedds.core import InstanceState

        for s in self.pubs_r.take(64):
            key = str(s.key)
            if s.sample_info.instance_state != InstanceState.Alive:
                self._writers.pop(key, None)
            elif s.topic_name == go2_dds.TOPIC_LOWCMD and key != self._own:
                self._writers[key] = f"participant {s.participant_key}, type {s.type_name}"
        return sorted(self._writers.values())
