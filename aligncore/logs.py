"""Recorded IMU logs and alignment results as CSV files (NumPy only).

IMU log format (UTF-8 text, comma separated, one header line)::

    # optional comment lines start with '#', anywhere in the file
    t,dtheta_x,dtheta_y,dtheta_z,dv_x,dv_y,dv_z[,table_x,table_y,table_z]
    0.01,1.2e-7,...

=============================  =====  ================================================
column                         unit   meaning
=============================  =====  ================================================
``t``                          s      end of the sample interval, t_k
``dtheta_x/y/z``               rad    angle increment over (t_{k-1}, t_k], IMU frame
``dv_x/y/z``                   m/s    velocity increment over (t_{k-1}, t_k], IMU frame
``table_x/y/z`` (optional)     deg    turntable angles at t_k (all three or none)
=============================  =====  ================================================

The IMU frame is x right, y forward, z up; the layout is the PSINS ``imu`` array
``[wm vm t]`` reordered to ``[t wm vm]``. Columns are matched by header name, so their
order in the file is free. Every value must be a finite decimal number; t must be
strictly increasing with a uniform sample interval. Blank lines are allowed only at the
end of the file. Line numbers in error messages are 1-based physical lines of the file,
comment lines included.

Inside the library everything is SI (rad); degrees appear only in the file.
"""

import re
from pathlib import Path
from typing import NamedTuple, Optional

import numpy as np

from . import units
from ._atomic import atomic_write_text

REQUIRED_COLUMNS = ("t", "dtheta_x", "dtheta_y", "dtheta_z", "dv_x", "dv_y", "dv_z")
TABLE_COLUMNS = ("table_x", "table_y", "table_z")
ATTITUDE_COLUMNS = ("t", "pitch_deg", "roll_deg", "yaw_deg")
SIGMA_COLUMNS = ("sigma_pitch_arcsec", "sigma_roll_arcsec", "sigma_yaw_arcsec")

#: Largest allowed deviation of one sample interval from the median, relative to the median.
DT_REL_TOL = 1e-6

_FLOAT_FMT = "%.17g"  # 17 significant digits: every float64 reads back bit-identical
# A plain decimal number (no nan/inf, hex, underscores); whitespace around it is allowed.
_NUMBER = re.compile(r"[ \t]*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?[ \t]*")
# Characters that may appear in the joined data lines of a valid file.
_BAD_CHAR = re.compile(r"[^0-9eE+\-., \t\n]")


class ImuLog(NamedTuple):
    """An IMU log read by :func:`read_imu_csv`.

    Attributes:
        t_s: (N,) float64, end time t_k of each sample interval (s), strictly increasing.
        dtheta_rad: (N, 3) float64, angle increments over (t_{k-1}, t_k] in the IMU frame (rad).
        dv_mps: (N, 3) float64, velocity increments over (t_{k-1}, t_k] in the IMU frame (m/s).
        table_rad: (N, 3) float64 turntable angles at t_k (rad), or None if the file has none.
        dt_s: sample interval (s), the median of ``diff(t_s)``.
        t0_s: start of the first interval (s), ``t_s[0] - dt_s``.
    """

    t_s: np.ndarray
    dtheta_rad: np.ndarray
    dv_mps: np.ndarray
    table_rad: Optional[np.ndarray]
    dt_s: float
    t0_s: float


# --------------------------------------------------------------------------- reading


