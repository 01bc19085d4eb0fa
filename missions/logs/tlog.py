"""``vehicle<i>.tlog``: MAVLink 2 frames as a ground station records them, each preceded by its 8-byte
big-endian timestamp (µs since the Unix epoch); readable by pymavlink's ``mavutil`` and
``mavlogdump.py``."""

from __future__ import annotations

import math
import struct
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from autopilot.modes import MAV_TYPE_VTOL_STANDARD, Px4Mode, px4_mode_of
from autopilot.wire import clamp_i16
from missions.link.base import Telemetry
from missions.logs.files import LogError, WholeWrites
from missions.logs.samples import Setpoint, TickSample

__all__ = ["TlogWriter"]


class TlogWriter:
    """One vehicle's ``.tlog``: MAVLink 2 frames from system ``sysid``, component 1 (autopilot).

    :meth:`write` queues a whole record (timestamp + frame); :meth:`flush` (and :meth:`close`) hands
    the queued records to the OS in one write, so the file only ever holds whole records."""

    def __init__(self, path: Path, sysid: int, epoch_s: float) -> None:
        self.path = path
        self._fh = WholeWrites(path)
        self._pending: list[bytes] = []
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self._epoch_us = epoch_s * 1e6
        self._hb_next = 0.0  # link time of the next HEARTBEAT and EXTENDED_SYS_STATE (1 Hz)

    def write(self, time_s: float, msg: mavlink.MAVLink_message) -> None:
        if self._fh.closed:
            raise LogError(f"{self.path.name}: written after close")
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256  # pack() does not advance the sequence
        self._pending.append(struct.pack(">Q", int(self._epoch_us + time_s * 1e6)) + buf)

    def write_frame(self, epoch_s: float, frame: bytes) -> None:
        """Queue one frame as it went over the wire, stamped ``epoch_s`` (wall, Unix seconds)."""
        if self._fh.closed:
            raise LogError(f"{self.path.name}: written after close")
        self._pending.append(struct.pack(">Q", int(epoch_s * 1e6)) + bytes(frame))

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

    def record(self, t: float, tel: Telemetry, sp: Setpoint | None, tk: TickSample | None) -> None:
        """Queue one log sample's frames: HEARTBEAT and EXTENDED_SYS_STATE (1 Hz), GLOBAL_POSITION_INT,
        LOCAL_POSITION_NED, ATTITUDE, VFR_HUD, ATTITUDE_TARGET (the setpoint ``sp`` sent), WIND_COV
        (the vehicle's own wind estimate, when it reports one: as PX4 sends it, wind_z, var_vert and
        the accuracies 0; var_horiz 0 too, the telemetry carries no variance) and, at a guidance tick
        ``tk``, NAMED_VALUE_FLOAT ``es``, ``ec1``, ``ec2``, ``tau1``, ``tau2``."""
        mav = self._mav
        ms = int(t * 1000) & 0xFFFFFFFF
        if t >= self._hb_next:
            self._hb_next = t + 1.0
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if tel.armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            px4 = px4_mode_of(tel.mode) if tel.mode is not None else Px4Mode.AUTO_LOITER
            state = mavlink.MAV_STATE_ACTIVE if tel.armed else mavlink.MAV_STATE_STANDBY
            self.write(t, mav.heartbeat_encode(MAV_TYPE_VTOL_STANDARD, mavlink.MAV_AUTOPILOT_PX4,
                                               base, px4.custom_mode, state))
            self.write(t, mav.extended_sys_state_encode(tel.vtol_state.value, tel.landed_state.value))
        n, e, d = tel.position_ned_m
        vn, ve, vd = tel.velocity_ned_m_s
        roll, pitch, yaw = tel.euler_rad
        hdg = math.degrees(yaw) % 360.0
        self.write(t, mav.global_position_int_encode(
            ms, round(tel.lat_deg * 1e7), round(tel.lon_deg * 1e7),
            round(tel.alt_msl_m * 1000),
            round(-d * 1000), clamp_i16(vn * 100), clamp_i16(ve * 100), clamp_i16(vd * 100),
            round(hdg * 100) % 36000))
        self.write(t, mav.local_position_ned_encode(ms, n, e, d, vn, ve, vd))
        self.write(t, mav.attitude_encode(ms, roll, pitch, yaw, 0.0, 0.0, 0.0))
        thr = round(100 * sp.thrust) if sp is not None else 0
        self.write(t, mav.vfr_hud_encode(tel.airspeed_m_s, math.hypot(vn, ve), round(hdg) % 360,
                                         max(0, min(100, thr)), tel.alt_msl_m, -vd))
        if sp is not None:
            self.write(t, mav.attitude_target_encode(ms, 0b0000_0111, sp.q_wxyz, 0.0, 0.0, 0.0, sp.thrust))
        if tel.wind_ned_m_s is not None:
            wn, we, _ = tel.wind_ned_m_s
            self.write(t, mav.wind_cov_encode(int(t * 1e6), wn, we, 0.0, 0.0, 0.0, tel.alt_msl_m, 0.0, 0.0))
        if tk is not None:
            for name, val in (("es", tk.e_s_norm), ("ec1", tk.e_c[0]), ("ec2", tk.e_c[1]),
                              ("tau1", tk.tau[0]), ("tau2", tk.tau[1])):
                self.write(t, mav.named_value_float_encode(ms, name.encode(), float(val)))

