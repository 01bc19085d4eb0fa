"""``dngvf sim``: serve N simulated VTOLs, each behind a PX4-SITL-style MAVLink 2 UDP endpoint."""

from __future__ import annotations

import argparse
import math
import signal
import socket
import sys
from dataclasses import fields
from typing import Any, NoReturn

from missions.cli.options import int_in, positive_float, wind_ned
from missions.errors import CommandLineError
from sim.endpoint import EndpointConfigError, StreamRates
from sim.server import ServerConfig, ServerConfigError, SimServer
from sim.world import MAX_WIND_M_S, WorldConfig

# the flag of each ServerConfig field the flags set (a ServerConfigError names the field)
_FLAG = {"port": "--port", "local_port": "--local-port", "bind_host": "--bind", "remote_host": "--remote",
         "speed": "--speed", "rates": "--rate", "gcs": "--no-gcs", "gcs_port": "--gcs-port",
         "gcs_local_port": "--gcs-local-port", "gcs_host": "--gcs-host"}


def _host(text: str) -> str:
    try:
        socket.getaddrinfo(text, None, socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError):
        raise argparse.ArgumentTypeError(f"must be an IPv4 address or host name, got {text!r}") from None
    return text


def _key(text: str) -> bytes:
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise argparse.ArgumentTypeError("must be 64 hex digits (32 bytes)") from None
    if len(key) != 32:
        raise argparse.ArgumentTypeError("must be 64 hex digits (32 bytes)")
    return key


def _param(text: str) -> tuple[str, float]:
    name, eq, value = text.partition("=")
    try:
        v = float(value)
    except ValueError:
        v = math.nan
    if not eq or not name.strip() or not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be NAME=VALUE with a finite VALUE, got {text!r}")
    return name.strip().upper(), v


def _rate(text: str) -> tuple[str, float]:
    names = [f.name for f in fields(StreamRates)]
    name, _, hz = text.partition("=")
    name = name.strip().lower()
    if name not in names:
        raise argparse.ArgumentTypeError(f"NAME=HZ: unknown stream {name!r}; "
                                         f"one of {', '.join(names)}")
    try:
        v = float(hz)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and 0.0 <= v <= 1000.0):
        raise argparse.ArgumentTypeError(f"NAME=HZ: HZ must be a number in [0, 1000], got {hz!r}")
    return name, v


