"""Writing IMU logs and attitude results as CSV files (the formats of :mod:`aligncore.io.logs`), atomically."""

import numpy as np

from .. import units
from .atomic import atomic_write_text
from .logs import (
    ATTITUDE_COLUMNS,
    JITTER_REL_TOL,
    REQUIRED_COLUMNS,
    SIGMA_COLUMNS,
    TABLE_COLUMNS,
    time_faults,
)

_FLOAT_FMT = "%.17g"  # 17 significant digits: every float64 reads back bit-identical


def write_imu_csv(path, t_s, dtheta_rad, dv_mps, table_rad=None) -> None:
    """Write an IMU log that :func:`read_imu_csv` reads back bit-identical.

    Args:
        path: file to write; replaced atomically (temporary file, then rename).
        t_s: (N,) end times t_k of the sample intervals (s), N >= 2, strictly increasing,
            every interval within ``JITTER_REL_TOL`` of the median: no gaps (the checks
            :func:`read_imu_csv` makes with ``gaps="refuse"``).
        dtheta_rad: (N, 3) angle increments over (t_{k-1}, t_k], IMU frame (rad).
        dv_mps: (N, 3) velocity increments over (t_{k-1}, t_k], IMU frame (m/s).
        table_rad: optional (N, 3) turntable angles at t_k (rad), written in degrees. They
            read back as ``deg_to_rad(rad_to_deg(table_rad))``, within an ulp of the input.

    Values are written with ``%.17g``. Raises ValueError naming the argument for a wrong
    shape, a non-numeric, NaN or inf entry, or bad times; nothing is written then.
    """
    t = _as_array("t_s", t_s, (None,))
    n = t.shape[0]
    dth = _as_array("dtheta_rad", dtheta_rad, (n, 3))
    dv = _as_array("dv_mps", dv_mps, (n, 3))
    cols = [t[:, None], dth, dv]
    names: list[str] = list(REQUIRED_COLUMNS)
    if table_rad is not None:
        cols.append(units.rad_to_deg(_as_array("table_rad", table_rad, (n, 3))))
        names.extend(TABLE_COLUMNS)
    _check_times("t_s", t, uniform=True)
    comment = "# aligncore IMU log: t [s], dtheta [rad], dv [m/s] over (t_prev, t], IMU frame x right y forward z up"
    if table_rad is not None:
        comment += "; table [deg] at t"
    atomic_write_text(path, _csv_text([comment], names, np.hstack(cols)))


def write_attitude_csv(path, t_s, pitch_roll_yaw_rad, sigma_rad=None) -> None:
    """Write alignment output: attitude (deg) and optional 1-sigma uncertainty (arcsec).

    Columns ``t,pitch_deg,roll_deg,yaw_deg`` and, if ``sigma_rad`` is given,
    ``sigma_pitch_arcsec,sigma_roll_arcsec,sigma_yaw_arcsec``; values with ``%.17g``.

    Args:
        path: file to write; replaced atomically (temporary file, then rename).
        t_s: (N,) times (s), N >= 1, strictly increasing.
        pitch_roll_yaw_rad: (N, 3) pitch, roll, yaw (rad), written in degrees.
        sigma_rad: optional (N, 3) standard deviations of pitch, roll, yaw (rad, >= 0),
            written in arcseconds.

    Raises ValueError naming the argument for a wrong shape, a non-numeric, NaN or inf
    entry, a negative sigma or t not strictly increasing; nothing is written then.
    """
    t = _as_array("t_s", t_s, (None,), min_len=1)
    n = t.shape[0]
    att = _as_array("pitch_roll_yaw_rad", pitch_roll_yaw_rad, (n, 3))
    cols = [t[:, None], units.rad_to_deg(att)]
    names: list[str] = list(ATTITUDE_COLUMNS)
    if sigma_rad is not None:
        sig = _as_array("sigma_rad", sigma_rad, (n, 3))
        neg = np.argwhere(sig < 0)
        if neg.size:
            i, j = (int(v) for v in neg[0])
            raise ValueError(f"sigma_rad[{i}, {j}]: must be >= 0, got {sig[i, j]!r}")
        cols.append(units.rad_to_arcsec(sig))
        names.extend(SIGMA_COLUMNS)
    _check_times("t_s", t, uniform=False)
    comment = "# aligncore attitude: t [s], pitch/roll/yaw [deg]"
    if sigma_rad is not None:
        comment += ", 1-sigma [arcsec]"
    atomic_write_text(path, _csv_text([comment], names, np.hstack(cols)))


def _as_array(field, value, shape, min_len=2):
    """``value`` as a finite float64 array of ``shape`` (None: any length >= min_len)."""
    try:
        a = np.asarray(value)
        if a.dtype.kind not in "iuf":
            raise TypeError
        a = a.astype(np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected an array of real numbers, got {type(value).__name__}") from None
    want = tuple(a.shape[0] if (s is None and a.ndim) else s for s in shape)
    if a.shape != want:
        raise ValueError(f"{field}: expected shape {_shape_str(shape)}, got {a.shape}")
    if shape[0] is None and a.shape[0] < min_len:
        raise ValueError(f"{field}: expected at least {min_len} samples, got {a.shape[0]}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        idx = ", ".join(str(int(v)) for v in bad[0])
        raise ValueError(f"{field}[{idx}]: must be finite, got {a[tuple(bad[0])]!r}")
    return a


def _shape_str(shape):
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


def _time_fault(t, *, uniform):
    """(index, kind, diffs, median interval) of the first fault of a time column.

    ``kind`` is "order" (not strictly increasing), "uniform" (an interval more than
    JITTER_REL_TOL off the median: a gap or timing fault; checked only with ``uniform``),
    or None.
    """
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0))
    if bad.size:
        return int(bad[0]) + 1, "order", d, None
    if not uniform:
        return None, None, d, None
    faults, dt = time_faults(t, np.arange(t.shape[0]))  # the reader's rule
    if faults:
        return faults[0].row, "uniform", d, dt
    return None, None, d, dt


def _check_times(field, t, *, uniform):
    k, kind, d, dt = _time_fault(t, uniform=uniform)
    if k is None:
        return
    if kind == "order":
        raise ValueError(f"{field}[{k}]: must be greater than {field}[{k - 1}] = {t[k - 1]!r}, got {t[k]!r}")
    if kind == "uniform":
        assert dt is not None  # the median interval of a uniform check
        raise ValueError(
            f"{field}[{k}]: interval {float(d[k - 1])!r} s is {d[k - 1] / dt - 1:+.2%} off the median {dt!r} s, "
            f"beyond the jitter tolerance +-{JITTER_REL_TOL:.0%} (a gap or timing fault)"
        )


def _csv_text(comments, names, data):
    fmt = ",".join([_FLOAT_FMT] * data.shape[1])
    lines = list(comments) + [",".join(names)]
    lines += [fmt % tuple(r) for r in data.tolist()]
    return "\n".join(lines) + "\n"
