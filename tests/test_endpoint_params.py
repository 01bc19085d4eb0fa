"""The parameters the flight client reads at connect, over UDP with pymavlink: each one is the value
of the airframe's parameter set the vehicle flies with (``autopilot.AirframeParams`` through the
vehicle's ``VehicleParams``), PX4's type (REAL32), by name, by index and in the list; unknown names
get PX4's silence."""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from dataclasses import replace

import pytest
from mavlink_helpers import EndpointRig
from pymavlink.dialects.v20 import common as mavlink

from autopilot import AirframeParams, FwAirspeedParams, LateralParams
from autopilot.wire import param_value
from missions.client import VEHICLE_PARAMS
from sim.vehicle import VehicleParams
from sim.world import World, WorldConfig

# What the flight client reads, each with the field it is (written out here, not taken from the
# endpoint's table): the airframe's trims and limits, the roll law's limits (VehicleParams.lateral,
# the laws' defaults: not an airframe override) and the firmware's take-off altitude.
Source = Callable[[VehicleParams], float]
CLIENT_READS: dict[str, Source] = {
    "FW_AIRSPD_TRIM": lambda p: p.tecs.airspeed.fw_airspd_trim,
    "FW_AIRSPD_MIN": lambda p: p.tecs.airspeed.fw_airspd_min,
    "FW_AIRSPD_MAX": lambda p: p.tecs.airspeed.fw_airspd_max,
    "FW_AIRSPD_STALL": lambda p: p.tecs.airspeed.fw_airspd_stall,
    "FW_THR_TRIM": lambda p: p.tecs.fw_thr_trim,
    "FW_THR_MIN": lambda p: p.tecs.fw_thr_min,
    "FW_THR_MAX": lambda p: p.tecs.fw_thr_max,
    "FW_R_LIM": lambda p: p.lateral.fw_r_lim,
    "FW_P_LIM_MIN": lambda p: p.tecs.fw_p_lim_min,
    "FW_P_LIM_MAX": lambda p: p.tecs.fw_p_lim_max,
    "FW_T_CLMB_MAX": lambda p: p.tecs.fw_t_clmb_max,
    "FW_T_SINK_MIN": lambda p: p.tecs.fw_t_sink_min,
    "FW_T_SINK_MAX": lambda p: p.tecs.fw_t_sink_max,
    "FW_T_CLMB_R_SP": lambda p: p.tecs.fw_t_clmb_r_sp,
    "FW_T_SINK_R_SP": lambda p: p.tecs.fw_t_sink_r_sp,
    "FW_T_RLL2THR": lambda p: p.tecs.fw_t_rll2thr,
    "FW_T_VERT_ACC": lambda p: p.tecs.fw_t_vert_acc,
    "FW_PN_R_SLEW_MAX": lambda p: p.lateral.fw_pn_r_slew_max,
    "MIS_TAKEOFF_ALT": lambda p: p.mis_takeoff_alt,
}


def f32(x: float) -> float:
    """``x`` as PARAM_VALUE carries it (a float32): the comparison is then exact."""
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


class ParamRig(EndpointRig):
    """One vehicle's endpoint and a ground station on free loopback ports, stepped by the test."""

    def ask(self, *msgs: mavlink.MAVLink_message) -> list[mavlink.MAVLink_message]:
        """Send ``msgs``, serve a few physics steps, return the PARAM_VALUEs that came back."""
        self.gcs.msgs.clear()
        for m in msgs:
            self.gcs.send(m, self.addr)
        for _ in range(5):
            self.world.step()
            self.ep.poll()
            self.ep.tick()
        self.gcs.read()
        return [m for m in self.gcs.msgs if m.get_type() == "PARAM_VALUE"]

    def read(self, name: str) -> list[mavlink.MAVLink_message]:
        return self.ask(self.gcs.mav.param_request_read_encode(1, 1, name.encode(), -1))

    def close(self) -> None:
        self.ep.close()
        self.gcs.close()


@pytest.fixture
def rig() -> Iterator[ParamRig]:
    r = ParamRig(World(WorldConfig()))
    yield r
    r.close()


def test_every_parameter_the_client_reads_is_the_airframes_by_name(rig: ParamRig) -> None:
    assert set(VEHICLE_PARAMS) <= set(CLIENT_READS)  # what the flight client asks for at connect
    flown = VehicleParams()  # what World(WorldConfig()) flies: the quadplane's AirframeParams
    assert flown.tecs == AirframeParams().tecs and flown.lateral == LateralParams()
    for name, source in CLIENT_READS.items():
        got = rig.read(name)
        assert len(got) == 1, name  # one answer per request
        m = got[0]
        assert m.param_id == name  # FW_PN_R_SLEW_MAX fills all 16 characters: no NUL, still whole
        assert m.param_type == mavlink.MAV_PARAM_TYPE_REAL32, name
        assert m.param_value == f32(source(flown)), (name, m.param_value)
    # the airframe's own numbers, not the laws' defaults (FwAirspeedParams() has FW_AIRSPD_MAX 20):
    # the measured envelope's 22 m/s and stall 10.5 m/s (sim/aircraft/quadplane/README.md)
    assert rig.read("FW_AIRSPD_MAX")[0].param_value == f32(AirframeParams().tecs.airspeed.fw_airspd_max)
    assert FwAirspeedParams().fw_airspd_max != AirframeParams().tecs.airspeed.fw_airspd_max


