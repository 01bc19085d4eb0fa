"""A :class:`~missions.link.base.Link` to a :class:`sim.world.World` in lockstep: ``advance(dt)`` steps it.

The only module of the missions' flight path that touches :mod:`sim`, and only when a link is built
(``sim`` is imported for type checking alone), so ``import missions.link`` does not load JSBSim.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from autopilot.modes import Mode
from autopilot.params import px4_values
from missions.link.base import Link, LinkAck, LinkError, Quat, Telemetry

if TYPE_CHECKING:
    from sim.vehicle import CommandAck
    from sim.world import World

__all__ = ["InProcessLink"]


class InProcessLink(Link):
    """A :class:`World` in lockstep. ``cut(i)`` simulates a lost radio (telemetry and uplink stop)."""

    def __init__(self, world: World, *, stream_hz: float = 20.0, stale_after_s: float = 1.0) -> None:
        from sim.world import World  # lazily: importing the link must not load JSBSim

        if not isinstance(world, World):
            raise LinkError(f"world must be a sim.world.World, got {type(world).__name__}")
        super().__init__(len(world), stream_hz=stream_hz, stale_after_s=stale_after_s)
        self.world = world
        self._tel: list[Telemetry | None] = [None] * self.n
        self._cut: set[int] = set()
        self._refresh()

    @property
    def time_s(self) -> float:
        return self.world.time_s

    def describe(self) -> str:
        return "the in-process world"

    def cut(self, i: int, cut: bool = True) -> None:
        """Cut (or restore) vehicle ``i``'s link: no telemetry, no commands, no setpoints."""
        (self._cut.add if cut else self._cut.discard)(self._check(i))

    def _refresh(self) -> None:
        w = self.world
        for i in range(self.n):
            if i in self._cut:
                continue
            s = w.state(i)
            self._tel[i] = Telemetry(s.time_s, s.position_ned_m, s.velocity_ned_m_s, s.euler_rad,
                                     s.airspeed_m_s, s.lat_deg, s.lon_deg, s.alt_msl_m, s.vtol_state,
                                     s.landed_state, s.mode, s.armed,
                                     wind_ned_m_s=w.vehicle(i).wind_estimate_ned)  # None without one

    def _step(self, dt: float) -> None:
        w = self.world
        end = w.time_s + dt
        while w.time_s < end - 1e-9:
            nxt = min([end, *(t for t, sp in zip(self._sp_next, self._sp, strict=True) if sp is not None)])
            w.run_until(max(nxt, w.time_s + w.dt * 0.5))
            self._stream(w.time_s)
        self._refresh()

    def telemetry(self, i: int) -> Telemetry | None:
        return self._tel[self._check(i)]

    def _read_params(self, i: int, names: tuple[str, ...]) -> dict[str, float]:
        if i in self._cut:
            return {}
        return px4_values(self.world.vehicle(i).params, names)  # the firmware's own set, as PX4 answers

    def _acked(self, name: str, command: Callable[..., CommandAck], i: int, *args: object) -> LinkAck:
        """The world's answer to ``command(i, *args)`` as a :class:`LinkAck`; none while the link is cut."""
        if i in self._cut:
            return LinkAck(name, None, "link cut")
        ack = command(i, *args)
        return LinkAck(name, ack.result, ack.reason)

    def _arm(self, i: int) -> LinkAck:
        return self._acked("arm", self.world.arm, i)

    def _disarm(self, i: int, force: bool) -> LinkAck:
        return self._acked("disarm", self.world.disarm, i, force)

    def _takeoff(self, i: int, altitude_m: float) -> LinkAck:
        return self._acked("takeoff", self.world.takeoff, i, altitude_m)

    def _transition(self, i: int, to_fw: bool) -> LinkAck:
        return self._acked("transition", self.world.transition, i, bool(to_fw))

    def _set_mode(self, i: int, mode: Mode) -> LinkAck:
        return self._acked(f"set_mode({getattr(mode, 'name', mode)})", self.world.set_mode, i, mode)

    def _send_attitude(self, i: int, q: Quat, thrust: float) -> None:
        if i in self._cut:
            return
        try:
            self.world.set_attitude_target(i, q, thrust)
        except ValueError:
            pass  # refused by the firmware (as PX4 drops a bad setpoint): the last good one stands
