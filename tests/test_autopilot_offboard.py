"""The guidance-side controller: field velocity (ENU) → SET_ATTITUDE_TARGET content."""

import math

import numpy as np
import pytest

from autopilot import FwVelocityController, G, NonFiniteError, ShapeError, quat_to_euler

DT = 0.02


def test_output_is_consistent_attitude_target():
    ctl = FwVelocityController()
    out = ctl.step(DT, (10.0, 0.0, 1.0), heading=0.0, roll=0.0, airspeed=15.0, altitude=80.0, height_rate=0.0)
    assert out.yaw == pytest.approx(math.pi / 2)  # field points east: NED heading 90°
    assert out.roll > 0.0  # turn right from north to east
    np.testing.assert_allclose(quat_to_euler(out.q), (out.roll, out.pitch, out.yaw), atol=1e-12)
    assert sum(c * c for c in out.q) == pytest.approx(1.0)
    assert 0.0 <= out.thrust <= 1.0


def test_closed_loop_follows_field_heading_and_climb():
    """Kinematic FW plant: heading from bank, climb and speed following pitch and thrust crudely."""
    ctl = FwVelocityController()
    psi, phi, h, v, hdot = 0.0, 0.0, 80.0, 15.0, 0.0
    v_d = (10.6, -10.6, 0.5)  # south-east at 15 m/s, 0.5 m/s up
    for _ in range(int(40 / DT)):
        out = ctl.step(DT, v_d, heading=psi, roll=phi, airspeed=v, altitude=h, height_rate=hdot)
        phi += (out.roll - phi) / 0.4 * DT
        psi = math.remainder(psi + G * math.tan(phi) / v * DT, 2 * math.pi)
        hdot += (v * math.sin(out.pitch) - hdot) / 0.5 * DT
        h += hdot * DT
    assert psi == pytest.approx(math.atan2(10.6, -10.6), abs=math.radians(1.0))
    assert hdot == pytest.approx(0.5, abs=0.1)


def test_offboard_bad_input():
    ctl = FwVelocityController()
    kw = dict(heading=0.0, roll=0.0, airspeed=15.0, altitude=80.0, height_rate=0.0)
    with pytest.raises(NonFiniteError, match=r"^v_d_enu\[1\] must be finite"):
        ctl.step(DT, (1.0, math.nan, 0.0), **kw)
    with pytest.raises(ShapeError, match=r"v_d_enu must have length 3"):
        ctl.step(DT, (1.0, 0.0), **kw)
    with pytest.raises(NonFiniteError, match=r"^heading must be finite"):
        ctl.step(DT, (1.0, 0.0, 0.0), **{**kw, "heading": math.inf})
    # a zero field velocity keeps the heading and gives finite limited commands
    out = ctl.step(DT, (0.0, 0.0, 0.0), **kw)
    assert out.yaw == 0.0 and out.roll == 0.0 and all(math.isfinite(c) for c in out.q)


@pytest.mark.parametrize("bad", [{"altitude": math.nan}, {"airspeed": math.inf}, {"roll": math.nan},
                                 {"heading": math.nan}])
def test_refused_step_leaves_the_controller_unchanged(bad):
    # a step refused for any argument must not advance either stepper (roll slew, TECS filters)
    kw = dict(heading=0.0, roll=0.0, airspeed=15.0, altitude=80.0, height_rate=0.0)
    v_d = (15.0, 0.0, 0.5)  # east: a right turn, so the roll slew state moves on every step
    ref, ctl = FwVelocityController(), FwVelocityController()
    for _ in range(3):
        ref.step(DT, v_d, **kw)
        ctl.step(DT, v_d, **kw)
    with pytest.raises(NonFiniteError):
        ctl.step(DT, v_d, **{**kw, **bad})
    assert ctl.step(DT, v_d, **kw) == ref.step(DT, v_d, **kw)
