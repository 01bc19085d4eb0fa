"""The GCS link, as PX4 SITL has it: every vehicle also sends from its own local port (PX4: 18570 + i)
to one ground-station port (PX4: QGroundControl's 14550), told apart by system id, at PX4's GCS-link
rates, and answers commands and parameters there as on the API link. A pymavlink listener on a free
port stands in for QGroundControl; no test sends to the real 14550."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
from mavlink_helpers import Gcs, GcsListener, assert_one_sim_error_line, free_port_block, run_sim_command
from pymavlink.dialects.v20 import common as mavlink

from autopilot.modes import Px4Mode
from sim.endpoint import StreamRates
from sim.server import ServerConfig, ServerConfigError, ServerStats, SimServer
from sim.world import WorldConfig

ROOT = Path(__file__).resolve().parents[1]
NAN = math.nan

# PX4 SITL's GCS link, measured on the PX4 SITL peer (SIH standard VTOL, 2 instances at real time,
# 20 s listened to on 127.0.0.1:14550; docs/mavlink.md): messages per second, per instance, of the
# messages our vehicles stream. ATTITUDE_TARGET is sent only once a setpoint is held (none here).
PX4_GCS_HZ = {"HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0, "ALTITUDE": 1.0,
              "HOME_POSITION": 0.5, "VFR_HUD": 4.0, "GPS_RAW_INT": 5.0, "ATTITUDE": 50.0,
              "ATTITUDE_QUATERNION": 50.0, "GLOBAL_POSITION_INT": 50.0, "LOCAL_POSITION_NED": 50.0}
NOT_ON_PX4_GCS = ("TIMESYNC", "ATTITUDE_TARGET")  # not heard on PX4's GCS link (none held here)


class GcsRig:
    """A SimServer of ``n`` vehicles on free ports: API clients (one Gcs per vehicle) on port + i,
    the GCS link from gcs_local + i to one listener; stepped in-process by the test."""

    def __init__(self, n: int, *, listen: bool = True, **cfg: object) -> None:
        base = free_port_block(3 * n + 1)
        self.port, self.local, self.gcs_local, self.gcs_port = base, base + n, base + 2 * n, base + 3 * n
        self.api = [Gcs(self.port + i) for i in range(n)]
        self.listener = GcsListener(self.gcs_port) if listen else None
        try:
            self.srv = SimServer(ServerConfig(world=WorldConfig(n_vehicles=n), port=self.port,
                                              local_port=self.local, gcs_port=self.gcs_port,
                                              gcs_local_port=self.gcs_local, **cfg))  # type: ignore[arg-type]
        except BaseException:
            self.close_clients()
            raise
        self.world = self.srv.world

    def run(self, seconds: float) -> None:
        w = self.world
        end = w.time_s + seconds
        k = 0
        while w.time_s < end - 1e-9:
            w.step()
            self.srv.poll()
            self.srv.tick()
            k += 1
            if k % 10 == 0:  # read often: a socket buffer holds a few hundred datagrams
                self.read()
        self.read()

    def read(self) -> None:
        for g in self.api:
            g.read()
        if self.listener is not None:
            self.listener.read()

    def serve(self, sim_s: float) -> ServerStats:
        """``SimServer.run`` for ``sim_s`` at its speed in a thread, read as it goes (a socket buffer
        holds less than a run); its stats."""
        out: list[ServerStats] = []
        th = threading.Thread(target=lambda: out.append(self.srv.run(sim_s, max_wall_s=30.0)), daemon=True)
        th.start()
        while th.is_alive():
            self.read()
            time.sleep(0.002)
        th.join()
        self.read()
        assert out, "SimServer.run raised"
        return out[0]

    def to_gcs_link(self, i: int, msg: mavlink.MAVLink_message) -> None:
        """``msg`` from the listener's socket (the ground station's port) to vehicle i's GCS link."""
        assert self.listener is not None
        self.listener.send(msg, ("127.0.0.1", self.gcs_local + i))

    def close_clients(self) -> None:
        for g in self.api:
            g.close()
        if self.listener is not None:
            self.listener.close()

    def close(self) -> None:
        self.srv.close()
        self.close_clients()


