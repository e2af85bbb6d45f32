"""The emulator: the RX-200's seven servos as a Protocol 2.0 device on a pseudo-terminal, backed by MuJoCo.

A test instrument, not a model of every servo behaviour: it lets the driver, the task layer and CI run the
bytes a real arm would get, through the real ``dynamixel_sdk`` and a serial port, with no arm. It answers
Ping, Read, Write, Sync Read, Sync Write and Reboot register by register (:mod:`.servo`); other
instructions get an Instruction Error. The physics (:mod:`.physics`) runs in step with the wall clock, as a
real arm does: whatever time passes between two packets passes in the simulation too. Replies are held back
by their wire time at the port's baud rate and each servo's Return Delay Time, so cycle times include what
a real bus would spend on the wire. The port's speed is the one the host set on the pseudo-terminal: at
another speed than the servos' (1 Mbps), they hear only noise and answer nothing.

Not emulated: the profile generator (Profile Velocity and Acceleration are kept but the goal is followed
directly), the velocity and current control modes, Indirect Addresses, Bulk Read and Write, Fast Sync
Read, Status Return Level, temperatures (always 35 degC), the Moving Threshold.
"""

from __future__ import annotations

import os
import select
import termios
import threading
import time
import tty

import numpy as np
import numpy.typing as npt

from rx200_opt.errors import HardwareError, InputError
from rx200_opt.hardware.control_table import REGISTERS
from rx200_opt.hardware.emulator.arm import JOINT_OF, EmulatedArm
from rx200_opt.hardware.emulator.faults import FaultSpec
from rx200_opt.hardware.emulator.physics import ArmPhysics
from rx200_opt.hardware.emulator.protocol import (
    BROADCAST,
    CRC_ERROR,
    INSTRUCTION_ERROR,
    PING,
    READ,
    REBOOT,
    SYNC_READ,
    SYNC_WRITE,
    WRITE,
    Instruction,
    PacketReader,
    status,
)
from rx200_opt.hardware.emulator.servo import OVERLOAD_BIT, EmulatedServo
from rx200_opt.hardware.layout import DEFAULT_BAUD, SLEEP_POSE, to_ticks
from rx200_opt.robot import DEFAULT_OPENING, Robot
from rx200_opt.scene import Scene
from rx200_opt.sim.parameters import DEFAULT_PARAMETERS, SimParameters

#: How often the physics is brought up to the wall clock when the bus is quiet [s].
PHYSICS_PERIOD = 0.002

#: A wait for the port that ends this much later than its timeout [s] counts as a late wake-up: the
#: machine kept the emulator from running, and a packet that came meanwhile is served late (a real servo
#: is not delayed so), which moves the instants its goal acts and its position is sampled.
LATE_WAKEUP = 0.001


