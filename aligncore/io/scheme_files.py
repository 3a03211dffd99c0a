"""Scheme TOML files: read, write, and resolve a preset name or a file path to a Scheme."""

from pathlib import Path

from .. import units
from .._base import validate
from ..physics.scheme import (
    MAX_TURN_RAD,
    PRESET_DOCS,
    Dwell,
    Rotate,
    Scheme,
    preset,
    total_time_s,
)
from . import toml
from .atomic import atomic_write_text

_DWELL_KEYS = ("kind", "duration")


_ROTATE_KEYS = ("kind", "axis", "angle_deg", "duration", "ramp")


def from_dict(data, where="scheme", default_name="scheme") -> Scheme:
    """Scheme from the TOML layout (docs/guide.md, "Scheme and IMU files"); every key and value is checked.

    Without a ``name`` key the scheme is called ``default_name`` (a file's stem, see :func:`load`).
    """
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a table, got {data!r}")
    validate.known_keys(where, data, ("name", "segments"))
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{where}.name: expected a non-empty string, got {name!r}")
    segs = data.get("segments")
    if not isinstance(segs, list) or not segs:
        raise ValueError(f"{where}.segments: expected a non-empty array of tables, got {segs!r}")
    out = []
    for i, s in enumerate(segs):
        f = f"segments[{i}]"
        if not isinstance(s, dict):
            raise ValueError(f"{f}: expected a table, got {s!r}")
        kind = s.get("kind")
        validate.one_of(f"{f}.kind", kind, ("dwell", "rotate"))
        if kind == "dwell":
            validate.known_keys(f, s, _DWELL_KEYS)
            if "duration" not in s:
                raise ValueError(f"{f}.duration: missing")
            out.append(_segment(f, Dwell, s["duration"]))
        else:
            validate.known_keys(f, s, _ROTATE_KEYS)
            for k in ("axis", "angle_deg", "duration"):
                if k not in s:
                    raise ValueError(f"{f}.{k}: missing")
            max_deg = units.rad_to_deg(MAX_TURN_RAD)
            ang = validate.number(f"{f}.angle_deg", s["angle_deg"], lo=-max_deg, hi=max_deg)
            out.append(_segment(f, Rotate, s["axis"], units.deg_to_rad(ang), s["duration"], s.get("ramp")))
    return Scheme(name, out)


_TOML_KEY = {"duration_s": "duration", "angle_rad": "angle_deg", "ramp_s": "ramp"}


def _segment(field, kind, *args):
    """``kind(*args)``, its ValueError naming the TOML key of ``field`` (``segments[i].duration``)."""
    try:
        return kind(*args)
    except ValueError as e:
        key, _, why = str(e).partition(": ")
        raise ValueError(f"{field}.{_TOML_KEY.get(key, key)}: {why}") from None


def to_dict(scheme: Scheme) -> dict:
    """The TOML layout of ``scheme`` (durations in s, angles in deg)."""
    segs = []
    for s in scheme.segments:
        if isinstance(s, Dwell):
            segs.append({"kind": "dwell", "duration": s.duration_s})
        else:
            segs.append(
                {
                    "kind": "rotate",
                    "axis": s.axis,
                    "angle_deg": units.rad_to_deg(s.angle_rad),
                    "duration": s.duration_s,
                    "ramp": s.ramp_s,
                }
            )
    return {"name": scheme.name, "segments": segs}


def loads(text: str, where="scheme", default_name="scheme") -> Scheme:
    """Scheme of scheme TOML ``text``; errors name ``where``."""
    return from_dict(toml.parse(text, where), where, default_name)


def load(path) -> Scheme:
    """Scheme of the scheme TOML file ``path``; without a ``name`` key it is called by the file's stem."""
    return loads(*toml.read(path, "scheme"), default_name=Path(path).stem)


def dumps(scheme: Scheme) -> str:
    """TOML text of ``scheme``, each value commented with its unit (s, deg)."""
    d = to_dict(scheme)
    lines = [f"name = {_toml_str(d['name'])}"]
    units_note = {"duration": "  # s", "ramp": "  # s", "angle_deg": "  # deg"}
    for seg in d["segments"]:
        lines += ["", "[[segments]]"]
        for k, v in seg.items():
            val = _toml_str(v) if isinstance(v, str) else repr(float(v))
            lines.append(f"{k} = {val}{units_note.get(k, '')}")
    return "\n".join(lines) + "\n"


def save(scheme: Scheme, path) -> None:
    """Write ``scheme`` as TOML atomically (never leaves a half-written file)."""
    atomic_write_text(path, dumps(scheme))


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def resolve(spec: str, total_s: float | None = None) -> Scheme:
    """A preset name or a path to a scheme TOML file.

    With ``total_s`` (s) a preset is scaled to it and a file must sum to it (ValueError
    otherwise).
    """
    if total_s is not None:
        total_s = validate.positive("alignment_time_s", total_s)  # NaN would pass a file's comparison unseen
    if spec in PRESET_DOCS:
        return preset(spec) if total_s is None else preset(spec, total_s)
    if spec.endswith(".toml") or Path(spec).exists():
        s = load(spec)
        if total_s is not None and abs(total_time_s(s) - total_s) > 1e-9 * total_s:
            raise ValueError(f"alignment_time_s: scheme {spec!r} lasts {total_time_s(s):g} s, not the requested {total_s:g} s")
        return s
    raise ValueError(f"scheme: {spec!r} is neither a preset ({', '.join(PRESET_DOCS)}) nor a TOML file")