@pytest.fixture
def three() -> Iterator[GcsRig]:
    r = GcsRig(3)
    yield r
    r.close()


def test_every_vehicle_is_heard_on_the_one_gcs_port_by_its_system_id(three: GcsRig) -> None:
    three.run(2.0)
    lis = three.listener
    assert lis is not None
    assert set(lis.sources) == {1, 2, 3}  # system ids i + 1 ...
    for i in range(3):  # ... each from its own GCS local port, to the one port
        assert lis.sources[i + 1] == {("127.0.0.1", three.gcs_local + i)}
        hb = lis.of(i + 1, "HEARTBEAT")
        assert hb and (hb[-1].autopilot, hb[-1].type) == (mavlink.MAV_AUTOPILOT_PX4, 22)
        assert Px4Mode.from_custom_mode(hb[-1].custom_mode) is Px4Mode.AUTO_LOITER
        truth = three.world.state(i)  # on the ground, still: the position the listener gets is it
        g = lis.of(i + 1, "GLOBAL_POSITION_INT")[-1]
        assert abs(g.lat - truth.lat_deg * 1e7) <= 0.5 and abs(g.lon - truth.lon_deg * 1e7) <= 0.5  # 1e-7 deg
        assert abs(g.alt - truth.alt_msl_m * 1000) <= 0.5  # mm rounding
    lons = [lis.of(i + 1, "GLOBAL_POSITION_INT")[-1].lon for i in range(3)]
    assert lons == sorted(lons) and len(set(lons)) == 3  # 10 m apart along east: three vehicles, not one


def test_gcs_link_streams_at_px4s_gcs_rates_and_leaves_the_api_link_alone(three: GcsRig) -> None:
    three.run(0.1)
    lis = three.listener
    assert lis is not None
    lis.msgs.clear()
    for g in three.api:
        g.msgs.clear()
    three.run(2.0)
    for i in range(3):
        counts = Counter(m.get_type() for m in lis.msgs if m.get_srcSystem() == i + 1)
        for name, hz in PX4_GCS_HZ.items():  # ±1 message at each end of the 2 s window
            assert abs(counts[name] - 2.0 * hz) <= 2, (i, name, counts[name])
        assert not any(counts[name] for name in NOT_ON_PX4_GCS), counts
        api = Counter(m.get_type() for m in three.api[i].msgs)  # the API link: its own (PX4 API) rates
        assert abs(api["ATTITUDE"] - 2.0 * StreamRates().attitude) <= 2 and api["TIMESYNC"] >= 19
        assert {(m.get_srcSystem(), m.get_srcComponent()) for m in three.api[i].msgs} == {(i + 1, 1)}