def test_every_parameter_by_index_and_in_the_list(rig: ParamRig) -> None:
    listed = rig.ask(rig.gcs.mav.param_request_list_encode(1, 1))
    count = listed[0].param_count
    assert [m.param_index for m in listed] == list(range(count))  # all of them, once, in order
    index = {m.param_id: m.param_index for m in listed}
    assert len(index) == count
    flown = VehicleParams()
    for name, source in CLIENT_READS.items():
        assert name in index, name
        entry = listed[index[name]]
        assert (entry.param_type, entry.param_value) == (mavlink.MAV_PARAM_TYPE_REAL32, f32(source(flown)))
        got = rig.ask(rig.gcs.mav.param_request_read_encode(1, 1, b"", index[name]))
        assert [(m.param_id, m.param_index, m.param_value) for m in got] == [
            (name, index[name], f32(source(flown)))]


def test_values_are_read_from_the_set_the_vehicle_flies_with() -> None:
    """Another airframe's set is what is served, and a set replaced at run time is served at once:
    there is no second copy of any number in the endpoint."""
    tecs = replace(AirframeParams().tecs, fw_thr_trim=0.55, fw_t_sink_max=5.0, fw_p_lim_max=20.0,
                   fw_t_rll2thr=12.0,
                   airspeed=FwAirspeedParams(fw_airspd_stall=9.0, fw_airspd_min=11.5, fw_airspd_trim=14.0,
                                             fw_airspd_max=19.0))
    params = VehicleParams(tecs=tecs, lateral=LateralParams(fw_r_lim=35.0, fw_pn_r_slew_max=60.0),
                           mis_takeoff_alt=42.0)
    r = ParamRig(World(WorldConfig(params=params)))
    try:
        for name, source in CLIENT_READS.items():
            assert r.read(name)[0].param_value == f32(source(params)), name
        v = r.world.vehicle(0)
        v.params = replace(v.params, lateral=LateralParams(fw_r_lim=30.0))  # as a new airframe file would
        assert r.read("FW_R_LIM")[0].param_value == 30.0
    finally:
        r.close()


def test_unknown_names_get_param_error_and_indices_past_the_count_no_answer(rig: ParamRig) -> None:
    """PX4 (measured, docs/px4.md) answers a name it does not have with PARAM_ERROR (the name echoed,
    MAV_PARAM_ERROR_DOES_NOT_EXIST), and an index past its count not at all."""
    count = rig.ask(rig.gcs.mav.param_request_list_encode(1, 1))[0].param_count
    for name in ("FW_NO_SUCH", "FW_AIRSPD"):  # a prefix of real names is not one of them
        assert rig.read(name) == []
        errors = [m for m in rig.gcs.msgs if m.get_type() == "PARAM_ERROR"]
        assert [(m.param_id, m.error, m.target_system) for m in errors] == [
            (name, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST, rig.gcs.mav.srcSystem)]
    assert rig.ask(rig.gcs.mav.param_request_read_encode(1, 1, b"", count)) == []
    assert not [m for m in rig.gcs.msgs if m.get_type() == "PARAM_ERROR"]
    assert rig.ep.stats.handler_errors == 0


def test_the_airframes_parameters_are_read_only(rig: ParamRig) -> None:
    """A PARAM_SET of an airframe parameter is answered with the unchanged value (PX4 answers a
    refused set with the current one) and changes nothing the vehicle flies with."""
    before = rig.world.vehicle(0).params
    for name in ("FW_AIRSPD_MAX", "FW_T_CLMB_MAX", "FW_PN_R_SLEW_MAX"):
        got = rig.ask(rig.gcs.mav.param_set_encode(1, 1, name.encode(), 3.0, mavlink.MAV_PARAM_TYPE_REAL32))
        assert [(m.param_id, m.param_value) for m in got] == [(name, f32(CLIENT_READS[name](before)))]
    assert rig.world.vehicle(0).params == before


def test_the_wind_hover_parameters_are_served_as_px4_types_them(rig: ParamRig) -> None:
    # PX4's names, types and our airframe's values (docs/sim.md): WV_EN and VT_ELEV_MC_LOCK are
    # INT32 (bytewise), the rest REAL32
    listed = {m.param_id: m for m in rig.ask(rig.gcs.mav.param_request_list_encode(1, 1))}
    expected = {"WV_EN": (mavlink.MAV_PARAM_TYPE_INT32, 1.0), "WV_GAIN": (mavlink.MAV_PARAM_TYPE_REAL32, 1.0),
                "WV_ROLL_MIN": (mavlink.MAV_PARAM_TYPE_REAL32, 1.0),
                "WV_YRATE_MAX": (mavlink.MAV_PARAM_TYPE_REAL32, 90.0),
                "VT_ELEV_MC_LOCK": (mavlink.MAV_PARAM_TYPE_INT32, 0.0),
                "MPC_THR_XY_MARG": (mavlink.MAV_PARAM_TYPE_REAL32, f32(0.3))}
    for name, (kind, value) in expected.items():
        m = listed[name]
        assert (m.param_type, param_value(m.param_value, m.param_type)) == (kind, value), name
