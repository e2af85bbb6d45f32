"""The driver (rx200_opt.hardware: bus, arm, safety) against the emulator, through the real dynamixel_sdk."""

import time

import numpy as np
import pytest

from rx200_opt import Trajectory, dynamics, time_path
from rx200_opt.cli import main
from rx200_opt.errors import (
    BaudRateError,
    CommunicationError,
    InputError,
    ModelNumberError,
    PortError,
    ServoError,
    ServoFaultError,
    StreamError,
)
from rx200_opt.hardware import DynamixelBus
from rx200_opt.hardware.arm import RX200Arm
from rx200_opt.hardware.control_table import REGISTERS
from rx200_opt.hardware.emulator import Emulator
from rx200_opt.hardware.layout import to_radians, to_ticks

Q0 = np.zeros(5)


def arm_on(em: Emulator, **kw) -> RX200Arm:
    arm = RX200Arm(DynamixelBus(em.port, latency=0.016), **kw).connect()
    arm.configure()
    arm.torque(True)
    return arm


def test_ticks_are_2048_at_zero_and_4096_per_turn():
    assert to_ticks(0.0) == 2048 and to_ticks(np.pi) == 4096 and to_ticks(-np.pi / 2) == 1024
    q = np.linspace(-3, 3, 41)
    assert np.abs(to_radians(to_ticks(q)) - q).max() <= np.pi / 4096


def test_a_missing_port_is_a_port_error():
    with pytest.raises(PortError, match="does not exist"):
        DynamixelBus("/dev/ttyUSB_nothing_here").connect()


def test_a_busy_port_is_a_port_error():
    with Emulator() as em, DynamixelBus(em.port) as first:
        assert first.is_open
        with pytest.raises(PortError, match="in use"):
            DynamixelBus(em.port).connect()


def test_a_wrong_baud_rate_names_the_one_the_servos_answer_at():
    with Emulator() as em, pytest.raises(BaudRateError, match="1000000") as info:
        DynamixelBus(em.port, baud=57600, latency=0.016, retries=1).connect()
    assert info.value.found == 1_000_000


def test_a_wrong_model_number_names_the_servo():
    em = Emulator()
    em.arm.servos[5].set(REGISTERS["model_number"], 1020)
    with em, pytest.raises(ModelNumberError, match=r"servo 5 \(wrist_angle\) is model 1020") as info:
        DynamixelBus(em.port, latency=0.016).connect()
    assert info.value.expected == 1060


def test_a_missing_servo_is_named():
    with Emulator(faults="silent=6@0") as em, pytest.raises(ServoError, match=r"servo 6 \(wrist_rotate\)"):
        DynamixelBus(em.port, latency=0.016).connect()


def test_streams_outside_the_limits_or_too_fast_send_nothing():
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em)
        before = len(arm.record)
        goal = em.snapshot()[2]["goal"]
        here = arm.joints()
        bad_limits = np.tile(here, (20, 1))
        bad_limits[10:, 1] = 2.5  # past the shoulder's upper limit
        with pytest.raises(StreamError, match=r"shoulder .* outside its limits"):
            arm.play(bad_limits)
        too_fast = np.tile(here, (20, 1))
        too_fast[:, 0] = np.linspace(0, 1.0, 20)  # 5 rad/s on the waist
        with pytest.raises(StreamError, match=r"waist at .* \(velocity\)"):
            arm.play(too_fast)
        far = np.tile(here + 0.3, (5, 1))
        with pytest.raises(StreamError, match="starts"):
            arm.play(far)
        assert len(arm.record) == before and em.snapshot()[2]["goal"] == goal
        arm.close()


