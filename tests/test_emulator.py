"""The emulator (rx200_opt.hardware.emulator), driven through the real dynamixel_sdk over its pseudo-terminal."""

import numpy as np
import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler
from hypothesis import given
from hypothesis import strategies as st

from rx200_opt.errors import InputError
from rx200_opt.hardware.bus import SerialPort
from rx200_opt.hardware.emulator import Emulator, FaultSpec
from rx200_opt.hardware.emulator.protocol import PacketReader, packet, stuff, unstuff


@given(st.binary(max_size=64))
def test_stuffing_round_trips_and_leaves_no_header_in_the_body(body):
    s = stuff(body)
    assert unstuff(s) == body
    assert b"\xff\xff\xfd" + bytes([0xFD]) in s or b"\xff\xff\xfd" not in body


@given(st.integers(0, 252), st.binary(min_size=1, max_size=40))
def test_packets_parse_back_with_a_valid_crc(servo_id, body):
    (p,) = PacketReader().feed(b"\x00\x13" + packet(servo_id, body))
    assert p.crc_ok and p.id == servo_id and bytes([p.instruction]) + p.params == body


def test_a_corrupted_byte_fails_the_crc():
    raw = bytearray(packet(1, b"\x02\x84\x00\x04\x00"))
    raw[-4] ^= 0x10
    (p,) = PacketReader().feed(bytes(raw))
    assert not p.crc_ok


@pytest.fixture()
def sdk():
    with Emulator(q0=np.zeros(5), hold=True) as em:
        port = SerialPort(em.port, latency=0.05)  # the SDK's PortHandler, with room for a loaded machine
        assert port.openPort()
        yield em, port, PacketHandler(2.0)
        port.closePort()


def test_the_sdk_pings_each_servo_and_reads_its_model_number(sdk):
    _, port, ph = sdk
    models = [ph.ping(port, i)[0] for i in range(1, 8)]
    assert models == [1060, 1020, 1020, 1020, 1060, 1060, 1060]  # Interbotix's servos_rx200.csv
    assert ph.ping(port, 9)[1] != COMM_SUCCESS  # no servo 9


def test_eeprom_is_locked_while_the_torque_is_on(sdk):
    _, port, ph = sdk
    result, error = ph.write1ByteTxRx(port, 4, 10, 0)  # drive mode of the elbow
    assert result == COMM_SUCCESS and error & 0x7F == 7  # access error
    assert ph.read1ByteTxRx(port, 4, 10)[0] == 1
    ph.write1ByteTxRx(port, 4, 64, 0)
    assert ph.write1ByteTxRx(port, 4, 10, 0) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 4, 10)[0] == 0


def test_the_shadow_takes_the_shoulders_goals_through_its_secondary_id(sdk):
    em, port, ph = sdk
    ph.write4ByteTxRx(port, 2, 116, 2148)
    snap = em.snapshot()
    assert snap[2]["goal"] == 2148 and snap[3]["goal"] == 2148
    assert ph.read4ByteTxRx(port, 2, 116)[0] == 2148  # one reply: the shadow does not answer for ID 2


def test_goal_positions_drive_the_simulated_joints(sdk):
    em, port, ph = sdk
    import time

    ph.write4ByteTxRx(port, 1, 116, 2048 + 150)  # the waist to about 0.23 rad (no profile: a step, it rings)
    time.sleep(1.0)
    q = em.joint_positions()
    assert abs(q[0] - 150 * 2 * np.pi / 4096) < 0.02
    pos = ph.read4ByteTxRx(port, 1, 132)[0]
    assert abs(pos - 2198) < 15


def test_a_reboot_clears_an_overload_and_leaves_the_torque_off(sdk):
    em, port, ph = sdk
    em.inject("overload=4@0")
    import time

    time.sleep(0.05)
    assert ph.read1ByteTxRx(port, 4, 70)[0] == 32 and ph.read1ByteTxRx(port, 4, 64)[0] == 0
    _, _, error = ph.read1ByteTxRx(port, 4, 70)
    assert error & 0x80  # the alert flag
    assert ph.write1ByteTxRx(port, 4, 64, 1)[1] & 0x7F == 7  # a shut-down servo stays off
    assert ph.reboot(port, 4)[0] == COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 4, 70)[0] == 0 and ph.read1ByteTxRx(port, 4, 64)[0] == 0


@pytest.mark.parametrize(
    "text", ["drop", "drop=2", "crc=x", "silent=4", "overload=300@1", "voltage=9@-1", "melt=1@2", "silent=4.5@1"]
)
def test_bad_fault_texts_are_refused(text):
    with pytest.raises(InputError):
        FaultSpec.parse(text)


def test_fault_texts_parse():
    f = FaultSpec.parse("drop=0.01, crc=0.02,overload=4@2.5,voltage=8.5@1")
    assert (f.drop, f.crc) == (0.01, 0.02) and [t.kind for t in f.timed] == ["voltage", "overload"]


def test_the_emulate_command_prints_its_port_first_and_serves_it():
    import os
    import signal
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    run = "import sys; from rx200_opt.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", run, "emulate", "--faults", "overload=4@0"],
                            stdout=subprocess.PIPE, text=True, env=env)  # fmt: skip
    try:
        first = proc.stdout.readline()
        assert first.startswith("port: ")
        port = SerialPort(first.split(": ", 1)[1].strip(), latency=0.05)
        assert port.openPort()
        ph = PacketHandler(2.0)
        assert ph.ping(port, 1)[:2] == (1060, COMM_SUCCESS)  # the waist's XL430-W250
        assert ph.read1ByteTxRx(port, 4, 70)[0] == 32  # the injected overload
        port.closePort()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
