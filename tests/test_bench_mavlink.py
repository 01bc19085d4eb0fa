"""bench/bench_mavlink.py's verdict per speed: the median over its tries and the share that held — one
lucky try is not a speed held."""

from __future__ import annotations

import importlib.util
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench() -> Iterator[ModuleType]:
    spec = importlib.util.spec_from_file_location("bench_mavlink", ROOT / "bench" / "bench_mavlink.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_mavlink"] = mod  # dataclasses look their module up
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        del sys.modules["bench_mavlink"]


def _try(bench: ModuleType, ok: bool, achieved: float, late_max_s: float = 0.05,
         worst_err: float = 0.5) -> Any:
    return bench.Trial(5.0, ok, "" if ok else "setpoint 250 ms late (> 200)", late_max_s=late_max_s,
                       worst_err=worst_err, server={"achieved": achieved, "cpu_s": 1.0, "wall_s": 2.0})


@pytest.mark.parametrize(("oks", "held", "ok"), [
    ((True, False, False), 1, False),  # held once in three: not held (the old rule said held)
    ((False, True, True), 2, True),
    ((True, True, True), 3, True),
    ((True, False), 1, False),  # a tie is not a majority
    ((False,), 0, False),
])
def test_a_speed_holds_when_most_tries_do(bench: ModuleType, oks: tuple[bool, ...], held: int,
                                         ok: bool) -> None:
    r = bench.SpeedResult(5.0, [_try(bench, o, 5.0) for o in oks])
    assert r.held == held and r.ok is ok
    assert f" {held}/{len(oks)} " in r.row()
    assert ("yes" if ok else "NO") in r.row().split()


def test_figures_are_medians_over_the_tries(bench: ModuleType) -> None:
    tries = [_try(bench, True, 5.0, 0.01), _try(bench, False, 2.0, 0.30), _try(bench, True, 4.9, math.nan)]
    r = bench.SpeedResult(5.0, tries)
    assert r.median(lambda t: t.server["achieved"]) == 4.9  # median of 5.0, 2.0, 4.9
    assert r.median(lambda t: t.late_max_s) == pytest.approx(0.155)  # NaN (no echo) left out
    assert r.median(lambda t: math.nan) != r.median(lambda t: math.nan)  # nothing finite: NaN
    row = r.row()
    assert row.split()[3] == "4.90"  # the server-achieved column
    assert "try 2: setpoint 250 ms late" in row and "try 1" not in row and "try 3" not in row
