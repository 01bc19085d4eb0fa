import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import guidance as g
from missions.cli import main


def _demo_averages(name: str, n: int, duration: float, seed: int) -> tuple[float, float, float]:
    """The demo's experiment computed here on its own: the flow ξ̇ = χ̂(ξ) of the setup its header
    states (torus R = 30 m, r = 10 m, ring graph, v_c = 10 m/s; Sec. IV.A's k = 0.1, kc = (0.5, 0.2),
    v = (0, 1); τ = 0 and positions within ±15 m of f(0), drawn from the seed), integrated by DOP853
    at rtol 1e-10 (the demo: RK45 at 1e-7); mean‖e_s‖, mean|e_c1|, mean|e_c2| at 10 Hz, averaged over
    the second half."""
    surface = g.Torus(major_radius=30.0, minor_radius=10.0)
    fld = g.make_field(name, surface=surface, graph=g.Graph.ring(n),
                       formation=g.Formation.from_offsets(np.zeros(n), np.linspace(0, 2 * np.pi, n,
                                                                                   endpoint=False)),
                       k=0.1, kc=(0.5, 0.2), v=(0.0, 1.0), vc=10.0)
    rng = np.random.default_rng(seed)
    x0 = surface.f(np.zeros((n, 2))) + rng.uniform(-15, 15, (n, 3))
    xi0 = np.concatenate([x0, np.zeros((n, 2))], axis=1)
    t = np.linspace(0.0, duration, round(duration * 10) + 1)
    sol = solve_ivp(lambda _t, y: fld(y.reshape(n, 5)).ravel(), (0.0, duration), xi0.ravel(), t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success
    xi = sol.y.T.reshape(len(t), n, 5)
    es = np.linalg.norm(xi[:, :, :3] - surface.f(xi[:, :, 3:].reshape(-1, 2)).reshape(len(t), n, 3), axis=2)
    ec = np.abs(np.stack([fld.coordination_error(s[:, 3:]) for s in xi]))
    w = t >= duration / 2
    return float(es[w].mean()), float(ec[w, :, 0].mean()), float(ec[w, :, 1].mean())


def test_demo_prints_one_row_per_field(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--duration", "3", "--robots", "3"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == ("3 robots on a torus (R = 30 m, r = 10 m), ring graph, v_c = 10 m/s, 3 s; "
                                   "errors averaged over [1.5, 3] s")
    rows = [line.split() for line in out.splitlines() if re.match(r"^(gvf|dgvf|ngvf|dngvf)\s", line)]
    assert [r[0] for r in rows] == ["gvf", "dgvf", "ngvf", "dngvf"]
    for name, *printed in rows:
        # printed to 4 decimals (±5e-5); the two integrations agree far closer over 3 s (a third,
        # implicit Radau at 1e-9, agrees with DOP853 to 1e-6 on every figure)
        expect = _demo_averages(name, 3, 3.0, 0)
        assert [float(x) for x in printed[:3]] == pytest.approx(expect, abs=6e-5), name


def test_bad_argument_is_one_clear_line(capsys):
    assert main(["demo", "--robots", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["dngvf demo: error: --robots must be >= 2, got 1"]


def test_no_command_shows_help(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().err
