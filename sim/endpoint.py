"""One MAVLink 2 UDP endpoint per simulated vehicle and link, with PX4 SITL's conventions.

A :class:`VehicleEndpoint` makes vehicle ``i`` of a :class:`~sim.world.World` look like PX4 SITL
instance ``i`` on one of its MAVLink links: system id ``i + 1``, component 1, sending from a local
port to a remote one and answering whoever last sent it a valid packet. The offboard/API link
(:meth:`EndpointConfig.px4_instance`) sends from 14580 + i to ``127.0.0.1:(14540 + i)``; the GCS link
(:meth:`EndpointConfig.px4_gcs`) from 18570 + i to ``127.0.0.1:14550`` (every instance to the same
port, told apart by system id), at PX4 SITL's GCS-link rates (:meth:`StreamRates.px4_gcs`). Both
links of a vehicle are the same class and answer alike; what PX4 keeps per vehicle rather than per
link (a VTOL take-off in progress, the attitude setpoint held, home) they share through one
:class:`VehicleLinks`, which also sends a STATUSTEXT on every link, as PX4's ``mavlink_log`` does.

It never blocks and never steps the world: the server (:mod:`sim.server`) steps the world and, between
steps, calls :meth:`VehicleEndpoint.poll` (read and act on every waiting datagram) and
:meth:`VehicleEndpoint.tick` (send the telemetry streams that are due, at rates in simulated time).

What a client sees (PX4's encodings): HEARTBEAT (autopilot PX4, type standard VTOL, custom_mode =
main << 16 | sub << 24), SYS_STATUS with the pre-arm-check bit, ATTITUDE, ATTITUDE_QUATERNION,
LOCAL_POSITION_NED (about this vehicle's own home, as each PX4 instance has its own local origin),
GLOBAL_POSITION_INT, HOME_POSITION, EXTENDED_SYS_STATE, VFR_HUD, ALTITUDE, GPS_RAW_INT, TIMESYNC,
ATTITUDE_TARGET (the setpoint held), WIND_COV (the vehicle's own wind estimate, while it has one:
:mod:`sim.vehicle.estimator`), AUTOPILOT_VERSION on request, PING replies, COMMAND_ACK to every
command addressed to it (with PX4's "Arming denied: …" STATUSTEXT when an arm is refused), the
parameter protocol for the PX4-named parameters the stack uses (the airframe's read from the
vehicle's own parameter set), and optional MAVLink 2 signing (:mod:`autopilot.signing`: the signature
is checked before a stream's timestamp is, so a forged frame cannot lock the genuine peer out).
Garbage never raises: it is dropped and counted in :class:`EndpointStats`; so are send errors (nobody
listening on a port).
"""

from __future__ import annotations

import errno
import math
import socket
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType
from typing import Any, Literal

from pymavlink.dialects.v20 import common as mavlink

from autopilot import px4_values
from autopilot.modes import MAV_TYPE_VTOL_STANDARD, Mode, Px4Mode, Result, VtolState, px4_mode_of, sim_mode_of
from autopilot.signing import Rejection
from autopilot.validation import is_finite_number
from autopilot.wire import MavlinkPeer, SignatureRejected, clamp_i16, clamp_i32, deg_e7, param_value
from sim.errors import SimError
from sim.vehicle import FailsafeAction, VehicleState
from sim.world import World

__all__ = [
    "MAX_DATAGRAMS_PER_POLL",
    "STREAMS",
    "STREAM_BY_ID",
    "EndpointClosedError",
    "EndpointConfig",
    "EndpointConfigError",
    "EndpointStats",
    "ParamSpec",
    "Stream",
    "StreamRates",
    "VehicleEndpoint",
    "VehicleLinks",
]

FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: force
# SYS_STATUS sensors: present, enabled and always healthy. The firmware flies the true state, so its
# estimate (attitude: AHRS; position: GPS) is ready from the first step; PX4 reports AHRS healthy
# once its estimator is, which here is always.
_SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | mavlink.MAV_SYS_STATUS_SENSOR_GPS
            | mavlink.MAV_SYS_STATUS_AHRS)
# The pre-arm check: healthy only while an arm would be accepted (MAVSDK's is_armable reads the health
# bit, as PX4 sets it); also present and enabled, which QGroundControl needs before it reads the health
# bit (PX4 leaves those two clear and tells QGC through its events protocol, which we do not have)
_PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK
_STATUSTEXT_LEN = 50  # STATUSTEXT.text: char[50]
_AUTO_MODE_FLAGS = (mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                    | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED)
MAX_DATAGRAMS_PER_POLL = 512  # bounds one poll's work under a flood
_MAX_DATAGRAM_BYTES = 1400  # telemetry due at one tick shares datagrams up to this size (fits an MTU)


class EndpointConfigError(SimError, ValueError):
    """An endpoint configuration is out of range."""


class EndpointClosedError(RuntimeError):
    """A closed endpoint was polled (its socket is gone): a bug of the caller, not a bad input."""


@dataclass(frozen=True)
class StreamRates:
    """Telemetry rates (Hz, simulated time; 0 = off), defaults near PX4 SITL's API link."""

    heartbeat: float = 1.0
    sys_status: float = 5.0
    attitude: float = 100.0
    attitude_quaternion: float = 50.0
    local_position_ned: float = 30.0
    global_position_int: float = 50.0
    home_position: float = 0.5
    extended_sys_state: float = 5.0
    vfr_hud: float = 10.0
    altitude: float = 10.0
    gps_raw_int: float = 8.0
    timesync: float = 10.0
    attitude_target: float = 10.0
    wind_cov: float = 10.0  # while the vehicle has a wind estimate (PX4: while EKF2 estimates the wind)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not is_finite_number(v) or not 0 <= v <= 1000:
                raise EndpointConfigError(f"StreamRates.{f.name} must be a number in [0, 1000] Hz, got {v!r}")

    @classmethod
    def px4_gcs(cls) -> StreamRates:
        """PX4 SITL's GCS link: MAVLink "normal" mode with the 50 Hz overrides of PX4's SITL start-up
        script (``px4-rc.mavlink``: ``mavlink stream -r 50`` for positions, attitudes and the
        attitude target), as measured on the PX4 SITL peer at real time (docs/mavlink.md); TIMESYNC
        is not sent on that link. WIND_COV at the normal mode's 0.5 Hz (PX4's stream table; the peer,
        on the ground, sends none to measure)."""
        return cls(heartbeat=1.0, sys_status=1.0, attitude=50.0, attitude_quaternion=50.0,
                   local_position_ned=50.0, global_position_int=50.0, home_position=0.5,
                   extended_sys_state=1.0, vfr_hud=4.0, altitude=1.0, gps_raw_int=5.0, timesync=0.0,
                   attitude_target=50.0, wind_cov=0.5)

    def scaled(self, factor: float) -> StreamRates:
        """Every rate times ``factor`` (capped at 1000 Hz); the heartbeat stays at least 1 Hz."""
        kw = {f.name: min(1000.0, getattr(self, f.name) * factor) for f in fields(self)}
        kw["heartbeat"] = max(kw["heartbeat"], min(1.0, self.heartbeat))
        return StreamRates(**kw)


