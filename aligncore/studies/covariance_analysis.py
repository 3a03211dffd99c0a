"""Linear covariance analysis of an alignment, pure and differentiable in the scheme.

It gives the filter's own P, the true error, its budget by error source, and observability.

The truth error state ``x_t`` has every error term (``FULL_TRUTH``: 33 states); the filter
state ``x_f`` is what ``cfg.filter`` configures. The filter's gains come from its own
Riccati recursion on the nominal attitude (exactly the nominal-covariance Monte Carlo).
Per filter step the augmented state ``z = [x_t; x_f]`` obeys::

    predict   z <- blkdiag(Phi_t, Phi_f) z + [w_t; 0]
    update    x_f <- x_f + K (H x_t - H x_f)          (the truth velocity has no noise)
    feedback  x_t <- x_t - M D x_f,  x_f <- (I - D) x_f      (closed loop; D: fed-back states)

with ``M`` embedding filter states into truth states. The estimation error is
``e = x_t - M x_f`` (after feedback, the INS's residual error), with mean from the fixed
initial attitude error and covariance from the random constants and the noises. One
forward pass carries the augmented transition (for the constants), one covariance per
noise source (ARW, VRW, Markov drive: masked blocks of the truth Q) and the mean, so the budget costs one pass.

**A swaying base** (``setup.truth.sway``): the truth's error model runs on the nominal swaying
motion with the measured specific force (``F[dv, phi] = [f^n x]`` with the sway's acceleration in
f^n, whatever ``cfg.filter.specific_force`` is: it is the truth). With a lever arm in the tuning the
filter's H is the lever-arm H of :func:`aligncore.filter.riccati.step_measurement_matrix`, and the
truth's H has the same attitude columns ``-[v_lever x]`` (what the compensated measurement reads of
the true attitude error). The gyro errors' share of the compensated lever-arm velocity
(``C_n_b (delta omega x r)``, 5e-8 m/s for 0.01 deg/h at 1 m) is left out.

**A coarse start** (``cfg.coarse_window_s`` > 0, ``setup.coarse`` from :func:`aligncore.filter.coarse_start`):
the filter starts at the window's end with the coarse covariance as P0
(:func:`aligncore.filter.riccati.start_covariance`). The truth starts there too, from the coarse
stage's first-order error (:class:`aligncore.filter.coarse.Sensitivity`): ``phi = sum_f S_f x_f + n``
with x_f every constant error term and the Markov drift of the truth spec, n the window's white
noise. So each constant's initial column is ``sigma_f`` on its own state plus ``S_f sigma_f`` on the
attitude (the cross terms with the sensor constants; the filter's P0 has the same ones,
:func:`aligncore.filter.coarse.initial_covariance`), and the window's ARW and VRW terms start the ARW
and VRW covariances (so :func:`error_budget` still adds up). The mean start error is zero in
attitude (``S_f x_f`` for the constants of a ``fixed`` spec) and, on a swaying base, minus the
IMU's lever-arm velocity at the window's end in velocity (the INS starts at rest, as the runs do).
The window's noise shares are the coarse stage's, computed with the filter's IMU, scaled by the
ratio of the truth's to the filter's summed ARW^2 (VRW^2): exact when the two IMUs' white noises
are proportional (the default: the same IMU).
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import filter as kf
from ..filter import config as filter_config
from ..filter import riccati
from ..io import imu_files, scheme_files
from ..physics import scheme as scheme_mod
from ..physics import signals
from ..physics import sway as sway_mod
from .scheme_runs import base_and_start, make_scheme_setup

FULL_TRUTH = kf.FilterConfig(gyro_sf_axes="xyz", gyro_misalignment=True, gyro_markov=True, accel_sf=True, accel_misalignment=True)


class Analysis(NamedTuple):
    """Covariance analysis at the records (SI, truth-state order of FULL_TRUTH).

    t_s (R,): the records' times, s (from a coarse start, those after the window). mean (R, N):
    mean estimation error (from the initial attitude error).
    var_const (R, N, N): covariance of the error from each random constant, summed.
    var_noise (3, R, N): diagonal variance from ARW, VRW and the Markov drift (in that order);
    (1, R, N), their sum, from ``analyse(..., split_noise=False)``.
    const_contrib (N_src, N): final variance of each estimation error from each
    initial truth state (constants and the Markov start), indexed by truth state.
    filter_sigma (R, n): the filter's own sigma. p0_filter (n,), pf_filter (n,): diagonal
    of the filter's P at the start and end (scaled units).
    """

    t_s: jnp.ndarray
    mean: jnp.ndarray
    var_const: jnp.ndarray
    var_noise: jnp.ndarray
    const_contrib: jnp.ndarray
    filter_sigma: jnp.ndarray
    p0_filter: jnp.ndarray
    pf_filter: jnp.ndarray


def embedding(fcfg, tcfg=FULL_TRUTH):
    """M (N_t, n_f): filter state j is truth state i."""
    tn, fn = kf.state_names(tcfg), kf.state_names(fcfg)
    m = np.zeros((len(tn), len(fn)))
    for j, name in enumerate(fn):
        m[tn.index(name), j] = 1.0
    return m


def _noise_masks(tcfg=FULL_TRUTH):
    """(3, N, N) 0/1 masks of the truth Q's blocks: ARW (phi), VRW (dv), Markov drive.

    The truth Q is block diagonal in exactly these sources (see filter.continuous_model).
    """
    n = kf.n_states(tcfg)
    out = np.zeros((3, n, n))
    for i, name in enumerate(("phi", "dv", "markov")):
        b = kf.states.block(tcfg, name)
        out[i, b, b] = 1.0
    return out


def _truth_initial(spec, phi0_rad, tcfg=FULL_TRUTH):
    """(mean (N,), sigma (N,)) of the initial truth state, scaled units."""
    fixed = spec.fixed
    mean, sig = [], []
    for b in kf.states.layout(tcfg):
        if b.name == "phi":
            mean.append(phi0_rad)
            sig.append(jnp.zeros(3, phi0_rad.dtype))
        elif b.name == "dv":
            mean.append(jnp.zeros(3, phi0_rad.dtype))
            sig.append(jnp.zeros(3, phi0_rad.dtype))
        elif b.name == "markov":
            mean.append(jnp.zeros(3, phi0_rad.dtype))
            sig.append(spec.gyro_markov_radps)
        else:
            v = getattr(spec, kf.states.SENSOR_FIELDS[b.name])
            mean.append(jnp.where(fixed, v, 0.0))
            sig.append(jnp.where(fixed, 0.0, v))
    s = jnp.asarray(kf.states.state_scale(tcfg), phi0_rad.dtype)
    return jnp.concatenate(mean) / s, jnp.concatenate(sig) / s


def truth_config(setup: kf.AlignSetup):
    """The truth's error-state structure: :data:`FULL_TRUTH`, with the measured specific force on a swaying base."""
    if setup.truth.sway is None:
        return FULL_TRUTH
    return kf.FilterConfig(**{**FULL_TRUTH._asdict(), "specific_force": "measured"})


