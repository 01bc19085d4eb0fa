"""Parameter sets of every control law, as frozen dataclasses.

Field names are PX4's parameter names in lower case (``fw_t_alt_tc`` is ``FW_T_ALT_TC``) and keep
PX4's units (degrees where PX4 uses degrees), so a PX4 user can read and port them; the few fields
without a PX4 counterpart say so. Defaults suit our airframe: a 4-5 kg quadplane (four lift rotors
and a pusher), cruise 15 m/s, stall at most 11 m/s, fixed-wing climb of at least 3 m/s.

Every set is checked at construction: non-finite values, negative gains, non-positive time
constants and inverted limits (min > max) raise :class:`~autopilot.errors.ParameterError`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import TYPE_CHECKING, Any, TypeVar

from .errors import AutopilotTypeError, ParameterError
from .validation import ordered, param

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

_POS = {"lo": 0.0, "lo_open": True}  # strictly positive
_NONNEG = {"lo": 0.0}


def _check(obj: DataclassInstance, rules: dict[str, dict]) -> None:
    owner = type(obj).__name__
    speeds = getattr(obj, "airspeed", None)
    if speeds is not None and not isinstance(speeds, FwAirspeedParams):
        raise AutopilotTypeError(f"{owner}.airspeed must be FwAirspeedParams, got {type(speeds).__name__}")
    for f in fields(obj):
        if f.name in rules:
            param(owner, f.name, getattr(obj, f.name), **rules[f.name])


@dataclass(frozen=True)
class FwAirspeedParams:
    """Airspeed envelope shared by TECS and the fixed-wing rate loops."""

    fw_airspd_stall: float = 11.0  # FW_AIRSPD_STALL [m/s] stall speed (upper bound for our airframe)
    fw_airspd_min: float = 12.5  # FW_AIRSPD_MIN [m/s] lowest commanded speed; underspeed starts here
    fw_airspd_trim: float = 15.0  # FW_AIRSPD_TRIM [m/s] cruise
    fw_airspd_max: float = 20.0  # FW_AIRSPD_MAX [m/s]

    def __post_init__(self) -> None:
        _check(self, {f.name: _POS for f in fields(self)})
        o = type(self).__name__
        # PX4's check is STALL <= MIN (its SIH standard VTOL ships both at 7 m/s)
        ordered(o, "fw_airspd_stall", self.fw_airspd_stall, "fw_airspd_min", self.fw_airspd_min)
        ordered(o, "fw_airspd_min", self.fw_airspd_min, "fw_airspd_trim", self.fw_airspd_trim)
        ordered(o, "fw_airspd_trim", self.fw_airspd_trim, "fw_airspd_max", self.fw_airspd_max)


@dataclass(frozen=True)
class LateralParams:
    """Heading and coordinated-turn roll law (37)."""

    k_psi: float = 0.5  # paper's k_ψ in (37) [1/s] heading-error gain (no PX4 counterpart)
    fw_r_lim: float = 40.0  # FW_R_LIM [deg] roll setpoint limit
    fw_pn_r_slew_max: float = 90.0  # FW_PN_R_SLEW_MAX [deg/s] roll setpoint rate limit (0 = off)

    def __post_init__(self) -> None:
        _check(self, {"k_psi": _POS, "fw_r_lim": {"lo": 0.0, "lo_open": True, "hi": 85.0},
                      "fw_pn_r_slew_max": _NONNEG})


@dataclass(frozen=True)
class TecsParams:
    """Total energy control system (38), PX4's structure and names."""

    airspeed: FwAirspeedParams = field(default_factory=FwAirspeedParams)
    fw_thr_min: float = 0.0  # FW_THR_MIN [0-1]
    fw_thr_max: float = 1.0  # FW_THR_MAX [0-1]
    fw_thr_trim: float = 0.4  # FW_THR_TRIM [0-1] level flight at FW_AIRSPD_TRIM
    fw_thr_slew_max: float = 0.0  # FW_THR_SLEW_MAX [1/s] of the throttle range (0 = no slew limit)
    fw_p_lim_min: float = -25.0  # FW_P_LIM_MIN [deg]
    fw_p_lim_max: float = 25.0  # FW_P_LIM_MAX [deg]
    fw_t_clmb_max: float = 3.5  # FW_T_CLMB_MAX [m/s] climb at FW_THR_MAX and trim speed
    fw_t_sink_min: float = 2.0  # FW_T_SINK_MIN [m/s] sink at FW_THR_MIN and trim speed
    fw_t_sink_max: float = 4.0  # FW_T_SINK_MAX [m/s] largest commanded sink rate
    fw_t_clmb_r_sp: float = 3.0  # FW_T_CLMB_R_SP [m/s] climb rate the altitude loop asks at most
    fw_t_sink_r_sp: float = 2.0  # FW_T_SINK_R_SP [m/s] sink rate the altitude loop asks at most
    fw_t_alt_tc: float = 5.0  # FW_T_ALT_TC [s] altitude error time constant
    fw_t_tas_tc: float = 5.0  # FW_T_TAS_TC [s] airspeed error time constant
    fw_t_spd_omega: float = 2.0  # FW_T_SPD_OMEGA [rad/s] airspeed complementary filter bandwidth
    fw_t_ste_r_tc: float = 0.4  # FW_T_STE_R_TC [s] low-pass on the total energy rate estimate
    fw_t_thr_damp: float = 0.1  # FW_T_THR_DAMP [-] total energy rate error → throttle
    fw_t_i_gain_thr: float = 0.3  # FW_T_I_GAIN_THR [1/s] throttle integrator
    fw_t_rll2thr: float = 15.0  # FW_T_RLL2THR [m²/s³] energy rate added per unit extra load factor
    fw_t_spdweight: float = 1.0  # FW_T_SPDWEIGHT [0-2] 0 height only, 2 speed only
    fw_t_ptch_damp: float = 0.1  # FW_T_PTCH_DAMP [-] energy balance rate error → pitch
    fw_t_i_gain_pit: float = 0.1  # FW_T_I_GAIN_PIT [1/s] pitch integrator
    fw_t_seb_r_ff: float = 1.0  # FW_T_SEB_R_FF [-] energy balance rate feed-forward
    fw_t_vert_acc: float = 7.0  # FW_T_VERT_ACC [m/s²] bounds the pitch setpoint rate (= a / V)

    def __post_init__(self) -> None:
        rules: dict[str, dict] = {n: _NONNEG for n in (
            "fw_thr_slew_max", "fw_t_thr_damp", "fw_t_i_gain_thr", "fw_t_rll2thr", "fw_t_ptch_damp",
            "fw_t_i_gain_pit", "fw_t_seb_r_ff")}
        rules.update({n: _POS for n in (
            "fw_t_clmb_max", "fw_t_sink_min", "fw_t_sink_max", "fw_t_clmb_r_sp", "fw_t_sink_r_sp",
            "fw_t_alt_tc", "fw_t_tas_tc", "fw_t_spd_omega", "fw_t_ste_r_tc", "fw_t_vert_acc")})
        rules.update({n: {"lo": 0.0, "hi": 1.0} for n in ("fw_thr_min", "fw_thr_max", "fw_thr_trim")})
        rules.update({"fw_p_lim_min": {"lo": -89.0, "hi": 89.0}, "fw_p_lim_max": {"lo": -89.0, "hi": 89.0},
                      "fw_t_spdweight": {"lo": 0.0, "hi": 2.0}})
        _check(self, rules)
        o = type(self).__name__
        ordered(o, "fw_thr_min", self.fw_thr_min, "fw_thr_trim", self.fw_thr_trim)
        ordered(o, "fw_thr_trim", self.fw_thr_trim, "fw_thr_max", self.fw_thr_max)
        ordered(o, "fw_thr_min", self.fw_thr_min, "fw_thr_max", self.fw_thr_max, strict=True)
        ordered(o, "fw_p_lim_min", self.fw_p_lim_min, "fw_p_lim_max", self.fw_p_lim_max, strict=True)
        ordered(o, "fw_t_clmb_r_sp", self.fw_t_clmb_r_sp, "fw_t_clmb_max", self.fw_t_clmb_max)
        ordered(o, "fw_t_sink_r_sp", self.fw_t_sink_r_sp, "fw_t_sink_max", self.fw_t_sink_max)
        ordered(o, "fw_t_sink_min", self.fw_t_sink_min, "fw_t_sink_max", self.fw_t_sink_max)


