"""The arm's Dynamixel bus on ``dynamixel_sdk``: one port, Protocol 2.0, retries, typed errors.

:class:`DynamixelBus` opens a serial port (a U2D2 adapter, or the emulator's pseudo-terminal), holds it
exclusively, pings every servo of the RX-200 and checks its model number. Transfers go through the
SDK's ``PacketHandler`` (Protocol 2.0); the per-tick transfers through a persistent ``GroupSyncWrite``
per register and ``GroupSyncRead`` per block of registers. Where the SDK reports a communication failure
(no reply within the read timeout, a reply with a bad CRC) the transfer is repeated, up to ``retries``
more times, and counted in :attr:`DynamixelBus.stats`; when every try fails a
:class:`~rx200_opt.errors.CommunicationError` names the transfer and the servo.

Every read has a timeout: the SDK's packet timeout (the bytes' wire time plus twice the adapter's
latency plus 2 ms) with the latency given here instead of the SDK's fixed 16 ms, so that a lost reply
costs a few milliseconds on an adapter set to a 1 ms latency timer. The status byte of every reply is
kept: its Alert bit says that the servo has a hardware error (read from its Hardware Error Status).
"""

from __future__ import annotations

import fcntl
import os
import select
import time
from dataclasses import dataclass, field

import numpy as np

from rx200_opt.errors import (
    BaudRateError,
    CommunicationError,
    HardwareError,
    InputError,
    MissingExtraError,
    ModelNumberError,
    PortError,
    ServoError,
)
from rx200_opt.hardware.control_table import MODEL_NAMES, STATE_BLOCK, Register, register, to_signed, to_unsigned
from rx200_opt.hardware.layout import ALL_IDS, BY_ID, DEFAULT_BAUD, ServoSpec

try:
    import serial
    from dynamixel_sdk import (
        COMM_RX_CORRUPT,
        COMM_SUCCESS,
        GroupSyncRead,
        GroupSyncWrite,
        PacketHandler,
        PortHandler,
    )
except ImportError as exc:  # every module of rx200_opt.hardware is imported after this one
    raise MissingExtraError("rx200_opt.hardware (the arm on its bus)", exc.name or "dynamixel_sdk", "hardware") from exc

#: The baud rates tried, one ping each, when no servo answers at the rate asked for [bit/s].
PROBE_BAUDS = (57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)

#: The Alert bit of a status packet's error byte: the servo has a hardware error.
ALERT = 0x80

#: Longest wait for a reply's bytes in one poll of the port [s] (the SDK polls until its read timeout).
WAIT = 0.0005


