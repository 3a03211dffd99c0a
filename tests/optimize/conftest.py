"""Shared fixtures of the optimize tests (float64 and two CPU devices: the top conftest.py)."""

import pytest

from aligncore import filter as kf
from aligncore.physics import scheme
from aligncore.physics import sensor_errors as se
from optimize import objectives
from optimize import parametrize as pz
from optimize.options import Optimiser

#: The options of the one design the cheap tests share (with start "three-position"): short,
#: adam (its second step compiles nothing new), and the anytime objective with a smooth maximum
#: and a level weight, the objective whose preset scores once differed from the design's.
DESIGN_OPTIONS = dict(
    total_time_s=120.0,
    optimiser=Optimiser("adam", learning_rate=0.1, iterations=2),
    objective="anytime",
    t_min_s=60.0,
    anytime_mode="max",
    level_weight=1e4,
)
#: The same design as ``aligncore optimize`` options.
DESIGN_ARGV = [
    "--from",
    "three-position",
    "--total-time",
    "120",
    "--iterations",
    "2",
    "--method",
    "adam",
    "--learning-rate",
    "0.1",
    "--objective",
    "anytime",
    "--t-min",
    "60",
    "--anytime-mode",
    "max",
    "--level-weight",
    "1e4",
]


@pytest.fixture(scope="module")
def short_problem():
    """(template, Problem) of three positions turning about z in 120 s, the paper's IMU."""
    t = pz.check_template(pz.Template(axes=("z", "z"), total_s=120.0))
    setup = kf.make_setup(scheme.preset("three-position", 120.0), se.preset("paper"))
    return t, objectives.Problem(t, setup, kf.RunConfig(time_s=120.0))


@pytest.fixture(scope="session")
def design_options():
    """A copy of DESIGN_OPTIONS (keywords of :func:`optimize.optimize_scheme`)."""
    return dict(DESIGN_OPTIONS)


@pytest.fixture(scope="session")
def design_argv():
    """A copy of DESIGN_ARGV (the same design as ``aligncore optimize`` options)."""
    return list(DESIGN_ARGV)


@pytest.fixture(scope="session")
def designed():
    """One :func:`optimize.optimize_scheme` run from the three-position preset (DESIGN_OPTIONS)."""
    from optimize import optimize_scheme

    return optimize_scheme("three-position", **DESIGN_OPTIONS)
