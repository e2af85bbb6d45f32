"""The record of everything the driver sent to the arm and read from it, saved even when a run fails.

Each control tick adds the goals sent (ticks, with the time they were sent) and the state read back
(positions, velocities, currents or loads, alerts); events (a guard stop, a fault, a safe state) are kept
with their time. :meth:`StreamRecord.save` writes one ``.npz`` file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rx200_opt.errors import InputError


class StreamRecord:
    """Commands and states of a session with the arm, in the order they happened.

    Times are on the monotonic clock [s]; goals and positions in ticks, velocities in 0.229 rpm units,
    currents in the servos' register units.
    """

    def __init__(self) -> None:
        self.command_time: list[float] = []
        self.command_ids: tuple[int, ...] = ()
        self.commands: list[np.ndarray] = []
        self.command_sample: list[int] = []
        self.state_time: list[float] = []
        self.state_ids: tuple[int, ...] = ()
        self.positions: list[np.ndarray] = []
        self.velocities: list[np.ndarray] = []
        self.currents: list[np.ndarray] = []
        self.alerts: list[np.ndarray] = []
        self.events: list[tuple[float, str]] = []

    def command(self, t: float, ids: tuple[int, ...], ticks: np.ndarray, sample: int) -> None:
        """A sync write of goals ``ticks`` to ``ids`` at ``t``: the stream's sample number ``sample``."""
        self.command_ids = ids
        self.command_time.append(t)
        self.command_sample.append(int(sample))
        self.commands.append(np.asarray(ticks, dtype=np.int64))

    def state(self, reading) -> None:
        """A :class:`~rx200_opt.hardware.bus.StateReading`."""
        self.state_ids = reading.ids
        self.state_time.append(reading.time)
        self.positions.append(reading.position)
        self.velocities.append(reading.velocity)
        self.currents.append(reading.current)
        self.alerts.append(reading.alert)

    def event(self, t: float, text: str) -> None:
        """Something that happened at ``t``: a guard stop, a fault, a safe state."""
        self.events.append((t, text))

    def __len__(self) -> int:
        return len(self.commands)

    def save(self, path: str | Path) -> None:
        """Write the record to an ``.npz`` file.

        Raises:
            InputError: The file cannot be written.
        """
        n = len(self.state_ids)

        def stack(rows: list[np.ndarray], width: int) -> np.ndarray:
            return np.array(rows).reshape(len(rows), width) if rows else np.zeros((0, width))

        try:
            np.savez_compressed(
                path,
                command_time=np.array(self.command_time), command_ids=np.array(self.command_ids),
                commands=stack(self.commands, len(self.command_ids)), command_sample=np.array(self.command_sample),
                state_time=np.array(self.state_time), state_ids=np.array(self.state_ids),
                positions=stack(self.positions, n), velocities=stack(self.velocities, n),
                currents=stack(self.currents, n), alerts=stack(self.alerts, n),
                event_time=np.array([t for t, _ in self.events]), events=np.array([e for _, e in self.events]),
            )  # fmt: skip
        except OSError as exc:
            raise InputError(f"cannot write the run record {str(path)!r}: {exc}") from exc

    @staticmethod
    def load(path: str | Path) -> dict[str, np.ndarray]:
        """The arrays of a saved record, by name."""
        with np.load(path) as f:
            return {k: f[k] for k in f.files}
