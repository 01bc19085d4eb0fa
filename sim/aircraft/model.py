"""One JSBSim aircraft behind a narrow interface: initial conditions, stepping, a frozen state record,
normalized controls, wind and turbulence.

The wrapper composes ``jsbsim.FGFDMExec`` (it never subclasses it), loads models only from this
package's folder ``sim/aircraft/``, one sub-folder per model (or from an explicit ``models_dir``),
never from JSBSim's bundled data, and is silent: JSBSim's console output during construction and
loading is redirected at the file descriptor level into an anonymous in-memory file (shown only
inside error messages), and no output directives are used, so nothing is written to disk. Per-step
reads and writes go through cached property nodes.

Units are SI and angles radians unless a name says otherwise; JSBSim's feet are converted here.
"""

from __future__ import annotations

import ctypes
import io
import math
import os
import re
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsbsim

from autopilot.validation import is_finite_number, is_number, is_positive_number
from sim.errors import (
    AircraftError,
    AtmosphereError,
    ControlError,
    InitialConditionError,
    MalformedAircraftError,
    PhysicsStepError,
    UnknownAircraftError,
)

__all__ = ["MODELS_DIR", "Aircraft", "AircraftState", "InitialConditions", "available_models"]

MODELS_DIR = Path(__file__).resolve().parent  # sim/aircraft/: one folder per model beside this file
FT = 0.3048  # m per ft
_NAME_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\Z")
N_LIFT = 4  # the wrapper's contract: engines 0-3 lift rotors, engine 4 pusher
_GROUND_PRELOAD_M = 0.004  # start the skids this far into their springs so the rest settles at once

# MIL-F-8785C / MIL-HDBK-1797 turbulence models in JSBSim's atmosphere/turb-type
TURBULENCE_MODELS = {"none": 0, "milspec": 3, "tustin": 4}

_STATE_PROPS = (
    "simulation/sim-time-sec",
    "position/lat-geod-deg",
    "position/long-gc-deg",
    "position/h-sl-ft",
    "position/h-agl-ft",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/vt-fps",
    "accelerations/a-pilot-x-ft_sec2",  # EYEPOINT is at the CG in our models: specific force at CG
    "accelerations/a-pilot-y-ft_sec2",
    "accelerations/a-pilot-z-ft_sec2",
    "gear/wow",
)
_CONTROL_PROPS = (
    "fcs/aileron-cmd-norm",
    "fcs/elevator-cmd-norm",
    "fcs/rudder-cmd-norm",
    *(f"fcs/throttle-cmd-norm[{i}]" for i in range(N_LIFT + 1)),
)


@dataclass(frozen=True, slots=True)
class AircraftState:
    """A snapshot of one aircraft. Frames: NED (local level) and body FRD."""

    time_s: float
    lat_deg: float  # geodetic
    lon_deg: float
    alt_msl_m: float  # CG height above sea level
    alt_agl_m: float  # CG height above the ground (about 0.19 m at rest on the skids)
    vel_ned_m_s: tuple[float, float, float]  # inertial velocity over the ground
    quat_wxyz: tuple[float, float, float, float]  # body -> NED rotation, Hamilton convention
    euler_rad: tuple[float, float, float]  # roll, pitch, yaw (ZYX)
    rates_body_rad_s: tuple[float, float, float]  # p, q, r
    airspeed_m_s: float  # true airspeed
    accel_body_m_s2: tuple[float, float, float]  # specific force at the CG (what an IMU reads)
    on_ground: bool  # any skid in contact with the ground


@dataclass(frozen=True, slots=True)
class InitialConditions:
    """Where and how an aircraft starts. ``alt_agl_m=None`` rests it on its skids on the ground;
    otherwise it starts in the air, wings level, flying along ``heading_deg`` at ``airspeed_m_s``
    (relative to the air mass) with the given pitch angle (equal to the angle of attack: the flight
    path starts level)."""

    lat_deg: float = 0.0
    lon_deg: float = 0.0
    ground_alt_m: float = 0.0  # terrain height above sea level under the aircraft
    heading_deg: float = 0.0
    alt_agl_m: float | None = None
    airspeed_m_s: float = 0.0
    pitch_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "ground_alt_m", "heading_deg", "airspeed_m_s", "pitch_deg"):
            if not is_finite_number(getattr(self, name)):
                raise InitialConditionError(f"{name} must be a finite number, got {getattr(self, name)!r}")
        if self.alt_agl_m is not None and not is_positive_number(self.alt_agl_m):
            raise InitialConditionError(f"alt_agl_m must be > 0 or None, got {self.alt_agl_m!r}")
        if abs(self.lat_deg) > 90:
            raise InitialConditionError(f"lat_deg must be within [-90, 90], got {self.lat_deg}")
        if not -180 <= self.lon_deg <= 360:
            raise InitialConditionError(f"lon_deg must be within [-180, 360], got {self.lon_deg}")
        if self.airspeed_m_s < 0:
            raise InitialConditionError(f"airspeed_m_s must be >= 0, got {self.airspeed_m_s}")
        if self.alt_agl_m is None and self.airspeed_m_s != 0:
            raise InitialConditionError("an aircraft on the ground starts at rest: airspeed_m_s must be 0")
        if abs(self.pitch_deg) >= 90:
            raise InitialConditionError(f"pitch_deg must be within (-90, 90), got {self.pitch_deg}")