def _coarse_truth_start(setup: kf.AlignSetup, cfg: kf.RunConfig, tcfg, n_noise: int):
    """The truth state at the end of a coarse window (module docstring), scaled units.

    Returns:
        (mean (N,), source columns A (N, N): the initial state is ``mean + A z`` with z the
        standard normal of each truth state's own constant, window noise covariances (n_noise, N, N):
        ARW, VRW, none (Markov drive), or their sum when ``n_noise`` is 1).
    """
    co = filter_config.shared_coarse(setup).nominal
    spec, believed = setup.truth_spec, setup.tuning.spec
    dtype = setup.truth.c_n_b.dtype
    N = kf.n_states(tcfg)
    s = jnp.asarray(kf.states.state_scale(tcfg), dtype)
    mean, sig = jnp.zeros(N, dtype), jnp.zeros(N, dtype)
    cols, phi_mean = jnp.zeros((3, N), dtype), jnp.zeros(3, dtype)
    for b in kf.states.layout(tcfg):
        if b.name in ("phi", "dv"):
            continue
        field = kf.states.SENSOR_FIELDS[b.name]
        v = getattr(spec, field)
        m_b, s_b = (
            (jnp.zeros_like(v), v) if b.name == "markov" else (jnp.where(spec.fixed, v, 0.0), jnp.where(spec.fixed, 0.0, v))
        )
        sens = getattr(co.sensitivity, field)  # (3, size): FULL_TRUTH has every axis of every term
        sl = slice(b.start, b.start + b.size)
        mean, sig = mean.at[sl].set(m_b), sig.at[sl].set(s_b)
        cols, phi_mean = cols.at[:, sl].set(sens * s_b), phi_mean + sens @ m_b
    mean = mean.at[0:3].set(phi_mean)
    if setup.truth.sway is not None:  # the INS starts at rest; the IMU moves with the lever arm
        v_end = sway_mod.imu_velocity_n(setup.truth.sway, setup.truth.c_n_b, jnp.asarray(cfg.coarse_window_s, dtype))
        mean = mean.at[3:6].set(-v_end)
    A = (jnp.diag(sig) + jnp.zeros((N, N), dtype).at[0:3].set(cols)) / s[:, None]
    noise = []
    for i, field in enumerate(("gyro_arw_radpsrs", "accel_vrw_mpsrs")):
        q_t, q_f = jnp.sum(getattr(spec, field) ** 2), jnp.sum(getattr(believed, field) ** 2)
        ratio = jnp.where(q_f > 0, q_t / jnp.where(q_f > 0, q_f, 1.0), 0.0)
        noise.append(jnp.zeros((N, N), dtype).at[0:3, 0:3].set(co.noise_cov_rad2[i] * ratio / jnp.outer(s[0:3], s[0:3])))
    noise.append(jnp.zeros((N, N), dtype))
    noise = jnp.stack(noise)
    return mean / s, A, noise if n_noise == 3 else jnp.sum(noise, 0, keepdims=True)


