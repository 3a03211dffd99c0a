"""Issue 'one public Python API': the jaxtyping shapes in the signatures hold at runtime.

The library never checks them itself (no decorator, no cost); here a handful of functions
are wrapped in ``jaxtyped(typechecker=beartype)``: the shapes they are called with in a run
pass, and a wrong shape (or dimensions that disagree between arguments) raises.
"""

import typing

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from beartype import beartype
from jaxtyping import TypeCheckError, jaxtyped

from aligncore import filter as kf
from aligncore.filter import ins as ins_mod
from aligncore.filter import kalman, model
from aligncore.physics import earth, frames, scheme, signals, strapdown
from aligncore.physics import sensor_errors as se


def checked(fn):
    return jaxtyped(typechecker=beartype)(fn)


SITE = earth.site()
FCFG = kf.THIRTEEN_STATE
N = kf.n_states(FCFG)
PAPER = se.preset("paper")


def _spd(n, seed=0):
    a = np.random.default_rng(seed).normal(size=(n, n))
    return jnp.asarray(a @ a.T + n * np.eye(n))


def test_frames_shapes():
    skew, rv2dcm, att_err, qmul = (
        checked(f) for f in (frames.skew, frames.rotvec_to_dcm, frames.attitude_error, frames.quat_mul)
    )
    assert skew(jnp.ones(3)).shape == (3, 3)
    assert skew(jnp.ones((5, 3))).shape == (5, 3, 3)  # batched
    assert rv2dcm(np.zeros((2, 4, 3))).shape == (2, 4, 3, 3)  # NumPy input is array-like
    c = rv2dcm(jnp.asarray([1e-3, -2e-3, 3e-3]))
    assert att_err(c, jnp.eye(3)).shape == (3,)
    assert qmul(jnp.ones((2, 4)), jnp.ones((2, 4))).shape == (2, 4)
    with pytest.raises(TypeCheckError):
        skew(jnp.ones(4))
    with pytest.raises(TypeCheckError):
        rv2dcm(jnp.ones((3, 2)))
    with pytest.raises(TypeCheckError):
        att_err(jnp.eye(3), jnp.eye(4))
    with pytest.raises(TypeCheckError):
        qmul(jnp.ones((2, 4)), jnp.ones((3, 4)))  # the batch dimensions must agree


def test_strapdown_and_signals_shapes():
    init, step, ideal = checked(strapdown.init), checked(strapdown.step), checked(signals.ideal_increments)
    prof = scheme.to_profile(scheme.preset("two-position", 60.0))
    dth, dv = ideal(prof, SITE, jnp.eye(3), jnp.arange(1, 11) * 0.01, 0.01)
    assert dth.shape == dv.shape == (10, 3)
    s = init(jnp.eye(3), SITE)
    s = step(strapdown.StrapdownConfig(), s, dth[0], dv[0], 0.01, SITE)
    for name, hint in typing.get_type_hints(strapdown.NavState).items():  # the fields hold their annotated shapes
        assert isinstance(getattr(s, name), hint), name
    with pytest.raises(TypeCheckError):
        step(strapdown.StrapdownConfig(), s, dth[:2], dv[0], 0.01, SITE)
    with pytest.raises(TypeCheckError):
        init(jnp.eye(4), SITE)
    with pytest.raises(TypeCheckError):
        ideal(prof, SITE, jnp.eye(2), jnp.arange(1, 11) * 0.01, 0.01)


def test_kalman_shapes():
    gain, update, predict, nees = (checked(f) for f in (kalman.gain, kalman.update, kalman.predict, kalman.normalized_error))
    P, H, R = _spd(N), kf.states.measurement_matrix(FCFG, jnp.float64), _spd(3, 1)
    assert gain(P, H, R).shape == (N, 3)
    x, P1, K = update(jnp.zeros(N), P, jnp.ones(3), H, R)
    assert x.shape == (N,) and P1.shape == (N, N) and K.shape == (N, 3)
    step = kalman.accumulate(kalman.empty_step(N, jnp.float64), jnp.zeros((N, N)), jnp.zeros((N, N)), 0.01)
    assert predict(x, P, step)[1].shape == (N, N)
    assert nees(R, jnp.ones(3)).shape == ()
    with pytest.raises(TypeCheckError):
        gain(P, kf.states.measurement_matrix(kf.TWELVE_STATE, jnp.float64), R)  # H (3, 12) against P (13, 13)
    with pytest.raises(TypeCheckError):
        gain(P, H, _spd(2))
    with pytest.raises(TypeCheckError):
        update(jnp.zeros(N + 1), P, jnp.ones(3), H, R)
    with pytest.raises(TypeCheckError):
        nees(R, jnp.ones(4))


def test_model_and_ins_shapes():
    cm, comp, est_c = checked(model.continuous_model), checked(model.compensate), checked(ins_mod.estimated_c_n_p)
    F, Q = cm(FCFG, PAPER, jnp.eye(3), jnp.zeros(3), jnp.asarray([0.0, 0.0, 9.8]), SITE.lat_rad, SITE.height_m)
    assert F.shape == Q.shape == (N, N)
    c = model.compensation(FCFG, jnp.zeros(N))
    assert comp(c, jnp.ones(3), jnp.ones(3), 0.01)[0].shape == (3,)
    ins = kf.ins.Ins(strapdown.init(jnp.eye(3), SITE), jnp.zeros(N), jnp.zeros(N))
    scale = jnp.asarray(kf.states.state_scale(FCFG))
    assert est_c(ins, scale).shape == (3, 3)
    with pytest.raises(TypeCheckError):
        cm(FCFG, PAPER, jnp.eye(3), jnp.zeros(2), jnp.zeros(3), SITE.lat_rad, SITE.height_m)
    with pytest.raises(TypeCheckError):
        comp(c, jnp.ones((2, 3)), jnp.ones(3), 0.01)
    with pytest.raises(TypeCheckError):
        est_c(ins, jnp.ones((2, N)))
    sigma = checked(kf.ins.sigma_si)
    assert sigma(_spd(N), scale).shape == (N,)
    with pytest.raises(TypeCheckError):
        sigma(_spd(N), scale[:5])  # scale (5,) against P (13, 13)


def test_ins_filter_step_shapes():
    """The whole INS + filter step of a computed-mode run, checked, inside jit (shapes are static)."""
    cfg = kf.RunConfig(filter=FCFG._replace(covariance="computed"), time_s=60.0)
    tuning = kf.make_tuning(PAPER)
    c = ins_mod.step_constants(cfg.filter, tuning, cfg.fs_hz, jnp.float64)
    ins = kf.ins.Ins(strapdown.init(jnp.eye(3), SITE), jnp.zeros(N), jnp.zeros(N))
    step = checked(kf.ins.ins_filter_step)
    k = 10
    dth, dv = jnp.zeros((k, 3)), jnp.tile(jnp.asarray([0.0, 0.0, 0.098]), (k, 1))
    out = jax.jit(lambda ins, P: step(cfg, tuning, SITE, c, ins, P, dth, dv))(
        ins, kf.states.initial_covariance(cfg.filter, tuning)
    )
    assert out[1].shape == (N, N) and out[2].shape == (3,) and out[3].shape == (3, 3)
    with pytest.raises(TypeCheckError):
        step(cfg, tuning, SITE, c, ins, kf.states.initial_covariance(cfg.filter, tuning), dth, dv[:5])  # k must agree
