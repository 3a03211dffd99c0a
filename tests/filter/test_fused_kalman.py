"""The fused Kalman algebra of the per-run covariance mode against the dense LAPACK form.

The fused form (kalman.accumulate_rows, predict_rows, velocity_gain, velocity_joseph,
normalized_error_fused, ldl_pivots) must equal the dense one to rounding: 1e-10 relative in P
(each entry against sqrt(P_ii P_jj)) and in the state (against |x| + its sigma), on the paper's
three schemes, the 12-, 13- and full-state filters and the pyins fixture logs; and the per-run
program must hold no LAPACK custom call.
"""

import json
import math
import re
from functools import lru_cache
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from aligncore import filter as kf  # noqa: E402
from aligncore.filter import ins as ins_mod  # noqa: E402
from aligncore.physics import earth, frames, scheme, signals, strapdown  # noqa: E402
from aligncore.physics import sensor_errors as se  # noqa: E402
from aligncore.physics import sway as sw  # noqa: E402
from aligncore.studies import montecarlo as mc  # noqa: E402

TOL = 1e-10
FULL = kf.FilterConfig(gyro_sf_axes="xyz", gyro_misalignment=True)  # the CLI's --filter full (21 states)
EVERY_BLOCK = kf.FilterConfig(
    gyro_sf_axes="xyz", gyro_misalignment=True, gyro_markov=True, accel_sf=True, accel_misalignment=True
)
FILTERS = {"12": kf.TWELVE_STATE, "13": kf.THIRTEEN_STATE, "full": FULL, "13-sample": kf.FilterConfig(model_rate="sample")}
DATA = Path(__file__).resolve().parents[1] / "data"
SITE = earth.site()


def _spd(n, seed, cond=1e6):
    r = np.random.default_rng(seed)
    q, _ = np.linalg.qr(r.normal(size=(n, n)))
    return jnp.asarray(q @ np.diag(np.geomspace(1.0, 1.0 / cond, n)) @ q.T)


def _assert_P_close(a, b, tol=TOL):
    a, b = np.asarray(a), np.asarray(b)
    d = np.sqrt(np.abs(np.einsum("...ii->...i", b)))
    scale = d[..., :, None] * d[..., None, :]
    assert np.all(a[scale == 0] == b[scale == 0])  # a state without variance (the consider covariance's absent terms)
    rel = np.abs(a - b) / np.where(scale > 0, scale, 1.0)
    assert float(np.max(rel)) <= tol, float(np.max(rel))


# --- the pieces -------------------------------------------------------------------------------------


def test_unrolled_cholesky_and_solves_match_lapack():
    A = _spd(13, 0)
    L = kf.kalman.cholesky_unrolled(A)
    np.testing.assert_allclose(L, np.linalg.cholesky(np.asarray(A)), rtol=0, atol=1e-12)
    B = jnp.asarray(np.random.default_rng(1).normal(size=(13, 4)))
    np.testing.assert_allclose(kf.kalman.back_substitute(L, kf.kalman.forward_substitute(L, B)), np.linalg.solve(A, B), rtol=1e-8)
    assert bool(
        jnp.isnan(kf.kalman.cholesky_unrolled(jnp.diag(jnp.array([1.0, -1.0, 1.0])))).any()
    )  # as LAPACK: NaN, not a value