def test_a_stream_follows_the_trajectory_and_is_recorded_whole():
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em)
        q1 = np.array([0.4, 0.2, -0.2, 0.3, -0.4])
        traj = time_path(np.array([arm.joints(), q1]), method="rest")
        _, Q, QD, QDD = traj.at_rate(100.0)
        motion = zip(Q, QD, QDD, strict=True)
        sag_free = np.array([dynamics.compensate(arm.robot, q, qd=v, qdd=a) for q, v, a in motion])
        r = arm.play(Q, commands=sag_free)
        assert r.ticks == len(arm.record.commands) and r.samples >= len(Q) and len(arm.record.state_time) >= r.ticks
        assert np.abs(em.joint_positions() - q1).max() < 0.01 and np.abs(r.q_end - q1).max() < 0.01
        arm.close()
        assert all(s["torque"] == 0 for s in em.snapshot().values())


def test_dropped_and_corrupted_replies_are_retried_unseen():
    with Emulator(q0=Q0, hold=True, faults="drop=0.03,crc=0.03", seed=1) as em:
        arm = arm_on(em)
        r = arm.play(np.tile(arm.joints(), (100, 1)))
        assert r.samples >= 100 and arm.bus.stats.retries > 0 and em.counts["drop"] + em.counts["crc"] > 0
        arm.close()


def test_an_overload_while_streaming_is_a_typed_error_and_the_arm_is_left_safe(tmp_path):
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em, safe_state="hold")
        em.inject(f"overload=4@{em.clock() + 0.2:.3f}")
        stream = np.tile(arm.joints(), (200, 1))
        stream[:, 0] += np.linspace(0.0, 0.5, 200)  # the waist turning: its later goals are the stale ones
        with pytest.raises(ServoFaultError, match=r"servo 4 \(elbow\) reports overload") as info:
            arm.play(stream)
        assert info.value.faults == ["overload"]
        time.sleep(0.03)  # the emulator takes the last packets off the line
        snap = em.snapshot()
        arm.record.save(tmp_path / "run.npz")
        assert snap[4]["torque"] == 0
        held = dict(zip(arm.last.ids, arm.last.position, strict=True))
        assert all(s["goal"] == held[i] for i, s in snap.items() if s["torque"] and i not in (3, 7))
        saved = np.load(tmp_path / "run.npz")
        assert len(saved["commands"]) > 0 and any("ServoFaultError" in e for e in saved["events"])
        em.repair()
        assert arm.reboot() == [] and arm.reboot(4) == [4]  # nothing faults after the repair; 4 only when asked
        elbow = em.arm.servos[4]
        assert elbow.errors == 0 and not elbow.torque and elbow.value("position_p_gain") == 800
        arm.torque(True)
        assert em.snapshot()[4]["torque"] == 1
        arm.close()


def test_a_servo_that_stops_answering_is_named_and_the_arm_torqued_off():
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em, safe_state="sleep")
        em.inject(f"silent=5@{em.clock() + 0.2:.3f}")
        with pytest.raises(CommunicationError, match=r"servo 5 \(wrist_angle\)"):
            arm.play(np.tile(arm.joints(), (200, 1)))
        time.sleep(0.03)
        snap = em.snapshot()
        assert all(s["torque"] == 0 for i, s in snap.items() if i != 5)
        arm.close()


def test_a_servo_silent_before_the_stream_still_leaves_the_arm_in_its_safe_state():
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em, safe_state="torque_off")
        Q = np.tile(arm.goals(), (50, 1))
        em.inject(f"silent=4@{em.clock():.3f}")
        time.sleep(0.02)
        with pytest.raises(CommunicationError, match=r"servo 4 \(elbow\)"):
            arm.play(Q)
        time.sleep(0.03)
        assert all(s["torque"] == 0 for i, s in em.snapshot().items() if i != 4)
        arm.close()


