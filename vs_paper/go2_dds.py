"""The Go2's low-level DDS messages: IDL types, their C layout and the CRC the robot checks.

A Go2 speaks DDS (domain 0): it publishes ``unitree_go::msg::dds_::LowState_`` on ``rt/lowstate`` and
reads ``unitree_go::msg::dds_::LowCmd_`` from ``rt/lowcmd``; the remote's sticks and buttons come in every
LowState (``wireless_remote``, :func:`parse_remote`) and, with sport mode on, as ``WirelessController_`` on
``rt/wirelesscontroller``. The types below are those of Unitree's unitree_sdk2 IDL
(``unitree_go/msg/dds_/*.idl``), field for field and in order, written as ``cyclonedds`` IDL dataclasses
(@final, sequential ids: plain XCDR1 on the wire, as unitree_sdk2 sends).

The CRC: the last field, ``crc``, is Unitree's ``Crc32Core`` over the message as a C struct in memory
(natural alignment, zero padding, little-endian) taken as 32-bit words, all but that last word:
MSB-first CRC-32, polynomial 0x04C11DB7, initial value 0xFFFFFFFF, no final XOR. Both ends check it:
the robot drops a LowCmd whose CRC is wrong, and the SDK drops such a LowState, so a message whose
layout differs from the robot's by one byte fails both ways. :func:`c_bytes` derives the C layout
from the dataclasses (sizeof LowCmd_ = 812 and LowState_ = 1180 bytes, tested against unitree_sdk2's).

Motor slots: both messages carry 20; a Go2 uses 0-11 in the order of :data:`MOTOR_ORDER`
(FR, FL, RR, RL legs; hip, thigh, calf each).
"""
# no `from __future__ import annotations`: cyclonedds reads the field annotations as objects

import struct
import typing
import zlib
from dataclasses import dataclass, fields

import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as types
from cyclonedds.idl import IdlStruct

TOPIC_LOWSTATE = "rt/lowstate"
TOPIC_LOWCMD = "rt/lowcmd"
TOPIC_WIRELESS = "rt/wirelesscontroller"
TOPIC_ODOM = "rt/odommodestate"  # SportModeState_ as far-unitree-sdk reads it (read_odom_state)
DOMAIN_ID = 0  # unitree_sdk2 always uses domain 0
NUM_SLOTS = 20  # motor slots in LowState_ / LowCmd_
# The Go2's motor index -> joint (unitree_sdk2's go2 examples: FR_0 = 0 ... RL_2 = 11), as MuJoCo joint names
MOTOR_ORDER = ("FR_hip", "FR_thigh", "FR_calf", "FL_hip", "FL_thigh", "FL_calf",
               "RR_hip", "RR_thigh", "RR_calf", "RL_hip", "RL_thigh", "RL_calf")
MOTOR_MODE_SERVO = 0x01  # MotorCmd_.mode: PD servo ("FOC" mode); 0 = motor off
# LowCmd_'s header and its unused slots as Unitree's Go2 examples fill them (unitree_sdk2
# example/go2/go2_stand_example.cpp InitLowCmd, unitree_sdk2_python's go2_stand_example.py): head 0xFE
# 0xEF, level_flag 0xFF (low-level control), and every slot the robot has no motor for in servo mode
# at the "stop" position and velocity with no gain and no torque
LOWCMD_HEAD = (0xFE, 0xEF)
LEVEL_LOW = 0xFF
POS_STOP_F = 2.146e9  # [rad] "no position loop" (float32 2146000000)
VEL_STOP_F = 16000.0  # [rad/s] "no velocity loop"
# LowState_.wireless_remote: the remote's 40 bytes as Unitree's xRockerBtnDataStruct (unitree_sdk2
# example/h2x/low_level/gamepad.hpp; the Go2's firmware fills it whether or not sport mode runs): head[2],
# a uint16 of button bits (xKeySwitchUnion), then float32 lx, rx, ry, L2, ly, then 16 idle bytes
REMOTE_KEY_BITS = {"R1": 0, "L1": 1, "start": 2, "select": 3, "R2": 4, "L2": 5, "F1": 6, "F2": 7,
                   "A": 8, "B": 9, "X": 10, "Y": 11, "up": 12, "right": 13, "down": 14, "left": 15}
