"""The RX-200 on its bus: configure it, stream trajectories at a control rate, read its state, grip.

:class:`RX200Arm` speaks radians and seconds, the bus (:class:`~rx200_opt.hardware.bus.DynamixelBus`)
ticks and registers. Every stream is checked whole before its first byte (:mod:`rx200_opt.hardware.safety`),
streamed on a monotonic-clock deadline, and recorded (:class:`~rx200_opt.hardware.stream_record.StreamRecord`);
any error while streaming holds the arm and then puts it in its safe state. The torque goes off when the arm
is closed (``with RX200Arm(...)``, an exception, Ctrl-C, the interpreter's exit).
"""

from __future__ import annotations

import atexit
import termios
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rx200_opt import servos
from rx200_opt.errors import HardwareError, InputError, ServoFaultError
from rx200_opt.hardware import watchdog
from rx200_opt.hardware.bus import DynamixelBus, StateReading
from rx200_opt.hardware.control_table import (
    POSITION_MODE,
    PWM_MODE,
    VELOCITY_UNIT,
    error_names,
)
from rx200_opt.hardware.layout import (
    ALL_IDS,
    ARM_IDS,
    BY_ID,
    GRIP_PWM,
    GRIPPER_ID,
    HOME_POSE,
    SLEEP_POSE,
    radians_to_finger,
    to_radians,
    to_ticks,
)
from rx200_opt.hardware.safety import SAFE_STATES, check_start, check_stream, clamp
from rx200_opt.hardware.stream_record import StreamRecord
from rx200_opt.robot import JOINT_NAMES, Robot
from rx200_opt.timing import Limits, Trajectory, time_path

#: After a host stall longer than this fraction of the watchdog's period, the stream checks whether it fired.
WATCHDOG_CHECK = 0.8

#: The report's place rule: the elbow's present current this many units above its value at the start.
GUARD_UNITS = 200

#: Finger speed under which the closing gripper counts as stalled [m/s].
STALL_SPEED = 0.002

#: Longest time the gripper is given to open or close [s].
GRIP_TIME = 1.5

#: After a stream the last goal is held until every joint is slower than this [rad/s] ...
HOLD_SPEED = 0.02

#: ... for this long [s] ...
HOLD_QUIET = 0.06

#: ... or for at most this long [s] (the simulated worlds' hold after a motion).
HOLD_LIMIT = 1.0

#: Speed fraction of the moves to the home and sleep poses.
POSE_SPEED = 0.3

_ARM_INDEX = {i: k for k, i in enumerate(ALL_IDS)}


@dataclass(frozen=True)
class ArmState:
    """The arm as its servos report it.

    Attributes:
        q: Joint positions (5,) [rad], the URDF's order.
        qd: Joint velocities (5,) [rad/s].
        effort: Present Current of the XM430s (2.69 mA units) or Present Load of the XL430s (0.1 %), (5,).
        finger: The finger position (inner face from the centre line) [m].
        errors: Each servo's faults by name (ID: list; empty when none).
        voltage: Each servo's input voltage [V].
        temperature: Each servo's temperature [degC].
    """

    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray
    finger: float
    errors: dict[int, list[str]]
    voltage: dict[int, float]
    temperature: dict[int, float]


@dataclass
class PlayResult:
    """What :meth:`RX200Arm.play` streamed.

    Attributes:
        ticks: Control ticks sent.
        samples: Samples streamed through (the last one sent, plus one): more than ``ticks`` when late ticks
            skipped samples to keep the trajectory's timing.
        missed: Ticks whose write and read did not finish before the next tick's deadline.
        stopped: Whether the guard stopped the stream.
        cycle_times: Write plus read time of each tick [s].
        tracking_error: Largest |measured - commanded| joint error at a tick, one tick late [rad].
        q_end: The joints' positions when it ended (5,) [rad].
    """

    ticks: int
    samples: int
    missed: int
    stopped: bool
    cycle_times: np.ndarray
    tracking_error: float
    q_end: np.ndarray