def available_models(models_dir: Path | str | None = None) -> list[str]:
    """Names of the model folders (``<name>/<name>.xml``) in ``models_dir``."""
    root = Path(models_dir) if models_dir is not None else MODELS_DIR
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file())


@contextmanager
def _captured_output() -> Iterator[list[str]]:
    """Capture everything printed while the block runs and append it to the yielded list.

    JSBSim prints through C++ streams, which the jsbsim module may route to Python's ``sys.stdout``
    or which reach fds 1/2 directly: both are redirected (Python streams into StringIO, the fds into
    an anonymous in-memory file, so nothing is written to disk)."""
    sys.stdout.flush()
    sys.stderr.flush()
    sink = os.memfd_create("jsbsim-console") if hasattr(os, "memfd_create") else None
    if sink is None:
        sink = os.open(os.devnull, os.O_RDWR)
    saved = os.dup(1), os.dup(2)
    text: list[str] = []
    py_out, py_err = io.StringIO(), io.StringIO()
    try:
        os.dup2(sink, 1)
        os.dup2(sink, 2)
        with redirect_stdout(py_out), redirect_stderr(py_err):
            yield text
    finally:
        _flush_c_stdio()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])
        try:
            os.lseek(sink, 0, os.SEEK_SET)
            text.append(os.read(sink, 1 << 16).decode(errors="replace"))
        except OSError:  # /dev/null fallback cannot be read back
            pass
        os.close(sink)
        text.append(py_out.getvalue() + py_err.getvalue())


def _flush_c_stdio() -> None:
    # C stdio buffers output to a non-tty; flush it into the sink before the fds are restored
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _tail(console: list[str], lines: int = 6) -> str:
    text = "".join(console).strip()
    useful = [ln.strip() for ln in text.splitlines() if ln.strip() and "JSBSim" not in ln]
    return ("; JSBSim said: " + " | ".join(useful[-lines:])) if useful else ""


