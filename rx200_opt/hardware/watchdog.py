"""The servos' Bus Watchdog as the arm's streams use it: armed while a stream plays, off between streams.

While a stream plays, every servo's watchdog is armed at :data:`WATCHDOG`: a host that stops talking (a
crash, a pulled cable) leaves each servo stopped where it is. Once a stream has ended as planned the host
stops talking on purpose and the arm must keep its last goal (the sag-compensated pose), so the watchdog
goes off: left armed, it would fire and stop each servo at its present position, which drops the
compensation (the arm sags between motions). A servo whose watchdog fired refuses new goals without a word
on the replies to a Sync Write, so a stream that stalled longer than the period must find that out
(:func:`rearm_fired`) rather than go on as if its goals were taken.
"""

from __future__ import annotations

from rx200_opt.hardware.bus import DynamixelBus
from rx200_opt.hardware.control_table import WATCHDOG_UNIT
from rx200_opt.hardware.layout import ALL_IDS

#: Bus Watchdog period armed while streaming [20 ms units]: 100 ms without a packet stops the arm.
WATCHDOG = 5

#: The watchdog's period [s].
PERIOD = WATCHDOG * WATCHDOG_UNIT

#: Bus Watchdog's address in the control table (one byte; -1, read as 0xFF, when it has fired).
ADDRESS = 98


def arm(bus: DynamixelBus) -> None:
    """Arm every servo's watchdog at :data:`WATCHDOG`, clearing a fired one first (acknowledged writes)."""
    data, _ = bus.sync_read(ADDRESS, 1, ALL_IDS)
    for i in ALL_IDS:
        if data[i][0] != WATCHDOG:
            if data[i][0] != 0:
                bus.write(i, "bus_watchdog", 0)
            bus.write(i, "bus_watchdog", WATCHDOG)


def disarm(bus: DynamixelBus) -> None:
    """Turn every servo's watchdog off (one Sync Write): after a stream that ended as planned."""
    bus.sync_write("bus_watchdog", dict.fromkeys(ALL_IDS, 0))


def rearm_fired(bus: DynamixelBus) -> list[int]:
    """The servos whose watchdog has fired (one Sync Read), every one armed again when there are any.

    Returns:
        Their IDs (empty when none fired).
    """
    data, _ = bus.sync_read(ADDRESS, 1, ALL_IDS)
    fired = [i for i in ALL_IDS if data[i][0] == 0xFF]
    if fired:
        arm(bus)
    return fired
