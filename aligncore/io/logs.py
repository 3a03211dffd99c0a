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
strictly increasing. Blank lines are allowed only at the end of the file. Line numbers
in error messages are 1-based physical lines of the file, comment lines included.

Time stamps, jitter, gaps and the sample rate
---------------------------------------------

The increments are integrals over the true sample intervals, so the time stamps are
used only to find the sample rate, the start time and faults; they never enter the
integration (``t_s`` is returned as read).

* **Jitter.** Each interval ``t_k - t_{k-1}`` may deviate from the median interval of
  the file by up to ``JITTER_REL_TOL`` = 10 % of it (+-1 ms on 10 ms; loggers that
  stamp on arrival typically show +-50 us on 10 ms, 0.5 %, and a few % at 400 Hz).
  Why 10 %: a missing sample makes an interval 2x the median (+100 %), ten times the
  band, so a stamp must be off by 45 % of an interval before a missing sample could
  hide in it. Inside the band the jitter changes nothing: at a whole-Hz rate jittered
  stamps give the same ``dt_s`` and so bit-identical alignments; only ``t0_s`` (and
  with it the output times) follows the first stamp.
* **Gaps and timing faults.** An interval outside the band (a gap: one missing sample
  gives 2x; or an interval too short, a repeated or backward stamp) is never integrated
  across. ``gaps="refuse"`` (default) raises ValueError naming the line, the time, the
  interval, the tolerance and, for a gap, about how many samples are missing
  (``round(interval / median) - 1``). ``gaps="first-segment"`` keeps only the rows
  before the first fault: the start of the log stays its start, so an initial attitude,
  a coarse window and the table angles still refer to it (the longest stretch could
  start anywhere). Every fault of the file is listed in ``ImuLog.gaps`` and the rows
  left out are counted in ``ImuLog.rows_dropped`` (JSON: :func:`timing_summary`).
* **Sample rate.** The interval is the least-squares slope of t over the kept rows
  (the stamp jitter averages out). When the rate 1/slope is within
  ``RATE_SNAP_REL_TOL`` = 100 ppm of a whole number of Hz, that whole rate is the
  log's (``dt_s = 1/rate`` exactly): float rounding of the stamps, jitter and a logger
  clock up to 100 ppm off the IMU's are then ignored. 100 ppm covers quartz clock
  tolerances and the fit's error; a 1e-4 error of dt moved the attitude of a 60 s
  error-free turntable log by under 0.1 arcsec (pitch 0.04", yaw 0.06"). Other rates
  are kept as fitted (a clean log at, say, 33.3 Hz reads as 33.3 Hz); the filter update
  rate must divide the rate, which a jittered or drifting log at a non-whole rate does
  not allow (``aligncore align`` refuses it naming both rates).
* **Large stamps.** Unix-epoch stamps (t = 1700000000.01, .02, ...) are judged like any
  others: the jitter, the faults and the rate are measured on each stamp's offset from
  the first one, computed exactly from the file's text (float64 resolves only 2.4e-7 s
  at 1.7e9 s; :func:`aligncore.io.log_timing.precise_stamps`), so such a log at 100 Hz
  reads as exactly 100 Hz with no jitter. ``t_s`` and ``t0_s`` keep the log's own time
  base (as read, float64), and so do the results: attitude.csv's t and summary.json's
  ``t_first_s``/``t_last_s`` are epoch times for an epoch-stamped log (to 2.4e-7 s).

Sensor ranges and the still base
--------------------------------

A sample beyond any sensor's range is refused when the log is read (ValueError naming
the file, the line, the column and the value): per axis, ``|dtheta| / dt`` up to
``MAX_ANGULAR_RATE_DPS`` = 10000 deg/s and ``|dv| / dt`` up to
``MAX_SPECIFIC_FORCE_MPS2`` = 1000 m/s^2 (about 100 g), with dt the log's sample
interval. Navigation gyros measure a few 100 deg/s and MEMS ones up to about 4000 deg/s;
navigation accelerometers 10 to 50 g: beyond the bounds a value is not a measurement
(wrong units, a corrupt file).