def test_the_bus_watchdog_stops_the_arm_when_the_host_goes_quiet_while_streaming():
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em, safe_state="hold")
        Q = np.tile(arm.joints(), (40, 1))
        C = Q.copy()
        C[3:, 0] += 600 / 4096 * 2 * np.pi  # from tick 3 a far goal for the waist
        peak, watchdog, ticks = [], [], []

        def guard(r) -> bool:  # after tick 3 the host goes quiet for 0.5 s
            ticks.append(r.time)
            if len(ticks) == 4:
                for _ in range(25):
                    time.sleep(0.02)
                    waist = em.snapshot()[1]
                    peak.append(waist["present"])
                    watchdog.append(waist["watchdog"])
            return False

        r = arm.play(Q, guard=guard, commands=C, settle=False)
        # stopped where it was 100 ms after the last packet, never reaching the stale goal
        assert watchdog[-1] == -1 and max(peak) < 2048 + 500
        # then the stream saw it, re-armed the watchdog and went on from where the arm stopped: its goals taken
        assert arm.watchdog_stops == 1 and r.samples == 40
        time.sleep(0.02)  # the last Sync Write (no reply) reaches the emulator
        snap = em.snapshot()[1]
        assert snap["watchdog"] == 0 and snap["goal"] == 2048 + 600
        arm.close()


def test_after_a_stream_the_arm_keeps_its_last_goal_while_the_host_is_quiet():
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em)
        arm.play(np.tile(arm.joints(), (10, 1)))
        goals = arm.goals()
        time.sleep(0.3)  # three watchdog periods without a packet
        snap = em.snapshot()
        assert all(snap[i]["watchdog"] == 0 and snap[i]["torque"] == 1 for i in range(1, 8))
        assert np.array_equal(arm.goals(), goals)  # no servo stopped at where it sagged to
        arm.close()


def test_the_place_guard_fires_on_the_elbows_current_rise():
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em)
        guard = arm.current_guard()
        r0 = arm.read()
        assert not guard(r0)
        pushed = r0.__class__(r0.ids, r0.current + np.where(np.array(r0.ids) == 4, 250, 0), r0.velocity,
                              r0.position, r0.alert, r0.time)  # fmt: skip
        assert guard(pushed) and not guard(r0)
        arm.close()


def test_the_gripper_closes_until_it_stalls_and_opens():
    with Emulator(q0=Q0, hold=True) as em:
        arm = arm_on(em)
        closed = arm.close_gripper()
        opened = arm.open_gripper()
        assert closed < 0.012 and opened > 0.035
        arm.close()


def test_the_arm_command_plays_a_csv_on_the_emulator(tmp_path, capsys):
    traj = time_path(np.array([[0, -1.0, 1.0, 0.8, 0], [0, -1.0, 1.0, 0.8, 0.1]]), method="rest")
    traj.to_csv(tmp_path / "t.csv")
    assert main(["arm", "--port", "emulate", "--json", "status"]) == 0
    assert '"errors"' in capsys.readouterr().out
    run = ["arm", "--port", "emulate", "--json", "--record", str(tmp_path / "r.npz"), "play", str(tmp_path / "t.csv")]
    assert main(run) == 2  # the trajectory starts away from the sleeping arm: refused, nothing sent
    assert "StreamError" in capsys.readouterr().err and len(np.load(tmp_path / "r.npz")["commands"]) == 0
    assert main([*run[:-2], "--go-to-start", *run[-2:]]) == 0
    assert '"deadline_misses"' in capsys.readouterr().out and len(np.load(tmp_path / "r.npz")["commands"]) > 100
    (tmp_path / "bad.csv").write_text("t,q\n1,2,3\n")
    assert main(["arm", "--port", "emulate", "play", str(tmp_path / "bad.csv")]) == 2
    assert "not an rx200-opt trajectory" in capsys.readouterr().err
    assert main(["arm", "--port", "/dev/ttyUSB_nothing_here", "ping"]) == 2
    assert isinstance(Trajectory.from_csv(tmp_path / "t.csv"), Trajectory)
    with pytest.raises(InputError):
        RX200Arm(DynamixelBus("/dev/null"), safe_state="explode")
