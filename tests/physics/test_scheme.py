import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aligncore import units
from aligncore.io import scheme_files
from aligncore.physics import scheme

PRESETS = ["static", "two-position", "three-position", "rotation"]


def _multi_axis():
    return scheme.Scheme(
        "multi",
        [
            scheme.Dwell(20.0),
            scheme.Rotate("x", math.pi / 2, 8.0, 2.0),
            scheme.Dwell(30.0),
            scheme.Rotate("z", -math.pi, 12.0),
            scheme.Rotate("y", 0.3, 5.0, 1.0),
            scheme.Dwell(25.0),
        ],
    )


@pytest.mark.parametrize("name", PRESETS)
def test_presets_last_600_s(name):
    assert scheme.total_time_s(scheme.preset(name)) == pytest.approx(600.0)


def test_three_position_is_t_2t_t():
    s = scheme.preset("three-position").segments
    assert [type(x).__name__ for x in s] == ["Dwell", "Rotate", "Dwell", "Rotate", "Dwell"]
    assert s[2].duration_s == 2 * s[0].duration_s == 2 * s[4].duration_s
    assert s[1].angle_rad == -s[3].angle_rad == math.pi


def test_rotation_preset_cruises_near_6_deg_per_s():
    p = scheme.to_profile(scheme.preset("rotation"))
    rates = scheme.turntable_rate_p(p, jnp.array([30.0, 90.0]))
    np.testing.assert_allclose(units.rad_to_deg(rates[:, 2]), [360 / 59, -360 / 59], rtol=1e-12)


@pytest.mark.parametrize("sch", [*PRESETS, "multi"])
def test_angle_at_every_segment_end_is_exact(sch):
    s = _multi_axis() if sch == "multi" else scheme.preset(sch)
    p = scheme.to_profile(s)
    ends = jnp.cumsum(p.duration_s)
    th = scheme.segment_angles(p, ends)  # (K, K): row j = time at end of segment j
    k = len(s.segments)
    expected = np.tril(np.broadcast_to(np.asarray(p.angle_rad), (k, k)))
    np.testing.assert_allclose(th, expected, atol=1e-13)
    np.testing.assert_allclose(scheme.segment_rates(p, ends), 0.0, atol=1e-13)


def test_turntable_attitude_composes_segments_on_the_right():
    p = scheme.to_profile(_multi_axis())
    from aligncore.physics import frames

    end = float(jnp.sum(p.duration_s))
    expected = frames.rot_x(math.pi / 2) @ frames.rot_z(-math.pi) @ frames.rot_y(0.3)
    np.testing.assert_allclose(scheme.turntable_dcm(p, end), expected, atol=1e-13)


@pytest.mark.parametrize("sch", ["two-position", "rotation", "multi"])
def test_rate_and_acceleration_are_time_derivatives(sch):
    p = scheme.to_profile(_multi_axis() if sch == "multi" else scheme.preset(sch))
    ts = np.linspace(0.3, float(jnp.sum(p.duration_s)) - 0.3, 157)
    d_angle = jax.vmap(jax.jacfwd(lambda t: scheme.segment_angles(p, t)))(jnp.asarray(ts))
    np.testing.assert_allclose(d_angle, scheme.segment_rates(p, ts), atol=1e-12)
    d_rate = jax.vmap(jax.jacfwd(lambda t: scheme.segment_rates(p, t)))(jnp.asarray(ts))
    np.testing.assert_allclose(d_rate, scheme.segment_accels(p, ts), atol=1e-12)


def test_rate_is_continuous_and_acceleration_finite():
    p = scheme.to_profile(scheme.preset("rotation"))
    ts = jnp.linspace(0.0, 600.0, 600001)
    r = scheme.turntable_rate_p(p, ts)[:, 2]
    a = scheme.segment_accels(p, ts).sum(-1)
    a_max = float(jnp.max(jnp.abs(a)))
    assert a_max < 0.2
    # mean value theorem: no step of the rate exceeds max|accel| * dt, so it has no jumps
    assert float(jnp.max(jnp.abs(jnp.diff(r)))) <= a_max * 1e-3 * (1 + 1e-9)


