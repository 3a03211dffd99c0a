"""Whether a log was recorded on a still base, checked before it is aligned (NumPy only).

The alignment assumes a still base: a turntable may turn the IMU about its axes, the
base does not move. :func:`still_base_check` (called by ``aligncore align`` before it
aligns) measures it against local gravity g: the specific force is averaged over
``FORCE_BLOCK_S`` = 0.1 s blocks (noise and vibration average out; an IMU turning at
100 deg/s across gravity loses 0.13 % of the magnitude), and the magnitudes of the blocks that
turn slower than ``DWELL_RATE_DPS`` = 2 deg/s (the dwells; all blocks if there are none)
are averaged. Refused (ValueError naming the file, the columns and the lines) when that
mean, or the mean specific force over the coarse window, is more than
``GRAVITY_REFUSE_REL_TOL`` = 50 % off g (an all-zero log, dv in m/s^2 or in g instead
of m/s per sample), or when the coarse window's angular rate has no part across its
specific force (no heading: a log without gyro data). A warning (summary.json's
``still_base``, printed by ``aligncore align``) when the mean is more than
``GRAVITY_WARN_REL_TOL`` = 1 % off g (a moving base or a bad accelerometer scale
factor), or when the angular rate, averaged over any ``RATE_WINDOW_S`` = 1 s, exceeds
``MAX_TURNTABLE_RATE_DPS`` = 100 deg/s (faster than a turntable turns).

Before these checks, :func:`still_base_check` refuses a sample beyond any sensor's range
(:func:`aligncore.io.logs.check_sensor_ranges`, which the reader applies to a file's rows): a log
made in memory has not been read.
"""

from typing import NamedTuple, Optional

import numpy as np

from ..io.logs import MAX_ANGULAR_RATE_DPS, MAX_SPECIFIC_FORCE_MPS2, ImuLog, check_sensor_ranges

#: Largest relative offset of a still base's mean specific force from local gravity without a warning.
GRAVITY_WARN_REL_TOL = 0.01


#: Relative offset of the mean specific force from local gravity beyond which a log is refused (no still base on earth).
GRAVITY_REFUSE_REL_TOL = 0.5


#: Fastest sustained angular rate of a turntable on a still base, deg/s; faster draws a warning.
MAX_TURNTABLE_RATE_DPS = 100.0


#: Window over which the angular rate must exceed ``MAX_TURNTABLE_RATE_DPS`` to count as sustained, s.
RATE_WINDOW_S = 1.0


#: Blocks over which the specific force is averaged before its magnitude is taken, s.
FORCE_BLOCK_S = 0.1


#: Blocks that turn slower than this (net rotation over the block) are dwells, deg/s.
DWELL_RATE_DPS = 2.0


class StillBase(NamedTuple):
    """What :func:`still_base_check` measured (``summary`` is summary.json's ``still_base``).

    Attributes:
        summary: JSON-ready dict: local gravity, the mean specific force over the dwells,
            its offset, the dwell time, the fastest sustained angular rate, the limits and
            the warnings.
        warnings: the warnings (str), empty when the base looks still.
    """

    summary: dict
    warnings: tuple


def _span(log, a, b):
    """The rows ``a..b`` (inclusive) of ``log`` for a message: file lines, or array rows."""
    if log.lines is not None:
        return f"lines {int(log.lines[a])}-{int(log.lines[b])}"
    return f"rows {a}-{b}"


