"""The Go2's DDS messages (vs_paper.go2_dds): C layout, CRC, the fast codec against cyclonedds' serializer.

That these match the robot's own is shown against the real SDK in tests/test_robot_dds.py (the SDK checks
the CRC of every LowState over its C++ struct, and reads each motor slot); here, what can be checked
without a second process: sizes as in unitree_sdk2, the CRC against a bit-by-bit transcription of
Unitree's Crc32Core, the codec byte for byte against cyclonedds.
"""
import random
import struct

import pytest

from vs_paper import go2, go2_dds


def crc32_core_bitwise(words: bytes) -> int:
    """Unitree's Crc32Core as written in unitree_sdk2 (bit loop over 32-bit words), for reference."""
    crc, poly = 0xFFFFFFFF, 0x04C11DB7
    for (data,) in struct.iter_unpack("<I", words):
        bit = 1 << 31
        for _ in range(32):
            crc = ((crc << 1) & 0xFFFFFFFF) ^ poly if crc & 0x80000000 else (crc << 1) & 0xFFFFFFFF
            if data & bit:
                crc ^= poly
            bit >>= 1
    return crc


def test_c_layout_sizes_are_unitree_sdk2s():
    # sizeof(unitree_go::msg::dds_::LowCmd_) = 812, LowState_ = 1180 in unitree_sdk2 (the CRC covers all but
    # the last 4 bytes); the SDK's struct sizes are also what its CRC check in test_robot_dds.py exercises
    assert len(go2_dds.c_bytes(go2_dds.zero(go2_dds.LowCmd_))) == 812
    assert len(go2_dds.c_bytes(go2_dds.zero(go2_dds.LowState_))) == 1180
    assert len(go2_dds.c_bytes(go2_dds.zero(go2_dds.MotorCmd_))) == 36
    assert len(go2_dds.c_bytes(go2_dds.zero(go2_dds.MotorState_))) == 48
    assert len(go2_dds.c_bytes(go2_dds.zero(go2_dds.IMUState_))) == 56  # 13 floats, 1 byte, 3 padding
    # padding is where a C compiler puts it: bandwidth (2 bytes) at 20, then 2 bytes of padding, since
    # MotorCmd_ is 4-aligned: motor_cmd[0].mode at 24, 3 bytes of padding, motor_cmd[0].q at 28; gpio at 802
    m = go2_dds.zero(go2_dds.LowCmd_)
    m.bandwidth, m.motor_cmd[0].mode, m.motor_cmd[0].q, m.gpio = 0x1234, 7, 1.5, 9
    b = go2_dds.c_bytes(m)
    assert b[20:22] == b"\x34\x12" and b[22:24] == b"\0\0" and b[24] == 7 and b[25:28] == b"\0\0\0"
    assert struct.unpack_from("<f", b, 28)[0] == 1.5 and b[802] == 9


@pytest.mark.parametrize("n", [0, 4, 8, 100, 808])
def test_crc_matches_the_bitwise_algorithm(n):
    data = random.Random(n).randbytes(n)
    assert go2_dds.crc32_core(data) == crc32_core_bitwise(data)


def test_crc_regression_value_and_errors():
    # a frozen value: any change to the CRC or to the C layout of LowCmd_ changes it
    m = go2_dds.zero(go2_dds.LowCmd_)
    m.head, m.level_flag = [0xFE, 0xEF], 0xFF
    for i in range(12):
        m.motor_cmd[i].mode, m.motor_cmd[i].kp, m.motor_cmd[i].kd = 1, 40.0, 1.25
    assert go2_dds.message_crc(m) == crc32_core_bitwise(go2_dds.c_bytes(m)[:-4])
    assert go2_dds.message_crc(m) == 0x94C8C60B
    with pytest.raises(ValueError, match="whole 32-bit words"):
        go2_dds.crc32_core(b"abc")


def test_a_flipped_byte_breaks_the_crc_and_round_trips():
    m = go2_dds.zero(go2_dds.LowCmd_)
    m.motor_cmd[3].kp = 7.5
    go2_dds.seal(m)
    assert go2_dds.crc_ok(m) and go2_dds.from_c_bytes(go2_dds.LowCmd_, go2_dds.c_bytes(m)) == m
    for i in (0, 2, 24, 28, 31, 700, 802):  # head, level_flag, motor 0's mode, q's first and last byte, deep in, gpio
        bad = go2_dds.flip_byte(m, i)
        assert not go2_dds.crc_ok(bad), i
    for i in (23, 25, 803):  # padding: not on the wire, not in the message
        assert go2_dds.crc_ok(go2_dds.flip_byte(m, i)), i