The still-base checks of a log (local gravity, the earth rate, a turntable's rate) are in
:mod:`aligncore.filter.still_base`, beside the alignment of recorded logs.

Inside the library everything is SI (rad); degrees appear only in the file.
"""

import re
from typing import NamedTuple, Optional

import numpy as np

from .. import units
from .._base import validate
from .._base.validate import shown
from .log_timing import (
    JITTER_REL_TOL,
    exact_offsets,
    fault_message,
    fitted_interval,
    needs_exact_stamps,
    nominal_interval,
    time_faults,
)

REQUIRED_COLUMNS = ("t", "dtheta_x", "dtheta_y", "dtheta_z", "dv_x", "dv_y", "dv_z")


TABLE_COLUMNS = ("table_x", "table_y", "table_z")


ATTITUDE_COLUMNS = ("t", "pitch_deg", "roll_deg", "yaw_deg")


SIGMA_COLUMNS = ("sigma_pitch_arcsec", "sigma_roll_arcsec", "sigma_yaw_arcsec")


#: What :func:`read_imu_csv` does at a gap: raise, or keep the rows before the first one.
GAP_MODES = ("refuse", "first-segment")


#: Largest angular rate of a sample, deg/s per axis (``|dtheta| / dt``): beyond any gyro's range.
MAX_ANGULAR_RATE_DPS = 10000.0


#: Largest specific force of a sample, m/s^2 per axis (``|dv| / dt``, about 100 g): beyond any accelerometer's range.
MAX_SPECIFIC_FORCE_MPS2 = 1000.0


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
        dt_s: sample interval (s): 1/rate for a whole-Hz rate, else the fitted interval
            (module docstring).
        t0_s: start of the first interval (s), ``t_s[0] - dt_s``.
        fitted_dt_s: least-squares slope of ``t_s`` over the row index (s), or None.
        max_jitter: largest ``|interval - median| / median`` over the kept rows.
        gaps: every :class:`Gap` in the file (with ``gaps="first-segment"``; the rows
            from the first one on are not in the log).
        rows_dropped: data rows of the file left out (from the first gap on).
        median_dt_s: median interval of the whole file (s), or None; gaps are measured in it.
        path: the file it was read from (str), or None; messages name it.
        lines: (N,) int, the 1-based file line of each row, or None; messages name them.
    """

    t_s: np.ndarray
    dtheta_rad: np.ndarray
    dv_mps: np.ndarray
    table_rad: Optional[np.ndarray]
    dt_s: float
    t0_s: float
    fitted_dt_s: Optional[float] = None
    max_jitter: float = 0.0
    gaps: tuple = ()
    rows_dropped: int = 0
    median_dt_s: Optional[float] = None
    path: Optional[str] = None
    lines: Optional[np.ndarray] = None


def read_imu_csv(path, min_rows=1, gaps="refuse") -> ImuLog:
    """Read and validate an IMU log CSV (format, jitter and gaps in the module docstring).

    Args:
        path: file to read (str or path-like). It is only read, never created or changed.
        min_rows: fewest data rows accepted, e.g. the number of samples in one filter step
            (int >= 1). At least 2 rows are always needed to determine the sample interval.
            With ``gaps="first-segment"`` it applies to the rows kept.
        gaps: ``"refuse"`` (default): a gap or timing fault raises ValueError.
            ``"first-segment"``: keep only the rows before the first one (reported in
            ``ImuLog.gaps`` and ``ImuLog.rows_dropped``).

    Returns:
        :class:`ImuLog` with table angles converted from degrees to rad.

    Raises:
        ValueError: naming the file and, where it applies, the 1-based line number and the
            column, if the file is missing or unreadable, not UTF-8, empty, has no data rows,
            has a missing, unknown, duplicate or empty-named column, only some table columns,
            a blank line before the end, a row with the wrong number of fields, a value that
            is not a decimal number, a NaN or inf value (also from overflow such as 1e999),
            fewer than ``max(min_rows, 2)`` (kept) data rows, or (``gaps="refuse"``) t not
            strictly increasing or an interval more than ``JITTER_REL_TOL`` off the median
            (a gap: the message gives its time, length and about how many samples are missing),
            or a (kept) sample beyond a sensor's range (``MAX_ANGULAR_RATE_DPS``,
            ``MAX_SPECIFIC_FORCE_MPS2``; :func:`check_sensor_ranges`).

    The timing is judged on the stamps' offsets from the first one, exact also for Unix
    epoch stamps; ``t_s`` and ``t0_s`` keep the file's time base (module docstring).
    """
    name = str(path)
    if not validate.is_whole(min_rows) or min_rows < 1:
        raise ValueError(f"min_rows: expected an integer >= 1, got {min_rows!r}")
    if not isinstance(gaps, str) or gaps not in GAP_MODES:
        raise ValueError(f"gaps: expected one of {', '.join(repr(g) for g in GAP_MODES)}, got {gaps!r}")
    need = max(int(min_rows), 2)

    try:
        parsed = _read_rows(path, name, exact=False)
        if parsed[3] is None and parsed[0].shape[0] >= 2:
            if needs_exact_stamps(
                parsed[0][:, parsed[2].index("t")]
            ):  # the blocks' estimate missed it (a log far off its first block's rate)
                parsed = _read_rows(path, name, exact=True)
    except OSError as e:
        raise ValueError(f"{name}: cannot read IMU log: {e.strerror or e}") from None
    data, row_lines, names, t_exact = parsed
    del parsed

    nrows = data.shape[0]
    if nrows < need:
        raise ValueError(f"{name}: found {nrows} data row(s), need at least {need}{_why_need(min_rows, nrows)}")

    col = {c: j for j, c in enumerate(names)}
    t = np.ascontiguousarray(data[:, col["t"]])
    t_timing = t if t_exact is None or not needs_exact_stamps(t) else t_exact  # exact offsets for epoch stamps
    found, med = time_faults(t, row_lines, t_timing)
    keep = nrows
    if found:
        first = found[0]
        if gaps == "refuse" or med is None:
            raise ValueError(fault_message(name, first, med, row_lines, t))
        keep = first.row
        if keep < need:
            raise ValueError(
                f"{name}: gaps='first-segment': only {keep} data row(s) before the first timing fault, "
                f"need at least {need}{_why_need(min_rows, keep)}; "
                f"first fault: {fault_message(name, first, med, row_lines, t, hint=False)}"
            )
    t = t[:keep]
    t_timing = t_timing[:keep]
    data = data[:keep]
    lines_kept = row_lines[:keep]
    fitted = fitted_interval(t_timing)
    dt = nominal_interval(fitted)
    jitter = float(np.max(np.abs(np.diff(t_timing) - med)) / med)

    dtheta = _shareable_columns(data, [col[c] for c in REQUIRED_COLUMNS[1:4]])
    dv = _shareable_columns(data, [col[c] for c in REQUIRED_COLUMNS[4:7]])
    table = None
    if "table_x" in col:
        table = _shareable_columns(data, [col[c] for c in TABLE_COLUMNS], units.DEG)
    del data, t_exact, t_timing  # the columns are copies: the whole table goes before the checks
    check_sensor_ranges(name, dtheta, dv, dt, lines_kept)
    return ImuLog(t, dtheta, dv, table, dt, float(t[0] - dt), fitted, jitter, tuple(found), nrows - keep, med, name, lines_kept)


#: Byte alignment of the reader's sample arrays: XLA:CPU takes a host buffer aligned so as its own,
#: and ``jax.device_put`` then shares it instead of copying (NumPy aligns to 16 bytes).
SHARED_ALIGNMENT_BYTES = 64


def _shareable_columns(data: np.ndarray, columns, scale: float = 1.0) -> np.ndarray:
    """Columns ``columns`` of ``data`` (N, C) times ``scale``: an aligned, C-contiguous (N, len(columns)) array.

    It starts on a :data:`SHARED_ALIGNMENT_BYTES` boundary and is filled a column at a time (no
    temporary). The alignment keeps a long log's samples in memory once: a 10-hour 200 Hz log's increments
    are 345 MB, which the fine filter's device arrays would otherwise copy.
    """
    shape = (data.shape[0], len(columns))
    nbytes = shape[0] * shape[1] * data.itemsize
    buf = np.empty(nbytes + SHARED_ALIGNMENT_BYTES, np.uint8)
    start = -buf.ctypes.data % SHARED_ALIGNMENT_BYTES
    out = buf[start : start + nbytes].view(data.dtype).reshape(shape)
    for j, c in enumerate(columns):
        np.multiply(data[:, c], scale, out=out[:, j])
    return out


#: Bytes of the file read and parsed at a time: the reader holds one block's text and fields
#: besides the float table, so a log of any length peaks at a small multiple of its own arrays
#: (``benchmarks/log_memory.py`` measures it).
READ_BLOCK_BYTES = 1 << 20


def _text_blocks(path, name):
    """(first line number, lines) of the file at ``path``, a block of about ``READ_BLOCK_BYTES`` at a time.

    Blocks end at a newline, so no line and no UTF-8 character is split; a UTF-8 byte-order mark is
    dropped. ValueError naming the line and the byte offset for bytes that are not UTF-8.
    """
    with open(path, "rb") as f:
        line0, offset, rest, first = 1, 0, b"", True
        while True:
            chunk = f.read(READ_BLOCK_BYTES)
            buf = rest + chunk if rest else chunk
            if chunk:
                cut = buf.rfind(b"\n") + 1
                if cut == 0:  # no newline yet: one long line
                    rest = buf
                    continue
            elif not buf:
                return
            else:
                cut = len(buf)
            part, rest = buf[:cut], buf[cut:]
            try:
                text = part.decode("utf-8-sig" if first else "utf-8")
            except UnicodeDecodeError as e:
                line = line0 + part.count(b"\n", 0, e.start)
                raise ValueError(f"{name}: line {line}: not UTF-8 text (byte {offset + e.start})") from None
            lines = text.split("\n")
            if part.endswith(b"\n"):
                lines.pop()  # the empty piece after the block's last newline
            yield line0, lines
            line0, offset, first = line0 + len(lines), offset + cut, False
            if not chunk:
                return


def _read_rows(path, name, exact) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray | None]:
    """(data (N, ncol) float64, file lines (N,) int64, column names, exact t offsets (N,) or None) of the log at ``path``.

    Parsed a block at a time (:data:`READ_BLOCK_BYTES`): the file's text, its lines and its field
    strings are never held whole. The exact offsets of the stamps from the first one
    (:func:`~aligncore.io.log_timing.exact_offsets`) are computed where float64 may resolve them
    too coarsely, judged on the first block's mean interval, or everywhere with ``exact``; None
    where no block needed them. ValueError naming the file, line and column of the first fault.
    """
    header = first_t = mean_est = header_line = None
    names: list[str] | None = None
    first_blank = None
    data_blocks, line_blocks, exact_blocks = [], [], []
    for line0, lines in _text_blocks(path, name):
        rows, row_lines = [], []
        for i, line in enumerate(lines):
            s = line.strip()
            if not s:
                if first_blank is None:
                    first_blank = line0 + i
                continue
            if first_blank is not None:  # a blank line with more of the file after it
                raise ValueError(f"{name}: line {first_blank}: blank line (only allowed at the end of the file)")
            if s.startswith("#"):
                continue
            if header is None:
                header, header_line = s, line0 + i
                names = _parse_header(name, header_line, header)
            else:
                rows.append(s)
                row_lines.append(line0 + i)
        if not rows:
            continue
        assert names is not None  # rows follow the header
        data, t_text = _parse_rows(name, names, rows, row_lines)
        del rows
        t = data[:, names.index("t")]
        if first_t is None:
            first_t = t_text[0]
            mean_est = abs(float(t[-1]) - float(t[0])) / (len(t) - 1) if len(t) > 1 else None
        if exact or mean_est is None or needs_exact_stamps(t, mean_est / 16.0):  # a margin for the whole log's mean
            exact_blocks.append(exact_offsets(t_text, first_t))
        else:
            exact_blocks.append(None)
        data_blocks.append(data)
        line_blocks.append(np.asarray(row_lines, dtype=np.int64))
    if header is None:
        raise ValueError(f"{name}: empty file (no header line; expected columns {','.join(REQUIRED_COLUMNS)})")
    if not data_blocks or names is None:
        raise ValueError(f"{name}: line {header_line}: header only, no data rows")
    data = data_blocks[0] if len(data_blocks) == 1 else np.concatenate(data_blocks)
    del data_blocks
    row_lines = line_blocks[0] if len(line_blocks) == 1 else np.concatenate(line_blocks)
    t_exact = None
    if all(e is not None for e in exact_blocks):
        t_exact = exact_blocks[0] if len(exact_blocks) == 1 else np.concatenate(exact_blocks)
    return data, row_lines, names, t_exact