def test_a_command_on_the_gcs_link_is_acked_there_and_acts_on_the_vehicle(three: GcsRig) -> None:
    three.run(0.1)
    lis = three.listener
    assert lis is not None
    mav = lis.mav
    lis.msgs.clear()
    three.to_gcs_link(1, mav.command_long_encode(2, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                 1, 0, 0, 0, 0, 0, 0))
    three.run(0.02)
    acks = lis.of(2, "COMMAND_ACK")
    assert [(a.command, a.result, a.target_system, a.target_component) for a in acks] == [
        (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_RESULT_ACCEPTED, 245, 190)]
    assert three.world.vehicle(1).armed and not three.world.vehicle(0).armed  # only its vehicle
    assert not lis.of(1, "COMMAND_ACK") and not lis.of(3, "COMMAND_ACK")
    api_hb = [m for m in three.api[1].msgs if m.get_type() == "HEARTBEAT"][-1]
    assert api_hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # the API link says so at once too
    assert not any(m.get_type() == "COMMAND_ACK" for m in three.api[1].msgs)  # the ACK went to the asker

    # a parameter set on the GCS link is the vehicle's: read back on the API link
    lis.msgs.clear()
    three.to_gcs_link(1, mav.param_set_encode(2, 1, b"MIS_TAKEOFF_ALT", 33.0, mavlink.MAV_PARAM_TYPE_REAL32))
    three.run(0.02)
    assert [(m.param_id, m.param_value) for m in lis.of(2, "PARAM_VALUE")] == [("MIS_TAKEOFF_ALT", 33.0)]
    api = three.api[1]
    api.msgs.clear()
    api.send(api.mav.param_request_read_encode(2, 1, b"MIS_TAKEOFF_ALT", -1), ("127.0.0.1", three.local + 1))
    three.run(0.02)
    assert [m.param_value for m in api.msgs if m.get_type() == "PARAM_VALUE"] == [33.0]

    # a VTOL take-off from the GCS link shows as AUTO.VTOL_TAKEOFF on both links (one vehicle state)
    three.to_gcs_link(1, mav.command_long_encode(2, 1, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF, 0,
                                                 0, 0, 0, NAN, NAN, NAN, NAN))
    three.run(0.05)
    assert lis.of(2, "COMMAND_ACK")[-1].result == mavlink.MAV_RESULT_ACCEPTED
    for hb in (lis.of(2, "HEARTBEAT")[-1], [m for m in api.msgs if m.get_type() == "HEARTBEAT"][-1]):
        assert Px4Mode.from_custom_mode(hb.custom_mode) is Px4Mode.AUTO_VTOL_TAKEOFF
    assert all(ep.stats.handler_errors == 0 for ep in three.srv.all_endpoints)


def test_a_refused_arm_is_explained_on_both_links() -> None:
    """PX4's mavlink_log reaches every link: the STATUSTEXT of a refusal asked for on the API link
    is heard by the ground station too."""
    r = GcsRig(1)
    try:
        r.run(0.1)
        api, lis = r.api[0], r.listener
        assert lis is not None
        assert r.srv.endpoints[0].links is r.srv.gcs_endpoints[0].links
        bad_arm = api.mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 7, *[0] * 6)
        api.send(bad_arm, ("127.0.0.1", r.local))
        r.run(0.02)
        for msgs in (api.msgs, lis.msgs):
            texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
            assert texts == ["Unsupported ARM_DISARM param: 7.000"]
    finally:
        r.close()


def test_nobody_listening_on_the_gcs_port_is_harmless() -> None:
    """No ground station on the GCS port (as when QGroundControl is not running): nothing raises,
    the server keeps its schedule, the API link streams on. (Linux reports ICMP port unreachable only
    on connected sockets, which the endpoints' are not: the datagrams are simply lost.)"""
    r = GcsRig(2, listen=False, speed=4.0)  # gcs_port: free, and nobody binds it
    try:
        st = r.serve(8.0)  # 2 s wall
        assert st.sim_time_s == pytest.approx(8.0, abs=0.01) and st.achieved_speed > 3.0
        assert all(ep.stats.sent > 0 for ep in r.srv.gcs_endpoints)
        assert all(ep.stats.handler_errors == 0 for ep in r.srv.all_endpoints)
        for g in r.api:
            hbs = [m for m in g.msgs if m.get_type() == "HEARTBEAT"]
            assert 8 <= len(hbs) <= 10  # 1 Hz of simulated time over 8 s, the first at t = 0
    finally:
        r.close()


def test_gcs_send_errors_are_counted_never_raised() -> None:
    """Every send of the GCS link failing (a broadcast address without SO_BROADCAST: the kernel
    refuses each sendto, as it refuses one after an ICMP port unreachable where it reports those):
    counted in send_errors, nothing raised, the schedule kept, the API link untouched."""
    r = GcsRig(2, listen=False, speed=4.0, gcs_host="255.255.255.255")
    try:
        st = r.serve(8.0)  # 2 s wall
        assert st.sim_time_s == pytest.approx(8.0, abs=0.01) and st.achieved_speed > 3.0
        for ep in r.srv.gcs_endpoints:
            # 50 Hz ticks over 8 s, one datagram each (its frames counted): none went out
            assert ep.stats.send_errors >= 400 and ep.stats.sent == 0
        assert st.send_errors == sum(ep.stats.send_errors for ep in r.srv.all_endpoints)
        assert all(ep.stats.send_errors == 0 and ep.stats.sent > 0 for ep in r.srv.endpoints)
        for g in r.api:
            assert 8 <= len([m for m in g.msgs if m.get_type() == "HEARTBEAT"]) <= 10
    finally:
        r.close()