_REMOTE = struct.Struct("<2xH5f16x")  # 40 bytes: head, btn, lx, rx, ry, L2, ly, idle


def _go(name: str) -> str:
    return f"unitree_go.msg.dds_.{name}"


@dataclass
@annotate.final
@annotate.autoid("sequential")
class IMUState_(IdlStruct, typename=_go("IMUState_")):
    quaternion: types.array[types.float32, 4]  # (w, x, y, z)
    gyroscope: types.array[types.float32, 3]  # [rad/s], body frame
    accelerometer: types.array[types.float32, 3]  # [m/s^2], body frame
    rpy: types.array[types.float32, 3]  # [rad]
    temperature: types.byte


@dataclass
@annotate.final
@annotate.autoid("sequential")
class MotorState_(IdlStruct, typename=_go("MotorState_")):
    mode: types.byte
    q: types.float32  # [rad]
    dq: types.float32  # [rad/s]
    ddq: types.float32  # [rad/s^2]
    tau_est: types.float32  # [N·m]
    q_raw: types.float32
    dq_raw: types.float32
    ddq_raw: types.float32
    temperature: types.byte
    lost: types.uint32
    reserve: types.array[types.uint32, 2]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class BmsState_(IdlStruct, typename=_go("BmsState_")):
    version_high: types.byte
    version_low: types.byte
    status: types.byte
    soc: types.byte
    current: types.int32
    cycle: types.uint16
    bq_ntc: types.array[types.byte, 2]
    mcu_ntc: types.array[types.byte, 2]
    cell_vol: types.array[types.uint16, 15]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class LowState_(IdlStruct, typename=_go("LowState_")):
    head: types.array[types.byte, 2]
    level_flag: types.byte
    frame_reserve: types.byte
    sn: types.array[types.uint32, 2]
    version: types.array[types.uint32, 2]
    bandwidth: types.uint16
    imu_state: IMUState_
    motor_state: types.array[MotorState_, 20]
    bms_state: BmsState_
    foot_force: types.array[types.int16, 4]
    foot_force_est: types.array[types.int16, 4]
    tick: types.uint32  # [ms] on the robot
    wireless_remote: types.array[types.byte, 40]
    bit_flag: types.byte
    adc_reel: types.float32
    temperature_ntc1: types.byte
    temperature_ntc2: types.byte
    power_v: types.float32
    power_a: types.float32
    fan_frequency: types.array[types.uint16, 4]
    reserve: types.uint32
    crc: types.uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class MotorCmd_(IdlStruct, typename=_go("MotorCmd_")):
    mode: types.byte
    q: types.float32  # [rad]
    dq: types.float32  # [rad/s]
    tau: types.float32  # [N·m] feed-forward
    kp: types.float32  # [N·m/rad]
    kd: types.float32  # [N·m·s/rad]
    reserve: types.array[types.uint32, 3]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class BmsCmd_(IdlStruct, typename=_go("BmsCmd_")):
    off: types.byte
    reserve: types.array[types.byte, 3]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class LowCmd_(IdlStruct, typename=_go("LowCmd_")):
    head: types.array[types.byte, 2]
    level_flag: types.byte
    frame_reserve: types.byte
    sn: types.array[types.uint32, 2]
    version: types.array[types.uint32, 2]
    bandwidth: types.uint16
    motor_cmd: types.array[MotorCmd_, 20]
    bms_cmd: BmsCmd_
    wireless_remote: types.array[types.byte, 40]
    led: types.array[types.byte, 12]
    fan: types.array[types.byte, 2]
    gpio: types.byte
    reserve: types.uint32
    crc: types.uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class WirelessController_(IdlStruct, typename=_go("WirelessController_")):
    lx: types.float32  # sticks in [-1, 1]
    ly: types.float32
    rx: types.float32
    ry: types.float32
    keys: types.uint16  # one bit per button: REMOTE_KEY_BITS


