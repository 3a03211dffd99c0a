"""Unit conversions: the only place with unit constants.

SI inside the library (rad, s, m, m/s, m/s^2, rad/s, dimensionless ratios).
Navigation units (deg, arcsec, deg/h, deg/sqrt(h), ppm, micro-g, micro-g/sqrt(Hz))
appear only at the edges: config files, CLI and plots. Every conversion is a plain
multiplication, so these helpers work on floats, NumPy and JAX arrays alike.
"""

import math

DEG = math.pi / 180.0  # rad per degree


ARCSEC = DEG / 3600.0  # rad per arcsecond


ARCMIN = DEG / 60.0  # rad per arcminute


HOUR = 3600.0  # s per hour


PPM = 1e-6  # ratio per part per million


G0 = 9.80665  # m/s^2 per g (standard gravity, the unit of "micro-g" specs)


UG = 1e-6 * G0  # m/s^2 per micro-g


DPH = DEG / HOUR  # rad/s per deg/h


DPSH = DEG / math.sqrt(HOUR)  # rad/sqrt(s) per deg/sqrt(h)


UG_RTHZ = UG  # (m/s^2)/sqrt(Hz) == (m/s)/sqrt(s) per micro-g/sqrt(Hz)


def deg_to_rad(x):
    """Angle deg -> rad."""
    return x * DEG


def rad_to_deg(x):
    """Angle rad -> deg."""
    return x / DEG


def arcsec_to_rad(x):
    """Angle arcsec -> rad."""
    return x * ARCSEC


def rad_to_arcsec(x):
    """Angle rad -> arcsec."""
    return x / ARCSEC


def dph_to_radps(x):
    """deg/h -> rad/s."""
    return x * DPH


def radps_to_dph(x):
    """rad/s -> deg/h."""
    return x / DPH


def dpsh_to_radpsrs(x):
    """Angle random walk deg/sqrt(h) -> rad/sqrt(s)."""
    return x * DPSH


def radpsrs_to_dpsh(x):
    """Angle random walk rad/sqrt(s) -> deg/sqrt(h)."""
    return x / DPSH


def ppm_to_ratio(x):
    """Parts per million (ppm) -> dimensionless ratio."""
    return x * PPM


def ratio_to_ppm(x):
    """Dimensionless ratio -> parts per million (ppm)."""
    return x / PPM


def ug_to_mps2(x):
    """micro-g -> m/s^2 (g = 9.80665 m/s^2)."""
    return x * UG


def mps2_to_ug(x):
    """m/s^2 -> micro-g."""
    return x / UG


def ugrthz_to_mpsrs(x):
    """Velocity random walk micro-g/sqrt(Hz) -> (m/s)/sqrt(s)."""
    return x * UG_RTHZ


def mpsrs_to_ugrthz(x):
    """Velocity random walk (m/s)/sqrt(s) -> micro-g/sqrt(Hz)."""
    return x / UG_RTHZ