class SerialPort(PortHandler):
    """The SDK's ``PortHandler`` with the adapter's latency [s] in its read timeout instead of a fixed 16 ms.

    It also waits for a reply's bytes in ``select`` instead of polling the port in a loop.
    """

    def __init__(self, path: str, latency: float) -> None:
        super().__init__(path)
        self.latency_ms = 1e3 * latency
        self.tx_end = 0.0

    def writePort(self, packet) -> int:
        """Write a packet; :attr:`tx_end` becomes the instant its last byte is on the wire (monotonic clock [s]).

        The bytes go out after those written before them, at the baud rate: the estimate of when a servo
        has the whole instruction (the adapter's USB transfer is not counted).
        """
        now = time.monotonic()
        self.tx_end = max(now, self.tx_end) + len(packet) * self.tx_time_per_byte / 1e3
        return super().writePort(packet)

    def readPort(self, length: int) -> bytes:
        """Up to ``length`` bytes, after waiting up to :data:`WAIT` for the first (the SDK's read, sleeping).

        Waiting in ``select`` instead of spinning on zero-timeout reads lets a process or thread serving
        the other end of a pseudo-terminal (the emulator) have the processor.
        """
        if not self.ser.in_waiting:
            select.select([self.ser.fileno()], [], [], WAIT)
        return self.ser.read(length)

    def setPacketTimeout(self, packet_length: int) -> None:
        """Start a read's timeout: the bytes' wire time, twice the adapter's latency, and 2 ms (the SDK's rule)."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0


@dataclass
class BusStats:
    """What the bus has done since it opened.

    Attributes:
        transfers: Transfers asked for (a sync read or write counts once).
        retries: Tries repeated after a communication failure.
        failures: Transfers that failed on every try (each raised a CommunicationError).
        by_result: Failed tries by the SDK's result text.
    """

    transfers: int = 0
    retries: int = 0
    failures: int = 0
    by_result: dict[str, int] = field(default_factory=dict)

    @property
    def errors(self) -> int:
        """Failed tries in all (retried or not): the bus errors a run saw."""
        return sum(self.by_result.values())


@dataclass(frozen=True)
class StateReading:
    """One sync read of the per-tick registers of several servos.

    Attributes:
        ids: The servos, in order.
        current: Present Current (XM430) or Present Load (XL430) per servo [register units].
        velocity: Present Velocity per servo [0.229 rpm].
        position: Present Position per servo [ticks].
        alert: Whether each servo's reply carried the Alert bit (a hardware error).
        time: When the read's instruction has reached the servos, on the monotonic clock [s]: its last byte
            on the wire after the bytes written before it, at the baud rate (:attr:`SerialPort.tx_end`).
            The servos sample their present registers then (their replies follow), so this is the instant
            the values describe (a servo read again after a lost reply is a little later).
    """

    ids: tuple[int, ...]
    current: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    alert: np.ndarray
    time: float


class DynamixelBus:
    """The RX-200's servos on one serial port, Protocol 2.0.

    Args:
        port: The serial port's path (``/dev/ttyUSB0``, ``/dev/serial/by-id/...``, or a pseudo-terminal).
        baud: The bus speed [bit/s] (1 Mbps on the RX-200).
        latency: The adapter's latency [s] in every read's timeout (16 ms is a U2D2's default latency
            timer; 1 ms once it is lowered, as Interbotix's udev rule does).
        retries: How many times a failed transfer is repeated.
        servos: The servos expected on the bus (:data:`~rx200_opt.hardware.layout.SERVOS` by default).

    Attributes:
        stats: Transfers, retries and failures so far.
        sampled: When the last Sync Read's instruction reached the servos (monotonic clock [s]).

    Raises:
        InputError: A baud rate, latency or retry count out of range.
    """

    def __init__(self, port: str, baud: int = DEFAULT_BAUD, *, latency: float = 0.016, retries: int = 3,
                 servos: tuple[ServoSpec, ...] | None = None) -> None:  # fmt: skip
        if not isinstance(port, str) or not port:
            raise InputError(f"port must be a serial port path, got {port!r}")
        if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
            raise InputError(f"baud must be a positive integer [bit/s], got {baud!r}; the RX-200 runs at 1000000")
        if not (0.0 < float(latency) <= 0.1) or not isinstance(retries, int) or not (0 <= retries <= 20):
            raise InputError(f"latency must be in (0, 0.1] s and retries in 0..20, got {latency!r}, {retries!r}")
        self.path, self.baud, self.retries = port, baud, retries
        self.servos = {s.id: s for s in (servos if servos is not None else tuple(BY_ID.values()))}
        self.latency = float(latency)
        self.stats = BusStats()
        self._port: SerialPort | None = None
        self._ph = PacketHandler(2.0)
        self.sampled = 0.0
        self._writers: dict[str, GroupSyncWrite] = {}
        self._readers: dict[tuple[int, int, tuple[int, ...]], GroupSyncRead] = {}

    # ------------------------------------------------------------------ connection
    def connect(self) -> dict[int, int]:
        """Open the port, hold it, ping every servo and check its model number.

        Returns:
            The model number of each ID.

        Raises:
            PortError: The port does not exist, cannot be opened or is held by another program.
            BaudRateError: The SDK cannot set the rate, or no servo answers at it.
            ServoError: A servo does not answer (the others do); the message names it.
            ModelNumberError: A servo of another model than the RX-200 has on that ID.
        """
        self._open()
        try:
            return self._check_servos()
        except HardwareError:
            self.close()
            raise

    def _open(self) -> None:
        if not os.path.exists(self.path):
            raise PortError(f"serial port {self.path!r} does not exist; plug in the U2D2 and give its path "
                            "(ls /dev/ttyUSB* /dev/serial/by-id/), or --port emulate", self.path)  # fmt: skip
        port = SerialPort(self.path, self.latency)
        try:
            ok = port.setBaudRate(self.baud)
        except (serial.SerialException, OSError) as exc:
            raise PortError(f"cannot open serial port {self.path!r}: {exc}; check its permissions "
                            "(the dialout group) and that it is a serial device", self.path) from exc  # fmt: skip
        if not ok:
            raise BaudRateError(f"baud rate {self.baud} bit/s is not one the Dynamixel SDK can set; the RX-200 "
                                "runs at 1000000", self.baud, None)  # fmt: skip
        try:
            fcntl.flock(port.ser.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            port.closePort()
            raise PortError(f"serial port {self.path!r} is in use by another program (it holds the port's lock); "
                            "stop it (another rx200-opt arm, the Interbotix SDK, Dynamixel Wizard) and try again",
                            self.path) from exc  # fmt: skip
        self._port = port

    def _check_servos(self) -> dict[int, int]:
        models = {i: self.ping(i) for i in sorted(self.servos)}
        missing = [i for i, m in models.items() if m is None]
        if len(missing) == len(models):
            found = self._probe_baud()
            where = f"; a servo answers at {found} bit/s: give --baud {found}" if found else ""
            raise BaudRateError(f"no servo answered on {self.path!r} at {self.baud} bit/s{where}; check that the "
                                "arm is powered and that the rate is the servos' (1000000 on the RX-200)",
                                self.baud, found)  # fmt: skip
        for i in missing:
            s = self.servos[i]
            raise ServoError(f"servo {i} ({s.joint}) does not answer a ping on {self.path!r}; check its cable and "
                             "its ID (Dynamixel Wizard)", i, s.joint)  # fmt: skip
        present = {i: m for i, m in models.items() if m is not None}  # all of them (a missing one raised)
        for i, m in present.items():
            s = self.servos[i]
            if m != s.model and self.ping(i) != s.model:  # asked twice: a late reply to another ping is no model
                got = MODEL_NAMES.get(m, "unknown model")
                raise ModelNumberError(f"servo {i} ({s.joint}) is model {m} ({got}); the RX-200 has a {s.model} "
                                       f"({MODEL_NAMES[s.model]}) there: check the ID assignment or replace it",
                                       i, s.joint, m, s.model)  # fmt: skip
        return {i: int(m) for i, m in present.items()}

    def _probe_baud(self) -> int | None:
        """A rate at which servo ``min(ids)`` answers a ping, or None (the port left at :attr:`baud`)."""
        port = self._require()
        first = min(self.servos)
        found = None
        for b in PROBE_BAUDS:
            if b == self.baud:
                continue
            port.setBaudRate(b)
            self._drain()  # a late reply from the rate before answers no ping at this one
            if self.ping(first) is not None:
                found = b
                break
        port.setBaudRate(self.baud)
        self._drain()
        return found

    def close(self) -> None:
        """Release and close the port (idempotent)."""
        port, self._port = self._port, None
        self._writers.clear()
        self._readers.clear()
        if port is not None and port.ser is not None:
            try:
                fcntl.flock(port.ser.fileno(), fcntl.LOCK_UN)
            except (OSError, ValueError):
                pass
            port.closePort()

    @property
    def is_open(self) -> bool:
        """Whether the port is open."""
        return self._port is not None

    def __enter__(self) -> DynamixelBus:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _require(self) -> SerialPort:
        if self._port is None:
            raise HardwareError(f"the bus on {self.path!r} is not connected; call connect() first")
        return self._port

    # ------------------------------------------------------------------ transfers
    def _transfer(self, what: str, servo_id: int | None, call):
        """Run ``call()`` (returning ``(value, result, error)``) until it succeeds or the retries are spent."""
        self.stats.transfers += 1
        result = COMM_SUCCESS
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
            value, result, error = call()
            if result == COMM_SUCCESS:
                return value, error
            text = self._ph.getTxRxResult(result)
            self.stats.by_result[text] = self.stats.by_result.get(text, 0) + 1
            self._drain()
        self.stats.failures += 1
        text = self._ph.getTxRxResult(result)
        who = "" if servo_id is None else f"servo {servo_id} ({self._joint(servo_id)}): "
        raise CommunicationError(f"{who}{what} failed {self.retries + 1} times: {text}; check the cable, the "
                                 "power and the servo's ID", what, text, servo_id)  # fmt: skip

    def _drain(self) -> None:
        """After a failed try: wait out a late reply, then drop whatever came in (it answers no request now)."""
        time.sleep(self.latency)
        if self._port is not None:
            self._port.clearPort()

    def _read_bytes(self, servo_id: int, address: int, length: int):
        """One Read of ``length`` bytes: ``(data, result, error)``, a reply of the wrong length counted as corrupt."""
        data, result, error = self._ph.readTxRx(self._require(), servo_id, address, length)
        if result == COMM_SUCCESS and len(data) != length:
            result = COMM_RX_CORRUPT
        return bytes(data), result, error

    def _joint(self, servo_id: int) -> str:
        s = self.servos.get(servo_id)
        return s.joint if s is not None else "not an RX-200 servo"

    def ping(self, servo_id: int) -> int | None:
        """The model number servo ``servo_id`` answers a ping with, or None when no try gets an answer."""
        port = self._require()
        try:
            model, _ = self._transfer("ping", servo_id, lambda: self._ph.ping(port, servo_id))
        except CommunicationError:
            return None
        return int(model)

    def read(self, servo_id: int, name: str) -> int:
        """Register ``name`` of servo ``servo_id`` (signed where the register is).

        Raises:
            CommunicationError: No valid reply after the retries.
        """
        reg = register(name)
        raw, _ = self._transfer(f"read of {name}", servo_id, lambda: self._read_bytes(servo_id, reg.address, reg.size))
        value = int.from_bytes(raw, "little")
        return to_signed(value, reg.size) if reg.signed else value

    def write(self, servo_id: int, name: str, value: int) -> None:
        """Write register ``name`` of servo ``servo_id`` and check the servo's status reply.

        Raises:
            ServoError: The servo refused the write (e.g. an EEPROM register with the torque on).
            CommunicationError: No valid reply after the retries.
        """
        reg = _writable(name)
        port = self._require()
        call = {1: self._ph.write1ByteTxRx, 2: self._ph.write2ByteTxRx, 4: self._ph.write4ByteTxRx}[reg.size]
        raw = to_unsigned(value, reg.size)

        def once():
            result, error = call(port, servo_id, reg.address, raw)
            return None, result, error

        _, error = self._transfer(f"write of {name} = {value}", servo_id, once)
        if error & ~ALERT & 0xFF:
            why = self._ph.getRxPacketError(error)
            raise ServoError(f"servo {servo_id} ({self._joint(servo_id)}) refused the write of {name} = {value}: "
                             f"{why}" + (" (an EEPROM register: turn the torque off first)" if reg.eeprom else ""),
                             servo_id, self._joint(servo_id))  # fmt: skip

    def sync_write(self, name: str, values: dict[int, int]) -> None:
        """One Sync Write of register ``name`` to several servos (no replies: nothing to retry)."""
        reg = _writable(name)
        port = self._require()
        group = self._writers.get(name)
        if group is None:
            group = self._writers[name] = GroupSyncWrite(port, self._ph, reg.address, reg.size)
        group.clearParam()
        for i, v in values.items():
            group.addParam(int(i), list(to_unsigned(int(v), reg.size).to_bytes(reg.size, "little")))
        self.stats.transfers += 1
        result = group.txPacket()
        if result != COMM_SUCCESS:
            text = self._ph.getTxRxResult(result)
            self.stats.failures += 1
            raise CommunicationError(f"sync write of {name} failed: {text}", f"sync write of {name}", text)

    def sync_read(self, address: int, length: int, ids: tuple[int, ...]) -> tuple[dict[int, bytes], dict[int, int]]:
        """One Sync Read of ``length`` bytes from ``address`` of servos ``ids``, with each reply's status byte.

        Returns:
            The bytes and the status error byte of each servo.

        Raises:
            CommunicationError: A servo's reply missing or corrupted on every try; the first one is named.
        """
        port = self._require()
        key = (address, length, tuple(ids))
        group = self._readers.get(key)
        if group is None:
            group = self._readers[key] = GroupSyncRead(port, self._ph, address, length)
            for i in ids:
                group.addParam(int(i))

        data: dict[int, bytes] = {}
        errors: dict[int, int] = {}
        self.stats.transfers += 1
        ok = group.txPacket() == COMM_SUCCESS
        self.sampled = port.tx_end
        if ok:
            for i in ids:
                raw, result, err = self._ph.readRx(port, i, length)
                if result == COMM_SUCCESS and len(raw) != length:
                    result = COMM_RX_CORRUPT
                if result != COMM_SUCCESS:
                    text = self._ph.getTxRxResult(result)
                    self.stats.by_result[text] = self.stats.by_result.get(text, 0) + 1
                    self._drain()
                    break
                data[i], errors[i] = bytes(raw), int(err)
        for i in ids:  # a reply lost or corrupted: that servo (and those after it) read one by one, retried
            if i not in data:
                self.stats.retries += 1
                raw, err = self._transfer(f"read of {length} bytes at {address}", i,
                                          lambda i=i: self._read_bytes(i, address, length))  # fmt: skip
                data[i], errors[i] = bytes(raw), int(err)
        return data, errors

    def read_state(self, ids: tuple[int, ...] = ALL_IDS) -> StateReading:
        """Present current (or load), velocity and position of servos ``ids`` in one sync read."""
        address, length = STATE_BLOCK
        data, errors = self.sync_read(address, length, ids)
        raw = np.frombuffer(b"".join(data[i] for i in ids), dtype="<u1").reshape(len(ids), length)
        current = raw[:, 0:2].copy().view("<i2")[:, 0].astype(np.int64)
        velocity = raw[:, 2:6].copy().view("<i4")[:, 0].astype(np.int64)
        position = raw[:, 6:10].copy().view("<i4")[:, 0].astype(np.int64)
        alert = np.array([bool(errors[i] & ALERT) for i in ids])
        return StateReading(tuple(ids), current, velocity, position, alert, self.sampled)

    def reboot(self, servo_id: int) -> None:
        """Reboot servo ``servo_id`` (clears its hardware error; RAM back to its defaults, torque off)."""
        port = self._require()

        def once():
            result, error = self._ph.reboot(port, servo_id)
            return None, result, error

        self._transfer("reboot", servo_id, once)


def _writable(name: str) -> Register:
    reg = register(name)
    if not reg.writable:
        raise InputError(f"register {name!r} is read-only")
    return reg
