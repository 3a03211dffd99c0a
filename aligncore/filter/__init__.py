"""The alignment filter: state layout, error model, Kalman algebra, INS with feedback, runs.

Every public name of the modules below is re-exported here (``from aligncore import filter as kf``;
``kf.RunConfig``, ``kf.run``, ``kf.align_recorded``); the modules, in the order the data flows:

* :mod:`.config`: what a run is (FilterConfig, FilterTuning, RunConfig, AlignSetup).
* :mod:`.states`: the state vector's blocks, names, units and scales.
* :mod:`.kalman`: predict, gain, update, health of P.
* :mod:`.model`: the continuous INS error model F, Q (and its exact form for the open loop).
* :mod:`.ins`: compensation, feedback and one INS + filter step.
* :mod:`.riccati`: the nominal Riccati pass shared by all runs.
* :mod:`.runs`: one simulated alignment, truth against filter.
* :mod:`.coarse`: coarse alignment (inertial frame, TRIAD) with its error model.
* :mod:`.recorded`: alignment of recorded increments and logs.
* :mod:`.still_base`: whether a log was recorded on a still base (local gravity, the earth rate), before it is aligned.
* :mod:`.auto_tuning`: velocity noise estimated from a log's innovations.
* :mod:`.innovations`: whether the filter can stand behind a log's result, and why not.
"""

from .auto_tuning import AUTO_TUNING_FLOOR_MPS as AUTO_TUNING_FLOOR_MPS
from .auto_tuning import AUTO_TUNING_SETTLE_S as AUTO_TUNING_SETTLE_S
from .auto_tuning import AutoTuning as AutoTuning
from .auto_tuning import align_recorded_auto as align_recorded_auto
from .auto_tuning import estimate_velocity_noise as estimate_velocity_noise
from .auto_tuning import mean_nis_after as mean_nis_after
from .coarse import COARSE_METHODS as COARSE_METHODS
from .coarse import DEFAULT_COARSE_WINDOW_S as DEFAULT_COARSE_WINDOW_S
from .coarse import CoarseAlignment as CoarseAlignment
from .coarse import CoarseStart as CoarseStart
from .coarse import Sensitivity as Sensitivity
from .coarse import coarse_align as coarse_align
from .coarse import coarse_c_n_p as coarse_c_n_p
from .coarse import noise_limit_rad as coarse_noise_limit_rad
from .coarse import term_covariances as coarse_term_covariances
from .coarse import window_samples as window_samples
from .config import COVARIANCE_MODES as COVARIANCE_MODES
from .config import DEFAULT_INITIAL_VELOCITY_SIGMA_MPS as DEFAULT_INITIAL_VELOCITY_SIGMA_MPS
from .config import DEFAULT_VELOCITY_NOISE_MPS as DEFAULT_VELOCITY_NOISE_MPS
from .config import MODEL_RATES as MODEL_RATES
from .config import OPEN_LOOP_NOMINAL_MAX_START_DEG as OPEN_LOOP_NOMINAL_MAX_START_DEG
from .config import PAPER_INITIAL_ATTITUDE_ERROR_DEG as PAPER_INITIAL_ATTITUDE_ERROR_DEG
from .config import SPECIFIC_FORCE_MODELS as SPECIFIC_FORCE_MODELS
from .config import THIRTEEN_STATE as THIRTEEN_STATE
from .config import TWELVE_STATE as TWELVE_STATE
from .config import AlignSetup as AlignSetup
from .config import FilterConfig as FilterConfig
from .config import FilterTuning as FilterTuning
from .config import RunConfig as RunConfig
from .config import Steps as Steps
from .config import check_start as check_start
from .config import coarse_records as coarse_records
from .config import make_setup as make_setup
from .config import make_tuning as make_tuning
from .config import steps as steps
from .innovations import Verdict as Verdict
from .innovations import assess as assess
from .innovations import nis_band as nis_band
from .ins import Ins as Ins
from .ins import estimate_si as estimate_si
from .ins import estimated_c_n_p as estimated_c_n_p
from .ins import fed_back_mask as fed_back_mask
from .ins import ins_filter_step as ins_filter_step
from .ins import sigma_si as sigma_si
from .kalman import FilterFailure as FilterFailure
from .kalman import Health as Health
from .kalman import RowStep as RowStep
from .kalman import StepModel as StepModel
from .kalman import accumulate as accumulate
from .kalman import accumulate_rows as accumulate_rows
from .kalman import back_substitute as back_substitute
from .kalman import check_records as check_records
from .kalman import cholesky_solve as cholesky_solve
from .kalman import cholesky_unrolled as cholesky_unrolled
from .kalman import empty_row_step as empty_row_step
from .kalman import empty_step as empty_step
from .kalman import forward_substitute as forward_substitute
from .kalman import gain as gain
from .kalman import gain_fused as gain_fused
from .kalman import health as health
from .kalman import innovation_covariance as innovation_covariance
from .kalman import joseph_fused as joseph_fused
from .kalman import ldl_pivots as ldl_pivots
from .kalman import normalized_error as normalized_error
from .kalman import normalized_error_fused as normalized_error_fused
from .kalman import predict as predict
from .kalman import predict_rows as predict_rows
from .kalman import raise_failure as raise_failure
from .kalman import riccati_update as riccati_update
from .kalman import symmetrize as symmetrize
from .kalman import transition as transition
from .kalman import update as update
from .kalman import update_covariance as update_covariance
from .kalman import whole_step as whole_step
from .model import Compensation as Compensation
from .model import compensate as compensate
from .model import compensation as compensation
from .model import continuous_model as continuous_model
from .model import error_rates as error_rates
from .model import sample_model as sample_model
from .model import scale_model as scale_model
from .model import specific_force_n as specific_force_n
from .recorded import MAX_START_PASSES as MAX_START_PASSES
from .recorded import START_TOLERANCE_DEG as START_TOLERANCE_DEG
from .recorded import LogResult as LogResult
from .recorded import StartPasses as StartPasses
from .recorded import align_increments as align_increments
from .recorded import align_recorded as align_recorded
from .recorded import euler_sigma as euler_sigma
from .recorded import log_step_samples as log_step_samples
from .recorded import record_rows as record_rows
from .recorded import steps_per_record as steps_per_record
from .recorded import table_c_b_p as table_c_b_p
from .riccati import Covariance as Covariance
from .riccati import NominalStep as NominalStep
from .riccati import StepIntervals as StepIntervals
from .riccati import nominal_covariance as nominal_covariance
from .riccati import nominal_sample as nominal_sample
from .riccati import riccati_step as riccati_step
from .riccati import step_intervals as step_intervals
from .runs import MEASUREMENT_STREAM as MEASUREMENT_STREAM
from .runs import START_STREAM as START_STREAM
from .runs import Consistency as Consistency
from .runs import Record as Record
from .runs import Result as Result
from .runs import RunCarry as RunCarry
from .runs import align as align
from .runs import check_result as check_result
from .runs import coarse_start as coarse_start
from .runs import coarse_window as coarse_window
from .runs import initial_errors as initial_errors
from .runs import measurements as measurements
from .runs import run as run
from .states import EDGE_UNITS as EDGE_UNITS
from .states import SENSOR_FIELDS as SENSOR_FIELDS
from .states import STATE_UNITS as STATE_UNITS
from .states import Block as Block
from .states import block as block
from .states import dynamic_rows as dynamic_rows
from .states import edge_units as edge_units
from .states import initial_covariance as initial_covariance
from .states import layout as layout
from .states import measurement_matrix as measurement_matrix
from .states import measurement_noise as measurement_noise
from .states import n_states as n_states
from .states import stack_blocks as stack_blocks
from .states import state_names as state_names
from .states import state_scale as state_scale
from .states import unestimated_terms as unestimated_terms
from .still_base import StillBase as StillBase
from .still_base import still_base_check as still_base_check

