"""``dngvf sim``: serve N simulated VTOLs, each behind a PX4-SITL-style MAVLink 2 UDP endpoint."""

from __future__ import annotations

import argparse
import signal
import sys
from dataclasses import fields

from sim.endpoint import StreamRates
from sim.server import ServerConfig, SimServer
from sim.world import WorldConfig


def _wind(text: str) -> tuple[float, float, float]:
    try:
        parts = tuple(float(x) for x in text.replace(" ", "").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--wind must be NORTH,EAST,DOWN in m/s, got {text!r}") from None
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"--wind must be NORTH,EAST,DOWN in m/s, got {text!r}")
    return parts  # type: ignore[return-value]


def _key(text: str) -> bytes:
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise argparse.ArgumentTypeError("--signing-key must be 64 hex digits (32 bytes)") from None
    if len(key) != 32:
        raise argparse.ArgumentTypeError("--signing-key must be 64 hex digits (32 bytes)")
    return key


def _rate(text: str) -> tuple[str, float]:
    names = [f.name for f in fields(StreamRates)]
    name, _, hz = text.partition("=")
    name = name.strip().lower()
    if name not in names:
        raise argparse.ArgumentTypeError(f"--rate NAME=HZ: unknown stream {name!r}; "
                                         f"one of {', '.join(names)}")
    try:
        return name, float(hz)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--rate NAME=HZ: {hz!r} is not a number") from None


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("sim", help="serve simulated VTOLs over MAVLink (PX4 SITL conventions)",
                       description="Serve N simulated VTOL quadplanes; vehicle i has system id i+1 and "
                                   "sends from BIND:(LOCAL_PORT+i) to REMOTE:(PORT+i), answering whoever "
                                   "talks to it.")
    p.add_argument("--vehicles", type=int, default=1, help="number of vehicles (default 1)")
    p.add_argument("--port", type=int, default=14540, help="client port of vehicle 0 (default 14540)")
    p.add_argument("--local-port", type=int, default=14580, help="local port of vehicle 0 (default 14580)")
    p.add_argument("--bind", default="127.0.0.1", help="address the endpoints bind (default 127.0.0.1)")
    p.add_argument("--remote", default="127.0.0.1", help="address telemetry goes to before anyone talks")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per real second (default 1)")
    p.add_argument("--seed", type=int, default=0, help="world seed (turbulence)")
    p.add_argument("--wind", type=_wind, default=(0.0, 0.0, 0.0), metavar="N,E,D",
                   help="steady wind (air-mass velocity, NED, m/s), e.g. 3,0,0")
    p.add_argument("--spacing", type=float, default=10.0, help="vehicles start this far apart along east (m)")
    p.add_argument("--rate", type=_rate, action="append", default=[], metavar="NAME=HZ",
                   help="telemetry rate override (simulated Hz), e.g. attitude=50; repeatable")
    p.add_argument("--signing-key", type=_key, default=None, metavar="HEX",
                   help="MAVLink 2 signing key (64 hex digits); unsigned packets are then rejected")
    p.add_argument("--duration", type=float, default=None, help="stop after this much simulated time (s)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    rates = StreamRates(**dict(args.rate))  # unnamed streams keep their defaults
    cfg = ServerConfig(world=WorldConfig(n_vehicles=args.vehicles, spacing_m=args.spacing, seed=args.seed,
                                         wind_ned_m_s=args.wind),
                       port=args.port, local_port=args.local_port, bind_host=args.bind,
                       remote_host=args.remote, speed=args.speed, rates=rates, signing_key=args.signing_key)
    stopping = []

    def _stop(signum: int, frame: object) -> None:
        stopping.append(signum)

    old = signal.signal(signal.SIGTERM, _stop)
    try:
        with SimServer(cfg) as server:
            n = args.vehicles
            print(f"dngvf sim: {n} vehicle(s), system ids 1..{n}, {args.bind}:{args.local_port}.."
                  f"{args.local_port + n - 1} -> {args.remote}:{args.port}..{args.port + n - 1}, "
                  f"speed {args.speed:g}x; ready", flush=True)
            try:
                st = server.run(args.duration, stop=lambda: bool(stopping))
            except KeyboardInterrupt:
                st = server.stats()
            print(f"dngvf sim: stopped at t={server.world.time_s:.2f} s (speed {st.achieved_speed:.2f}x, "
                  f"max lag {st.max_lag_s:.3f} s, {st.datagrams} datagrams in, {st.sent} messages out, "
                  f"{st.dropped} dropped)", file=sys.stderr, flush=True)
    finally:
        signal.signal(signal.SIGTERM, old)
    return 0
