"""Every frame convention of the stack, in one place.

* **ENU** (the guidance layer, the paper's ``x3`` up): x east, y north, z up.
* **NED** (MAVLink local frames, PX4): x north, y east, z down. ``enu_to_ned`` and ``ned_to_enu`` are
  the same swap-and-negate (the map is its own inverse).
* **Heading / yaw** ``ψ`` (NED, PX4): from north, clockwise seen from above, in ``(-π, π]``. An ENU
  angle from east, counter-clockwise (the paper's ``atan2(ẏ, ẋ)``) is ``π/2 - ψ``.
* **Attitude**: aerospace Euler angles ZYX (yaw ψ, then pitch θ, then roll φ), body axes forward-
  right-down, as PX4. Quaternions are Hamilton, scalar first ``(w, x, y, z)`` as in MAVLink
  ``SET_ATTITUDE_TARGET.q``, rotating body vectors into NED.
* **Geodetic ↔ local NED**: :class:`LocalTangentPlane` linearises WGS-84 at a reference point
  (meridian and prime-vertical radii of curvature there); down is ``-(alt - ref_alt)`` like PX4's
  local frame. Round trips are exact; against exact ECEF geometry the horizontal error is
  ``≈ d² · tan(lat) / R`` (about 0.2 m at 1 km and 45°), fine for missions a few km wide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from .errors import NonFiniteError
from .validation import finite, param

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
ArrayOrVec = TypeVar("ArrayOrVec", np.ndarray, Vec3)
FloatOrArray = TypeVar("FloatOrArray", float, np.ndarray)  # one number, or an array of them

_TWO_PI = 2.0 * math.pi


def wrap_pi(angle: float) -> float:
    """Wrap an angle to ``(-π, π]`` (so ``wrap_pi(ψ_d - ψ)`` is the short way round)."""
    a = math.fmod(angle + math.pi, _TWO_PI)
    if a <= 0.0:
        a += _TWO_PI
    return a - math.pi


def enu_to_ned(v: ArrayOrVec) -> ArrayOrVec:
    """ENU → NED for one vector (tuple) or an array of shape ``(..., 3)``."""
    if isinstance(v, np.ndarray):
        return np.stack((v[..., 1], v[..., 0], -v[..., 2]), axis=-1)
    return (float(v[1]), float(v[0]), -float(v[2]))


def ned_to_enu(v: ArrayOrVec) -> ArrayOrVec:
    """NED → ENU (the same swap of x/y and sign of z)."""
    return enu_to_ned(v)


def heading_ned_from_enu_angle(angle_enu: float) -> float:
    """The paper's ENU angle (from east, counter-clockwise) as a NED heading (from north, clockwise)."""
    return wrap_pi(0.5 * math.pi - angle_enu)


def euler_to_quat(roll: float, pitch: float, yaw: float) -> Quat:
    """ZYX Euler angles (rad) → unit quaternion ``(w, x, y, z)``."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_euler(q: Quat) -> Vec3:
    """Quaternion ``(w, x, y, z)`` (normalised here) → ZYX Euler ``(roll, pitch, yaw)``.

    At pitch ±90° (gimbal lock) roll and yaw are not separable; the pitch argument is clamped so
    the result stays finite.
    """
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (n > 0.0 and math.isfinite(n)):
        raise NonFiniteError(f"q must be a finite non-zero quaternion, got {tuple(q)!r}")
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_conjugate(q: Quat) -> Quat:
    """Inverse rotation of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """Rotate a body-frame vector into NED with the unit quaternion ``q``."""
    w, x, y, z = q
    vx, vy, vz = v
    # v + 2 w (u × v) + 2 u × (u × v), u = (x, y, z)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def euler_rates_to_body_rates(roll: float, pitch: float, roll_dot: float, pitch_dot: float,
                              yaw_dot: float) -> Vec3:
    """ZYX Euler-angle rates → body rates ``(p, q, r)`` (rad/s)."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return (
        roll_dot - sp * yaw_dot,
        cr * pitch_dot + sr * cp * yaw_dot,
        -sr * pitch_dot + cr * cp * yaw_dot,
    )


def body_rates_to_euler_rates(roll: float, pitch: float, p: float, q: float, r: float) -> Vec3:
    """Body rates → ZYX Euler-angle rates; singular at pitch ±90° (cos θ is floored at 1e-6)."""
    sr, cr = math.sin(roll), math.cos(roll)
    cp = math.cos(pitch)
    cp = math.copysign(max(abs(cp), 1e-6), cp)
    tp = math.sin(pitch) / cp
    return (
        p + (q * sr + r * cr) * tp,
        q * cr - r * sr,
        (q * sr + r * cr) / cp,
    )


# WGS-84
WGS84_A = 6378137.0  # semi-major axis [m]
WGS84_E2 = 6.69437999014e-3  # first eccentricity squared [-]


@dataclass(frozen=True)
class LocalTangentPlane:
    """Geodetic (deg, deg, m AMSL) ↔ local NED (m) about a reference point (see module docstring).

    Works on floats or numpy arrays alike.
    """

    ref_lat_deg: float
    ref_lon_deg: float
    ref_alt_m: float = 0.0
    _m_per_rad_lat: float = field(init=False, repr=False)
    _m_per_rad_lon: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lat0 = param("LocalTangentPlane", "ref_lat_deg", self.ref_lat_deg, lo=-89.0, hi=89.0)
        param("LocalTangentPlane", "ref_lon_deg", self.ref_lon_deg, lo=-180.0, hi=180.0)
        param("LocalTangentPlane", "ref_alt_m", self.ref_alt_m, lo=-1e4, hi=1e5)
        s = math.sin(math.radians(lat0))
        k = 1.0 - WGS84_E2 * s * s
        meridian = WGS84_A * (1.0 - WGS84_E2) / k**1.5  # radius of curvature north-south
        prime_vertical = WGS84_A / math.sqrt(k)  # radius of curvature east-west
        object.__setattr__(self, "_m_per_rad_lat", meridian + self.ref_alt_m)
        object.__setattr__(
            self, "_m_per_rad_lon", (prime_vertical + self.ref_alt_m) * math.cos(math.radians(lat0))
        )

    def to_ned(self, lat_deg: FloatOrArray, lon_deg: FloatOrArray,
               alt_m: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray, FloatOrArray]:
        """Geodetic → local ``(north, east, down)`` in metres."""
        dlon = (lon_deg - self.ref_lon_deg + 180.0) % 360.0 - 180.0  # across the antimeridian
        north = math.radians(1.0) * (lat_deg - self.ref_lat_deg) * self._m_per_rad_lat
        east = math.radians(1.0) * dlon * self._m_per_rad_lon
        return north, east, -(alt_m - self.ref_alt_m)

    def to_geodetic(self, north: FloatOrArray, east: FloatOrArray,
                    down: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray, FloatOrArray]:
        """Local NED (m) → geodetic ``(lat_deg, lon_deg, alt_m)``; longitude wrapped to [-180, 180)."""
        lat = self.ref_lat_deg + math.degrees(1.0) * north / self._m_per_rad_lat
        lon = (self.ref_lon_deg + math.degrees(1.0) * east / self._m_per_rad_lon + 180.0) % 360.0 - 180.0
        return lat, lon, self.ref_alt_m - down


def check_finite_quat(name: str, q: Quat) -> Quat:
    """Return ``q`` as four finite floats (used by steppers that take quaternion measurements)."""
    return (finite(f"{name}[0]", q[0]), finite(f"{name}[1]", q[1]), finite(f"{name}[2]", q[2]),
            finite(f"{name}[3]", q[3]))