def still_base_check(log: ImuLog, gravity_mps2: float, coarse_samples: Optional[int] = None) -> StillBase:
    """Check ``log`` against a still base (module docstring): refuse what no still base reads, warn on the doubtful.

    Args:
        log: the log (a file's, or an :class:`ImuLog` made in memory).
        gravity_mps2: local gravity magnitude, m/s^2 (:func:`aligncore.physics.earth.gravity`).
        coarse_samples: samples of the coarse window at the start of the log, or None
            (the start attitude is given).

    Returns:
        :class:`StillBase`.

    Raises:
        ValueError: one line naming the file (``log.path``, or "ImuLog"), the columns and
        the lines, when the mean specific force over the coarse window or over the dwells
        is more than ``GRAVITY_REFUSE_REL_TOL`` off ``gravity_mps2``, or the coarse
        window's angular rate has no part across its specific force; or a sample beyond
        a sensor's range (:func:`check_sensor_ranges`).
    """
    name = "ImuLog" if log.path is None else log.path
    dt = float(log.dt_s)
    dth = np.asarray(log.dtheta_rad, dtype=np.float64)
    dv = np.asarray(log.dv_mps, dtype=np.float64)
    check_sensor_ranges(name, dth, dv, dt, log.lines)
    n = dv.shape[0]
    g = float(gravity_mps2)
    lo, hi = g * (1.0 - GRAVITY_REFUSE_REL_TOL), g * (1.0 + GRAVITY_REFUSE_REL_TOL)
    hint = (
        f"a still base on earth reads about {g:.4g} m/s^2 (local gravity; refused beyond +-{GRAVITY_REFUSE_REL_TOL:.0%}): "
        "is dv in m/s per sample?"
    )

    if coarse_samples is not None:
        w = int(coarse_samples)
        f = dv[:w].sum(0) / (w * dt)
        fm = float(np.linalg.norm(f))
        where = f"{name}: {_span(log, 0, w - 1)}"
        if not lo <= fm <= hi:
            raise ValueError(
                f"{where}, columns dv_x,dv_y,dv_z: the specific force averages {fm:.4g} m/s^2 over the coarse window "
                f"({w * dt:g} s); {hint}"
            )
        rate = dth[:w].sum(0) / (w * dt)
        if not float(np.linalg.norm(np.cross(f, rate))) > 0.0:
            raise ValueError(
                f"{where}, columns dtheta_x,dtheta_y,dtheta_z: the angular rate over the coarse window ({w * dt:g} s) "
                f"has no part across the specific force ({np.degrees(float(np.linalg.norm(rate))) * 3600:.4g} deg/h "
                "in all); the coarse alignment finds the heading from the earth rate: are the gyro columns recorded?"
            )

    b = max(1, int(round(FORCE_BLOCK_S / dt)))
    nb = max(1, n // b)
    b = min(b, n)
    f_blocks = np.linalg.norm(dv[: nb * b].reshape(nb, b, 3).sum(1), axis=1) / (b * dt)
    turn = np.linalg.norm(dth[: nb * b].reshape(nb, b, 3).sum(1), axis=1) / (b * dt)
    dwell = turn < np.radians(DWELL_RATE_DPS)
    used = f_blocks[dwell] if dwell.any() else f_blocks
    fm = float(np.mean(used))
    over = (
        f"its dwells ({int(dwell.sum()) * b * dt:g} s of {n * dt:g} s)"
        if dwell.any()
        else f"the log ({n * dt:g} s, it never dwells)"
    )
    span = _span(log, 0, n - 1)
    if not lo <= fm <= hi:
        raise ValueError(
            f"{name}: {span}, columns dv_x,dv_y,dv_z: the specific force averages {fm:.4g} m/s^2 over {over}; {hint}"
        )

    m = max(1, min(n, int(round(RATE_WINDOW_S / dt))))
    path = np.concatenate([[0.0], np.cumsum(np.linalg.norm(dth, axis=1))])
    sustained = (path[m:] - path[:-m]) / (m * dt)  # mean rate over each window of m samples, rad/s
    rate_dps = float(np.degrees(np.max(sustained)))
    fast = np.flatnonzero(sustained > np.radians(MAX_TURNTABLE_RATE_DPS))

    warnings = []
    offset = fm / g - 1.0
    if abs(offset) > GRAVITY_WARN_REL_TOL:
        warnings.append(
            f"{name}: {span}, columns dv_x,dv_y,dv_z: the specific force averages {fm:.6g} m/s^2 over {over}, "
            f"{offset:+.2%} off local gravity {g:.6g} m/s^2 (tolerance +-{GRAVITY_WARN_REL_TOL:.0%}): the alignment "
            "assumes a still base; is the base moving, or the accelerometer scale factor off?"
        )
    if fast.size:
        k = int(fast[0])  # the first window beyond the limit
        warnings.append(
            f"{name}: {_span(log, k, k + m - 1)}, columns dtheta_x,dtheta_y,dtheta_z: the angular rate averages "
            f"{np.degrees(sustained[k]):.4g} deg/s over {m * dt:g} s (at most {rate_dps:.4g} deg/s in the log), faster "
            f"than a turntable turns ({MAX_TURNTABLE_RATE_DPS:g} deg/s): the alignment assumes a still base; is the base "
            "moving, is dtheta in rad per sample?"
        )
    summary = {
        "gravity_mps2": g,
        "mean_specific_force_mps2": fm,
        "specific_force_offset_pct": 100.0 * offset,
        "dwell_s": float(dwell.sum()) * b * dt,
        "max_sustained_rate_dps": rate_dps,
        "rate_window_s": m * dt,
        "limits": {
            "specific_force_warn_pct": 100.0 * GRAVITY_WARN_REL_TOL,
            "specific_force_refuse_pct": 100.0 * GRAVITY_REFUSE_REL_TOL,
            "turntable_max_rate_dps": MAX_TURNTABLE_RATE_DPS,
            "dwell_rate_dps": DWELL_RATE_DPS,
            "sensor_max_rate_dps": MAX_ANGULAR_RATE_DPS,
            "sensor_max_specific_force_mps2": MAX_SPECIFIC_FORCE_MPS2,
        },
        "warnings": list(warnings),
    }
    return StillBase(summary, tuple(warnings))