@pytest.mark.parametrize("lever_arm", [False, True])
def test_gain_and_joseph_update_match_the_dense_form(lever_arm):
    P = _spd(13, 2) * 40.0
    H = kf.states.measurement_matrix(kf.THIRTEEN_STATE, P.dtype)
    lever = None
    if lever_arm:  # attitude columns -[v_lever x], as kf.ins.lever_arm_columns
        lever = kf.ins.lever_arm_columns(jnp.array([0.8, -2.0, 0.4]), jnp.asarray(kf.states.state_scale(kf.THIRTEEN_STATE)))
        H = kf.ins.lever_arm_matrix(H, jnp.array([0.8, -2.0, 0.4]), jnp.asarray(kf.states.state_scale(kf.THIRTEEN_STATE)))
        assert float(jnp.max(jnp.abs(lever))) > 0.1  # a lever arm that H feels
    R = jnp.diag(jnp.array([0.3, 0.5, 0.7]))
    K, S, HP = kf.kalman.velocity_gain(P, R, 3, 0, lever)
    np.testing.assert_allclose(HP, H @ P, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(K, kf.kalman.gain(P, H, R), rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(S, kf.kalman.innovation_covariance(P, H, R), rtol=1e-14)
    K_any = K * 0.7  # the Joseph form holds for any gain (the consider covariance's)
    joseph = kf.kalman.velocity_joseph(P, K_any, HP, R, 3, 0, lever)
    _assert_P_close(joseph, kf.kalman.update_covariance(P, K_any, H, R), 1e-12)
    assert not np.allclose(joseph, P - K_any @ HP, rtol=1e-6)  # not (I - K H) P: that form needs the optimal gain
    P_opt = kf.kalman.velocity_joseph(P, K, HP, R, 3, 0, lever)
    _assert_P_close(P_opt, kf.kalman.update_covariance(P, K, H, R), 1e-12)
    assert float(jnp.max(jnp.abs(P_opt - P_opt.T))) == 0.0


def test_fused_normalized_error_matches_and_leaves_out_absent_states():
    P = _spd(13, 4)
    e = jnp.asarray(np.random.default_rng(5).normal(size=13))
    assert float(kf.kalman.normalized_error_fused(P, e)) == pytest.approx(float(kf.kalman.normalized_error(P, e)), rel=1e-10)
    P0 = P.at[12, :].set(0.0).at[:, 12].set(0.0)  # a state the IMU does not have
    assert float(kf.kalman.normalized_error_fused(P0, e)) == pytest.approx(float(kf.kalman.normalized_error(P0, e)), rel=1e-10)


def test_ldl_pivots_test_definiteness_and_bound_the_smallest_eigenvalue():
    P = _spd(13, 6, cond=1e9)
    d = np.asarray(kf.kalman.ldl_pivots(P))
    lam = np.linalg.eigvalsh(np.asarray(P))
    assert np.all(d > 0) and d.min() >= lam[0] * (1 - 1e-9)
    assert np.prod(d) == pytest.approx(np.prod(lam), rel=1e-6)  # det P = product of the pivots
    q, _ = np.linalg.qr(np.random.default_rng(7).normal(size=(13, 13)))
    bad = jnp.asarray(q @ np.diag(np.r_[np.ones(12), -1e-6]) @ q.T)  # one eigenvalue below zero
    h = kf.kalman.health(bad)
    assert float(h.min_pivot) <= 0 and np.isfinite(float(h.min_pivot)) and not bool(h.nan)


@pytest.mark.parametrize(
    "cfg",
    [kf.TWELVE_STATE, kf.THIRTEEN_STATE, FULL, EVERY_BLOCK, kf.FilterConfig(closed_loop=False)],
    ids=["12", "13", "full", "every-block", "13-open-loop"],
)
def test_error_model_is_zero_outside_the_dynamic_rows(cfg):
    """What accumulate_rows relies on: F's rows and Q's rows and columns outside dynamic_rows are exact zeros."""
    rows = kf.states.dynamic_rows(cfg)
    n = kf.n_states(cfg)
    keep = np.zeros(n, bool)
    for s, e in rows:
        keep[s:e] = True
    c = frames.rotvec_to_dcm(jnp.array([0.3, -0.2, 1.1]))
    w, f = jnp.array([1e-3, -2e-3, 0.5]), jnp.array([0.1, -0.2, 9.8])
    F, Q = kf.model.continuous_model(cfg, se.preset("paper"), c, w, f, SITE.lat_rad, SITE.height_m)
    J = jax.jacfwd(lambda x: kf.model.error_rates(cfg, se.preset("paper"), x, c, w, f, SITE))(jnp.full(n, 1e-4))
    for M in (F, Q, J):
        assert not np.any(np.asarray(M)[~keep])
    assert not np.any(np.asarray(Q)[:, ~keep])


@pytest.mark.parametrize("cfg", [kf.THIRTEEN_STATE, EVERY_BLOCK], ids=["13", "every-block"])
def test_accumulate_and_predict_rows_match_the_dense_step(cfg):
    rows, n = kf.states.dynamic_rows(cfg), kf.n_states(cfg)
    spec = se.preset("paper")
    dense, fused = kf.kalman.empty_step(n, jnp.float64), kf.kalman.empty_row_step(rows, n, jnp.float64)
    for i in range(10):
        c = frames.rotvec_to_dcm(jnp.array([0.01 * i, 0.2, 0.3 * i]))
        F, Q = kf.model.sample_model(cfg, spec, SITE, c, jnp.array([1e-4, 2e-6, 5e-3]), jnp.array([1e-4, -2e-4, 0.098]), 0.01)
        dense, fused = kf.kalman.accumulate(dense, F, Q, 0.01), kf.kalman.accumulate_rows(fused, F, Q, 0.01, rows)
    P, x = _spd(n, 8) * 10.0, jnp.asarray(np.random.default_rng(9).normal(size=n))
    xd, Pd = kf.kalman.predict(x, P, dense)
    xf, Pf = kf.kalman.predict_rows(x, P, fused, rows)
    _assert_P_close(Pf, Pd, 1e-13)
    np.testing.assert_allclose(xf, xd, rtol=1e-13, atol=1e-15)


# --- whole runs: the fused filter against the dense one ---------------------------------------------


def _scan(cfg, tuning, site, c0, dth, dv, algebra, consider=False):
    """P (and the consider covariance), the total estimate SI and S of every filter step, in ``algebra``."""
    fcfg = cfg.filter
    c = ins_mod.step_constants(fcfg, tuning, cfg.fs_hz, jnp.float64)
    n = kf.n_states(fcfg)
    ins0 = kf.ins.Ins(strapdown.init(c0, site), jnp.zeros(n), jnp.zeros(n))
    k = round(cfg.fs_hz / fcfg.update_hz)
    P0 = kf.states.initial_covariance(fcfg, tuning)
    if consider:
        P0 = (P0, kf.states.initial_covariance(ins_mod.consider_config(fcfg), tuning))

    def step(carry, xs):
        ins, P = carry
        ins, P, nu, S = kf.ins.ins_filter_step(cfg, tuning, site, c, ins, P, xs[0], xs[1], algebra=algebra)
        return (ins, P), (P, kf.ins.estimate_si(ins, c.scale), S, nu)

    m = dth.shape[0] // k * k
    f = jax.jit(lambda a, b: jax.lax.scan(step, (ins0, P0), (a[:m].reshape(-1, k, 3), b[:m].reshape(-1, k, 3)))[1])
    return f(jnp.asarray(dth), jnp.asarray(dv))


def _assert_runs_equal(fcfg, out_f, out_d, state_tol=TOL):
    (P_f, est_f, S_f, nu_f), (P_d, est_d, S_d, nu_d) = out_f, out_d
    for a, b in zip(jax.tree.leaves(P_f), jax.tree.leaves(P_d)):
        _assert_P_close(a, b)
    P = jax.tree.leaves(P_d)[0]
    sigma = np.sqrt(np.einsum("sii->si", np.asarray(P))) * kf.states.state_scale(fcfg)
    err = np.abs(np.asarray(est_f) - np.asarray(est_d)) / (np.abs(np.asarray(est_d)) + sigma)
    assert float(err.max()) <= state_tol, float(err.max())
    _assert_P_close(S_f, S_d)
    np.testing.assert_allclose(nu_f, nu_d, rtol=0, atol=TOL * float(np.sqrt(np.max(np.asarray(S_d)))))


def _preset_case(name, fcfg, time_s):
    cfg = kf.RunConfig(filter=fcfg._replace(covariance="computed"), time_s=time_s)
    setup = kf.make_setup(scheme.preset(name, time_s), se.preset("paper"))
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(7), cfg)
    truth = setup.truth
    c0 = frames.apply_attitude_error(signals.true_c_n_p(truth.profile, truth.c_n_b, 0.0, None), setup.phi0_rad)
    return cfg, setup.tuning, truth.site, c0, dth, dv


# default tier: one case (each compiles two scans); the slow tier runs every scheme x filter x consider
CASES = [("rotation", "13", 60.0, True), ("rotation", "13-sample", 60.0, True)]
SLOW_CASES = [(s, f, 120.0, c) for s in ("two-position", "rotation", "three-position") for f in FILTERS for c in (False, True)]


@pytest.mark.parametrize("name,filt,time_s,consider", CASES + [pytest.param(*c, marks=pytest.mark.slow) for c in SLOW_CASES])
def test_fused_filter_equals_the_dense_one_on_the_paper_schemes(name, filt, time_s, consider):
    cfg, tuning, site, c0, dth, dv = _preset_case(name, FILTERS[filt], time_s)
    _assert_runs_equal(
        cfg.filter,
        _scan(cfg, tuning, site, c0, dth, dv, "fused", consider),
        _scan(cfg, tuning, site, c0, dth, dv, "dense", consider),
    )


def test_fused_filter_equals_the_dense_one_on_a_swaying_base_with_a_lever_arm():
    """H's attitude columns (the lever-arm velocity of each step) in the fused update, with the consider covariance.

    P and S agree to 1e-12. The state does to 4e-12 but during the turn, where the x-accelerometer bias
    estimate's rounding difference peaks at 1.4e-10 of its |x| + sigma at 33.9 s (2.8e-10 with the former
    update, which multiplied out a dense H): the closed loop on a swaying base carries rounding further, so
    the state is held to 1e-9 here.
    """
    sway = sw.make_sway([2.0, 3.0, 1.0], [6.0, 8.0, 10.0], [0.0, 30.0, 60.0], [0.3, 0.5, 1.0])
    time_s = 60.0
    setup = kf.make_setup(scheme.preset("two-position", time_s), se.preset("paper"), body_euler_rad=(0.01, -0.02, 0.7), sway=sway)
    tuning = kf.make_tuning(se.preset("paper"), lever_arm_m=sway.lever_arm_m)
    cfg = kf.RunConfig(filter=kf.FilterConfig(covariance="computed", specific_force="measured"), time_s=time_s)
    dth, dv = kf.measurements(setup, jax.random.PRNGKey(3), cfg)
    truth = setup.truth
    c0 = frames.apply_attitude_error(signals.true_c_n_p(truth.profile, truth.c_n_b, 0.0, sway), setup.phi0_rad)
    args = (cfg, tuning, truth.site, c0, dth, dv)
    _assert_runs_equal(cfg.filter, _scan(*args, "fused", True), _scan(*args, "dense", True), state_tol=1e-9)


@pytest.mark.slow
def test_fused_open_loop_filter_equals_the_dense_one():
    cfg, tuning, site, c0, dth, dv = _preset_case("two-position", kf.FilterConfig(closed_loop=False), 60.0)
    _assert_runs_equal(cfg.filter, _scan(cfg, tuning, site, c0, dth, dv, "fused"), _scan(cfg, tuning, site, c0, dth, dv, "dense"))


@lru_cache(maxsize=None)
def _fixture(case):
    answers = np.load(DATA / "crosscheck_answers.npz")
    t = json.loads(str(answers["meta_json"]))["answers"]["tuning"]
    for name in ("crosscheck_logs_errorfree.npz", "crosscheck_logs_errors.npz", "crosscheck_answers.npz"):
        d = np.load(DATA / name)
        if f"{case}_dtheta_rad" in d.files:
            s = json.loads(str(d["meta_json"]))["site"]
            return d[f"{case}_dtheta_rad"], d[f"{case}_dv_mps"], d[f"{case}_c_n_p_truth"], s, t
    raise KeyError(case)


PYINS = [("two_position", 10.0, 120.0)]
SLOW_PYINS = [(c, r, 600.0) for c in ("static", "two_position", "three_position", "aligncore_two_position") for r in (1.0, 10.0)]


@pytest.mark.parametrize("case,rate_hz,time_s", PYINS + [pytest.param(*c, marks=pytest.mark.slow) for c in SLOW_PYINS])
def test_fused_filter_equals_the_dense_one_on_the_pyins_fixtures(case, rate_hz, time_s):
    """The 12-state filter of tests/filter/test_crosscheck_pyins.py, with its consider covariance."""
    dth, dv, c_truth, s, t = _fixture(case)
    n = round(time_s * 100.0)
    tuning = kf.make_tuning(
        se.make_spec(**t["spec_edge"]),
        initial_attitude_sigma_deg=t["initial_attitude_sigma_deg"],
        initial_velocity_sigma_mps=t["initial_velocity_sigma_mps"],
        velocity_noise_mps=0.01 * math.sqrt(rate_hz),
    )
    cfg = kf.RunConfig(filter=kf.FilterConfig(gyro_sf_axes="", update_hz=rate_hz, covariance="computed"), fs_hz=100.0)
    c0 = frames.apply_attitude_error(jnp.asarray(c_truth[0]), jnp.radians(jnp.asarray(t["phi0_enu_deg"], jnp.float64)))
    site = earth.site(s["lat_deg"], s["lon_deg"], s["height_m"])
    args = (cfg, tuning, site, c0, dth[:n], dv[:n])
    _assert_runs_equal(cfg.filter, _scan(*args, "fused", True), _scan(*args, "dense", True))


# --- no LAPACK call in a run ------------------------------------------------------------------------

LAPACK = re.compile(r"lapack|potrf|trsm|syevd|getrf|geqrf|gesdd", re.IGNORECASE)


def _per_run_program(fcfg):
    setup = kf.make_setup(scheme.preset("two-position", 60.0), se.preset("paper"))
    cfg = kf.RunConfig(filter=fcfg._replace(covariance="computed"), time_s=60.0)
    f = jax.jit(lambda ids: jax.vmap(lambda i: mc._per_run(setup, cfg, None, mc.run_key(0, i)))(ids))
    return f.lower(jax.ShapeDtypeStruct((16,), jnp.uint32))


@pytest.mark.slow
@pytest.mark.parametrize("fcfg", [kf.TWELVE_STATE, FULL, kf.FilterConfig(closed_loop=False)], ids=["12", "full", "13-open-loop"])
def test_per_run_program_holds_no_lapack_call(fcfg):
    calls = re.findall(r"custom_call\s*@(\w+)", _per_run_program(fcfg).as_text())
    assert not [c for c in calls if LAPACK.search(c)], calls


def test_compiled_per_run_program_holds_no_custom_call():
    """The 13-state chunk program after XLA's passes: no custom call at all (nothing to batch over the runs),
    and the boundaries of kalman.materialize survive them (F dt, the series, M, K, B: five per filter step)."""
    hlo = _per_run_program(kf.THIRTEEN_STATE).compile().as_text()
    assert "custom_call_target" not in hlo and not LAPACK.search(hlo)
    assert len(re.findall(r" conditional\(", hlo)) >= 5


def test_materialize_keeps_the_value_and_its_gradient():
    x = {"a": jnp.arange(3.0), "b": jnp.eye(2)}
    on = jnp.asarray(True)
    for got in (kf.kalman.materialize(x, on), kf.kalman.materialize(x, None)):
        assert all(np.array_equal(got[k], x[k]) for k in x)
    assert bool(jnp.isnan(kf.kalman.materialize(x, jnp.asarray(False))["a"]).all())  # the branch never taken is NaN
    g = jax.grad(lambda v: jnp.sum(kf.kalman.materialize(v, on) ** 2))(jnp.arange(3.0))
    np.testing.assert_array_equal(g, 2 * jnp.arange(3.0))
    batched = jax.vmap(lambda v, b: kf.kalman.materialize(v, b))(jnp.ones((4, 2)), jnp.ones(4, bool))  # a select
    np.testing.assert_array_equal(batched, jnp.ones((4, 2)))
