"""A headless world: N vehicles stepped in lockstep at the physics rate.

Built from a frozen :class:`WorldConfig`; nothing is global, so two worlds live side by side in one
process. Deterministic for a given configuration: JSBSim is deterministic, and the only randomness
(the turbulence seed of each aircraft) is drawn from one ``numpy.random.Generator`` seeded by
``WorldConfig.seed`` (or injected). All positions are in one local NED frame about
``WorldConfig.origin`` (:class:`~autopilot.LocalTangentPlane`).

Guidance runs outside at its own rate: call :meth:`World.run_until` (or :meth:`World.step`), read
:meth:`World.states`, send setpoints and commands, repeat.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot import LocalTangentPlane
from autopilot.modes import MAX_WIND_M_S, Mode
from autopilot.validation import is_finite_number
from sim.aircraft import Aircraft, InitialConditions
from sim.errors import UnknownVehicleError, WorldConfigError
from sim.vehicle import CommandAck, Quat, Vec3, Vehicle, VehicleParams, VehicleState

__all__ = ["MAX_WIND_M_S", "GeodeticOrigin", "MinDistance", "Placement", "Turbulence", "World", "WorldConfig"]

_RATE_TOL = 1e-9


def _finite(owner: str, name: str, value: object) -> float:
    if not is_finite_number(value):
        raise WorldConfigError(f"{owner}.{name} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class GeodeticOrigin:
    """The team's shared local-frame origin (flat terrain at ``alt_m`` under every vehicle)."""

    lat_deg: float = 47.397742  # PX4 SITL's default home
    lon_deg: float = 8.545594
    alt_m: float = 488.0

    def __post_init__(self) -> None:
        for n in ("lat_deg", "lon_deg", "alt_m"):
            _finite("GeodeticOrigin", n, getattr(self, n))
        if abs(self.lat_deg) > 89.0 or abs(self.lon_deg) > 180.0:
            raise WorldConfigError(f"GeodeticOrigin out of range: {self.lat_deg}, {self.lon_deg}")


@dataclass(frozen=True)
class Placement:
    """Where one vehicle starts, in the local frame. ``alt_agl_m=None``: on the ground, disarmed."""

    north_m: float = 0.0
    east_m: float = 0.0
    heading_deg: float = 0.0
    alt_agl_m: float | None = None
    airspeed_m_s: float = 0.0
    pitch_deg: float = 0.0

    def __post_init__(self) -> None:
        for n in ("north_m", "east_m", "heading_deg", "airspeed_m_s", "pitch_deg"):
            _finite("Placement", n, getattr(self, n))
        if self.alt_agl_m is not None:
            _finite("Placement", "alt_agl_m", self.alt_agl_m)


@dataclass(frozen=True)
class Turbulence:
    """JSBSim MIL-F-8785C turbulence (see :meth:`sim.aircraft.Aircraft.set_turbulence`)."""

    model: str = "milspec"
    wind_at_6m_m_s: float = 0.0
    severity: int = 0

    def __post_init__(self) -> None:
        if self.model not in ("none", "milspec", "tustin"):
            raise WorldConfigError(f"Turbulence.model must be none/milspec/tustin, got {self.model!r}")
        if _finite("Turbulence", "wind_at_6m_m_s", self.wind_at_6m_m_s) < 0:
            raise WorldConfigError("Turbulence.wind_at_6m_m_s must be >= 0")
        sev = self.severity
        if isinstance(sev, bool) or not isinstance(sev, int) or not 0 <= sev <= 7:
            raise WorldConfigError(f"Turbulence.severity must be an int within [0, 7], got {self.severity!r}")


