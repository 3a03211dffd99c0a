"""Checks at the points where values enter the library.

Each check raises ``ValueError`` whose message names the field and the offending
value, so that a bad input never turns into a silent NaN further down.
"""

import math

import numpy as np


def _as_float(field, value):
    # A string is not a number here, even one that float() reads ("60", "6_0" from a TOML file);
    # the command line converts its text itself.
    if isinstance(value, (bool, str, bytes)):
        raise ValueError(f"{field}: expected a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected a number, got {value!r}") from None
    return x


def number(field, value, *, lo=None, hi=None, lo_open=False, hi_open=False):
    """``value`` as a finite float inside the given bounds, else ValueError naming ``field``."""
    x = _as_float(field, value)
    if not math.isfinite(x):
        raise ValueError(f"{field}: must be finite, got {value!r}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        rel = ">" if lo_open else ">="
        raise ValueError(f"{field}: must be {rel} {lo:g}, got {x:g}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        rel = "<" if hi_open else "<="
        raise ValueError(f"{field}: must be {rel} {hi:g}, got {x:g}")
    return x


def positive(field, value):
    """``value`` as a finite float > 0, else ValueError naming ``field``."""
    return number(field, value, lo=0.0, lo_open=True)


def nonnegative(field, value):
    """``value`` as a finite float >= 0, else ValueError naming ``field``."""
    return number(field, value, lo=0.0)


def vector(field, value, n, *, nonnegative_entries=False):
    """A scalar (broadcast) or a sequence of ``n`` finite numbers -> tuple of floats."""
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise ValueError(f"{field}: expected {n} values, got {len(value)}: {value!r}")
        items = [number(f"{field}[{i}]", v) for i, v in enumerate(value)]
    else:
        try:
            import numpy as np

            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{field}: expected a number or {n} numbers, got {value!r}") from None
        if arr.ndim == 0:
            items = [number(field, value)] * n
        elif arr.shape == (n,):
            items = [number(f"{field}[{i}]", v) for i, v in enumerate(arr.tolist())]
        else:
            raise ValueError(f"{field}: expected {n} values, got shape {arr.shape}")
    if nonnegative_entries:
        for i, v in enumerate(items):
            if v < 0:
                raise ValueError(f"{field}[{i}]: must be >= 0, got {v:g}")
    return tuple(items)


def is_whole(value) -> bool:
    """Whether ``value`` is a whole number: a Python or NumPy integer, and not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def seed(field, value) -> int:
    """A PRNG seed: a whole number in [0, 2**32), else ValueError naming ``field``."""
    if not is_whole(value) or not 0 <= value < 2**32:
        raise ValueError(f"{field}: must be a whole number in [0, 2**32), got {value!r}")
    return int(value)


def one_of(field, value, choices):
    """``value`` if it is one of ``choices``, else ValueError naming ``field`` and the choices."""
    if value not in choices:
        raise ValueError(f"{field}: must be one of {', '.join(map(str, choices))}; got {value!r}")
    return value


def known_keys(where, mapping, allowed):
    """Reject keys that are not in ``allowed`` (a misspelt key is reported, never ignored)."""
    unknown = sorted(set(mapping) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")


def require_float64(field, array):
    """ValueError unless ``array`` is float64: navigation-grade runs lose arcseconds in float32."""
    import numpy as np

    dt = np.dtype(getattr(array, "dtype", np.float64))
    if dt != np.float64:
        raise ValueError(f"{field}: navigation-grade runs need float64, got {dt}; call aligncore.enable_x64() at the entry point")
    return array


def attitude_deg(field, value) -> tuple:
    """[pitch, roll, yaw] in deg as floats: pitch within +-90, roll and yaw within +-360, else ValueError."""
    att = vector(field, value, 3)
    for i, (name, hi) in enumerate((("pitch", 90.0), ("roll", 360.0), ("yaw", 360.0))):
        number(f"{field}[{i}] ({name})", att[i], lo=-hi, hi=hi)
    return att


#: The most characters of a value that a message echoes (a file of NUL bytes is one "field" of 262,000).
SHOWN_CHARS = 60


def shown(value, limit: int = SHOWN_CHARS) -> str:
    """``repr(value)``, cut to ``limit`` characters with the full length named when longer."""
    text = repr(value)
    if len(text) <= limit:
        return text
    n = len(value) if isinstance(value, (str, bytes)) else len(text)
    return f"{text[:limit]}... ({n:,} characters)"


def replaced(obj, changes: dict):
    """A copy of the NamedTuple ``obj`` with ``changes``, validated as a new one is (its own constructor).

    The ``_replace`` of a NamedTuple whose ``__new__`` checks its fields; the plain one would
    skip the checks. ValueError for a field the type does not have, as ``_replace`` raises.

    Example:
        >>> from aligncore.studies.montecarlo import Execution
        >>> Execution()._replace(n_devices=0)
        Traceback (most recent call last):
        ValueError: n_devices: must be a whole number >= 1, got 0
    """
    unknown = sorted(set(changes) - set(obj._fields))
    if unknown:
        raise ValueError(f"{type(obj).__name__}: got unexpected field names: {unknown!r}")
    return type(obj)(**{**obj._asdict(), **changes})
