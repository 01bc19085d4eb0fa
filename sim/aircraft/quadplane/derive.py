"""Derive the quadplane's aerodynamic tables and propeller coefficients from textbook relations.

Prints XML fragments (tables) that are pasted into ``quadplane.xml`` and ``Engines/*.xml``; the
README lists the relations and inputs. Re-run after changing an input:

    python sim/aircraft/quadplane/derive.py
"""

from __future__ import annotations

import math

import numpy as np

RHO = 1.225  # ISA sea level, kg/m^3

# --- airframe geometry (design choices) ---
SPAN, CHORD = 2.0, 0.25  # m, rectangular wing
S = SPAN * CHORD
AR = SPAN**2 / S
ALPHA_L0 = math.radians(-3.0)  # zero-lift angle of a ~3 % cambered low-Re airfoil (thin-airfoil theory)
CL_MAX, CL_MIN = 1.20, -0.80  # clean wing, Re ~ 2.5e5
V_H, L_T, AR_H = 0.45, 0.65, 4.0  # horizontal tail volume, arm (m), aspect ratio
V_V, AR_V = 0.04, 1.5  # vertical tail volume, aspect ratio
ETA_T = 0.9  # tail dynamic-pressure ratio
STATIC_MARGIN = 0.12  # fraction of MAC
CD0 = 0.046  # component build-up, see README
CN_PLATE = 1.3  # normal-force coefficient of a finite (AR 8) flat plate at 90 deg


def lift_slope(ar: float, a0: float = 2 * math.pi) -> float:
    """Helmbold's finite-wing lift slope from the thin-airfoil slope ``a0`` (per rad)."""
    k = a0 / (math.pi * ar)
    return a0 / (math.sqrt(1 + k * k) + k)


def oswald(ar: float) -> float:
    """Raymer's Oswald efficiency estimate for straight wings."""
    return 1.78 * (1 - 0.045 * ar**0.68) - 0.64


def wing_tables() -> dict[str, list[tuple[float, float]]]:
    a_w, a_t = lift_slope(AR), lift_slope(AR_H)
    s_h = V_H * S * CHORD / L_T
    deps = 2 * a_w / (math.pi * AR)  # downwash gradient
    cla = a_w + a_t * (s_h / S) * ETA_T * (1 - deps)
    cl0 = -a_w * ALPHA_L0
    k_ind = 1 / (math.pi * oswald(AR) * AR)
    a_stall = (CL_MAX - cl0) / cla
    a_nstall = (CL_MIN - cl0) / cla

    def cl(a: float) -> float:
        plate = 0.5 * CN_PLATE * math.sin(2 * a)
        if a_nstall <= a <= a_stall:
            return cl0 + cla * a
        edge, peak = (a_stall, CL_MAX) if a > 0 else (a_nstall, CL_MIN)
        d = abs(a - edge)
        drop = peak * 0.72  # abrupt partial loss over 4 deg, typical of thin low-Re sections
        if d <= math.radians(4):
            return peak + (drop - peak) * d / math.radians(4)
        far = edge + math.copysign(math.radians(15), a)
        if abs(a) < abs(far):
            w = (d - math.radians(4)) / math.radians(11)
            return drop + (0.5 * CN_PLATE * math.sin(2 * far) - drop) * w
        return plate

    def cd(a: float) -> float:
        base = CD0 + k_ind * min(cl(a) ** 2, CL_MAX**2)
        if a_nstall <= a <= a_stall:
            return base
        edge = a_stall if a > 0 else a_nstall
        ramp = min(1.0, abs(a - edge) / math.radians(15))
        return base + ramp * CN_PLATE * math.sin(a) ** 2

    deg: list[float] = sorted(
        set(list(range(-180, -30, 10)) + list(range(-30, 31, 1)) + list(range(40, 181, 10)))
    )
    deg += [math.degrees(a_stall), math.degrees(a_nstall)]
    alphas = sorted(math.radians(d) for d in deg)
    print(f"a_w={a_w:.3f} a_t={a_t:.3f} S_h={s_h:.4f} deps={deps:.3f} CLa={cla:.3f} CL0={cl0:.3f}")
    print(f"e={oswald(AR):.3f} K={k_ind:.4f} stall alpha={math.degrees(a_stall):.1f} deg")
    hn = 0.25 + V_H * ETA_T * (a_t / cla) * (1 - deps)
    print(f"neutral point {hn:.3f} c -> CG at {hn - STATIC_MARGIN:.3f} c;"
          f" Cm_alpha={-cla * STATIC_MARGIN:.3f}")
    tau_e = 0.45
    cm_q = -2 * ETA_T * a_t * V_H * L_T / CHORD
    print(f"Cm_q={cm_q:.2f} Cm_adot={cm_q * deps:.2f}"
          f" CL_q={2 * ETA_T * a_t * V_H:.2f} Cm_de={a_t * ETA_T * V_H * tau_e:.3f}"
          f" CL_de={a_t * ETA_T * (s_h / S) * tau_e:.3f}")
    a_v = lift_slope(AR_V)
    s_v = V_V * S * SPAN / L_T
    tau_r = 0.5
    print(f"a_v={a_v:.3f} S_v={s_v:.4f} CY_b(tail)={-a_v * s_v / S * ETA_T:.3f}"
          f" Cn_b(tail)={V_V * a_v * ETA_T:.3f}"
          f" Cn_r(tail)={-2 * ETA_T * V_V * a_v * L_T / SPAN:.3f} Cn_dr={V_V * a_v * tau_r * ETA_T:.4f}"
          f" CY_dr={-a_v * s_v / S * tau_r * ETA_T:.3f}")
    y1, y2, tau_a = 0.5, 0.95, 0.45
    print(f"Cl_da(strip)={a_w * tau_a * CHORD * (y2**2 - y1**2) / (S * SPAN):.3f} Cl_p(strip)={-a_w / 6:.3f}")
    return {"CL": [(a, cl(a)) for a in alphas], "CD": [(a, cd(a)) for a in alphas]}


