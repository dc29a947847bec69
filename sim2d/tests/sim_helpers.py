"""Helpers shared by sim2d's and sim3d's tests (pyproject's pytest pythonpath puts this directory
on sys.path, so `from sim_helpers import ...` works from `make test` and from one test file):
a sim2d model's gait trace, an env's rollout trace, and a virtual robot on a pty driven by ROBOTIS's dynamixel-sdk.
Each is parametrised by the simulator: the env class, the VirtualRobot's model."""
from __future__ import annotations

import contextlib
import os
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncWrite, PacketHandler, PortHandler

from bipedq_core import chain
from bipedq_core import profile as P
from sim2d.model import control_cycle
from sim2d.virtual_robot import VirtualRobot, open_pty

# dynamixel-sdk waits 2 x its 16 ms USB latency timer (+2 ms) for a status packet. On a loaded
# 2-core machine the virtual robot's thread can answer later than that (seen once in four
# fresh-clone runs: COMM_RX_TIMEOUT on a foot read), as the firmware boards' bus timeout is
# raised for the same reason (docs/architecture.md). 100 ms makes the wait about 0.2 s.
SDK_LATENCY_TIMER_MS = 100


def gait_run(model, cycles, action=12):
    """`cycles` control cycles of the open-loop gait with one paradigm action and no bias, on
    a sim2d BipedModel: per cycle (registers, present positions, distance)."""
    goals = [chain.goal_positions(P.GAIT_KEYFRAMES[k], chain.element_angles_cdeg(action, [0] * 7))
             for k in range(7)]
    clock = chain.GaitClock()
    out = []
    for _ in range(cycles):
        g = P.GAIT_STAND_POSE if clock.phase == 0 else goals[clock.phase - 1]
        out.append((control_cycle(model, g), model.present_positions(), model.distance_m))
        clock.tick()
    return out


def rollout(env_cls, seed, actions, terrain="flat", noise=0.0):
    """The trace of one episode of env_cls(terrain, sensor_noise_mN=noise) from reset(seed)
    under actions ((action, bias) pairs), up to a fall: what a replay must reproduce."""
    env = env_cls(terrain, sensor_noise_mN=noise)
    obs, info = env.reset(seed=seed)
    trace = [(obs["forces_mN"].tolist(), obs["state"], info["distance_m"])]
    for a, bias in actions:
        obs, r, term, trunc, info = env.step({"action": a, "bias_cdeg": bias})
        trace.append((obs["forces_mN"].tolist(), obs["state"], obs["phase"], r, term, info["distance_m"]))
        if term:
            break
    return trace


@contextlib.contextmanager
def dynamixel_bus(monkeypatch, **robot_kwargs):
    """(vr, port, packet_handler): a started VirtualRobot(master, **robot_kwargs) on a pty and
    dynamixel-sdk's port open on its other end; all closed on exit. A test module's `bus`
    fixture yields it from within this block."""
    import dynamixel_sdk.port_handler
    monkeypatch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", SDK_LATENCY_TIMER_MS)
    master, slave, path = open_pty()
    vr = VirtualRobot(master, **robot_kwargs).start()
    port = PortHandler(path)
    assert port.openPort() and port.setBaudRate(P.BUS_BAUD)
    try:
        yield vr, port, PacketHandler(1.0)
    finally:
        port.closePort()
        vr.stop()
        os.close(master)
        os.close(slave)


def sync_write_goals(port, ph, goals):
    gsw = GroupSyncWrite(port, ph, P.BUS_ADDR_GOAL_POSITION, 2)
    for i, g in enumerate(goals):
        gsw.addParam(i + 1, bytes([g & 0xFF, g >> 8]))
    assert gsw.txPacket() == COMM_SUCCESS


def wait_cycles(vr, n):
    deadline = time.monotonic() + 10
    while vr.cycles < n and time.monotonic() < deadline:
        time.sleep(0.001)
    assert vr.cycles == n


def retry(call, attempts=3):
    """call() (a dynamixel-sdk request: its result is the last but one of what it returns) up
    to `attempts` times until it succeeds. dynamixel-sdk waits ~34 ms for a reply (2 x its
    16 ms latency timer); on a loaded machine the virtual robot's thread can miss that once,
    so a client retries, as a real bus master does. A silent device still fails every attempt."""
    for _ in range(attempts):
        out = call()
        if out[-2] == COMM_SUCCESS:
            return out
    return out
