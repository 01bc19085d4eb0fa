"""Issue 17's mission flown short: 51 JSBSim VTOLs, take-off, transition and 20 s of TAES formation.

The bounds come from the full flight (`dngvf run taes_51vtol --field dngvf`, 300 s, docs/taes.md),
whose first 20 s of formation are this flight: the same mission, seed and world, ended earlier
(`--duration 20`, so the window becomes its second half, 10–20 s). Over 10–20 s of formation the full
flight's team means averaged avg‖e_s‖ 7.80 m, avg|e_c1| 6.17, avg|e_c2| 0.288, and its mean‖e_s‖ fell
from 16.8 m at the formation phase's start to 6.7 m at 20 s (1.1 m from 100 s on). The bounds are
those averages × 1.5 (room for other dependency versions, docs/testing.md; on this install they
reproduce to round-off) and a mean‖e_s‖ at the end below half of the start's.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from missions.compare import load_run
from missions.config.flight import load_flight, resolve_mission
from missions.runner import fly

FULL_RUN_10_20 = {"avg_es": 7.80, "avg_ec1": 6.17, "avg_ec2": 0.288}  # the 300-s flight, 10–20 s
MARGIN = 1.5


@pytest.mark.slow
def test_fifty_one_vtols_reach_the_taes_formation_and_its_errors_fall(tmp_path: Path) -> None:
    m = load_flight(resolve_mission("taes_51vtol")).with_overrides(duration_s=20.0)
    assert m.vehicles == 51 and m.window() == (10.0, 20.0)
    res = fly(m, tmp_path / "run")
    s = res.summary
    assert s["status"] == "complete" and s["dropped"] == [], s.get("error")
    # every vehicle reached formation flight: in OFFBOARD, guided, at every tick of the last 10 s
    with (tmp_path / "run" / "log.csv").open(newline="", encoding="utf-8") as fh:
        rows = [r for r in csv.DictReader(fh) if r["t_formation_s"] and float(r["t_formation_s"]) >= 10.0]
    assert {int(r["vehicle"]) for r in rows} == set(range(51))
    assert {r["stage"] for r in rows} == {"guidance"} and {r["mode"] for r in rows} == {"OFFBOARD"}
    assert all(r["vtol_state"] == "FW" for r in rows)
    # the team's errors fall below the full flight's, with the margin
    met = s["metrics"]
    for key, full in FULL_RUN_10_20.items():
        assert met[key] <= MARGIN * full, (key, met[key], full)
    _t, es, _ = load_run(tmp_path / "run").mean_errors()
    assert es[-1] < 0.5 * es[0], (es[0], es[-1])
    assert np.all(np.isfinite(es))
