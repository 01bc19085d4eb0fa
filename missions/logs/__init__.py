"""Flight logs in a run directory, written as the flight goes and flushed at every sample:

* ``vehicle<i>.tlog`` per vehicle: MAVLink 2 frames as a ground station records them, each preceded by
  its 8-byte big-endian timestamp (µs since the Unix epoch); readable by pymavlink's ``mavutil`` and
  ``mavlogdump.py``. Frames: HEARTBEAT and EXTENDED_SYS_STATE (1 Hz), GLOBAL_POSITION_INT,
  LOCAL_POSITION_NED, ATTITUDE, VFR_HUD, ATTITUDE_TARGET (the setpoint sent), WIND_COV (the vehicle's
  own wind estimate, while it reports one), and during formation NAMED_VALUE_FLOAT ``es``, ``ec1``,
  ``ec2``, ``tau1``, ``tau2``. System id = vehicle + 1. Over MAVLink (``raw_tlog``) the frames as they
  went over the wire instead, the vehicle's own WIND_COV among them.
* ``log.csv``: one row per vehicle per sample (:data:`CSV_COLUMNS`; the wind flown and its source in
  ``wind_n_m_s``, ``wind_e_m_s``, ``wind_source``).
* ``events.log``: the mission sequence's events (the wind source of each vehicle among them).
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

Modules: :mod:`~missions.logs.files` (the run directory, whole writes, durable replace),
:mod:`~missions.logs.tlog`, :mod:`~missions.logs.csv`, :mod:`~missions.logs.summary` (status, metrics,
package versions), :mod:`~missions.logs.samples` (setpoints and guidance ticks as logged) and
:mod:`~missions.logs.flight_log` (:class:`FlightLog`, which writes them all).
"""

from missions.logs.csv import CSV_COLUMNS
from missions.logs.files import LogError, RunDirExistsError, prepare_run_dir
from missions.logs.flight_log import FlightLog
from missions.logs.samples import Setpoint, TickSample
from missions.logs.summary import SUMMARY_KEYS, Metrics, MetricsAccumulator, RunStatus, package_versions
from missions.logs.tlog import TlogWriter

__all__ = [
    "CSV_COLUMNS",
    "SUMMARY_KEYS",
    "FlightLog",
    "LogError",
    "Metrics",
    "MetricsAccumulator",
    "RunDirExistsError",
    "RunStatus",
    "Setpoint",
    "TickSample",
    "TlogWriter",
    "package_versions",
    "prepare_run_dir",
]
