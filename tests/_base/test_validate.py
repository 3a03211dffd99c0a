"""aligncore._base.validate: the checks every constructor and entry point shares."""

import pytest

from aligncore import filter as kf
from aligncore.physics import scheme
from aligncore.studies.montecarlo import Execution
from optimize.options import Optimiser, Turntable


@pytest.mark.parametrize(
    "obj, change, message",
    [
        (kf.FilterConfig(covariance="computed"), {"model_rate": "substep"}, "filter.model_rate: must be one of sample, step"),
        (kf.THIRTEEN_STATE, {"update_hz": 0.0}, "filter.update_hz"),
        (kf.RunConfig(), {"record_hz": -1.0}, "record_hz: must be > 0"),
        (Execution(), {"n_devices": 0}, "n_devices: must be a whole number >= 1, got 0"),
        (scheme.Dwell(5.0), {"duration_s": -1.0}, "duration_s: must be > 0, got -1"),
        (scheme.Rotate("z", 3.14, 10.0), {"ramp_s": 6.0}, "ramp_s: must be <= half the duration"),
        (scheme.preset("two-position", 60.0), {"segments": ()}, "segments"),
        (Turntable(), {"min_dwell_s": 0.0}, "min_dwell_s: must be > 0"),
        (Optimiser(), {"iterations": 0}, "iterations: must be a whole number >= 1"),
    ],
)
def test_replace_validates_as_the_constructor_does(obj, change, message):
    with pytest.raises(ValueError, match=message):
        obj._replace(**change)
    with pytest.raises(ValueError, match="unexpected field names: \\['nope'\\]"):
        obj._replace(nope=1)
    field = obj._fields[0]
    assert obj._replace() == obj and type(obj._replace(**{field: getattr(obj, field)})) is type(obj)