def test_gradients_match_central_differences():
    p = scheme.to_profile(_multi_axis())
    ts = jnp.array([5.0, 23.0, 27.5, 45.0, 63.0, 70.0, 77.0, 95.0])

    def f(profile):
        c = scheme.turntable_dcm(profile, ts)
        return jnp.sum(c[:, :, 0] * jnp.array([0.3, -0.7, 0.2])) + jnp.sum(jnp.sin(scheme.segment_rates(profile, ts)))

    g = jax.grad(f)(p)
    h = 1e-6
    for field in ("duration_s", "angle_rad", "ramp_frac"):
        arr = getattr(p, field)
        for j in range(arr.shape[0]):
            if field == "ramp_frac" and (float(p.angle_rad[j]) == 0.0 or float(arr[j]) == 0.5):
                continue
            plus = p._replace(**{field: arr.at[j].add(h)})
            minus = p._replace(**{field: arr.at[j].add(-h)})
            fd = (f(plus) - f(minus)) / (2 * h)
            np.testing.assert_allclose(getattr(g, field)[j], fd, rtol=1e-6, atol=1e-8, err_msg=f"{field}[{j}]")


def test_toml_round_trip(tmp_path):
    for s in [scheme.preset("three-position"), _multi_axis()]:
        path = tmp_path / f"{s.name}.toml"
        scheme_files.save(s, path)
        back = scheme_files.load(path)
        assert back.name == s.name
        for a, b in zip(back.segments, s.segments):
            assert type(a) is type(b)
            np.testing.assert_allclose(
                np.array(a[1:] if isinstance(a, scheme.Rotate) else a, float),
                np.array(b[1:] if isinstance(b, scheme.Rotate) else b, float),
                rtol=1e-15,
            )


def test_toml_issue_layout_loads():
    s = scheme_files.loads(
        'name = "my-scheme"\n[[segments]]\nkind = "dwell"\nduration = 150.0\n'
        '[[segments]]\nkind = "rotate"\naxis = "z"\nangle_deg = 180.0\nduration = 10.0\n'
    )
    assert s.segments[1] == scheme.Rotate("z", math.pi, 10.0, 5.0)


BAD_TOML = [
    ('[[segments]]\nkind = "dwell"\nduration = -5.0\n', "segments[0].duration: must be > 0, got -5"),
    ('[[segments]]\nkind = "dwell"\nduration = 0.0\n', "segments[0].duration: must be > 0, got 0"),
    ('[[segments]]\nkind = "dwell"\nduration = nan\n', "segments[0].duration: must be finite"),
    ('[[segments]]\nkind = "dwell"\nduration = "ten"\n', "segments[0].duration: expected a number, got 'ten'"),
    (
        '[[segments]]\nkind = "rotate"\naxis = "w"\nangle_deg = 90.0\nduration = 5.0\n',
        "segments[0].axis: must be one of x, y, z; got 'w'",
    ),
    ('[[segments]]\nkind = "dwell"\nduraton = 5.0\n', "segments[0]: unknown key 'duraton'"),
    ('nme = "x"\n[[segments]]\nkind = "dwell"\nduration = 5.0\n', "unknown key 'nme'"),
    ('name = "empty"\nsegments = []\n', "segments: expected a non-empty array"),
    ('[[segments]]\nkind = "spin"\nduration = 5.0\n', "segments[0].kind: must be one of dwell, rotate; got 'spin'"),
    (
        '[[segments]]\nkind = "rotate"\naxis = "z"\nangle_deg = 180.0\nduration = 10.0\nramp = 6.0\n',
        "segments[0].ramp: must be <= half the duration",
    ),
    ('[[segments]]\nkind = "rotate"\naxis = "z"\nduration = 10.0\n', "segments[0].angle_deg: missing"),
    ("this is not toml", "not valid TOML"),
]