@partial(jax.jit, static_argnames=("cfg", "checkpoint", "substeps", "split_noise"))
def analyse(
    setup: kf.AlignSetup, cfg: kf.RunConfig, checkpoint: bool = True, substeps: int | None = None, split_noise: bool = True
) -> Analysis:
    """The covariance analysis of ``setup`` on its nominal attitude.

    The truth errors come from ``setup.truth_spec``, the filter from ``setup.tuning`` and
    ``cfg.filter``. On a swaying base (``setup.truth.sway``) and from a coarse start
    (``cfg.coarse_window_s`` > 0, with ``setup.coarse``) as the module docstring says: the
    records then start after the window, whose stage's error is the analysis's start.

    Args:
        setup: the run's arrays; float64.
        cfg: the run's settings (static).
        checkpoint: recompute each record and each filter step in reverse mode (nested), so
            gradient memory holds one carry per record (static).
        substeps: the models' intervals per filter step (``kf.riccati.step_intervals``): None for the
            runs' own model (``cfg.filter.model_rate``: one interval per step, or every IMU sample); m
            for m midpoints (a design objective, about k/m times cheaper) (static).
        split_noise: carry one covariance per noise source (for :func:`error_budget`), or one
            for all of them (the same :func:`rms`, about half the cost) (static).

    Returns:
        :class:`Analysis`.
    """
    fcfg, tcfg = cfg.filter, truth_config(setup)
    k, m_rec, n_rec = kf.config.steps(cfg)
    b0 = kf.config.coarse_records(cfg)
    scheme_mod.check_sampling(setup.truth.profile, cfg.fs_hz)
    dt = 1.0 / cfg.fs_hz
    truth, tuning, spec = setup.truth, setup.tuning, setup.truth_spec
    dtype = truth.c_n_b.dtype
    n, N = kf.n_states(fcfg), kf.n_states(tcfg)
    H_f = riccati.step_measurement_matrix(setup, cfg)  # s -> H (3, n): the lever-arm H with a lever arm
    H_t0 = kf.states.measurement_matrix(tcfg, dtype)
    lever = setup.tuning.lever_arm_m is not None and truth.sway is not None
    # phi and dv lead both layouts in the same units, so the truth's H takes the filter's attitude columns
    H_t = (lambda s: H_t0.at[:, 0:3].set(H_f(s)[:, 0:3])) if lever else (lambda s: H_t0)
    R = kf.states.measurement_noise(tuning)
    M = jnp.asarray(embedding(fcfg, tcfg), dtype)
    D = jnp.diag(jnp.asarray(kf.ins.fed_back_mask(fcfg), dtype)) if fcfg.closed_loop else jnp.zeros((n, n), dtype)
    E = jnp.concatenate([jnp.eye(N, dtype=dtype), -M], 1)  # e = x_t - M x_f
    masks = jnp.asarray(_noise_masks(tcfg) if split_noise else np.ones((1, N, N)), dtype)
    s_t = jnp.asarray(kf.states.state_scale(tcfg), dtype)
    s_f = jnp.asarray(kf.states.state_scale(fcfg), dtype)
    iv = kf.riccati.step_intervals(truth, cfg, substeps)

    def sample(carry, x):
        mf, mt, qs = carry
        c, dth, dv, h = iv.interval(x)
        F_f, Q_f = kf.model.sample_model(fcfg, tuning.spec, truth.site, c, dth, dv, h)
        F_t, Q_t = kf.model.sample_model(tcfg, spec, truth.site, c, dth, dv, h)
        p = kf.kalman.transition(F_t, h, iv.order)
        if iv.whole:  # the step's only interval: Q by the trapezoid rule, as the filter's own pass (kalman.whole_step)
            mf = kf.kalman.whole_step(F_f, Q_f, h, order=iv.order)
            qs = tuple(0.5 * h * (p @ (Q_t * mask) @ p.T + Q_t * mask) for mask in masks)
        else:
            mf = kf.kalman.accumulate(mf, F_f, Q_f, h, order=iv.order)
            qs = tuple(p @ q @ p.T + Q_t * mask * h for q, mask in zip(qs, masks))
        mt = p @ mt
        return (mf, mt, qs), None

    def filter_step(carry, s):
        P, psi, mean, covs = carry
        z0 = (kf.kalman.empty_step(n, dtype), jnp.eye(N, dtype=dtype), tuple(jnp.zeros((N, N), dtype) for _ in masks))
        (mf, mt, qs), _ = jax.lax.scan(sample, z0, iv.points(s))
        h_f = H_f(s)
        P, K, _ = kf.kalman.riccati_update(P, mf, h_f, R)
        A = jnp.block([[mt, jnp.zeros((N, n), dtype)], [jnp.zeros((n, N), dtype), mf.phi]])
        L = jnp.block([[jnp.eye(N, dtype=dtype), jnp.zeros((N, n), dtype)], [K @ H_t(s), jnp.eye(n, dtype=dtype) - K @ h_f]])
        Fb = jnp.block([[jnp.eye(N, dtype=dtype), -M @ D], [jnp.zeros((n, N), dtype), jnp.eye(n, dtype=dtype) - D]])
        G = Fb @ L
        T = G @ A
        psi = T @ psi
        mean = T @ mean
        covs = tuple(G @ (A @ cv @ A.T + jnp.zeros_like(cv).at[:N, :N].set(q)) @ G.T for cv, q in zip(covs, qs))
        return (P, psi, mean, covs), None

    fs = jax.checkpoint(filter_step) if checkpoint else filter_step
    per_rec = m_rec // k
    zero_covs = tuple(jnp.zeros((N + n, N + n), dtype) for _ in masks)
    if b0:  # the truth at the coarse window's end: S0 holds the source columns (N + n, N)
        m0, A0, noise0 = _coarse_truth_start(setup, cfg, tcfg, len(masks))
        S0 = jnp.concatenate([A0, jnp.zeros((n, N), dtype)])
        covs0 = tuple(c.at[:N, :N].set(q) for c, q in zip(zero_covs, noise0))
        project = lambda Epsi: Epsi @ S0  # noqa: E731
    else:  # independent constants: S0 holds their sigmas (N + n,)
        m0, sig0 = _truth_initial(spec, setup.phi0_rad, tcfg)
        S0 = jnp.concatenate([sig0, jnp.zeros(n, dtype)])
        covs0 = zero_covs
        project = lambda Epsi: Epsi * S0  # noqa: E731

    def record(carry, b):
        carry, _ = jax.lax.scan(fs, carry, b * per_rec + jnp.arange(per_rec))
        P, psi, mean, covs = carry
        Es = project(E @ psi)
        var_const = Es @ Es.T
        out = (
            E @ mean * s_t,
            var_const * s_t[:, None] * s_t[None, :],
            jnp.stack([jnp.diag(E @ cv @ E.T) for cv in covs]) * s_t**2,
            kf.ins.sigma_si(P, s_f),
        )
        return carry, out

    rec = jax.checkpoint(record) if checkpoint else record
    P0 = riccati.start_covariance(setup, cfg, fcfg)  # the tuning's, or the coarse stage's
    z_mean0 = jnp.concatenate([m0, jnp.zeros(n, dtype)])
    carry0 = (P0, jnp.eye(N + n, dtype=dtype), z_mean0, covs0)
    carry, (mean, var_const, var_noise, fsig) = jax.lax.scan(rec, carry0, jnp.arange(b0, n_rec))
    P_end, psi = carry[0], carry[1]
    contrib = (project(E @ psi) ** 2 * s_t[:, None] ** 2).T[:N]  # (N_src, N): source i -> variance of error j
    t_s = jnp.arange(b0 + 1, n_rec + 1, dtype=dtype) * m_rec * dt
    return Analysis(t_s, mean, var_const, jnp.swapaxes(var_noise, 0, 1), contrib, fsig, jnp.diag(P0), jnp.diag(P_end))


