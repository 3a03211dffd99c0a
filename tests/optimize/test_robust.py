"""Robust designs (one objective over several latitudes or true IMUs, in one vmapped pass), the true-error source,
turntable limits."""

import math

import numpy as np
import pytest

from aligncore import filter as kf
from aligncore.io import imu_files
from aligncore.physics import earth
from aligncore.physics import scheme as scheme_mod
from optimize import cli as opt_cli
from optimize import design, objectives
from optimize.options import Optimiser, Turntable

ADAM_1 = Optimiser("adam", iterations=1)


def test_the_robust_objective_of_stacked_sites_is_the_max_or_rms_of_each_site_alone():
    spec = imu_files.resolve("paper")
    s = scheme_mod.preset("three-position", 60.0)
    cfg = kf.RunConfig(time_s=60.0)
    lats = (0.0, 45.0, 70.0)
    setups = [kf.make_setup(s, spec, site=earth.site(lat, 108.9, 400.0)) for lat in lats]
    alone = [objectives.scheme_objective(objectives.Problem(None, su, cfg), s, objectives.final_of_sigma) for su in setups]
    assert alone[0] < alone[1] < alone[2]  # the azimuth sigma grows with the latitude, about as 1 / cos(latitude)
    prob = objectives.Problem(None, objectives.stack_setups(setups), cfg, scenarios=3)
    worst = objectives.scheme_objective(prob, s, objectives.robust_of_sigma(objectives.final_of_sigma, "max"))
    tau = objectives.SMOOTH_MAX_TAU_ARCSEC
    assert max(alone) * (1 - 1e-12) <= worst <= max(alone) + tau * math.log(3)  # stacked and alone: two programs, last bits apart
    assert worst == pytest.approx(tau * math.log(sum(math.exp((a - max(alone)) / tau) for a in alone)) + max(alone), rel=1e-12)
    rms = objectives.scheme_objective(prob, s, objectives.robust_of_sigma(objectives.final_of_sigma, "mean"))
    assert rms == pytest.approx(math.sqrt(np.mean(np.square(alone))), rel=1e-12)
    with pytest.raises(ValueError, match="robust: must be one of max, mean; got 'worst'"):
        objectives.robust_of_sigma(objectives.final_of_sigma, "worst")


