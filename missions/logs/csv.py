"""``log.csv``: one row per vehicle per log sample (:data:`CSV_COLUMNS`), a sample's rows handed to
the OS in one write so that the file only ever holds whole rows."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from missions.link.base import Telemetry
from missions.logs.files import WholeWrites
from missions.logs.samples import Setpoint, TickSample

__all__ = ["CSV_COLUMNS", "CsvLog", "team_surface_error"]

CSV_COLUMNS: tuple[str, ...] = (
    "time_s", "t_formation_s", "vehicle", "stage", "mode", "vtol_state", "armed",
    "north_m", "east_m", "down_m", "vn_m_s", "ve_m_s", "vd_m_s",
    "roll_deg", "pitch_deg", "yaw_deg", "airspeed_m_s", "lat_deg", "lon_deg", "alt_msl_m",
    "roll_sp_deg", "pitch_sp_deg", "yaw_sp_deg", "thrust_sp",
    "wind_n_m_s", "wind_e_m_s", "wind_source",  # the wind estimate in use (see CsvLog.row)
    "vx_cmd_m_s", "vy_cmd_m_s", "vz_cmd_m_s",  # the field's velocity χ̂^ph, ENU
    "x_m", "y_m", "z_m", "tau1", "tau2",  # ξ: position in the field's frame (ENU) and τ
    "es_x_m", "es_y_m", "es_z_m", "es_m", "ec1", "ec2",
)
_TICK_FIELDS = len(CSV_COLUMNS) - CSV_COLUMNS.index("vx_cmd_m_s")  # empty in a row without a tick


def team_surface_error(path: Path) -> tuple[list[float], list[float]]:
    """From a run's ``log.csv``: the formation time of each guidance tick and the team's mean ‖e_s‖
    there (over the vehicles in the team at that tick), in time order."""
    es: dict[float, list[float]] = {}
    with Path(path).open(newline="") as fh:
        for r in csv.DictReader(fh):
            if r["t_formation_s"] and r["es_m"]:
                es.setdefault(float(r["t_formation_s"]), []).append(float(r["es_m"]))
    times = sorted(es)
    return times, [math.fsum(es[t]) / len(es[t]) for t in times]


def _f(x: float | None, fmt: str = ".4f") -> str:
    return "" if x is None or not math.isfinite(x) else format(x, fmt)


class CsvLog:
    """``log.csv`` at ``path``: the header at once, then :meth:`row` queues rows and :meth:`flush`
    writes the queued ones in one piece."""

    def __init__(self, path: Path) -> None:
        self._fh = WholeWrites(path)
        self._rows = io.StringIO()  # a sample's rows, written to log.csv in one piece
        self._csv = csv.writer(self._rows)
        self._csv.writerow(CSV_COLUMNS)
        self.flush()

    def flush(self) -> None:
        data = self._rows.getvalue()
        self._rows.seek(0)
        self._rows.truncate()
        if data:
            self._fh.write(data.encode("utf-8"))

    def close(self) -> None:
        self.flush()  # rows of a sample an exception cut short
        self._fh.close()

    def row(self, t: float, t_form: float | None, i: int, stage: str, tel: Telemetry,
            sp: Setpoint | None, tk: TickSample | None) -> None:
        """Queue vehicle ``i``'s row at link time ``t`` (``t_form``: seconds of formation flight).

        The wind columns: at a guidance tick of a wind-aware plan, the wind the client flew the vehicle
        with and its source (``vehicle``: the vehicle's own estimate, ``client``: the client's wind
        triangle); in any other row the vehicle's own estimate if it reports one (``vehicle``); else
        empty."""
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
        if tk is not None and tk.wind_ned is not None:
            row += [_f(tk.wind_ned[0]), _f(tk.wind_ned[1]), tk.wind_source]
        elif tel.wind_ned_m_s is not None:
            row += [_f(tel.wind_ned_m_s[0]), _f(tel.wind_ned_m_s[1]), "vehicle"]
        else:
            row += [""] * 3
        if tk is not None:
            row += [_f(x) for x in tk.velocity_cmd_enu] + [_f(x) for x in tk.position_enu_m]
            row += [_f(x, ".6f") for x in tk.tau] + [_f(x) for x in tk.e_s] + [_f(tk.e_s_norm)]
            row += [_f(x, ".9g") for x in tk.e_c]  # e_c decays to 1e-12: significant digits
        else:
            row += [""] * _TICK_FIELDS
        if len(row) != len(CSV_COLUMNS):
            raise AssertionError(f"log.csv row of {len(row)} fields for {len(CSV_COLUMNS)} columns")
        self._csv.writerow(row)