@dataclass(frozen=True)
class FwAttitudeParams:
    """Fixed-wing attitude (angle → rate) and rate (rate → surface) loops."""

    airspeed: FwAirspeedParams = field(default_factory=FwAirspeedParams)
    fw_r_tc: float = 0.4  # FW_R_TC [s] roll time constant
    fw_p_tc: float = 0.4  # FW_P_TC [s] pitch time constant
    fw_psp_off: float = 0.0  # FW_PSP_OFF [deg] pitch offset added to the setpoint (level-flight AoA)
    fw_r_rmax: float = 70.0  # FW_R_RMAX [deg/s]
    fw_p_rmax_pos: float = 60.0  # FW_P_RMAX_POS [deg/s] nose-up rate limit
    fw_p_rmax_neg: float = 60.0  # FW_P_RMAX_NEG [deg/s] nose-down rate limit
    fw_y_rmax: float = 50.0  # FW_Y_RMAX [deg/s]
    fw_rr_p: float = 0.05  # FW_RR_P [1/(rad/s)]
    fw_rr_i: float = 0.1  # FW_RR_I [1/rad]
    fw_rr_ff: float = 0.5  # FW_RR_FF [1/(rad/s)]
    fw_rr_imax: float = 0.2  # FW_RR_IMAX [-]
    fw_pr_p: float = 0.08  # FW_PR_P [1/(rad/s)]
    fw_pr_i: float = 0.1  # FW_PR_I [1/rad]
    fw_pr_ff: float = 0.5  # FW_PR_FF [1/(rad/s)]
    fw_pr_imax: float = 0.4  # FW_PR_IMAX [-]
    fw_yr_p: float = 0.05  # FW_YR_P [1/(rad/s)]
    fw_yr_i: float = 0.1  # FW_YR_I [1/rad]
    fw_yr_ff: float = 0.3  # FW_YR_FF [1/(rad/s)]
    fw_yr_imax: float = 0.2  # FW_YR_IMAX [-]

    def __post_init__(self) -> None:
        rules = {f.name: _NONNEG for f in fields(self) if f.name not in ("airspeed", "fw_psp_off")}
        rules.update({n: _POS for n in ("fw_r_tc", "fw_p_tc", "fw_r_rmax", "fw_p_rmax_pos", "fw_p_rmax_neg",
                                        "fw_y_rmax")})
        rules["fw_psp_off"] = {"lo": -30.0, "hi": 30.0}
        _check(self, rules)