@pytest.fixture
def no_minimize(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("the optimiser ran before the options were refused")

    monkeypatch.setattr(design.minimizer, "minimize", refuse)


@pytest.mark.parametrize(
    "latitudes, message",
    [
        ([30.0], r"latitudes_deg: expected two or more latitudes, deg, got \[30.0\]"),
        ("0,70", "latitudes_deg: expected two or more latitudes"),
        ([0.0, 95.0], r"latitudes_deg\[1\]: must be <= 90, got 95"),
        ([0.0, 89.0], r"latitudes_deg\[1\] = 89: latitude_deg: 89 is within"),
        ([0.0, float("nan")], r"latitudes_deg\[1\]"),
    ],
)
def test_a_robust_design_refuses_bad_latitudes_before_it_optimises(no_minimize, latitudes, message):
    with pytest.raises(ValueError, match=message):
        design.optimize_scheme("three-position", total_time_s=120.0, latitudes_deg=latitudes)


@pytest.mark.parametrize(
    "options, message",
    [
        (
            dict(imu_scales=[1.0, 2.0]),
            "imu_scales: the filter's own sigma does not depend on the true IMU's error sizes; use source='true'",
        ),
        (dict(source="true", imu_scales=[1.0, -2.0]), r"imu_scales\[1\]: must be >= 0, got -2"),
        (dict(source="true", imu_scales=[1.0, float("nan")]), r"imu_scales\[1\]"),
        (dict(source="true", imu_scales="1,2"), "imu_scales: expected one or more factors"),
        (dict(source="true", imu_scales=[]), "imu_scales: expected one or more factors"),
        (dict(source="truth"), "source: must be one of filter, true, per-run; got 'truth'"),
    ],
)
def test_a_design_refuses_bad_sources_and_imu_scales_before_it_optimises(no_minimize, options, message):
    with pytest.raises(ValueError, match=message):
        design.optimize_scheme("three-position", total_time_s=120.0, **options)


def test_scaled_constants_scale_the_unit_as_built_and_keep_its_noise():
    from aligncore.physics import sensor_errors

    spec = imu_files.resolve("paper")
    s = sensor_errors.scaled_constants(spec, 3.0)
    for f in spec._fields:
        factor = 3.0 if f in sensor_errors.CONSTANT_FIELDS else 1.0
        np.testing.assert_array_equal(getattr(s, f), getattr(spec, f) * factor if f != "fixed" else spec.fixed)
    assert {"gyro_arw_radpsrs", "accel_vrw_mpsrs", "gyro_markov_tau_s", "fixed"} == set(spec._fields) - set(
        sensor_errors.CONSTANT_FIELDS
    )


def test_the_command_passes_the_source_and_the_imu_scales(fake_design, tmp_path):
    assert opt_cli.main(["optimize", "--source", "true", "--imu-scales", "0.5,1,2", "--out", str(tmp_path / "o")]) == 0
    (kw,) = fake_design.calls
    assert kw["source"] == "true" and kw["imu_scales"] == [0.5, 1.0, 2.0]
    assert opt_cli.main(["optimize", "--source", "true", "--imu-scales", "1,x", "--out", str(tmp_path / "o")]) == 2
    assert opt_cli.main(["optimize", "--sweep-time", "120,240", "--source", "true", "--out", str(tmp_path / "f")]) == 2


def test_the_command_passes_the_latitudes_and_the_mode(fake_design, tmp_path):
    assert (
        opt_cli.main(
            ["optimize", "--from", "three-position", "--latitudes", "0:70:3", "--robust", "mean", "--out", str(tmp_path / "o")]
        )
        == 0
    )
    (kw,) = fake_design.calls
    assert kw["latitudes_deg"] == [0.0, 35.0, 70.0] and kw["robust"] == "mean"
    assert opt_cli.main(["optimize", "--latitudes", "0:70", "--out", str(tmp_path / "o")]) == 2


@pytest.fixture
def fake_design(monkeypatch, designed):
    calls = []

    class Fake:
        def __init__(self):
            self.calls = calls

        def __call__(self, start=None, **kw):
            calls.append(dict(kw, start=start))
            return designed

    fake = Fake()
    monkeypatch.setattr(design, "optimize_scheme", fake)
    return fake


@pytest.mark.slow
def test_a_robust_design_lowers_its_worst_latitude_and_reports_every_one():
    lats = [0.0, 70.0]
    d = design.optimize_scheme("three-position", total_time_s=120.0, optimiser=Optimiser(iterations=3), latitudes_deg=lats)
    per = d.settings["scenarios"]
    assert per["latitude_deg"] == lats and per["imu_scale"] == [1.0, 1.0] and len(per["objective_arcsec"]) == 2 and d.healthy
    # The smooth maximum is >= the largest scenario, here equal to it: the design's figure (its value-and-gradient
    # program) and the report's (a sigma program) are two compiled programs that may round apart in the last bits.
    assert (
        d.best_objective_arcsec >= max(per["objective_arcsec"]) * (1 - 1e-12)
        and d.best_objective_arcsec < d.start_objective_arcsec
    )
    assert d.best_objective_arcsec <= d.presets_objective_arcsec["three-position"]
    assert d.noise_limit_arcsec == max(per["noise_limit_arcsec"]) and d.objective == "max over latitudes of final"


@pytest.mark.slow
def test_a_true_error_design_over_imu_scales_scores_the_presets_on_the_true_error_too():
    d = design.optimize_scheme("three-position", total_time_s=120.0, optimiser=ADAM_1, source="true", imu_scales=[1.0, 3.0])
    per = d.settings["scenarios"]
    assert d.objective == "max over IMU scales of true-error final" and d.settings["source"] == "true"
    assert per["imu_scale"] == [1.0, 3.0] and per["latitude_deg"] == [34.2, 34.2] and d.healthy
    assert per["objective_arcsec"][1] > per["objective_arcsec"][0]  # a worse unit as built aligns worse
    filter_only = design.optimize_scheme("three-position", total_time_s=120.0, optimiser=ADAM_1)
    # the same preset scored on the true error of its worst unit is above the filter's own sigma of it
    assert d.presets_objective_arcsec["three-position"] > filter_only.presets_objective_arcsec["three-position"] + 1.0


def test_the_command_passes_the_turntable_limits(fake_design, tmp_path):
    assert opt_cli.main(["optimize", "--accel-limit", "2", "--angle-range", "200", "--out", str(tmp_path / "o")]) == 0
    (kw,) = fake_design.calls
    assert kw["turntable"] == Turntable(accel_limit_dps2=2.0, angle_range_deg=200.0)


@pytest.mark.slow
def test_a_design_keeps_the_turntable_limits_and_names_the_presets_that_break_them():
    from aligncore.physics import scheme

    d = design.optimize_scheme(
        "three-position", total_time_s=120.0, optimiser=ADAM_1, turntable=Turntable(accel_limit_dps2=2.0, angle_range_deg=200.0)
    )
    scheme.check_accel_limit(d.scheme, 2.0)
    scheme.check_angle_range(d.scheme, 200.0)
    out = d.settings["presets_outside_limits"]
    assert (
        sorted(out) == ["rotation", "three-position", "two-position"]
        and "exceeds the acceleration limit 2 deg/s^2" in out["two-position"]
    )
    assert "outside the angle range +-200 deg" in out["rotation"] and d.settings["turntable"]["accel_limit_dps2"] == 2.0