def rms(a: Analysis):
    """(R, N) predicted RMS of every estimation error, SI."""
    var = jnp.diagonal(a.var_const, axis1=1, axis2=2) + jnp.sum(a.var_noise, 0)
    return jnp.sqrt(a.mean**2 + var)


def sigma(a: Analysis):
    """(R, N) predicted standard deviation (without the mean), SI."""
    var = jnp.diagonal(a.var_const, axis1=1, axis2=2) + jnp.sum(a.var_noise, 0)
    return jnp.sqrt(var)


SOURCE_GROUPS = {
    "gyro bias": "eps",
    "gyro scale factor": "dkg",
    "gyro misalignment": "gmis",
    "gyro Markov drift (start)": "markov",
    "accel bias": "nabla",
    "accel scale factor": "dka",
    "accel misalignment": "amis",
}


def error_budget(a: Analysis, state: int = 2, per_axis: bool = True) -> dict:
    """Final variance (SI^2) of estimation error ``state`` (default phi_U) from each source.

    Constants per truth state (e.g. "gyro bias x"), the noises (ARW, VRW, Markov drive),
    and the initial attitude error (squared mean). They add up to the predicted RMS^2.
    ``a`` needs the noises split (``analyse(..., split_noise=True)``, the default).
    """
    if a.var_noise.shape[0] != 3:
        raise ValueError(
            "analysis: error_budget needs the noises split (analyse(..., split_noise=True)); "
            f"got {a.var_noise.shape[0]} noise source(s)"
        )
    names = kf.state_names(FULL_TRUTH)
    out = {}
    c = np.asarray(a.const_contrib[:, state])
    for label, block in SOURCE_GROUPS.items():
        sl = kf.states.block(FULL_TRUTH, block)
        if per_axis:
            for i in range(sl.start, sl.stop):
                out[f"{label} {names[i].split('_', 1)[1]}"] = float(c[i])
        else:
            out[label] = float(np.sum(c[sl]))
    for i, label in enumerate(("gyro ARW", "accel VRW", "gyro Markov drift (noise)")):
        out[label] = float(a.var_noise[i, -1, state])
    out["initial attitude error"] = float(a.mean[-1, state] ** 2)
    return out


