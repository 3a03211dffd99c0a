"""The zero-velocity measurement of a swaying base refers to its rotation centre (filter.ins lever-arm compensation)."""

import jax
import jax.numpy as jnp
import pytest

from aligncore import filter as kf
from aligncore import units
from aligncore.filter import ins as ins_mod
from aligncore.physics import earth, frames, scheme, signals
from aligncore.physics import sensor_errors as se
from aligncore.physics import sway as sw

SITE = earth.site()
LEVER = [0.3, 0.5, 1.0]
SWAY = sw.make_sway([2.0, 3.0, 1.0], [6.0, 8.0, 10.0], [0.0, 30.0, 60.0], LEVER)
EULER = (0.01, -0.02, 0.7)


@pytest.mark.slow
def test_lever_arm_velocity_from_the_gyros_is_the_truths_imu_velocity():
    """From the last two ideal samples of each 0.1 s step of a swaying, turning run, against the truth's v^n.

    Measured over 60 s at 100 Hz (|v| up to 0.06 m/s): 3.3e-6 m/s extrapolated to the step's end;
    6.1e-4 m/s from the last sample's rate alone (what the extrapolation is for).
    """
    c = frames.euler_to_dcm(jnp.asarray(EULER))
    prof = scheme.run_profile(scheme.preset("two-position", 60.0))
    dt, t_end = 0.01, jnp.arange(1, 601) * 0.1

    def v_lever(te, extrapolate):
        dth, _ = signals.ideal_increments(prof, SITE, c, jnp.stack([te - dt, te]), dt, SWAY)
        w = 1.5 * dth[1] / dt - 0.5 * dth[0] / dt if extrapolate else dth[1] / dt
        table = (scheme.turntable_dcm(prof, te), scheme.turntable_rate_p(prof, te))
        return ins_mod.lever_arm_velocity(SWAY.lever_arm_m, signals.true_c_n_p(prof, c, te, SWAY), w, SITE, table)

    truth = sw.imu_velocity_n(SWAY, c, t_end)
    err = jnp.max(jnp.abs(jax.vmap(lambda te: v_lever(te, True))(t_end) - truth))
    err1 = jnp.max(jnp.abs(jax.vmap(lambda te: v_lever(te, False))(t_end) - truth))
    assert float(err) < 1e-5
    assert float(err1) > 1e-4
    assert float(jnp.max(jnp.abs(truth))) > 0.05


def _swaying_run(lever_arm_m, covariance="computed"):
    setup = kf.make_setup(scheme.preset("two-position", 60.0), se.preset("paper"), body_euler_rad=EULER, sway=SWAY)
    setup = setup._replace(tuning=kf.make_tuning(se.preset("paper"), lever_arm_m=lever_arm_m))
    cfg = kf.RunConfig(filter=kf.FilterConfig(covariance=covariance, specific_force="measured"), time_s=60.0)
    res = kf.align(setup, jax.random.PRNGKey(0), cfg)
    return units.rad_to_arcsec(float(res.record.euler_err_rad[-1, 2])), units.rad_to_arcsec(float(res.sigma[-1, 2]))


@pytest.mark.slow
@pytest.mark.parametrize("covariance", ["computed", "nominal"])
def test_swaying_alignment_needs_the_lever_arm_compensation(covariance):
    """Heading after 60 s on a swaying base (lever arm 1.2 m), paper IMU, one run.

    Measured: computed -205" (sigma 255"), nominal +44" (sigma 269"); without the
    compensation 56078" (sigma 36") and 3673" (sigma 43"): the sway velocity read as INS error.
    """
    yaw, sigma = _swaying_run(LEVER, covariance)
    assert abs(yaw) < 3 * sigma
    yaw0, sigma0 = _swaying_run(None, covariance)
    assert abs(yaw0) > 20 * sigma0 and abs(yaw0) > 10 * abs(yaw)


def test_lever_arm_compensation_needs_the_measured_specific_force():
    setup = kf.make_setup(scheme.preset("two-position", 60.0), se.preset("paper"), sway=SWAY)
    setup = setup._replace(tuning=kf.make_tuning(se.preset("paper"), lever_arm_m=LEVER))
    with pytest.raises(ValueError, match="filter.specific_force: the lever-arm compensation .* needs specific_force='measured'"):
        kf.config.check_start(setup, kf.RunConfig(time_s=60.0))


@pytest.mark.parametrize(
    "lever, message",
    [
        ([0.0, float("nan"), 0.0], r"filter.lever_arm_m\[1\]: must be finite, got nan"),
        ([0.0, 0.0, 101.0], r"filter.lever_arm_m: its length must be <= 100 m, got 101 m"),
        ([1.0, 2.0], r"filter.lever_arm_m: expected 3 values, got 2"),
    ],
)
def test_make_tuning_refuses_a_bad_lever_arm(lever, message):
    with pytest.raises(ValueError, match=message):
        kf.make_tuning(se.preset("paper"), lever_arm_m=lever)