def test_without_the_gcs_link_nothing_is_sent_there() -> None:
    r = GcsRig(2, gcs=False)
    try:
        r.run(1.0)
        assert r.srv.gcs_endpoints == () and len(r.srv.all_endpoints) == 2
        assert r.listener is not None and r.listener.msgs == []
        assert all(any(m.get_type() == "HEARTBEAT" for m in g.msgs) for g in r.api)
    finally:
        r.close()


# ------------------------------------------------------------------------------ the configuration
@pytest.mark.parametrize(("kw", "words"), [
    ({"gcs_port": 0}, "got 0"), ({"gcs_port": 70000}, "got 70000"), ({"gcs_port": True}, "got True"),
    ({"gcs_local_port": 65535}, "room for 2 consecutive ports in [1, 65535], got 65535"),
    ({"gcs_local_port": "18570"}, "got '18570'"), ({"gcs": 1}, "must be a bool, got 1"),
    ({"gcs_host": ""}, "got ''"), ({"gcs_rates": {}}, "must be StreamRates, got dict"),
    ({"gcs_port": 30001}, "GCS port 30001 is one of the API client ports 30000..30001"),
    ({"gcs_port": 30101}, "GCS port 30101 is one of the API local ports 30100..30101"),
    ({"gcs_port": 30201}, "GCS port 30201 is one of the GCS local ports 30200..30201"),
    ({"gcs_local_port": 29999}, "GCS local ports 29999..30000 overlap the API client ports 30000..30001"),
    ({"gcs_local_port": 30101}, "GCS local ports 30101..30102 overlap the API local ports 30100..30101"),
])
def test_bad_gcs_settings_are_refused_naming_the_field_and_value(kw: dict[str, object], words: str) -> None:
    (field,) = kw
    args: dict[str, object] = {"world": WorldConfig(n_vehicles=2), "port": 30000, "local_port": 30100,
                               "gcs_local_port": 30200, "gcs_port": 30300, **kw}
    with pytest.raises(ServerConfigError, match=rf"^ServerConfig\.{field}: .*{re.escape(words)}") as info:
        ServerConfig(**args)  # type: ignore[arg-type]
    assert isinstance(info.value, ValueError) and info.value.field == field


def test_gcs_port_overlaps_do_not_matter_with_the_link_off() -> None:
    cfg = ServerConfig(world=WorldConfig(n_vehicles=2), port=30000, local_port=30100, gcs=False,
                       gcs_port=30001, gcs_local_port=30100)
    assert cfg.gcs is False
    with pytest.raises(ServerConfigError, match=re.escape("ServerConfig.gcs_local_port: ")):
        ServerConfig(world=WorldConfig(n_vehicles=2), port=30000, local_port=30100, gcs=True,
                     gcs_port=30300, gcs_local_port=30100)


def test_px4_defaults() -> None:
    cfg = ServerConfig()
    assert (cfg.gcs, cfg.gcs_host, cfg.gcs_port, cfg.gcs_local_port) == (True, "127.0.0.1", 14550, 18570)
    ec = cfg.gcs_endpoint_config(3)
    assert (ec.system_id, ec.local_port, ec.remote_port, ec.link) == (4, 18573, 14550, "gcs")
    assert ec.link_id != cfg.endpoint_config(3).link_id  # each link its own MAVLink 2 signing stream


# ------------------------------------------------------------------------------ the command line
def sim(*args: str) -> subprocess.CompletedProcess[str]:
    return run_sim_command(*args, timeout=60.0)