@dataclass(frozen=True)
class ParamSpec:
    """One PX4-named parameter the endpoint serves: its MAVLink type and, if writable, its range.

    Its value is read, when asked for, from the parameter set the vehicle flies with at that moment
    (:class:`~sim.vehicle.VehicleParams`, whose airframe sets are ``autopilot.AirframeParams``'):
    the field named after it in lower case, as :func:`autopilot.px4_values` finds it (where sets
    repeat a field, the first in field order: TECS's airspeeds before the attitude loop's), the
    mapping the flight client applies the values it reads with. So no number is copied here.
    MAV_SYS_ID is the endpoint's system id, COM_OBL_RC_ACT the failsafe action in PX4's numbering.
    Only fields of ``VehicleParams`` itself are writable (the airframe's sets are what the aircraft
    was measured with).
    """

    name: str
    lo: float = -math.inf  # range of a writable parameter (PARAM_SET and start-up values)
    hi: float = math.inf
    is_int: bool = False
    writable: bool = False


def _param_table() -> tuple[ParamSpec, ...]:
    return (
        # the firmware's own (VehicleParams' fields): writable, within PX4's ranges
        ParamSpec("MIS_TAKEOFF_ALT", 0.1, 1000.0, writable=True),
        ParamSpec("COM_OF_LOSS_T", 0.05, 60.0, writable=True),
        ParamSpec("COM_OBL_RC_ACT", 3, 5, is_int=True, writable=True),
        ParamSpec("COM_DISARM_LAND", 0.1, 20.0, writable=True),
        ParamSpec("NAV_LOITER_RAD", 25.0, 1000.0, writable=True),
        ParamSpec("RTL_RETURN_ALT", 0.5, 1000.0, writable=True),
        ParamSpec("MPC_LAND_SPEED", 0.2, 3.0, writable=True),
        # the airframe's (TECS's airspeeds, trims and limits, the roll law's limits) and the VTOL's:
        # read-only; every one the flight client reads at connect (missions.client.VEHICLE_PARAMS)
        ParamSpec("FW_AIRSPD_TRIM"),
        ParamSpec("FW_AIRSPD_MIN"),
        ParamSpec("FW_AIRSPD_MAX"),
        ParamSpec("FW_AIRSPD_STALL"),
        ParamSpec("FW_THR_TRIM"),
        ParamSpec("FW_THR_MIN"),
        ParamSpec("FW_THR_MAX"),
        ParamSpec("FW_R_LIM"),
        ParamSpec("FW_PN_R_SLEW_MAX"),
        ParamSpec("FW_P_LIM_MIN"),
        ParamSpec("FW_P_LIM_MAX"),
        ParamSpec("FW_T_CLMB_MAX"),
        ParamSpec("FW_T_SINK_MIN"),
        ParamSpec("FW_T_SINK_MAX"),
        ParamSpec("FW_T_CLMB_R_SP"),
        ParamSpec("FW_T_SINK_R_SP"),
        ParamSpec("FW_T_RLL2THR"),
        ParamSpec("FW_T_VERT_ACC"),
        ParamSpec("VT_ARSP_TRANS"),
        # how the firmware hovers in wind (docs/sim.md, "Multicopter flight in wind"): read-only
        ParamSpec("WV_EN", is_int=True),
        ParamSpec("WV_GAIN"),
        ParamSpec("WV_ROLL_MIN"),
        ParamSpec("WV_YRATE_MAX"),
        ParamSpec("VT_ELEV_MC_LOCK", is_int=True),
        ParamSpec("MPC_THR_XY_MARG"),
        ParamSpec("MAV_SYS_ID", is_int=True),
    )


# COM_OBL_RC_ACT as PX4 numbers it (0 position, 1 altitude, 2 manual, 3 RTL, 4 land, 5 hold): the
# simulated firmware has the last three
_OBL_TO_PX4 = {"RTL": 3, "LAND": 4, "HOLD": 5}


