"""Interoperability: the mavsdk package (an independent MAVLink client) flies a `dngvf sim` vehicle."""

from __future__ import annotations

import math
import threading
import time

import pytest
from mavlink_helpers import free_port_block

# mavsdk is a hard dependency (pyproject.toml): a broken install must fail here, not skip
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action.action import Action
from mavsdk.plugins.offboard.offboard import Attitude, Offboard
from mavsdk.plugins.telemetry.telemetry import FlightMode, Telemetry, VtolState

from sim.server import ServerConfig, SimServer
from sim.world import WorldConfig


def _until(pred, timeout: float) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow
def test_mavsdk_connect_arm_takeoff_transition_offboard() -> None:
    base = free_port_block(2)
    srv = SimServer(ServerConfig(world=WorldConfig(n_vehicles=1), port=base, local_port=base + 1, speed=5.0,
                                 gcs=False))  # API link only: nothing to the real 14550
    stop = threading.Event()
    th = threading.Thread(target=srv.run, kwargs={"stop": stop.is_set, "max_wall_s": 60.0}, daemon=True)
    th.start()
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert m.add_any_connection(f"udpin://127.0.0.1:{base}") == 0
        system = m.first_autopilot(5.0)
        assert system is not None and system.get_system_id() == 1
        tel, act, off = Telemetry(system), Action(system), Offboard(system)
        assert _until(lambda: tel.health().is_armable and tel.position().latitude_deg > 47, 5.0)
        assert tel.flight_mode() == FlightMode.HOLD and tel.vtol_state() == VtolState.MC
        truth = srv.world.state(0)  # on the ground, still: what mavsdk reads is the vehicle's state
        pos = tel.position()
        assert abs(pos.latitude_deg - truth.lat_deg) < 1e-6 and abs(pos.longitude_deg - truth.lon_deg) < 1e-6
        assert abs(pos.absolute_altitude_m - truth.alt_msl_m) < 0.05 and abs(pos.relative_altitude_m) < 0.05
        yaw = math.degrees(truth.euler_rad[2])
        assert abs(math.remainder(tel.attitude_euler().yaw_deg - yaw, 360)) < 0.5
        assert not tel.armed() and not tel.in_air()
        act.set_takeoff_altitude(25.0)
        act.arm()
        assert _until(tel.armed, 2.0)
        act.takeoff()
        assert _until(tel.in_air, 5.0)
        up = lambda: tel.flight_mode() == FlightMode.HOLD  # noqa: E731 - AUTO.LOITER once at altitude
        assert _until(up, 15.0) and abs(tel.position().relative_altitude_m - 25.0) < 1.0  # MIS_TAKEOFF_ALT
        act.transition_to_fixedwing()
        assert _until(lambda: tel.vtol_state() == VtolState.FW, 10.0)
        off.set_attitude(Attitude(0.0, 2.0, tel.attitude_euler().yaw_deg, 0.62))
        time.sleep(0.4)  # 2 s simulated of setpoints before OFFBOARD
        off.start()
        assert _until(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 2.0)
        off.set_attitude(Attitude(25.0, 2.0, 0.0, 0.62))
        assert _until(lambda: abs(tel.attitude_euler().roll_deg - 25.0) < 5.0, 3.0)
        assert srv.endpoints[0].stats.handler_errors == 0
    finally:
        stop.set()
        th.join(10)
        srv.close()
        m.destroy()
