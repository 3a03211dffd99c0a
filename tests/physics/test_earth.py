import math

import numpy as np
import pytest

from aligncore import units
from aligncore.physics import earth


def test_earth_rate_magnitude():
    w = np.linalg.norm(earth.earth_rate_n(units.deg_to_rad(34.2)))
    assert w == pytest.approx(7.292115e-5, rel=1e-12)
    assert units.radps_to_dph(w) == pytest.approx(15.041067, abs=1e-6)


def test_normal_gravity_against_the_grs80_series():
    # GRS80 series (Moritz 2000); WGS-84 normal gravity differs from GRS80 by ~1.4e-6 m/s^2
    lat = units.deg_to_rad(34.2)
    s2 = math.sin(lat) ** 2
    g_grs80 = 9.7803267715 * (1 + 0.0052790414 * s2 + 0.0000232718 * s2**2 + 0.0000001262 * s2**3 + 0.0000000007 * s2**4)
    assert float(earth.gravity(lat)) == pytest.approx(g_grs80, abs=2e-6)
    assert float(earth.gravity(lat)) == pytest.approx(9.79666, abs=1e-5)
    # free-air gradient -3.086e-6 m/s^2 per m at 400 m
    dg = float(earth.gravity(lat, 400.0) - earth.gravity(lat))
    assert dg == pytest.approx(-3.086e-6 * 400.0, rel=5e-3)


def test_gravity_defining_values_at_equator_and_pole():
    assert float(earth.gravity(0.0)) == pytest.approx(9.7803253359, abs=1e-10)
    assert float(earth.gravity(math.pi / 2)) == pytest.approx(9.8321849378, abs=1e-9)


def test_radii_at_equator_and_pole():
    rm, rn = earth.radii(0.0)
    assert float(rn) == pytest.approx(6378137.0, abs=1e-6)
    assert float(rm) == pytest.approx(6335439.327, abs=1e-3)
    rm, rn = earth.radii(math.pi / 2)
    assert float(rm) == pytest.approx(6399593.626, abs=1e-3)
    assert float(rn) == pytest.approx(6399593.626, abs=1e-3)


def test_default_site_is_the_papers():
    s = earth.site()
    assert units.rad_to_deg(s.lat_rad) == pytest.approx(34.2)
    assert units.rad_to_deg(s.lon_rad) == pytest.approx(108.9)
    assert s.height_m == 400.0


@pytest.mark.parametrize("lat", [90.0, -90.0, 91.0, float("nan"), float("inf"), "north"])
def test_bad_latitude_names_field_and_value(lat):
    with pytest.raises(ValueError, match="latitude_deg"):
        earth.site(lat_deg=lat)


def test_near_pole_alignment_latitude_rejected():
    with pytest.raises(ValueError, match="latitude_deg: 89.5"):
        earth.check_alignment_latitude(earth.site(lat_deg=89.5))
    earth.check_alignment_latitude(earth.site(lat_deg=-87.0))