def read_imu_csv(path, min_rows=1) -> ImuLog:
    """Read and validate an IMU log CSV (format in the module docstring).

    Args:
        path: file to read (str or path-like). It is only read, never created or changed.
        min_rows: fewest data rows accepted, e.g. the number of samples in one filter step
            (int >= 1). At least 2 rows are always needed to determine the sample interval.

    Returns:
        :class:`ImuLog` with table angles converted from degrees to rad.

    Raises:
        ValueError: naming the file and, where it applies, the 1-based line number and the
        column, if the file is missing or unreadable, not UTF-8, empty, has no data rows,
        has a missing, unknown, duplicate or empty-named column, only some table columns,
        a blank line before the end, a row with the wrong number of fields, a value that
        is not a decimal number, a NaN or inf value (also from overflow such as 1e999),
        t not strictly increasing, a sample interval deviating from the median by more
        than ``DT_REL_TOL`` relative, or fewer than ``max(min_rows, 2)`` data rows.
    """
    name = str(path)
    if isinstance(min_rows, bool) or not isinstance(min_rows, (int, np.integer)) or min_rows < 1:
        raise ValueError(f"min_rows: expected an integer >= 1, got {min_rows!r}")
    need = max(int(min_rows), 2)

    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise ValueError(f"{name}: cannot read IMU log: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        raise ValueError(f"{name}: line {line}: not UTF-8 text (byte {e.start})") from None

    lines = text.split("\n")
    n = len(lines)
    while n and not lines[n - 1].strip():
        n -= 1  # trailing blank lines
    header = None
    header_line = 0
    rows = []  # stripped data lines
    row_lines = []  # their 1-based line numbers
    for i in range(n):
        s = lines[i].strip()
        if s.startswith("#"):
            continue
        if not s:
            raise ValueError(f"{name}: line {i + 1}: blank line (only allowed at the end of the file)")
        if header is None:
            header, header_line = s, i + 1
        else:
            rows.append(s)
            row_lines.append(i + 1)
    if header is None:
        raise ValueError(f"{name}: empty file (no header line; expected columns {','.join(REQUIRED_COLUMNS)})")

    names = _parse_header(name, header_line, header)
    if not rows:
        raise ValueError(f"{name}: line {header_line}: header only, no data rows")

    data = _parse_rows(name, names, rows, row_lines)

    nrows = data.shape[0]
    if nrows < need:
        if nrows < min_rows:
            why = f" (min_rows={min_rows}: samples in one filter step)"
        else:
            why = " (2 are needed to determine the sample interval)"
        raise ValueError(f"{name}: found {nrows} data row(s), need at least {need}{why}")

    col = {c: j for j, c in enumerate(names)}
    t = np.ascontiguousarray(data[:, col["t"]])
    k, kind, d, dt = _time_fault(t, uniform=True)
    if kind == "order":
        raise ValueError(
            f"{name}: line {row_lines[k]}, column 't': t = {t[k]!r} s is not greater than "
            f"t = {t[k - 1]!r} s at line {row_lines[k - 1]} (t must be strictly increasing)"
        )
    if kind == "uniform":
        raise ValueError(
            f"{name}: line {row_lines[k]}, column 't': sample interval {d[k - 1]!r} s "
            f"(since line {row_lines[k - 1]}) deviates from the median interval {dt!r} s "
            f"by more than {DT_REL_TOL:g} relative (non-uniform sampling)"
        )

    dtheta = data[:, [col[c] for c in REQUIRED_COLUMNS[1:4]]]
    dv = data[:, [col[c] for c in REQUIRED_COLUMNS[4:7]]]
    table = None
    if "table_x" in col:
        table = units.deg_to_rad(data[:, [col[c] for c in TABLE_COLUMNS]])
    return ImuLog(t, dtheta, dv, table, dt, float(t[0] - dt))


def _parse_header(name, line, header):
    """Column names of ``header``; ValueError for empty, duplicate, unknown, missing names."""
    names = [c.strip() for c in header.split(",")]
    allowed = REQUIRED_COLUMNS + TABLE_COLUMNS
    seen = {}
    for j, c in enumerate(names):
        where = f"{name}: line {line}, column {j + 1}"
        if not c:
            raise ValueError(f"{where}: empty column name in header {header!r}")
        if c in seen:
            raise ValueError(f"{where}: duplicate column {c!r} (also column {seen[c] + 1})")
        if c not in allowed:
            raise ValueError(f"{where}: unknown column {c!r} (allowed: {','.join(allowed)})")
        seen[c] = j
    missing = [c for c in REQUIRED_COLUMNS if c not in seen]
    if missing:
        raise ValueError(
            f"{name}: line {line}: missing column {missing[0]!r} "
            f"(missing: {','.join(missing)}; required: {','.join(REQUIRED_COLUMNS)})"
        )
    present = [c for c in TABLE_COLUMNS if c in seen]
    if present and len(present) != len(TABLE_COLUMNS):
        absent = [c for c in TABLE_COLUMNS if c not in seen]
        raise ValueError(
            f"{name}: line {line}: table columns must be all present or all absent; "
            f"have {','.join(present)}, missing column {absent[0]!r} (missing: {','.join(absent)})"
        )
    return names


def _parse_rows(name, names, rows, row_lines):
    """(len(rows), len(names)) float64 array of the data lines, validated."""
    ncol = len(names)
    counts = [r.count(",") for r in rows]
    if counts.count(ncol - 1) != len(counts):
        k = next(i for i, c in enumerate(counts) if c != ncol - 1)
        got = counts[k] + 1
        if got < ncol:
            detail = f"first missing column {names[got]!r}"
        else:
            detail = f"extra field after column {names[-1]!r}"
        raise ValueError(
            f"{name}: line {row_lines[k]}: expected {ncol} fields ({','.join(names)}), got {got}; {detail}"
        )

    body = "\n".join(rows)
    flat = None
    if _BAD_CHAR.search(body) is None:
        try:
            flat = np.array(body.replace("\n", ",").split(","), dtype=np.float64)
        except ValueError:
            flat = None
    if flat is None:
        _raise_first_bad_field(name, names, rows, row_lines)
        # Every field matched _NUMBER but NumPy refused one: parse with Python instead.
        flat = np.array([float(f) for r in rows for f in r.split(",")], dtype=np.float64)
    data = flat.reshape(len(rows), ncol)

    bad = np.flatnonzero(~np.isfinite(flat))
    if bad.size:
        k, j = divmod(int(bad[0]), ncol)
        raw = rows[k].split(",")[j].strip()
        raise ValueError(
            f"{name}: line {row_lines[k]}, column {names[j]!r}: value {raw!r} is not finite "
            f"(NaN or inf not allowed)"
        )
    return data


def _raise_first_bad_field(name, names, rows, row_lines):
    """Raise ValueError for the first field that is not a plain decimal number, if any."""
    for k, r in enumerate(rows):
        for j, f in enumerate(r.split(",")):
            if _NUMBER.fullmatch(f) is None:
                v = f.strip()
                where = f"{name}: line {row_lines[k]}, column {names[j]!r}"
                if not v:
                    raise ValueError(f"{where}: empty value")
                if v.lower().lstrip("+-") in ("nan", "inf", "infinity"):
                    raise ValueError(f"{where}: value {v!r} is not finite (NaN or inf not allowed)")
                raise ValueError(f"{where}: not a decimal number: {v!r}")


# --------------------------------------------------------------------------- writing


def write_imu_csv(path, t_s, dtheta_rad, dv_mps, table_rad=None) -> None:
    """Write an IMU log that :func:`read_imu_csv` reads back bit-identical.

    Args:
        path: file to write; replaced atomically (temporary file, then rename).
        t_s: (N,) end times t_k of the sample intervals (s), N >= 2, strictly increasing,
            uniform to within ``DT_REL_TOL`` (the checks :func:`read_imu_csv` makes).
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
    names = list(REQUIRED_COLUMNS)
    if table_rad is not None:
        cols.append(units.rad_to_deg(_as_array("table_rad", table_rad, (n, 3))))
        names += TABLE_COLUMNS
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
    names = list(ATTITUDE_COLUMNS)
    if sigma_rad is not None:
        sig = _as_array("sigma_rad", sigma_rad, (n, 3))
        neg = np.argwhere(sig < 0)
        if neg.size:
            i, j = (int(v) for v in neg[0])
            raise ValueError(f"sigma_rad[{i}, {j}]: must be >= 0, got {sig[i, j]!r}")
        cols.append(units.rad_to_arcsec(sig))
        names += SIGMA_COLUMNS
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
    """(index, kind, diffs, median interval) of the first fault of a time column:
    kind "order" (not strictly increasing), "uniform" (an interval off the median), or None."""
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0))
    if bad.size:
        return int(bad[0]) + 1, "order", d, None
    if not uniform:
        return None, None, d, None
    dt = float(np.median(d))
    bad = np.flatnonzero(np.abs(d - dt) > DT_REL_TOL * dt)
    if bad.size:
        return int(bad[0]) + 1, "uniform", d, dt
    return None, None, d, dt


def _check_times(field, t, *, uniform):
    k, kind, d, dt = _time_fault(t, uniform=uniform)
    if kind == "order":
        raise ValueError(f"{field}[{k}]: must be greater than {field}[{k - 1}] = {t[k - 1]!r}, got {t[k]!r}")
    if kind == "uniform":
        raise ValueError(
            f"{field}[{k}]: interval {d[k - 1]!r} s deviates from the median {dt!r} s "
            f"by more than {DT_REL_TOL:g} relative (non-uniform sampling)"
        )


def _csv_text(comments, names, data):
    fmt = ",".join([_FLOAT_FMT] * data.shape[1])
    lines = list(comments) + [",".join(names)]
    lines += [fmt % tuple(r) for r in data.tolist()]
    return "\n".join(lines) + "\n"
