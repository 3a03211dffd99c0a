"""Unconstrained variables <-> feasible schemes (optimize.parametrize)."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aligncore.physics import scheme
from optimize import parametrize as pz

T3 = pz.check_template(pz.Template(axes=("z", "z")))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-8, 8), min_size=3, max_size=3), st.lists(st.floats(-4, 4), min_size=2, max_size=2))
def test_every_variable_value_is_a_feasible_scheme(w, a):
    p = pz.Params(jnp.asarray(w), jnp.asarray(a))
    prof = pz.to_profile(T3, p)
    d = np.asarray(prof.duration_s)
    assert float(np.sum(d)) == pytest.approx(600.0, abs=1e-9)
    assert np.all(d[0::2] >= T3.min_dwell_s - 1e-9)
    peak = 2 * np.abs(np.asarray(prof.angle_rad[1::2])) / d[1::2]
    assert np.all(peak <= T3.rate_limit_radps * (1 + 1e-12))
    assert np.all(np.abs(np.asarray(prof.angle_rad)) < T3.max_angle_rad)
    s = pz.to_scheme(T3, p)  # validated by Scheme
    assert scheme.total_time_s(s) == pytest.approx(600.0, abs=1e-9)


def test_three_position_round_trips_through_the_variables():
    t = pz.check_template(pz.Template(axes=("z", "z"), min_rotation_s=1e-3))  # 180 deg at 36 deg/s: 10 s
    p = pz.from_scheme(t, scheme.preset("three-position"))
    s = pz.to_scheme(t, p)
    np.testing.assert_allclose([x.duration_s for x in s.segments], [145.0, 10.0, 290.0, 10.0, 145.0], atol=1e-4)
    np.testing.assert_allclose([s.segments[1].angle_rad, s.segments[3].angle_rad], [math.pi, -math.pi], atol=1e-12)


def test_infeasible_template_is_refused():
    with pytest.raises(ValueError, match="total_time_s: 50 s cannot hold 3 dwells"):
        pz.check_template(pz.Template(axes=("z", "z"), total_s=50.0))
    with pytest.raises(ValueError, match=r"axes\[1\]: must be one of x, y, z; got 'w'"):
        pz.check_template(pz.Template(axes=("z", "w")))


def test_a_scheme_of_another_shape_is_refused():
    t = pz.check_template(pz.Template(axes=("z", "z")))
    with pytest.raises(ValueError, match="start: scheme 'two-position' is not 3 dwells separated by 2 turns"):
        pz.from_scheme(t, scheme.preset("two-position"))
    with pytest.raises(ValueError, match=r"axes\[0\]: template turns about y, scheme 'three-position' about z"):
        pz.from_scheme(pz.check_template(pz.Template(axes=("y", "z"))), scheme.preset("three-position"))


LIMITED = pz.check_template(
    pz.Template(
        axes=("z", "y", "z", "z"), total_s=600.0, accel_limit_radps2=math.radians(3.0), angle_range_rad=math.radians(120.0)
    )
)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-8, 8), min_size=5, max_size=5), st.lists(st.floats(-4, 4), min_size=4, max_size=4))
def test_every_variable_value_keeps_the_acceleration_limit_and_the_angle_range(w, a):
    p = pz.Params(jnp.asarray(w), jnp.asarray(a))
    s = pz.to_scheme(LIMITED, p)
    assert scheme.total_time_s(s) == pytest.approx(600.0, abs=1e-9)
    # checked by the scheme module's own closed forms of the S-curve, not by the parametrisation's
    scheme.check_accel_limit(s, 3.0)
    scheme.check_rate_limit(s, math.degrees(LIMITED.rate_limit_radps))
    scheme.check_angle_range(s, 120.0)
    prof = scheme.to_profile(s)
    t = jnp.linspace(0.0, 600.0, 60001)
    assert float(jnp.max(jnp.abs(scheme.segment_accels(prof, t)))) <= math.radians(3.0) * (1 + 1e-6)
    assert float(jnp.max(jnp.abs(scheme.table_angles(prof, t)))) <= math.radians(120.0) * (1 + 1e-9)


def test_a_start_outside_the_angle_range_is_refused_and_one_inside_round_trips():
    t = pz.check_template(pz.Template(axes=("z", "z"), angle_range_rad=math.radians(90.0)))
    with pytest.raises(
        ValueError,
        match=r"start: scheme 'three-position' turns the table to 180 deg about z, not within the angle range \+-90 deg",
    ):
        pz.from_scheme(t, scheme.preset("three-position"))
    s = scheme.Scheme(
        "s",
        [
            scheme.Dwell(200.0),
            scheme.Rotate("z", math.radians(80.0), 10.0),
            scheme.Dwell(200.0),
            scheme.Rotate("z", math.radians(-150.0), 10.0),
            scheme.Dwell(180.0),
        ],
    )
    back = pz.to_scheme(t, pz.from_scheme(t, s))
    np.testing.assert_allclose([back.segments[1].angle_rad, back.segments[3].angle_rad], np.radians([80.0, -150.0]), atol=1e-12)
    with pytest.raises(ValueError, match="accel_limit_dps2: must be > 0"):
        pz.check_template(pz.Template(axes=("z",), accel_limit_radps2=-1.0))
