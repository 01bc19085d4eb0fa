import numpy as np
import pytest

import guidance as g
from guidance.registry import SURFACES, check_all_surfaces


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_check_surface_on_every_registered_surface(name):
    entry = SURFACES[name]
    rng = np.random.default_rng(1)
    tau = rng.uniform(entry.low, entry.high, size=(48, len(entry.low)))
    result = g.check_surface(entry.make(), tau)
    assert result.n_points == 48 and result.max_rel_error < 1e-4


def test_check_all_surfaces_covers_registry():
    assert set(check_all_surfaces(n_points=8)) == set(SURFACES)


class _WrongJacobian:
    def f(self, tau):
        return np.column_stack([tau[:, 0] ** 2, tau[:, 1], np.zeros(len(tau))])

    def jacobian(self, tau):
        j = np.zeros((len(tau), 3, 2))
        j[:, 0, 0] = tau[:, 0]  # should be 2 τ1
        j[:, 1, 1] = 1.0
        return j


class _WrongShape(_WrongJacobian):
    def jacobian(self, tau):
        return np.zeros((len(tau), 2, 3))


def test_check_surface_catches_bad_surfaces():
    with pytest.raises(g.SurfaceCheckError, match=r"∂f1/∂τ1"):
        g.check_surface(_WrongJacobian())
    with pytest.raises(g.SurfaceCheckError, match=r"shape \(64, 2, 3\), expected \(64, 3, 2\)"):
        g.check_surface(_WrongShape())
    with pytest.raises(g.GuidanceTypeError, match="callable f"):
        g.check_surface(object())


@pytest.mark.parametrize(
    "make, err",
    [
        (lambda: g.Cylinder(radius=0.0), g.ParameterError),
        (lambda: g.Torus(3.0, 5.0), g.ParameterError),  # radii out of range: a value, not a shape
        (lambda: g.Plane(u=(1, 0, 0), w=(2, 0, 0)), g.ShapeError),
        (lambda: g.Cylinder().f(np.zeros((3, 3))), g.ShapeError),
        (lambda: g.Torus().jacobian(np.full((2, 2), np.inf)), g.NonFiniteError),
    ],
)
def test_surface_bad_input(make, err):
    with pytest.raises(err):
        make()


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        (dict(n_points=0), g.ParameterError, "n_points"),
        (dict(n_points=2.5), g.ParameterError, "n_points"),
        (dict(step=0.0), g.ParameterError, "step"),
        (dict(rtol=-1.0), g.ParameterError, "rtol"),
        (dict(low=3.0, high=1.0), g.ParameterError, "low must be < high"),
        (dict(low=np.nan), g.NonFiniteError, "low"),
        (dict(rng=3), g.GuidanceTypeError, "rng"),
        (dict(tau=np.zeros((0, 2))), g.ShapeError, "at least one point"),
    ],
)
def test_check_surface_refuses_bad_arguments(kwargs, err, match):
    # a zero step used to return NaN error figures instead of failing
    with pytest.raises(err, match=match):
        g.check_surface(g.Cylinder(), **kwargs)