class Emulator:
    """The emulated RX-200 on a pseudo-terminal.

    Args:
        scene: The blocks on the board (none by default).
        robot: The robot model (the packaged URDF by default).
        params: The simulation's physics figures.
        faults: Faults to inject (a :class:`~.faults.FaultSpec` or its text, see :mod:`.faults`).
        seed: Seed of the random faults.
        q0: The arm's configuration at power-on (5,) [rad]; the sleep pose by default.
        hold: Start with every servo's torque on, holding ``q0`` (an arm left on by an earlier program).
        configured: Start with the EEPROM Interbotix's SDK leaves (drive modes, Secondary ID, 1 Mbps, Return
            Delay Time 0); False gives factory servos at 1 Mbps.
        zero_error: A shaft offset per servo ID [ticks], to emulate an arm that needs homing offsets.

    Attributes:
        port: The pseudo-terminal's path (after :meth:`start`).
        arm: The servos on the physics.
        counts: Faults injected and packets served, by kind; ``waits`` for the port and ``late_wakeups``
            among them (:data:`LATE_WAKEUP`).

    Raises:
        InputError: A bad fault text or configuration.
    """

    def __init__(self, scene: Scene | None = None, *, robot: Robot | None = None,
                 params: SimParameters = DEFAULT_PARAMETERS, faults: FaultSpec | str = "", seed: int = 0,
                 q0: npt.ArrayLike | None = None, hold: bool = False, configured: bool = True,
                 zero_error: dict[int, float] | None = None) -> None:  # fmt: skip
        robot = robot if robot is not None else Robot()
        q = np.array(SLEEP_POSE if q0 is None else q0, dtype=float)
        if q.shape != (5,) or not np.all(np.isfinite(q)):
            raise InputError(f"q0 must be 5 finite joint angles [rad], got {q0!r}")
        self.faults = faults if isinstance(faults, FaultSpec) else FaultSpec.parse(faults)
        self.physics = ArmPhysics(robot, scene if scene is not None else Scene([]), params, q, DEFAULT_OPENING)
        self.arm = EmulatedArm(self.physics, zero_error)
        if not configured:
            for s in self.arm.servos.values():
                s.set(REGISTERS["baud_rate"], 3)
        else:
            self.arm.configure_as_interbotix()
            self._limit_positions(robot)
        if hold:
            for s in self.arm.servos.values():
                s.set(REGISTERS["torque_enable"], 1)
            self.arm.drive()
        self.rng = np.random.default_rng(seed)
        self.lock = threading.RLock()
        self.counts: dict[str, int] = {
            "drop": 0,
            "crc": 0,
            "replies": 0,
            "instructions": 0,
            "lag": 0,
            "waits": 0,
            "late_wakeups": 0,
        }
        self.port = ""
        self._fired: set[int] = set()
        self._reader = PacketReader()
        self._fds: tuple[int, int] | None = None
        self._thread: threading.Thread | None = None
        self._running = False
        self._t0 = time.monotonic()
        self._line = 0.0
        self._speed = getattr(termios, f"B{DEFAULT_BAUD}")

    def _limit_positions(self, robot: Robot) -> None:
        """The URDF's joint limits in the arm servos' position limits (an arm the driver configured before)."""
        for i, j in JOINT_OF.items():
            lo, hi = to_ticks([robot.lower[j], robot.upper[j]])
            s = self.arm.servos[i]
            s.set(REGISTERS["min_position_limit"], max(int(lo), 0))
            s.set(REGISTERS["max_position_limit"], min(int(hi), 4095))

    # ------------------------------------------------------------------ running
    def open(self) -> str:
        """Create the pseudo-terminal (raw mode); returns its path."""
        master, slave = os.openpty()
        tty.setraw(master)
        tty.setraw(slave)
        self._fds = (master, slave)
        self.port = os.ttyname(slave)
        self._t0 = time.monotonic()
        self.physics.skip_to(0.0)
        return self.port

    def start(self) -> Emulator:
        """Open the port and serve it from a background thread; returns the emulator."""
        if self._fds is None:
            self.open()
        self._running = True
        self._thread = threading.Thread(target=self.serve, name="rx200-emulator", daemon=True)
        self._thread.start()
        return self

    def serve(self) -> None:
        """Serve the port until :meth:`stop` (the foreground loop of ``rx200-opt emulate``)."""
        if self._fds is None:
            self.open()
        fds = self._fds
        if fds is None:
            raise HardwareError("the emulator's pseudo-terminal did not open")
        self._running = True
        master = fds[0]
        while self._running:
            before = self.clock()
            ready, _, _ = select.select([master], [], [], PHYSICS_PERIOD)
            now = self.clock()
            self.counts["waits"] += 1
            self.counts["late_wakeups"] += now - before > PHYSICS_PERIOD + LATE_WAKEUP
            with self.lock:
                self._advance(now)
            if ready:
                try:
                    data = os.read(master, 4096)
                except OSError:
                    continue
                self._receive(data, now)

    def stop(self) -> None:
        """Stop serving and close the pseudo-terminal."""
        self._running = False
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None
        if self._fds is not None:
            for fd in self._fds:
                os.close(fd)
            self._fds = None

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def clock(self) -> float:
        """The emulator's time since it opened its port [s] (the wall clock)."""
        return time.monotonic() - self._t0

    # ------------------------------------------------------------------ physics and faults
    def _advance(self, now: float, exact: bool = False) -> None:
        """Bring the physics up to ``now``, fire due faults and watchdogs, refresh the present registers.

        With ``exact`` the physics ends at ``now`` itself (a packet's instant), else at its last whole step.
        """
        if self.physics.step_to(now, exact=exact) >= 100:
            self.counts["lag"] += 1
            self.physics.skip_to(now)
        changed = False
        for k, f in enumerate(self.faults.timed):
            if k not in self._fired and f.time <= now:
                self._fired.add(k)
                self._apply(f.kind, f.value)
                changed = True
        for s in self.arm.servos.values():
            changed |= s.check_watchdog(now)
        self.arm.update_present()
        if changed:
            self.arm.drive()

    def _apply(self, kind: str, value: float) -> None:
        if kind == "voltage":
            self.arm.supply = float(value)
            return
        s = self.arm.servos.get(int(value))
        if s is None:
            return
        if kind == "silent":
            s.silent = True
        else:
            s.raise_error(OVERLOAD_BIT)

    def inject(self, faults: FaultSpec | str) -> None:
        """Replace the faults to come (timed ones on the emulator's clock, see :meth:`clock`)."""
        spec = faults if isinstance(faults, FaultSpec) else FaultSpec.parse(faults)
        with self.lock:
            self.faults, self._fired = spec, set()

    def repair(self) -> None:
        """Undo every fault: servos answer again, errors cleared, supply restored (the torque stays off)."""
        with self.lock:
            self.faults, self._fired = FaultSpec(), set()
            self.arm.supply = 12.0
            for s in self.arm.servos.values():
                s.silent = False
                s.bank[70] = 0

    # ------------------------------------------------------------------ packets
    def _receive(self, data: bytes, now: float) -> None:
        """Serve the packets in ``data`` (read at ``now``), each at the instant its last byte is on the wire.

        The physics is stepped to that instant, a fraction of a millisecond ahead of the wall clock when the
        packet was read at once (nothing can come between: the line carries one packet after the other);
        only the replies wait for the wall clock, until their own bytes would have crossed the line.
        """
        if self._fds is None or termios.tcgetattr(self._fds[1])[5] != self._speed:
            return  # the host is at another speed: the servos hear noise
        for p in self._reader.feed(data):
            arrived = max(now, self._line) + 10.0 / DEFAULT_BAUD * p.size  # after the bytes before it
            self._line = arrived
            with self.lock:
                self._advance(arrived, exact=True)
                self.counts["instructions"] += 1
                for s in self.arm.servos.values():
                    if not s.silent:
                        s.heard(arrived)
                replies = self._handle(p)
                self.arm.drive()
            self._send(replies)

    def _send(self, replies: list[tuple[EmulatedServo, bytes]]) -> None:
        """Write the replies once their wire time (and the servos' return delay) has passed."""
        wire = 10.0 / DEFAULT_BAUD * sum(len(r) for _, r in replies)
        wire += sum(2e-6 * s.value("return_delay_time") for s, _ in replies)
        self._line += wire
        out = bytearray()
        for _, r in replies:
            if self.rng.random() < self.faults.drop:
                self.counts["drop"] += 1
                continue
            if self.rng.random() < self.faults.crc:
                self.counts["crc"] += 1
                r = r[:-1] + bytes([r[-1] ^ 0x5A])
            self.counts["replies"] += 1
            out += r
        if not replies:
            return
        _sleep_until(self, self._line)
        if out and self._fds is not None:
            os.write(self._fds[0], bytes(out))

    def _targets(self, servo_id: int, secondary: bool) -> list[EmulatedServo]:
        """The answering servos an ID addresses (by Secondary ID too when ``secondary``)."""
        return [s for s in self.arm.servos.values() if not s.silent and (
            servo_id == BROADCAST or s.bank[7] == servo_id or (secondary and s.bank[12] == servo_id))]  # fmt: skip

    def _handle(self, p: Instruction) -> list[tuple[EmulatedServo, bytes]]:
        """Act on one instruction; the status packets to send, in order."""
        unicast = [s for s in self._targets(p.id, False) if p.id != BROADCAST]
        if not p.crc_ok:
            return [(s, status(s.bank[7], s.status_error(CRC_ERROR))) for s in unicast]
        if p.instruction == PING:
            return [(s, status(s.bank[7], s.status_error(0), s.bank[0:2] + s.bank[6:7]))
                    for s in self._targets(p.id, False)]  # fmt: skip
        if p.instruction == READ and len(p.params) == 4:
            address, length = _word(p.params, 0), _word(p.params, 2)
            return [(s, status(s.bank[7], s.status_error(err), data))
                    for s in unicast for err, data in [s.read(address, length)]]  # fmt: skip
        if p.instruction == WRITE and len(p.params) > 2:
            errs = {s.spec.id: s.write(_word(p.params, 0), p.params[2:]) for s in self._targets(p.id, True)}
            return [(s, status(s.bank[7], s.status_error(errs.get(s.spec.id, 0)))) for s in unicast]
        if p.instruction == SYNC_WRITE:
            self._sync_write(p.params)
            return []
        if p.instruction == SYNC_READ:
            return self._sync_read(p.params)
        if p.instruction == REBOOT:
            out = [(s, status(s.bank[7], 0)) for s in unicast]
            for s in unicast:
                s.power_on(eeprom=False)
                s.bank[70] = 0
            self.arm.hold_all()
            return out
        return [(s, status(s.bank[7], s.status_error(INSTRUCTION_ERROR))) for s in unicast]

    def _sync_write(self, params: bytes) -> None:
        if len(params) < 4:
            return
        address, length = _word(params, 0), _word(params, 2)
        block = 1 + length
        for k in range(4, len(params) - block + 1, block):
            for s in self._targets(params[k], True):
                s.write(address, params[k + 1 : k + block])

    def _sync_read(self, params: bytes) -> list[tuple[EmulatedServo, bytes]]:
        """Each listed servo answers in turn; the chain stops at one that does not answer."""
        if len(params) < 5:
            return []
        address, length = _word(params, 0), _word(params, 2)
        out = []
        for servo_id in params[4:]:
            found = self._targets(servo_id, False)
            if not found:
                break
            s = found[0]
            err, data = s.read(address, length)
            out.append((s, status(servo_id, s.status_error(err), data)))
        return out

    # ------------------------------------------------------------------ inspection (tests, the judge)
    def snapshot(self) -> dict[int, dict[str, float]]:
        """Each servo's torque, hardware errors, Goal Position and Present Position [ticks] and velocity."""
        with self.lock:
            self.arm.update_present()
            return {i: {"torque": float(s.torque), "errors": float(s.errors), "goal": float(s.value("goal_position")),
                        "present": float(s.value("present_position")), "velocity": float(s.value("present_velocity")),
                        "watchdog": float(s.value("bus_watchdog"))}
                    for i, s in self.arm.servos.items()}  # fmt: skip

    def joint_positions(self) -> np.ndarray:
        """The simulated arm's joint angles (5,) [rad] (the truth)."""
        with self.lock:
            return self.physics.joints()[0]


def _sleep_until(em: Emulator, t: float) -> None:
    """Sleep until the emulator's clock reads ``t`` [s]."""
    delay = t - em.clock()
    if delay > 0:
        time.sleep(delay)


def _word(data: bytes, k: int) -> int:
    return data[k] | data[k + 1] << 8
