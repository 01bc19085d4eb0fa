"""The mission against PX4 SITL (SIH standard VTOL, the peer build of ``../shared/peers/px4-sitl``):
``dngvf run sitl_8vtol --vehicles 2 --endpoint udp://127.0.0.1:14540 --duration 60`` flies two real
PX4 instances through arm → take-off → transition → OFFBOARD → 60 s of formation → HOLD.

Skipped (reason shown by ``-ra``) when the peer is absent; marked ``px4`` and in the xdist group
``px4``: PX4's ports are fixed, so two of these tests must never run at once (``docs/px4.md``).
Measured: 102-110 s per run of this test (PX4 at real time: arm ≈ 2 s, take-off to 80 m ≈ 39 s,
transition ≈ 3.4 s, 1.7 s of setpoints before OFFBOARD, 60 s of formation; PX4 ready in ≈ 1.7 s).
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from px4_helpers import Px4Sitl, px4_sitl  # noqa: F401  (px4_sitl: the fixture)

ROOT = Path(__file__).resolve().parents[1]

# The bound on the surface error. The natural scale, the tightest circle the client may command
# (v_c = 15 m/s, roll setpoint ≤ 40°: v²/(g·tan φ) = 27.4 m, R_TURN_M), is too tight on this
# airframe: PX4's SIH standard VTOL has FW_AIRSPD_MAX = 12 m/s (trim 10), below the mission's v_c.
# The field asks the trailing vehicle for 16-17 m/s (v_c plus the coordination's catch-up); it flies
# 12.5-12.9 m/s at full thrust and trails its point on the surface by a run-dependent 15-35 m.
# Measured over 50-60 s in four flights: team avg‖e_s‖ 12.8, 19.0, 15.9, 10.0 m; vehicle 0 22.4,
# 33.2, 24.8, 16.0 m; vehicle 1 3.1, 4.9, 7.1, 4.0 m. The failures to catch are larger, on the
# scale of PX4's own loiter radius NAV_LOITER_RAD = 80 m (PARAM_VALUE, measured): a vehicle PX4
# took out of OFFBOARD loiters in HOLD on an 80 m circle while its τ moves on; one the field never
# captured stays near its start, 269-315 m off the strip when the formation phase starts
# (measured). So: the team mean below half the loiter radius (2.1× the largest measured), every
# vehicle's below the loiter radius (2.4×), and every vehicle's first tick more than twice it away
# (a convergence was flown, not assumed).
PX4_NAV_LOITER_RAD_M = 80.0
G = 9.80665
R_TURN_M = 15.0 ** 2 / (G * math.tan(math.radians(40.0)))  # the client's tightest turn at v_c: 27.4 m
PX4_FW_R_LIM_DEG = 50.0  # PX4 SIH standard VTOL's FW_R_LIM (PARAM_VALUE, measured): its own bank limit
PX4_FW_AIRSPD_STALL = 7.0  # its FW_AIRSPD_STALL (PARAM_VALUE, measured)
DURATION_S = 60.0
RATE_HZ = 5.0  # the mission's guidance.rate_hz: one tick is 0.2 s


def _fly(px4: Px4Sitl, out: Path) -> tuple[subprocess.CompletedProcess[str], float]:
    cmd = [sys.executable, "-m", "missions.cli", "run", "sitl_8vtol", "--vehicles", "2", "--endpoint",
           px4.endpoint, "--duration", f"{DURATION_S:g}", "--out", str(out), "--quiet"]
    t0 = time.monotonic()
    # take-off, transition and lead ≈ 45 s and 60 s of formation at real time; 600 s is a hang
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    return r, time.monotonic() - t0


def _diagnosis(r: subprocess.CompletedProcess[str], out: Path, px4: Px4Sitl) -> str:
    events = out / "events.log"
    return (f"exit {r.returncode}\nstdout:\n{r.stdout}\nstderr:\n{r.stderr[-3000:]}\nevents.log:\n"
            f"{events.read_text() if events.is_file() else '(none)'}\n{px4.log_tails()}")


def _formation_rows(out: Path) -> dict[int, list[dict[str, str]]]:
    """log.csv's formation-phase rows (guidance ticks) per vehicle."""
    rows: dict[int, list[dict[str, str]]] = {}
    with open(out / "log.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["t_formation_s"] and row["es_m"]:
                rows.setdefault(int(row["vehicle"]), []).append(row)
    return rows


@pytest.mark.slow
@pytest.mark.px4
@pytest.mark.xdist_group("px4")
def test_two_vtols_fly_the_formation_on_px4_sitl(px4_sitl: Callable[..., Px4Sitl],  # noqa: F811
                                                  tmp_path: Path) -> None:
    px4 = px4_sitl(2)
    out = tmp_path / "run"
    r, wall = _fly(px4, out)
    why = _diagnosis(r, out, px4)
    assert r.returncode == 0, why
    assert all(px4.alive()), f"a PX4 instance exited during the flight\n{why}"
    s = json.loads((out / "summary.json").read_text())
    assert (s["status"], s["complete"], s["error"]) == ("complete", True, None), why
    assert s["vehicles"] == 2 and s["dropped"] == [], why
    assert s["link"] == px4.endpoint
    assert s["formation_time_s"] >= DURATION_S - 1.0 / RATE_HZ, why  # the whole phase was flown

    # both vehicles flew the whole formation phase in OFFBOARD. The logged mode is the last HEARTBEAT's,
    # and PX4 sends HEARTBEAT at 1 Hz only (not at once on a mode change, as dngvf sim does): the
    # first ticks may still show the HOLD it came from (measured: OFFBOARD from the tick at 1.02 s)
    rows = _formation_rows(out)
    assert sorted(rows) == [0, 1], why
    for i, rs in rows.items():
        modes = [(float(x["t_formation_s"]), x["mode"]) for x in rs]
        first = next((k for k, (_, mode) in enumerate(modes) if mode == "OFFBOARD"), None)
        assert first is not None and modes[first][0] <= 1.0 + 2.0 / RATE_HZ, (i, modes[:8])
        after = {mode for t, mode in modes[first:] if t < DURATION_S - 1.0 / RATE_HZ}
        assert after == {"OFFBOARD"}, (i, after)  # never left it before the end
        assert modes[-1][0] >= DURATION_S - 1.0 / RATE_HZ, (i, modes[-3:])
        # the field captured it: far from the strip at the start, within the loiter radius at the end
        es = [(float(x["t_formation_s"]), float(x["es_m"])) for x in rs]
        assert es[0][1] > 2.0 * PX4_NAV_LOITER_RAD_M, (i, es[0])  # measured 269-315 m
        late = [e for t, e in es if t >= s["metrics"]["window_asked_s"][0]]
        assert late and sum(late) / len(late) < PX4_NAV_LOITER_RAD_M, (i, sum(late) / len(late))

    m = s["metrics"]
    for key in ("avg_es", "avg_ec1", "avg_ec2", "max_bank_deg", "min_airspeed_m_s"):
        assert m[key] is not None and math.isfinite(m[key]), (key, m[key])
    assert m["window_s"] is not None and m["window_s"][1] - m["window_s"][0] > 9.0  # 50-60 s covered
    assert m["avg_es"] < 0.5 * PX4_NAV_LOITER_RAD_M, m  # measured 12.8, 19.0, 15.9, 10.0 m
    # under DNGVF τ̇ does not depend on the vehicles' positions (decoupled coordination (20), speed
    # normalized by ‖J(τ*) w‖: docs/fields.md item 3) and w has no τ2 part here (v = [0, -1]), so e_c2
    # is a linear consensus that decays to the round-off of τ2 (measured 1.1e-13 to 2.3e-13;
    # in-process < 1e-12, docs/missions.md); 1e-6 leaves six decades for tick jitter
    assert m["avg_ec2"] < 1e-6, m
    # along-track: |e_c1| in τ1 units of ≈ 0.1 m of reference (docs/missions.md), so a slot error of
    # the client's tightest turn (27.4 m, above) is ≈ 270 units; measured 4.4-12.3
    assert m["avg_ec1"] < R_TURN_M / 0.1, m
    # PX4's own roll limit bounds the bank it flies; the client asks at most 40° (measured 37.3-39.5°)
    assert m["max_bank_deg"] < PX4_FW_R_LIM_DEG, m
    assert m["min_airspeed_m_s"] > PX4_FW_AIRSPD_STALL, m  # never stalled; measured 8.3-8.7 m/s
    print(f"PX4 SITL flight: {wall:.1f} s wall, PX4 ready in {px4.ready_s:.1f} s, avg‖e_s‖ "
          f"{m['avg_es']:.2f} m, avg|e_c1| {m['avg_ec1']:.3f}, max bank {m['max_bank_deg']:.1f}°, "
          f"min airspeed {m['min_airspeed_m_s']:.1f} m/s")
