"""Flight logs in a run directory, written as the flight goes and flushed at every sample:

* ``vehicle<i>.tlog`` per vehicle: MAVLink 2 frames as a ground station records them, each preceded by
  its 8-byte big-endian timestamp (µs since the Unix epoch); readable by pymavlink's ``mavutil`` and
  ``mavlogdump.py``. Frames: HEARTBEAT and EXTENDED_SYS_STATE (1 Hz), GLOBAL_POSITION_INT,
  LOCAL_POSITION_NED, ATTITUDE, VFR_HUD, ATTITUDE_TARGET (the setpoint sent), and during formation
  NAMED_VALUE_FLOAT ``es``, ``ec1``, ``ec2``, ``tau1``, ``tau2``. System id = vehicle + 1.
* ``log.csv``: one row per vehicle per sample (:data:`CSV_COLUMNS`).
* ``events.log``: the mission sequence's events.
* ``summary.json``: written when the run starts (``complete: false``), at every change of flight stage,
  when the formation phase starts, every ~10 s of flight, and at the end; an interrupted run leaves
  it with ``complete: false`` and ``status`` saying why.

Crash safety, SIGKILL included: ``log.csv``, ``events.log`` and the tlogs are written straight to the
OS (no user-space buffer) with one ``write`` per log sample (per event for ``events.log``) holding
whole rows, lines and frames only, so a process killed at any moment leaves whole rows, lines and
frames; ``summary.json`` is written to ``summary.json.tmp``, fsynced and renamed over the previous
one (:func:`os.replace`), so it is always a whole JSON document — a killed run's says
``complete: false``, ``status: running``.

An existing non-empty directory is refused (:class:`RunDirExistsError`), never overwritten.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import struct
import time
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.modes import MAV_TYPE_VTOL_STANDARD, Px4Mode, px4_mode_of
from guidance.obstacles import Obstacle, signed_distances
from missions.link import Telemetry

__all__ = [
    "CSV_COLUMNS",
    "SUMMARY_KEYS",
    "FlightLog",
    "LogError",
    "Metrics",
    "RunDirExistsError",
    "RunStatus",
    "Setpoint",
    "TickSample",
    "TlogWriter",
    "package_versions",
    "prepare_run_dir",
]

CSV_COLUMNS: tuple[str, ...] = (
    "time_s", "t_formation_s", "vehicle", "stage", "mode", "vtol_state", "armed",
    "north_m", "east_m", "down_m", "vn_m_s", "ve_m_s", "vd_m_s",
    "roll_deg", "pitch_deg", "yaw_deg", "airspeed_m_s", "lat_deg", "lon_deg", "alt_msl_m",
    "roll_sp_deg", "pitch_sp_deg", "yaw_sp_deg", "thrust_sp",
    "vx_cmd_m_s", "vy_cmd_m_s", "vz_cmd_m_s",  # the field's velocity χ̂^ph, ENU
    "x_m", "y_m", "z_m", "tau1", "tau2",  # ξ: position in the field's frame (ENU) and τ
    "es_x_m", "es_y_m", "es_z_m", "es_m", "ec1", "ec2",
)
SUMMARY_KEYS: tuple[str, ...] = (
    "mission", "mission_file", "field", "seed", "vehicles", "link", "status", "complete", "error",
    "packages", "sim_time_s", "wall_time_s", "real_time_factor", "formation_start_s",
    "formation_time_s", "metrics", "dropped", "tau_substep_limit_hits", "files", "mission_config",
)
_SUMMARY_EVERY_S = 10.0  # link time between summary rewrites


class LogError(ValueError):
    """A log was used wrongly (closed, bad vehicle index)."""


class RunDirExistsError(LogError):
    """The run directory exists and is not empty; it is never overwritten silently."""


class RunStatus(Enum):
    RUNNING = "running"
    COMPLETE = "complete"
    INTERRUPTED = "interrupted"  # Ctrl-C
    FAILED = "failed"  # an exception, or the mission ended without its vehicles


def prepare_run_dir(path: Path | str) -> Path:
    """Create ``path`` (parents too); refuse an existing non-empty one."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise RunDirExistsError(f"{p}: exists and is not a directory; choose another --out")
        if any(p.iterdir()):
            raise RunDirExistsError(f"{p}: exists and is not empty; it is never overwritten — "
                                    f"choose another --out or remove it")
    p.mkdir(parents=True, exist_ok=True)
    return p


_PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def _source_version() -> str:
    """dngvf's version when run from a source tree that is not installed (pyproject.toml)."""
    try:
        with _PYPROJECT.open("rb") as fh:
            version = tomllib.load(fh)["project"]["version"]
    except (OSError, KeyError, TypeError, tomllib.TOMLDecodeError):
        return "not installed"
    return f"{version} (source tree)"


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in ("dngvf", "numpy", "scipy", "jsbsim", "pymavlink", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = _source_version() if name == "dngvf" else "not installed"
    return out


# -- files written in whole pieces ----------------------------------------------------------------


class _WholeWrites:
    """A new file written with one ``os.write`` per :meth:`write` and no user-space buffer: what a
    killed process leaves on disk is exactly the pieces whose ``write`` returned (the kernel's page
    cache survives the process), so pieces that are whole rows, lines or frames stay whole."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd: int | None = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)

    @property
    def closed(self) -> bool:
        return self._fd is None

    def write(self, data: bytes) -> None:
        if self._fd is None:
            raise LogError(f"{self.path.name}: written after close")
        view = memoryview(data)
        while view:  # a regular file takes it in one call; a short write (disk full …) goes on
            view = view[os.write(self._fd, view):]

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)


# -- tlog ----------------------------------------------------------------------------------------


class TlogWriter:
    """One vehicle's ``.tlog``: MAVLink 2 frames from system ``sysid``, component 1 (autopilot).

    :meth:`write` queues a whole record (timestamp + frame); :meth:`flush` (and :meth:`close`) hands
    the queued records to the OS in one write, so the file only ever holds whole records."""

    def __init__(self, path: Path, sysid: int, epoch_s: float) -> None:
        self.path = path
        self._fh = _WholeWrites(path)
        self._pending: list[bytes] = []
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self._epoch_us = epoch_s * 1e6

    def write(self, time_s: float, msg: mavlink.MAVLink_message) -> None:
        if self._fh.closed:
            raise LogError(f"{self.path.name}: written after close")
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256  # pack() does not advance the sequence
        self._pending.append(struct.pack(">Q", int(self._epoch_us + time_s * 1e6)) + buf)

    def flush(self) -> None:
        if self._pending:
            data, self._pending = b"".join(self._pending), []
            self._fh.write(data)

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._fh.close()

    @property
    def mav(self) -> mavlink.MAVLink:
        return self._mav


# -- samples and metrics -------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Setpoint:
    """The attitude target last sent to a vehicle."""

    q_wxyz: tuple[float, float, float, float]
    thrust: float

    def euler_rad(self) -> tuple[float, float, float]:
        w, x, y, z = self.q_wxyz
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return roll, pitch, yaw


@dataclass(frozen=True, slots=True)
class TickSample:
    """Guidance terms of one vehicle at a guidance tick (field frame, ENU)."""

    position_enu_m: tuple[float, float, float]
    tau: tuple[float, float]
    e_s: tuple[float, float, float]
    e_c: tuple[float, float]
    velocity_cmd_enu: tuple[float, float, float]


@dataclass(frozen=True)
class Metrics:
    """Formation-phase figures; averages over ``window_s`` (seconds of formation flight)."""

    window_s: tuple[float, float] | None
    avg_es: float | None
    avg_ec1: float | None
    avg_ec2: float | None
    max_bank_deg: float | None
    min_airspeed_m_s: float | None
    min_distance_m: float | None
    min_distance_time_s: float | None
    min_distance_pair: tuple[int, int] | None
    min_distance_formation_m: float | None
    # with obstacles only: per vehicle, per obstacle the least signed distance (None: no telemetry)
    obstacle_names: tuple[str, ...] = ()
    obstacle_distances_m: tuple[tuple[float | None, ...], ...] = ()
    min_obstacle: tuple[float, int, str, float] | None = None  # distance, vehicle, obstacle, time

    def to_dict(self, window_asked: tuple[float, float]) -> dict[str, Any]:
        out: dict[str, Any] = {
            "avg_es": self.avg_es, "avg_ec1": self.avg_ec1, "avg_ec2": self.avg_ec2,
            "window_s": list(self.window_s) if self.window_s is not None else None,
            "window_asked_s": list(window_asked),
            "window": "time averages (trapezoidal) of mean‖e_s‖, mean|e_c1|, mean|e_c2| over the team "
                      "at the guidance ticks, window_s in seconds after the formation phase starts",
            "max_bank_deg": self.max_bank_deg, "min_airspeed_m_s": self.min_airspeed_m_s,
            "bank_airspeed_over": "formation phase, at the guidance ticks",
            "min_distance_m": self.min_distance_m, "min_distance_time_s": self.min_distance_time_s,
            "min_distance_pair": list(self.min_distance_pair) if self.min_distance_pair else None,
            "min_distance_formation_m": self.min_distance_formation_m,
            "min_distance_over": "whole flight (min_distance_m) and formation phase, CG to CG, sampled "
                                 "from telemetry at every log sample",
        }
        if self.obstacle_names:
            mo = self.min_obstacle
            out.update({
                "min_obstacle_distance_m": mo[0] if mo else None,
                "min_obstacle_vehicle": mo[1] if mo else None,
                "min_obstacle_name": mo[2] if mo else None,
                "min_obstacle_time_s": mo[3] if mo else None,
                "obstacle_distances_m": [dict(zip(self.obstacle_names, row, strict=True))
                                         for row in self.obstacle_distances_m],
                "obstacle_distance_over": "whole flight: signed distance (negative inside) of each "
                                          "vehicle's CG to each obstacle, from telemetry at every log "
                                          "sample and 8 points of the chord from the previous sample",
            })
        return out


class _MetricsAccumulator:
    _CHORD = np.linspace(0.0, 1.0, 9)[1:]  # points of the chord since a vehicle's previous sample

    def __init__(self, n: int = 0, obstacles: Sequence[Obstacle] = ()) -> None:
        self.obstacles = tuple(obstacles)
        self.obs_min = np.full((n, len(self.obstacles)), np.inf)
        self.obs_last: list[np.ndarray | None] = [None] * n
        self.min_obs: tuple[float, int, str, float] | None = None
        self.t: list[float] = []
        self.es: list[float] = []
        self.ec: list[tuple[float, float]] = []
        self.max_bank = -math.inf
        self.min_airspeed = math.inf
        self.min_dist = math.inf
        self.min_dist_t = math.nan
        self.min_pair: tuple[int, int] | None = None
        self.min_dist_form = math.inf

    def tick(self, t_form: float, samples: Sequence[TickSample], tels: Sequence[Telemetry]) -> None:
        if samples:
            self.t.append(t_form)
            self.es.append(float(np.mean([math.sqrt(sum(x * x for x in s.e_s)) for s in samples])))
            self.ec.append((float(np.mean([abs(s.e_c[0]) for s in samples])),
                            float(np.mean([abs(s.e_c[1]) for s in samples]))))
        for tel in tels:
            self.max_bank = max(self.max_bank, abs(math.degrees(tel.euler_rad[0])))
            self.min_airspeed = min(self.min_airspeed, tel.airspeed_m_s)

    def distances(self, time_s: float, tels: Sequence[Telemetry | None], formation: bool) -> None:
        idx = [i for i, t in enumerate(tels) if t is not None]
        if len(idx) < 2:
            return
        p = np.array([t.position_ned_m for t in tels if t is not None])  # in the order of idx
        d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
        d[np.diag_indices(len(idx))] = np.inf
        k = int(np.argmin(d))
        a, b = divmod(k, len(idx))
        dmin = float(d[a, b])
        if dmin < self.min_dist:
            self.min_dist, self.min_dist_t, self.min_pair = dmin, time_s, (idx[a], idx[b])
        if formation:
            self.min_dist_form = min(self.min_dist_form, dmin)

    def obstacle_distances(self, time_s: float, tels: Sequence[Telemetry | None]) -> None:
        """Least signed distance per vehicle and obstacle; between two samples along the chord (a
        0.2 s chord at 15 m/s strays ~5 cm from a 23 m-radius turn), so a pass between log samples
        is not missed (the distance is 1-Lipschitz: unsampled it could hide 1.5 m)."""
        if not self.obstacles:
            return
        for i, tel in enumerate(tels):
            if tel is None:
                self.obs_last[i] = None  # no chord across a telemetry gap
                continue
            n, e, d = tel.position_ned_m
            p = np.array([e, n, -d])  # NED → the mission's ENU frame, where the obstacles are
            last = self.obs_last[i]
            pts = p[None, :] if last is None else last + self._CHORD[:, None] * (p - last)
            self.obs_last[i] = p
            dmin = signed_distances(self.obstacles, pts).min(axis=1)
            np.minimum(self.obs_min[i], dmin, out=self.obs_min[i])
            j = int(np.argmin(dmin))
            if self.min_obs is None or dmin[j] < self.min_obs[0]:
                self.min_obs = (float(dmin[j]), i, self.obstacles[j].name, time_s)

    def result(self, window: tuple[float, float]) -> Metrics:
        def fin(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        avg_es = avg_ec1 = avg_ec2 = None
        win: tuple[float, float] | None = None
        if self.t:
            t = np.asarray(self.t)
            lo, hi = window
            sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
            if np.count_nonzero(sel) >= 2:
                ts = t[sel]
                span = ts[-1] - ts[0]
                es = np.asarray(self.es)[sel]
                ec = np.asarray(self.ec)[sel]

                def avg(y: np.ndarray) -> float:
                    return float(np.sum(0.5 * np.diff(ts) * (y[1:] + y[:-1])) / span)

                avg_es, avg_ec1, avg_ec2 = avg(es), avg(ec[:, 0]), avg(ec[:, 1])
                win = (float(ts[0]), float(ts[-1]))
        return Metrics(win, avg_es, avg_ec1, avg_ec2, fin(self.max_bank), fin(self.min_airspeed),
                       fin(self.min_dist), fin(self.min_dist_t), self.min_pair, fin(self.min_dist_form),
                       tuple(o.name for o in self.obstacles),
                       tuple(tuple(fin(x) for x in row) for row in self.obs_min), self.min_obs)


# -- the run log ---------------------------------------------------------------------------------


def _f(x: float | None, fmt: str = ".4f") -> str:
    return "" if x is None or not math.isfinite(x) else format(x, fmt)


_TICK_FIELDS = len(CSV_COLUMNS) - CSV_COLUMNS.index("vx_cmd_m_s")  # empty in a row without a tick


class FlightLog:
    """Every file of one run in ``out_dir`` (which :func:`prepare_run_dir` must accept)."""

    def __init__(self, out_dir: Path | str, *, n: int, header: dict[str, Any],
                 window: tuple[float, float], origin_alt_m: float = 0.0,
                 obstacles: Sequence[Obstacle] = ()) -> None:
        self.dir = prepare_run_dir(out_dir)
        self.n = n
        self._header = dict(header)
        self._window = window
        self._origin_alt = origin_alt_m
        self._wall0 = time.perf_counter()
        epoch = time.time()
        self._tlogs = [TlogWriter(self.dir / f"vehicle{i}.tlog", i + 1, epoch) for i in range(n)]
        self._csv_fh = _WholeWrites(self.dir / "log.csv")
        self._csv_rows = io.StringIO()  # a sample's rows, written to log.csv in one piece
        self._csv = csv.writer(self._csv_rows)
        self._csv.writerow(CSV_COLUMNS)
        self._flush_rows()
        self._events = _WholeWrites(self.dir / "events.log")
        self._stage: str | None = None
        self._acc = _MetricsAccumulator(n, obstacles)
        self._hb_next = [0.0] * n
        self._sim_time = 0.0
        self._formation_start: float | None = None
        self._dropped: list[tuple[int, float]] = []
        self._next_summary = _SUMMARY_EVERY_S
        self._closed = False
        self.status = RunStatus.RUNNING
        self.error = ""
        self.tau_substep_limit_hits = 0  # set by the runner: guidance ticks cut to max_tau_substeps
        self.write_summary()

    # ------------------------------------------------------------------ records
    def event(self, text: str) -> None:
        self._events.write((text + "\n").encode("utf-8"))  # whole lines, one write each

    def _flush_rows(self) -> None:
        data = self._csv_rows.getvalue()
        self._csv_rows.seek(0)
        self._csv_rows.truncate()
        if data:
            self._csv_fh.write(data.encode("utf-8"))

    def dropped(self, vehicle: int, time_s: float) -> None:
        self._dropped.append((vehicle, time_s))

    def sample(self, time_s: float, stage: str, tels: Sequence[Telemetry | None],
               setpoints: Sequence[Setpoint | None],
               ticks: dict[int, TickSample] | None = None, t_formation: float | None = None) -> None:
        """One log instant: a row per vehicle with telemetry, its tlog frames; ``ticks`` (guidance
        terms by vehicle) and ``t_formation`` (seconds since the formation phase started) only at
        guidance ticks, which also feed the metrics."""
        if self._closed:
            raise LogError("the log is closed")
        if len(tels) != self.n or len(setpoints) != self.n:
            raise LogError(f"expected {self.n} telemetry and setpoint entries")
        self._sim_time = time_s
        t_form: float | None = None
        checkpoint = time_s >= self._next_summary or stage != self._stage
        if ticks is not None:
            t_form = time_s if t_formation is None else t_formation
            if self._formation_start is None:
                self._formation_start = time_s - t_form
                checkpoint = True
            present = [t for t in (tels[i] for i in ticks) if t is not None]
            self._acc.tick(t_form, list(ticks.values()), present)
        self._acc.distances(time_s, tels, ticks is not None)
        self._acc.obstacle_distances(time_s, tels)
        for i, (tel, sp) in enumerate(zip(tels, setpoints, strict=True)):
            if tel is None:
                continue
            tk = ticks.get(i) if ticks is not None else None
            self._row(time_s, t_form, i, stage, tel, sp, tk)
            self._tlog(i, time_s, tel, sp, tk)
        self._flush_rows()
        for w in self._tlogs:
            w.flush()
        if checkpoint:  # every ~10 s, at each new stage and when the formation phase starts
            self._stage = stage
            self._next_summary = time_s + _SUMMARY_EVERY_S
            self.write_summary()

    def _row(self, t: float, t_form: float | None, i: int, stage: str, tel: Telemetry,
             sp: Setpoint | None, tk: TickSample | None) -> None:
        n, e, d = tel.position_ned_m
        vn, ve, vd = tel.velocity_ned_m_s
        r, p, y = (math.degrees(a) for a in tel.euler_rad)
        row = [_f(t, ".3f"), _f(t_form, ".3f"), str(i), stage,
               tel.mode.name if tel.mode is not None else "OTHER", tel.vtol_state.name, str(int(tel.armed)),
               _f(n), _f(e), _f(d), _f(vn), _f(ve), _f(vd), _f(r), _f(p), _f(y), _f(tel.airspeed_m_s),
               _f(tel.lat_deg, ".8f"), _f(tel.lon_deg, ".8f"), _f(tel.alt_msl_m)]
        if sp is not None:
            sr, spp, sy = (math.degrees(a) for a in sp.euler_rad())
            row += [_f(sr), _f(spp), _f(sy), _f(sp.thrust)]
        else:
            row += [""] * 4
        if tk is not None:
            es = math.sqrt(sum(x * x for x in tk.e_s))
            row += [_f(x) for x in tk.velocity_cmd_enu] + [_f(x) for x in tk.position_enu_m]
            row += [_f(x, ".6f") for x in tk.tau] + [_f(x) for x in tk.e_s] + [_f(es)]
            row += [_f(x, ".9g") for x in tk.e_c]  # e_c decays to 1e-12: significant digits
        else:
            row += [""] * _TICK_FIELDS
        if len(row) != len(CSV_COLUMNS):
            raise AssertionError(f"log.csv row of {len(row)} fields for {len(CSV_COLUMNS)} columns")
        self._csv.writerow(row)

    def _tlog(self, i: int, t: float, tel: Telemetry, sp: Setpoint | None, tk: TickSample | None) -> None:
        w = self._tlogs[i]
        mav = w.mav
        ms = int(t * 1000) & 0xFFFFFFFF
        if t >= self._hb_next[i]:
            self._hb_next[i] = t + 1.0
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if tel.armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            px4 = px4_mode_of(tel.mode) if tel.mode is not None else Px4Mode.AUTO_LOITER
            state = mavlink.MAV_STATE_ACTIVE if tel.armed else mavlink.MAV_STATE_STANDBY
            w.write(t, mav.heartbeat_encode(MAV_TYPE_VTOL_STANDARD, mavlink.MAV_AUTOPILOT_PX4,
                                            base, px4.custom_mode, state))
            w.write(t, mav.extended_sys_state_encode(tel.vtol_state.value, tel.landed_state.value))
        n, e, d = tel.position_ned_m
        vn, ve, vd = tel.velocity_ned_m_s
        roll, pitch, yaw = tel.euler_rad
        hdg = math.degrees(yaw) % 360.0
        w.write(t, mav.global_position_int_encode(
            ms, round(tel.lat_deg * 1e7), round(tel.lon_deg * 1e7),
            round(tel.alt_msl_m * 1000),
            round(-d * 1000), _clip16(vn * 100), _clip16(ve * 100), _clip16(vd * 100),
            round(hdg * 100) % 36000))
        w.write(t, mav.local_position_ned_encode(ms, n, e, d, vn, ve, vd))
        w.write(t, mav.attitude_encode(ms, roll, pitch, yaw, 0.0, 0.0, 0.0))
        thr = round(100 * sp.thrust) if sp is not None else 0
        w.write(t, mav.vfr_hud_encode(tel.airspeed_m_s, math.hypot(vn, ve), round(hdg) % 360,
                                      max(0, min(100, thr)), tel.alt_msl_m, -vd))
        if sp is not None:
            w.write(t, mav.attitude_target_encode(ms, 0b0000_0111, sp.q_wxyz, 0.0, 0.0, 0.0, sp.thrust))
        if tk is not None:
            es = math.sqrt(sum(x * x for x in tk.e_s))
            for name, val in (("es", es), ("ec1", tk.e_c[0]), ("ec2", tk.e_c[1]), ("tau1", tk.tau[0]),
                              ("tau2", tk.tau[1])):
                w.write(t, mav.named_value_float_encode(ms, name.encode(), float(val)))

    # ------------------------------------------------------------------ summary
    @property
    def wall_time_s(self) -> float:
        return time.perf_counter() - self._wall0

    def metrics(self) -> Metrics:
        return self._acc.result(self._window)

    def summary(self) -> dict[str, Any]:
        wall = self.wall_time_s
        fs = self._formation_start
        out: dict[str, Any] = dict(self._header)
        out.update({
            "status": self.status.value,
            "complete": self.status is RunStatus.COMPLETE,
            "error": self.error or None,
            "packages": package_versions(),
            "sim_time_s": self._sim_time,
            "wall_time_s": wall,
            "real_time_factor": self._sim_time / wall if wall > 0 else None,
            "formation_start_s": fs,
            "formation_time_s": (self._sim_time - fs) if fs is not None else 0.0,
            "metrics": self.metrics().to_dict(self._window),
            "dropped": [list(d) for d in self._dropped],
            "tau_substep_limit_hits": self.tau_substep_limit_hits,
            "files": sorted(["log.csv", "events.log", "summary.json",
                             *(w.path.name for w in self._tlogs)]),
        })
        return {k: out.get(k) for k in SUMMARY_KEYS} | {k: v for k, v in out.items() if k not in SUMMARY_KEYS}

    def write_summary(self) -> None:
        """Write ``summary.json`` durably: a temporary file, fsynced, renamed over the old one (never a
        half-written summary, even if the process is killed), and the directory fsynced."""
        data = (json.dumps(self.summary(), indent=2, allow_nan=False) + "\n").encode("utf-8")
        tmp = self.dir / "summary.json.tmp"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, self.dir / "summary.json")
        _fsync_dir(self.dir)

    def close(self, status: RunStatus, error: str = "") -> dict[str, Any]:
        """Final summary (``complete`` only for :attr:`RunStatus.COMPLETE`) and close every file."""
        if self._closed:
            return json.loads((self.dir / "summary.json").read_text(encoding="utf-8"))
        self.status, self.error = status, error
        for w in self._tlogs:
            w.close()
        self._flush_rows()  # rows of a sample an exception cut short
        self._csv_fh.close()
        self._events.close()
        self._closed = True
        self.write_summary()
        return self.summary()

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if exc_type is None:
            self.close(RunStatus.COMPLETE)
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close(RunStatus.INTERRUPTED, "interrupted (Ctrl-C)")
        else:
            self.close(RunStatus.FAILED, f"{exc_type.__name__}: {exc}")


def _fsync_dir(path: Path) -> None:
    """Make a rename in ``path`` durable (where directories can be opened: not on Windows)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a directory; the rename itself is still atomic
    finally:
        os.close(fd)


def _clip16(x: float) -> int:
    return max(-32768, min(32767, round(x)))