def observability(a: Analysis, fcfg) -> dict:
    """P_final / P0 of each filter state's variance (1: nothing learned, 0: fully observed)."""
    ratio = np.asarray(a.pf_filter) / np.where(np.asarray(a.p0_filter) > 0, np.asarray(a.p0_filter), np.nan)
    return dict(zip(kf.state_names(fcfg), ratio.tolist()))


class Smoothed(NamedTuple):
    """Filter and fixed-interval (RTS) smoothed sigma of every filter state at the filter steps.

    SI units: t_s (S,), filtered (S, n), smoothed (S, n); smoothed_initial (n,) at t = 0.
    """

    t_s: jnp.ndarray
    filtered: jnp.ndarray
    smoothed: jnp.ndarray
    smoothed_initial: jnp.ndarray


@partial(jax.jit, static_argnames=("cfg",))
def smoothed_sigma(setup: kf.AlignSetup, cfg: kf.RunConfig) -> Smoothed:
    """Forward-backward (Rauch-Tung-Striebel) covariance of the filter's model.

    It is what an estimator that uses the whole record (backtracking) knows at each time. At
    the end it equals the filter's; earlier it can only be smaller.
    """
    fcfg = cfg.filter
    k, _, _ = kf.config.steps(cfg)
    dtype = setup.truth.c_n_b.dtype
    scale = jnp.asarray(kf.states.state_scale(fcfg), dtype)
    n_steps = cfg.n_samples // k
    step = kf.riccati.riccati_step(setup, cfg)

    def filter_step(P, s):
        Pf, (phi, _, Pp) = step(P, s)
        return Pf, (phi, Pp, Pf)

    P0 = kf.states.initial_covariance(fcfg, setup.tuning)
    _, (phis, Pps, Pfs) = jax.lax.scan(filter_step, P0, jnp.arange(n_steps))

    def back(Ps_next, xs):
        phi_next, Pp_next, Pf = xs
        G = jnp.linalg.solve(Pp_next, phi_next @ Pf).T  # Pf Phi^T Pp^-1 (Pp symmetric)
        Ps = kf.kalman.symmetrize(Pf + G @ (Ps_next - Pp_next) @ G.T)
        return Ps, Ps

    # smoothed P at steps S-2 .. 0 from step S-1 backwards, then the initial state
    _, Ps = jax.lax.scan(back, Pfs[-1], (phis[1:], Pps[1:], Pfs[:-1]), reverse=True)
    Ps = jnp.concatenate([Ps, Pfs[-1:]])
    G0 = jnp.linalg.solve(Pps[0], phis[0] @ P0).T
    P_init = kf.kalman.symmetrize(P0 + G0 @ (Ps[0] - Pps[0]) @ G0.T)
    sig = lambda P: jnp.sqrt(jnp.clip(jnp.diagonal(P, axis1=-2, axis2=-1), 0.0)) * scale  # noqa: E731
    t = jnp.arange(1, n_steps + 1, dtype=dtype) * k / cfg.fs_hz
    return Smoothed(t, sig(Pfs), sig(Ps), sig(P_init))


