"""The filter's state vector: blocks, names, units, scales, and the measurement model.

State (Eq. 21, extended by configuration)::

    phi (E, N, U)  rad     attitude error, C_true C_est^T = I + [phi x]
    dv  (E, N, U)  m/s     velocity error
    eps (x, y, z)  rad/s   gyro bias, IMU frame
    nabla (x,y,z)  m/s^2   accelerometer bias, IMU frame
    [dkg  axes]    ratio   gyro scale factors (13-state filter: z only)
    [gmis 6]       rad     gyro misalignments, order xy, xz, yx, yz, zx, zy
    [markov 3]     rad/s   gyro first-order Markov drift
    [dka 3]        ratio   accelerometer scale factors
    [amis 6]       rad     accelerometer misalignments
"""

import functools
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .. import units
from ..physics import sensor_errors
from .config import _AXES, FilterConfig, FilterTuning

# Scale of each state block (SI per scaled unit): arcmin, mm/s, 0.001 deg/h, 10 ug, 10 ppm, arcsec.
STATE_UNITS = {
    "phi": units.ARCMIN,
    "dv": 1e-3,
    "eps": 1e-3 * units.DPH,
    "nabla": 10.0 * units.UG,
    "dkg": 10.0 * units.PPM,
    "gmis": units.ARCSEC,
    "markov": 1e-3 * units.DPH,
    "dka": 10.0 * units.PPM,
    "amis": units.ARCSEC,
}


# Edge unit of each block for outputs: (name, SI per edge unit).
EDGE_UNITS = {
    "phi": ("arcsec", units.ARCSEC),
    "dv": ("m/s", 1.0),
    "eps": ("deg/h", units.DPH),
    "nabla": ("ug", units.UG),
    "dkg": ("ppm", units.PPM),
    "gmis": ("arcsec", units.ARCSEC),
    "markov": ("deg/h", units.DPH),
    "dka": ("ppm", units.PPM),
    "amis": ("arcsec", units.ARCSEC),
}


_ENU = ("E", "N", "U")


class Block(NamedTuple):
    """One block of the state vector.

    Attributes:
        name: the block's key in :data:`STATE_UNITS` ("phi", "dv", "eps", ...).
        start: index of its first state.
        size: number of its states.
    """

    name: str
    start: int
    size: int


@functools.lru_cache(maxsize=None)
def layout(cfg: FilterConfig) -> tuple:
    """The state blocks of ``cfg`` in order: a tuple of Block(name, start, size)."""
    sizes = [("phi", 3), ("dv", 3), ("eps", 3), ("nabla", 3)]
    if cfg.gyro_sf_axes:
        sizes.append(("dkg", len(cfg.gyro_sf_axes)))
    if cfg.gyro_misalignment:
        sizes.append(("gmis", 6))
    if cfg.gyro_markov:
        sizes.append(("markov", 3))
    if cfg.accel_sf:
        sizes.append(("dka", 3))
    if cfg.accel_misalignment:
        sizes.append(("amis", 6))
    out, i = [], 0
    for name, n in sizes:
        out.append(Block(name, i, n))
        i += n
    return tuple(out)


def n_states(cfg: FilterConfig) -> int:
    """Number n of states of ``cfg`` (12 for the 12-state filter, 13 for the paper's).

    Example:
        >>> from aligncore.filter import THIRTEEN_STATE
        >>> n_states(THIRTEEN_STATE)
        13
    """
    b = layout(cfg)[-1]
    return b.start + b.size


#: The blocks whose rows of the error model's F and Q may be nonzero (module docstring of
#: :mod:`aligncore.filter.model`): the sensor constants have zero rows.
DYNAMIC_BLOCKS = ("phi", "dv", "markov")


@functools.lru_cache(maxsize=None)
def dynamic_rows(cfg: FilterConfig) -> tuple:
    """The states whose rows of F (and rows and columns of Q) may be nonzero, as ranges ``((start, stop), ...)``.

    Outside them Phi is the identity and Q zero, which :func:`aligncore.filter.kalman.accumulate_rows`
    uses. Example: ``((0, 6),)`` for the 13-state filter, ``((0, 6), (21, 24))`` with the
    gyro Markov block after the misalignments.
    """
    out = []
    for b in layout(cfg):
        if b.name in DYNAMIC_BLOCKS:
            if out and out[-1][1] == b.start:
                out[-1] = (out[-1][0], b.start + b.size)
            else:
                out.append((b.start, b.start + b.size))
    return tuple(out)


def block(cfg: FilterConfig, name: str) -> slice | None:
    """The slice of block ``name`` in the state vector, or None when ``cfg`` lacks it."""
    for b in layout(cfg):
        if b.name == name:
            return slice(b.start, b.start + b.size)
    return None