@dataclass
@annotate.final
@annotate.autoid("sequential")
class TimeSpec_(IdlStruct, typename=_go("TimeSpec_")):
    sec: types.int32
    nanosec: types.uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class PathPoint_(IdlStruct, typename=_go("PathPoint_")):
    t_from_start: types.float32
    x: types.float32
    y: types.float32
    yaw: types.float32
    vx: types.float32
    vy: types.float32
    vyaw: types.float32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class SportModeState_(IdlStruct, typename=_go("SportModeState_")):
    """Sport mode's state estimate. A Go2 publishes it only with sport mode on (not in low-level
    control); robot_sim publishes it on :data:`TOPIC_ODOM` for policies that need the base velocity."""
    stamp: TimeSpec_
    error_code: types.uint32
    imu_state: IMUState_
    mode: types.byte
    progress: types.float32
    gait_type: types.byte
    foot_raise_height: types.float32
    position: types.array[types.float32, 3]  # [m], world frame
    body_height: types.float32
    velocity: types.array[types.float32, 3]  # [m/s], world frame
    yaw_speed: types.float32  # [rad/s]
    range_obstacle: types.array[types.float32, 4]
    foot_force: types.array[types.int16, 4]
    foot_position_body: types.array[types.float32, 12]
    foot_speed_body: types.array[types.float32, 12]
    path_point: types.array[PathPoint_, 10]


_PRIM = {"byte": "B", "uint8": "B", "int8": "b", "uint16": "H", "int16": "h", "uint32": "I", "int32": "i",
         "float32": "f", "uint64": "Q", "int64": "q", "float64": "d"}


def _kind(hint):
    """('prim', struct code) | ('array', element kind, n) | ('struct', class) for one field's type hint."""
    if typing.get_origin(hint) is typing.Annotated:
        base, meta = typing.get_args(hint)[:2]
        if isinstance(meta, str):
            return ("prim", _PRIM[meta])
        if isinstance(meta, types.array):
            return ("array", _kind(typing.get_args(base)[0]), meta.length)
    if isinstance(hint, type) and issubclass(hint, IdlStruct):
        return ("struct", hint)
    raise TypeError(f"no C layout for field type {hint!r}")


_LAYOUTS: dict = {}


def _layout(cls) -> tuple[str, int, list]:
    """``(struct format without byte order, alignment, [(field name, kind)])`` of IDL struct ``cls`` laid
    out as a C compiler does: each member at a multiple of its alignment, the size a multiple of the
    struct's (the largest member's). Computed once per class."""
    if cls in _LAYOUTS:
        return _LAYOUTS[cls]
    hints = typing.get_type_hints(cls, include_extras=True)
    fmt, size, align, members = "", 0, 1, []

    def add(code: str, a: int):
        nonlocal fmt, size, align
        pad = -size % a
        fmt += "x" * pad + code
        size += pad + struct.calcsize("<" + code)
        align = max(align, a)

    def member(kind):
        nonlocal align
        if kind[0] == "prim":
            add(kind[1], struct.calcsize("<" + kind[1]))
        elif kind[0] == "array":
            for _ in range(kind[2]):
                member(kind[1])
        else:
            sub_fmt, sub_align, _ = _layout(kind[1])
            pad = -size % sub_align
            add("x" * pad + sub_fmt, 1)  # sub_fmt carries its own inner and tail padding
            align = max(align, sub_align)

    for f in fields(cls):
        kind = _kind(hints[f.name])
        members.append((f.name, kind))
        member(kind)
    add("", align)  # tail padding
    _LAYOUTS[cls] = (fmt, align, members)
    return _LAYOUTS[cls]


def _flat(value, kind, out: list) -> None:
    if kind[0] == "prim":
        out.append(value)
    elif kind[0] == "array":
        if len(value) != kind[2]:
            raise ValueError(f"array of length {len(value)} where the IDL says {kind[2]}")
        for x in value:
            _flat(x, kind[1], out)
    else:
        for name, k in _layout(kind[1])[2]:
            _flat(getattr(value, name), k, out)


_STRUCTS: dict = {}


def c_bytes(msg: IdlStruct) -> bytes:
    """The message as the C struct unitree_sdk2 holds in memory (what its CRC is computed over)."""
    cls = type(msg)
    if cls not in _STRUCTS:
        _STRUCTS[cls] = struct.Struct("<" + _layout(cls)[0])
    values: list = []
    _flat(msg, ("struct", cls), values)
    return _STRUCTS[cls].pack(*values)


def _build(kind, it):
    if kind[0] == "prim":
        return next(it)
    if kind[0] == "array":
        return [_build(kind[1], it) for _ in range(kind[2])]
    return kind[1](**{name: _build(k, it) for name, k in _layout(kind[1])[2]})


