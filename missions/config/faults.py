"""Fault injection of a flight (issue 15): the ``[faults]`` table of a flight mission and the same keys
as ``dngvf run … --fault KEY=VALUE``, validated into a frozen :class:`FaultPlan`. Every key is off by
default; the run's randomness comes from the mission seed (``sim.seed``, ``--seed``).

==================  ==========================================================================
key                 value
==================  ==========================================================================
``loss``            probability a packet is lost, in [0, 1); each direction of each vehicle's link
``loss_burst``      mean length of a run of lost packets (Gilbert–Elliott); absent: independent
                    losses (a mean burst of 1 / (1 − loss))
``latency_ms``      added one-way delay (ms, link time), both directions
``jitter_ms``       a further delay drawn uniformly from [0, jitter_ms) per packet: packets reorder
``duplicate``       probability a delivered packet is delivered twice, in [0, 1]
``outage``          ``V@T0-T1``: vehicle V's link fully down from T0 to T1 s of formation time
                    (``V`` = ``all``: every vehicle's); repeatable
``dropout``         ``V@T``: vehicle V lost for good at T s of formation time (link gone; in-process its
                    motors stopped too); repeatable
``gust``            ``T:N,E,D:S``: the steady wind steps by (N, E, D) m/s at T s of formation time for
                    S s (in-process only); repeatable, overlapping gusts add up
``turbulence``      ``light`` | ``moderate`` | ``severe``: JSBSim's MIL-F-8785C model
                    (:class:`TurbulenceLevel`; in-process only)
``sensor_noise``    ``P,V``: Gaussian noise of standard deviation P m on each axis of the position and
                    V m/s on each axis of the velocity the guidance sees
==================  ==========================================================================

In the file a repeatable key takes one string or a list of strings, ``sensor_noise`` the string or a
list ``[P, V]``; the numbers are TOML numbers. On the command line each ``--fault KEY=VALUE`` sets one
key; a key given there replaces the file's key (the repeatable ones: all the flags' entries replace the
file's list); a key that is not repeatable may be given once. Errors name the file, the key (``faults.K``
or ``--fault K``) and the reason: a :class:`~missions.config.toml.ConfigError` of the caller's class
(a flight file's ``FlightConfigError``; :class:`FaultConfigError` by default).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import Enum
from pathlib import Path
from typing import Any

from autopilot.modes import MAX_WIND_M_S
from autopilot.validation import is_finite_number, is_number
from missions.config.toml import ConfigError, Table, type_name

__all__ = [
    "FAULT_KEYS",
    "IN_PROCESS_ONLY",
    "KT",
    "REPEATABLE",
    "Dropout",
    "FaultConfigError",
    "FaultPlan",
    "Gust",
    "Outage",
    "SensorNoise",
    "TurbulenceLevel",
    "parse_faults",
]

FAULT_KEYS = ("loss", "loss_burst", "latency_ms", "jitter_ms", "duplicate", "outage", "dropout", "gust",
              "turbulence", "sensor_noise")
REPEATABLE = ("outage", "dropout", "gust")
# what a client cannot do to a vehicle served by another process: its air is the endpoint's
IN_PROCESS_ONLY = ("gust", "turbulence")
MAX_DELAY_MS = 10_000.0  # latency_ms and jitter_ms each at most this (10 s)
MAX_NOISE = 1000.0  # sensor_noise: m and m/s

KT = 0.514444  # m/s per knot


class FaultConfigError(ConfigError):
    """A fault key is malformed; the message is ``file: key: reason`` (key ``faults.K`` in a file,
    ``--fault K`` on the command line)."""


class TurbulenceLevel(Enum):
    """JSBSim's MIL-F-8785C turbulence as the specification names its intensities: the wind at 20 ft
    (W20, which scales the low-altitude model: σ_w = 0.1 · W20) and JSBSim's severity index (the
    probability-of-exceedance row of the high-altitude model). JSBSim keys the model on the height
    above sea level, so over the mission origin (488 m, PX4 SITL's) a flight at 80 m is at ~1860 ft,
    in the blend toward the high-altitude table, where the index sets most of the intensity: each
    index is the one whose measured σ at 80 m over our origin comes closest to the specification's
    low-altitude σ_u at 80 m for that W20 (docs/missions.md, "Faults", the measurement)."""

    LIGHT = "light"
    MODERATE = "moderate"
    SEVERE = "severe"

    @property
    def w20_kt(self) -> float:
        """The wind at 20 ft AGL (kt): 15, 30, 45."""
        return _W20_KT[self]

    @property
    def w20_m_s(self) -> float:
        return self.w20_kt * KT

    @property
    def severity(self) -> int:
        """JSBSim's ``atmosphere/turbulence/milspec/severity`` index for this level."""
        return _SEVERITY[self]


_W20_KT = {TurbulenceLevel.LIGHT: 15.0, TurbulenceLevel.MODERATE: 30.0, TurbulenceLevel.SEVERE: 45.0}
# chosen by measurement (docs/missions.md, "Faults"): over the mission origin at 80 m
_SEVERITY = {TurbulenceLevel.LIGHT: 2, TurbulenceLevel.MODERATE: 3, TurbulenceLevel.SEVERE: 4}


@dataclass(frozen=True)
class Outage:
    """A vehicle's link (``vehicle`` None: every vehicle's) fully down over [start_s, end_s) of
    formation time."""

    vehicle: int | None
    start_s: float
    end_s: float

    def covers(self, i: int, t_formation: float) -> bool:
        return (self.vehicle is None or self.vehicle == i) and self.start_s <= t_formation < self.end_s

    def text(self) -> str:
        return f"{'all' if self.vehicle is None else self.vehicle}@{self.start_s:g}-{self.end_s:g}"


@dataclass(frozen=True)
class Dropout:
    """Vehicle ``vehicle`` lost for good at ``time_s`` of formation time."""

    vehicle: int
    time_s: float

    def text(self) -> str:
        return f"{self.vehicle}@{self.time_s:g}"


@dataclass(frozen=True)
class Gust:
    """The steady wind steps by ``wind_ned_m_s`` at ``time_s`` of formation time for ``duration_s``."""

    time_s: float
    wind_ned_m_s: tuple[float, float, float]
    duration_s: float

    @property
    def end_s(self) -> float:
        return self.time_s + self.duration_s

    def text(self) -> str:
        n, e, d = self.wind_ned_m_s
        return f"{self.time_s:g}:{n:g},{e:g},{d:g}:{self.duration_s:g}"


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the Gaussian noise on each axis of the position (m) and velocity (m/s)."""

    position_m: float
    velocity_m_s: float

    def text(self) -> str:
        return f"{self.position_m:g},{self.velocity_m_s:g}"


@dataclass(frozen=True)
class FaultPlan:
    """The faults of one flight (see the module docstring); the default is none."""

    loss: float = 0.0
    loss_burst: float | None = None  # None: independent losses
    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    duplicate: float = 0.0
    outages: tuple[Outage, ...] = ()
    dropouts: tuple[Dropout, ...] = ()
    gusts: tuple[Gust, ...] = ()
    turbulence: TurbulenceLevel | None = None
    sensor_noise: SensorNoise | None = None

    @property
    def mean_burst(self) -> float:
        """The mean length of a run of lost packets (1 / (1 − loss) for independent losses)."""
        return self.loss_burst if self.loss_burst is not None else 1.0 / (1.0 - self.loss)

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys that are on, in :data:`FAULT_KEYS` order."""
        on = {"loss": self.loss > 0, "loss_burst": self.loss > 0 and self.loss_burst is not None,
              "latency_ms": self.latency_ms > 0, "jitter_ms": self.jitter_ms > 0,
              "duplicate": self.duplicate > 0, "outage": bool(self.outages), "dropout": bool(self.dropouts),
              "gust": bool(self.gusts), "turbulence": self.turbulence is not None,
              "sensor_noise": self.sensor_noise is not None}
        return tuple(k for k in FAULT_KEYS if on[k])

    @property
    def any(self) -> bool:
        return bool(self.keys)

    @property
    def on_link(self) -> bool:
        """Some fault acts on the link (packets or what the guidance sees), not only on the air."""
        return any(k not in IN_PROCESS_ONLY for k in self.keys)

    @property
    def in_process_only(self) -> tuple[str, ...]:
        """The keys on that only an in-process flight can apply (the air is the endpoint's)."""
        return tuple(k for k in self.keys if k in IN_PROCESS_ONLY)

    def vehicles(self) -> tuple[tuple[str, int], ...]:
        """(key, vehicle) of every fault that names a vehicle."""
        return (tuple(("outage", o.vehicle) for o in self.outages if o.vehicle is not None)
                + tuple(("dropout", d.vehicle) for d in self.dropouts))

    def to_dict(self) -> dict[str, Any]:
        """The keys that are on, as a ``[faults]`` table (what :func:`parse_faults` reads back)."""
        out: dict[str, Any] = {}
        if self.loss > 0:
            out["loss"] = self.loss
            if self.loss_burst is not None:
                out["loss_burst"] = self.loss_burst
        for k in ("latency_ms", "jitter_ms", "duplicate"):
            if getattr(self, k) > 0:
                out[k] = getattr(self, k)
        for k, items in (("outage", self.outages), ("dropout", self.dropouts), ("gust", self.gusts)):
            if items:
                out[k] = [x.text() for x in items]
        if self.turbulence is not None:
            out["turbulence"] = self.turbulence.value
        if self.sensor_noise is not None:
            out["sensor_noise"] = self.sensor_noise.text()
        return out

    def with_flags(self, path: Path | str, flags: Sequence[str], *, vehicles: int,
                   error: type[ConfigError] = FaultConfigError) -> FaultPlan:
        """This plan with the command line's ``--fault KEY=VALUE`` flags laid over it key by key (a
        repeatable key's flags replace the file's list); each checked as the file's keys are (key
        ``--fault K``, errors of class ``error``), the vehicles named against a team of ``vehicles``."""
        given: dict[str, list[str]] = {}
        for flag in flags:
            key, sep, value = str(flag).partition("=")
            key = key.strip()
            if not sep or not key:
                raise error(path, "--fault", f"expected KEY=VALUE (KEY one of "
                                       f"{', '.join(FAULT_KEYS)}), got {flag!r}")
            if key not in FAULT_KEYS:
                raise error(path, f"--fault {key}",
                            f"unknown key (allowed: {', '.join(FAULT_KEYS)})")
            if key in given and key not in REPEATABLE:
                raise error(path, f"--fault {key}", f"given twice ({given[key][0]!r} and {value!r}); only "
                            f"{', '.join(REPEATABLE)} repeat")
            given.setdefault(key, []).append(value.strip())
        if not given:
            return self
        changes: dict[str, Any] = {}
        for key, values in given.items():
            err = _errors(path, f"--fault {key}", error)
            parsed = [_PARSERS[key](v, err, True) for v in values]
            changes[_FIELD.get(key, key)] = tuple(parsed) if key in REPEATABLE else parsed[0]
        plan = replace(self, **changes)
        key_of = {k: (f"--fault {k}" if k in given else f"faults.{k}") for k in FAULT_KEYS}
        _check_plan(plan, path, key_of, vehicles, error)
        return plan


_FIELD = {"outage": "outages", "dropout": "dropouts", "gust": "gusts"}

_Err = Callable[[str], ConfigError]


def _errors(path: Path | str, key: str, error: type[ConfigError]) -> _Err:
    def err(reason: str) -> ConfigError:
        return error(path, key, reason)

    return err


# -- values --------------------------------------------------------------------------------------------
# Each parser takes the file's value (a TOML value) or a flag's text (``text`` True) and the error
# factory of its key; numbers in a file must be TOML numbers, on the command line decimal text.


def _float(val: object, err: _Err, text: bool, what: str = "a number") -> float:
    if text and isinstance(val, str):
        try:
            val = float(val)
        except ValueError:
            raise err(f"expected {what}, got {val!r}") from None
    if not is_number(val):
        raise err(f"expected {what}, got {type_name(val)} {val!r}")
    if not is_finite_number(val):
        raise err(f"must be finite, got {val!r}")
    return float(val)


def _within(x: float, lo: float, hi: float, err: _Err, what: str, *, hi_open: bool = False) -> float:
    if not (lo <= x < hi if hi_open else lo <= x <= hi):
        raise err(f"{what} must be within [{lo:g}, {hi:g}{')' if hi_open else ']'}, got {x:g}")
    return x


def _probability(val: object, err: _Err, text: bool, *, hi_open: bool) -> float:
    return _within(_float(val, err, text, "a probability"), 0.0, 1.0, err, "a probability", hi_open=hi_open)


def _loss(val: object, err: _Err, text: bool) -> float:
    return _probability(val, err, text, hi_open=True)  # 1 is no link: an outage


def _duplicate(val: object, err: _Err, text: bool) -> float:
    return _probability(val, err, text, hi_open=False)


def _burst(val: object, err: _Err, text: bool) -> float:
    x = _float(val, err, text, "a mean burst length in packets")
    if not x >= 1.0:
        raise err(f"a mean burst length must be >= 1 packet, got {x:g}")
    return x


def _delay(val: object, err: _Err, text: bool) -> float:
    return _within(_float(val, err, text, "milliseconds"), 0.0, MAX_DELAY_MS, err, "a delay (ms)")


def _time(s: str, err: _Err, what: str, syntax: str) -> float:
    try:
        x = float(s)
    except ValueError:
        raise err(f"{what} {s!r} is not a number (expected {syntax})") from None
    if not (math.isfinite(x) and x >= 0):
        raise err(f"{what} must be a finite number of seconds >= 0, got {s!r}")
    return x


def _vehicle(s: str, err: _Err, syntax: str, *, allow_all: bool) -> int | None:
    s = s.strip()
    if allow_all and s == "all":
        return None
    if not s.isdigit():
        which = "a vehicle index >= 0 or 'all'" if allow_all else "a vehicle index >= 0"
        raise err(f"{s!r} is not {which} (expected {syntax})")
    return int(s)


def _string(val: object, err: _Err, syntax: str) -> str:
    if not isinstance(val, str):
        raise err(f"expected a string {syntax}, got {type_name(val)} {val!r}")
    return val.strip()


def _outage(val: object, err: _Err, text: bool) -> Outage:
    syntax = "V@T0-T1, e.g. 1@30-40 or all@30-40"
    s = _string(val, err, syntax)
    who, at, span = s.partition("@")
    t0s, dash, t1s = span.partition("-")
    if not at or not dash:
        raise err(f"expected {syntax}, got {s!r}")
    v = _vehicle(who, err, syntax, allow_all=True)
    t0 = _time(t0s, err, "T0", syntax)
    t1 = _time(t1s, err, "T1", syntax)
    if not t1 > t0:
        raise err(f"the outage must end after it begins: T1 = {t1:g} s <= T0 = {t0:g} s in {s!r}")
    return Outage(v, t0, t1)


def _dropout(val: object, err: _Err, text: bool) -> Dropout:
    syntax = "V@T, e.g. 3@200"
    s = _string(val, err, syntax)
    who, at, ts = s.partition("@")
    if not at:
        raise err(f"expected {syntax}, got {s!r}")
    v = _vehicle(who, err, syntax, allow_all=False)
    assert v is not None
    return Dropout(v, _time(ts, err, "T", syntax))


def _gust(val: object, err: _Err, text: bool) -> Gust:
    syntax = "T:N,E,D:S, e.g. 120:0,5,0:10"
    s = _string(val, err, syntax)
    parts = s.split(":")
    if len(parts) != 3:
        raise err(f"expected {syntax}, got {s!r}")
    t = _time(parts[0], err, "T", syntax)
    comps = parts[1].split(",")
    try:
        w = tuple(float(c) for c in comps)
    except ValueError:
        w = ()
    if len(w) != 3 or not all(math.isfinite(x) and abs(x) <= MAX_WIND_M_S for x in w):
        raise err(f"the wind step N,E,D must be 3 numbers of at most {MAX_WIND_M_S:g} m/s each, got "
                  f"{parts[1]!r} in {s!r}")
    dur = _time(parts[2], err, "S", syntax)
    if not dur > 0:
        raise err(f"the gust must last S > 0 s, got {parts[2]!r} in {s!r}")
    return Gust(t, (w[0], w[1], w[2]), dur)


def _turbulence(val: object, err: _Err, text: bool) -> TurbulenceLevel:
    for level in TurbulenceLevel:
        if val == level.value:
            return level
    allowed = ", ".join(repr(x.value) for x in TurbulenceLevel)
    raise err(f"unknown value {val!r}; expected one of {allowed}")


def _sensor_noise(val: object, err: _Err, text: bool) -> SensorNoise:
    syntax = "P,V (m, m/s), e.g. 0.5,0.1"
    if isinstance(val, list) and not text:
        items: list[object] = list(val)
    elif isinstance(val, str):
        items = [x.strip() for x in val.split(",")]
    else:
        raise err(f"expected {syntax} as a string or a list of 2 numbers, got {type_name(val)} {val!r}")
    if len(items) != 2:
        raise err(f"expected 2 values {syntax}, got {val!r}")
    p, v = (_within(_float(x, err, isinstance(x, str), "a standard deviation"), 0.0, MAX_NOISE, err,
                    "a standard deviation") for x in items)
    return SensorNoise(p, v)


_PARSERS: dict[str, Callable[[object, _Err, bool], Any]] = {
    "loss": _loss, "loss_burst": _burst, "latency_ms": _delay, "jitter_ms": _delay, "duplicate": _duplicate,
    "outage": _outage, "dropout": _dropout, "gust": _gust, "turbulence": _turbulence,
    "sensor_noise": _sensor_noise,
}


def _check_plan(plan: FaultPlan, path: Path | str, key_of: dict[str, str], vehicles: int,
                error: type[ConfigError]) -> None:
    """What holds between keys: bursts long enough for the loss (Gilbert–Elliott), the vehicles named
    in the team, a vehicle dropped once."""
    if plan.loss > 0 and plan.loss_burst is not None:
        need = plan.loss / (1.0 - plan.loss)
        if plan.loss_burst < need:
            raise error(path, key_of["loss_burst"],
                        f"a loss of {plan.loss:g} needs bursts of at least loss / (1 − loss) = "
                        f"{need:.4g} packets on average, got {plan.loss_burst:g}")
    for key, v in plan.vehicles():
        if v >= vehicles:
            raise error(path, key_of[key], f"vehicle {v} is not in the team of {vehicles} "
                        f"(vehicles 0..{vehicles - 1})")
    seen: set[int] = set()
    for d in plan.dropouts:
        if d.vehicle in seen:
            raise error(path, key_of["dropout"], f"vehicle {d.vehicle} is dropped twice")
        seen.add(d.vehicle)


def parse_faults(table: Table, *, vehicles: int) -> FaultPlan:
    """The ``[faults]`` table (``table``, e.g. ``top.table("faults", {})``) as a :class:`FaultPlan`;
    the vehicles it names checked against a team of ``vehicles``. Unknown keys are refused; errors
    are of the table's class (a flight file's :class:`~missions.config.flight.FlightConfigError`)."""
    table.check_keys(FAULT_KEYS)
    changes: dict[str, Any] = {}
    for key in FAULT_KEYS:
        if not table.has(key):
            continue
        raw = table.raw(key)
        cls = table.error_class
        err = _errors(table.path, table.key(key), cls)
        if key in REPEATABLE:
            items = raw if isinstance(raw, list) else [raw]
            if not items:
                raise err("expected a string or a list of one or more strings")
            changes[_FIELD[key]] = tuple(
                _PARSERS[key](x, _errors(table.path, table.key(f"{key}[{j}]") if isinstance(raw, list)
                                         else table.key(key), cls), False)
                for j, x in enumerate(items))
        else:
            changes[key] = _PARSERS[key](raw, err, False)
    table.done()
    plan = FaultPlan(**changes)
    _check_plan(plan, table.path, {k: table.key(k) for k in FAULT_KEYS}, vehicles, table.error_class)
    return plan