def bemt(diameter: float, pitch: float, blades: int, js: np.ndarray, rpm: float = 5000.0
         ) -> tuple[np.ndarray, np.ndarray]:
    """Blade-element momentum theory with Prandtl tip loss, no swirl: CT(J), CP(J).

    Blade: chord/R = 0.14 at the root tapering to 0.06 at the tip, geometric pitch ``pitch``;
    section: cl = 0.9*2*pi*(alpha - alpha0) with alpha0 = -4 deg, clmax 1.1, cd = 0.02 + 0.02 cl^2
    (Re ~ 1e5 propeller sections).
    """
    radius = diameter / 2
    n = rpm / 60
    omega = 2 * math.pi * n
    rs = np.linspace(0.15, 0.99, 40) * radius
    dr = rs[1] - rs[0]
    cts, cps = [], []
    for j in js:
        v = j * n * diameter
        thrust = torque = 0.0
        for r in rs:
            c = radius * (0.14 - 0.08 * (r / radius - 0.15) / 0.84)
            theta = math.atan(pitch / (2 * math.pi * r))

            def blade(vi: float, r: float = r, c: float = c, theta: float = theta,
                      v: float = v) -> tuple[float, float, float]:
                va, vt = v + vi, omega * r
                phi = math.atan2(va, vt)
                alpha = theta - phi
                cl = 0.9 * 2 * math.pi * (alpha + math.radians(4))
                cl = max(-0.6, min(1.1, cl))
                cd = 0.02 + 0.02 * cl * cl
                w2 = va * va + vt * vt
                dt = 0.5 * RHO * w2 * c * blades * (cl * math.cos(phi) - cd * math.sin(phi)) * dr
                dq = 0.5 * RHO * w2 * c * blades * (cl * math.sin(phi) + cd * math.cos(phi)) * r * dr
                return dt, dq, phi

            def momentum(vi: float, r: float = r, v: float = v) -> float:
                phi = math.atan2(v + vi, omega * r)
                f = blades / 2 * (radius - r) / (r * max(math.sin(phi), 1e-6))
                tip = 2 / math.pi * math.acos(math.exp(-f))
                return 4 * math.pi * r * RHO * (v + vi) * vi * tip * dr

            lo, hi = 0.0, 60.0
            if blade(0.0)[0] <= 0:
                lo = hi = 0.0
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if blade(mid)[0] > momentum(mid):
                    lo = mid
                else:
                    hi = mid
            dt, dq, _ = blade(0.5 * (lo + hi))
            thrust += dt
            torque += dq
        cts.append(thrust / (RHO * n**2 * diameter**4))
        cps.append(torque * omega / (RHO * n**3 * diameter**5))
    return np.array(cts), np.array(cps)


def main() -> None:
    tables = wing_tables()
    for name, rows in tables.items():
        print(f"--- {name}(alpha)")
        for a, value in rows:
            print(f"          {a:8.4f}  {value:8.4f}")
    inch = 0.0254
    for label, d, p in (("lift 15x5", 15 * inch, 5 * inch), ("pusher 12x8", 12 * inch, 8 * inch)):
        js = np.round(np.arange(0.0, 1.01 * p / d + 0.15, 0.05), 3)
        ct, cp = bemt(d, p, 2, js)
        print(f"--- {label}: J CT CP eta")
        for j, t, q in zip(js, ct, cp, strict=True):
            print(f"      {j:6.3f}  {t:8.5f}  {q:8.5f}   {j * t / q if q > 0 else 0:5.2f}")


if __name__ == "__main__":
    main()