@pytest.mark.parametrize("text,msg", BAD_TOML)
def test_bad_scheme_toml_names_field_and_value(text, msg):
    with pytest.raises(ValueError) as e:
        scheme_files.loads(text)
    assert msg in str(e.value)


def test_bad_library_arguments():
    with pytest.raises(ValueError, match="segments: scheme 'x' has no segments"):
        scheme.Scheme("x", [])
    with pytest.raises(ValueError, match=r"duration_s: must be > 0, got -1"):
        scheme.Dwell(-1.0)
    with pytest.raises(ValueError, match=r"segments\[1\].duration_s: must be > 0, got -1"):
        scheme.Scheme("x", [scheme.Dwell(1.0), scheme.Dwell._make((-1.0,))])  # _make skips the type's checks
    with pytest.raises(ValueError, match="angle_rad: must be finite"):
        scheme.Rotate("z", float("nan"), 10.0)
    with pytest.raises(ValueError, match="scheme: must be one of"):
        scheme.preset("four-position")


@pytest.mark.parametrize("ramp_s, worst_arcsec", [(0.05, 0.006), (0.1, 0.001)])
def test_the_shortest_ramps_accepted_are_integrated(ramp_s, worst_arcsec):
    """An ideal IMU from a perfect start through a turn whose ramps start mid-sample: 0.001 s ramps
    (refused now) ended 64.8" off; 5 samples (the shortest accepted) keep the error below 0.006"."""
    import aligncore as ac

    ac.enable_x64()
    s = scheme.Scheme("j", [scheme.Dwell(25.005), scheme.Rotate("z", math.pi, 10.0, ramp_s), scheme.Dwell(24.995)])
    rec = ac.free_inertial(s, imu="ideal")
    assert float(abs(rec.phi_rad).max()) * 206264.806 < worst_arcsec
    with pytest.raises(ValueError, match=r"segments\[1\]\.ramp: .* of scheme 'j' is shorter than 5 samples"):
        ac.free_inertial(s, imu="ideal", fs_hz=40.0)  # 2 and 4 samples


def test_peak_acceleration_and_table_angles_match_the_sampled_profile():
    s = scheme.Scheme(
        "s",
        [
            scheme.Dwell(5.0),
            scheme.Rotate("z", math.pi, 10.0, ramp_s=3.0),
            scheme.Dwell(5.0),
            scheme.Rotate("y", -math.pi / 2, 8.0),
            scheme.Rotate("z", -1.5 * math.pi, 12.0),
            scheme.Dwell(5.0),
        ],
    )
    prof = scheme.to_profile(s)
    t = jnp.linspace(0.0, scheme.total_time_s(s), 450001)
    acc = np.asarray(scheme.segment_accels(prof, t))
    for i, seg in enumerate(s.segments):
        assert np.max(np.abs(acc[:, i])) == pytest.approx(scheme.peak_accel_radps2(seg), rel=1e-6, abs=1e-12)
    ang = np.max(np.abs(np.asarray(scheme.table_angles(prof, t))), axis=0)
    np.testing.assert_allclose(scheme.table_angle_extremes_rad(s), ang, rtol=1e-9)
    np.testing.assert_allclose(scheme.table_angle_extremes_rad(s), [0.0, math.pi / 2, math.pi])
    with pytest.raises(
        ValueError, match=r"scheme 's': the turntable reaches 180 deg about z, outside the angle range \+-170 deg"
    ):
        scheme.check_angle_range(s, 170.0)
    with pytest.raises(ValueError, match=r"segments\[1\]: peak acceleration"):
        scheme.check_accel_limit(s, 5.0)
    with pytest.raises(ValueError, match="accel_limit_dps2: must be > 0"):
        scheme.check_accel_limit(s, 0.0)