def check_sensor_ranges(name, dtheta_rad, dv_mps, dt_s, lines=None) -> None:
    """Refuse a sample beyond any sensor's range (``MAX_ANGULAR_RATE_DPS``, ``MAX_SPECIFIC_FORCE_MPS2``).

    Args:
        name: what the message names first (the file, or ``"ImuLog"``).
        dtheta_rad: (N, 3) angle increments, rad.
        dv_mps: (N, 3) velocity increments, m/s.
        dt_s: the sample interval, s: the bounds per sample are the rates times it.
        lines: (N,) 1-based file lines of the rows, or None (the message then gives array indices).

    Raises:
        ValueError: for the first row (then column) beyond its bound, naming the line, the
        column and the value (NaN counts as beyond).
    """
    dt = float(dt_s)
    checks = (
        (
            np.asarray(dtheta_rad, dtype=np.float64),
            REQUIRED_COLUMNS[1:4],
            "dtheta_rad",
            MAX_ANGULAR_RATE_DPS * np.pi / 180.0 * dt,
        ),
        (np.asarray(dv_mps, dtype=np.float64), REQUIRED_COLUMNS[4:7], "dv_mps", MAX_SPECIFIC_FORCE_MPS2 * dt),
    )
    first = None  # (row, check index, column)
    for i, (a, _, _, bound) in enumerate(checks):
        bad = np.argwhere(~(np.abs(a) <= bound))
        if bad.size:
            k, j = (int(v) for v in bad[0])
            if first is None or k < first[0]:
                first = (k, i, j)
    if first is None:
        return
    k, i, j = first
    a, cols, array, bound = checks[i]
    v = float(a[k, j])
    where = (
        f"{name}: line {int(lines[k])}, column {cols[j]!r}"
        if lines is not None
        else f"{name}: {array}[{k}, {j}] (column {cols[j]!r})"
    )
    if i == 0:
        raise ValueError(
            f"{where}: {v:g} rad in one sample exceeds any gyro's range (|dtheta| / dt <= {MAX_ANGULAR_RATE_DPS:g} deg/s "
            f"per axis: |dtheta| <= {bound:.4g} rad at the {dt:g} s sample interval); is dtheta in rad per sample?"
        )
    raise ValueError(
        f"{where}: {v:g} m/s in one sample exceeds any accelerometer's range (|dv| / dt <= {MAX_SPECIFIC_FORCE_MPS2:g} m/s^2 "
        f"per axis: |dv| <= {bound:.4g} m/s at the {dt:g} s sample interval); is dv in m/s per sample?"
    )