def from_c_bytes(cls, data: bytes):
    """The inverse of :func:`c_bytes`: an instance of ``cls`` from its C struct bytes."""
    if cls not in _STRUCTS:
        _STRUCTS[cls] = struct.Struct("<" + _layout(cls)[0])
    if len(data) != _STRUCTS[cls].size:
        raise ValueError(f"{cls.__name__} is {_STRUCTS[cls].size} bytes as a C struct, got {len(data)}")
    return _build(("struct", cls), iter(_STRUCTS[cls].unpack(data)))


def flip_byte(msg: IdlStruct, index: int, mask: int = 0x01) -> IdlStruct:
    """A copy of ``msg`` with byte ``index`` of its C struct XORed with ``mask`` and the CRC left as it
    was: what a corrupted frame looks like to the receiver (tests: the robot must drop it)."""
    b = bytearray(c_bytes(msg))
    b[index] ^= mask
    return from_c_bytes(type(msg), bytes(b))


def zero(cls):
    """An instance of IDL struct ``cls`` with every number 0 and every array full length."""
    def value(kind):
        if kind[0] == "prim":
            return 0.0 if kind[1] in "fd" else 0
        if kind[0] == "array":
            return [value(kind[1]) for _ in range(kind[2])]
        return zero(kind[1])
    return cls(**{name: value(kind) for name, kind in _layout(cls)[2]})


class Codec:
    """One IDL struct type as a flat list of its numbers (declaration order), for the 200-500 Hz paths.

    cyclonedds' own (de)serializer walks the dataclasses in Python: 1 ms for a LowState_ and 0.6 ms for a
    LowCmd_ here, most of a 5 ms physics step. A Codec packs the same numbers with one ``struct`` call
    each: ``cdr(flat)`` is what ``msg.serialize()`` gives (XCDR1, little-endian: each number aligned to
    its size from the body's start, no padding after a nested struct), ``from_cdr`` its inverse, and
    ``crc(flat)`` the robot's CRC over the C layout. ``index[path]`` is a number's position, e.g.
    ``index[("motor_state", 3, "q")]``. Tested equal to cyclonedds' serializer and :func:`c_bytes`.
    """

    HEADER = b"\x00\x01\x00\x00"  # CDR_LE encapsulation, no options

    def __init__(self, cls):
        self.cls = cls
        self.paths: list[tuple] = []
        codes: list[str] = []

        def walk(kind, path):
            if kind[0] == "prim":
                self.paths.append(path)
                codes.append(kind[1])
            elif kind[0] == "array":
                for i in range(kind[2]):
                    walk(kind[1], path + (i,))
            else:
                for name, k in _layout(kind[1])[2]:
                    walk(k, path + (name,))

        walk(("struct", cls), ())
        self.index = {p: i for i, p in enumerate(self.paths)}
        fmt, off = "", 0
        for c in codes:
            size = struct.calcsize("<" + c)
            pad = -off % size
            fmt += "x" * pad + c
            off += pad + size
        self._cdr = struct.Struct("<" + fmt + "x" * (-off % 4))  # DataWriter.write pads to 4 bytes too
        self._cdr_in = struct.Struct("<" + fmt)  # a sender need not pad
        self._c = struct.Struct("<" + _layout(cls)[0])
        self.crc_index = self.index.get(("crc",))

    def flatten(self, msg) -> list:
        out: list = []
        _flat(msg, ("struct", self.cls), out)
        return out

    def build(self, flat):
        return _build(("struct", self.cls), iter(flat))

    def cdr(self, flat) -> bytes:
        return self.HEADER + self._cdr.pack(*flat)

    def from_cdr(self, data: bytes) -> tuple:
        if data[:2] != self.HEADER[:2] or not 4 + self._cdr_in.size <= len(data) <= 4 + self._cdr.size:
            raise ValueError(f"not a little-endian XCDR1 {self.cls.__name__} ({4 + self._cdr_in.size} bytes): "
                             f"{len(data)} bytes starting {data[:4].hex()}")
        return self._cdr_in.unpack_from(data, 4)

    def crc(self, flat) -> int:
        b = self._c.pack(*flat)
        return crc32_core(b[:len(b) - 4])


