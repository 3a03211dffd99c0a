"""The paper's Section 3.1 study: one error term at a time, free strapdown and filtered.

Each case puts a single fixed error into an otherwise perfect IMU (no noise) and runs
(a) free strapdown from a perfect start and (b) the alignment filter, which believes the
`paper` IMU spec, started with the paper's [0.5, 0.5, 1] deg error.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import filter as kf
from .. import units
from ..physics import earth, motion, scheme, sensor_errors

CASES = {
    "x-gyro bias 0.01 deg/h": {"gyro_bias_dph": [0.01, 0.0, 0.0]},
    "y-gyro bias 0.01 deg/h": {"gyro_bias_dph": [0.0, 0.01, 0.0]},
    "z-gyro bias 0.01 deg/h": {"gyro_bias_dph": [0.0, 0.0, 0.01]},
    "z-gyro scale factor 30 ppm": {"gyro_sf_ppm": [0.0, 0.0, 30.0]},
    "gyro misalignment Gxz = Gyz = 5 arcsec": {"gyro_misalignment_arcsec": [0.0, 5.0, 0.0, 5.0, 0.0, 0.0]},
    "accel bias 20 ug (x, y)": {"accel_bias_ug": [20.0, 20.0, 0.0]},
}


SCHEMES = ("static", "two-position", "three-position", "rotation")


class Row(NamedTuple):
    """One error term on one scheme: free-strapdown and filtered attitude errors, arcsec.

    ``sigma_13_u_arcsec`` is the 13-state filter's final sigma of phi_U.
    """

    case: str
    scheme: str
    free_final_arcsec: np.ndarray  # phi E, N, U at the end, free strapdown
    free_ptp_u_arcsec: float  # peak-to-peak of free phi_U
    filtered_12_arcsec: np.ndarray  # final phi E, N, U, 12-state filter
    filtered_13_arcsec: np.ndarray  # final phi E, N, U, 13-state filter
    sigma_13_u_arcsec: float


def study(cases=None, schemes=SCHEMES, site=None, key=None):
    """One :class:`Row` per case of ``cases`` (names in CASES; default all) and preset of ``schemes``.

    Each preset runs at its own length with 100 Hz samples, at ``site`` (default the paper's),
    with the key ``key`` (default ``PRNGKey(0)``).
    """
    site = earth.site() if site is None else site
    key = jax.random.PRNGKey(0) if key is None else key
    paper = sensor_errors.preset("paper")
    rows = []
    for case in cases or CASES:
        truth_spec = sensor_errors.make_spec(fixed=True, **CASES[case])
        for name in schemes:
            sch = scheme.preset(name)
            n = int(round(scheme.total_time_s(sch) * 100))
            truth = motion.Truth(scheme.run_profile(sch), site, jnp.eye(3))
            fr = motion.free_run(truth, truth_spec, key, jnp.zeros(3), n_samples=n)
            phi_free = units.rad_to_arcsec(np.asarray(fr.phi_rad))
            out = []
            for fcfg in (kf.TWELVE_STATE, kf.THIRTEEN_STATE):
                setup = kf.make_setup(sch, truth_spec, filter_spec=paper, site=site)
                res = kf.align(setup, key, kf.RunConfig(filter=fcfg, time_s=scheme.total_time_s(sch)))
                out.append(res)
            rows.append(
                Row(
                    case,
                    name,
                    phi_free[-1],
                    float(np.ptp(phi_free[:, 2])),
                    units.rad_to_arcsec(np.asarray(out[0].record.phi_rad[-1])),
                    units.rad_to_arcsec(np.asarray(out[1].record.phi_rad[-1])),
                    float(units.rad_to_arcsec(out[1].sigma[-1, 2])),
                )
            )
    return rows


def format_rows(rows) -> str:
    """The :class:`Row` list ``rows`` as a text table (arcsec)."""
    head = (
        f"{'error term':<40}{'scheme':<16}{'free phi E/N/U end':>26}{'free ptp U':>11}"
        f"{'12-state phi E/N/U':>26}{'13-state phi E/N/U':>26}{'13 sigma U':>11}"
    )
    lines = [head + "   [arcsec]", "-" * len(head)]
    f3 = lambda v: " ".join(f"{x:8.2f}" for x in v)  # noqa: E731
    for r in rows:
        lines.append(
            f"{r.case:<40}{r.scheme:<16}{f3(r.free_final_arcsec):>26}{r.free_ptp_u_arcsec:>11.2f}"
            f"{f3(r.filtered_12_arcsec):>26}{f3(r.filtered_13_arcsec):>26}{r.sigma_13_u_arcsec:>11.2f}"
        )
    return "\n".join(lines)
