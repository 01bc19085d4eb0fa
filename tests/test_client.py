"""The mission client over both links: ground to formation flight, drop-out of a stale vehicle."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mavlink_helpers import free_port_block

import guidance as g
from missions.client import GuidanceSpec, MissionClient, MissionPlan, Stage
from missions.link import InProcessLink, LinkAck, MavlinkLink
from sim.vehicle import Mode
from sim.world import World, WorldConfig

ROOT = Path(__file__).resolve().parents[1]


def plan(duration: float = 45.0) -> MissionPlan:
    # a level plane at 40 m, flown north, the two vehicles 30 m apart abreast (τ1 offset)
    spec = GuidanceSpec(surface=g.Plane(origin=(0, 0, 40.0), u=(1, 0, 0), w=(0, 1, 0)),
                        graph=g.Graph.complete(2),
                        formation=g.Formation.from_offsets(np.array([0.0, 30.0]), np.zeros(2)))
    return MissionPlan(spec, tau0=((0.0, 0.0), (10.0, 0.0)), altitude_m=40.0, duration_s=duration)


def check_formation(res, link) -> None:  # type: ignore[no-untyped-def]
    assert res.completed and res.stage is Stage.DONE and res.members == (0, 1)
    last = res.ticks[-1]
    p = last.position_enu_m
    assert abs(p[1, 0] - p[0, 0] - 30.0) < 3.0  # 30 m apart east
    assert abs(p[1, 1] - p[0, 1]) < 3.0  # abreast
    assert np.all(np.abs(last.e_s) < 3.0) and np.all(np.abs(last.e_c) < 1.0)


def test_in_process_ground_to_formation() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    res = MissionClient(link, plan()).run()
    check_formation(res, link)
    link.advance(0.1)
    assert all(link.telemetry(i).mode is Mode.HOLD for i in range(2))


def test_stale_vehicle_drops_out_others_go_on() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    c = MissionClient(link, plan(30.0))
    for step in (c.connect, c.arm, c.takeoff, c.transition, c.start_offboard):
        step()
    cut_at = link.time_s + 5.0
    orig = link.advance

    def advance(dt: float) -> None:
        orig(dt)
        if link.time_s >= cut_at:
            link.cut(1)

    link.advance = advance  # type: ignore[method-assign]
    c.guide()
    res = c.result(True)
    assert res.members == (0,) and res.dropped[0][0] == 1
    assert res.ticks[-1].members == (0,)
    assert link.world.vehicle(1).mode is Mode.RTL  # its own failsafe took over
    assert link.world.vehicle(0).mode is Mode.OFFBOARD


@pytest.mark.slow
def test_two_vehicles_over_mavlink_ground_to_formation() -> None:
    base = free_port_block(4)
    speed = 8.0
    srv = subprocess.Popen([sys.executable, "-m", "missions.cli", "sim", "--vehicles", "2",
                            "--port", str(base), "--local-port", str(base + 2), "--speed", str(speed),
                            "--duration", "400"],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "ready" in (srv.stdout.readline() if srv.stdout else "")
        with MavlinkLink(2, base_port=base, time_scale=speed) as link:
            res = MissionClient(link, plan()).run()
            check_formation(res, link)
    finally:
        srv.terminate()
        try:
            srv.wait(10)
        except subprocess.TimeoutExpired:
            srv.kill()
            srv.wait(5)


def test_arm_is_retried_until_accepted() -> None:
    """Early arm requests can go unanswered on PX4: the client retries, ``retry_s`` apart."""
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    calls: list[tuple[int, float]] = []
    real_arm = link.arm

    def flaky_arm(i: int) -> LinkAck:
        calls.append((i, link.time_s))
        if i == 0 and sum(c[0] == 0 for c in calls) <= 2:
            return LinkAck("arm", None, "no COMMAND_ACK")  # the first two go unanswered
        return real_arm(i)

    link.arm = flaky_arm  # type: ignore[method-assign]
    c = MissionClient(link, plan())
    c.connect()
    c.arm()
    assert [i for i, _ in calls] == [0, 1, 0, 0]  # vehicle 1 once, vehicle 0 three times
    t0 = [t for i, t in calls if i == 0]
    assert all(abs(b - a - c.plan.retry_s) < 0.05 for a, b in itertools.pairwise(t0))  # retry_s apart
    assert c.result(False).members == (0, 1) and all(link.world.vehicle(i).armed for i in range(2))
    assert sum("arm attempt" in e and "no answer" in e for e in c.result(False).events) == 2


def test_a_vehicle_that_never_arms_drops_out() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    real_arm = link.arm

    def arm(i: int) -> LinkAck:
        return LinkAck("arm", None, "no COMMAND_ACK") if i == 1 else real_arm(i)

    link.arm = arm  # type: ignore[method-assign]
    c = MissionClient(link, plan())
    c.connect()
    c.arm()
    res = c.result(False)
    assert res.members == (0,) and res.dropped[0][0] == 1 and not link.world.vehicle(1).armed


def test_no_heartbeat_names_the_ports_and_the_wait() -> None:
    base = free_port_block(2)  # nobody serves these
    with MavlinkLink(2, ports=(base, base + 1), time_scale=4.0) as link:
        p = MissionPlan(plan().guidance, plan().tau0, connect_timeout_s=2.0)
        res = MissionClient(link, p).run()
    assert not res.completed and res.stage is Stage.CONNECT and res.members == ()
    assert res.reason == f"no HEARTBEAT from any vehicle on udp://127.0.0.1:{base}-{base + 1} within 2 s"
    assert res.events[-1].endswith(f"no vehicle left: {res.reason}")


def test_heartbeat_without_position_is_told_apart() -> None:
    import socket

    from pymavlink.dialects.v20 import common as mavlink

    port = free_port_block(1)
    with MavlinkLink(1, ports=(port,), time_scale=4.0) as link, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sk:
        mav = mavlink.MAVLink(None, 1, 1)  # vehicle 0: system 1, component 1, a PX4 heartbeat only
        sk.sendto(mav.heartbeat_encode(22, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0).pack(mav), ("127.0.0.1", port))
        spec = GuidanceSpec(surface=g.Plane(origin=(0, 0, 40.0), u=(1, 0, 0), w=(0, 1, 0)),
                            graph=g.Graph.complete(1),
                            formation=g.Formation.from_offsets(np.zeros(1), np.zeros(1)))
        res = MissionClient(link, MissionPlan(spec, tau0=((0.0, 0.0),), connect_timeout_s=1.0)).run()
    assert not res.completed and res.stage is Stage.CONNECT
    assert res.reason == (f"no vehicle on udp://127.0.0.1:{port} sent both a HEARTBEAT and a position "
                          f"(GLOBAL_POSITION_INT) within 1 s (HEARTBEAT only from vehicles [0])")


def test_describe_links() -> None:
    assert InProcessLink(World(WorldConfig())).describe() == "the in-process world"
    base = free_port_block(3)
    with MavlinkLink(2, ports=(base + 2, base)) as link:
        assert link.describe() == f"udp://127.0.0.1:{base + 2},{base}" and link.ports == (base + 2, base)
