"""Driving the real RX-200: its Dynamixel bus on ``dynamixel_sdk``, the arm, and an emulator to test them.

- :mod:`~rx200_opt.hardware.control_table`: the registers of the XM430-W350 and XL430-W250, with sources;
- :mod:`~rx200_opt.hardware.layout`: the servos' IDs, models and drive modes; radians to ticks;
- :class:`DynamixelBus` (:mod:`~rx200_opt.hardware.bus`): the port, pings, reads, writes, sync transfers,
  retries;
- :mod:`~rx200_opt.hardware.watchdog`: the servos' Bus Watchdog, armed while a stream plays, off between;
- :mod:`~rx200_opt.hardware.emulator`: the servos as a Protocol 2.0 device on a pseudo-terminal, backed by
  the MuJoCo model (a test instrument).

See ``docs/hardware.md``.
"""

from rx200_opt.hardware.bus import BusStats, DynamixelBus, StateReading

__all__ = ["BusStats", "DynamixelBus", "StateReading"]
