"""IMU spec TOML files (edge units, the keys of ``SPEC_KEYS``): read, write, and resolve a preset or a path."""

from pathlib import Path

import numpy as np

from ..physics.sensor_errors import (
    _FROM_SI,
    PRESETS,
    SPEC_KEYS,
    ImuSpec,
    make_spec,
    preset,
)
from . import toml


def spec_to_dict(spec: ImuSpec) -> dict:
    """Edge-unit dict (the TOML layout) of a spec."""
    out = {}
    for key, (field, n, _) in SPEC_KEYS.items():
        vals = [float(_FROM_SI[key](v)) for v in np.asarray(getattr(spec, field))]
        out[key] = vals[0] if all(v == vals[0] for v in vals) else vals
    out["fixed"] = bool(spec.fixed)
    return out


def loads(text: str, where="imu") -> ImuSpec:
    """ImuSpec of IMU TOML ``text`` (``name`` is ignored); errors name ``where``."""
    data = dict(toml.parse(text, where))
    fixed = data.pop("fixed", False)
    data.pop("name", None)
    return make_spec(where=where, fixed=fixed, **data)


def load(path) -> ImuSpec:
    """ImuSpec of the IMU TOML file ``path``."""
    return loads(*toml.read(path, "imu"))


def dumps(spec: ImuSpec) -> str:
    """TOML text of ``spec`` in edge units (a scalar where all axes agree)."""
    lines = []
    for k, v in spec_to_dict(spec).items():
        if isinstance(v, bool):
            lines.append(f"{k} = {'true' if v else 'false'}")
        elif isinstance(v, list):
            lines.append(f"{k} = [{', '.join(repr(x) for x in v)}]")
        else:
            lines.append(f"{k} = {v!r}")
    return "\n".join(lines) + "\n"


def resolve(spec: str) -> ImuSpec:
    """A preset name or a path to an IMU TOML file."""
    if spec in PRESETS:
        return preset(spec)
    if spec.endswith(".toml") or Path(spec).exists():
        return load(spec)
    raise ValueError(f"imu: {spec!r} is neither a preset ({', '.join(PRESETS)}) nor a TOML file")
