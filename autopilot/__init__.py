"""Control laws that turn a guidance velocity into aircraft commands (coordinated turn, TECS,
attitude loops, multicopter and VTOL transition). Pure functions and small steppers; no I/O."""

from .errors import (
    AutopilotError,
    AutopilotTypeError,
    NonFiniteError,
    ParameterError,
    ShapeError,
    TimeStepError,
)
from .frames import (
    LocalTangentPlane,
    body_rates_to_euler_rates,
    enu_to_ned,
    euler_rates_to_body_rates,
    euler_to_quat,
    heading_ned_from_enu_angle,
    ned_to_enu,
    quat_conjugate,
    quat_multiply,
    quat_rotate,
    quat_to_euler,
    wrap_pi,
)
from .fw_attitude import FwActuators, FwAttitudeControl
from .lateral import CoordinatedTurn, G, coordinated_turn_roll, heading_from_velocity_enu
from .mc_control import (
    McActuators,
    McAttitudeControl,
    McAttitudeSetpoint,
    McPositionControl,
    mix_quad_x,
    thrust_to_attitude,
)
from .modes import VtolState
from .offboard import AttitudeTarget, FwVelocityController
from .params import (
    AirframeParams,
    FwAirspeedParams,
    FwAttitudeParams,
    LateralParams,
    McAttitudeParams,
    McPositionParams,
    TecsParams,
    VtolParams,
)
from .tecs import Tecs, TecsMode, TecsOutput
from .vtol import VtolEvent, VtolOutput, VtolTransition

__all__ = [
    "AirframeParams",
    "AttitudeTarget",
    "AutopilotError",
    "AutopilotTypeError",
    "CoordinatedTurn",
    "FwActuators",
    "FwAirspeedParams",
    "FwAttitudeControl",
    "FwAttitudeParams",
    "FwVelocityController",
    "G",
    "LateralParams",
    "LocalTangentPlane",
    "McActuators",
    "McAttitudeControl",
    "McAttitudeParams",
    "McAttitudeSetpoint",
    "McPositionControl",
    "McPositionParams",
    "NonFiniteError",
    "ParameterError",
    "ShapeError",
    "Tecs",
    "TecsMode",
    "TecsOutput",
    "TecsParams",
    "TimeStepError",
    "VtolEvent",
    "VtolOutput",
    "VtolParams",
    "VtolState",
    "VtolTransition",
    "body_rates_to_euler_rates",
    "coordinated_turn_roll",
    "enu_to_ned",
    "euler_rates_to_body_rates",
    "euler_to_quat",
    "heading_from_velocity_enu",
    "heading_ned_from_enu_angle",
    "mix_quad_x",
    "ned_to_enu",
    "quat_conjugate",
    "quat_multiply",
    "quat_rotate",
    "quat_to_euler",
    "thrust_to_attitude",
    "wrap_pi",
]
