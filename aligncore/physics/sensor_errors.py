"""IMU error model (the paper's Eqs. 1-4): spec, per-run draws, and their application.

Measured increments over one sample of length dt::

    dtheta~ = (I + dKg + G) dtheta + (eps + eps_m) dt + n_g,   n_g ~ N(0, ARW^2 dt)
    dv~     = (I + dKa + A) dv     + nabla dt         + n_a,   n_a ~ N(0, VRW^2 dt)

``dKg = diag(sf)``; ``G`` and ``A`` hold the six misalignment angles off the diagonal::

    G = [[0, Gxy, Gxz], [Gyx, 0, Gyz], [Gzx, Gzy, 0]]   (order xy, xz, yx, yz, zx, zy)

``eps_m`` is a first-order Gauss-Markov drift per axis with stationary sigma ``markov``
and correlation time ``tau``, discretised exactly: ``eps_m <- phi eps_m + markov
sqrt(1 - phi^2) w`` with ``phi = exp(-dt/tau)``, started from its stationary law, so
its statistics do not depend on the sample rate.

A filter run may instead draw its noise per filter step (:func:`corrupt_step`, the default
``RunConfig.noise``): the sum and first moment of each axis's white noise over the step and
the Markov drive at the step rate, which give the same law at every filter step.

The constant terms (bias, scale factor, misalignment) of each run are drawn from
N(0, sigma^2) with the run's own PRNG key, or, with ``fixed=True``, take the spec's
values exactly (for single-error studies).
"""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import units
from .._base import prng, validate
from .._base.arrays import host_array
from . import frames

MIS_ORDER = ("xy", "xz", "yx", "yz", "zx", "zy")


_MIS_INDEX = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))


NOISE_DIM = 9  # standard normals per sample: gyro 3, accelerometer 3, Markov 3


class ImuSpec(NamedTuple):
    """Sizes of every error term, SI, per axis (misalignments in MIS_ORDER); a pytree.

    Attributes:
        gyro_bias_radps: (3,) rad/s.
        gyro_arw_radpsrs: (3,) rad/sqrt(s).
        gyro_sf: (3,) ratio.
        gyro_misalignment_rad: (6,) rad.
        gyro_markov_radps: (3,) rad/s (stationary sigma).
        gyro_markov_tau_s: (3,) s.
        accel_bias_mps2: (3,) m/s^2.
        accel_vrw_mpsrs: (3,) (m/s)/sqrt(s).
        accel_sf: (3,) ratio.
        accel_misalignment_rad: (6,) rad.
        fixed: () bool: constant terms equal the sizes instead of being drawn.
    """

    gyro_bias_radps: jnp.ndarray
    gyro_arw_radpsrs: jnp.ndarray
    gyro_sf: jnp.ndarray
    gyro_misalignment_rad: jnp.ndarray
    gyro_markov_radps: jnp.ndarray
    gyro_markov_tau_s: jnp.ndarray
    accel_bias_mps2: jnp.ndarray
    accel_vrw_mpsrs: jnp.ndarray
    accel_sf: jnp.ndarray
    accel_misalignment_rad: jnp.ndarray
    fixed: jnp.ndarray


class ImuErrors(NamedTuple):
    """One run's constant errors (SI) and the initial Markov drift; fields as :class:`ImuSpec`.

    Attributes:
        gyro_bias_radps, gyro_sf, accel_bias_mps2, accel_sf: (3,) each.
        gyro_misalignment_rad, accel_misalignment_rad: (6,) each.
        markov0_radps: the Markov drift (3,) at the start, rad/s.
    """

    gyro_bias_radps: jnp.ndarray
    gyro_sf: jnp.ndarray
    gyro_misalignment_rad: jnp.ndarray
    accel_bias_mps2: jnp.ndarray
    accel_sf: jnp.ndarray
    accel_misalignment_rad: jnp.ndarray
    markov0_radps: jnp.ndarray


