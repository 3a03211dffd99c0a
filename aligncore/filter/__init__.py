"""The alignment filter: state layout, error model, Kalman algebra, INS with feedback, runs.

This package exports what a user of the filter needs (``from aligncore import filter as kf``;
``kf.RunConfig``, ``kf.align``, ``kf.align_recorded``): the configuration, one simulated run, the
nominal covariance, the coarse stage, the alignment of a recorded log and the verdict on it. Everything
else lives in its module, which stays importable (``kf.kalman.velocity_joseph``,
``from aligncore.filter import kalman``); the modules, in the order the data flows:

* :mod:`.config`: what a run is (FilterConfig, FilterTuning, RunConfig, AlignSetup; the option
  sets ``SPECIFIC_FORCE_MODELS``, ``COVARIANCE_MODES``, ``MODEL_RATES``; ``steps``, ``check_start``).
* :mod:`.states`: the state vector's blocks, names, units and scales (``layout``, ``block``,
  ``state_scale``, ``initial_covariance``, ``measurement_matrix``, ``STATE_UNITS``).
* :mod:`.kalman`: predict, gain, update, health of P, and the scan's fused forms (``velocity_joseph``,
  ``velocity_gain``, ``accumulate_rows``, ``cholesky_unrolled``, ``ldl_pivots``).
* :mod:`.model`: the continuous INS error model F, Q (``continuous_model``, ``sample_model``) and its
  exact form for the open loop (``error_rates``).
* :mod:`.ins`: compensation, feedback and one INS + filter step (``Ins``, ``ins_filter_step``).
* :mod:`.riccati`: the nominal Riccati pass shared by all runs (``riccati_step``, ``step_intervals``).
* :mod:`.runs`: one simulated alignment, truth against filter (``Consistency``, ``coarse_window``).
* :mod:`.coarse`: coarse alignment (inertial frame, TRIAD) with its error model (``COARSE_METHODS``,
  ``noise_limit_rad``, ``term_covariances``, ``Sensitivity``, ``CoarseStart``).
* :mod:`.recorded`: alignment of recorded increments and logs (``START_TOLERANCE_DEG``, ``euler_sigma``).
* :mod:`.still_base`: whether a log was recorded on a still base (local gravity, the earth rate), before it is
  aligned (``still_base_check``, ``StillBase``).
* :mod:`.auto_tuning`: velocity noise estimated from a log's innovations (``AUTO_TUNING_SETTLE_S``,
  ``estimate_velocity_noise``).
* :mod:`.innovations`: whether the filter can stand behind a log's result, and why not (``nis_band``).

Example:
    >>> from aligncore import filter as kf
    >>> kf.n_states(kf.THIRTEEN_STATE), kf.state_names(kf.TWELVE_STATE)[:3]
    (13, ['phi_E', 'phi_N', 'phi_U'])
    >>> kf.kalman.velocity_joseph is not None and "velocity_joseph" not in kf.__all__
    True
"""

from . import auto_tuning as auto_tuning
from . import coarse as coarse
from . import config as config
from . import innovations as innovations
from . import ins as ins
from . import kalman as kalman
from . import model as model
from . import recorded as recorded
from . import riccati as riccati
from . import runs as runs
from . import states as states
from . import still_base as still_base
from .auto_tuning import AutoTuning as AutoTuning
from .auto_tuning import align_recorded_auto as align_recorded_auto
from .coarse import DEFAULT_COARSE_WINDOW_S as DEFAULT_COARSE_WINDOW_S
from .coarse import CoarseAlignment as CoarseAlignment
from .coarse import coarse_align as coarse_align
from .config import DEFAULT_INITIAL_VELOCITY_SIGMA_MPS as DEFAULT_INITIAL_VELOCITY_SIGMA_MPS
from .config import DEFAULT_VELOCITY_NOISE_MPS as DEFAULT_VELOCITY_NOISE_MPS
from .config import PAPER_INITIAL_ATTITUDE_ERROR_DEG as PAPER_INITIAL_ATTITUDE_ERROR_DEG
from .config import THIRTEEN_STATE as THIRTEEN_STATE
from .config import TWELVE_STATE as TWELVE_STATE
from .config import AlignSetup as AlignSetup
from .config import FilterConfig as FilterConfig
from .config import FilterTuning as FilterTuning
from .config import RunConfig as RunConfig
from .config import make_setup as make_setup
from .config import make_tuning as make_tuning
from .innovations import Verdict as Verdict
from .innovations import assess as assess
from .kalman import FilterFailure as FilterFailure
from .kalman import Health as Health
from .recorded import LogResult as LogResult
from .recorded import align_increments as align_increments
from .recorded import align_recorded as align_recorded
from .riccati import Covariance as Covariance
from .riccati import nominal_covariance as nominal_covariance
from .runs import Record as Record
from .runs import Result as Result
from .runs import align as align
from .runs import coarse_start as coarse_start
from .runs import measurements as measurements
from .runs import run as run
from .states import n_states as n_states
from .states import state_names as state_names

__all__ = [
    # what a run is: the filter, its tuning, the run's settings and arrays
    "FilterConfig",
    "TWELVE_STATE",
    "THIRTEEN_STATE",
    "FilterTuning",
    "make_tuning",
    "PAPER_INITIAL_ATTITUDE_ERROR_DEG",
    "DEFAULT_INITIAL_VELOCITY_SIGMA_MPS",
    "DEFAULT_VELOCITY_NOISE_MPS",
    "RunConfig",
    "AlignSetup",
    "make_setup",
    # the state vector
    "n_states",
    "state_names",
    # one simulated run and the nominal covariance it shares
    "align",
    "run",
    "measurements",
    "coarse_start",
    "Result",
    "Record",
    "Health",
    "FilterFailure",
    "nominal_covariance",
    "Covariance",
    # coarse alignment
    "coarse_align",
    "CoarseAlignment",
    "DEFAULT_COARSE_WINDOW_S",
    # recorded increments and logs
    "align_recorded",
    "align_increments",
    "LogResult",
    "align_recorded_auto",
    "AutoTuning",
    "assess",
    "Verdict",
]