@dataclass
class EndpointStats:
    """Counters of one endpoint (what came in, what was dropped and why, what went out)."""

    datagrams: int = 0
    messages: int = 0
    bad_frames: int = 0  # bad prefix/CRC/length, truncated or unparsable
    rejected_signature: int = 0  # refused by signing, with a key configured: the sum of the next four
    rejected_unsigned: int = 0  # not signed
    rejected_bad_signature: int = 0  # signature wrong (another key, garbage, altered)
    rejected_replay: int = 0  # timestamp not newer than its stream's last accepted one
    rejected_stale_stream: int = 0  # a new stream's timestamp more than a minute behind ours
    unknown_messages: int = 0  # message ids outside the dialect
    other_system: int = 0  # addressed to another system or component
    ignored: int = 0  # valid messages the endpoint has no use for
    bad_setpoints: int = 0  # NaN, non-unit quaternion, unsupported frame or mask
    commands: int = 0
    commands_unsupported: int = 0
    commands_denied: int = 0
    setpoints: int = 0
    sent: int = 0
    send_errors: int = 0
    handler_errors: int = 0  # anything unexpected while acting on a message (never raised)

    def snapshot(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# the EndpointStats field that counts each reason signing refuses a frame for
_REJECTION_COUNTER = MappingProxyType({
    Rejection.UNSIGNED: "rejected_unsigned", Rejection.BAD_SIGNATURE: "rejected_bad_signature",
    Rejection.REPLAY: "rejected_replay", Rejection.STALE_STREAM: "rejected_stale_stream"})


LinkKind = Literal["api", "gcs"]
_LINKS: tuple[LinkKind, ...] = ("api", "gcs")


@dataclass(frozen=True)
class EndpointConfig:
    """Where an endpoint listens and sends, what it streams, and its signing key (32 bytes or None).

    ``link`` names the link ("api": PX4's offboard/API link, "gcs": its GCS link) in messages and
    counters only: both kinds answer alike, their ports and rates are what tell them apart.
    """

    system_id: int = 1
    component_id: int = 1
    bind_host: str = "127.0.0.1"
    local_port: int = 14580
    remote_host: str = "127.0.0.1"
    remote_port: int = 14540
    rates: StreamRates = field(default_factory=StreamRates)
    signing_key: bytes | None = None
    link_id: int = 0
    # PX4-named parameters set at start-up (as PX4's startup scripts run ``param set``), e.g.
    # {"COM_OF_LOSS_T": 4.0}; each must be a writable parameter of the table, within its range
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}), hash=False)
    link: LinkKind = "api"

    def __post_init__(self) -> None:
        if self.link not in _LINKS:
            raise EndpointConfigError(f"EndpointConfig.link must be one of {', '.join(_LINKS)}, "
                                      f"got {self.link!r}")
        for n in ("system_id", "component_id"):
            v = getattr(self, n)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 255:
                raise EndpointConfigError(f"EndpointConfig.{n} must be an int in [1, 255], got {v!r}")
        for n in ("local_port", "remote_port"):
            v = getattr(self, n)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 65535:
                raise EndpointConfigError(f"EndpointConfig.{n} must be a port in [0, 65535], got {v!r}")
        if not isinstance(self.rates, StreamRates):
            raise EndpointConfigError("EndpointConfig.rates must be StreamRates")
        k = self.signing_key
        if k is not None and (not isinstance(k, bytes) or len(k) != 32):
            raise EndpointConfigError("EndpointConfig.signing_key must be 32 bytes or None")
        if not isinstance(self.params, Mapping):
            raise EndpointConfigError(f"EndpointConfig.params must be a mapping, got {self.params!r}")
        table = {p.name: p for p in _param_table()}
        for name, value in self.params.items():
            spec = table.get(name) if isinstance(name, str) else None
            if spec is None or not spec.writable:
                writable = ", ".join(p.name for p in table.values() if p.writable)
                raise EndpointConfigError(f"EndpointConfig.params: {name!r} is not a writable parameter "
                                          f"(one of {writable})")
            if not is_finite_number(value) or not spec.lo <= value <= spec.hi or (
                    spec.is_int and value != int(value)):
                kind = "an integer" if spec.is_int else "a number"
                raise EndpointConfigError(f"EndpointConfig.params: {name} must be {kind} in "
                                          f"[{spec.lo:g}, {spec.hi:g}], got {value!r}")

    @classmethod
    def px4_instance(cls, i: int, *, port: int = 14540, local_base: int = 14580,
                     **kw: Any) -> EndpointConfig:
        """PX4 SITL instance ``i``: system id i + 1, from local_base + i to port + i."""
        return cls(system_id=i + 1, local_port=local_base + i, remote_port=port + i, **kw)

    @classmethod
    def px4_gcs(cls, i: int, *, port: int = 14550, local_base: int = 18570, **kw: Any) -> EndpointConfig:
        """PX4 SITL instance ``i``'s GCS link: system id i + 1, from local_base + i to ``port`` (the same
        for every instance: QGroundControl's 14550), at PX4's GCS-link rates, MAVLink 2 link id 1."""
        kw.setdefault("rates", StreamRates.px4_gcs())
        kw.setdefault("link_id", 1)
        return cls(system_id=i + 1, local_port=local_base + i, remote_port=port, link="gcs", **kw)


def _finite(*xs: float) -> bool:
    return all(is_finite_number(x) for x in xs)


def _interval(rates: StreamRates, field_name: str | None) -> float:
    """Seconds between two sends at the rate ``rates.<field_name>`` (inf when off or on request only)."""
    hz = getattr(rates, field_name) if field_name is not None else 0.0
    return 1.0 / hz if hz > 0 else math.inf


def _as_float_bits(value: float, is_int: bool) -> float:
    # PX4 sends integer parameters bytewise in the float field (PARAM_ENCODE_BYTEWISE)
    if is_int:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


class VehicleLinks:
    """What every MAVLink link of one vehicle shares: what PX4 keeps per vehicle rather than per
    MAVLink instance, and the links themselves.

    A NAV_VTOL_TAKEOFF received on one link shows as AUTO.VTOL_TAKEOFF on all; an attitude setpoint
    from either is the one ATTITUDE_TARGET echoes; home (re-set at arming) is the same on both; a
    STATUSTEXT goes out on every link, as PX4's ``mavlink_log`` reaches every MAVLink instance.
    Built by the first endpoint of a vehicle (or passed to each by :class:`~sim.server.SimServer`).
    """

    def __init__(self, index: int) -> None:
        self.index = index
        self.endpoints: list[VehicleEndpoint] = []
        self.vtol_takeoff = False  # NAV_VTOL_TAKEOFF: transition once the climb is done
        self.last_att: tuple[tuple[float, float, float, float], float, int] | None = None  # q, thrust, mask
        self.home_alt_msl: float | None = None  # cached; None after an arm (PX4 sets home at arming)
        self._text_id = 0  # the last STATUSTEXT id given to a text sent in chunks

    def statustext(self, severity: int, text: str) -> None:
        """Send ``text`` on every open link: one STATUSTEXT (id 0) if it fits the 50 characters,
        else in 50-character chunks sharing a non-zero id (MAVLink 2, as PX4 sends long texts); a
        last chunk that fills the field is followed by an empty one, since a NUL ends the text."""
        data = text.encode("ascii", "replace")
        if len(data) <= _STATUSTEXT_LEN:
            chunks, text_id = [data], 0
        else:
            chunks = [data[k:k + _STATUSTEXT_LEN] for k in range(0, len(data), _STATUSTEXT_LEN)]
            if len(chunks[-1]) == _STATUSTEXT_LEN:
                chunks.append(b"")
            self._text_id = text_id = self._text_id % 65535 + 1
        for ep in self.endpoints:
            for seq, chunk in enumerate(chunks):
                ep._send(ep._mav.statustext_encode(severity, chunk, text_id, seq))