# TOML key -> (ImuSpec field, length, conversion to SI); the unit is in each key.
SPEC_KEYS = {
    "gyro_bias_dph": ("gyro_bias_radps", 3, units.dph_to_radps),
    "gyro_arw_dpsh": ("gyro_arw_radpsrs", 3, units.dpsh_to_radpsrs),
    "gyro_sf_ppm": ("gyro_sf", 3, units.ppm_to_ratio),
    "gyro_misalignment_arcsec": ("gyro_misalignment_rad", 6, units.arcsec_to_rad),
    "gyro_markov_dph": ("gyro_markov_radps", 3, units.dph_to_radps),
    "gyro_markov_tau_s": ("gyro_markov_tau_s", 3, lambda x: x),
    "accel_bias_ug": ("accel_bias_mps2", 3, units.ug_to_mps2),
    "accel_vrw_ug_rthz": ("accel_vrw_mpsrs", 3, units.ugrthz_to_mpsrs),
    "accel_sf_ppm": ("accel_sf", 3, units.ppm_to_ratio),
    "accel_misalignment_arcsec": ("accel_misalignment_rad", 6, units.arcsec_to_rad),
}


_FROM_SI = {
    "gyro_bias_dph": units.radps_to_dph,
    "gyro_arw_dpsh": units.radpsrs_to_dpsh,
    "gyro_sf_ppm": units.ratio_to_ppm,
    "gyro_misalignment_arcsec": units.rad_to_arcsec,
    "gyro_markov_dph": units.radps_to_dph,
    "gyro_markov_tau_s": lambda x: x,
    "accel_bias_ug": units.mps2_to_ug,
    "accel_vrw_ug_rthz": units.mpsrs_to_ugrthz,
    "accel_sf_ppm": units.ratio_to_ppm,
    "accel_misalignment_arcsec": units.rad_to_arcsec,
}


PAPER_TABLE_1 = {
    "gyro_bias_dph": 0.002,
    "gyro_arw_dpsh": 0.0003,
    "gyro_sf_ppm": 30.0,
    "gyro_misalignment_arcsec": 2.0,
    "gyro_markov_dph": 0.0003,
    "gyro_markov_tau_s": 3000.0,
    "accel_bias_ug": 20.0,
    "accel_vrw_ug_rthz": 5.0,
    "accel_sf_ppm": 30.0,
    "accel_misalignment_arcsec": 2.0,
}


#: Largest magnitude of each term, edge units: beyond the worst consumer MEMS (a bias of
#: 1e4 deg/h is 2.8 deg/s), so that every study stays far from float64's overflow.
SPEC_MAX = {
    "gyro_bias_dph": 1e4,
    "gyro_arw_dpsh": 1e2,
    "gyro_sf_ppm": 1e5,
    "gyro_misalignment_arcsec": 3.6e4,
    "gyro_markov_dph": 1e4,
    "gyro_markov_tau_s": 1e8,
    "accel_bias_ug": 1e5,
    "accel_vrw_ug_rthz": 1e4,
    "accel_sf_ppm": 1e5,
    "accel_misalignment_arcsec": 3.6e4,
}


# With fixed=True these terms are values, not sigmas, and may be negative.
_SIGNED_WHEN_FIXED = (
    "gyro_bias_dph",
    "gyro_sf_ppm",
    "gyro_misalignment_arcsec",
    "accel_bias_ug",
    "accel_sf_ppm",
    "accel_misalignment_arcsec",
)


