"""The virtual robot on a pty, driven by ROBOTIS's own dynamixel-sdk, and fed garbage."""
import os
import random
import struct

import pytest
from dynamixel_sdk import COMM_SUCCESS

from bipedq_core import profile as P
from sim2d import dynamixel as D
from sim2d.model import BipedModel, control_cycle
from sim2d.virtual_robot import FOOT_IDS, VirtualRobot
from sim_helpers import dynamixel_bus, retry, sync_write_goals, wait_cycles


@pytest.fixture
def bus(monkeypatch):
    with dynamixel_bus(monkeypatch, terrain="flat", seed=0) as b:
        yield b


def test_every_device_answers_ping_with_its_model_number(bus):
    vr, port, ph = bus
    for dxl_id in list(range(1, 19)) + list(FOOT_IDS):
        model, result, error = retry(lambda: ph.ping(port, dxl_id))
        assert result == COMM_SUCCESS and error == 0
        assert model == (P.BUS_SERVO_MODEL_NUMBER if dxl_id <= 18 else P.BUS_FOOT_MODEL_NUMBER)


def test_sync_writes_lock_step_the_model_and_reads_never_advance_it(bus):
    vr, port, ph = bus
    for _ in range(5):
        ph.readTxRx(port, FOOT_IDS[0], P.BUS_ADDR_FOOT_FORCES, P.BUS_FOOT_READ_BYTES)
    assert vr.cycles == 0
    for k in range(1, 31):
        sync_write_goals(port, ph, P.GAIT_STAND_POSE)
        wait_cycles(vr, k)
    # what the boards serve is what the env's control cycle computes on the same model
    twin = BipedModel("flat", seed=0)
    for _ in range(30):
        registers = control_cycle(twin, P.GAIT_STAND_POSE)
    for side, dxl_id in enumerate(FOOT_IDS):
        data, result, error = ph.readTxRx(port, dxl_id, P.BUS_ADDR_FOOT_FORCES, P.BUS_FOOT_READ_BYTES)
        assert result == COMM_SUCCESS and error == 0
        forces = list(struct.unpack_from("<4H", bytes(data), 0))
        pitch, roll = struct.unpack_from("<hh", bytes(data), 8)
        assert forces == registers[0][4 * side: 4 * side + 4]
        assert (pitch, roll) == (registers[1][side], registers[2][side])
    assert vr.cycles == 30 and not vr.fallen


def test_present_position_follows_the_goal_at_servo_speed(bus):
    vr, port, ph = bus
    goals = list(P.GAIT_STAND_POSE)
    goals[0] = P.GAIT_STAND_POSE[0] + 200   # right shoulder forward by ~59 degrees
    for k in range(1, 6):
        sync_write_goals(port, ph, goals)
        wait_cycles(vr, k)
        pos, result, _ = ph.read2ByteTxRx(port, 1, P.BUS_ADDR_PRESENT_POSITION)
        assert result == COMM_SUCCESS
        # 59 rpm for 10 ms is 3.54 degrees = 12.1 counts per control period
        assert 0 <= pos - P.GAIT_STAND_POSE[0] <= 12.1 * k + 1
    assert pos > P.GAIT_STAND_POSE[0]
    for k in range(6, 80):
        sync_write_goals(port, ph, goals)
    wait_cycles(vr, 79)
    pos, _, _ = ph.read2ByteTxRx(port, 1, P.BUS_ADDR_PRESENT_POSITION)
    assert abs(pos - goals[0]) <= 3


def test_a_silenced_device_stops_answering(bus):
    vr, port, ph = bus
    vr.silence(FOOT_IDS[1])
    _, result, _ = ph.ping(port, FOOT_IDS[1])
    assert result != COMM_SUCCESS
    _, result, _ = retry(lambda: ph.ping(port, FOOT_IDS[0]))
    assert result == COMM_SUCCESS
    vr.silence(FOOT_IDS[1], False)
    assert retry(lambda: ph.ping(port, FOOT_IDS[1]))[1] == COMM_SUCCESS


def test_bad_requests_get_an_error_status(bus):
    vr, port, ph = bus
    _, result, error = ph.readTxRx(port, 3, 45, 10)          # past the table
    assert result == COMM_SUCCESS and error & D.ERR_RANGE


# ---- garbage on the bus, through the pure byte-fed core ----
def fresh():
    r, w = os.pipe()
    vr = VirtualRobot(r)
    return vr, (r, w)


def test_bad_checksum_unknown_id_and_truncated_packets_get_no_reply():
    vr, fds = fresh()
    ping = D.instruction_packet(1, D.PING)
    assert vr.feed(ping) == D.status_packet(1, 0)
    bad = bytearray(ping)
    bad[-1] ^= 0x55
    assert vr.feed(bytes(bad)) == b""
    assert vr.feed(D.instruction_packet(77, D.PING)) == b""
    truncated = D.instruction_packet(2, D.READ, bytes([36, 2]))[:-2]
    # the truncated packet swallows bytes of the next one, fails its checksum, and the
    # parser rescans: the ping after it is still answered
    reply = vr.feed(truncated + ping)
    assert reply in (b"", D.status_packet(1, 0))
    assert vr.feed(ping) == D.status_packet(1, 0)
    vr.parser.reset()
    assert vr.feed(ping) == D.status_packet(1, 0)
    assert vr.cycles == 0
    for fd in fds:
        os.close(fd)


def test_random_garbage_never_crashes_and_the_bus_recovers():
    vr, fds = fresh()
    rng = random.Random(7)
    sync = D.instruction_packet(D.BROADCAST_ID, D.SYNC_WRITE, bytes([30, 2]) + b"".join(
        bytes([i + 1, g & 0xFF, g >> 8]) for i, g in enumerate(P.GAIT_STAND_POSE)))
    for _ in range(400):
        kind = rng.random()
        if kind < 0.4:
            chunk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
        elif kind < 0.7:
            chunk = b"\xff\xff" + bytes(rng.randrange(256) for _ in range(rng.randrange(0, 12)))
        else:
            pkt = bytearray(rng.choice([sync, D.instruction_packet(rng.randrange(256), rng.randrange(256),
                                                                   bytes(rng.randrange(256) for _ in range(3)))]))
            if rng.random() < 0.5:
                pkt[rng.randrange(len(pkt))] = rng.randrange(256)
            chunk = bytes(pkt)
        vr.feed(chunk)
    vr.parser.reset()
    assert vr.feed(D.instruction_packet(5, D.PING)) == D.status_packet(5, 0)
    for fd in fds:
        os.close(fd)
