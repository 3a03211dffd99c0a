"""Gradient-based design of alignment schemes on top of aligncore (aligncore never imports it).

The public API, re-exported here (``import optimize``; ``optimize.optimize_scheme(...)``):

* :func:`optimize_scheme` designs a scheme and returns a :class:`Design` (``.save(out_dir)``).
* :class:`Template` and :class:`Params`: a scheme family and its unconstrained variables
  (:mod:`optimize.parametrize`).
* :class:`Problem`: what an objective needs besides the variables (:mod:`optimize.objectives`).
* :class:`Iterate`, :class:`Optimum`, :func:`minimize` and :class:`DesignError`: the optimiser
  and its failure policy (:mod:`optimize.minimizer`).
* :class:`Turntable` and :class:`Optimiser`: the turntable's limits and the optimiser's settings
  that every design entry point takes (``turntable=``, ``optimiser=``; :mod:`optimize.options`).
* :func:`sweep_time` and :func:`shortest_time`: a design per alignment time beside the presets
  (a :class:`Front`), and the shortest alignment for a target sigma (a :class:`Target`)
  (:mod:`optimize.sweep`, :mod:`optimize.target`, :mod:`optimize.check`).

Example:
    >>> import optimize
    >>> optimize.Template(axes=("z", "z")).positions
    3
"""

from .check import paired_comparison as paired_comparison
from .design import FILES as FILES
from .design import PRESETS as PRESETS
from .design import Design as Design
from .design import StartResult as StartResult
from .design import drawn_starts as drawn_starts
from .design import optimize_scheme as optimize_scheme
from .minimizer import CONVERGED as CONVERGED
from .minimizer import INTERRUPTED as INTERRUPTED
from .minimizer import ITERATIONS_EXHAUSTED as ITERATIONS_EXHAUSTED
from .minimizer import DesignError as DesignError
from .minimizer import Iterate as Iterate
from .minimizer import Optimum as Optimum
from .minimizer import minimize as minimize
from .minimizer import minimize_starts as minimize_starts
from .minimizer import non_finite_at as non_finite_at
from .objectives import SOURCES as SOURCES
from .objectives import Problem as Problem
from .objectives import anytime as anytime
from .objectives import anytime_of_sigma as anytime_of_sigma
from .objectives import filter_sigma as filter_sigma
from .objectives import final as final
from .objectives import final_of_sigma as final_of_sigma
from .objectives import per_run_sigma as per_run_sigma
from .objectives import records as records
from .objectives import robust_of_sigma as robust_of_sigma
from .objectives import sigma_objective as sigma_objective
from .objectives import stack_setups as stack_setups
from .options import SWEEP_OPTIMISER as SWEEP_OPTIMISER
from .options import Optimiser as Optimiser
from .options import Turntable as Turntable
from .parametrize import Params as Params
from .parametrize import Template as Template
from .parametrize import angles as angles
from .parametrize import check_template as check_template
from .parametrize import dwells as dwells
from .parametrize import from_scheme as from_scheme
from .parametrize import rotation_durations as rotation_durations
from .parametrize import to_scheme as to_scheme
from .sweep import Front as Front
from .sweep import FrontPoint as FrontPoint
from .sweep import parse_times as parse_times
from .sweep import sweep_time as sweep_time
from .target import Target as Target
from .target import shortest_time as shortest_time

__all__ = [
    "CONVERGED",
    "FILES",
    "Front",
    "FrontPoint",
    "Target",
    "parse_times",
    "shortest_time",
    "sweep_time",
    "paired_comparison",
    "INTERRUPTED",
    "ITERATIONS_EXHAUSTED",
    "PRESETS",
    "Design",
    "DesignError",
    "Iterate",
    "Optimum",
    "Params",
    "Problem",
    "Template",
    "angles",
    "anytime",
    "anytime_of_sigma",
    "dwells",
    "filter_sigma",
    "records",
    "SOURCES",
    "final",
    "from_scheme",
    "rotation_durations",
    "to_scheme",
    "check_template",
    "final_of_sigma",
    "per_run_sigma",
    "minimize",
    "minimize_starts",
    "StartResult",
    "drawn_starts",
    "non_finite_at",
    "optimize_scheme",
    "sigma_objective",
    "robust_of_sigma",
    "stack_setups",
    "Turntable",
    "Optimiser",
    "SWEEP_OPTIMISER",
]
