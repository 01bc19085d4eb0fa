"""Measure the quadplane's envelope with the project's ``Aircraft`` wrapper and print the README table.

Every figure is flown, not computed: a small PD/PI autopilot written here (no dependency on
``autopilot/``) holds altitude, airspeed and bank while the averages are taken.

    PYTHONPATH=. python bench/measure_quadplane.py    (or with the package installed)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.aircraft import Aircraft, InitialConditions

G = 9.80665
RHO = 1.225
HOVER_ALT = 50.0


@dataclass
class Hold:
    """Wings-level or banked hold: pitch tracks altitude (or airspeed when ``throttle`` is fixed),
    the pusher tracks airspeed, aileron tracks bank, rudder damps yaw rate."""

    airspeed: float
    alt: float | None = None
    bank_deg: float = 0.0
    throttle: float | None = None
    _i_thr: float = 0.3
    _i_pitch: float = 0.04

    def __call__(self, ac: Aircraft, dt: float) -> tuple[float, float]:
        s = ac.state()
        phi, theta, _ = s.euler_rad
        p, q, r = s.rates_body_rad_s
        vd = s.vel_ned_m_s[2]
        ev = self.airspeed - s.airspeed_m_s
        if self.throttle is None:  # altitude by pitch, airspeed by throttle
            assert self.alt is not None
            climb_ref = float(np.clip(0.5 * (self.alt - s.alt_agl_m), -3, 3))
            err = (climb_ref + vd) / max(s.airspeed_m_s, 5.0)
            self._i_pitch += 0.3 * err * dt
            theta_ref = self._i_pitch + 1.0 * err
            self._i_thr = float(np.clip(self._i_thr + 0.05 * ev * dt, 0, 1))
            thr = float(np.clip(self._i_thr + 0.1 * ev, 0, 1))
        else:  # airspeed by pitch at fixed throttle (climb)
            self._i_pitch = float(np.clip(self._i_pitch - 0.02 * ev * dt, -0.5, 0.5))
            theta_ref = self._i_pitch - 0.05 * ev
            thr = self.throttle
        phi_ref = math.radians(self.bank_deg)
        # turn coordination: pitch up by the extra load factor's share
        theta_ref += (1 / max(math.cos(phi), 0.3) - 1) * 0.06
        elev = float(np.clip(2.5 * (theta_ref - theta) - 0.4 * q, -1, 1))
        ail = float(np.clip(1.5 * (phi_ref - phi) - 0.2 * p, -1, 1))
        r_ref = G / max(s.airspeed_m_s, 5.0) * math.sin(phi)  # coordinated turn yaw rate
        rud = float(np.clip(1.0 * (r_ref - r), -1, 1))
        ac.set_controls(ail, elev, rud, [0.0] * 4, thr)
        return elev, thr


def cruise(airspeed: float, seconds: float = 60.0, bank_deg: float = 0.0, throttle: float | None = None,
           alt: float = 100.0) -> dict[str, float]:
    v0 = max(airspeed, 13.0)  # slow flight is entered from 13 m/s with a 20 s ramp
    ac = Aircraft(ic=InitialConditions(alt_agl_m=alt, airspeed_m_s=v0, pitch_deg=_alpha_guess(v0)))
    hold = Hold(v0, alt=alt, bank_deg=bank_deg, throttle=throttle, _i_thr=0.6)
    hold._i_pitch = math.radians(_alpha_guess(v0))
    n = round(seconds / ac.dt)
    log = np.empty((n, 7))
    for k in range(n):
        hold.airspeed = v0 + (airspeed - v0) * min(1.0, k * ac.dt / 20.0)
        elev, thr = hold(ac, ac.dt)
        ac.step()
        s = ac.state()
        log[k] = (s.time_s, s.alt_agl_m, s.airspeed_m_s, -s.vel_ned_m_s[2], elev, thr,
                  ac.get_property("aero/alpha-rad"))
    tail = log[log[:, 0] > seconds - 20]
    return {"alt_err_max": float(np.abs(tail[:, 1] - alt).max()), "v": float(tail[:, 2].mean()),
            "v_err_max": float(np.abs(tail[:, 2] - airspeed).max()), "climb": float(tail[:, 3].mean()),
            "elevator": float(tail[:, 4].mean()), "throttle": float(tail[:, 5].mean()),
            "alpha_deg": math.degrees(float(tail[:, 6].mean())),
            "roll_deg": math.degrees(ac.state().euler_rad[0])}


def _alpha_guess(v: float) -> float:
    cl = 2 * 4.0 * G / (RHO * v * v * 0.5)
    return math.degrees((cl - 0.257) / 5.275)


def hover_thrust_to_weight() -> tuple[float, float]:
    """Hover on a PD loop (attitude and climb rate), then full collective: thrust/weight over the
    first 0.3 s (climb speed still < 1.5 m/s) and the hover throttle."""
    ac = Aircraft(ic=InitialConditions(alt_agl_m=HOVER_ALT))
    weight = ac.get_property("inertia/weight-lbs")
    hover = _hover(ac, 10.0)
    thrusts = []
    for _ in range(round(0.3 / ac.dt)):
        ac.set_controls(0, 0, 0, [1.0] * 4, 0)
        ac.step()
        thrusts.append(sum(ac.get_property(f"propulsion/engine[{i}]/thrust-lbs") for i in range(4)))
    return max(thrusts) / weight, hover


def _hover(ac: Aircraft, seconds: float) -> float:
    thr_log = []
    for _ in range(round(seconds / ac.dt)):
        s = ac.state()
        phi, theta, _ = s.euler_rad
        p, q, r = s.rates_body_rad_s
        base = 0.69 + 0.3 * (0.5 * (HOVER_ALT - s.alt_agl_m) - (-s.vel_ned_m_s[2])) * 0.2
        roll = 0.4 * (0 - phi) - 0.08 * p
        pitch = 0.4 * (0 - theta) - 0.08 * q
        yaw = -0.2 * r
        # quad-X: 0 front-right, 1 rear-left, 2 front-left, 3 rear-right; 0 and 1 yaw right
        mix = (base - roll + pitch + yaw, base + roll - pitch + yaw,
               base + roll + pitch - yaw, base - roll - pitch - yaw)
        cmd = [float(np.clip(m, 0, 1)) for m in mix]
        ac.set_controls(0, 0, 0, cmd, 0)
        ac.step()
        thr_log.append(sum(cmd) / 4)
    return float(np.mean(thr_log[-round(2 / ac.dt):]))


def stall_speed() -> tuple[float, float, float]:
    """Slowest level flight: 60 s holds at 11.0, 10.8, ... m/s until altitude is lost; returns
    (slowest held, first failed, book value sqrt(2 W / (rho S CLmax)) from the CL(alpha) table)."""
    ac = Aircraft()
    weight_n = ac.get_property("inertia/weight-lbs") * 4.4482216
    book = math.sqrt(2 * weight_n / (RHO * 0.5 * max(_cl_table(ac))))
    held = math.inf
    for v in np.arange(11.0, 9.0, -0.2):
        if cruise(float(v))["alt_err_max"] > 2.0:
            return held, float(v), book
        held = float(v)
    return held, math.nan, book


def _cl_table(ac: Aircraft) -> list[float]:
    import xml.etree.ElementTree as ET

    root = ET.parse(ac.folder / "quadplane.xml").getroot()
    for fn in root.iter("function"):
        if fn.get("name") == "aero/function/CL-wing":
            data = fn.find("table/tableData")
            assert data is not None and data.text is not None
            return [float(row.split()[1]) for row in data.text.strip().splitlines()]
    raise LookupError("aero/function/CL-wing not found")


def main() -> None:
    ac = Aircraft()
    mass = ac.get_property("inertia/weight-lbs") * 0.45359237
    print(f"mass {mass:.2f} kg")
    tw, hover_thr = hover_thrust_to_weight()
    print(f"hover throttle {hover_thr:.3f}, full-throttle thrust/weight {tw:.2f}")
    held, failed, book = stall_speed()
    print(f"stall: level flight held at {held:.1f} m/s, lost at {failed:.1f} m/s; from CLmax {book:.2f} m/s")
    for v in (12.0, 15.0, 20.0, 22.0, 25.0):
        print(f"level {v:4.1f} m/s:", {k: round(x, 3) for k, x in cruise(v).items()})
    print("bank 45 @ 15:", {k: round(x, 3) for k, x in cruise(15.0, bank_deg=45.0).items()})
    print("climb full thr @ 15:", {k: round(x, 3) for k, x in cruise(15.0, throttle=1.0).items()})


if __name__ == "__main__":
    main()
