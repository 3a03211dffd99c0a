"""One free-inertial run through a scheme (no filter): how far the INS drifts from the truth."""

import jax
import jax.numpy as jnp
import numpy as np

from .. import units
from .._base import validate
from .._base.arrays import host_array
from ..io import imu_files, scheme_files
from ..physics import earth, frames, motion, scheme, signals


def free_inertial(
    sch,
    *,
    imu="paper",
    site: earth.Site | tuple | None = None,
    body_attitude_deg=(0.0, 0.0, 0.0),
    fs_hz: float = signals.DEFAULT_RATE_HZ,
    seed: int = 0,
    record_hz: float = 1.0,
) -> motion.FreeRecord:
    """Free strapdown from a perfect start through scheme ``sch`` (preset name, TOML path or Scheme).

    Args:
        sch: the scheme.
        imu: the IMU (preset name, TOML path or ImuSpec); its errors are drawn with ``seed``.
        site: the site: an earth.Site or (latitude deg, longitude deg, height m) (default the paper's).
        body_attitude_deg: body pitch, roll, yaw, deg.
        fs_hz: IMU sample rate, Hz.
        seed: the run's seed.
        record_hz: records per second.

    Returns:
        The :class:`aligncore.physics.motion.FreeRecord`.

    Example:
        >>> import aligncore as ac
        >>> ac.enable_x64()
        >>> rec = ac.free_inertial(ac.load_scheme("two-position", 60.0), imu="paper")
        >>> rec.phi_rad.shape  # one record per second, phi E, N, U (rad)
        (60, 3)
    """
    validate.seed("seed", seed)
    s = scheme_files.resolve(sch) if isinstance(sch, str) else sch
    spec = imu_files.resolve(imu) if isinstance(imu, str) else imu
    site = earth.as_site(site)
    att = jnp.radians(host_array(validate.attitude_deg("body_attitude_deg", body_attitude_deg), float))
    truth = motion.Truth(scheme.run_profile(s), site, frames.euler_to_dcm(att))
    n = signals.num_samples(scheme.total_time_s(s), fs_hz)
    scheme.check_sampling(s, fs_hz)
    return motion.free_run(truth, spec, jax.random.PRNGKey(seed), jnp.zeros(3), n_samples=n, fs_hz=fs_hz, record_hz=record_hz)


def format_summary(rec: motion.FreeRecord) -> str:
    """Final and largest attitude errors (arcsec) and final velocity (m/s) of a free run."""
    phi = units.rad_to_arcsec(np.asarray(rec.phi_rad))
    eul = units.rad_to_arcsec(np.asarray(rec.euler_err_rad))
    v = np.asarray(rec.v_n_mps)
    mx = np.abs(phi).max(0)
    return "\n".join(
        [
            "free inertial attitude from a perfect start (no filter):",
            f"  final phi E, N, U      [arcsec]: {phi[-1, 0]:10.3f} {phi[-1, 1]:10.3f} {phi[-1, 2]:10.3f}",
            f"  final pitch, roll, yaw [arcsec]: {eul[-1, 0]:10.3f} {eul[-1, 1]:10.3f} {eul[-1, 2]:10.3f}",
            f"  max |phi|              [arcsec]: {mx[0]:10.3f} {mx[1]:10.3f} {mx[2]:10.3f}",
            f"  final v E, N, U           [m/s]: {v[-1, 0]:10.4f} {v[-1, 1]:10.4f} {v[-1, 2]:10.4f}",
        ]
    )
