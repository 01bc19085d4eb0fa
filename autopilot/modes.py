"""The autopilot's vocabulary, shared by the simulated firmware (``sim``) and the flight client.

Flight modes as our firmware names them (:class:`Mode`), PX4's custom_mode encoding of its own modes
(:class:`Px4Mode`) and the mapping between the two, and the MAVLink enums a vehicle reports:
landed state, VTOL state, command result; and the steady-wind bound that mission files and the
simulated world share. Pure data: no I/O, no MAVLink library.
"""

from __future__ import annotations

from enum import Enum

__all__ = [
    "MAV_TYPE_VTOL_STANDARD",
    "MAX_WIND_M_S",
    "LandedState",
    "Mode",
    "Px4Mode",
    "Result",
    "VtolState",
    "px4_mode_of",
    "sim_mode_of",
]

MAV_TYPE_VTOL_STANDARD = 22  # what PX4 reports for a standard VTOL (MAV_TYPE_VTOL_FIXEDROTOR)
# a bound on each steady-wind component (m/s) the simulated world takes and a mission file may ask
# for: beyond it the number is a typo, not weather
MAX_WIND_M_S = 100.0


class Mode(Enum):
    """Flight modes (PX4-like; the MAVLink layer maps them onto PX4 custom main/sub modes)."""

    DISARMED = 0  # motors off; left only by arm()
    HOLD = 1  # MC: hold position (idle on the ground); FW: loiter circle (AUTO.LOITER)
    TAKEOFF = 2  # MC climb to the takeoff altitude, then HOLD (AUTO.TAKEOFF)
    OFFBOARD = 3  # follow the offboard setpoint stream
    TRANSITION = 4  # front or back transition commanded from HOLD; HOLD when done
    RTL = 5  # MC: fly home, then LAND; FW: fly home and loiter there (AUTO.RTL)
    LAND = 6  # MC descent (FW: back transition first), disarm on touchdown (AUTO.LAND)


class LandedState(Enum):
    """MAVLink MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class Result(Enum):
    """MAVLink MAV_RESULT."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5


class VtolState(Enum):
    """MAVLink MAV_VTOL_STATE."""

    UNDEFINED = 0
    TRANSITION_TO_FW = 1
    TRANSITION_TO_MC = 2
    MC = 3
    FW = 4


class Px4Mode(Enum):
    """PX4 flight modes as (main mode, sub mode); HEARTBEAT.custom_mode = main << 16 | sub << 24."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    AUTO_READY = (4, 1)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)
    AUTO_MISSION = (4, 4)
    AUTO_RTL = (4, 5)
    AUTO_LAND = (4, 6)
    AUTO_VTOL_TAKEOFF = (4, 10)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> Px4Mode | None:
        """Decode HEARTBEAT.custom_mode; None for an encoding PX4 does not use."""
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return cls.from_main_sub(main, sub)

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> Px4Mode | None:
        if main != 4:
            sub = 0  # only AUTO has sub modes
        return _PX4_BY_VALUE.get((main, sub))


_PX4_BY_VALUE = {m.value: m for m in Px4Mode}
_SIM_TO_PX4 = {Mode.DISARMED: Px4Mode.AUTO_LOITER, Mode.HOLD: Px4Mode.AUTO_LOITER,
               Mode.TAKEOFF: Px4Mode.AUTO_TAKEOFF, Mode.OFFBOARD: Px4Mode.OFFBOARD,
               Mode.TRANSITION: Px4Mode.AUTO_LOITER,  # PX4 transitions commanded in hold stay in hold
               Mode.RTL: Px4Mode.AUTO_RTL, Mode.LAND: Px4Mode.AUTO_LAND}
_PX4_TO_SIM = {Px4Mode.AUTO_LOITER: Mode.HOLD, Px4Mode.AUTO_TAKEOFF: Mode.TAKEOFF,
               Px4Mode.AUTO_VTOL_TAKEOFF: Mode.TAKEOFF, Px4Mode.OFFBOARD: Mode.OFFBOARD,
               Px4Mode.AUTO_RTL: Mode.RTL, Px4Mode.AUTO_LAND: Mode.LAND}


def px4_mode_of(mode: Mode, *, vtol_takeoff: bool = False) -> Px4Mode:
    """The PX4 mode a simulated vehicle in ``mode`` reports (DISARMED reports AUTO.LOITER, as PX4 at boot)."""
    if mode is Mode.TAKEOFF and vtol_takeoff:
        return Px4Mode.AUTO_VTOL_TAKEOFF
    return _SIM_TO_PX4[mode]


def sim_mode_of(px4: Px4Mode | None, armed: bool = True) -> Mode | None:
    """The simulated-vehicle mode that a PX4 mode corresponds to (None: no counterpart, e.g. POSCTL)."""
    if not armed:
        return Mode.DISARMED
    return _PX4_TO_SIM.get(px4) if px4 is not None else None