def make_spec(where="imu", fixed=False, dtype=None, **edge_values) -> ImuSpec:
    """:class:`ImuSpec` from edge units.

    Args:
        where: the name error messages start with.
        fixed: the constant terms are the run's values (may be signed) instead of sigmas
            (>= 0). Noise terms (ARW, VRW, Markov) are always sigmas.
        dtype: float dtype of the arrays.
        **edge_values: the TOML keys of SPEC_KEYS (units in the key); a scalar applies to
            every axis. Keys left out are zero; ``gyro_markov_tau_s`` defaults to 1 s where
            the Markov sigma is zero and is required (> 0) where it is not.

    Returns:
        The spec, SI.

    Raises:
        ValueError: an unknown key, a bad value, or a missing Markov time constant.

    Example:
        >>> spec = make_spec(gyro_bias_dph=0.01, accel_bias_ug=(10.0, 0.0, 0.0))
        >>> spec.gyro_bias_radps.shape, float(spec.accel_bias_mps2[1])
        ((3,), 0.0)
    """
    validate.known_keys(where, edge_values, SPEC_KEYS)
    if not isinstance(fixed, bool):
        raise ValueError(f"{where}.fixed: expected true or false, got {fixed!r}")
    fields = {}
    for key, (field, n, to_si) in SPEC_KEYS.items():
        if key in edge_values:
            signed = fixed and key in _SIGNED_WHEN_FIXED
            vals = validate.vector(f"{where}.{key}", edge_values[key], n, nonnegative_entries=not signed)
            for i, v in enumerate(vals):
                if abs(v) > SPEC_MAX[key]:
                    raise ValueError(f"{where}.{key}[{i}]: must be within +-{SPEC_MAX[key]:g}, got {v:g}")
        else:
            vals = (1.0,) * n if key == "gyro_markov_tau_s" else (0.0,) * n
        fields[field] = np.asarray([to_si(v) for v in vals], dtype=float)
    tau, sig = fields["gyro_markov_tau_s"], fields["gyro_markov_radps"]
    for i in range(3):
        if tau[i] <= 0:
            raise ValueError(f"{where}.gyro_markov_tau_s[{i}]: must be > 0, got {tau[i]:g}")
    if np.any(sig > 0) and "gyro_markov_tau_s" not in edge_values:
        raise ValueError(f"{where}.gyro_markov_tau_s: missing (needed with gyro_markov_dph)")
    arrs = {k: host_array(v, dtype) for k, v in fields.items()}
    return ImuSpec(fixed=host_array(fixed, bool), **arrs)


PRESETS = {"paper": PAPER_TABLE_1, "ideal": {}}


def preset(name: str, dtype=None) -> ImuSpec:
    """The spec of a named IMU: "paper" (the paper's Table 1) or "ideal" (no errors)."""
    validate.one_of("imu", name, tuple(PRESETS))
    return make_spec(where=f"imu preset {name}", dtype=dtype, **PRESETS[name])


#: The constant-error sizes of an :class:`ImuSpec` (the unit as built), as opposed to its noise densities.
CONSTANT_FIELDS = (
    "gyro_bias_radps",
    "gyro_sf",
    "gyro_misalignment_rad",
    "gyro_markov_radps",
    "accel_bias_mps2",
    "accel_sf",
    "accel_misalignment_rad",
)


def scaled_constants(spec: ImuSpec, factor) -> ImuSpec:
    """``spec`` with every constant-error size (:data:`CONSTANT_FIELDS`) times ``factor``.

    The constant errors are the biases, scale factors, misalignments and the Markov drift's
    sigma (the unit as built); the noise densities (ARW, VRW) and time constants are kept.

    Args:
        spec: the spec.
        factor: the factor (>= 0, dimensionless; a JAX scalar is traced).

    Example:
        >>> s = scaled_constants(preset("paper"), 2.0)
        >>> paper = preset("paper")
        >>> twice_the_bias = bool(jnp.allclose(s.gyro_bias_radps, 2 * paper.gyro_bias_radps))
        >>> twice_the_bias, bool(jnp.all(s.gyro_arw_radpsrs == paper.gyro_arw_radpsrs))
        (True, True)
    """
    return spec._replace(**{f: getattr(spec, f) * factor for f in CONSTANT_FIELDS})