def _why_need(min_rows, nrows):
    if nrows < min_rows:
        return f" (min_rows={min_rows}: samples in one filter step)"
    return " (2 are needed to determine the sample interval)"


TIMING_SUMMARY_MAX_GAPS = 20


def timing_summary(log: ImuLog) -> dict:
    """The timing of ``log`` as a JSON-ready dict.

    It gives the rate, jitter, faults (the first ``TIMING_SUMMARY_MAX_GAPS`` of
    ``gaps_found``) and the rows left out.
    """
    fitted = log.fitted_dt_s
    out = {
        "sample_rate_hz": 1.0 / float(log.dt_s),
        "sample_interval_s": float(log.dt_s),
        "stamp_rate_hz": None if fitted is None else 1.0 / fitted,
        "stamp_rate_offset_ppm": None if fitted is None else (float(log.dt_s) / fitted - 1.0) * 1e6,
        "max_jitter_pct": 100.0 * float(log.max_jitter),
        "jitter_tolerance_pct": 100.0 * JITTER_REL_TOL,
        "rows_used": int(log.t_s.shape[0]),
        "t_first_s": float(log.t_s[0]),
        "t_last_s": float(log.t_s[-1]),
        "rows_dropped": int(log.rows_dropped),
        "gaps_found": len(log.gaps),
        "gaps": [g._asdict() for g in log.gaps[:TIMING_SUMMARY_MAX_GAPS]],  # the first ones
    }
    if log.gaps:
        g = log.gaps[0]
        out["dropped"] = {
            "from_line": g.line,
            "from_t_s": g.t_after_s,
            "rows": int(log.rows_dropped),
            "reason": f"{g.kind} at line {g.line}: interval {g.interval_s:.6g} s"
            + (f", about {g.missing} missing sample(s)" if g.missing else ""),
        }
    return out