_BITREV = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))


def crc32_core(words: bytes) -> int:
    """Unitree's Crc32Core over ``words`` (little-endian uint32s): CRC-32 MSB first, polynomial
    0x04C11DB7, init 0xFFFFFFFF, no final XOR (= CRC-32/MPEG-2 of each word's big-endian bytes).
    Computed with zlib's reflected CRC-32 on bit-reversed bytes (microseconds, not a bit loop)."""
    if len(words) % 4:
        raise ValueError(f"crc32_core takes whole 32-bit words, got {len(words)} bytes")
    n = len(words) // 4
    big = struct.pack(f">{n}I", *struct.unpack(f"<{n}I", words))
    reflected = zlib.crc32(big.translate(_BITREV)) ^ 0xFFFFFFFF  # undo zlib's final XOR
    return int(f"{reflected:032b}"[::-1], 2)


def message_crc(msg: IdlStruct) -> int:
    """The CRC the robot expects in ``msg.crc``: over every 32-bit word of the C struct but the last."""
    b = c_bytes(msg)
    return crc32_core(b[:len(b) - 4])


def seal(msg: IdlStruct) -> IdlStruct:
    """Set ``msg.crc`` to :func:`message_crc` and return ``msg``."""
    msg.crc = message_crc(msg)
    return msg


def crc_ok(msg: IdlStruct) -> bool:
    return msg.crc == message_crc(msg)


def parse_remote(raw) -> tuple[float, float, float, float, int]:
    """``(lx, ly, rx, ry, keys)`` from LowState_.wireless_remote (40 bytes, :data:`_REMOTE`'s layout);
    ``keys``: one bit per button, :data:`REMOTE_KEY_BITS`."""
    keys, lx, rx, ry, _l2, ly = _REMOTE.unpack(bytes(bytearray(raw)))
    return lx, ly, rx, ry, keys


def pack_remote(lx: float, ly: float, rx: float, ry: float, keys: int = 0) -> list[int]:
    """The inverse of :func:`parse_remote`: the 40 bytes of LowState_.wireless_remote (head and idle 0)."""
    return list(_REMOTE.pack(keys, lx, rx, ry, 0.0, ly))


def write_cdr(writer, data: bytes) -> None:
    """Write one sample's serialized bytes (a :class:`Codec`'s ``cdr``) on a cyclonedds DataWriter: what
    ``DataWriter.write`` does after its own (per-field, Python) serializer."""
    from cyclonedds._clayer import ddspy_write

    if (ret := ddspy_write(writer._ref, data)) < 0:
        raise RuntimeError(f"DDS write failed ({ret}) on {writer.topic.name}")


def take_cdr(reader, n: int) -> list:
    """Up to ``n`` samples from a cyclonedds DataReader as ``[(bytes, SampleInfo)]``, valid data only,
    oldest first: what ``DataReader.take`` does before its own (per-field, Python) deserializer."""
    from cyclonedds._clayer import ddspy_take
    from cyclonedds.core import InstanceState, SampleState, ViewState

    ret = ddspy_take(reader._ref, SampleState.Any | ViewState.Any | InstanceState.Any, n)
    if isinstance(ret, int):
        raise RuntimeError(f"DDS take failed ({ret}) on {reader.topic.name}")
    return [(data, info) for data, info in ret if info.valid_data]


def dds_config(interface: str = "lo") -> str:
    """CycloneDDS XML for domain 0 on ``interface`` that unitree_sdk2 (CycloneDDS 0.10.2) can discover.

    On ``lo``, which has no MULTICAST flag, CycloneDDS 0.10 (in the SDK) turns multicast off and finds
    peers by unicast to 127.0.0.1 on the participant-index ports (7410 + 2 i), while CycloneDDS 11 (the
    ``cyclonedds`` wheel) presumes multicast works on ``lo`` and announces itself only on 239.255.0.1:
    the two never meet. So on ``lo`` this participant takes a participant index and unicast discovery,
    as the SDK does. On a real interface (eth0 to a robot) both use multicast: no change needed.
    """
    if interface != "lo":
        return (f'<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface name="{interface}"/>'
                '</Interfaces></General></Domain></CycloneDDS>')
    return ('<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces>'
            '<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>'
            '<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>')