def draw_errors(spec: ImuSpec, key) -> ImuErrors:
    """One run's constant errors and initial Markov drift, drawn from ``spec`` with its own ``key``.

    Pure: vmap over keys for many runs. With ``spec.fixed`` the constant terms are the sizes.
    """
    sigmas = (
        spec.gyro_bias_radps,
        spec.gyro_sf,
        spec.gyro_misalignment_rad,
        spec.accel_bias_mps2,
        spec.accel_sf,
        spec.accel_misalignment_rad,
        spec.gyro_markov_radps,
    )
    sizes = tuple(s.shape[0] for s in sigmas)
    z = prng.normals(prng.split(key, len(sigmas)), sizes, spec.gyro_sf.dtype)
    terms = [sigma * zi for sigma, zi in zip(sigmas, jnp.split(z, np.cumsum(sizes)[:-1]))]
    constants = [jnp.where(spec.fixed, sigma, term) for sigma, term in zip(sigmas[:6], terms[:6])]
    return ImuErrors(*constants, terms[6])  # pyright: ignore[reportCallIssue]  (the six constant fields, in order)


def misalignment_matrix(mis6):
    """The (..., 3, 3) matrix with zeros on the diagonal from the six angles (..., 6) in MIS_ORDER."""
    m = jnp.zeros(mis6.shape[:-1] + (3, 3), dtype=mis6.dtype)
    for k, (i, j) in enumerate(_MIS_INDEX):
        m = m.at[..., i, j].set(mis6[..., k])
    return m


def gyro_matrix(errors: ImuErrors):
    """``I + dKg + G`` (3, 3) of a run's gyro errors."""
    return jnp.eye(3, dtype=errors.gyro_sf.dtype) + jnp.diag(errors.gyro_sf) + misalignment_matrix(errors.gyro_misalignment_rad)


def accel_matrix(errors: ImuErrors):
    """``I + dKa + A`` (3, 3) of a run's accelerometer errors."""
    return (
        jnp.eye(3, dtype=errors.accel_sf.dtype) + jnp.diag(errors.accel_sf) + misalignment_matrix(errors.accel_misalignment_rad)
    )


class SensorModel(NamedTuple):
    """One run's error model at sample interval dt, built once per run (SI).

    Attributes:
        gyro_matrix, accel_matrix: ``I + dK + misalignment`` (3, 3).
        gyro_bias_rad, accel_bias_mps: bias times dt (3,).
        arw_rad, vrw_mps: noise sigma per sample (3,).
        markov_phi, markov_drive_radps: the exact Markov discretisation (3,).
    """

    gyro_matrix: jnp.ndarray
    accel_matrix: jnp.ndarray
    gyro_bias_rad: jnp.ndarray
    accel_bias_mps: jnp.ndarray
    arw_rad: jnp.ndarray
    vrw_mps: jnp.ndarray
    markov_phi: jnp.ndarray
    markov_drive_radps: jnp.ndarray


def markov_coefficients(spec: ImuSpec, dt):
    """(phi (3,), driving sigma (3,) rad/s) of the exact Markov discretisation at step ``dt`` s."""
    phi = jnp.exp(-dt / spec.gyro_markov_tau_s)
    return phi, spec.gyro_markov_radps * jnp.sqrt(1.0 - phi * phi)


def sensor_model(spec: ImuSpec, errors: ImuErrors, dt) -> SensorModel:
    """The :class:`SensorModel` of a run's ``errors`` and the noise of ``spec`` at sample interval ``dt`` s."""
    phi, drive = markov_coefficients(spec, dt)
    sq = jnp.sqrt(dt)
    return SensorModel(
        gyro_matrix(errors),
        accel_matrix(errors),
        errors.gyro_bias_radps * dt,
        errors.accel_bias_mps2 * dt,
        spec.gyro_arw_radpsrs * sq,
        spec.accel_vrw_mpsrs * sq,
        phi,
        drive,
    )


def corrupt(model: SensorModel, markov_radps, dtheta, dv, dt, normals):
    """Measured increments of one sample and the next Markov state.

    Args:
        model: the run's error model.
        markov_radps: current drift (3,), rad/s.
        dtheta: ideal angle increment (3,), rad.
        dv: ideal velocity increment (3,), m/s.
        dt: sample interval, s.
        normals: standard normals (NOISE_DIM,) for this sample.

    Returns:
        (dtheta~ (3,) rad, dv~ (3,) m/s, markov' (3,) rad/s).
    """
    dth = model.gyro_matrix @ dtheta + model.gyro_bias_rad + markov_radps * dt + model.arw_rad * normals[0:3]
    dvm = model.accel_matrix @ dv + model.accel_bias_mps + model.vrw_mps * normals[3:6]
    return dth, dvm, model.markov_phi * markov_radps + model.markov_drive_radps * normals[6:9]