def _parse_header(name, line, header):
    """Column names of ``header``; ValueError for empty, duplicate, unknown, missing names."""
    names = [c.strip() for c in header.split(",")]
    allowed = REQUIRED_COLUMNS + TABLE_COLUMNS
    seen = {}
    for j, c in enumerate(names):
        where = f"{name}: line {line}, column {j + 1}"
        if not c:
            raise ValueError(f"{where}: empty column name in header {shown(header)}")
        if c in seen:
            raise ValueError(f"{where}: duplicate column {shown(c)} (also column {seen[c] + 1})")
        if c not in allowed:
            raise ValueError(f"{where}: unknown column {shown(c)} (allowed: {','.join(allowed)})")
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
    """((len(rows), len(names)) float64 array of the data lines, validated; the t column's texts)."""
    ncol = len(names)
    counts = [r.count(",") for r in rows]
    if counts.count(ncol - 1) != len(counts):
        k = next(i for i, c in enumerate(counts) if c != ncol - 1)
        got = counts[k] + 1
        if got < ncol:
            detail = f"first missing column {names[got]!r}"
        else:
            detail = f"extra field after column {names[-1]!r}"
        raise ValueError(f"{name}: line {row_lines[k]}: expected {ncol} fields ({','.join(names)}), got {got}; {detail}")

    body = "\n".join(rows)
    fields = body.replace("\n", ",").split(",")
    flat = None
    if _BAD_CHAR.search(body) is None:
        try:
            flat = np.array(fields, dtype=np.float64)
        except ValueError:
            flat = None
    if flat is None:
        _raise_first_bad_field(name, names, rows, row_lines)
        # Every field matched _NUMBER but NumPy refused one: parse with Python instead.
        flat = np.array([float(f) for f in fields], dtype=np.float64)
    data = flat.reshape(len(rows), ncol)

    bad = np.flatnonzero(~np.isfinite(flat))
    if bad.size:
        k, j = divmod(int(bad[0]), ncol)
        raw = rows[k].split(",")[j].strip()
        raise ValueError(
            f"{name}: line {row_lines[k]}, column {names[j]!r}: value {shown(raw)} is not finite (NaN or inf not allowed)"
        )
    return data, fields[names.index("t") :: ncol]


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
                    raise ValueError(f"{where}: value {shown(v)} is not finite (NaN or inf not allowed)")
                raise ValueError(f"{where}: not a decimal number: {shown(v)}")