@pytest.mark.parametrize("cls", [go2_dds.LowState_, go2_dds.LowCmd_, go2_dds.WirelessController_,
                                 go2_dds.SportModeState_])
def test_codec_is_cyclonedds_serializer_byte_for_byte(cls):
    c = go2_dds.Codec(cls)
    rng = random.Random(1)
    flat = [rng.uniform(-3, 3) if isinstance(v, float) else rng.randrange(0, 120) for v in c.flatten(go2_dds.zero(cls))]
    msg = c.build(flat)
    ser = msg.serialize()
    assert c.cdr(flat) == ser.ljust(len(c.cdr(flat)), b"\0")  # DataWriter.write pads to 4 bytes, as cdr() does
    assert list(c.from_cdr(ser)) == c.flatten(cls.deserialize(ser))
    if c.crc_index is not None:
        assert c.crc(flat) == go2_dds.message_crc(msg)
    with pytest.raises(ValueError, match="XCDR1"):
        c.from_cdr(ser[:-8])


def test_motor_order_is_the_go2s_and_ours():
    legs, joints = ("FR", "FL", "RR", "RL"), ("hip", "thigh", "calf")
    assert go2_dds.MOTOR_ORDER == tuple(f"{leg}_{j}" for leg in legs for j in joints)
    assert go2_dds.MOTOR_ORDER == go2.JOINT_NAMES
    idx = go2_dds.Codec(go2_dds.LowState_).index
    assert idx[("motor_state", 1, "q")] < idx[("motor_state", 2, "q")]  # slots in array order


def test_loopback_config_uses_unicast_discovery():
    lo, eth = go2_dds.dds_config("lo"), go2_dds.dds_config("eth0")
    assert "<AllowMulticast>false</AllowMulticast>" in lo and '<Peer address="127.0.0.1"/>' in lo
    assert "ParticipantIndex>auto" in lo and 'name="eth0"' in eth and "Peer" not in eth
    assert go2_dds.DOMAIN_ID == 0


def test_remote_layout_is_unitrees_xrockerbtndatastruct():
    # unitree_sdk2 example/h2x/low_level/gamepad.hpp: uint8 head[2]; xKeySwitchUnion btn (uint16, R1 the
    # lowest bit ... B bit 9 ... left bit 15); float lx, rx, ry, L2, ly; uint8 idle[16]: 40 bytes
    raw = bytearray(40)
    raw[0:2] = b"\xab\xcd"  # head: ignored
    struct.pack_into("<H", raw, 2, (1 << 9) | (1 << 0))  # B and R1
    struct.pack_into("<5f", raw, 4, 0.125, -0.25, 0.5, 0.75, -1.0)  # lx, rx, ry, L2, ly
    raw[24:40] = bytes(range(16))  # idle
    assert go2_dds.parse_remote(list(raw)) == (0.125, -1.0, -0.25, 0.5, 0x201)
    back = bytes(go2_dds.pack_remote(0.125, -1.0, -0.25, 0.5, 0x201))
    assert len(back) == 40 and back[2:8] == bytes(raw[2:8]) and back[20:24] == bytes(raw[20:24])
    assert go2_dds.REMOTE_KEY_BITS["B"] == 9 and go2_dds.REMOTE_KEY_BITS["left"] == 15
    assert sorted(go2_dds.REMOTE_KEY_BITS.values()) == list(range(16))


def test_lowcmd_header_constants_are_unitrees_examples():
    # unitree_sdk2 example/go2/go2_stand_example.cpp: PosStopF (2.146E+9f), VelStopF (16000.0f),
    # head 0xFE 0xEF, level_flag 0xFF
    assert go2_dds.LOWCMD_HEAD == (0xFE, 0xEF) and go2_dds.LEVEL_LOW == 0xFF
    assert struct.unpack("<f", struct.pack("<f", go2_dds.POS_STOP_F))[0] == 2146000000.0
    assert go2_dds.VEL_STOP_F == 16000.0