@dataclass(frozen=True)
class McPositionParams:
    """Multicopter position → velocity → acceleration → attitude + collective thrust (PX4 MPC_*)."""

    mpc_xy_p: float = 0.95  # MPC_XY_P [1/s]
    mpc_z_p: float = 1.0  # MPC_Z_P [1/s]
    mpc_xy_vel_p_acc: float = 1.8  # MPC_XY_VEL_P_ACC [1/s]
    mpc_xy_vel_i_acc: float = 0.4  # MPC_XY_VEL_I_ACC [1/s²]
    mpc_xy_vel_d_acc: float = 0.2  # MPC_XY_VEL_D_ACC [-]
    mpc_z_vel_p_acc: float = 4.0  # MPC_Z_VEL_P_ACC [1/s]
    mpc_z_vel_i_acc: float = 2.0  # MPC_Z_VEL_I_ACC [1/s²]
    mpc_z_vel_d_acc: float = 0.0  # MPC_Z_VEL_D_ACC [-]
    mpc_xy_vel_max: float = 12.0  # MPC_XY_VEL_MAX [m/s]
    mpc_z_vel_max_up: float = 3.0  # MPC_Z_VEL_MAX_UP [m/s]
    mpc_z_vel_max_dn: float = 1.5  # MPC_Z_VEL_MAX_DN [m/s]
    mpc_tko_speed: float = 3.0  # MPC_TKO_SPEED [m/s] climb rate of a takeoff (80 m in ~30 s)
    mpc_thr_hover: float = 0.5  # MPC_THR_HOVER [0-1] collective thrust that holds a hover
    mpc_thr_min: float = 0.12  # MPC_THR_MIN [0-1]
    mpc_thr_max: float = 1.0  # MPC_THR_MAX [0-1]
    mpc_tiltmax_air: float = 45.0  # MPC_TILTMAX_AIR [deg]
    mpc_thr_xy_marg: float = 0.3  # MPC_THR_XY_MARG [0-1] horizontal thrust kept from the vertical demand

    def __post_init__(self) -> None:
        rules = {f.name: _NONNEG for f in fields(self)}
        rules.update({n: _POS for n in ("mpc_xy_p", "mpc_z_p", "mpc_xy_vel_p_acc", "mpc_z_vel_p_acc",
                                        "mpc_xy_vel_max", "mpc_z_vel_max_up", "mpc_z_vel_max_dn",
                                        "mpc_tko_speed")})
        rules.update({n: {"lo": 0.0, "hi": 1.0} for n in ("mpc_thr_min", "mpc_thr_max")})
        rules["mpc_thr_hover"] = {"lo": 0.0, "lo_open": True, "hi": 1.0}
        rules["mpc_tiltmax_air"] = {"lo": 0.0, "lo_open": True, "hi": 89.0}
        rules["mpc_thr_xy_marg"] = {"lo": 0.0, "hi": 0.5}
        _check(self, rules)
        o = type(self).__name__
        ordered(o, "mpc_thr_min", self.mpc_thr_min, "mpc_thr_hover", self.mpc_thr_hover, strict=True)
        ordered(o, "mpc_thr_hover", self.mpc_thr_hover, "mpc_thr_max", self.mpc_thr_max, strict=True)