class Aircraft:
    """One JSBSim instance of a project model.

    Engines 0-3 are the lift rotors (PX4 quad-X order: front-right, rear-left, front-left,
    rear-right), engine 4 the pusher. Instances share nothing; every call is deterministic.
    """

    def __init__(self, name: str = "quadplane", *, dt: float = 1 / 250,
                 ic: InitialConditions | None = None, models_dir: Path | str | None = None) -> None:
        if models_dir is not None and not isinstance(models_dir, str | os.PathLike):
            raise AircraftError(f"models_dir must be a path or None, got {type(models_dir).__name__}")
        root = Path(models_dir) if models_dir is not None else MODELS_DIR
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise UnknownAircraftError(f"aircraft name must be a plain folder name, got {name!r}")
        folder = root / name
        if not folder.is_dir():
            known = ", ".join(available_models(root)) or "none"
            raise UnknownAircraftError(f"unknown aircraft {name!r} in {root} (available: {known})")
        if not (folder / f"{name}.xml").is_file():
            raise MalformedAircraftError(f"aircraft folder {folder} has no {name}.xml")
        self.name = name
        self.folder = folder
        self._root = root
        self._dt = _checked_dt(dt)
        self._wind_setting = (0.0, 0.0, 0.0)
        self._turbulence_setting: tuple[str, float, int, int] | None = None
        self.reset(ic if ic is not None else InitialConditions())

    def _load(self) -> None:
        """A fresh JSBSim instance with the model loaded and the per-step nodes cached."""
        folder, name = self.folder, self.name
        with _captured_output() as console:
            jsbsim.FGJSBBase().debug_lvl = 0  # JSBSim-wide: no startup banner or model echo
            fdm = jsbsim.FGFDMExec(str(self._root), None)
            fdm.set_aircraft_path(str(self._root))
            fdm.set_engine_path(str(folder / "Engines"))
            fdm.set_systems_path(str(folder / "Systems"))
            try:
                loaded = fdm.load_model(name)
            except Exception as exc:  # JSBSim raises BaseError/RuntimeError subclasses on bad XML
                loaded = False
                console.append(f"{type(exc).__name__}: {exc}")
        if not loaded:
            raise MalformedAircraftError(f"JSBSim could not load {folder / (name + '.xml')}{_tail(console)}")
        pm = fdm.get_property_manager()
        n_engines = fdm.get_propulsion().get_num_engines()
        if n_engines != N_LIFT + 1:
            raise MalformedAircraftError(
                f"{name}: expected {N_LIFT} lift rotors + 1 pusher (5 engines), the model has {n_engines}")
        try:
            self._read = tuple(self._node(pm, p) for p in _STATE_PROPS)
            self._write = tuple(self._node(pm, p) for p in _CONTROL_PROPS)
            self._wind = tuple(self._node(pm, f"atmosphere/wind-{a}-fps") for a in ("north", "east", "down"))
        except KeyError as exc:
            raise MalformedAircraftError(f"{name}: missing property {exc.args[0]}") from None
        # JSBSim loads a model without <wingarea> or mass as zeros: no aerodynamics, no weight
        for prop, what in (("metrics/Sw-sqft", "wing area (<metrics><wingarea>)"),
                           ("inertia/mass-slugs", "mass (<mass_balance>)")):
            value = fdm[prop]
            if not is_positive_number(value):
                raise MalformedAircraftError(f"{name}: the model has no positive {what}, got {value!r}")
        self._fdm, self._pm = fdm, pm
        fdm.set_dt(self._dt)

    @staticmethod
    def _node(pm: Any, prop: str) -> Any:
        node = pm.get_node(prop)
        if node is None:
            raise KeyError(prop)
        return node

    # ----------------------------------------------------------------- time
    @property
    def dt(self) -> float:
        """Physics step (s); 1/250 by default. Must give at least 200 Hz."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        self._dt = _checked_dt(value)
        self._fdm.set_dt(self._dt)

    @property
    def time_s(self) -> float:
        return self._read[0].get_double_value()

    def step(self) -> None:
        """Advance the physics by one ``dt``."""
        self._fdm.run()

    def run(self, n: int) -> None:
        """Advance the physics by ``n`` steps with the controls held."""
        run = self._fdm.run
        for _ in range(n):
            run()

    # ----------------------------------------------------------------- initial conditions
    def reset(self, ic: InitialConditions) -> None:
        """Start over at ``ic``: a freshly loaded JSBSim instance (rotors stopped, time 0, controls
        zero) with this aircraft's wind and turbulence settings re-applied, so a reset aircraft
        replays exactly what a new one would."""
        if not isinstance(ic, InitialConditions):
            raise InitialConditionError(f"ic must be InitialConditions, got {type(ic).__name__}")
        self._load()
        fdm = self._fdm
        # run_ic() replaces the atmosphere's wind with the IC's: give the IC the wind (so the IC
        # airspeed is relative to the moving air) and set it again after the last run_ic()
        for axis, v in zip(("north", "east", "down"), self._wind_setting, strict=True):
            fdm[f"ic/vw-{axis}-fps"] = v / FT
        fdm["ic/lat-geod-deg"] = ic.lat_deg
        fdm["ic/long-gc-deg"] = ic.lon_deg
        fdm["ic/terrain-elevation-ft"] = ic.ground_alt_m / FT
        fdm["ic/p-rad_sec"] = fdm["ic/q-rad_sec"] = fdm["ic/r-rad_sec"] = 0.0
        # order matters: JSBSim re-derives the heading from the velocity when vt or beta change
        if ic.alt_agl_m is None:
            fdm["ic/vt-fps"] = 0.0
            fdm["ic/theta-deg"] = 0.0
            fdm["ic/phi-deg"] = 0.0
            fdm["ic/psi-true-deg"] = ic.heading_deg
            fdm["ic/h-agl-ft"] = 1.0 / FT
            self._run_ic()
            # lowest contact at 1 m CG height gives the CG height at which the skids just touch
            fdm["ic/h-agl-ft"] = 1.0 / FT - min(self._contact_agl_ft()) - _GROUND_PRELOAD_M / FT
        else:
            fdm["ic/h-agl-ft"] = ic.alt_agl_m / FT
            fdm["ic/vt-fps"] = ic.airspeed_m_s / FT
            fdm["ic/beta-deg"] = 0.0
            fdm["ic/gamma-deg"] = 0.0
            fdm["ic/alpha-deg"] = ic.pitch_deg
            fdm["ic/phi-deg"] = 0.0
            fdm["ic/psi-true-deg"] = ic.heading_deg
        self._run_ic()
        self.set_wind_ned(*self._wind_setting)
        # turbulence only after the last run_ic(): JSBSim's Tustin filter, stepped by run_ic() with
        # a zero time step, turns its state into NaN
        if self._turbulence_setting is not None:
            model, wind6, severity, seed = self._turbulence_setting
            self.set_turbulence(model, wind_at_6m_m_s=wind6, severity=severity, seed=seed)

    def _run_ic(self) -> None:
        if not self._fdm.run_ic():
            raise InitialConditionError("JSBSim rejected the initial conditions")

    def _contact_agl_ft(self) -> list[float]:
        # JSBSim names BOGEY contacts gear/unit[i] and STRUCTURE contacts contact/unit[i]
        n = self._fdm.get_ground_reactions().get_num_gear_units()
        heights = []
        for i in range(n):
            for prefix in ("gear", "contact"):
                node = self._pm.get_node(f"{prefix}/unit[{i}]/AGL-ft")
                if node is not None:
                    heights.append(node.get_double_value())
                    break
        if not heights:
            raise MalformedAircraftError(f"{self.name}: the model has no ground contacts")
        return heights

    # ----------------------------------------------------------------- state
    def state(self) -> AircraftState:
        """A frozen snapshot read through cached property nodes."""
        (t, lat, lon, hsl, hagl, vn, ve, vd, phi, theta, psi, p, q, r, vt, ax, ay, az, wow) = [
            node.get_double_value() for node in self._read]
        cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
        cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
        cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
        quat = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
        if quat[0] < 0:  # one sign for one attitude: w >= 0
            quat = (-quat[0], -quat[1], -quat[2], -quat[3])
        return AircraftState(
            time_s=t, lat_deg=lat, lon_deg=lon, alt_msl_m=hsl * FT, alt_agl_m=hagl * FT,
            vel_ned_m_s=(vn * FT, ve * FT, vd * FT), quat_wxyz=quat, euler_rad=(phi, theta, psi),
            rates_body_rad_s=(p, q, r), airspeed_m_s=vt * FT,
            accel_body_m_s2=(ax * FT, ay * FT, az * FT), on_ground=wow > 0.5,
        )

    def attitude_rates(self) -> tuple[float, float, float, float, float, float, float]:
        """``(roll, pitch, yaw, p, q, r, true airspeed m/s)`` without building a full state: the
        cheap read for attitude loops that run every few physics steps."""
        r = self._read
        return (r[8].get_double_value(), r[9].get_double_value(), r[10].get_double_value(),
                r[11].get_double_value(), r[12].get_double_value(), r[13].get_double_value(),
                r[14].get_double_value() * FT)

    # ----------------------------------------------------------------- controls
    def set_controls(self, aileron: float, elevator: float, rudder: float,
                     lift_throttles: Sequence[float], pusher_throttle: float) -> None:
        """Normalized commands, held until the next call.

        ``aileron``, ``elevator``, ``rudder`` in [-1, 1]; positive values give a positive body
        moment (roll right, pitch nose up, yaw nose right). ``lift_throttles`` (4 values, quad-X
        order) and ``pusher_throttle`` in [0, 1]. Values outside these ranges and non-finite values
        are refused with ``ControlError`` (nothing is written): clipping is the firmware's decision.
        """
        if type(lift_throttles) is tuple and len(lift_throttles) == N_LIFT:
            # fast path (every attitude step): plain floats within their ranges, written at once;
            # anything else (NaN fails the range tests) takes the checks below and their messages
            l0, l1, l2, l3 = lift_throttles
            if (type(aileron) is float and type(elevator) is float and type(rudder) is float
                    and type(l0) is float and type(l1) is float and type(l2) is float and type(l3) is float
                    and type(pusher_throttle) is float
                    and -1.0 <= aileron <= 1.0 and -1.0 <= elevator <= 1.0 and -1.0 <= rudder <= 1.0
                    and 0.0 <= l0 <= 1.0 and 0.0 <= l1 <= 1.0 and 0.0 <= l2 <= 1.0 and 0.0 <= l3 <= 1.0
                    and 0.0 <= pusher_throttle <= 1.0):
                w = self._write
                w[0].set_double_value(aileron)
                w[1].set_double_value(elevator)
                w[2].set_double_value(rudder)
                w[3].set_double_value(l0)
                w[4].set_double_value(l1)
                w[5].set_double_value(l2)
                w[6].set_double_value(l3)
                w[7].set_double_value(pusher_throttle)
                return
        try:
            n_lift = len(lift_throttles)
        except TypeError:
            raise ControlError(f"lift_throttles must be a sequence of {N_LIFT} numbers, "
                               f"got {type(lift_throttles).__name__}") from None
        if n_lift != N_LIFT:
            raise ControlError(f"lift_throttles must hold {N_LIFT} values, got {n_lift}")
        values = (aileron, elevator, rudder, *lift_throttles, pusher_throttle)
        for i, v in enumerate(values):
            lo = -1.0 if i < 3 else 0.0
            # type(v) is float: is_number's own fast path, inlined (this runs every attitude step)
            if not ((type(v) is float or is_number(v)) and lo <= v <= 1.0):  # NaN fails the range test
                raise ControlError(f"{_CONTROL_NAMES[i]} must be a finite number within [{lo:g}, 1], "
                                   f"got {v!r}")
        for node, v in zip(self._write, values, strict=True):
            node.set_double_value(v)

    def controls(self) -> tuple[float, ...]:
        """The commands last written: aileron, elevator, rudder, lift 0-3, pusher."""
        return tuple(node.get_double_value() for node in self._write)

    # ----------------------------------------------------------------- atmosphere
    def set_wind_ned(self, north_m_s: float, east_m_s: float, down_m_s: float = 0.0) -> None:
        """Steady wind: the velocity of the air mass in NED (m/s), i.e. the direction it blows to."""
        values = (north_m_s, east_m_s, down_m_s)
        for axis, v in zip(("north_m_s", "east_m_s", "down_m_s"), values, strict=True):
            if not is_finite_number(v):
                raise AtmosphereError(f"wind {axis} must be a finite number, got {v!r}")
        for node, v in zip(self._wind, values, strict=True):
            node.set_double_value(v / FT)
        self._wind_setting = (float(north_m_s), float(east_m_s), float(down_m_s))

    def wind_ned(self) -> tuple[float, float, float]:
        n, e, d = (node.get_double_value() * FT for node in self._wind)
        return (n, e, d)

    def set_turbulence(self, model: str = "milspec", *, wind_at_6m_m_s: float = 0.0,
                       severity: int = 0, seed: int = 0) -> None:
        """JSBSim's MIL-F-8785C turbulence: ``model`` in {'none', 'milspec', 'tustin'};
        ``wind_at_6m_m_s`` is the wind speed at 20 ft AGL that scales low-altitude intensity;
        ``severity`` 0-7 (0 off, 3 moderate, 5 severe) sets the high-altitude intensity; ``seed``
        makes the random sequence reproducible per instance."""
        if not isinstance(model, str) or model not in TURBULENCE_MODELS:
            raise AtmosphereError(f"turbulence model must be one of {sorted(TURBULENCE_MODELS)}, "
                                  f"got {model!r}")
        if not (is_finite_number(wind_at_6m_m_s) and wind_at_6m_m_s >= 0):
            raise AtmosphereError(f"wind_at_6m_m_s must be a finite number >= 0, got {wind_at_6m_m_s!r}")
        if not (isinstance(severity, int) and not isinstance(severity, bool) and 0 <= severity <= 7):
            raise AtmosphereError(f"severity must be an int within [0, 7], got {severity!r}")
        if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**31):
            raise AtmosphereError(f"seed must be an int within [0, 2**31), got {seed!r}")
        self._turbulence_setting = (model, float(wind_at_6m_m_s), severity, seed)
        fdm = self._fdm
        fdm["simulation/randomseed"] = seed
        fdm["atmosphere/turb-type"] = TURBULENCE_MODELS[model]
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = wind_at_6m_m_s / FT
        fdm["atmosphere/turbulence/milspec/severity"] = severity

    # ----------------------------------------------------------------- escape hatch
    def get_property(self, prop: str) -> float:
        """Read any JSBSim property (slow path, for diagnostics and measurements)."""
        try:
            return float(self._fdm[prop])
        except KeyError:
            raise AircraftError(f"{self.name} has no property {prop!r}") from None

    def __repr__(self) -> str:
        return f"Aircraft({self.name!r}, dt={self._dt:.6g}, t={self.time_s:.3f})"


def _checked_dt(value: float) -> float:
    if not (is_finite_number(value) and 0 < value <= 1 / 200):
        raise PhysicsStepError(f"dt must be a number in (0, 1/200] s (physics at >= 200 Hz), got {value!r}")
    return float(value)


_CONTROL_NAMES = ("aileron", "elevator", "rudder", *(f"lift_throttles[{i}]" for i in range(N_LIFT)),
                  "pusher_throttle")