class VehicleEndpoint:
    """Vehicle ``index`` of ``world`` behind one UDP socket (see the module docstring).

    ``links`` is the :class:`VehicleLinks` this vehicle's other endpoints share (None: a new one, for
    a vehicle with this one link only).
    """

    def __init__(self, world: World, index: int, config: EndpointConfig | None = None, *,
                 clock: Callable[[], float] = time.monotonic, links: VehicleLinks | None = None) -> None:
        if not isinstance(world, World):
            raise TypeError(f"world must be a sim.world.World, got {type(world).__name__}")
        world.vehicle(index)  # raises UnknownVehicleError for a bad index
        self.config = cfg = config if config is not None else EndpointConfig.px4_instance(index)
        if not isinstance(cfg, EndpointConfig):
            raise TypeError(f"config must be EndpointConfig, got {type(cfg).__name__}")
        if links is not None and (not isinstance(links, VehicleLinks) or links.index != index):
            raise EndpointConfigError(f"links must be the VehicleLinks of vehicle {index}, got {links!r}")
        self._world, self._i = world, index
        self._clock = clock
        self.stats = EndpointStats()
        self._wire = MavlinkPeer(cfg.system_id, cfg.component_id, signing_key=cfg.signing_key,
                                 link_id=cfg.link_id)
        self._mav = self._wire.mav  # encodes the messages
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setblocking(False)
            self._sock.bind((cfg.bind_host, cfg.local_port))
        except OSError as exc:
            self._sock.close()
            why = exc.strerror or str(exc)
            raise OSError(exc.errno, f"vehicle {index} (system id {cfg.system_id}) {cfg.link.upper()} link "
                                     f"cannot bind UDP {cfg.bind_host}:{cfg.local_port}: {why}") from exc
        self._remote: tuple[str, int] = (cfg.remote_host, cfg.remote_port)
        self._peer: tuple[int, int] = (0, 0)  # (sysid, compid) of whoever last talked to us
        self._intervals = {st.name: _interval(cfg.rates, st.rate) for st in STREAMS.values()
                           if st.rate is not None}
        self._next = {n: 0.0 for n in self._intervals}
        self._next_any = 0.0
        self._oneshots: list[str] = []
        self._params = {p.name: p for p in _param_table()}
        self._param_names = tuple(self._params)
        self._vehicle = world.vehicle(index)
        for name, value in cfg.params.items():
            self._apply_param(self._params[name], float(value))
        self._hb_state: tuple[Mode, bool] | None = None
        self._batch: list[bytes] | None = None  # set while a tick collects its frames
        self._closed = False
        self._links = links if links is not None else VehicleLinks(index)
        self._links.endpoints.append(self)

    # ----------------------------------------------------------------- plumbing
    @property
    def index(self) -> int:
        return self._i

    @property
    def system_id(self) -> int:
        return self.config.system_id

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        return self._sock.getsockname()

    @property
    def links(self) -> VehicleLinks:
        """What this vehicle's endpoints share (see :class:`VehicleLinks`)."""
        return self._links

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def remote(self) -> tuple[str, int]:
        """Where telemetry goes: the configured address until someone talks to us, then the last sender."""
        return self._remote

    def fileno(self) -> int:
        return self._sock.fileno()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sock.close()
            self._links.endpoints.remove(self)  # no more STATUSTEXT through it

    def __enter__(self) -> VehicleEndpoint:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        where = "closed" if self._closed else f"address={self.address}"
        return (f"VehicleEndpoint(index={self._i}, sysid={self.system_id}, link={self.config.link}, {where}, "
                f"remote={self._remote})")

    def _now_s(self) -> float:
        return self._world.time_s

    def _send(self, msg: mavlink.MAVLink_message) -> None:
        try:
            buf = self._wire.pack(msg)
            if self._batch is not None:
                self._batch.append(buf)  # sent with the tick's other frames (_flush)
            else:
                self._sock.sendto(buf, self._remote)
            self.stats.sent += 1
        except (OSError, struct.error, mavlink.MAVError, ValueError, TypeError):
            self.stats.send_errors += 1  # e.g. nobody listening (ECONNREFUSED on loopback)

    def _flush(self) -> None:
        """Send the frames a tick collected, several per datagram (MAVLink over UDP allows it; pymavlink
        and MAVSDK parse every frame of a datagram): one syscall and one wake-up of the client per
        datagram instead of per message."""
        batch, self._batch = self._batch, None
        if not batch:
            return
        out: list[bytes] = []
        size = 0
        for buf in batch:
            if out and size + len(buf) > _MAX_DATAGRAM_BYTES:
                self._sendto(b"".join(out), len(out))
                out, size = [], 0
            out.append(buf)
            size += len(buf)
        self._sendto(b"".join(out), len(out))

    def _sendto(self, data: bytes, frames: int) -> None:
        try:
            self._sock.sendto(data, self._remote)
        except OSError:
            self.stats.sent -= frames
            self.stats.send_errors += frames

    # ----------------------------------------------------------------- receive
    def poll(self, max_datagrams: int = MAX_DATAGRAMS_PER_POLL) -> int:
        """Read and act on waiting datagrams (at most ``max_datagrams``); returns how many were read.

        Every call ends: it reads at most ``max_datagrams`` times, and a socket error ends it. An
        error of the socket's own (on Linux the ICMP port-unreachable of an earlier send surfaces as
        ``ConnectionRefusedError`` on the next receive) is counted in ``stats.send_errors`` and the
        poll returns (datagrams behind it are read by the next poll); a closed endpoint raises
        :class:`EndpointClosedError`.
        """
        if self._closed:
            raise EndpointClosedError(f"vehicle {self._i} (system id {self.system_id}): poll() after close()")
        n = 0
        for _ in range(max_datagrams):
            try:
                data, addr = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                if exc.errno in (errno.EBADF, errno.ENOTSOCK):  # the descriptor is gone
                    raise EndpointClosedError(f"vehicle {self._i} (system id {self.system_id}): socket "
                                              f"closed under poll(): {exc}") from exc
                self.stats.send_errors += 1  # not ours to fail on; no retry in this call
                break
            n += 1
            self.handle_datagram(data, addr)
        return n

    def handle_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        """Parse one datagram (frames never span datagrams) and act on every valid message in it."""
        st = self.stats
        st.datagrams += 1
        msgs = self._wire.parse(data)  # a truncated frame does not swallow the next datagram
        if msgs is None:  # the parser failed on it
            st.bad_frames += 1
            return
        if self._wire.truncated:
            st.bad_frames += 1  # a truncated frame left over
        for msg in msgs:
            self._dispatch(msg, addr)

    def _dispatch(self, msg: mavlink.MAVLink_message, addr: tuple[str, int]) -> None:
        st = self.stats
        if isinstance(msg, SignatureRejected):
            st.rejected_signature += 1
            counter = _REJECTION_COUNTER[msg.rejection]
            setattr(st, counter, getattr(st, counter) + 1)
            return
        if isinstance(msg, mavlink.MAVLink_bad_data):
            st.bad_frames += 1
            return
        if isinstance(msg, mavlink.MAVLink_unknown):
            st.unknown_messages += 1
            return
        st.messages += 1
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src[0] == self.config.system_id and src[1] == self.config.component_id:
            st.other_system += 1  # our own echo
            return
        tsys = getattr(msg, "target_system", 0)
        tcomp = getattr(msg, "target_component", 0)
        if tsys not in (0, self.config.system_id) or tcomp not in (0, self.config.component_id):
            st.other_system += 1
            return
        # answer whoever last talked to us (PX4 SITL's behaviour)
        self._remote = (addr[0], addr[1])
        self._peer = src
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            st.ignored += 1
            return
        try:
            handler(self, msg)
        except Exception:  # a handler bug must never take the vehicle down; counted, not raised
            st.handler_errors += 1

    # ----------------------------------------------------------------- commands
    def _on_command_long(self, m: mavlink.MAVLink_command_long_message) -> None:
        self._command(m.command, (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7))

    def _on_command_int(self, m: mavlink.MAVLink_command_int_message) -> None:
        self._command(m.command, (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z))

    def _command(self, cmd: int, p: tuple[float, ...]) -> None:
        st = self.stats
        st.commands += 1
        fn = self._commands.get(cmd)
        if fn is None:
            result = Result.UNSUPPORTED
        else:
            result = fn(self, p)
        if result is Result.UNSUPPORTED:
            st.commands_unsupported += 1
        elif result is not Result.ACCEPTED:
            st.commands_denied += 1
        self._send(self._mav.command_ack_encode(cmd, result.value, 0, 0, self._peer[0], self._peer[1]))
        self._flush_oneshots()

    def _cmd_arm(self, p: tuple[float, ...]) -> Result:
        w, i = self._world, self._i
        if not _finite(p[0]) or p[0] not in (0.0, 1.0):
            # PX4's text (its ACK is UNSUPPORTED; ours stays DENIED, as documented)
            self._links.statustext(mavlink.MAV_SEVERITY_CRITICAL, f"Unsupported ARM_DISARM param: {p[0]:.3f}")
            return Result.DENIED
        if p[0] == 1.0:
            ack = w.arm(i)
            if ack.result is Result.ACCEPTED:
                self._links.home_alt_msl = None  # home is set again at arming (PX4)
            else:  # PX4 says why at once, before its ACK, as a critical STATUSTEXT on every link
                self._links.statustext(mavlink.MAV_SEVERITY_CRITICAL, f"Arming denied: {ack.reason}")
            return ack.result
        ack = w.disarm(i, force=_finite(p[1]) and int(p[1]) == FORCE_MAGIC)
        if ack.result is not Result.ACCEPTED:
            self._links.statustext(mavlink.MAV_SEVERITY_CRITICAL, f"Disarming denied: {ack.reason}")
        return ack.result

    def _takeoff_rel_alt(self, amsl: float) -> float | None:
        """Takeoff altitude above home: param7 is AMSL (PX4); NaN means MIS_TAKEOFF_ALT."""
        if isinstance(amsl, float) and math.isnan(amsl):
            return self._vehicle.params.mis_takeoff_alt
        if not _finite(amsl):
            return None
        return float(amsl) - self._home_alt()

    def _cmd_takeoff(self, p: tuple[float, ...], vtol: bool = False) -> Result:
        rel = self._takeoff_rel_alt(p[6])
        if rel is None or rel <= 0.0:
            return Result.DENIED
        res = self._world.takeoff(self._i, rel).result
        if res is Result.ACCEPTED:
            self._links.vtol_takeoff = vtol
        return res

    def _cmd_vtol_takeoff(self, p: tuple[float, ...]) -> Result:
        return self._cmd_takeoff(p, vtol=True)

    def _cmd_transition(self, p: tuple[float, ...]) -> Result:
        state = p[0]
        if not _finite(state):
            return Result.DENIED
        if int(state) == mavlink.MAV_VTOL_STATE_FW:
            return self._world.transition(self._i, True).result
        if int(state) == mavlink.MAV_VTOL_STATE_MC:
            return self._world.transition(self._i, False).result
        return Result.DENIED

    def _cmd_set_mode(self, p: tuple[float, ...]) -> Result:
        if not _finite(p[0], p[1], p[2]):
            return Result.DENIED
        if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return Result.DENIED  # PX4 modes are custom modes
        px4 = Px4Mode.from_main_sub(int(p[1]), int(p[2]))
        if px4 is Px4Mode.AUTO_TAKEOFF or px4 is Px4Mode.AUTO_VTOL_TAKEOFF:
            return self._cmd_takeoff((0, 0, 0, 0, 0, 0, math.nan), vtol=px4 is Px4Mode.AUTO_VTOL_TAKEOFF)
        mode = sim_mode_of(px4)
        if mode is None:
            return Result.DENIED  # MANUAL, POSCTL, MISSION …: not simulated
        return self._world.set_mode(self._i, mode).result

    def _cmd_rtl(self, p: tuple[float, ...]) -> Result:
        return self._world.set_mode(self._i, Mode.RTL).result

    def _cmd_land(self, p: tuple[float, ...]) -> Result:
        return self._world.set_mode(self._i, Mode.LAND).result

    def _cmd_message_interval(self, p: tuple[float, ...]) -> Result:
        if not _finite(p[0], p[1]):
            return Result.DENIED
        name = STREAM_BY_ID.get(int(p[0]))
        if name is None:
            return Result.DENIED
        us = p[1]
        if us == -1:
            self._intervals[name] = math.inf
        elif us == 0:
            self._intervals[name] = _interval(self.config.rates, STREAMS[name].rate)
        elif us > 0:
            self._intervals[name] = max(us * 1e-6, 1e-3)
        else:
            return Result.DENIED
        self._next[name] = self._now_s()
        self._next_any = min(self._next_any, self._next[name])
        return Result.ACCEPTED

    def _cmd_request_message(self, p: tuple[float, ...]) -> Result:
        if not _finite(p[0]):
            return Result.DENIED
        mid = int(p[0])
        if mid == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._oneshots.append("autopilot_version")
        elif mid in STREAM_BY_ID:
            self._oneshots.append(STREAM_BY_ID[mid])
        else:
            return Result.DENIED
        return Result.ACCEPTED

    def _cmd_capabilities(self, p: tuple[float, ...]) -> Result:
        self._oneshots.append("autopilot_version")
        return Result.ACCEPTED

    def _cmd_home(self, p: tuple[float, ...]) -> Result:
        self._oneshots.append("home_position")
        return Result.ACCEPTED

    def _flush_oneshots(self) -> None:
        if not self._oneshots:
            return
        todo, self._oneshots = self._oneshots, []
        s = self._world.state(self._i)
        for name in todo:
            self._send_stream(name, s)

    # ----------------------------------------------------------------- setpoints
    def _on_set_attitude_target(self, m: mavlink.MAVLink_set_attitude_target_message) -> None:
        st = self.stats
        if m.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            st.bad_setpoints += 1  # body-rate-only setpoints are not simulated
            return
        qw, qx, qy, qz = (float(x) for x in m.q)  # MAVLink's q is float[4]
        q = (qw, qx, qy, qz)
        thrust = float(m.thrust)
        if m.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
            last = self._links.last_att
            thrust = last[1] if last is not None else 0.0
        if not _finite(*q, thrust):
            st.bad_setpoints += 1
            return
        try:
            self._world.set_attitude_target(self._i, q, thrust)
        except ValueError:
            st.bad_setpoints += 1  # refused by the vehicle (non-unit quaternion, thrust out of [0, 1])
            return
        st.setpoints += 1
        self._links.last_att = (q, thrust, int(m.type_mask))

    def _on_set_position_target(self, m: mavlink.MAVLink_set_position_target_local_ned_message) -> None:
        st = self.stats
        if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            st.bad_setpoints += 1
            return
        mask = m.type_mask
        pos = None if mask & 0b111 == 0b111 else (m.x, m.y, m.z)
        vel = None if mask & 0b111000 == 0b111000 else (m.vx, m.vy, m.vz)
        yaw = None if mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE else m.yaw
        if pos is None and vel is None:
            st.bad_setpoints += 1
            return
        if pos is not None:
            if not _finite(*pos):
                st.bad_setpoints += 1
                return
            h = self._world.vehicle(self._i).home_ned  # PX4's local frame is about this vehicle's home
            pos = (pos[0] + h[0], pos[1] + h[1], pos[2] + h[2])
        try:
            self._world.set_position_target(self._i, pos, vel, yaw)
        except ValueError:
            st.bad_setpoints += 1
            return
        st.setpoints += 1

    # ----------------------------------------------------------------- parameters
    def _param_values(self, names: tuple[str, ...]) -> dict[str, float]:
        """The current values of ``names`` (see :class:`ParamSpec`), read from the set the vehicle flies
        with now; a name it has no field for is left out (then not answered, and counted)."""
        vp = self._vehicle.params
        out = px4_values(vp, names)
        if "COM_OBL_RC_ACT" in names:
            out["COM_OBL_RC_ACT"] = float(_OBL_TO_PX4[vp.com_obl_rc_act.name])
        if "MAV_SYS_ID" in names:  # the endpoint's, not the vehicle's parameter set
            out["MAV_SYS_ID"] = float(self.config.system_id)
        return out

    def _send_params(self, *names: str) -> None:
        values = self._param_values(names)
        for name in names:
            if name not in values:
                self.stats.handler_errors += 1  # a table entry without a field: a bug, never raised
                continue
            spec = self._params[name]
            ptype = mavlink.MAV_PARAM_TYPE_INT32 if spec.is_int else mavlink.MAV_PARAM_TYPE_REAL32
            value = _as_float_bits(values[name], spec.is_int)
            self._send(self._mav.param_value_encode(name.encode(), value, ptype, len(self._param_names),
                                                    self._param_names.index(name)))

    def _on_param_request_list(self, m: mavlink.MAVLink_message) -> None:
        self._send_params(*self._param_names)

    def _on_param_request_read(self, m: mavlink.MAVLink_param_request_read_message) -> None:
        if 0 <= m.param_index < len(self._param_names):
            self._send_params(self._param_names[m.param_index])
            return
        name = _param_name(m.param_id)
        if name in self._params:
            self._send_params(name)
        elif m.param_index < 0:  # by name: PX4 answers a name it does not have with PARAM_ERROR
            self._send(self._mav.param_error_encode(m.get_srcSystem(), m.get_srcComponent(),
                                                    name.encode()[:16], m.param_index,
                                                    mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST))
        else:
            self.stats.ignored += 1  # an index past the count: no answer

    def _on_param_set(self, m: mavlink.MAVLink_param_set_message) -> None:
        name = _param_name(m.param_id)
        spec = self._params.get(name)
        if spec is None:
            self.stats.ignored += 1
            return
        value = param_value(m.param_value, m.param_type)  # integer types bytewise, as PX4 sends them
        if spec.writable and _finite(value) and spec.lo <= value <= spec.hi:
            self._apply_param(spec, value)
        self._send_params(name)  # the (possibly unchanged) value: PX4 answers a refused set this way

    def _apply_param(self, spec: ParamSpec, value: float) -> None:
        """Write a writable parameter (a field of ``VehicleParams`` itself) into the vehicle's set."""
        if not spec.writable:
            return
        v = self._vehicle
        attr = spec.name.lower()
        if attr == "com_obl_rc_act":
            names = {px4: name for name, px4 in _OBL_TO_PX4.items()}
            if int(value) not in names:
                return
            v.params = replace(v.params, com_obl_rc_act=FailsafeAction[names[int(value)]])
        else:
            changes: dict[str, Any] = {attr: float(value)}  # the writable fields are floats
            v.params = replace(v.params, **changes)

    # ----------------------------------------------------------------- misc messages
    def _on_timesync(self, m: mavlink.MAVLink_timesync_message) -> None:
        if m.tc1 == 0:  # a request: answer with our clock
            self._send(self._mav.timesync_encode(int(self._now_s() * 1e9), m.ts1))

    def _on_ping(self, m: mavlink.MAVLink_ping_message) -> None:
        if m.target_system == 0:  # a request (a reply to us carries our ids)
            self._send(self._mav.ping_encode(m.time_usec, m.seq, self._peer[0], self._peer[1]))

    def _on_heartbeat(self, m: mavlink.MAVLink_message) -> None:
        pass  # the sender's address is recorded by the dispatcher

    # dispatch tables (read-only, filled below the class)
    _handlers: Mapping[str, Callable[[VehicleEndpoint, Any], None]] = MappingProxyType({})
    _commands: Mapping[int, Callable[[VehicleEndpoint, tuple[float, ...]], Result]] = MappingProxyType({})

    # ----------------------------------------------------------------- telemetry
    def tick(self) -> int:
        """Send the streams due at the world's current time; returns how many messages went out."""
        now = self._now_s()
        if self._links.vtol_takeoff:
            self._update_vtol_takeoff()
        v = self._vehicle
        if (v.mode, v.armed) != self._hb_state:
            # a mode change (a failsafe, too) is announced at once, not at the next 1 Hz heartbeat
            self._hb_state = (v.mode, v.armed)
            self._next["heartbeat"] = now
            self._next_any = now
        if now < self._next_any and not self._oneshots:
            return 0
        s: VehicleState | None = None
        sent = 0
        nxt = self._next
        intervals = self._intervals
        soonest = math.inf
        late = now + 1e-9
        self._batch = []
        try:
            for name, due in nxt.items():
                if late >= due:
                    if s is None:
                        s = v.state()
                    self._send_stream(name, s)
                    sent += 1
                    # keep the phase (no drift) unless we fell behind by more than one interval
                    iv = intervals[name]
                    due = due + iv if due + iv > now else now + iv
                    nxt[name] = due
                if due < soonest:
                    soonest = due
            self._next_any = soonest
            if self._oneshots:
                self._flush_oneshots()
        finally:
            self._flush()
        return sent

    def _update_vtol_takeoff(self) -> None:
        links = self._links
        if not links.vtol_takeoff:
            return
        v = self._vehicle
        if v.mode is Mode.HOLD and v.vtol_state is VtolState.MC:
            links.vtol_takeoff = False
            self._world.transition(self._i, True)  # PX4's VTOL takeoff: climb, then transition
        elif v.mode not in (Mode.TAKEOFF, Mode.HOLD):
            links.vtol_takeoff = False

    def _home_alt(self) -> float:
        links = self._links
        if links.home_alt_msl is None:
            h = self._vehicle.home_ned
            links.home_alt_msl = self._world.ltp.to_geodetic(h[0], h[1], h[2])[2]
        return links.home_alt_msl

    def _send_stream(self, name: str, s: VehicleState) -> None:
        msg = STREAMS[name].build(self, s)
        if msg is not None:
            self._send(msg)