@dataclass(frozen=True)
class McAttitudeParams:
    """Multicopter attitude (angle → rate, MC_*_P) and rate (rate → torque, MC_*RATE_*) loops."""

    mc_roll_p: float = 6.5  # MC_ROLL_P [1/s]
    mc_pitch_p: float = 6.5  # MC_PITCH_P [1/s]
    mc_yaw_p: float = 2.8  # MC_YAW_P [1/s]
    mc_rollrate_max: float = 220.0  # MC_ROLLRATE_MAX [deg/s]
    mc_pitchrate_max: float = 220.0  # MC_PITCHRATE_MAX [deg/s]
    mc_yawrate_max: float = 200.0  # MC_YAWRATE_MAX [deg/s]
    mc_rollrate_p: float = 0.15  # MC_ROLLRATE_P [1/(rad/s)]
    mc_rollrate_i: float = 0.2  # MC_ROLLRATE_I [1/rad]
    mc_rollrate_d: float = 0.003  # MC_ROLLRATE_D [1/(rad/s²)]
    mc_rr_int_lim: float = 0.3  # MC_RR_INT_LIM [-] of the normalised torque
    mc_pitchrate_p: float = 0.15  # MC_PITCHRATE_P [1/(rad/s)]
    mc_pitchrate_i: float = 0.2  # MC_PITCHRATE_I [1/rad]
    mc_pitchrate_d: float = 0.003  # MC_PITCHRATE_D [1/(rad/s²)]
    mc_pr_int_lim: float = 0.3  # MC_PR_INT_LIM [-]
    mc_yawrate_p: float = 0.2  # MC_YAWRATE_P [1/(rad/s)]
    mc_yawrate_i: float = 0.1  # MC_YAWRATE_I [1/rad]
    mc_yawrate_d: float = 0.0  # MC_YAWRATE_D [1/(rad/s²)]
    mc_yr_int_lim: float = 0.3  # MC_YR_INT_LIM [-]

    def __post_init__(self) -> None:
        rules = {f.name: _NONNEG for f in fields(self)}
        rules.update({n: _POS for n in ("mc_roll_p", "mc_pitch_p", "mc_yaw_p", "mc_rollrate_max",
                                        "mc_pitchrate_max", "mc_yawrate_max")})
        _check(self, rules)


