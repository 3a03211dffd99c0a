"""Analytic coarse alignment (double-vector / TRIAD) of a still IMU.

From the mean angular rate ``w^p`` and specific force ``f^p`` over a window, and their
known values in ENU (``f^n = [0, 0, g]``, ``w^n = omega_ie^n``), the attitude is::

    C_n_p = [u1 u2 u3]_n [u1 u2 u3]_p^T,  u1 = f/|f|, u2 = (f x w)/|f x w|, u3 = u1 x u2

Gravity fixes the level axes exactly; the earth rate then fixes azimuth. Errors: level
about nabla/g, azimuth about eps_E/(omega_ie cos L) plus ARW/(omega_ie cos L sqrt(T)).
The IMU must stand still over the window.
"""

import jax.numpy as jnp

from .. import validate
from ..physics import earth

#: The default coarse-alignment window at the start of a log, s (the IMU must stand still in it).
DEFAULT_COARSE_WINDOW_S = 60.0


def _triad(f, w):
    u1 = f / jnp.linalg.norm(f)
    c = jnp.cross(f, w)
    u2 = c / jnp.linalg.norm(c)
    return jnp.stack([u1, u2, jnp.cross(u1, u2)], -1)


def coarse_c_n_p(dtheta, dv, dt_s: float, site: earth.Site):
    """Coarse attitude of a still IMU.

    Args:
        dtheta: raw angle increments (W, 3) over a still window of W samples, rad.
        dv: raw velocity increments (W, 3), m/s.
        dt_s: sample interval, s.
        site: where the IMU stands.

    Returns:
        C_n_p (3, 3).
    """
    w_p = jnp.sum(dtheta, 0) / (dtheta.shape[0] * dt_s)
    f_p = jnp.sum(dv, 0) / (dv.shape[0] * dt_s)
    g = earth.gravity(site.lat_rad, site.height_m)
    f_n = jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), g])
    w_n = earth.earth_rate_n(site.lat_rad)
    return _triad(f_n, w_n) @ _triad(f_p, w_p).T


def window_samples(window_s: float, dt_s: float, n_samples: int) -> int:
    """Samples in a coarse window of ``window_s`` s at interval ``dt_s`` s.

    Raises:
        ValueError: the window is not inside the record of ``n_samples`` samples.
    """
    w = validate.positive("coarse_window_s", window_s)
    k = int(round(w / dt_s)) if w <= n_samples * dt_s else n_samples + 1  # 1e308 s: no int() of an overflow
    if k < 1 or k > n_samples:
        raise ValueError(f"coarse_window_s: {w:g} s is not inside the record of {n_samples * dt_s:g} s")
    return k