def state_names(cfg: FilterConfig) -> list:
    """Names of the n states, e.g. ``["phi_E", "phi_N", "phi_U", "dv_E", ..., "dkg_z"]``."""
    names = []
    for b in layout(cfg):
        if b.name in ("phi", "dv"):
            names += [f"{b.name}_{a}" for a in _ENU]
        elif b.name == "dkg":
            names += [f"dkg_{a}" for a in cfg.gyro_sf_axes]
        elif b.name in ("gmis", "amis"):
            names += [f"{b.name}_{m}" for m in sensor_errors.MIS_ORDER]
        else:
            names += [f"{b.name}_{a}" for a in _AXES]
    return names


def state_scale(cfg: FilterConfig) -> np.ndarray:
    """S (n,): SI value of one scaled unit of each state."""
    return np.concatenate([np.full(b.size, STATE_UNITS[b.name]) for b in layout(cfg)])


def edge_units(cfg: FilterConfig) -> tuple[list, np.ndarray]:
    """Report units of the n states: (unit names, SI per edge unit (n,)), from :data:`EDGE_UNITS`."""
    names, factors = [], []
    for b in layout(cfg):
        u, f = EDGE_UNITS[b.name]
        names += [u] * b.size
        factors += [f] * b.size
    return names, np.asarray(factors)


#: The field of ``sensor_errors.ImuSpec`` (its sigma) and of ``ImuErrors`` (a run's draw) that
#: each sensor state block stands for; the one map from state blocks to IMU error terms.
SENSOR_FIELDS = {
    "eps": "gyro_bias_radps",
    "nabla": "accel_bias_mps2",
    "dkg": "gyro_sf",
    "gmis": "gyro_misalignment_rad",
    "markov": "gyro_markov_radps",
    "dka": "accel_sf",
    "amis": "accel_misalignment_rad",
}


def unestimated_terms(cfg: FilterConfig, spec) -> list:
    """The error terms of ``spec`` with a nonzero size that ``cfg`` does not estimate.

    Names as ``["gyro_sf[x]", "gyro_misalignment_rad", ...]``.

    The filter's sigma does not cover them: a term it leaves out moves its estimate without
    moving its covariance (a 2" gyro misalignment under rotation leaves about 2" in level
    against a 13-state sigma of 0.2").
    """
    have = {b.name for b in layout(cfg)}
    out = []
    for name, field in SENSOR_FIELDS.items():
        size = np.asarray(getattr(spec, field))
        if name == "dkg":
            out += [f"{field}[{a}]" for i, a in enumerate(_AXES) if a not in cfg.gyro_sf_axes and size[i] != 0]
        elif name not in have and np.any(size != 0):
            out.append(field)
    return out


def stack_blocks(cfg: FilterConfig, source, **given):
    """A state vector (n,) SI assembled block by block.

    Args:
        cfg: the filter's structure.
        source: an ImuSpec or ImuErrors; each block not given is its field
            ``SENSOR_FIELDS[name]`` (dkg: the filter's axes).
        **given: blocks by name (e.g. ``phi=``, ``dv=``), SI.

    Returns:
        The (n,) vector, SI.
    """
    parts = []
    for b in layout(cfg):
        if b.name in given:
            parts.append(given[b.name])
            continue
        v = getattr(source, SENSOR_FIELDS[b.name])
        parts.append(v[jnp.asarray([_AXES.index(a) for a in cfg.gyro_sf_axes], dtype=int)] if b.name == "dkg" else v)
    return jnp.concatenate(parts)


def initial_covariance(cfg: FilterConfig, tuning: FilterTuning):
    """P0 (n, n), diagonal, scaled units: the tuning's start sigmas and the spec's sensor sigmas."""
    d = stack_blocks(cfg, tuning.spec, phi=tuning.initial_attitude_sigma_rad, dv=tuning.initial_velocity_sigma_mps)
    d = d / jnp.asarray(state_scale(cfg), d.dtype)
    return jnp.diag(d * d)


def measurement_noise(tuning: FilterTuning):
    """R (3, 3), diagonal, in scaled velocity units, from ``tuning.velocity_noise_mps``."""
    r = tuning.velocity_noise_mps / STATE_UNITS["dv"]
    return jnp.diag(r * r)


def measurement_matrix(cfg: FilterConfig, dtype=None):
    """H (3, n) in scaled units (velocity scale cancels: z is in the same scaled units)."""
    h = np.zeros((3, n_states(cfg)))
    h[:, 3:6] = np.eye(3)
    return jnp.asarray(h, dtype=dtype)