class RX200Arm:
    """The RX-200 on a Dynamixel bus.

    Args:
        bus: The bus (connected by :meth:`connect` if it is not).
        robot: The robot model (its URDF's limits are enforced); the packaged one by default.
        safe_state: Where an error leaves the arm: ``"sleep"``, ``"torque_off"`` or ``"hold"``
            (:mod:`rx200_opt.hardware.safety`).
        homing_offsets: Homing Offset per arm joint [ticks] (the arm's calibration), written by :meth:`configure`.

    Attributes:
        record: Every command sent and state read since the arm was made.
        last: The last state read.
        watchdog_stops: Streams paused by a fired watchdog (a host stall longer than its period) and resumed.
    """

    def __init__(self, bus: DynamixelBus, robot: Robot | None = None, *, safe_state: str = "sleep",
                 homing_offsets: npt.ArrayLike | None = None) -> None:  # fmt: skip
        if safe_state not in SAFE_STATES:
            raise InputError(f"safe_state must be one of {', '.join(SAFE_STATES)}, got {safe_state!r}")
        self.bus = bus
        self.robot = robot if robot is not None else Robot()
        self.safe_state = safe_state
        offsets = np.zeros(5) if homing_offsets is None else np.asarray(homing_offsets, dtype=float)
        if offsets.shape != (5,) or not np.all(np.abs(offsets) <= 1024):
            raise InputError(f"homing_offsets must be 5 tick counts within +-1024, got {homing_offsets!r}")
        self.homing_offsets = np.rint(offsets).astype(int)
        limits = Limits.default(self.robot)
        self.velocity_limit, self.acceleration_limit = np.array(limits.velocity), np.array(limits.acceleration)
        self.record = StreamRecord()
        self.last: StateReading | None = None
        self.watchdog_stops = 0
        self._closed = False
        atexit.register(self.close)

    @property
    def goal_delay(self) -> float:
        """How long after its tick's deadline a goal reaches the servos [s]: its Sync Write's wire time.

        The packet (14 bytes and 5 per servo) at the bus's baud rate; a USB adapter adds its own transfer
        time, which is not known here. A stream that wants each goal to act at its own instant samples its
        goals this much later than its ticks (as :class:`~rx200_opt.hardware.world.DynamixelWorld` does).
        """
        return (14 + 5 * len(ARM_IDS)) * 10.0 / self.bus.baud

    # ------------------------------------------------------------------ set-up
    def connect(self) -> RX200Arm:
        """Connect the bus (pings and model numbers) unless it is open; returns the arm."""
        if not self.bus.is_open:
            self.bus.connect()
        return self

    def __enter__(self) -> RX200Arm:
        return self.connect()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Turn every servo's torque off (best effort) and close the bus (idempotent)."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        if self.bus.is_open:
            try:
                self.torque(False)
            except (HardwareError, OSError, termios.error):
                pass  # best effort: the port may be gone (unplugged, the emulator stopped)
            self.bus.close()

    def configure(self) -> None:
        """Set up the servos for streaming.

        EEPROM (written only where it differs, the servo's torque off for it): drive modes, the shadow's
        Secondary ID, operating modes (position for the arm, PWM for the gripper), Return Delay Time 0,
        homing offsets, position limits from the URDF. RAM: the position P/I/D gains of the servo table the
        simulation uses, profiles off (the goal followed directly), the bus watchdog cleared.
        """
        for i in ALL_IDS:
            self._configure_eeprom(i)
            self._configure_ram(i)
        self.record.event(time.monotonic(), "configured")

    def _configure_eeprom(self, i: int) -> None:
        """Servo ``i``'s EEPROM as :meth:`configure` wants it, written only where it differs."""
        b, s = self.bus, BY_ID[i]
        eeprom = {"drive_mode": s.drive_mode, "return_delay_time": 0,
                  "secondary_id": s.secondary_id if s.secondary_id is not None else 255,
                  "operating_mode": PWM_MODE if i == GRIPPER_ID else POSITION_MODE}  # fmt: skip
        if i != GRIPPER_ID:
            j = JOINT_NAMES.index(s.joint if s.joint != "shoulder_shadow" else "shoulder")
            lo, hi = to_ticks([self.robot.lower[j], self.robot.upper[j]])
            eeprom.update(homing_offset=int(self.homing_offsets[j]), min_position_limit=int(max(lo, 0)),
                          max_position_limit=int(min(hi, 4095)))  # fmt: skip
        changed = {k: v for k, v in eeprom.items() if b.read(i, k) != v}
        if changed and b.read(i, "torque_enable"):
            b.write(i, "torque_enable", 0)
        for k, v in changed.items():
            b.write(i, k, v)

    def _configure_ram(self, i: int) -> None:
        """Servo ``i``'s RAM as :meth:`configure` wants it: watchdog cleared, profiles off, the table's gains."""
        b, s = self.bus, BY_ID[i]
        b.write(i, "bus_watchdog", 0)
        b.write(i, "profile_velocity", 0)
        b.write(i, "profile_acceleration", 0)
        if i != GRIPPER_ID:
            model = servos.joint_servo("shoulder" if s.joint == "shoulder_shadow" else s.joint).model
            b.write(i, "position_p_gain", int(model.p_gain))
            b.write(i, "position_i_gain", 0)
            b.write(i, "position_d_gain", int(model.d_gain))

    def torque(self, on: bool) -> None:
        """Turn every servo's torque on (each goal first set to where it is, so nothing jumps) or off."""
        if on:
            r = self.read()
            self.bus.sync_write("goal_position", {i: int(r.position[_ARM_INDEX[i]]) for i in ARM_IDS})
            self.bus.sync_write("goal_pwm", {GRIPPER_ID: 0})
        for i in ALL_IDS:
            self.bus.write(i, "torque_enable", int(bool(on)))
        self.record.event(time.monotonic(), f"torque {'on' if on else 'off'}")

    def reboot(self, servo_id: int | None = None) -> list[int]:
        """Reboot one servo (or every servo with a hardware error), only on request.

        A reboot clears the servo's errors and resets its RAM (torque off, default gains): the RAM set-up of
        :meth:`configure` is written again, the torque left off (:meth:`torque` turns it on).

        Returns:
            The IDs rebooted.
        """
        ids = [servo_id] if servo_id is not None else [i for i, e in self.hardware_errors().items() if e]
        for i in ids:
            self.bus.reboot(i)
            self.record.event(time.monotonic(), f"reboot {i}")
        time.sleep(0.05 if ids else 0.0)
        for i in ids:
            self._configure_ram(i)
        return ids

    # ------------------------------------------------------------------ state
    def read(self) -> StateReading:
        """One sync read of every servo's current (or load), velocity and position; faults raise."""
        r = self.bus.read_state(ALL_IDS)
        self.last = r
        self.record.state(r)
        if r.alert.any():
            self._raise_fault(r)
        return r

    def _raise_fault(self, r: StateReading) -> None:
        for i, alert in zip(r.ids, r.alert, strict=True):
            if alert:
                status = self.bus.read(i, "hardware_error_status")
                faults = error_names(status)
                self.record.event(time.monotonic(), f"servo {i} fault {faults}")
                raise ServoFaultError(f"servo {i} ({BY_ID[i].joint}) reports {', '.join(faults) or 'an alert'} "
                                      f"(Hardware Error Status {status}); the arm was stopped: remove the cause, "
                                      "then reboot the servo (rx200-opt arm reboot, or RX200Arm.reboot)",
                                      i, BY_ID[i].joint, faults, status)  # fmt: skip

    def joints(self, r: StateReading | None = None) -> np.ndarray:
        """The arm's joint positions (5,) [rad] from a reading (a new one by default)."""
        r = r if r is not None else self.read()
        return to_radians([r.position[_ARM_INDEX[i]] for i in ARM_IDS])

    def goals(self) -> np.ndarray:
        """The Goal Position the arm's servos hold now (5,) [rad] (one sync read)."""
        data, _ = self.bus.sync_read(116, 4, ARM_IDS)
        return to_radians([int.from_bytes(data[i], "little", signed=True) for i in ARM_IDS])

    def hardware_errors(self) -> dict[int, list[str]]:
        """Each servo's Hardware Error Status, by fault name."""
        data, _ = self.bus.sync_read(70, 1, ALL_IDS)
        return {i: error_names(data[i][0]) for i in ALL_IDS}

    def state(self) -> ArmState:
        """Positions, velocities, currents or loads, hardware errors, voltages and temperatures of the arm."""
        r = self.bus.read_state(ALL_IDS)
        self.last = r
        self.record.state(r)
        idx = [_ARM_INDEX[i] for i in ARM_IDS]
        power, _ = self.bus.sync_read(144, 3, ALL_IDS)
        g = _ARM_INDEX[GRIPPER_ID]
        return ArmState(
            q=to_radians(r.position[idx]),
            qd=r.velocity[idx] * VELOCITY_UNIT,
            effort=r.current[idx].astype(float),
            finger=radians_to_finger(float(to_radians(r.position[g]))),
            errors=self.hardware_errors(),
            voltage={i: (power[i][0] | power[i][1] << 8) * 0.1 for i in ALL_IDS},
            temperature={i: float(power[i][2]) for i in ALL_IDS},
        )

    # ------------------------------------------------------------------ streaming
    def play(self, trajectory: Trajectory | npt.ArrayLike, rate: float = 100.0,
             guard: Callable[[StateReading], bool] | None = None, commands: np.ndarray | None = None,
             settle: bool = True) -> PlayResult:  # fmt: skip
        """Stream a trajectory's samples at ``rate`` on a monotonic-clock deadline.

        Args:
            trajectory: A :class:`~rx200_opt.timing.Trajectory` (sampled by ``at_rate(rate)``) or samples (N, 5) [rad].
            rate: The control rate [Hz].
            guard: Called with each tick's reading; the stream stops (the arm holding) the first time it holds.
            commands: The goals to send instead of the samples (N, 5) [rad] (e.g. sag-compensated ones); the
                samples are still what the checks and the tracking error use.
            settle: After the last sample, keep sending its goal until the arm is still (every joint slower
                than :data:`HOLD_SPEED` for :data:`HOLD_QUIET`, at most :data:`HOLD_LIMIT`), as the simulated
                worlds do; those ticks count in the result too.

        Returns:
            Ticks sent, deadlines missed, cycle times, tracking error.

        Raises:
            StreamError: The stream breaks a limit; nothing was sent.
            ServoFaultError, CommunicationError: A fault while streaming; the arm was held, then put in its
                safe state.
        """
        Q = _samples(trajectory, rate)
        C = Q if commands is None else np.asarray(commands, dtype=float)
        if C.shape != Q.shape:
            raise InputError(f"commands must have the samples' shape {Q.shape}, got {C.shape}")
        check_stream(self.robot, Q, rate, self.velocity_limit, self.acceleration_limit)
        try:  # a bus that fails in the reads before the stream leaves the arm held too
            held, now = self.goals(), self.joints()
        except HardwareError as exc:
            self._failed(exc)
            raise
        check_start(self.robot, clamp(self.robot, C[0]), held, Q[0], now)
        try:
            watchdog.arm(self.bus)
            C = clamp(self.robot, C)
            if settle:
                hold = np.repeat(C[-1:], int(HOLD_LIMIT * rate), axis=0)
                Q, C = np.vstack([Q, np.repeat(Q[-1:], len(hold), axis=0)]), np.vstack([C, hold])
            result = self._stream(Q, C, float(rate), guard, len(Q) - (int(HOLD_LIMIT * rate) if settle else 0))
            watchdog.disarm(self.bus)
            self.record.event(time.monotonic(), "watchdog off")
            return result
        except BaseException as exc:
            self._failed(exc)
            raise

    def _failed(self, exc: BaseException) -> None:
        """Record the error, then hold and go to the safe state."""
        self.record.event(time.monotonic(), f"error {type(exc).__name__}: {exc}")
        self.to_safe_state(fault=isinstance(exc, HardwareError))

    def _stream(self, Q: np.ndarray, C: np.ndarray, rate: float, guard, n_motion: int) -> PlayResult:
        period = 1.0 / rate
        quiet, need = 0, max(1, round(HOLD_QUIET * rate))
        goals = to_ticks(C)
        n = len(Q)
        cycles = np.zeros(n)
        missed = sent = k = last = 0
        worst = 0.0
        stopped = False
        t0 = time.monotonic()
        heard = time.monotonic()
        while k < n:
            _sleep_until(t0 + k * period)
            start = time.monotonic()
            if start - heard > WATCHDOG_CHECK * watchdog.PERIOD and k > 0 and self._rearm_fired(start - heard):
                k = min(last + 1, n - 1)  # the servos stopped at the goal of tick ``last``: go on from there
                t0 = start - k * period
            last = k
            self.bus.sync_write("goal_position", dict(zip(ARM_IDS, map(int, goals[k]), strict=True)))
            self.record.command(start, ARM_IDS, goals[k], k)
            r = self.read()
            end, heard = time.monotonic(), r.time
            cycles[sent], sent = end - start, sent + 1
            if k > 0:
                worst = max(worst, float(np.abs(self.joints(r) - Q[k - 1]).max()))
            if guard is not None and guard(r):
                stopped = True
                self.hold()
                self.record.event(end, f"guard stopped at tick {k}")
                break
            if k >= n_motion - 1:  # holding the last goal: done once every joint has been slow for HOLD_QUIET
                slow = np.abs(r.velocity[[_ARM_INDEX[i] for i in ARM_IDS]]).max() * VELOCITY_UNIT < HOLD_SPEED
                quiet = quiet + 1 if slow else 0
                if quiet >= need:
                    break
            nxt = max(k + 1, int((end - t0) / period + 1e-9))  # late: skip to the sample of the time it is
            missed += int(end > t0 + (k + 1) * period)
            k = nxt if nxt < n or k == n - 1 else n - 1
        return PlayResult(sent, last + 1, missed, stopped, cycles[:sent], worst, self.joints(self.last))

    def _rearm_fired(self, gap: float) -> bool:
        """After ``gap`` [s] without a packet (the host stalled): whether watchdogs fired (then re-armed)."""
        fired = watchdog.rearm_fired(self.bus)
        if fired:
            self.watchdog_stops += 1
            self.record.event(time.monotonic(), f"watchdog fired on servos {fired} after {gap * 1e3:.0f} ms "
                                                "without a packet: re-armed, the stream went on from where the arm "
                                                "stopped")  # fmt: skip
        return bool(fired)

    def hold(self) -> None:
        """Every arm servo's goal set to where it was last read: the arm holds where it is."""
        if self.last is not None:
            self.bus.sync_write("goal_position", {i: int(self.last.position[_ARM_INDEX[i]]) for i in ARM_IDS})
            self.record.event(time.monotonic(), "hold")

    def to_safe_state(self, fault: bool) -> None:
        """Hold, then the arm's :attr:`safe_state` (best effort: a failing bus ends in a torque-off attempt)."""
        try:
            self.hold()
            if self.safe_state == "hold":
                return
            if self.safe_state == "sleep" and not fault:
                self.sleep()
        except (HardwareError, KeyboardInterrupt):
            pass
        try:
            for i in ALL_IDS:
                try:
                    self.bus.write(i, "torque_enable", 0)
                except HardwareError:
                    continue
            self.record.event(time.monotonic(), "safe state: torque off")
        except KeyboardInterrupt:
            pass

    def move_to(self, q: npt.ArrayLike, speed: float = POSE_SPEED) -> PlayResult:
        """A straight joint-space move from where the arm is to ``q`` [rad], timed within the limits."""
        q0 = clamp(self.robot, self.joints())  # a joint resting a hair past its limit starts at the limit
        target = np.asarray(q, dtype=float)
        if np.abs(target - q0).max() < 1e-3:
            return PlayResult(0, 0, 0, False, np.zeros(0), 0.0, q0)
        traj = time_path(np.array([q0, target]), Limits.default(self.robot, speed), method="rest", robot=self.robot)
        return self.play(traj)

    def home(self) -> PlayResult:
        """Move to the home pose (every joint at 0)."""
        return self.move_to(HOME_POSE)

    def sleep(self) -> PlayResult:
        """Move to the sleep pose (the arm folded on its rest)."""
        return self.move_to(SLEEP_POSE)

    # ------------------------------------------------------------------ gripper and guard
    def open_gripper(self, pwm: int = GRIP_PWM, finger: float | None = None) -> float:
        """Open the fingers (PWM ``pwm``) until they stop, or until they reach ``finger`` [m] (then PWM 0).

        Returns:
            The finger position reached [m] (the inner face from the centre line).
        """
        return self._drive_gripper(abs(int(pwm)), finger)

    def close_gripper(self, pwm: int = GRIP_PWM) -> float:
        """Close the fingers with PWM ``pwm`` until they stall (on a block: held with that bounded force).

        Returns:
            The finger position where they stalled [m] (the inner face from the centre line).
        """
        return self._drive_gripper(-abs(int(pwm)))

    def _drive_gripper(self, pwm: int, stop_at: float | None = None) -> float:
        g = _ARM_INDEX[GRIPPER_ID]
        if stop_at is not None and self._finger(self.read()) >= stop_at:
            pwm = 0
        self.bus.sync_write("goal_pwm", {GRIPPER_ID: pwm})
        t0 = time.monotonic()
        while pwm and time.monotonic() - t0 < GRIP_TIME:
            _sleep_until(time.monotonic() + 0.01)
            r = self.read()
            if stop_at is not None and self._finger(r) >= stop_at:
                self.bus.sync_write("goal_pwm", {GRIPPER_ID: 0})
                break
            speed = abs(r.velocity[g]) * VELOCITY_UNIT * (radians_to_finger(1.0) - radians_to_finger(0.0))
            if time.monotonic() - t0 > 0.1 and speed < STALL_SPEED:
                break
        finger = self._finger(self.last if self.last is not None else self.read())
        self.record.event(time.monotonic(), f"gripper pwm {pwm}: stopped at {finger * 1e3:.1f} mm")
        return finger

    @staticmethod
    def _finger(r: StateReading) -> float:
        """The finger position [m] a reading gives."""
        return radians_to_finger(float(to_radians(r.position[_ARM_INDEX[GRIPPER_ID]])))

    def current_guard(self, units: float = GUARD_UNITS) -> Callable[[StateReading], bool]:
        """The report's place rule: fires once the elbow's present current is ``units`` from its first value."""
        k = _ARM_INDEX[4]
        start: list[float] = []

        def guard(r: StateReading) -> bool:
            c = float(r.current[k])
            if not start:
                start.append(c)
                return False
            return abs(c - start[0]) > units

        return guard


def _samples(trajectory, rate: float) -> np.ndarray:
    if hasattr(trajectory, "at_rate"):
        return np.asarray(trajectory.at_rate(rate)[1], dtype=float)
    Q = np.asarray(trajectory, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != 5 or len(Q) == 0 or not np.all(np.isfinite(Q)):
        raise InputError(f"trajectory must be a Trajectory or finite samples (N, 5) [rad], got shape {Q.shape}")
    return Q


def _sleep_until(deadline: float) -> None:
    """Sleep to ``deadline`` on the monotonic clock (the last 0.3 ms spun, for a precise start)."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(left - 3e-4 if left > 6e-4 else 0)