@dataclass(frozen=True)
class WorldConfig:
    """A world: who flies where, how fast the loops run, the air, the seed.

    ``placements`` (if not empty) gives every vehicle's start; otherwise ``n_vehicles`` start on the
    ground side by side, ``spacing_m`` apart along east, heading north.
    ``wind_ned_m_s``: the steady air-mass velocity (NED, m/s), three finite components of at most
    :data:`MAX_WIND_M_S` each.
    """

    n_vehicles: int = 1
    placements: tuple[Placement, ...] = ()
    spacing_m: float = 10.0
    aircraft: str = "quadplane"
    models_dir: str | None = None
    physics_dt: float = 1 / 250
    attitude_hz: float = 125.0  # attitude + rate loops (MC and FW)
    position_hz: float = 50.0  # MC position, TECS, navigation, VTOL state machine, mode logic
    wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    turbulence: Turbulence | None = None
    seed: int = 0
    origin: GeodeticOrigin = field(default_factory=GeodeticOrigin)
    params: VehicleParams = field(default_factory=VehicleParams)

    def __post_init__(self) -> None:
        o = "WorldConfig"
        if isinstance(self.n_vehicles, bool) or not isinstance(self.n_vehicles, int) or self.n_vehicles < 1:
            raise WorldConfigError(f"{o}.n_vehicles must be an int >= 1, got {self.n_vehicles!r}")
        pls = self.placements
        if not isinstance(pls, tuple) or not all(isinstance(p, Placement) for p in pls):
            raise WorldConfigError(f"{o}.placements must be a tuple of Placement")
        if _finite(o, "spacing_m", self.spacing_m) <= 0:
            raise WorldConfigError(f"{o}.spacing_m must be > 0, got {self.spacing_m!r}")
        dt = _finite(o, "physics_dt", self.physics_dt)
        if not 0 < dt <= 1 / 200:
            raise WorldConfigError(f"{o}.physics_dt must be in (0, 1/200] s (>= 200 Hz), got {dt!r}")
        for n in ("attitude_hz", "position_hz"):
            hz = _finite(o, n, getattr(self, n))
            if hz <= 0 or hz > 1 / dt + _RATE_TOL:
                raise WorldConfigError(f"{o}.{n} must be in (0, physics rate {1 / dt:g} Hz], got {hz!r}")
            div = 1 / (dt * hz)
            if abs(div - round(div)) > 1e-6:
                raise WorldConfigError(f"{o}.{n} = {hz:g} Hz must divide the physics rate {1 / dt:g} Hz")
        if not isinstance(self.aircraft, str):
            raise WorldConfigError(f"{o}.aircraft must be a model folder name, got {self.aircraft!r}")
        if self.models_dir is not None and not isinstance(self.models_dir, str | os.PathLike):
            raise WorldConfigError(f"{o}.models_dir must be a path or None, got {self.models_dir!r}")
        wind = self.wind_ned_m_s
        try:
            n_wind = None if isinstance(wind, str | bytes) else len(wind)
        except TypeError:
            n_wind = None
        if n_wind != 3:
            raise WorldConfigError(f"{o}.wind_ned_m_s must hold 3 values (north, east, down m/s), "
                                   f"got {wind!r}")
        for i, w in enumerate(self.wind_ned_m_s):
            if abs(_finite(o, f"wind_ned_m_s[{i}]", w)) > MAX_WIND_M_S:
                raise WorldConfigError(f"{o}.wind_ned_m_s[{i}] must be within ±{MAX_WIND_M_S:g} m/s "
                                       f"(north, east, down air-mass velocity), got {w!r}")
        if self.turbulence is not None and not isinstance(self.turbulence, Turbulence):
            raise WorldConfigError(f"{o}.turbulence must be Turbulence or None")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise WorldConfigError(f"{o}.seed must be an int >= 0, got {self.seed!r}")
        if not isinstance(self.origin, GeodeticOrigin):
            raise WorldConfigError(f"{o}.origin must be GeodeticOrigin")
        if not isinstance(self.params, VehicleParams):
            raise WorldConfigError(f"{o}.params must be VehicleParams")

    def resolved_placements(self) -> tuple[Placement, ...]:
        if self.placements:
            return self.placements
        return tuple(Placement(east_m=i * self.spacing_m) for i in range(self.n_vehicles))


@dataclass(frozen=True, slots=True)
class MinDistance:
    """The closest two vehicles came (CG to CG), sampled at the position-loop rate."""

    distance_m: float
    time_s: float
    pair: tuple[int, int]


