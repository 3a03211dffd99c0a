"""aligncore: a JAX simulator for the initial alignment of rotating inertial navigation systems.

The public API is what this module exports (``__all__``, documented in the README's "Python
API" section). A study takes a few lines::

    import aligncore as ac
    ac.enable_x64()
    study = ac.compare(["two-position", "three-position"], imu="paper", runs=500, time_s=600.0)
    print(study.table())
    study.save("out/compare")

The subpackages follow the data: :mod:`aligncore.physics` (scheme -> IMU signal -> sensor
errors -> strapdown), :mod:`aligncore.filter` (the alignment filter and one run),
:mod:`aligncore.studies` (Monte Carlo, statistics, covariance analysis, what a user runs),
:mod:`aligncore.io` (files) and :mod:`aligncore.cli` (the command line on top).

Nothing here switches JAX to float64: entry points (CLI, tests, notebooks) call
:func:`enable_x64` explicitly.
"""

import importlib
from importlib import metadata as _metadata
from typing import TYPE_CHECKING

try:
    #: The installed distribution's version (``pyproject.toml``'s ``version``).
    __version__ = _metadata.version("aligncore")
except _metadata.PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

if TYPE_CHECKING:  # what pyright, mypy and IDEs read: the lazy exports below, as eager imports (tests/test_typing.py)
    from . import filter as filter
    from . import io as io
    from . import physics as physics
    from . import studies as studies
    from . import units as units
    from .filter import AlignSetup as AlignSetup
    from .filter import FilterConfig as FilterConfig
    from .filter import FilterTuning as FilterTuning
    from .filter import RunConfig as RunConfig
    from .filter import align as align
    from .filter import make_setup as make_setup
    from .filter import make_tuning as make_tuning
    from .filter import nominal_covariance as nominal_covariance
    from .io.imu_files import resolve as load_imu
    from .io.log_writers import write_imu_csv as write_imu_csv
    from .io.logs import ImuLog as ImuLog
    from .io.logs import read_imu_csv as read_imu_csv
    from .io.scheme_files import resolve as load_scheme
    from .physics.earth import Site as Site
    from .physics.earth import site as site
    from .physics.scheme import Dwell as Dwell
    from .physics.scheme import Rotate as Rotate
    from .physics.scheme import Scheme as Scheme
    from .physics.sensor_errors import ImuSpec as ImuSpec
    from .physics.sensor_errors import make_spec as make_spec
    from .studies.characterize import Characterization as Characterization
    from .studies.characterize import characterize as characterize
    from .studies.closed_forms import noise_limit_arcsec as noise_limit_arcsec
    from .studies.compare import Study as Study
    from .studies.compare import StudyProgress as StudyProgress
    from .studies.compare import compare as compare
    from .studies.covariance_analysis import Analysis as Analysis
    from .studies.covariance_analysis import covariance_analysis as covariance_analysis
    from .studies.free_inertial import free_inertial as free_inertial
    from .studies.log_alignment import AlignedLog as AlignedLog
    from .studies.log_alignment import align_log as align_log
    from .studies.merge import merge_studies as merge_studies
    from .studies.montecarlo import Execution as Execution
    from .studies.montecarlo import simulate as simulate

