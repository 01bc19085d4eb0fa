"""``dngvf sim``: a lockstep world whose vehicles each sit behind a PX4-SITL-style MAVLink endpoint.

One loop, one thread: the world is stepped at the physics rate so that simulated time runs at real
time × ``speed``; between two steps every endpoint is polled without blocking (commands and setpoints
act before the next step) and sends the telemetry that is due. When the loop is ahead of its
schedule it waits in ``select`` on the endpoints' sockets, so a datagram is answered at once.
If the machine cannot keep up, simulated time falls behind (``ServerStats.max_lag_s``) and catches up
as fast as it can; nothing is skipped.
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from autopilot.validation import is_positive_number
from sim.endpoint import EndpointConfig, StreamRates, VehicleEndpoint
from sim.errors import SimError
from sim.world import World, WorldConfig

__all__ = ["ServerConfig", "ServerConfigError", "ServerStats", "SimServer"]


class ServerConfigError(SimError, ValueError):
    """A server configuration is out of range."""


@dataclass(frozen=True)
class ServerConfig:
    """The world, where the endpoints send and listen, how fast time runs."""

    world: WorldConfig = field(default_factory=WorldConfig)
    port: int = 14540  # vehicle i sends to remote_host:(port + i)
    local_port: int = 14580  # … from bind_host:(local_port + i)
    bind_host: str = "127.0.0.1"
    remote_host: str = "127.0.0.1"
    speed: float = 1.0  # simulated seconds per wall-clock second
    rates: StreamRates = field(default_factory=StreamRates)
    signing_key: bytes | None = None
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}),  # every vehicle's
                                        hash=False)

    def __post_init__(self) -> None:
        if not isinstance(self.world, WorldConfig):
            raise ServerConfigError("ServerConfig.world must be WorldConfig")
        n = len(self.world.resolved_placements())
        for name in ("port", "local_port"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v or v + n - 1 > 65535:
                raise ServerConfigError(f"ServerConfig.{name} must leave room for {n} ports "
                                        f"in [1, 65535], got {v!r}")
        lo, hi = sorted((self.port, self.local_port))
        if hi < lo + n:
            raise ServerConfigError(f"port {self.port} and local_port {self.local_port} ranges overlap "
                                    f"for {n} vehicles")
        s = self.speed
        if not is_positive_number(s) or s > 1000:
            raise ServerConfigError(f"ServerConfig.speed must be in (0, 1000], got {s!r}")
        self.endpoint_config(0)  # refuses bad start-up parameters here, before any socket is bound

    def endpoint_config(self, i: int) -> EndpointConfig:
        return EndpointConfig(system_id=i + 1, bind_host=self.bind_host, local_port=self.local_port + i,
                              remote_host=self.remote_host, remote_port=self.port + i, rates=self.rates,
                              signing_key=self.signing_key, params=self.params)


@dataclass(frozen=True)
class ServerStats:
    """How a run went: simulated and wall time, the worst lag behind schedule, what went in and out."""

    sim_time_s: float
    wall_time_s: float
    steps: int
    max_lag_s: float  # simulated seconds behind the real-time × speed schedule, worst
    datagrams: int
    sent: int
    dropped: int  # bad frames + rejected signatures + unknown ids + bad setpoints

    @property
    def achieved_speed(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


class SimServer:
    """A :class:`World` and one :class:`VehicleEndpoint` per vehicle (PX4 instance convention)."""

    def __init__(self, config: ServerConfig | None = None, *, world: World | None = None) -> None:
        self.config = cfg = config if config is not None else ServerConfig()
        if not isinstance(cfg, ServerConfig):
            raise TypeError(f"config must be ServerConfig, got {type(cfg).__name__}")
        self.world = world if world is not None else World(cfg.world)
        eps: list[VehicleEndpoint] = []
        try:
            for i in range(len(self.world)):
                eps.append(VehicleEndpoint(self.world, i, cfg.endpoint_config(i)))
        except OSError:
            for ep in eps:
                ep.close()
            raise
        self.endpoints = tuple(eps)
        self._max_lag = 0.0
        self._wall = 0.0
        self._closed = False

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            for ep in self.endpoints:
                ep.close()

    def __enter__(self) -> SimServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def poll(self) -> int:
        """Act on every waiting datagram of every endpoint (non-blocking)."""
        return sum(ep.poll() for ep in self.endpoints)

    def tick(self) -> None:
        for ep in self.endpoints:
            ep.tick()

    def run(self, duration_s: float | None = None, *, stop: Callable[[], bool] | None = None,
            max_wall_s: float | None = None) -> ServerStats:
        """Serve until ``duration_s`` of simulated time have passed, ``stop()`` is true, or ``max_wall_s``."""
        w = self.world
        dt = w.dt
        speed = self.config.speed
        socks = [ep.fileno() for ep in self.endpoints]
        t_end = math.inf if duration_s is None else w.time_s + duration_s
        sim0, wall0 = w.time_s, time.monotonic()
        by_fd = {ep.fileno(): ep for ep in self.endpoints}
        self.poll()
        self.tick()
        n_check = 0
        while w.time_s < t_end - 1e-9:
            now = time.monotonic()
            if max_wall_s is not None and now - wall0 >= max_wall_s:
                break
            n_check += 1
            if stop is not None and n_check % 25 == 0 and stop():
                break
            due = sim0 + (now - wall0) * speed  # simulated time the schedule asks for
            lead = w.time_s + dt - due
            if lead > 0:  # ahead: wait for the schedule, or for a datagram
                ready, _, _ = select.select(socks, [], [], lead / speed)
                for fd in ready:
                    by_fd[fd].poll()
                continue
            self._max_lag = max(self._max_lag, -lead)
            w.step()
            ready, _, _ = select.select(socks, [], [], 0)
            for fd in ready:
                by_fd[fd].poll()
            for ep in self.endpoints:
                ep.tick()
        self._wall += time.monotonic() - wall0
        return self.stats(sim_elapsed=w.time_s - sim0)

    def stats(self, sim_elapsed: float | None = None) -> ServerStats:
        st = [ep.stats for ep in self.endpoints]
        dropped = sum(s.bad_frames + s.rejected_signature + s.unknown_messages + s.bad_setpoints for s in st)
        return ServerStats(sim_time_s=self.world.time_s if sim_elapsed is None else sim_elapsed,
                           wall_time_s=self._wall, steps=self.world.steps, max_lag_s=self._max_lag,
                           datagrams=sum(s.datagrams for s in st), sent=sum(s.sent for s in st),
                           dropped=dropped)