@dataclass(frozen=True)
class VtolParams:
    """Standard-VTOL transitions (PX4 VT_*)."""

    vt_arsp_blend: float = 9.0  # VT_ARSP_BLEND [m/s] lift rotors start blending out
    vt_arsp_trans: float = 12.5  # VT_ARSP_TRANS [m/s] front transition done (= FW_AIRSPD_MIN)
    vt_trans_min_tm: float = 2.0  # VT_TRANS_MIN_TM [s] shortest front transition
    vt_trans_timeout: float = 15.0  # VT_TRANS_TIMEOUT [s] front transition aborted to MC after this
    vt_f_tr_ol_tm: float = 6.0  # VT_F_TR_OL_TM [s] front transition length without airspeed
    vt_f_trans_thr: float = 1.0  # VT_F_TRANS_THR [0-1] pusher throttle in front transition
    vt_psher_slew: float = 0.33  # VT_PSHER_SLEW [1/s] pusher throttle ramp (0 = step)
    vt_b_trans_dur: float = 4.0  # VT_B_TRANS_DUR [s] back transition length
    vt_b_trans_ramp: float = 3.0  # VT_B_TRANS_RAMP [s] lift rotors ramp back in over this
    vt_b_trans_thr: float = 0.0  # VT_B_TRANS_THR [0-1] pusher throttle in back transition
    b_trans_done_arsp: float = 3.0  # [m/s] back transition ends early below this (no PX4 counterpart)
    vt_elev_mc_lock: int = 1  # VT_ELEV_MC_LOCK [0/1] 1: control surfaces still in MC flight
    # [-] surface command per unit of MC rate-loop torque with VT_ELEV_MC_LOCK = 0 (no PX4
    # counterpart: PX4 sets it through the surfaces' effectiveness, CA_SV_CS*_TRQ_*)
    mc_surface_gain: float = 5.0

    def __post_init__(self) -> None:
        rules = {f.name: _POS for f in fields(self)}
        rules.update({n: {"lo": 0.0, "hi": 1.0} for n in ("vt_f_trans_thr", "vt_b_trans_thr")})
        rules.update({n: _NONNEG for n in ("vt_psher_slew", "vt_b_trans_ramp", "b_trans_done_arsp",
                                           "vt_trans_min_tm")})
        rules["vt_elev_mc_lock"] = {"lo": 0.0, "hi": 1.0}
        rules["mc_surface_gain"] = {"lo": 0.0, "hi": 20.0}
        _check(self, rules)
        o = type(self).__name__
        if self.vt_elev_mc_lock not in (0, 1):
            raise ParameterError(f"{o}.vt_elev_mc_lock must be 0 or 1, got {self.vt_elev_mc_lock!r}")
        ordered(o, "vt_arsp_blend", self.vt_arsp_blend, "vt_arsp_trans", self.vt_arsp_trans, strict=True)
        ordered(o, "vt_trans_min_tm", self.vt_trans_min_tm, "vt_trans_timeout", self.vt_trans_timeout,
                strict=True)
        ordered(o, "vt_f_tr_ol_tm", self.vt_f_tr_ol_tm, "vt_trans_timeout", self.vt_trans_timeout,
                strict=True)


@dataclass(frozen=True)
class WeathervaneParams:
    """Weathervane: in multicopter auto modes, yaw the nose into the relative wind (PX4 WV_*).

    The tilt a hover needs against the wind shows where it blows from; the roll part of that tilt
    (beyond ``wv_roll_min``) × ``wv_gain`` is the yaw rate that turns the nose toward it. PX4
    ships WV_EN = 0; our airframe enables it (a quadplane's fin and wing make a crosswind or
    tailwind hover fight a yaw moment the lift rotors cannot hold, docs/sim.md)."""

    wv_en: int = 1  # WV_EN [0/1]
    wv_gain: float = 1.0  # WV_GAIN [1/s] yaw rate per radian of roll setpoint beyond WV_ROLL_MIN
    wv_roll_min: float = 1.0  # WV_ROLL_MIN [deg] roll setpoint that demands no yaw rate
    wv_yrate_max: float = 90.0  # WV_YRATE_MAX [deg/s]

    def __post_init__(self) -> None:
        _check(self, {"wv_en": {"lo": 0.0, "hi": 1.0}, "wv_gain": {"lo": 0.0, "hi": 3.0},
                      "wv_roll_min": {"lo": 0.0, "hi": 5.0}, "wv_yrate_max": {"lo": 0.0, "hi": 120.0}})
        if isinstance(self.wv_en, bool) or self.wv_en not in (0, 1):
            raise ParameterError(f"WeathervaneParams.wv_en must be 0 or 1, got {self.wv_en!r}")


def _quadplane_airspeed() -> FwAirspeedParams:
    # the measured envelope: stall 10.5 m/s (sim/aircraft/quadplane/README.md)
    return FwAirspeedParams(fw_airspd_stall=10.5, fw_airspd_min=12.5, fw_airspd_trim=15.0, fw_airspd_max=22.0)