class World:
    """N vehicles in lockstep. ``rng`` (optional) replaces the generator seeded by ``config.seed``."""

    def __init__(self, config: WorldConfig | None = None, *, rng: np.random.Generator | None = None) -> None:
        self.config = cfg = config if config is not None else WorldConfig()
        if not isinstance(cfg, WorldConfig):
            raise WorldConfigError(f"config must be WorldConfig, got {type(cfg).__name__}")
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise WorldConfigError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._rng = rng if rng is not None else np.random.default_rng(cfg.seed)
        o = cfg.origin
        self.ltp = LocalTangentPlane(o.lat_deg, o.lon_deg, o.alt_m)
        dt = cfg.physics_dt
        self._dt = dt
        att_div = round(1 / (dt * cfg.attitude_hz))
        self._pos_div = pos_div = round(1 / (dt * cfg.position_hz))
        models = Path(cfg.models_dir) if cfg.models_dir is not None else None
        vehicles = []
        for pl in cfg.resolved_placements():
            lat, lon, _ = self.ltp.to_geodetic(pl.north_m, pl.east_m, 0.0)
            ic = InitialConditions(lat_deg=lat, lon_deg=lon, ground_alt_m=o.alt_m,
                                   heading_deg=pl.heading_deg, alt_agl_m=pl.alt_agl_m,
                                   airspeed_m_s=pl.airspeed_m_s, pitch_deg=pl.pitch_deg)
            ac = Aircraft(cfg.aircraft, dt=dt, ic=ic, models_dir=models)
            # wind and turbulence are aircraft settings re-applied on reset: set them, then reset
            ac.set_wind_ned(*cfg.wind_ned_m_s)
            if cfg.turbulence is not None:
                tb = cfg.turbulence
                ac.set_turbulence(tb.model, wind_at_6m_m_s=tb.wind_at_6m_m_s, severity=tb.severity,
                                  seed=int(self._rng.integers(0, 2**31)))
            ac.reset(ic)
            vehicles.append(Vehicle(ac, self.ltp, params=cfg.params, attitude_div=att_div,
                                    position_div=pos_div))
        self._vehicles = tuple(vehicles)
        wn, we, wd = (float(x) for x in cfg.wind_ned_m_s)
        self._wind: Vec3 = (wn, we, wd)
        self._k = 0
        self._min = MinDistance(math.inf, 0.0, (-1, -1))
        self._update_min_distance()

    # ----------------------------------------------------------------- time
    @property
    def dt(self) -> float:
        return self._dt

    @property
    def time_s(self) -> float:
        return self._k * self._dt

    @property
    def steps(self) -> int:
        return self._k

    def step(self) -> None:
        """Advance every vehicle by one physics step."""
        for v in self._vehicles:
            v.step()
        self._k += 1
        if self._k % self._pos_div == 1 or self._pos_div == 1:
            self._update_min_distance()  # positions were refreshed by this step's outer loops

    def run_until(self, t_s: float) -> None:
        """Step until ``time_s`` ≥ ``t_s`` (to the physics step at or after it).

        Vehicle by vehicle: each vehicle runs the whole span before the next one starts, which gives
        the same states as :meth:`step` round the team, bit for bit (no vehicle reads another's state
        within a step; the minimum distance is taken from the positions each vehicle had at each
        outer-loop boundary, in time order), and keeps one JSBSim model's memory in the cache for
        the span: round-robin, 100 models cost 3.5× a model's step each (``bench/bench_scale.py``).
        If a vehicle diverges (:class:`SimDivergedError`) the vehicles after it have not run the span.
        """
        if not is_finite_number(t_s):
            raise WorldConfigError(f"t_s must be a finite number, got {t_s!r}")
        n = math.ceil(t_s / self._dt - 1e-9) - self._k
        if n <= 1 or len(self._vehicles) == 1:
            step = self.step
            for _ in range(n):
                step()
            return
        k0, div = self._k, self._pos_div
        # the steps after which World.step takes the minimum distance (the outer loops just ran)
        marks = [j for j in range(n) if (k0 + j + 1) % div == 1 or div == 1]
        seen: list[list[Vec3]] = [[] for _ in marks]
        for v in self._vehicles:
            vstep = v.step
            j0 = 0
            for b, j in enumerate(marks):
                for _ in range(j - j0 + 1):
                    vstep()
                j0 = j + 1
                seen[b].append(v.position_ned)
            for _ in range(n - j0):
                vstep()
        for b, j in enumerate(marks):
            self._k = k0 + j + 1
            self._update_min_distance(seen[b])
        self._k = k0 + n

    def run_for(self, seconds: float) -> None:
        """Step for ``seconds`` (to the physics step at or after ``time_s + seconds``)."""
        if not is_finite_number(seconds):
            raise WorldConfigError(f"seconds must be a finite number, got {seconds!r}")
        self.run_until(self.time_s + seconds)

    # ----------------------------------------------------------------- state
    @property
    def vehicles(self) -> tuple[Vehicle, ...]:
        return self._vehicles

    def __len__(self) -> int:
        return len(self._vehicles)

    def vehicle(self, i: int) -> Vehicle:
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or not 0 <= i < len(self._vehicles):
            raise UnknownVehicleError(f"no vehicle {i!r} (the world has {len(self._vehicles)})")
        return self._vehicles[int(i)]

    def states(self) -> tuple[VehicleState, ...]:
        return tuple(v.state() for v in self._vehicles)

    def state(self, i: int) -> VehicleState:
        return self.vehicle(i).state()

    @property
    def min_distance(self) -> MinDistance:
        return self._min

    def _update_min_distance(self, positions: list[Vec3] | None = None) -> None:
        """The minimum distance so far, with the vehicles at ``positions`` (default: where they are)
        at ``time_s``; the earliest pair wins a tie (the first in row order at one instant)."""
        pos = [v.position_ned for v in self._vehicles] if positions is None else positions
        n = len(pos)
        if n < 2:
            return
        x = np.asarray(pos, dtype=float)
        d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=2)
        iu = np.triu_indices(n, 1)
        pairs = d2[iu]
        k = int(np.argmin(pairs))  # the first minimum in row order, as the nested loop found it
        best = self._min.distance_m
        if pairs[k] < best * best:
            self._min = MinDistance(math.sqrt(float(pairs[k])), self.time_s, (int(iu[0][k]), int(iu[1][k])))

    def summary(self) -> dict[str, object]:
        """What a log wants at the end: time, vehicles, the minimum distance and when it occurred."""
        m = self._min
        return {"time_s": self.time_s, "n_vehicles": len(self), "min_distance_m": m.distance_m,
                "min_distance_time_s": m.time_s, "min_distance_pair": m.pair}

    # ----------------------------------------------------------------- the air
    @property
    def wind_ned_m_s(self) -> Vec3:
        """The steady wind (air-mass velocity, NED, m/s) every vehicle flies in now."""
        return self._wind

    def set_wind_ned(self, wind_ned_m_s: Vec3) -> None:
        """Change the steady wind of every vehicle from the next step on (a gust: set it, and back);
        checked as ``WorldConfig.wind_ned_m_s`` is. Turbulence, if any, goes on as it was."""
        w = tuple(wind_ned_m_s)
        if len(w) != 3:
            raise WorldConfigError(f"World.set_wind_ned: 3 values (north, east, down m/s), "
                                   f"got {wind_ned_m_s!r}")
        for k, x in enumerate(w):
            if abs(_finite("World.set_wind_ned", f"wind_ned_m_s[{k}]", x)) > MAX_WIND_M_S:
                raise WorldConfigError(f"World.set_wind_ned: wind_ned_m_s[{k}] must be within "
                                       f"±{MAX_WIND_M_S:g} m/s, got {x!r}")
        self._wind = (float(w[0]), float(w[1]), float(w[2]))
        for v in self._vehicles:
            v.aircraft.set_wind_ned(*self._wind)

    # ----------------------------------------------------------------- commands and setpoints
    def arm(self, i: int) -> CommandAck:
        return self.vehicle(i).arm()

    def disarm(self, i: int, force: bool = False) -> CommandAck:
        return self.vehicle(i).disarm(force)

    def takeoff(self, i: int, altitude_m: float | None = None) -> CommandAck:
        return self.vehicle(i).takeoff(altitude_m)

    def transition(self, i: int, to_fw: bool) -> CommandAck:
        return self.vehicle(i).transition(to_fw)

    def set_mode(self, i: int, mode: Mode) -> CommandAck:
        return self.vehicle(i).set_mode(mode)

    def set_attitude_target(self, i: int, q_wxyz: Quat, thrust: float) -> None:
        self.vehicle(i).set_attitude_target(q_wxyz, thrust)

    def set_position_target(self, i: int, position_ned: Vec3 | None = None, velocity_ned: Vec3 | None = None,
                            yaw: float | None = None) -> None:
        self.vehicle(i).set_position_target(position_ned, velocity_ned, yaw)

    def __repr__(self) -> str:
        return f"World(n={len(self)}, t={self.time_s:.3f}, dt={self._dt:.6g})"