def _param_name(raw: object) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).rstrip("\x00").strip()


# ----------------------------------------------------------------- telemetry streams as data
# One builder per message (PX4: one header per stream in src/modules/mavlink/streams/): it reads the
# state record and the endpoint and fills one message, or returns None when there is nothing to send.


def _ms(s: VehicleState) -> int:
    return int(s.time_s * 1000) & 0xFFFFFFFF


def _us(s: VehicleState) -> int:
    return int(s.time_s * 1e6)


def _heartbeat(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    px4 = px4_mode_of(s.mode, vtol_takeoff=ep._links.vtol_takeoff)
    # PX4 sets AUTO | STABILIZE | GUIDED in every AUTO mode and in OFFBOARD (its auto_mode_flags)
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | _AUTO_MODE_FLAGS
    if s.armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    status = mavlink.MAV_STATE_ACTIVE if s.armed else mavlink.MAV_STATE_STANDBY
    return ep._mav.heartbeat_encode(MAV_TYPE_VTOL_STANDARD, mavlink.MAV_AUTOPILOT_PX4, base, px4.custom_mode,
                                    status)


def _sys_status(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    health = _SENSORS if ep._vehicle.arm_refusal() else _SENSORS | _PREARM  # as an arm would be judged now
    return ep._mav.sys_status_encode(_SENSORS | _PREARM, _SENSORS | _PREARM, health, 100, 16000, -1, -1, 0, 0,
                                     0, 0, 0, 0)


def _attitude(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    roll, pitch, yaw = s.euler_rad
    p, q, r = s.rates_body_rad_s
    return ep._mav.attitude_encode(_ms(s), roll, pitch, yaw, p, q, r)


def _attitude_quaternion(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    w, x, y, z = s.quat_wxyz
    p, q, r = s.rates_body_rad_s
    return ep._mav.attitude_quaternion_encode(_ms(s), w, x, y, z, p, q, r)


def _local_position_ned(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    h = ep._world.vehicle(ep._i).home_ned
    n, e, d = s.position_ned_m
    vn, ve, vd = s.velocity_ned_m_s
    return ep._mav.local_position_ned_encode(_ms(s), n - h[0], e - h[1], d - h[2], vn, ve, vd)


def _global_position_int(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    vn, ve, vd = s.velocity_ned_m_s
    hdg = round(math.degrees(s.euler_rad[2]) * 100) % 36000
    rel = s.alt_msl_m - ep._home_alt()
    return ep._mav.global_position_int_encode(_ms(s), deg_e7(s.lat_deg), deg_e7(s.lon_deg),
                                              clamp_i32(s.alt_msl_m * 1000), clamp_i32(rel * 1000),
                                              clamp_i16(vn * 100), clamp_i16(ve * 100), clamp_i16(vd * 100),
                                              hdg)


def _home_position(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    hn, he, hd = ep._world.vehicle(ep._i).home_ned
    lat, lon, alt = ep._world.ltp.to_geodetic(hn, he, hd)
    return ep._mav.home_position_encode(deg_e7(lat), deg_e7(lon), clamp_i32(alt * 1000), 0.0, 0.0, 0.0,
                                        (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, _us(s))


def _extended_sys_state(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    return ep._mav.extended_sys_state_encode(s.vtol_state.value, s.landed_state.value)


def _vfr_hud(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    vn, ve, vd = s.velocity_ned_m_s
    gs = math.hypot(vn, ve)
    hdg = round(math.degrees(s.euler_rad[2])) % 360
    return ep._mav.vfr_hud_encode(s.airspeed_m_s, gs, hdg, round(100 * s.throttle), s.alt_msl_m, -vd)


def _altitude(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    rel = s.alt_msl_m - ep._home_alt()
    return ep._mav.altitude_encode(_us(s), s.alt_msl_m, s.alt_msl_m, rel, rel, math.nan, s.alt_agl_m)


def _gps_raw_int(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    vn, ve, _ = s.velocity_ned_m_s
    gs = math.hypot(vn, ve)
    cog = round(math.degrees(math.atan2(ve, vn)) * 100) % 36000 if gs > 0.1 else 65535
    return ep._mav.gps_raw_int_encode(_us(s), 3, deg_e7(s.lat_deg), deg_e7(s.lon_deg),
                                      clamp_i32(s.alt_msl_m * 1000), 70, 100, min(65534, int(gs * 100)), cog,
                                      12)


def _timesync(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    return ep._mav.timesync_encode(0, int(s.time_s * 1e9))


def _attitude_target(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message | None:
    last = ep._links.last_att
    if last is None:
        return None  # no attitude setpoint received yet
    qq, thrust, mask = last
    return ep._mav.attitude_target_encode(_ms(s), mask, qq, 0.0, 0.0, 0.0, thrust)


def _wind_cov(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message | None:
    # PX4's stream (streams/WIND_COV.hpp): EKF2's horizontal wind, wind_z 0, var_horiz = the north +
    # east variances, var_vert and both accuracies 0, wind_alt the vehicle's altitude AMSL; sent only
    # when the estimator publishes a wind. Ours: the firmware's own estimator, never the air's truth
    est = ep._vehicle.wind_estimator
    w, var = est.wind_ned, est.variance_horiz
    if w is None or var is None:
        return None  # no estimate (no fixed-wing sample yet, or none for WIND_TIMEOUT_S): nothing to send
    return ep._mav.wind_cov_encode(_us(s), w[0], w[1], 0.0, var, 0.0, s.alt_msl_m, 0.0, 0.0)


def _autopilot_version(ep: VehicleEndpoint, s: VehicleState) -> mavlink.MAVLink_message:
    caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)
    uid = 0x44_4E_47_56_46_00_00_00 | ep.config.system_id
    return ep._mav.autopilot_version_encode(caps, (1 << 24) | (15 << 16), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                            0, 0, uid)


@dataclass(frozen=True)
class Stream:
    """One telemetry message: its name, its MAVLink id, the :class:`StreamRates` field that sets its
    rate (None: sent only on request) and the builder that fills it."""

    name: str
    msg_id: int
    rate: str | None
    build: Callable[[VehicleEndpoint, VehicleState], mavlink.MAVLink_message | None]


STREAMS: Mapping[str, Stream] = MappingProxyType({st.name: st for st in (
    Stream("heartbeat", mavlink.MAVLINK_MSG_ID_HEARTBEAT, "heartbeat", _heartbeat),
    Stream("sys_status", mavlink.MAVLINK_MSG_ID_SYS_STATUS, "sys_status", _sys_status),
    Stream("attitude", mavlink.MAVLINK_MSG_ID_ATTITUDE, "attitude", _attitude),
    Stream("attitude_quaternion", mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, "attitude_quaternion",
           _attitude_quaternion),
    Stream("local_position_ned", mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, "local_position_ned",
           _local_position_ned),
    Stream("global_position_int", mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, "global_position_int",
           _global_position_int),
    Stream("home_position", mavlink.MAVLINK_MSG_ID_HOME_POSITION, "home_position", _home_position),
    Stream("extended_sys_state", mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, "extended_sys_state",
           _extended_sys_state),
    Stream("vfr_hud", mavlink.MAVLINK_MSG_ID_VFR_HUD, "vfr_hud", _vfr_hud),
    Stream("altitude", mavlink.MAVLINK_MSG_ID_ALTITUDE, "altitude", _altitude),
    Stream("gps_raw_int", mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, "gps_raw_int", _gps_raw_int),
    Stream("timesync", mavlink.MAVLINK_MSG_ID_TIMESYNC, "timesync", _timesync),
    Stream("attitude_target", mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, "attitude_target", _attitude_target),
    Stream("wind_cov", mavlink.MAVLINK_MSG_ID_WIND_COV, "wind_cov", _wind_cov),
    Stream("autopilot_version", mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, None, _autopilot_version),
)})
# the streams a rate governs, by MAVLink id (for SET_MESSAGE_INTERVAL / REQUEST_MESSAGE)
STREAM_BY_ID: Mapping[int, str] = MappingProxyType(
    {st.msg_id: st.name for st in STREAMS.values() if st.rate is not None})


VehicleEndpoint._handlers = MappingProxyType({
    "COMMAND_LONG": VehicleEndpoint._on_command_long,
    "COMMAND_INT": VehicleEndpoint._on_command_int,
    "SET_ATTITUDE_TARGET": VehicleEndpoint._on_set_attitude_target,
    "SET_POSITION_TARGET_LOCAL_NED": VehicleEndpoint._on_set_position_target,
    "PARAM_REQUEST_LIST": VehicleEndpoint._on_param_request_list,
    "PARAM_REQUEST_READ": VehicleEndpoint._on_param_request_read,
    "PARAM_SET": VehicleEndpoint._on_param_set,
    "TIMESYNC": VehicleEndpoint._on_timesync,
    "PING": VehicleEndpoint._on_ping,
    "HEARTBEAT": VehicleEndpoint._on_heartbeat,
})
VehicleEndpoint._commands = MappingProxyType({
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: VehicleEndpoint._cmd_arm,
    mavlink.MAV_CMD_NAV_TAKEOFF: VehicleEndpoint._cmd_takeoff,
    mavlink.MAV_CMD_NAV_VTOL_TAKEOFF: VehicleEndpoint._cmd_vtol_takeoff,
    mavlink.MAV_CMD_DO_VTOL_TRANSITION: VehicleEndpoint._cmd_transition,
    mavlink.MAV_CMD_DO_SET_MODE: VehicleEndpoint._cmd_set_mode,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: VehicleEndpoint._cmd_rtl,
    mavlink.MAV_CMD_NAV_LAND: VehicleEndpoint._cmd_land,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: VehicleEndpoint._cmd_message_interval,
    mavlink.MAV_CMD_REQUEST_MESSAGE: VehicleEndpoint._cmd_request_message,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: VehicleEndpoint._cmd_capabilities,
    mavlink.MAV_CMD_GET_HOME_POSITION: VehicleEndpoint._cmd_home,
})
