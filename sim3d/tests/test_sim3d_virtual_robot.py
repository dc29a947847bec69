"""The virtual Dynamixel robot serving sim3d's MuJoCo robot, driven by ROBOTIS's dynamixel-sdk:
the same bus, the same lock-step, the same registers as the model serves."""
import struct

import pytest
from dynamixel_sdk import COMM_SUCCESS

from bipedq_core import profile as P
from sim2d.virtual_robot import FOOT_IDS
from sim3d.model import Bioloid3D
from sim_helpers import dynamixel_bus, retry, sync_write_goals, wait_cycles


@pytest.fixture
def bus(monkeypatch):
    with dynamixel_bus(monkeypatch, model=Bioloid3D("flat")) as b:
        yield b


def test_every_device_answers_ping_with_its_model_number(bus):
    vr, port, ph = bus
    for dxl_id in list(range(1, 19)) + list(FOOT_IDS):
        model, result, error = retry(lambda: ph.ping(port, dxl_id))
        assert result == COMM_SUCCESS and error == 0
        assert model == (P.BUS_SERVO_MODEL_NUMBER if dxl_id <= 18 else P.BUS_FOOT_MODEL_NUMBER)


def test_a_sync_write_runs_one_period_of_sim3d_and_the_foot_boards_serve_its_forces(bus):
    vr, port, ph = bus
    for k in range(1, 4):
        sync_write_goals(port, ph, list(P.GAIT_STAND_POSE))
        wait_cycles(vr, k)
    assert vr.model.cycles == 3
    forces, pitch, roll = vr.model.foot_registers()
    for side, dxl_id in enumerate(FOOT_IDS):
        data, result, error = retry(lambda: ph.readTxRx(port, dxl_id, P.BUS_ADDR_FOOT_FORCES, P.BUS_FOOT_READ_BYTES))
        assert result == COMM_SUCCESS and error == 0
        assert list(struct.unpack_from("<4H", bytes(data))) == forces[4 * side:4 * side + 4]
        assert struct.unpack_from("<hh", bytes(data), 8) == (pitch[side], roll[side])
    # the robot stands on its feet: most of its weight on the boards
    assert sum(forces) > 0.8 * P.ROBOT_MASS_G * 9.81


def test_a_silenced_foot_board_stops_answering(bus):
    vr, port, ph = bus
    vr.silence(FOOT_IDS[0])
    _, result, _ = ph.ping(port, FOOT_IDS[0])
    assert result != COMM_SUCCESS
    vr.silence(FOOT_IDS[0], False)
    _, result, _ = retry(lambda: ph.ping(port, FOOT_IDS[0]))
    assert result == COMM_SUCCESS