def _quadplane_tecs() -> TecsParams:
    # FW_THR_TRIM = the measured level-flight pusher at 15 m/s; climb/sink from the measured envelope
    return TecsParams(airspeed=_quadplane_airspeed(), fw_thr_trim=0.62, fw_t_clmb_max=4.0)


def _quadplane_fw_attitude() -> FwAttitudeParams:
    # FW_PSP_OFF = the measured angle of attack of level flight at trim
    return FwAttitudeParams(airspeed=_quadplane_airspeed(), fw_psp_off=3.4)


def _quadplane_mc_position() -> McPositionParams:
    return McPositionParams(mpc_thr_hover=0.68)  # measured hover collective


@dataclass(frozen=True)
class AirframeParams:
    """One airframe's measured trims over the laws' defaults, as a PX4 airframe file overrides them.

    Shared by the simulated firmware (which flies with them) and the flight client (whose TECS needs
    the same trims); the defaults are our JSBSim quadplane's (``sim/aircraft/quadplane/README.md``).
    """

    tecs: TecsParams = field(default_factory=_quadplane_tecs)
    fw_attitude: FwAttitudeParams = field(default_factory=_quadplane_fw_attitude)
    mc_position: McPositionParams = field(default_factory=_quadplane_mc_position)

    def __post_init__(self) -> None:
        kinds = {"tecs": TecsParams, "fw_attitude": FwAttitudeParams, "mc_position": McPositionParams}
        for name, kind in kinds.items():
            v = getattr(self, name)
            if not isinstance(v, kind):
                raise AutopilotTypeError(f"AirframeParams.{name} must be {kind.__name__}, "
                                         f"got {type(v).__name__}")


# -- PX4 names ------------------------------------------------------------------------------------


def _px4_fields(obj: DataclassInstance, prefix: str = "") -> list[tuple[str, str]]:
    """(PX4 name, dotted path) of every numeric field of ``obj`` and its nested parameter sets."""
    out: list[tuple[str, str]] = []
    for f in fields(obj):
        v = getattr(obj, f.name)
        if is_dataclass(v) and not isinstance(v, type):
            out.extend(_px4_fields(v, f"{prefix}{f.name}."))
        elif isinstance(v, int | float) and not isinstance(v, bool):
            out.append((f.name.upper(), prefix + f.name))
    return out


def px4_values(params: DataclassInstance, names: Iterable[str]) -> dict[str, float]:
    """The values of the PX4 parameters ``names`` held by the parameter set ``params`` (any set of this
    module, or one nesting them; a field ``fw_airspd_trim`` is ``FW_AIRSPD_TRIM``). Names ``params``
    has no field for are left out."""
    if not is_dataclass(params) or isinstance(params, type):
        raise AutopilotTypeError(f"params must be a parameter set (dataclass), got {type(params).__name__}")
    wanted = set(names)
    out: dict[str, float] = {}
    for name, path in _px4_fields(params):
        if name in wanted and name not in out:
            v: Any = params
            for part in path.split("."):
                v = getattr(v, part)
            out[name] = float(v)
    return out


P = TypeVar("P", bound="DataclassInstance")


def with_px4_values(params: P, values: Mapping[str, float]) -> P:
    """A copy of the parameter set ``params`` with every field named after a PX4 parameter of ``values``
    replaced, in every nested set that has it (TECS's and the attitude loop's FW_AIRSPD_TRIM alike);
    names it has no field for are ignored. Each set is checked again, so a combination out of range
    (FW_AIRSPD_MIN above FW_AIRSPD_TRIM) raises :class:`~autopilot.errors.ParameterError`."""
    if not is_dataclass(params) or isinstance(params, type):
        raise AutopilotTypeError(f"params must be a parameter set (dataclass), got {type(params).__name__}")
    changes: dict[str, Any] = {}
    for f in fields(params):
        v = getattr(params, f.name)
        if is_dataclass(v) and not isinstance(v, type):
            nv = with_px4_values(v, values)
            if nv is not v:
                changes[f.name] = nv
        elif f.name.upper() in values and isinstance(v, int | float) and not isinstance(v, bool):
            new = values[f.name.upper()]
            if new != v:
                changes[f.name] = type(v)(new) if isinstance(v, int) and float(new).is_integer() else new
    return replace(params, **changes) if changes else params
