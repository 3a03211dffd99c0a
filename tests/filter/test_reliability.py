"""Numerical health and round trips (property-based)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aligncore import filter as kf
from aligncore import units
from aligncore._base.validate import require_float64
from aligncore.io import imu_files, scheme_files
from aligncore.physics import frames, scheme
from aligncore.physics import sensor_errors as se


def test_float32_state_is_refused_with_a_clear_error():
    with pytest.raises(ValueError, match="setup: navigation-grade runs need float64, got float32; call aligncore.enable_x64"):
        setup = kf.make_setup(scheme.preset("static", 60.0), se.preset("paper"), dtype=jnp.float32)
        setup = setup._replace(truth=setup.truth._replace(c_n_b=setup.truth.c_n_b.astype(jnp.float32)))
        kf.align(setup, jax.random.PRNGKey(0), kf.RunConfig(time_s=60.0))
    with pytest.raises(ValueError, match="dtheta: navigation-grade runs need float64"):
        require_float64("dtheta", np.zeros(3, np.float32))


@pytest.mark.slow
def test_an_hour_long_alignment_stays_healthy():
    s = scheme.Scheme("hour", [scheme.Dwell(1795.0), scheme.Rotate("z", math.pi, 10.0), scheme.Dwell(1795.0)])
    setup = kf.make_setup(s, se.preset("paper"))
    res = kf.align(setup, jax.random.PRNGKey(2), kf.RunConfig(time_s=3600.0))
    assert float(jnp.min(res.health.min_pivot)) > 0.0
    assert float(jnp.max(res.health.sym_err)) < 1e-12
    assert not bool(jnp.any(res.health.nan))
    assert np.all(np.isfinite(np.asarray(res.record.phi_rad)))
    assert abs(units.rad_to_arcsec(float(res.record.phi_rad[-1, 2]))) < 5 * units.rad_to_arcsec(float(res.sigma[-1, 2]))


angles = st.floats(-math.pi + 1e-3, math.pi - 1e-3)


@settings(max_examples=100, deadline=None)
@given(st.floats(-1.5, 1.5), angles, angles)
def test_euler_and_quaternion_round_trips(p, r, y):
    e = jnp.array([p, r, y])
    c = frames.euler_to_dcm(e)
    np.testing.assert_allclose(frames.dcm_to_euler(c), e, atol=1e-10)
    np.testing.assert_allclose(frames.quat_to_dcm(frames.dcm_to_quat(c)), c, atol=1e-12)
    np.testing.assert_allclose(c @ c.T, np.eye(3), atol=1e-13)


seg = st.one_of(
    st.builds(lambda d: scheme.Dwell(d), st.floats(0.01, 1e4)),
    st.builds(
        lambda a, ax, d, f: scheme.Rotate(ax, a, d, f * d / 2),
        st.floats(0.01, 20).map(lambda x: x * (1 if x > 5 else -1)),
        st.sampled_from(scheme.AXES),
        st.floats(0.5, 500),
        st.floats(0.05, 1.0),
    ),
)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.lists(seg, min_size=1, max_size=6))
def test_scheme_toml_round_trip_and_exact_profile(segs):
    s = scheme.Scheme("prop", segs)
    back = scheme_files.loads(scheme_files.dumps(s))  # angles are stored in degrees: equal to the last ulp
    assert back.name == s.name and [type(x) for x in back.segments] == [type(x) for x in s.segments]
    for a, b in zip(back.segments, s.segments):
        assert getattr(a, "axis", None) == getattr(b, "axis", None)
        np.testing.assert_allclose([v for v in a if not isinstance(v, str)], [v for v in b if not isinstance(v, str)], rtol=1e-14)
    p = scheme.to_profile(s)
    ends = jnp.cumsum(p.duration_s)
    np.testing.assert_allclose(
        jnp.diagonal(scheme.segment_angles(p, ends)), p.angle_rad, atol=1e-9 * (1 + float(jnp.max(jnp.abs(p.angle_rad))))
    )
    assert float(ends[-1]) == pytest.approx(scheme.total_time_s(s), rel=1e-12)
    assert np.all(np.isfinite(np.asarray(scheme.segment_accels(p, jnp.linspace(0.0, float(ends[-1]), 257)))))


@settings(max_examples=60, deadline=None)
@given(
    st.dictionaries(st.sampled_from(sorted(k for k in se.SPEC_KEYS if k != "gyro_markov_tau_s")), st.floats(0.0, 1e2), min_size=1)
)
def test_imu_toml_round_trip(values):
    if "gyro_markov_dph" in values:
        values = dict(values, gyro_markov_tau_s=300.0)
    spec = se.make_spec(**values)
    back = imu_files.loads(imu_files.dumps(spec))
    for a, b in zip(back, spec):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=0)
