"""The verdict on an aligned log: the NIS band against chi-square draws, and the likely cause of a NIS above it."""

import numpy as np
import pytest

from aligncore import filter as kf
from aligncore.filter import innovations

RNG = np.random.default_rng(11)


@pytest.mark.parametrize("n", [5, 200, 5000])
def test_the_nis_band_holds_999_of_1000_means_of_chi_square_draws(n):
    means = RNG.chisquare(3, size=(20000, n)).mean(1) if n < 5000 else RNG.gamma(1.5 * n, 2.0 / n, size=200000)
    lo, hi = kf.innovations.nis_band(n)
    np.testing.assert_allclose([np.mean(means < lo), np.mean(means > hi)], [5e-4, 5e-4], atol=4e-4)


def test_the_normal_quantile_matches_known_values():
    q = innovations._normal_quantile
    np.testing.assert_allclose([q(0.5), q(0.975), q(0.9995), q(0.01)], [0.0, 1.959964, 3.290527, -2.326348], atol=2e-6)


def test_the_autocorrelation_time_of_white_and_of_ar1_series():
    assert innovations.autocorrelation_time(RNG.normal(size=20000)) < 1.1
    x = np.zeros(200000)
    e = RNG.normal(size=x.size)
    for i in range(1, x.size):
        x[i] = 0.9 * x[i - 1] + e[i]
    np.testing.assert_allclose(innovations.autocorrelation_time(x), 19.0, rtol=0.2)  # (1 + 0.9) / (1 - 0.9)


def _nu(n, dt=0.1):
    return RNG.normal(size=(n, 3)) * 0.01, np.arange(1, n + 1) * dt


def test_the_likely_cause_from_the_innovations_structure():
    nu, t = _nu(3000)
    nis = np.sum((nu / 0.01) ** 2, 1)
    assert innovations.likely_cause(nis * 50.0, nu, 0.1)[0] == "white"
    decay = nis * (1.0 + 1000.0 * np.exp(-t / 30.0))
    assert innovations.likely_cause(decay, nu, 0.1)[0] == "start"
    sway = nu + 0.05 * np.sin(2 * np.pi * t / 8.0)[:, None]
    key, text = innovations.likely_cause(nis * 50.0, sway, 0.1)
    assert key == "periodic" and "period 8.0" in text  # 8 s falls between two bins of the 300 s record


def test_assess_flags_only_a_filter_that_is_too_sure_of_itself():
    nu, t = _nu(6000)
    chi = np.sum((nu / 0.01) ** 2, 1)
    assert kf.assess(chi, nu, t, 60.0).consistent
    low = kf.assess(chi * 1e-6, nu, t, 60.0)  # an exact simulated log: conservative, no reason to distrust it
    assert low.consistent and low.reasons == [] and low.cause is None
    high = kf.assess(chi * 1.5, nu, t, 60.0)
    assert not high.consistent and high.cause == "white" and "above its 99.9 % band" in high.reasons[0]


def test_assess_flags_auto_tuning_that_did_not_converge_or_absorbed_a_start_error():
    nu, t = _nu(6000)
    chi = np.sum((nu / 0.01) ** 2, 1)
    auto = kf.AutoTuning([[1e-4] * 3, [2e-4] * 3], [50.0, 3.1], False)
    v = kf.assess(chi, nu, t, 60.0, auto=auto)
    assert not v.consistent and "did not converge" in v.reasons[0]
    decaying = chi * (1.0 + 100.0 * np.exp(-(t - 60.0) / 40.0)) / 8.0
    v = kf.assess(decaying, nu, t, 60.0, auto=auto._replace(converged=True))
    assert not v.consistent and v.cause == "start" and "absorb a start error into R" in v.reasons[0]
