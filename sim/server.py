"""``dngvf sim``: a lockstep world whose vehicles each sit behind PX4-SITL-style MAVLink endpoints.

Each vehicle has PX4 SITL's two MAVLink links, each its own :class:`~sim.endpoint.VehicleEndpoint`
(its own socket, sequence numbers and rates): the offboard/API link (from ``local_port + i`` to
``port + i``) and, unless ``gcs=False``, the GCS link (from ``gcs_local_port + i`` to
``gcs_host:gcs_port``, the same port for every vehicle, as PX4 SITL sends every instance to
QGroundControl's 14550). The two links of one vehicle share a :class:`~sim.endpoint.VehicleLinks`.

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
from sim.endpoint import EndpointConfig, StreamRates, VehicleEndpoint, VehicleLinks
from sim.errors import SimError
from sim.world import World, WorldConfig

__all__ = ["ServerConfig", "ServerConfigError", "ServerStats", "SimServer"]


class ServerConfigError(SimError, ValueError):
    """A server configuration is out of range. ``field`` names the offending ServerConfig field,
    ``other`` the field it conflicts with (or None), ``detail`` what is wrong; the message is
    ``ServerConfig.<field>: <detail>``, and the command line names its own flags from the fields."""

    def __init__(self, field: str, detail: str, other: str | None = None) -> None:
        also = f" (ServerConfig.{other})" if other else ""
        super().__init__(f"ServerConfig.{field}: {detail}{also}")
        self.field = field
        self.other = other
        self.detail = detail


def _span(first: int, n: int) -> str:
    return f"{first}" if n == 1 else f"{first}..{first + n - 1}"


@dataclass(frozen=True)
class ServerConfig:
    """The world, where the endpoints send and listen, how fast time runs.

    Port ranges (n vehicles): API client ports ``port .. port+n-1``, API local ports ``local_port ..``,
    GCS local ports ``gcs_local_port ..``; the GCS port ``gcs_port`` is one for all. With the GCS link
    on, none of them may overlap: a GCS local port inside another range would be bound twice or take a
    client's port, and a GCS port inside one would mix GCS telemetry into an API link.
    """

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
    gcs: bool = True  # PX4 SITL's second link, on by default as in PX4
    gcs_port: int = 14550  # every vehicle's GCS link sends to gcs_host:gcs_port (QGroundControl's)
    gcs_local_port: int = 18570  # … from bind_host:(gcs_local_port + i)
    gcs_host: str = "127.0.0.1"
    gcs_rates: StreamRates = field(default_factory=StreamRates.px4_gcs)

    def __post_init__(self) -> None:
        if not isinstance(self.world, WorldConfig):
            raise ServerConfigError("world", f"must be WorldConfig, got {type(self.world).__name__}")
        n = len(self.world.resolved_placements())
        for name in ("port", "local_port", "gcs_local_port"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v or v + n - 1 > 65535:
                raise ServerConfigError(name, f"must be an int leaving room for {n} consecutive ports in "
                                              f"[1, 65535], got {v!r}")
        v = self.gcs_port
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 65535:
            raise ServerConfigError("gcs_port", f"must be a port in [1, 65535], got {v!r}")
        for name in ("bind_host", "remote_host", "gcs_host"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ServerConfigError(name, f"must be a host name or address, got {getattr(self, name)!r}")
        if not isinstance(self.gcs, bool):
            raise ServerConfigError("gcs", f"must be a bool, got {self.gcs!r}")
        for name in ("rates", "gcs_rates"):
            kind = type(getattr(self, name))
            if not issubclass(kind, StreamRates):
                raise ServerConfigError(name, f"must be StreamRates, got {kind.__name__}")
        lo, hi = sorted((self.port, self.local_port))
        if hi < lo + n:
            raise ServerConfigError("local_port", f"API local ports {_span(self.local_port, n)} overlap the "
                                                  f"API client ports {_span(self.port, n)}", "port")
        if self.gcs:
            self._check_gcs_ports(n)
        s = self.speed
        if not is_positive_number(s) or s > 1000:
            raise ServerConfigError("speed", f"must be in (0, 1000], got {s!r}")
        self.endpoint_config(0)  # refuses bad start-up parameters here, before any socket is bound

    def _check_gcs_ports(self, n: int) -> None:
        g = self.gcs_local_port
        api = [("port", "API client ports", self.port), ("local_port", "API local ports", self.local_port)]
        for name, what, first in api:
            if first < g + n and g < first + n:
                raise ServerConfigError("gcs_local_port", f"GCS local ports {_span(g, n)} overlap the {what} "
                                                          f"{_span(first, n)}", name)
        for name, what, first in [*api, ("gcs_local_port", "GCS local ports", g)]:
            if first <= self.gcs_port < first + n:
                raise ServerConfigError("gcs_port", f"GCS port {self.gcs_port} is one of the {what} "
                                                    f"{_span(first, n)}", name)

    def endpoint_config(self, i: int) -> EndpointConfig:
        """Vehicle ``i``'s API link (which also applies the start-up ``params``)."""
        return EndpointConfig(system_id=i + 1, bind_host=self.bind_host, local_port=self.local_port + i,
                              remote_host=self.remote_host, remote_port=self.port + i, rates=self.rates,
                              signing_key=self.signing_key, params=self.params)

    def gcs_endpoint_config(self, i: int) -> EndpointConfig:
        """Vehicle ``i``'s GCS link: the same system id and signing key (on MAVLink 2 link id 1), its own
        ports and rates."""
        return EndpointConfig.px4_gcs(i, port=self.gcs_port, local_base=self.gcs_local_port,
                                      bind_host=self.bind_host, remote_host=self.gcs_host,
                                      rates=self.gcs_rates, signing_key=self.signing_key)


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
    send_errors: int = 0  # sends that failed (e.g. nobody listening on the GCS port): counted, harmless

    @property
    def achieved_speed(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


class SimServer:
    """A :class:`World` and, per vehicle, one :class:`VehicleEndpoint` per MAVLink link (PX4 instance
    convention): ``endpoints`` (the API links, vehicle i at index i) and ``gcs_endpoints`` (the GCS
    links, empty with ``gcs=False``); ``all_endpoints`` is both."""

    def __init__(self, config: ServerConfig | None = None, *, world: World | None = None) -> None:
        self.config = cfg = config if config is not None else ServerConfig()
        if not isinstance(cfg, ServerConfig):
            raise TypeError(f"config must be ServerConfig, got {type(cfg).__name__}")
        self.world = world if world is not None else World(cfg.world)
        api: list[VehicleEndpoint] = []
        gcs: list[VehicleEndpoint] = []
        try:
            for i in range(len(self.world)):
                links = VehicleLinks(i)
                api.append(VehicleEndpoint(self.world, i, cfg.endpoint_config(i), links=links))
                if cfg.gcs:
                    gcs.append(VehicleEndpoint(self.world, i, cfg.gcs_endpoint_config(i), links=links))
        except OSError:
            for ep in api + gcs:
                ep.close()
            raise
        self.endpoints = tuple(api)
        self.gcs_endpoints = tuple(gcs)
        self.all_endpoints = self.endpoints + self.gcs_endpoints
        self._max_lag = 0.0
        self._wall = 0.0
        self._closed = False

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            for ep in self.all_endpoints:
                ep.close()

    def __enter__(self) -> SimServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def poll(self) -> int:
        """Act on every waiting datagram of every endpoint (non-blocking)."""
        return sum(ep.poll() for ep in self.all_endpoints)

    def tick(self) -> None:
        for ep in self.all_endpoints:
            ep.tick()

    def run(self, duration_s: float | None = None, *, stop: Callable[[], bool] | None = None,
            max_wall_s: float | None = None) -> ServerStats:
        """Serve until ``duration_s`` of simulated time have passed, ``stop()`` is true, or ``max_wall_s``."""
        w = self.world
        dt = w.dt
        speed = self.config.speed
        eps = self.all_endpoints
        socks = [ep.fileno() for ep in eps]
        t_end = math.inf if duration_s is None else w.time_s + duration_s
        sim0, wall0 = w.time_s, time.monotonic()
        by_fd = {ep.fileno(): ep for ep in eps}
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
            for ep in eps:
                ep.tick()
        self._wall += time.monotonic() - wall0
        return self.stats(sim_elapsed=w.time_s - sim0)

    def stats(self, sim_elapsed: float | None = None) -> ServerStats:
        st = [ep.stats for ep in self.all_endpoints]
        dropped = sum(s.bad_frames + s.rejected_signature + s.unknown_messages + s.bad_setpoints for s in st)
        return ServerStats(sim_time_s=self.world.time_s if sim_elapsed is None else sim_elapsed,
                           wall_time_s=self._wall, steps=self.world.steps, max_lag_s=self._max_lag,
                           datagrams=sum(s.datagrams for s in st), sent=sum(s.sent for s in st),
                           dropped=dropped, send_errors=sum(s.send_errors for s in st))
