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
    "compare", "Study", "StudyProgress", "align_log", "AlignedLog", "covariance_analysis", "Analysis",
    "merge_studies", "free_inertial", "noise_limit_arcsec",
    # building blocks
    "Scheme", "Dwell", "Rotate", "load_scheme", "ImuSpec", "make_spec", "load_imu", "Site", "site",
    "FilterConfig", "FilterTuning", "make_tuning", "RunConfig", "AlignSetup", "make_setup", "align",
    "nominal_covariance", "simulate", "Execution", "ImuLog", "read_imu_csv", "write_imu_csv",
    # subpackages and the rest
    "physics", "filter", "studies", "io", "units", "enable_x64",
]
