"""The overlapping Allan variance against allantools, its edf, the Gauss-Markov shape, and the fits of known noise."""

import math

import numpy as np
import pytest

from aligncore.studies import allan


def _markov(rng, n, dt, sigma, tau):
    """A first-order Gauss-Markov rate (n,), exact discretisation, started stationary."""
    phi = math.exp(-dt / tau)
    e = sigma * math.sqrt(1 - phi * phi) * rng.standard_normal(n)
    e[0] = sigma * rng.standard_normal()
    out = np.empty(n)
    m = 0.0
    for k in range(n):  # small n only
        m = phi * m + e[k] if k else e[0]
        out[k] = m
    return out


def test_octave_factors_reach_a_tenth_of_the_log():
    assert allan.octave_factors(1000).tolist() == [1, 2, 4, 8, 16, 32, 64]
    assert allan.octave_factors(9).size == 0


def test_oadev_equals_allantools_to_1e_12():
    allantools = pytest.importorskip("allantools")
    rng = np.random.default_rng(3)
    n, dt = 50000, 0.005
    d = 7.3e-5 * dt + 1e-6 * math.sqrt(dt) * rng.standard_normal(n) + np.cumsum(1e-9 * rng.standard_normal(n)) * dt
    ms = allan.octave_factors(n)
    ours = np.sqrt(allan.overlapping_avar(d, dt, ms))
    taus, theirs, _, ns = allantools.oadev(d / dt, rate=1.0 / dt, data_type="freq", taus=ms * dt)
    assert np.allclose(taus, ms * dt, rtol=0, atol=1e-15)
    assert np.max(np.abs(ours / theirs - 1.0)) < 1e-12
    two = allan.overlapping_avar(np.stack([d, 2 * d], axis=1), dt, ms)
    assert np.allclose(two[:, 1], 4 * two[:, 0], rtol=1e-13)


def test_edf_is_nist_table_5_as_allantools_has_it():
    allantools = pytest.importorskip("allantools")
    for alpha in (2, 1, 0, -1, -2):
        for n, m in ((1001, 1), (1001, 2), (100001, 64), (50, 4)):
            assert allan.edf(n, m, alpha) == pytest.approx(allantools.edf_simple(n, m, alpha), rel=1e-12)


def test_the_gauss_markov_shape_limits_and_peak():
    u = np.array([1e-6, 1e-3, 0.4999999, 0.5000001, 1e3, 1e6])
    g = allan.markov_avar_shape(u)
    assert g[0] == pytest.approx(2 * u[0] / 3, rel=1e-5) and g[1] == pytest.approx(2 / 3 * u[1] - u[1] ** 2 / 2, rel=1e-6)
    assert g[2] == pytest.approx(g[3], rel=1e-6)  # series and closed form meet
    assert g[5] == pytest.approx(2 / u[5], rel=1e-5)
    uu = np.geomspace(0.5, 5, 20001)
    s = np.sqrt(allan.markov_avar_shape(uu))
    assert uu[np.argmax(s)] == pytest.approx(allan.MARKOV_PEAK_U, rel=1e-3)
    assert s.max() == pytest.approx(allan.MARKOV_PEAK_HEIGHT, rel=1e-3)


def test_the_gauss_markov_shape_is_the_variance_of_a_simulated_process():
    rng = np.random.default_rng(0)
    n, dt, tau = 400000, 0.1, 2.0
    phi = math.exp(-dt / tau)
    from scipy.signal import lfilter  # a JAX dependency, test only

    m = lfilter([1.0], [1.0, -phi], math.sqrt(1 - phi * phi) * rng.standard_normal(n))
    ms = np.array([4, 16, 64])
    av = allan.overlapping_avar(m * dt, dt, ms)
    # the rate is sampled, not averaged over each sample: compare at taus of many samples
    assert np.allclose(av, allan.markov_avar_shape(ms * dt / tau), rtol=0.06)


def test_white_and_quantisation_noise_come_back_within_their_intervals():
    rng = np.random.default_rng(1)
    n, dt = 200000, 0.01
    white, q = 2e-5, 3e-6  # rad/sqrt(s), rad
    x = q * rng.standard_normal(n + 1)
    d = white * math.sqrt(dt) * rng.standard_normal(n) + np.diff(x)
    fit = allan.fit_terms(d, dt)
    assert fit.consistent
    w, qt = fit.terms["white"], fit.terms["quantization"]
    assert w.resolved and w.lo <= white <= w.hi and (w.hi - w.lo) / white < 0.1
    assert qt.resolved and qt.lo <= q <= qt.hi
    assert not fit.terms["rate_random_walk"].resolved and fit.terms["rate_random_walk"].lo == 0.0
    c = fit.curve
    assert np.all(c.lo < c.sigma) and np.all(c.sigma < c.hi) and c.alpha[0] == 2 and c.alpha[-1] == 0


def test_a_rate_random_walk_comes_back_within_its_interval():
    rng = np.random.default_rng(2)
    n, dt = 400000, 0.05
    white, k = 1e-4, 2e-6  # rad/sqrt(s), rad/s/sqrt(s)
    rate = np.cumsum(k * math.sqrt(dt) * rng.standard_normal(n))
    d = rate * dt + white * math.sqrt(dt) * rng.standard_normal(n)
    fit = allan.fit_terms(d, dt)
    t = fit.terms["rate_random_walk"]
    assert t.resolved and t.lo <= k <= t.hi
    assert fit.terms["white"].lo <= white <= fit.terms["white"].hi


def test_a_markov_drift_longer_than_the_log_allows_is_named_with_the_length_it_needs():
    rng = np.random.default_rng(4)
    n, dt = 20000, 0.1  # 2000 s
    d = _markov(rng, n, dt, 2e-5, 400.0) * dt + 1e-6 * math.sqrt(dt) * rng.standard_normal(n)
    t = allan.fit_terms(d, dt).terms["markov"]
    assert not t.resolved
    assert "too short for the Markov correlation time" in t.note or "not resolved" in t.note
    if "too short" in t.note:
        assert "needs a log of at least" in t.note


def test_too_few_samples_are_refused():
    with pytest.raises(ValueError, match="the fit needs 3"):
        allan.fit_terms(np.zeros(30) + 1e-6, 0.01)