#: Public name -> (module, attribute). All are imported at the first use of any (as an eager import
#: would), so that ``import aligncore`` alone (and the command line, which takes over Ctrl-C
#: first) starts without loading JAX.
_EXPORTS = {
    "AlignSetup": ("filter", "AlignSetup"),
    "FilterConfig": ("filter", "FilterConfig"),
    "FilterTuning": ("filter", "FilterTuning"),
    "RunConfig": ("filter", "RunConfig"),
    "align": ("filter", "align"),
    "make_setup": ("filter", "make_setup"),
    "make_tuning": ("filter", "make_tuning"),
    "nominal_covariance": ("filter", "nominal_covariance"),
    "load_imu": ("io.imu_files", "resolve"),
    "write_imu_csv": ("io.log_writers", "write_imu_csv"),
    "ImuLog": ("io.logs", "ImuLog"),
    "read_imu_csv": ("io.logs", "read_imu_csv"),
    "load_scheme": ("io.scheme_files", "resolve"),
    "Site": ("physics.earth", "Site"),
    "site": ("physics.earth", "site"),
    "Dwell": ("physics.scheme", "Dwell"),
    "Rotate": ("physics.scheme", "Rotate"),
    "Scheme": ("physics.scheme", "Scheme"),
    "ImuSpec": ("physics.sensor_errors", "ImuSpec"),
    "make_spec": ("physics.sensor_errors", "make_spec"),
    "noise_limit_arcsec": ("studies.closed_forms", "noise_limit_arcsec"),
    "Study": ("studies.compare", "Study"),
    "StudyProgress": ("studies.compare", "StudyProgress"),
    "compare": ("studies.compare", "compare"),
    "Characterization": ("studies.characterize", "Characterization"),
    "characterize": ("studies.characterize", "characterize"),
    "Analysis": ("studies.covariance_analysis", "Analysis"),
    "covariance_analysis": ("studies.covariance_analysis", "covariance_analysis"),
    "free_inertial": ("studies.free_inertial", "free_inertial"),
    "AlignedLog": ("studies.log_alignment", "AlignedLog"),
    "align_log": ("studies.log_alignment", "align_log"),
    "merge_studies": ("studies.merge", "merge_studies"),
    "Execution": ("studies.montecarlo", "Execution"),
    "simulate": ("studies.montecarlo", "simulate"),
}
_SUBPACKAGES = (
    "filter",
    "io",
    "physics",
    "studies",
    "units",
)


def enable_x64() -> None:
    """Switch JAX to float64, the precision navigation-grade numbers need.

    Example:
        >>> import aligncore as ac
        >>> ac.enable_x64()
        >>> import jax.numpy as jnp
        >>> jnp.zeros(1).dtype
        dtype('float64')
    """
    import jax

    jax.config.update("jax_enable_x64", True)


__all__ = [
    # studies: what a user runs
    "compare",
    "Study",
    "StudyProgress",
    "align_log",
    "AlignedLog",
    "covariance_analysis",
    "Analysis",
    "merge_studies",
    "free_inertial",
    "noise_limit_arcsec",
    "characterize",
    "Characterization",
    # building blocks
    "Scheme",
    "Dwell",
    "Rotate",
    "load_scheme",
    "ImuSpec",
    "make_spec",
    "load_imu",
    "Site",
    "site",
    "FilterConfig",
    "FilterTuning",
    "make_tuning",
    "RunConfig",
    "AlignSetup",
    "make_setup",
    "align",
    "nominal_covariance",
    "simulate",
    "Execution",
    "ImuLog",
    "read_imu_csv",
    "write_imu_csv",
    # subpackages and the rest
    "physics",
    "filter",
    "studies",
    "io",
    "units",
    "enable_x64",
]


def _load():
    """Import every exported name (and with them the modules a user reaches as attributes)."""
    g = globals()
    for name, (module, attr) in _EXPORTS.items():
        g.setdefault(name, getattr(importlib.import_module(f".{module}", __name__), attr))
    for name in _SUBPACKAGES:
        g[name] = importlib.import_module(f".{name}", __name__)


def _load_subpackage(name):
    """Subpackage ``name`` with the modules of its exports (what a user reaches as its attributes), nothing else.

    Not every export: ``from .. import filter`` inside a half-imported ``studies.statistics``
    would otherwise import ``studies.compare`` and with it the half-imported module.
    """
    for module, _ in _EXPORTS.values():
        if module == name or module.startswith(name + "."):
            importlib.import_module(f".{module}", __name__)
    globals()[name] = importlib.import_module(f".{name}", __name__)
    return globals()[name]


def __getattr__(name):
    if name in _SUBPACKAGES:
        return _load_subpackage(name)
    if name in _EXPORTS:
        _load()
        return globals()[name]
    raise AttributeError(f"module 'aligncore' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
