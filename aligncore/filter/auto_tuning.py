"""Velocity noise of a recorded log estimated from its own innovations (covariance matching).

The default R fits a simulated, perfectly still base; a real base sways and vibrates.
:func:`align_recorded_auto` aligns a log, re-estimates R from the innovations after a settling
time (:func:`estimate_velocity_noise`) and repeats until R settles.
"""

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .coarse import DEFAULT_COARSE_WINDOW_S
from .config import FilterTuning, RunConfig
from .recorded import LogResult, align_recorded

#: Updates in the first SETTLE_S seconds of a log are left out of the velocity-noise estimate:
#: there the innovations carry the start's attitude error, not the base's motion.
AUTO_TUNING_SETTLE_S = 60.0


#: Lower bound of an estimated velocity noise (m/s per update); a simulated log can be exact.
AUTO_TUNING_FLOOR_MPS = 1e-5


def _settled(res: LogResult, settle_s):
    """Mask (S,) of the updates after the first ``settle_s`` seconds of ``res``."""
    t = np.asarray(res.t_s)
    return t - t[0] >= settle_s


def mean_nis_after(res: LogResult, settle_s=AUTO_TUNING_SETTLE_S) -> float:
    """Mean NIS of ``res`` over the updates after ``settle_s`` s (all updates if the log is shorter)."""
    keep = _settled(res, settle_s)
    return float(np.mean(np.asarray(res.nis)[keep if keep.any() else slice(None)]))


def estimate_velocity_noise(res: LogResult, settle_s=AUTO_TUNING_SETTLE_S, floor_mps=AUTO_TUNING_FLOOR_MPS):
    """Velocity noise (3,) m/s per update that the innovations of ``res`` call for.

    Args:
        res: an aligned log.
        settle_s: updates in the first ``settle_s`` s are left out.
        floor_mps: lower bound of the result, m/s.

    Raises:
        ValueError: fewer than 10 updates after ``settle_s``.

    Covariance matching (Mehra 1970) over the updates after ``settle_s``: a consistent
    filter has E[nu^2] = H P- H^T + R per axis, so ``R = mean(nu^2) - mean(H P- H^T)``,
    at least ``floor_mps^2``. On a still base R stands for what the INS velocity sees that
    the IMU model does not: sway, vibration, people on the platform.
    """
    keep = _settled(res, settle_s)
    if keep.sum() < 10:
        raise ValueError(
            f"tuning: the log has {int(keep.sum())} updates after the first {settle_s:g} s; "
            "at least 10 are needed to estimate the velocity noise"
        )
    nu2 = np.mean(np.asarray(res.innovation_mps)[keep] ** 2, axis=0)
    hph = np.mean(np.asarray(res.predicted_var_mps2)[keep], axis=0)
    return np.sqrt(np.maximum(nu2 - hph, floor_mps**2))


class AutoTuning(NamedTuple):
    """What :func:`align_recorded_auto` did.

    Attributes:
        velocity_noise_mps: the velocity noise (3,) m/s of each pass.
        mean_nis: the mean NIS after the settling time of each pass.
        converged: whether the last two passes agree (to ``rtol``).
    """

    velocity_noise_mps: list
    mean_nis: list
    converged: bool


def align_recorded_auto(
    log,
    site,
    tuning: FilterTuning,
    cfg: RunConfig,
    initial_euler_rad=None,
    coarse_window_s=DEFAULT_COARSE_WINDOW_S,
    settle_s=AUTO_TUNING_SETTLE_S,
    max_passes=6,
    rtol=0.05,
    coarse_method="inertial",
    consider=False,
):
    """:func:`align_recorded` with the velocity noise estimated from the log itself.

    Starting from ``tuning``, each pass aligns the whole log, re-estimates R from its
    innovations (:func:`estimate_velocity_noise`) and repeats until R changes by less than
    ``rtol`` (relative, every axis) or ``max_passes`` passes ran. P0 of the velocity is raised
    to R where R exceeds it. Arguments as :func:`align_recorded`, plus ``settle_s`` (see
    :func:`estimate_velocity_noise`), ``max_passes`` and ``rtol``. Whether the result can be
    trusted (converged, no start error absorbed into R) is :func:`aligncore.filter.innovations.assess`'s.

    Returns:
        (:class:`LogResult` of the last pass, its :class:`FilterTuning`, :class:`AutoTuning`).
    """
    noises, nis = [], []
    converged = False
    for _ in range(max_passes):
        res = align_recorded(log, site, tuning, cfg, initial_euler_rad, coarse_window_s, coarse_method, consider=consider)
        r_new = estimate_velocity_noise(res, settle_s)
        noises.append(np.asarray(tuning.velocity_noise_mps).tolist())
        nis.append(mean_nis_after(res, settle_s))
        r_old = np.asarray(tuning.velocity_noise_mps)
        if np.all(np.abs(r_new / r_old - 1.0) < rtol):
            converged = True
            break
        v0 = np.maximum(np.asarray(tuning.initial_velocity_sigma_mps), r_new)
        tuning = tuning._replace(
            velocity_noise_mps=jnp.asarray(r_new, r_old.dtype), initial_velocity_sigma_mps=jnp.asarray(v0, r_old.dtype)
        )
    return res, tuning, AutoTuning(noises, nis, converged)
