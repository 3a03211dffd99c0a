"""Base TOML files: the sway of the base an alignment stands on (read, write, resolve).

Layout (edge units: deg, s, m; Euler order [pitch, roll, yaw])::

    [sway]
    amplitude_deg = [2.0, 3.0, 1.0]   # pitch, roll, yaw
    period_s = [6.0, 8.0, 10.0]
    phase_deg = [0.0, 30.0, 60.0]     # optional, default 0
    lever_arm_m = [0.0, 0.5, 1.0]     # optional, default 0: IMU from the rotation centre, body frame

Errors name the file, the key and the value (``base.toml: sway.period_s[1] (roll): must be >= 0.5, got 0``).
"""

from .._base import validate
from ..physics import sway as sway_mod
from . import toml
from .atomic import atomic_write_text

_SWAY_KEYS = ("amplitude_deg", "period_s", "phase_deg", "lever_arm_m")


def from_dict(data, where="base") -> sway_mod.Sway:
    """Sway of the TOML layout (module docstring); every key and value is checked."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a table, got {data!r}")
    validate.known_keys(where, data, ("sway",))
    s = data.get("sway")
    if not isinstance(s, dict):
        raise ValueError(f"{where}: sway: expected a [sway] table, got {s!r}")
    validate.known_keys(f"{where}: [sway]", s, _SWAY_KEYS)
    for k in ("amplitude_deg", "period_s"):
        if k not in s:
            raise ValueError(f"{where}: sway.{k}: missing")
    return sway_mod.make_sway(
        s["amplitude_deg"], s["period_s"], s.get("phase_deg", 0.0), s.get("lever_arm_m", 0.0), where=f"{where}: sway"
    )


def loads(text: str, where="base") -> sway_mod.Sway:
    """Sway of base TOML ``text``; errors name ``where``."""
    return from_dict(toml.parse(text, where), where)


def load(path) -> sway_mod.Sway:
    """Sway of the base TOML file ``path``."""
    return loads(*toml.read(path, "base"))


def dumps(sway: sway_mod.Sway) -> str:
    """TOML text of ``sway`` in edge units, each key commented with its unit."""
    note = {
        "amplitude_deg": "deg: pitch, roll, yaw",
        "period_s": "s",
        "phase_deg": "deg",
        "lever_arm_m": "m, body frame x right, y forward, z up",
    }
    lines = ["[sway]"] + [
        f"{k} = [{', '.join(repr(float(x)) for x in v)}]  # {note[k]}" for k, v in sway_mod.to_dict(sway).items()
    ]
    return "\n".join(lines) + "\n"


def save(sway: sway_mod.Sway, path) -> None:
    """Write ``sway`` as a base TOML file atomically."""
    atomic_write_text(path, dumps(sway))


def resolve(base) -> sway_mod.Sway | None:
    """None (a still base), a :class:`~aligncore.physics.sway.Sway`, or a path to a base TOML file."""
    if base is None or isinstance(base, sway_mod.Sway):
        return base
    if isinstance(base, str) or hasattr(base, "__fspath__"):
        return load(base)
    raise ValueError(f"base: expected a base TOML path or a Sway, got {base!r}")
