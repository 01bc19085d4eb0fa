"""The flight client's τ integrator (``missions.client``): classic RK4 on sub-steps against a fine
reference (error and order of convergence), and its sub-step limit made visible: every tick cut to
``max_tau_substeps`` counted (``MissionResult``, ``summary.json``), the first one warned in the events."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import guidance as g
import missions.client as client_module
from missions.client import GuidanceSpec, MissionClient, MissionPlan, rk4_tau, tau_consensus_rate
from missions.config.flight import load_flight, resolve_mission
from missions.link import InProcessLink
from missions.runner import fly
from sim.world import World, WorldConfig

N = 3
H = 0.2  # one guidance tick at the missions' 5 Hz
TORUS = g.Torus(major_radius=30.0, minor_radius=10.0)
WARNING = "warning: τ sub-step limit hit"


def torus_spec(name: str, kc_scale: float = 1.0) -> GuidanceSpec:
    """Sec. IV.A's numerical case: a torus (R = 30 m, r = 10 m), ring graph, k = 0.1, kc = (0.5, 0.2),
    v = (0, 1), v_c = 10 m/s; ``kc_scale`` stiffens the consensus."""
    return GuidanceSpec(surface=TORUS, graph=g.Graph.ring(N),
                        formation=g.Formation.from_offsets(np.zeros(N), np.linspace(0, 2 * np.pi, N,
                                                                                    endpoint=False)),
                        name=name, k=(0.1, 0.1, 0.1), kc=(0.5 * kc_scale, 0.2 * kc_scale), v=(0.0, 1.0),
                        vc=10.0)


def state(seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x0 within 5 m of the surface points of τ0 (τ0 out of formation), a velocity of up to 10 m/s."""
    rng = np.random.default_rng(seed)
    tau0 = rng.uniform(-0.5, 0.5, (N, 2))
    return TORUS.f(tau0) + rng.uniform(-5.0, 5.0, (N, 3)), rng.uniform(-10.0, 10.0, (N, 3)), tau0


def reference(fld: g.GuidingField, x0: np.ndarray, vel: np.ndarray, tau0: np.ndarray, h: float) -> np.ndarray:
    """τ(h) of τ̇ = χ̂(x0 + s · vel, τ)[d:], DOP853 at rtol = atol = 1e-13 (it agrees with itself at
    1e-11 to < 1e-12 here, two orders below the smallest RK4 error compared with it)."""
    d = fld.d

    def rhs(s: float, y: np.ndarray) -> np.ndarray:
        return fld(np.concatenate([x0 + s * vel, y.reshape(N, 2)], axis=1))[:, d:].ravel()

    sol = solve_ivp(rhs, (0.0, h), tau0.ravel(), method="DOP853", rtol=1e-13, atol=1e-13)
    assert sol.success
    return sol.y[:, -1].reshape(N, 2)


# sub-step counts in RK4's asymptotic range, each error still ≥ 20× the reference's own: the decoupled
# fields from one sub-step (h' · rate ≤ 0.2); GVF and NGVF, whose convergence term also acts on τ
# (stiffer than the consensus bound the client sizes sub-steps by), only from 32
@pytest.mark.parametrize(("name", "subs"), [("dngvf", (1, 2, 4, 8, 16)), ("dgvf", (1, 2, 4, 8)),
                                            ("ngvf", (32, 64, 128)), ("gvf", (32, 64, 128))])
def test_rk4_tau_converges_at_fourth_order_to_a_fine_reference(name: str, subs: tuple[int, ...]) -> None:
    fld = torus_spec(name).build(range(N))
    x0, vel, tau0 = state()
    ref = reference(fld, x0, vel, tau0, H)
    assert np.abs(ref - tau0).max() > 0.05  # τ moves over the tick: the comparison is not of τ0 with itself
    err = [float(np.abs(rk4_tau(fld, x0, vel, tau0, H, n) - ref).max()) for n in subs]
    assert err[-1] < 1e-9 and all(e > 1e-12 for e in err)
    # halving h' divides RK4's error by 2^4 = 16: the observed order log2(E(n) / E(2n)) is
    # 4 + D h' / (2 ln 2) + … for an error C h'^4 (1 + D h'); ±0.2 admits D h' up to 0.28 (measured:
    # within 0.04 of 4 for the decoupled fields, 0.14 for NGVF at 32), and rejects any scheme of
    # order ≤ 3 (a wrong stage weight or a stage evaluated at the wrong x gives 1 to 3)
    orders = [math.log2(a / b) for a, b in itertools.pairwise(err)]
    assert all(3.8 <= p <= 4.2 for p in orders), (err, orders)


