"""``summary.json``: what a run was (mission, packages), how it stands (:class:`RunStatus`) and its
formation-phase :class:`Metrics`, gathered by :class:`MetricsAccumulator`; always a whole JSON
document (:func:`write_summary`)."""

from __future__ import annotations

import json
import math
import platform
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from guidance.obstacles import Obstacle, signed_distances
from missions.link.base import Telemetry
from missions.logs.files import replace_durably
from missions.logs.samples import TickSample

__all__ = [
    "SUMMARY_KEYS",
    "Metrics",
    "MetricsAccumulator",
    "RunStatus",
    "ordered_summary",
    "package_versions",
    "write_summary",
]

SUMMARY_KEYS: tuple[str, ...] = (
    "mission", "mission_file", "field", "seed", "vehicles", "link", "status", "complete", "error",
    "packages", "sim_time_s", "wall_time_s", "real_time_factor", "formation_start_s",
    "formation_time_s", "metrics", "dropped", "faults", "fault_packets", "tau_substep_limit_hits",
    "vehicle_params", "tlog", "files",
    "mission_config",
)


class RunStatus(Enum):
    RUNNING = "running"
    COMPLETE = "complete"
    PARTIAL = "partial"  # flown to its end, but without every vehicle it started with (``dropped``)
    INTERRUPTED = "interrupted"  # Ctrl-C
    FAILED = "failed"  # an exception, or the mission ended without its vehicles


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


@dataclass(frozen=True)
class Metrics:
    """Formation-phase figures; averages over ``window_s`` (seconds of formation flight)."""

    window_s: tuple[float, float] | None
    avg_es: float | None
    avg_ec1: float | None
    avg_ec2: float | None
    max_bank_deg: float | None
    min_airspeed_m_s: float | None
    min_separation_m: float | None  # whole flight
    min_separation_time_s: float | None
    min_separation_pair: tuple[int, int] | None
    min_separation_formation_m: float | None  # from the window's start (settle_s) on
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
            "min_separation_m": self.min_separation_m,
            "min_separation_time_s": self.min_separation_time_s,
            "min_separation_pair": list(self.min_separation_pair) if self.min_separation_pair else None,
            "min_separation_formation_m": self.min_separation_formation_m,
            "min_separation_over": "CG to CG, every pair, from telemetry at every log sample: the whole "
                                   "flight (min_separation_m, its time and pair) and the formation "
                                   "flight after the settle time (min_separation_formation_m)",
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


class MetricsAccumulator:
    """The figures of :class:`Metrics`, gathered sample by sample for ``n`` vehicles."""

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
        self.form_dist: list[tuple[float, float]] = []  # (formation time, least distance) per sample

    def tick(self, t_form: float, samples: Sequence[TickSample], tels: Sequence[Telemetry]) -> None:
        if samples:
            self.t.append(t_form)
            self.es.append(float(np.mean([s.e_s_norm for s in samples])))
            self.ec.append((float(np.mean([abs(s.e_c[0]) for s in samples])),
                            float(np.mean([abs(s.e_c[1]) for s in samples]))))
        for tel in tels:
            self.max_bank = max(self.max_bank, abs(math.degrees(tel.euler_rad[0])))
            self.min_airspeed = min(self.min_airspeed, tel.airspeed_m_s)

    def distances(self, time_s: float, tels: Sequence[Telemetry | None], t_form: float | None) -> None:
        """The least CG-to-CG distance of the sample at link time ``time_s`` (``t_form``: its formation
        time, None before the formation phase)."""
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
        if t_form is not None:
            self.form_dist.append((t_form, dmin))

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
                       fin(self.min_dist), fin(self.min_dist_t), self.min_pair,
                       fin(min((d for t, d in self.form_dist if t >= window[0] - 1e-9), default=math.inf)),
                       tuple(o.name for o in self.obstacles),
                       tuple(tuple(fin(x) for x in row) for row in self.obs_min), self.min_obs)


def ordered_summary(out: dict[str, Any]) -> dict[str, Any]:
    """``out`` with the keys of :data:`SUMMARY_KEYS` first, in that order (missing ones None)."""
    return {k: out.get(k) for k in SUMMARY_KEYS} | {k: v for k, v in out.items() if k not in SUMMARY_KEYS}


def write_summary(run_dir: Path, summary: dict[str, Any]) -> None:
    """Write ``run_dir/summary.json`` durably (:func:`~missions.logs.files.replace_durably`)."""
    data = (json.dumps(summary, indent=2, allow_nan=False) + "\n").encode("utf-8")
    replace_durably(run_dir / "summary.json", data)