def covariance_analysis(
    scheme,
    *,
    imu="paper",
    time_s: float | None = None,
    fs_hz: float = signals.DEFAULT_RATE_HZ,
    site=None,
    filter: kf.FilterConfig = kf.THIRTEEN_STATE,
    filter_imu=None,
    base=None,
    coarse_window_s: float | None = None,
) -> Analysis:
    """The covariance analysis of one scheme: what a Monte Carlo of it would measure, in one pass.

    Args:
        scheme: a preset name, a scheme TOML path or a Scheme.
        imu: the truth IMU (preset name, TOML path or ImuSpec).
        time_s: alignment time, s (presets are scaled to it; default the scheme's own); with a
            coarse start, the whole alignment, window included.
        fs_hz: IMU sample rate, Hz.
        site: the site (default the paper's).
        filter: the filter's structure.
        filter_imu: the IMU the filter believes (default ``imu``).
        base: None (a still base), a base TOML path or a :class:`~aligncore.physics.sway.Sway`,
            as :func:`aligncore.compare` takes it: its lever arm is also the filter's, which then
            needs ``filter.specific_force="measured"``.
        coarse_window_s: None (the drawn start from ``setup.phi0_rad`` at t = 0) or a coarse
            start: the inertial-frame coarse stage over the first ``coarse_window_s`` s, the fine
            filter from the window's end with the coarse covariance as P0, as in
            :func:`aligncore.compare`; the records start after the window.

    Returns:
        The :class:`Analysis` (:func:`rms`, :func:`error_budget`, :func:`observability`).

    Raises:
        ValueError: a base file that does not parse, a window that is not > 0 or not a whole number
            of records shorter than the run, a lever arm with ``specific_force="gravity"``
            (:func:`aligncore.filter.config.check_start`).

    Example:
        >>> import aligncore as ac
        >>> ac.enable_x64()
        >>> a = ac.covariance_analysis("two-position", time_s=60.0)
        >>> a.filter_sigma.shape
        (60, 13)
        >>> ac.covariance_analysis("two-position", time_s=120.0, coarse_window_s=60.0).filter_sigma.shape
        (60, 13)
    """
    sch = scheme_files.resolve(scheme, time_s) if isinstance(scheme, str) else scheme
    spec = imu_files.resolve(imu) if isinstance(imu, str) else imu
    believed = spec if filter_imu is None else (imu_files.resolve(filter_imu) if isinstance(filter_imu, str) else filter_imu)
    sway, lever, window = base_and_start(base, coarse_window_s)
    cfg = kf.RunConfig(filter=filter, time_s=scheme_mod.total_time_s(sch), fs_hz=fs_hz, coarse_window_s=window)
    kf.config.coarse_records(cfg)
    setup = make_scheme_setup(sch, spec, site, kf.make_tuning(believed, lever_arm_m=lever), cfg, sway)
    kf.config.check_start(setup, cfg)
    return analyse(setup, cfg)
