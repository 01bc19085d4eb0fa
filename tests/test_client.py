"""The mission client over both links: ground to formation flight, drop-out of a stale vehicle."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mavlink_helpers import dngvf_sim, free_port_block

import guidance as g
from autopilot.modes import Mode
from missions.client import (
    MODE_SETTLE_S,
    ClientError,
    EndAction,
    GuidanceSpec,
    GuidanceTick,
    MissionClient,
    MissionPlan,
    MissionResult,
    Stage,
)
from missions.link import InProcessLink, Link, LinkAck, MavlinkLink, Telemetry
from sim.world import World, WorldConfig

ROOT = Path(__file__).resolve().parents[1]


def plan(duration: float = 45.0) -> MissionPlan:
    # a level plane at 40 m, flown north, the two vehicles 30 m apart abreast (τ1 offset)
    spec = GuidanceSpec(surface=g.Plane(origin=(0, 0, 40.0), u=(1, 0, 0), w=(0, 1, 0)),
                        graph=g.Graph.complete(2),
                        formation=g.Formation.from_offsets(np.array([0.0, 30.0]), np.zeros(2)))
    return MissionPlan(spec, tau0=((0.0, 0.0), (10.0, 0.0)), altitude_m=40.0, duration_s=duration)


def fly(link: Link, p: MissionPlan) -> tuple[MissionResult, np.ndarray]:
    """Fly ``p``; also the link-clock time (s) of the telemetry each guidance tick used, per member."""
    heard: list[list[float]] = []

    def on_tick(tk: GuidanceTick) -> None:
        tels = [link.telemetry(i) for i in tk.members]
        heard.append([t.time_s for t in tels if t is not None])

    return MissionClient(link, p, on_tick=on_tick).run(), np.array(heard)


def check_formation(res: MissionResult, heard: np.ndarray, p: MissionPlan) -> float:
    """Every guidance tick once the transient has settled, against bounds from the gains.

    Near the plane the normalized field is linear: with J = [u w], φ̇ = −v_c (I + J Jᵀ) K φ, so the
    errors in the plane decay at 2 k1 v_c and along its normal at k3 v_c, both 0.15 /s here:
    T = 1 / (2 k1 v_c) = 6.7 s, settled after 3 T = 20 s (e^-3 of the transient left). The field
    commands the speed v_c and closes along-track errors through τ: a vehicle that flies δv slower
    than commanded trails by δv · T at steady state (φ̇ = −δv − φ / T), the speed-loop share that no
    field gain removes. δv is measured on the clock τ is integrated on, the link's (over MAVLink a
    simulator that falls behind its time scale on a loaded machine flies slower in link time). The
    consensus on τ is faster than T (k_c · λmax(L) · v_c / ‖χt‖ ≈ 1.5 /s), so by 3 T it too is
    within e^-3 of where it started. Returns δv (m/s).
    """
    assert res.completed and res.stage is Stage.DONE and res.members == (0, 1)
    gs = p.guidance
    tau_s = 1.0 / (2.0 * gs.k[0] * gs.vc)
    assert gs.k[0] == gs.k[1] and gs.k[2] * gs.vc == pytest.approx(1.0 / tau_s)  # one rate, as above
    t = np.array([tk.time_s for tk in res.ticks]) - res.ticks[0].time_s
    settled = t >= 3.0 * tau_s
    # the check is not vacuous: ticks after the transient, over more than half of what is left of
    # the phase (not a count of ticks: over MAVLink at 8× real time that is this machine's speed)
    assert np.count_nonzero(settled) >= 5 and t[-1] - 3.0 * tau_s > 0.5 * (p.duration_s - 3.0 * tau_s)
    assert all(tk.members == (0, 1) for tk in res.ticks) and heard.shape == (len(res.ticks), 2)
    pos = np.stack([tk.position_enu_m for tk in res.ticks])  # (ticks, 2, 3)
    # speed over ground in link time, over the last ≥ 1 s of telemetry (each position's own stamp)
    dv = 0.0
    for k in np.flatnonzero(settled):
        for i in range(2):
            j = int(np.searchsorted(heard[:, i], heard[k, i] - 1.0, side="right")) - 1
            v = np.linalg.norm(pos[k, i] - pos[j, i]) / (heard[k, i] - heard[j, i])
            dv = max(dv, abs(float(np.linalg.norm(res.ticks[k].velocity_cmd_enu[i])) - v))
    lag = dv * tau_s
    es = np.array([np.linalg.norm(tk.e_s, axis=1).max() for tk in res.ticks])
    form = np.abs(np.stack([pos[:, 1, 0] - pos[:, 0, 0] - 30.0,  # 30 m apart east
                            pos[:, 1, 1] - pos[:, 0, 1]], axis=1)).max(axis=1)  # abreast
    ec = np.array([np.abs(tk.e_c).max() for tk in res.ticks])
    decay = np.exp(-t / tau_s)
    bound_es = es.max() * decay + lag
    bound_form = form[0] * decay + 2.0 * lag  # two vehicles' lags, of either sign
    for name, x, bound in (("e_s", es, bound_es), ("formation", form, bound_form),
                           ("e_c", ec, np.full_like(t, ec[0] * math.exp(-3.0)))):
        print(f"{name}: at most {np.max((x / bound)[settled]):.2f} of its bound (δv {dv:.3f} m/s)")
        assert np.all(x[settled] <= bound[settled]), (name, t[settled][x[settled] > bound[settled]])
    return dv


def test_in_process_ground_to_formation() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    p = plan()
    res, heard = fly(link, p)
    # the world is the link's clock, so δv is the speed loop's alone (measured 0.17 m/s): within 2 %
    # of v_c, which holds the along-track allowance δv · T to 2 m
    assert check_formation(res, heard, p) < 0.02 * p.guidance.vc
    link.advance(0.1)
    assert all(link.telemetry(i).mode is Mode.HOLD for i in range(2))


def _guide_through_an_outage(link: InProcessLink, p: MissionPlan, vehicle: int, start_s: float,
                             end_s: float = math.inf,
                             watch: Callable[[bool], None] | None = None) -> tuple[MissionResult, float]:
    """Fly ``p`` to guidance, then guide with ``vehicle``'s link cut from ``start_s`` to ``end_s`` s after
    guidance begins (``watch(down)`` after every advance). Returns the result and that start time."""
    c = MissionClient(link, p)
    for step in (c.connect, c.arm, c.takeoff, c.transition, c.start_offboard):
        step()
    t0 = link.time_s
    orig = link.advance

    def advance(dt: float) -> None:
        orig(dt)
        down = t0 + start_s <= link.time_s < t0 + end_s
        link.cut(vehicle, down)
        if watch is not None:
            watch(down)

    link.advance = advance  # type: ignore[method-assign]
    c.guide()
    return c.result(True), t0


def test_stale_vehicle_drops_out_others_go_on() -> None:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    res, _ = _guide_through_an_outage(link, plan(30.0), 1, 5.0)
    assert res.members == (0,) and res.dropped[0][0] == 1
    assert res.ticks[-1].members == (0,)
    assert link.world.vehicle(1).mode is Mode.RTL  # its own failsafe took over
    assert link.world.vehicle(0).mode is Mode.OFFBOARD


def test_a_vehicle_heard_again_after_an_outage_rejoins_the_formation() -> None:
    # vehicle 1's link down for 8 s of guidance: it is dropped (stale after 1 s), its own failsafe
    # (COM_OF_LOSS_T, then RTL: a fixed-wing loiters) takes it; heard again, it is brought back, its
    # τ re-projected near it, hearing vehicle 0 while vehicle 0 does not hear it until it is in step
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    modes_in_outage: set[Mode] = set()

    def watch(down: bool) -> None:
        if down:
            modes_in_outage.add(link.world.vehicle(1).mode)

    res, t0 = _guide_through_an_outage(link, plan(120.0), 1, 5.0, 13.0, watch)
    log = "\n".join(res.events)
    assert "vehicle 1 dropped: telemetry stale" in log
    assert Mode.RTL in modes_in_outage  # the vehicle's own failsafe, while the client could not see it
    assert "vehicle 1 heard again (mode RTL): rejoining" in log and "vehicle 1 rejoined: OFFBOARD" in log
    assert "τ projected for [1]" in log
    assert res.members == (0, 1) and res.dropped == ()
    assert res.ticks[-1].members == (0, 1)
    assert link.world.vehicle(1).mode is Mode.OFFBOARD
    # back in its slot: the last 10 s of surface error are those of a formation flying (< 5 m)
    assert "vehicle 1 back in step" in log
    # the team does not wait for it: vehicle 0's surface error after the rejoin stays what it was
    # (measured ≤ 2.4 m; it rose to 68 m when vehicle 0 heard the rejoining vehicle at once), and
    # 100 s later both fly in formation (measured ≤ 1.3 m over the last 10 s)
    after = [tk for tk in res.ticks if tk.time_s > t0 + 13.0]
    assert max(float(np.linalg.norm(tk.e_s[0])) for tk in after) < 5.0
    tail = [tk for tk in res.ticks if tk.time_s > res.ticks[-1].time_s - 10.0]
    assert max(float(np.linalg.norm(tk.e_s, axis=1).max()) for tk in tail) < 5.0


def test_losing_the_vehicle_that_links_the_others_warns_of_the_spanning_tree() -> None:
    # a chain 0 → 1 → 2 (1 hears 0, 2 hears 1): without vehicle 1 no one reaches 2 (Lemma 1)
    spec = GuidanceSpec(surface=g.Plane(origin=(0, 0, 40.0), u=(1, 0, 0), w=(0, 1, 0)),
                        graph=g.Graph(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])),
                        formation=g.Formation.from_offsets(np.array([0.0, 30.0, 60.0]), np.zeros(3)))
    p = MissionPlan(spec, tau0=((0.0, 0.0), (10.0, 0.0), (20.0, 0.0)), altitude_m=40.0, duration_s=12.0)
    link = InProcessLink(World(WorldConfig(n_vehicles=3, spacing_m=20.0)))
    res, _ = _guide_through_an_outage(link, p, 1, 3.0)
    assert res.members == (0, 2)
    warned = [e for e in res.events if "has no spanning tree" in e]
    assert len(warned) == 1 and "[0, 2]" in warned[0]


@pytest.mark.slow
def test_two_vehicles_over_mavlink_ground_to_formation() -> None:
    base = free_port_block(4)
    # 2 vehicles at 4x real time, well within what the server alone keeps up (bench_mavlink): on a
    # CI machine whose other core runs another test it keeps the schedule (at 8x it fell behind).
    # COM_OF_LOSS_T = 1 s is PX4's tolerance to one second of the client's silence at real time; at
    # 4x the same wall-clock tolerance is 4 s of simulated time (a client that stops streaming still
    # loses its vehicles; one descheduled for 0.25 s by the other test no longer does)
    speed = 4.0
    with (dngvf_sim(2, base, speed, params={"COM_OF_LOSS_T": speed * 1.0}),
          MavlinkLink(2, base_port=base, time_scale=speed) as link):
        p = plan()
        res, heard = fly(link, p)
    check_formation(res, heard, p)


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


class Silent(Link):
    """The least a link must be for the client: a clock and nothing ever heard (no HEARTBEATs either)."""

    def __init__(self) -> None:
        super().__init__(1, stream_hz=20.0, stale_after_s=1.0)
        self._t = 0.0

    @property
    def time_s(self) -> float:
        return self._t

    def _step(self, dt: float) -> None:
        self._t += dt

    def telemetry(self, i: int) -> None:
        return None

    def _arm(self, i: int) -> LinkAck:
        return LinkAck("arm", None)

    def _disarm(self, i: int, force: bool) -> LinkAck:
        return LinkAck("disarm", None)

    def _takeoff(self, i: int, altitude_m: float) -> LinkAck:
        return LinkAck("takeoff", None)

    def _transition(self, i: int, to_fw: bool) -> LinkAck:
        return LinkAck("transition", None)

    def _set_mode(self, i: int, mode: Mode) -> LinkAck:
        return LinkAck("set_mode", None)

    def _send_attitude(self, i: int, q: tuple[float, float, float, float], thrust: float) -> None:
        pass


def test_a_link_with_only_the_abstract_methods_is_enough() -> None:
    """Everything else the client uses has a default on Link: nothing heard names the link and wait."""
    spec = GuidanceSpec(surface=g.Plane(origin=(0, 0, 40.0), u=(1, 0, 0), w=(0, 1, 0)),
                        graph=g.Graph.complete(1),
                        formation=g.Formation.from_offsets(np.zeros(1), np.zeros(1)))
    link = Silent()
    assert not link.heard(0) and not link.heartbeat_heard(0) and not link.hears_heartbeats
    res = MissionClient(link, MissionPlan(spec, tau0=((0.0, 0.0),), connect_timeout_s=1.0)).run()
    assert not res.completed and res.stage is Stage.CONNECT
    assert res.reason == "no telemetry from any vehicle of Silent within 1 s"


def test_end_actions_name_their_modes_and_attempts_are_checked() -> None:
    assert EndAction.HOLD.mode is Mode.HOLD and EndAction.RTL.mode is Mode.RTL
    assert plan().command_attempts == 10
    with pytest.raises(ClientError, match="command_attempts"):
        MissionPlan(plan().guidance, plan().tau0, command_attempts=0)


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


def _offboard_team(duration: float) -> tuple[InProcessLink, MissionClient, float]:
    link = InProcessLink(World(WorldConfig(n_vehicles=2)))
    c = MissionClient(link, plan(duration))
    for step in (c.connect, c.arm, c.takeoff, c.transition, c.start_offboard):
        step()
    return link, c, link.time_s  # both accepted OFFBOARD no later than this


@pytest.mark.parametrize("case", ["before the switch", "settling", "after OFFBOARD was seen",
                                  "past settling"])
def test_a_mode_is_judged_only_from_information_newer_than_the_switch(case: str) -> None:
    """PX4 SITL, seen: a HEARTBEAT sent before OFFBOARD was accepted (HOLD) is read after its ACK, and
    PX4 ACKs before its commander switches, so a HEARTBEAT sent just after the ACK may still say HOLD
    (measured: 0.2 s after). Neither says the vehicle left; a HOLD after a HEARTBEAT showed OFFBOARD,
    or later than MODE_SETTLE_S after the switch, does."""
    link, c, switched = _offboard_team(10.0)
    real = link.telemetry
    # (window of link time after the switch in which vehicle 1 reports HOLD, time it is heard at)
    hold_from, hold_to = {"before the switch": (0.0, 1.0), "settling": (0.0, 1.0),
                          "after OFFBOARD was seen": (1.5, 2.0), "past settling": (0.0, 3.0)}[case]

    def telemetry(i: int) -> Telemetry | None:
        t = real(i)
        if i != 1 or t is None or not switched + hold_from <= link.time_s <= switched + hold_to:
            return t
        heard = switched - 0.05 if case == "before the switch" else link.time_s
        return dataclasses.replace(t, mode=Mode.HOLD, mode_time_s=heard)

    link.telemetry = telemetry  # type: ignore[method-assign]
    c.guide()
    res = c.result(True)
    if case in ("after OFFBOARD was seen", "past settling"):
        assert res.members == (0,) and res.dropped[0][0] == 1
        assert any("vehicle 1 dropped: left OFFBOARD (mode HOLD)" in e for e in res.events)
        if case == "past settling":
            assert res.dropped[0][1] > switched + MODE_SETTLE_S
    else:
        assert res.members == (0, 1) and res.dropped == ()