__all__ = [
    "SPECIFIC_FORCE_MODELS",
    "COVARIANCE_MODES",
    "MODEL_RATES",
    "FilterConfig",
    "TWELVE_STATE",
    "THIRTEEN_STATE",
    "FilterTuning",
    "PAPER_INITIAL_ATTITUDE_ERROR_DEG",
    "DEFAULT_VELOCITY_NOISE_MPS",
    "DEFAULT_INITIAL_VELOCITY_SIGMA_MPS",
    "make_tuning",
    "RunConfig",
    "AlignSetup",
    "Steps",
    "steps",
    "OPEN_LOOP_NOMINAL_MAX_START_DEG",
    "check_start",
    "make_setup",
    "STATE_UNITS",
    "EDGE_UNITS",
    "Block",
    "layout",
    "n_states",
    "block",
    "state_names",
    "state_scale",
    "unestimated_terms",
    "edge_units",
    "SENSOR_FIELDS",
    "stack_blocks",
    "initial_covariance",
    "measurement_noise",
    "measurement_matrix",
    "dynamic_rows",
    "StepModel",
    "accumulate",
    "empty_step",
    "symmetrize",
    "predict",
    "innovation_covariance",
    "gain",
    "update_covariance",
    "update",
    "Health",
    "health",
    "normalized_error",
    "RowStep",
    "empty_row_step",
    "accumulate_rows",
    "whole_step",
    "predict_rows",
    "cholesky_unrolled",
    "forward_substitute",
    "cholesky_solve",
    "back_substitute",
    "gain_fused",
    "joseph_fused",
    "ldl_pivots",
    "normalized_error_fused",
    "transition",
    "riccati_update",
    "FilterFailure",
    "check_records",
    "raise_failure",
    "specific_force_n",
    "continuous_model",
    "scale_model",
    "error_rates",
    "sample_model",
    "Compensation",
    "compensation",
    "compensate",
    "Ins",
    "fed_back_mask",
    "estimated_c_n_p",
    "estimate_si",
    "sigma_si",
    "ins_filter_step",
    "Covariance",
    "NominalStep",
    "nominal_sample",
    "riccati_step",
    "step_intervals",
    "StepIntervals",
    "nominal_covariance",
    "Consistency",
    "Record",
    "Result",
    "RunCarry",
    "START_STREAM",
    "MEASUREMENT_STREAM",
    "initial_errors",
    "run",
    "check_result",
    "measurements",
    "align",
    "DEFAULT_COARSE_WINDOW_S",
    "COARSE_METHODS",
    "CoarseAlignment",
    "CoarseStart",
    "coarse_start",
    "coarse_window",
    "coarse_records",
    "Sensitivity",
    "coarse_align",
    "coarse_c_n_p",
    "coarse_noise_limit_rad",
    "coarse_term_covariances",
    "window_samples",
    "LogResult",
    "StartPasses",
    "START_TOLERANCE_DEG",
    "MAX_START_PASSES",
    "euler_sigma",
    "align_increments",
    "table_c_b_p",
    "log_step_samples",
    "steps_per_record",
    "record_rows",
    "align_recorded",
    "StillBase",
    "still_base_check",
    "AUTO_TUNING_SETTLE_S",
    "AUTO_TUNING_FLOOR_MPS",
    "mean_nis_after",
    "estimate_velocity_noise",
    "AutoTuning",
    "align_recorded_auto",
    "Verdict",
    "assess",
    "nis_band",
]