def noise_block(key, block_index, n_steps, dtype=None):
    """Standard normals (n_steps, NOISE_DIM) for block ``block_index`` of samples.

    Keys derive as fold_in(key, block_index), so sample k of a run gets the same
    numbers whatever the batch, chunk or device split around it. The normals are drawn
    in float32 and cast to ``dtype``: seven digits are plenty for a noise sample, and it
    draws 1.4x faster than float64 on a CPU (the draws dominate a Monte Carlo).
    """
    return _block_normals(key, block_index, (n_steps, NOISE_DIM), dtype)


def _block_normals(key, block_index, shape, dtype):
    """float32 normals of ``shape`` under ``fold_in(key, block_index)``, cast to ``dtype`` (default float64 under x64)."""
    z = prng.normal(prng.fold_in(key, block_index), shape, jnp.float32)
    # JAX defines its flags at runtime: its Config class declares none of them
    return z.astype(jnp.float64 if dtype is None and jax.config.jax_enable_x64 else dtype or jnp.float32)  # pyright: ignore[reportAttributeAccessIssue]


#: How the truth draws its noise: every sample, or the statistics of each filter step.
NOISE_MODES = ("per-step", "per-sample")
#: Standard normals per filter step in the per-step mode: the sum and the first moment of the
#: white noise of 6 axes (gyro 3, accelerometer 3), and the Markov drive 3.
STEP_NOISE_DIM = 15


class StepNoise(NamedTuple):
    """How one filter step of k samples spreads its drawn statistics over its samples (one run).

    Attributes:
        white_share: (k, 2): sample j's standard normal is ``white_share[j] @ (u, w)``, with u
            and w the step's normalised sum and centred first moment of that axis.
        markov_from_start, markov_from_end: (k, 3) each: the drift that sample j integrates is
            ``from_start[j] m_0 + from_end[j] m_k``, the mean of the Gauss-Markov bridge
            between the step's end points.
        markov_phi: (3,) the exact discretisation over the step, ``exp(-k dt / tau)``.
        markov_drive_radps: (3,) its driving sigma, rad/s.
    """

    white_share: jnp.ndarray
    markov_from_start: jnp.ndarray
    markov_from_end: jnp.ndarray
    markov_phi: jnp.ndarray
    markov_drive_radps: jnp.ndarray


def white_shares(k: int) -> np.ndarray:
    """(k, 2) shares of a step's sum and first-moment normals per sample (:func:`step_noise`).

    With ``c_j = j - (k - 1) / 2``, u the sum over sqrt(k) and w the centred first moment over
    its sigma, sample j gets ``u / sqrt(k) + c_j w / sqrt(sum c^2)``: the conditional mean of the
    samples given both statistics, which reproduces both exactly.
    """
    c = np.arange(k) - 0.5 * (k - 1)
    s = math.sqrt(float(np.sum(c * c)))
    return np.stack([np.full(k, 1.0 / math.sqrt(k)), c / s if s > 0 else np.zeros(k)], axis=1)


def step_noise(spec: ImuSpec, dt, k: int) -> StepNoise:
    """The :class:`StepNoise` of steps of ``k`` samples of ``dt`` s for the noise of ``spec``.

    The bridge mean of the drift between m_0 and m_k, with ``a = exp(-dt / tau)``, is
    ``m_j = (a^j - a^(2k-j)) / (1 - a^(2k)) m_0 + (a^(k-j) - a^(k+j)) / (1 - a^(2k)) m_k``,
    written with ``expm1`` so that it holds for tau up to 1e8 s.
    """
    j = jnp.arange(k, dtype=spec.gyro_markov_tau_s.dtype)[:, None]
    r = dt / spec.gyro_markov_tau_s
    den = jnp.expm1(-2.0 * k * r)
    from_start = jnp.exp(-j * r) * jnp.expm1(-2.0 * (k - j) * r) / den
    from_end = jnp.exp(-(k - j) * r) * jnp.expm1(-2.0 * j * r) / den
    phi, drive = markov_coefficients(spec, k * dt)
    return StepNoise(jnp.asarray(white_shares(k), spec.gyro_markov_tau_s.dtype), from_start, from_end, phi, drive)