class _OneLineParser(argparse.ArgumentParser):
    """Bad flags end with one line naming the flag (and the help to read), not the usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def parse_known_args(self, *args: Any, **kwargs: Any) -> tuple[Any, list[str]]:
        # (args, namespace) passed on as given: the overloads of ArgumentParser.parse_known_args
        ns, extra = super().parse_known_args(*args, **kwargs)
        if extra:
            self.error(f"unrecognized arguments: {' '.join(extra)}")
        return ns, extra


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="serve simulated VTOLs over MAVLink (PX4 SITL conventions)",
                       description="Serve N simulated VTOL quadplanes; vehicle i has system id i+1 and "
                                   "sends from BIND:(LOCAL_PORT+i) to REMOTE:(PORT+i) (the API link) and, "
                                   "as PX4 SITL, from BIND:(GCS_LOCAL_PORT+i) to GCS_HOST:GCS_PORT (the "
                                   "GCS link, the same port for every vehicle), answering whoever talks "
                                   "to it on either.")
    p.__class__ = _OneLineParser  # this subcommand's parser only (add_parser builds the parent's class)
    p.add_argument("--vehicles", type=int_in(1, 255), default=1,
                   help="number of vehicles, 1..255 (system ids 1..N; default 1)")
    p.add_argument("--port", type=int_in(1, 65535), default=14540,
                   help="client port of vehicle 0 (default 14540)")
    p.add_argument("--local-port", type=int_in(1, 65535), default=14580,
                   help="local port of vehicle 0 (default 14580)")
    p.add_argument("--bind", type=_host, default="127.0.0.1",
                   help="address the endpoints bind (default 127.0.0.1)")
    p.add_argument("--remote", type=_host, default="127.0.0.1",
                   help="address telemetry goes to before anyone talks (default 127.0.0.1)")
    p.add_argument("--gcs-port", type=int_in(1, 65535), default=14550,
                   help="GCS link: the port every vehicle sends to (default 14550, QGroundControl's)")
    p.add_argument("--gcs-host", type=_host, default="127.0.0.1",
                   help="GCS link: the address it sends to before anyone talks (default 127.0.0.1)")
    p.add_argument("--gcs-local-port", type=int_in(1, 65535), default=18570,
                   help="GCS link: local port of vehicle 0, vehicle i on +i (default 18570)")
    p.add_argument("--no-gcs", dest="gcs", action="store_false",
                   help="no GCS link (by default each vehicle has one, as PX4 SITL)")
    p.add_argument("--speed", type=positive_float(1000.0), default=1.0,
                   help="simulated seconds per real second, in (0, 1000] (default 1)")
    p.add_argument("--seed", type=int_in(0, 2**32 - 1), default=0,
                   help="world seed (turbulence), 0..2^32-1 (default 0)")
    p.add_argument("--wind", type=wind_ned, default=(0.0, 0.0, 0.0), metavar="N,E,D",
                   help=f"steady wind (air-mass velocity, NED, m/s, |each| <= {MAX_WIND_M_S:g}), e.g. 3,0,0")
    p.add_argument("--spacing", type=positive_float(), default=10.0,
                   help="vehicles start this far apart along east (m, default 10)")
    p.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="set a PX4 parameter of every vehicle at start-up, e.g. COM_OF_LOSS_T=4; repeatable")
    p.add_argument("--rate", type=_rate, action="append", default=[], metavar="NAME=HZ",
                   help="telemetry rate override (simulated Hz), e.g. attitude=50; repeatable")
    p.add_argument("--signing-key", type=_key, default=None, metavar="HEX",
                   help="MAVLink 2 signing key (64 hex digits); unsigned packets are then rejected")
    p.add_argument("--duration", type=positive_float(), default=None,
                   help="stop after this much simulated time (s; default: until interrupted)")
    p.set_defaults(func=run)


def _config(args: argparse.Namespace) -> ServerConfig:
    """The server configuration of the flags; ServerConfig's own checks (port ranges and their
    overlaps) are reported with the flags they come from."""
    rates = StreamRates(**dict(args.rate))  # unnamed streams keep their defaults
    try:
        world = WorldConfig(n_vehicles=args.vehicles, spacing_m=args.spacing, seed=args.seed,
                            wind_ned_m_s=args.wind)
        return ServerConfig(world=world, port=args.port, local_port=args.local_port, bind_host=args.bind,
                            remote_host=args.remote, speed=args.speed, rates=rates,
                            signing_key=args.signing_key, params=dict(args.param), gcs=args.gcs,
                            gcs_port=args.gcs_port, gcs_local_port=args.gcs_local_port,
                            gcs_host=args.gcs_host)
    except ServerConfigError as exc:
        flags = _FLAG.get(exc.field, exc.field)
        if exc.other is not None:
            flags += f" and {_FLAG.get(exc.other, exc.other)}"
        raise CommandLineError(f"{flags}: {exc.detail}") from None
    except EndpointConfigError as exc:  # the only endpoint settings not checked by the parser: --param's
        raise CommandLineError(f"--param: {exc}") from None


def run(args: argparse.Namespace) -> int:
    n = args.vehicles
    cfg = _config(args)
    stopping = []

    def _stop(signum: int, frame: object) -> None:
        stopping.append(signum)

    old = signal.signal(signal.SIGTERM, _stop)
    try:
        with SimServer(cfg) as server:
            gcs = (f", GCS link {args.bind}:{args.gcs_local_port}..{args.gcs_local_port + n - 1} -> "
                   f"{args.gcs_host}:{args.gcs_port}" if args.gcs else ", no GCS link")
            print(f"dngvf sim: {n} vehicle(s), system ids 1..{n}, {args.bind}:{args.local_port}.."
                  f"{args.local_port + n - 1} -> {args.remote}:{args.port}..{args.port + n - 1}{gcs}, "
                  f"speed {args.speed:g}x; ready", flush=True)
            try:
                st = server.run(args.duration, stop=lambda: bool(stopping))
            except KeyboardInterrupt:
                st = server.stats()
            print(f"dngvf sim: stopped at t={server.world.time_s:.2f} s (speed {st.achieved_speed:.2f}x, "
                  f"max lag {st.max_lag_s:.3f} s, {st.datagrams} datagrams in, {st.sent} messages out, "
                  f"{st.dropped} dropped, {st.send_errors} send errors)", file=sys.stderr, flush=True)
    finally:
        signal.signal(signal.SIGTERM, old)
    return 0