def test_the_asked_sub_steps_give_rk4_its_accuracy_on_a_stiff_consensus() -> None:
    """k_c × 20: the consensus bound asks several sub-steps; with them RK4 is in its asymptotic range
    (one more halving divides the error by ≈ 16), with one sub-step fewer per tick it is not."""
    fld = torus_spec("dngvf", kc_scale=20.0).build(range(N))
    x0, vel, tau0 = state()
    rate = tau_consensus_rate(fld, x0, tau0)
    asked = math.ceil(H * rate / 2.0)
    assert asked >= 2 and H * rate / asked <= 2.0  # the documented rule: h' · rate ≤ 2
    ref = reference(fld, x0, vel, tau0, H)
    e = {n: float(np.abs(rk4_tau(fld, x0, vel, tau0, H, n) - ref).max()) for n in (1, asked, 2 * asked)}
    # the error at the asked count is ≤ 1e-3 of τ's move over the tick (measured 9e-4)
    assert e[asked] <= 1e-3 * float(np.abs(ref - tau0).max())
    assert 10.0 <= e[asked] / e[2 * asked] <= 32.0  # ≈ 16: the order-4 regime (h' · rate ≤ 2 there)
    assert e[1] > 10.0 * e[asked]  # past the rule (h' · rate = 3.7) it is far off


def _client(kc_scale: float, max_subs: int) -> MissionClient:
    plan = MissionPlan(torus_spec("dngvf", kc_scale), tau0=tuple((0.0, 0.0) for _ in range(N)),
                       min_tau_substeps=1, max_tau_substeps=max_subs)
    return MissionClient(InProcessLink(World(WorldConfig(n_vehicles=N))), plan)


def test_limit_hits_are_counted_and_warned_once() -> None:
    c = _client(kc_scale=20.0, max_subs=1)
    fld = c.plan.guidance.build(range(N))
    x0, vel, tau0 = state()
    assert math.ceil(H * tau_consensus_rate(fld, x0, tau0) / 2.0) >= 2  # the bound asks more than 1
    for k in range(3):
        tau, subs = c.integrate_tau(fld, x0, vel, tau0, H)
        assert subs == 1 and c.tau_substep_limit_hits == k + 1
        assert np.array_equal(tau, rk4_tau(fld, x0, vel, tau0, H, 1))  # flown with the maximum
    res = c.result(False)
    assert res.tau_substep_limit_hits == 3
    warned = [e for e in res.events if WARNING in e]
    assert len(warned) == 1 and "max_tau_substeps = 1" in warned[0], res.events
    # a tick the bound does not cut is not counted
    calm = _client(kc_scale=1.0, max_subs=1)
    fld = calm.plan.guidance.build(range(N))
    assert math.ceil(H * tau_consensus_rate(fld, x0, tau0) / 2.0) == 1
    assert calm.integrate_tau(fld, x0, vel, tau0, H)[1] == 1
    assert calm.tau_substep_limit_hits == 0 and not [e for e in calm.result(False).events if WARNING in e]


def test_limit_hits_reach_summary_json_and_events_log(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """A short flight whose consensus (k_c × 10) asks 2 sub-steps where 1 is allowed: every cut tick
    is in summary.json, one warning in events.log."""
    m = load_flight(resolve_mission("sitl_8vtol")).with_overrides(vehicles=2, duration_s=4.0)
    m = replace(m, kc=tuple(10.0 * x for x in m.kc), min_substeps=1, max_substeps=1)
    cut: list[bool] = []
    integrate = MissionClient.integrate_tau

    def spy(self: MissionClient, fld: g.GuidingField, x0: np.ndarray, vel: np.ndarray, tau: np.ndarray,
            h: float) -> Any:
        cut.append(math.ceil(h * tau_consensus_rate(fld, x0, tau) / 2.0) > 1)
        return integrate(self, fld, x0, vel, tau, h)

    monkeypatch.setattr(client_module.MissionClient, "integrate_tau", spy)
    res = fly(m, tmp_path / "run")
    summary = json.loads((res.out_dir / "summary.json").read_text())
    assert summary["complete"] and sum(cut) >= 1
    assert summary["tau_substep_limit_hits"] == sum(cut) == res.summary["tau_substep_limit_hits"]
    warned = [line for line in (res.out_dir / "events.log").read_text().splitlines() if WARNING in line]
    assert len(warned) == 1 and "max_tau_substeps = 1" in warned[0]