def corrupt_step(model: SensorModel, noise: StepNoise, markov_radps, dtheta, dv, dt, normals):
    """Measured increments of one filter step from its drawn statistics, and the next Markov state.

    The per-sample mode (:func:`corrupt`) draws 9 normals per sample; this draws 15 per step
    (:data:`STEP_NOISE_DIM`) and gives each sample a deterministic share (:class:`StepNoise`).
    Both give the same law to every quantity that is linear in the noise with weights affine in
    the sample index within a step: the step's sums, the attitude error it leaves, the velocity
    error it integrates (weight ``t_end - t_j``), the rotation compensation at a steady rate.

    Neglected part: with ``r_j`` the samples minus their shares (independent of the drawn
    statistics, orthogonal to every affine weight), a boundary response ``sum_j W(t_j) n_j``
    misses ``sum_j (W(t_j) - affine fit) r_j``, bounded by ``|W''| T^2 / 8`` relative to the
    step's own noise response (T the step, ``W'' = d^2W/dt^2``). For the attitude error,
    ``W = C_n_p(t)`` and ``|W''| <= |omega|^2 + |alpha|``: 6.5e-4 at the paper's 180 deg in 10 s
    S-curve (0.63 rad/s peak, 0.13 rad/s^2) with 0.1 s steps, nothing on a dwell. The coning and
    sculling products of noise with the true increments act only at the step's ends
    (``|omega dt| / 12``: 5e-4 of one sample's noise), products of two noises are of order
    sigma^2 (1e-16 rad). The Markov bridge leaves out the drive's fluctuation within the step:
    an integrated drift of sigma ``markov sqrt(T^3 / (6 tau))`` (a Brownian bridge's integral):
    3e-13 rad per step for the paper's IMU, 1e-5 of its ARW over the step. The per-sample increments themselves are not those
    of a real IMU (each sample carries its step's trend), so logs are written per sample.

    Args:
        model: the run's error model at sample interval ``dt``.
        noise: its :class:`StepNoise` for this step length.
        markov_radps: drift (3,) at the step's start, rad/s.
        dtheta: ideal angle increments (k, 3), rad.
        dv: ideal velocity increments (k, 3), m/s.
        dt: sample interval, s.
        normals: the step's standard normals (STEP_NOISE_DIM,).

    Returns:
        (dtheta~ (k, 3) rad, dv~ (k, 3) m/s, Markov drift (3,) at the step's end, rad/s).
    """
    white = noise.white_share[:, 0:1] * normals[0:6] + noise.white_share[:, 1:2] * normals[6:12]  # (k, 6)
    m_end = noise.markov_phi * markov_radps + noise.markov_drive_radps * normals[12:15]
    drift = noise.markov_from_start * markov_radps + noise.markov_from_end * m_end
    dth = frames.mat_vec(model.gyro_matrix, dtheta) + model.gyro_bias_rad + drift * dt + model.arw_rad * white[:, 0:3]
    dvm = frames.mat_vec(model.accel_matrix, dv) + model.accel_bias_mps + model.vrw_mps * white[:, 3:6]
    return dth, dvm, m_end


def step_noise_block(key, block_index, n_steps, dtype=None):
    """Standard normals (n_steps, STEP_NOISE_DIM) of record block ``block_index`` in the per-step mode.

    Keys as :func:`noise_block` (``fold_in(key, block_index)``), drawn in float32.
    """
    return _block_normals(key, block_index, (n_steps, STEP_NOISE_DIM), dtype)
