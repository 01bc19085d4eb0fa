"""What a simulated vehicle takes and gives: its parameter set, its state record, command
acknowledgements and the events of its log."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from enum import Enum

from autopilot import (
    AirframeParams,
    FwAttitudeParams,
    LateralParams,
    McAttitudeParams,
    McPositionParams,
    TecsParams,
    VtolParams,
    WeathervaneParams,
)
from autopilot.modes import LandedState, Mode, Result, VtolState
from autopilot.validation import is_finite_number
from sim.errors import VehicleParamError

__all__ = ["CommandAck", "FailsafeAction", "Quat", "Vec3", "VehicleEvent", "VehicleParams", "VehicleState"]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


class FailsafeAction(Enum):
    """What offboard setpoint loss does (PX4's COM_OBL_RC_ACT choices we have)."""

    HOLD = 0
    RTL = 1
    LAND = 2


@dataclass(frozen=True, slots=True)
class CommandAck:
    """A command's outcome, as a COMMAND_ACK: the result and why."""

    command: str
    result: Result
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.result is Result.ACCEPTED


@dataclass(frozen=True, slots=True)
class VehicleEvent:
    time_s: float
    text: str


@dataclass(frozen=True, slots=True)
class VehicleState:
    """One vehicle's state in the team's local NED frame (shared geodetic origin).

    Position is the CG's; ``down`` is ``-(alt_msl - origin_alt)``. Attitude body → NED (FRD body).
    """

    time_s: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    quat_wxyz: Quat
    euler_rad: Vec3  # roll, pitch, yaw; yaw in (-π, π]
    rates_body_rad_s: Vec3  # p, q, r
    airspeed_m_s: float  # true airspeed
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    alt_agl_m: float
    accel_body_m_s2: Vec3  # specific force (IMU)
    vtol_state: VtolState
    landed_state: LandedState
    mode: Mode
    armed: bool
    throttle: float  # [0-1] the pusher in FW flight, the mean lift-rotor command otherwise


def _default_tecs() -> TecsParams:
    return AirframeParams().tecs  # our quadplane's measured trims (autopilot.AirframeParams)


def _default_fw_attitude() -> FwAttitudeParams:
    return AirframeParams().fw_attitude


def _default_mc_position() -> McPositionParams:
    return AirframeParams().mc_position


def _default_vtol() -> VtolParams:
    # the surfaces help the lift rotors in a windy hover (docs/sim.md, "Multicopter flight in wind")
    return VtolParams(vt_elev_mc_lock=0)


@dataclass(frozen=True)
class VehicleParams:
    """The firmware's parameter set: the autopilot laws' sets with our airframe's measured values (as a
    PX4 airframe file overrides defaults), plus the firmware's own (PX4 names in lower case)."""

    tecs: TecsParams = field(default_factory=_default_tecs)
    fw_attitude: FwAttitudeParams = field(default_factory=_default_fw_attitude)
    lateral: LateralParams = field(default_factory=LateralParams)
    mc_position: McPositionParams = field(default_factory=_default_mc_position)
    mc_attitude: McAttitudeParams = field(default_factory=McAttitudeParams)
    vtol: VtolParams = field(default_factory=_default_vtol)
    weathervane: WeathervaneParams = field(default_factory=WeathervaneParams)
    com_of_loss_t: float = 1.0  # COM_OF_LOSS_T [s] offboard setpoint timeout
    com_obl_rc_act: FailsafeAction = FailsafeAction.RTL  # COM_OBL_RC_ACT: what the timeout does
    of_stream_min_t: float = 0.5  # [s] stream age needed to enter OFFBOARD (no PX4 counterpart)
    com_disarm_land: float = 2.0  # COM_DISARM_LAND [s] auto-disarm after touchdown
    mis_takeoff_alt: float = 80.0  # MIS_TAKEOFF_ALT [m] above home when takeoff() gets none
    nav_loiter_rad: float = 80.0  # NAV_LOITER_RAD [m] FW loiter radius, clockwise
    rtl_return_alt: float = 60.0  # RTL_RETURN_ALT [m] above home: RTL climbs to this at least
    mpc_land_speed: float = 0.7  # MPC_LAND_SPEED [m/s]
    loiter_k: float = 0.03  # [1/m] loiter vector-field convergence gain (no PX4 counterpart)
    trans_pitch: float = 5.0  # [deg] pitch reached as the lift rotors blend out (no PX4 counterpart)
    idle_thr: float = 0.05  # [0-1] lift-rotor idle when armed on the ground

    def __post_init__(self) -> None:
        kinds = {"tecs": TecsParams, "fw_attitude": FwAttitudeParams, "lateral": LateralParams,
                 "mc_position": McPositionParams, "mc_attitude": McAttitudeParams, "vtol": VtolParams,
                 "weathervane": WeathervaneParams,
                 "com_obl_rc_act": FailsafeAction}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in kinds:
                if not isinstance(v, kinds[f.name]):
                    raise VehicleParamError(f"VehicleParams.{f.name} must be {kinds[f.name].__name__}, "
                                            f"got {type(v).__name__}")
                continue
            if not is_finite_number(v):
                raise VehicleParamError(f"VehicleParams.{f.name} must be a finite number, got {v!r}")
            if f.name in ("trans_pitch",):
                if not -20.0 <= v <= 20.0:
                    raise VehicleParamError(f"VehicleParams.{f.name} must be within [-20, 20], got {v!r}")
            elif f.name in ("idle_thr",):
                if not 0.0 <= v <= 0.3:
                    raise VehicleParamError(f"VehicleParams.{f.name} must be within [0, 0.3], got {v!r}")
            elif v <= 0.0:
                raise VehicleParamError(f"VehicleParams.{f.name} must be > 0, got {v!r}")
