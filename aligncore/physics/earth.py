"""WGS-84 earth: rate, normal gravity, radii of curvature, and the alignment Site.

All functions take latitude in rad and height in m and return SI values; they are
pure and accept JAX arrays (jit, vmap, grad).
"""

from typing import NamedTuple

import jax.numpy as jnp
from jax.typing import ArrayLike

from .. import units
from .._base import validate

A_M = 6378137.0  # semi-major axis, m


F = 1.0 / 298.257223563  # flattening


E2 = F * (2.0 - F)  # first eccentricity squared


B_M = A_M * (1.0 - F)  # semi-minor axis, m


OMEGA_IE_RADPS = 7.292115e-5  # earth rotation rate, rad/s


GM_M3PS2 = 3.986004418e14  # geocentric gravitational constant, m^3/s^2


GAMMA_E_MPS2 = 9.7803253359  # normal gravity at the equator, m/s^2


GAMMA_P_MPS2 = 9.8321849378  # normal gravity at the poles, m/s^2


_K_SOMIGLIANA = B_M * GAMMA_P_MPS2 / (A_M * GAMMA_E_MPS2) - 1.0


_M = OMEGA_IE_RADPS**2 * A_M**2 * B_M / GM_M3PS2


# Gyrocompassing resolves azimuth from the horizontal earth rate omega_ie*cos(L):
# beyond this latitude it is too ill-conditioned to align (20x the equator's noise at 88 deg).
MAX_ALIGNMENT_LATITUDE_DEG = 88.0


class Site(NamedTuple):
    """A static site (a pytree); build it with :func:`site`.

    Attributes:
        lat_rad: geodetic latitude, rad.
        lon_rad: longitude, rad.
        height_m: height above the ellipsoid, m.
    """

    lat_rad: float
    lon_rad: float
    height_m: float


def site(lat_deg: float = 34.2, lon_deg: float = 108.9, height_m: float = 400.0) -> Site:
    """Validated :class:`Site` from degrees and metres.

    Args:
        lat_deg: latitude, deg, in (-90, 90) (at the pole the ENU frame and tan(L) are
            undefined); default the paper's 34.2 N.
        lon_deg: longitude, deg, in [-180, 360]; default 108.9 E.
        height_m: height above the ellipsoid, m, in [-1e4, 1e5]; default 400.

    Returns:
        The site, in rad and m.

    Raises:
        ValueError: a non-finite value or one out of its range.

    Example:
        >>> s = site(45.0, 10.0, 0.0)
        >>> round(s.lat_rad, 6), s.height_m
        (0.785398, 0.0)
        >>> site(95.0)
        Traceback (most recent call last):
        ValueError: latitude_deg: must be < 90, got 95
    """
    lat = validate.number("latitude_deg", lat_deg, lo=-90.0, hi=90.0, lo_open=True, hi_open=True)
    lon = validate.number("longitude_deg", lon_deg, lo=-180.0, hi=360.0)
    h = validate.number("height_m", height_m, lo=-1e4, hi=1e5)
    return Site(units.deg_to_rad(lat), units.deg_to_rad(lon), h)


def as_site(value, field: str = "site") -> Site:
    """A :class:`Site` from ``value``: a Site, ``None`` (the paper's site) or (latitude deg, longitude deg[, height m]).

    Raises:
        ValueError: naming ``field``, for anything else (or a value :func:`site` refuses).
    """
    if value is None:
        return site()
    if isinstance(value, Site):
        return value
    if isinstance(value, (tuple, list)) and len(value) in (2, 3) and not any(isinstance(x, (str, bytes)) for x in value):
        return site(*value)
    raise ValueError(f"{field}: expected an earth.Site or (latitude deg, longitude deg, height m), got {validate.shown(value)}")


def check_alignment_latitude(s: Site) -> Site:
    """``s``, checked for gyrocompassing.

    Raises:
        ValueError: ``s`` is within 90 - :data:`MAX_ALIGNMENT_LATITUDE_DEG` deg of a pole.
    """
    lat_deg = units.rad_to_deg(float(s.lat_rad))
    if abs(lat_deg) > MAX_ALIGNMENT_LATITUDE_DEG:
        raise ValueError(
            f"latitude_deg: {lat_deg:g} is within {90 - MAX_ALIGNMENT_LATITUDE_DEG:g} deg of a pole, "
            "where gyrocompass alignment is ill-conditioned"
        )
    return s


def earth_rate_n(lat_rad):
    """omega_ie^n (..., 3) rad/s in ENU, ``[0, W cos L, W sin L]``, at latitude (...,) rad."""
    lat = jnp.asarray(lat_rad)
    return OMEGA_IE_RADPS * jnp.stack([jnp.zeros_like(lat), jnp.cos(lat), jnp.sin(lat)], -1)


def radii(lat_rad, height_m: ArrayLike = 0.0):
    """(R_M + h, R_N + h), m: meridian and prime-vertical radii plus height, at latitude rad and height m."""
    s2 = jnp.sin(lat_rad) ** 2
    w = 1.0 - E2 * s2
    rn = A_M / jnp.sqrt(w)
    rm = rn * (1.0 - E2) / w
    return rm + height_m, rn + height_m


def gravity(lat_rad, height_m: ArrayLike = 0.0):
    """Normal gravity magnitude, m/s^2, at latitude rad and height m.

    Somigliana at the ellipsoid with the WGS-84 height series.
    """
    s2 = jnp.sin(lat_rad) ** 2
    g0 = GAMMA_E_MPS2 * (1.0 + _K_SOMIGLIANA * s2) / jnp.sqrt(1.0 - E2 * s2)
    h = height_m
    return g0 * (1.0 - 2.0 / A_M * (1.0 + F + _M - 2.0 * F * s2) * h + 3.0 / A_M**2 * h * h)


def gravity_n(lat_rad, height_m: ArrayLike = 0.0):
    """Gravity vector g^n (..., 3) m/s^2 in ENU, ``[0, 0, -g]``, at latitude rad and height m."""
    g = jnp.asarray(gravity(lat_rad, height_m))
    z = jnp.zeros_like(g)
    return jnp.stack([z, z, -g], -1)


def transport_rate_n(v_enu, lat_rad, height_m: ArrayLike = 0.0):
    """Transport rate omega_en^n (..., 3) rad/s for ENU velocity ``v_enu`` (..., 3) m/s at latitude rad and height m."""
    rm, rn = radii(lat_rad, height_m)
    ve, vn = v_enu[..., 0], v_enu[..., 1]
    return jnp.stack([-vn / rm, ve / rn, ve * jnp.tan(lat_rad) / rn], -1)