def test_help_lists_the_gcs_flags() -> None:
    r = sim("--help")
    assert r.returncode == 0
    for flag in ("--gcs-port", "--gcs-host", "--gcs-local-port", "--no-gcs"):
        assert flag in r.stdout


BAD = [
    (("--gcs-port", "0"), "--gcs-port"), (("--gcs-port", "70000"), "--gcs-port"),
    (("--gcs-port", "x"), "--gcs-port"), (("--gcs-local-port", "-1"), "--gcs-local-port"),
    (("--gcs-local-port", "65535", "--vehicles", "2"), "--gcs-local-port"),
    (("--gcs-host", "999.1.1.1"), "--gcs-host"), (("--no-gcs", "yes"), "unrecognized"),
    (("--vehicles", "2", "--gcs-port", "30001"), "--gcs-port"),  # one of the API client ports
    (("--vehicles", "2", "--gcs-port", "30201"), "--gcs-port"),  # one of the GCS local ports
    (("--vehicles", "2", "--gcs-local-port", "30099"), "--gcs-local-port"),  # 30099..30100: API local
]


@pytest.mark.parametrize(("args", "flag"), BAD)
def test_a_bad_gcs_flag_gives_one_clear_error_line(args: tuple[str, ...], flag: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    # every other port given, free of 14550 and PX4's: a flag that passed would not reach them
    argv = ["sim", "--port", "30000", "--local-port", "30100", "--gcs-local-port", "30200",
            "--gcs-port", "30300", "--duration", "0.01", *args]
    assert_one_sim_error_line(argv, flag, capsys)


def _serve_and_listen(*flags: str, vehicles: int = 2) -> tuple[GcsListener, list[Gcs], str]:
    base = free_port_block(3 * vehicles + 1)
    port, local, gcs_local, gcs_port = base, base + vehicles, base + 2 * vehicles, base + 3 * vehicles
    lis = GcsListener(gcs_port)
    api = [Gcs(port + i) for i in range(vehicles)]
    cmd = [sys.executable, "-m", "missions.cli", "sim", "--vehicles", str(vehicles), "--port", str(port),
           "--local-port", str(local), "--gcs-port", str(gcs_port), "--gcs-local-port", str(gcs_local),
           "--speed", "4", "--duration", "3", *flags]
    proc = subprocess.Popen(cmd, cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 40.0
        while proc.poll() is None and time.monotonic() < deadline:
            lis.read()
            for g in api:
                g.read()
            time.sleep(0.005)
        assert proc.poll() == 0
        out, _ = proc.communicate(timeout=5)
        lis.read()
        for g in api:
            g.read()
        return lis, api, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=5)
        lis.close()
        for g in api:
            g.close()


def test_dngvf_sim_serves_the_gcs_link_on_its_flags() -> None:
    lis, api, out = _serve_and_listen()
    assert "GCS link" in out and "ready" in out
    gcs_local = int(re.search(r"GCS link [\d.]+:(\d+)", out).group(1))  # type: ignore[union-attr]
    assert set(lis.sources) == {1, 2}
    for i in (0, 1):
        assert lis.sources[i + 1] == {("127.0.0.1", gcs_local + i)}
        hbs = lis.of(i + 1, "HEARTBEAT")
        assert 3 <= len(hbs) <= 4  # 1 Hz of simulated time over 3 s (and the first at t = 0)
        assert 140 <= len(lis.of(i + 1, "GLOBAL_POSITION_INT")) <= 152  # 50 Hz × 3 s
    assert all(any(m.get_type() == "HEARTBEAT" for m in g.msgs) for g in api)


def test_dngvf_sim_no_gcs_sends_nothing_there() -> None:
    lis, api, out = _serve_and_listen("--no-gcs")
    assert "no GCS link" in out
    assert lis.msgs == [] and lis.sources == {}
    assert all(len([m for m in g.msgs if m.get_type() == "HEARTBEAT"]) >= 3 for g in api)  # it did run
