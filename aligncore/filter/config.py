"""What one alignment run is: the filter's structure and beliefs, the run's static settings, its arrays.

* :class:`FilterConfig` (static): which states, update rate, loop and covariance mode.
* :class:`FilterTuning` (arrays): the IMU spec the filter believes, P0 and R.
* :class:`RunConfig` (static): sample, update and record rates and the run length.
* :class:`AlignSetup` (arrays): truth motion, truth IMU spec, tuning, start error.
"""

import math
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._base import validate
from .._base.arrays import host_array
from ..physics import earth, frames, motion, sensor_errors, signals, strapdown
from ..physics import scheme as scheme_mod
from ..physics import sway as sway_mod

if TYPE_CHECKING:
    from .coarse import CoarseStart

_AXES = ("x", "y", "z")


class _FilterFields(NamedTuple):
    gyro_sf_axes: str
    gyro_misalignment: bool
    gyro_markov: bool
    accel_sf: bool
    accel_misalignment: bool
    update_hz: float
    closed_loop: bool
    covariance: str
    specific_force: str
    consider: bool
    model_rate: str


SPECIFIC_FORCE_MODELS = ("gravity", "measured")
COVARIANCE_MODES = ("nominal", "computed")
MODEL_RATES = ("sample", "step")


class FilterConfig(_FilterFields):
    """Static (hashable) structure of the filter; refused at construction when a value is not valid.

    Args:
        gyro_sf_axes: which gyro scale factors are states ("" = 12-state, "z" = the paper's
            13-state, "xyz").
        gyro_misalignment, gyro_markov, accel_sf, accel_misalignment: add those blocks.
        update_hz: covariance propagation and velocity update rate, Hz (the state
            transition is accumulated at the IMU rate in between). The default 10 Hz gives a
            final azimuth sigma within 0.13 % of 100 Hz updates (two-position, paper IMU,
            600 s: 18.164 vs 18.141 arcsec; 1 Hz: 18.258) at a tenth of the covariance work.
        closed_loop: feed attitude, velocity and sensor estimates back into the INS after
            each update (else estimate only).
        covariance: "nominal" (F from the nominal turntable attitude and ideal signals, so
            P and K are the same for every run) or "computed" (F from each run's computed
            attitude and measured increments).
        specific_force: the f^n of ``F[dv, phi] = [f^n x]``: "gravity" (default: a still
            base, f^n = -g^n of the site) or "measured" (``C_n_p f^p`` with the INS's
            attitude, for a base that accelerates). The measured form carries the INS's tilt
            error: a 0.5 deg tilt gives f^n a spurious 0.085 m/s^2 horizontal part that
            couples the azimuth error into horizontal velocity and biased the heading by
            +17" (two-position, 1 Hz updates, P0 velocity 1 mm/s). It is safe where the true
            horizontal acceleration is large against g times the tilt, or once the tilt is
            fine-levelled (a 10" tilt couples 180 times less).
        consider: also carry the Schmidt consider covariance of every error term of the IMU
            model (:func:`aligncore.filter.ins.consider_config`, 33 states): the terms this
            filter does not estimate (misalignments, the other scale factors, the Markov drift)
            get no gain, the estimate stays this filter's, and every sigma, NEES and NIS is
            then the consider covariance's, which covers them. In nominal mode the shared pass
            carries it (one 33-state Riccati pass per study); in computed mode every run does.
        model_rate: where the error model F, Q is evaluated inside a filter step of k IMU samples.
            "step" (default): once per filter step, from the step's summed increments (the mean
            rates), the attitude at the step's middle and a fourth-order series over the whole step
            (:func:`aligncore.filter.riccati.step_intervals`); the same in both covariance modes, so
            a run's own P on the nominal signals is the shared P to 2e-9 in sigma. It costs the
            attitude's variation inside the step to second order (a turn at 20 deg/s moves it 2 deg
            in a 0.1 s step: ``(w T)^2 / 24`` = 5e-5 relative in ``int C dt``) and buys k times
            fewer model products in the per-run mode. "sample": at every sample, Phi and Q
            accumulated over the k samples (second-order series per sample; k products per step),
            the reference the step model is measured against; there a run's F reads each sample's
            start attitude and the shared pass its middle, so fed the nominal signals the two
            covariance modes differ by up to 3e-3 relative in sigma while the table turns. Measured (docs/per_run_covariance.md;
            1,000 runs x 600 s, paper IMU, 10 Hz): the per-run mode runs 1.6x faster with "step"
            (0.54 of the shared mode, against 0.32), the shared mode as fast with either; the final
            attitude sigmas of the two models differ by at most 4e-5 relative (2e-6 in azimuth). On
            a swaying base from a coarse start (docs/design.md, 8 runs x 300 s) the per-run azimuth
            sigma (RMS of the runs) moved by 0.37 %: to within 0.03 % of the shared one, from 0.4 %.
            Both serve the computed covariance's open loop, whose estimate follows the exact error
            dynamics at every sample: F is relinearised once per step or at every sample.

    Example:
        >>> FilterConfig(gyro_sf_axes="xyz", gyro_markov=True).covariance
        'nominal'
    """

    __slots__ = ()

    def __new__(
        cls,
        gyro_sf_axes: str = "z",
        gyro_misalignment: bool = False,
        gyro_markov: bool = False,
        accel_sf: bool = False,
        accel_misalignment: bool = False,
        update_hz: float = 10.0,
        closed_loop: bool = True,
        covariance: str = "nominal",
        specific_force: str = "gravity",
        consider: bool = False,
        model_rate: str = "step",
    ):
        """Validate the fields (see the class docstring)."""
        axes = gyro_sf_axes
        if not isinstance(axes, str) or any(a not in _AXES for a in axes) or len(set(axes)) != len(axes):
            raise ValueError(f"filter.gyro_sf_axes: expected a subset of 'xyz', got {axes!r}")
        for name, value in (
            ("gyro_misalignment", gyro_misalignment),
            ("gyro_markov", gyro_markov),
            ("accel_sf", accel_sf),
            ("accel_misalignment", accel_misalignment),
            ("closed_loop", closed_loop),
            ("consider", consider),
        ):
            if not isinstance(value, bool):
                raise ValueError(f"filter.{name}: expected True or False, got {value!r}")
        if covariance not in COVARIANCE_MODES:
            raise ValueError(f"filter.covariance: must be one of {', '.join(COVARIANCE_MODES)}; got {covariance!r}")
        if specific_force not in SPECIFIC_FORCE_MODELS:
            raise ValueError(f"filter.specific_force: must be one of {', '.join(SPECIFIC_FORCE_MODELS)}; got {specific_force!r}")
        if model_rate not in MODEL_RATES:
            raise ValueError(f"filter.model_rate: must be one of {', '.join(MODEL_RATES)}; got {model_rate!r}")
        validate.number("filter.update_hz", update_hz, lo=0.0, lo_open=True, hi=signals.MAX_SAMPLE_RATE_HZ)
        return super().__new__(
            cls,
            axes,
            gyro_misalignment,
            gyro_markov,
            accel_sf,
            accel_misalignment,
            update_hz,
            closed_loop,
            covariance,
            specific_force,
            consider,
            model_rate,
        )

    def _replace(self, **changes) -> "FilterConfig":
        """A copy with ``changes``, validated as a new one is (:func:`aligncore._base.validate.replaced`)."""
        return validate.replaced(self, changes)


TWELVE_STATE = FilterConfig(gyro_sf_axes="")
THIRTEEN_STATE = FilterConfig()


class FilterTuning(NamedTuple):
    """Filter priors and noises (a pytree; SI); build it with :func:`make_tuning`.

    Attributes:
        spec: the IMU spec the filter believes (priors of the sensor states = its sigmas;
            process noise = its ARW, VRW and Markov terms).
        initial_attitude_sigma_rad: P0 sigma of phi (3,), rad.
        initial_velocity_sigma_mps: P0 sigma of dv (3,), m/s.
        velocity_noise_mps: sigma (3,) of each velocity measurement (one per update), m/s.
        lever_arm_m: the IMU's position (3,) from the base's rotation centre, body frame, m,
            that the zero-velocity measurement compensates (:func:`aligncore.filter.ins.lever_arm_velocity`),
            or None (default): the IMU is taken to be still, the measurement is the INS velocity.
    """

    spec: sensor_errors.ImuSpec
    initial_attitude_sigma_rad: jnp.ndarray
    initial_velocity_sigma_mps: jnp.ndarray
    velocity_noise_mps: jnp.ndarray
    lever_arm_m: jnp.ndarray | None = None


PAPER_INITIAL_ATTITUDE_ERROR_DEG = (0.5, 0.5, 1.0)
DEFAULT_VELOCITY_NOISE_MPS = 1e-4
DEFAULT_INITIAL_VELOCITY_SIGMA_MPS = 0.1


#: Largest P0 attitude sigma, deg (a small-angle error state means nothing beyond).
MAX_INITIAL_ATTITUDE_SIGMA_DEG = 180.0
#: Largest velocity sigma (P0 and measurement noise), m/s: a "still" base moving faster is not one.
MAX_VELOCITY_SIGMA_MPS = 100.0


def make_tuning(
    spec: sensor_errors.ImuSpec,
    initial_attitude_sigma_deg=PAPER_INITIAL_ATTITUDE_ERROR_DEG,
    initial_velocity_sigma_mps=DEFAULT_INITIAL_VELOCITY_SIGMA_MPS,
    velocity_noise_mps=DEFAULT_VELOCITY_NOISE_MPS,
    lever_arm_m=None,
) -> FilterTuning:
    """Validated :class:`FilterTuning`.

    Args:
        spec: the IMU spec the filter believes.
        initial_attitude_sigma_deg: P0 sigma of the attitude (3,) or scalar, deg (default the
            paper's [0.5, 0.5, 1]).
        initial_velocity_sigma_mps: P0 sigma of the velocity, m/s (default 0.1).
        velocity_noise_mps: sigma of each velocity measurement, m/s (> 0; default 1e-4).
        lever_arm_m: the IMU's position (3,) from the rotation centre of a swaying base, body
            frame (x right, y forward, z up), m, whose velocity the zero-velocity measurement
            removes; None (default): no compensation (the filter's arithmetic of before, bit
            for bit).

    Returns:
        The tuning, in the dtype of ``spec``.

    Raises:
        ValueError: a negative sigma, a velocity noise <= 0, an initial velocity sigma
            below the velocity noise, or a non-finite or too long lever arm.

    The default velocity noise fits a simulated, perfectly still base; a real base sways
    and vibrates (0.01 m/s at 1 Hz is the common convention; see ``auto_tuning.align_recorded_auto``).
    The initial velocity sigma must not be below the per-update velocity noise: the first
    updates would then read the start's velocity as attitude information. 0.1 m/s (as pyins
    uses) costs nothing measurable on a simulated base (final azimuth sigma +2e-5 arcsec
    against 1 mm/s, three-position, 600 s).
    """
    a = validate.vector("filter.initial_attitude_sigma_deg", initial_attitude_sigma_deg, 3, nonnegative_entries=True)
    v = validate.vector("filter.initial_velocity_sigma_mps", initial_velocity_sigma_mps, 3, nonnegative_entries=True)
    r = validate.vector("filter.velocity_noise_mps", velocity_noise_mps, 3)
    for i, x in enumerate(r):
        if x <= 0:
            raise ValueError(f"filter.velocity_noise_mps[{i}]: must be > 0, got {x:g}")
    for field, values, hi in (
        ("initial_attitude_sigma_deg", a, MAX_INITIAL_ATTITUDE_SIGMA_DEG),
        ("initial_velocity_sigma_mps", v, MAX_VELOCITY_SIGMA_MPS),
        ("velocity_noise_mps", r, MAX_VELOCITY_SIGMA_MPS),
    ):
        for i, x in enumerate(values):
            if x > hi:
                raise ValueError(f"filter.{field}[{i}]: must be <= {hi:g}, got {x:g}")
    for i, (x0, x) in enumerate(zip(v, r)):
        if x0 < x:
            raise ValueError(
                f"filter.initial_velocity_sigma_mps[{i}]: {x0:g} m/s is below the per-update velocity noise "
                f"{x:g} m/s (the first updates would read the start's velocity as attitude)"
            )
    dt = spec.gyro_bias_radps.dtype
    lever = None
    if lever_arm_m is not None:
        lev = validate.vector("filter.lever_arm_m", lever_arm_m, 3)
        if float(np.linalg.norm(lev)) > sway_mod.MAX_LEVER_ARM_M:
            raise ValueError(
                f"filter.lever_arm_m: its length must be <= {sway_mod.MAX_LEVER_ARM_M:g} m, got {float(np.linalg.norm(lev)):g} m"
            )
        lever = host_array(lev, dt)
    return FilterTuning(spec, host_array(np.radians(a), dt), host_array(v, dt), host_array(r, dt), lever)


class _RunFields(NamedTuple):
    filter: FilterConfig
    time_s: float
    fs_hz: float
    record_hz: float
    strapdown_cfg: strapdown.StrapdownConfig
    random_start: bool
    measurement_noise: bool
    noise: str
    coarse_window_s: float


class RunConfig(_RunFields):
    """Static settings of a run (hashable); refused at construction when a value is not valid.

    Args:
        filter: the filter's structure (:class:`FilterConfig`).
        time_s: run length, s (> 0; a whole number of samples at ``fs_hz``).
        fs_hz: IMU sample rate, Hz.
        record_hz: rate of the records a run returns, Hz.
        strapdown_cfg: strapdown options.
        random_start: each run starts from an attitude and velocity error drawn from the
            filter's P0 (else from ``setup.phi0_rad`` and zero velocity error, the same for all runs).
        measurement_noise: each velocity measurement carries white noise of the filter's R
            (else the still base's velocity is measured exactly). Both on, with a truth spec that
            has only the errors the filter models, the truth matches the filter's model: the
            setting of the consistency (NEES, NIS) checks.
        noise: how the truth draws its sensor noise: ``"per-step"`` draws the sum and first
            moment of each filter step (15 normals per step, the same law at every filter step;
            :func:`aligncore.physics.sensor_errors.corrupt_step` bounds what it leaves out),
            ``"per-sample"`` every sample (9 normals per sample).
        coarse_window_s: 0 (default): the fine filter starts at t = 0 from the start error
            above. > 0: a coarse start: the first ``coarse_window_s`` s of each run's own
            samples go through the inertial-frame coarse stage
            (:func:`aligncore.filter.coarse.coarse_align`), and the fine filter starts at the
            window's end from its answer, with the coarse covariance of the setup
            (:func:`aligncore.filter.coarse_start`) as P0. ``time_s`` is the whole alignment,
            window included; records start after the window. A whole number of records,
            shorter than the run; not with ``random_start``.

    Example:
        >>> RunConfig(time_s=120.0).n_samples
        12000
        >>> RunConfig(time_s=-1.0)
        Traceback (most recent call last):
        ValueError: time_s: must be > 0, got -1
    """

    __slots__ = ()

    def __new__(
        cls,
        filter: FilterConfig = THIRTEEN_STATE,
        time_s: float = 600.0,
        fs_hz: float = signals.DEFAULT_RATE_HZ,
        record_hz: float = 1.0,
        strapdown_cfg: strapdown.StrapdownConfig = strapdown.StrapdownConfig(),
        random_start: bool = False,
        measurement_noise: bool = False,
        noise: str = "per-step",
        coarse_window_s: float = 0.0,
    ):
        """Validate the fields (see the class docstring)."""
        if not isinstance(filter, FilterConfig):
            raise ValueError(f"filter: expected a FilterConfig, got {filter!r}")
        for name, value in (("random_start", random_start), ("measurement_noise", measurement_noise)):
            if not isinstance(value, bool):
                raise ValueError(f"{name}: expected True or False, got {value!r}")
        time_s = validate.number("time_s", time_s, lo=0.0, lo_open=True, hi=signals.MAX_RUN_TIME_S)
        fs_hz = validate.number("fs_hz", fs_hz, lo=0.0, lo_open=True, hi=signals.MAX_SAMPLE_RATE_HZ)
        validate.one_of("noise", noise, sensor_errors.NOISE_MODES)
        coarse_window_s = validate.nonnegative("coarse_window_s", coarse_window_s)
        if coarse_window_s >= time_s:
            raise ValueError(
                f"coarse_window_s: the coarse window must be shorter than the run ({time_s:g} s), got {coarse_window_s:g}"
            )
        if coarse_window_s and random_start:
            raise ValueError(
                "coarse_window_s: a coarse start takes the start error from the coarse stage; "
                "it cannot be drawn as well (random_start=True)"
            )
        return super().__new__(
            cls,
            filter,
            time_s,
            fs_hz,
            validate.positive("record_hz", record_hz),
            strapdown_cfg,
            random_start,
            measurement_noise,
            noise,
            coarse_window_s,
        )

    def _replace(self, **changes) -> "RunConfig":
        """A copy with ``changes``, validated as a new one is (:func:`aligncore._base.validate.replaced`)."""
        return validate.replaced(self, changes)

    @property
    def n_samples(self) -> int:
        """IMU samples in the run; ValueError unless ``time_s`` is a whole number of them."""
        return signals.num_samples(self.time_s, self.fs_hz)


class AlignSetup(NamedTuple):
    """Everything of a run that is an array (a pytree); build it with :func:`make_setup`.

    Attributes:
        truth: turntable profile, site, body attitude.
        truth_spec: the IMU errors the truth draws from.
        tuning: what the filter believes.
        phi0_rad: attitude error (3,) of the INS start, rad, E N U.
        coarse: None, or for a coarse start (``RunConfig.coarse_window_s``) what its runs share
            (:class:`aligncore.filter.coarse.CoarseStart`, from :func:`aligncore.filter.coarse_start`).
    """

    truth: motion.Truth
    truth_spec: sensor_errors.ImuSpec
    tuning: FilterTuning
    phi0_rad: jnp.ndarray
    coarse: "CoarseStart | None" = None


class Steps(NamedTuple):
    """The static time structure of a run (unpacks as ``k, m, n_rec = steps(cfg)``).

    Attributes:
        samples_per_update: k, IMU samples per filter step (update).
        samples_per_record: m, IMU samples per record (a multiple of k).
        n_records: R, records in the run.
    """

    samples_per_update: int
    samples_per_record: int
    n_records: int


def steps(cfg: RunConfig) -> Steps:
    """The run's time structure.

    Args:
        cfg: the run's settings.

    Returns:
        :class:`Steps` (k samples per filter step, m samples per record, R records).

    Raises:
        ValueError: the update or record rate does not divide the sample rate, the record
            rate is not a whole fraction of the update rate, or the run is not a whole
            number of records.

    Example:
        >>> steps(RunConfig(time_s=60.0))
        Steps(samples_per_update=10, samples_per_record=100, n_records=60)
    """
    k = _ratio("filter.update_hz", cfg.fs_hz, cfg.filter.update_hz)
    m = _ratio("record_rate_hz", cfg.fs_hz, cfg.record_hz)
    if m % k:
        raise ValueError(
            f"record_rate_hz: {cfg.record_hz:g} Hz must be a whole fraction of the update rate {cfg.filter.update_hz:g} Hz"
        )
    if cfg.n_samples % m:
        raise ValueError(f"record_rate_hz: {cfg.n_samples} samples are not a whole number of records of {m} samples")
    return Steps(k, m, cfg.n_samples // m)


def coarse_records(cfg: RunConfig) -> int:
    """Records inside the coarse window of ``cfg`` (0 without a coarse start); the fine stage records the rest.

    Raises:
        ValueError: the window is not a whole number of records.

    Example:
        >>> coarse_records(RunConfig(time_s=120.0, coarse_window_s=60.0))
        60
    """
    if not cfg.coarse_window_s:
        return 0
    _, m, n_rec = steps(cfg)
    b0 = _whole_ratio(cfg.coarse_window_s * cfg.fs_hz, m)
    if b0 is None or b0 >= n_rec:
        raise ValueError(
            f"coarse_window_s: {cfg.coarse_window_s:g} s must be a whole number of records of "
            f"{m / cfg.fs_hz:g} s, shorter than the run ({cfg.time_s:g} s)"
        )
    return b0


def _whole_ratio(a, b):
    """The ratio a / b as an int >= 1 when it is one (to 1e-9 relative), else None."""
    r = a / b
    if not math.isfinite(r) or r > 2**53:  # 1e-320 Hz updates: no whole number of samples
        return None
    n = int(round(r))
    return n if n >= 1 and abs(r - n) <= 1e-9 * r else None


def _ratio(field, fs, rate):
    if not rate > 0:
        raise ValueError(f"{field}: must be > 0, got {rate!r}")
    n = _whole_ratio(fs, rate)
    if n is None:
        raise ValueError(f"{field}: {rate:g} Hz does not divide the sample rate {fs:g} Hz")
    return n


#: Largest start attitude error (deg, any axis; 3 sigma with a random start) of an open-loop
#: filter with the shared nominal covariance. It is linear about the truth, so its error grows
#: as |phi0|^2: 0.12" at 0.02 deg, 2.1" at 0.1 deg, 179" at 1 deg (two-position, 600 s). The
#: computed mode relinearises about its estimate and holds from degree-level starts.
OPEN_LOOP_NOMINAL_MAX_START_DEG = 0.05


def check_start(setup: AlignSetup, cfg: RunConfig) -> AlignSetup:
    """``setup``, checked against the run's sampling and the filter's linearisation.

    Raises:
        ValueError: a turntable ramp shorter than the sampling integrates
            (:func:`aligncore.physics.scheme.check_sampling`), a coarse start without the setup's
            coarse stage for its window (:func:`aligncore.filter.coarse_start`), a lever-arm compensation with
            ``specific_force="gravity"``, or an open-loop filter with the nominal covariance
            starts from a larger attitude error than :data:`OPEN_LOOP_NOMINAL_MAX_START_DEG`.

    The lever-arm compensation needs the measured specific force: its H reads the heading
    error through the lever-arm velocity, which the INS's own velocity shares only through
    ``F[dv, phi] = [f^n x]`` with the sway's acceleration in f^n. With the gravity model the
    filter believes it sees the heading (two-position, 60 s, paper IMU, sway 2/3/1 deg, lever
    arm [0.3, 0.5, 1] m: heading error -1900" at a filter sigma of 44"; measured: -205" at 255").
    """
    scheme_mod.check_sampling(setup.truth.profile, cfg.fs_hz)
    check_lever_arm(setup.tuning, cfg.filter)
    coarse_sigma_deg = _check_coarse(setup, cfg)
    if cfg.filter.closed_loop or cfg.filter.covariance != "nominal":
        return setup
    if coarse_sigma_deg is not None:
        field, start = "coarse_window_s (the coarse stage's 3 sigma)", 3.0 * coarse_sigma_deg
    elif cfg.random_start:
        field, start = (
            "filter.initial_attitude_sigma_deg (x3)",
            3.0 * np.degrees(np.max(np.asarray(setup.tuning.initial_attitude_sigma_rad))),
        )
    else:
        field, start = "phi0_deg", np.degrees(np.max(np.abs(np.asarray(setup.phi0_rad))))
    if start > OPEN_LOOP_NOMINAL_MAX_START_DEG:
        raise ValueError(
            f"{field}: an open-loop filter with the nominal covariance holds for start errors up to "
            f"{OPEN_LOOP_NOMINAL_MAX_START_DEG:g} deg, got {start:g} deg; use the computed covariance "
            "(relinearised about the estimate) or the closed loop"
        )
    return setup


def shared_coarse(setup: AlignSetup) -> "CoarseStart":
    """``setup.coarse``, or ValueError when a coarse start has none (:func:`aligncore.filter.coarse_start` builds it)."""
    if setup.coarse is None:
        raise ValueError(
            "setup.coarse: a coarse start (coarse_window_s > 0) needs the shared coarse stage of the setup; "
            "build it with aligncore.filter.coarse_start(setup, cfg)"
        )
    return setup.coarse


def _check_coarse(setup: AlignSetup, cfg: RunConfig):
    """The coarse start's largest attitude sigma, deg (None without one).

    It first checks that the setup holds its window's stage.
    """
    b0 = coarse_records(cfg)
    if not b0:
        return None
    window = float(shared_coarse(setup).nominal.window_s)
    if abs(window - cfg.coarse_window_s) > 1e-9 * cfg.coarse_window_s:
        raise ValueError(
            f"setup.coarse: built for a window of {window:g} s, the run's is {cfg.coarse_window_s:g} s; "
            "build it again with aligncore.filter.coarse_start(setup, cfg)"
        )
    return float(np.degrees(np.sqrt(np.max(np.diag(np.asarray(shared_coarse(setup).nominal.cov_phi_rad2))))))


def check_lever_arm(tuning: FilterTuning, fcfg: FilterConfig) -> None:
    """Refuse a lever-arm compensation (``tuning.lever_arm_m``) unless ``fcfg.specific_force == "measured"``.

    Part of :func:`check_start`.
    """
    if tuning.lever_arm_m is not None and fcfg.specific_force != "measured":
        raise ValueError(
            "filter.specific_force: the lever-arm compensation (filter.lever_arm_m) needs specific_force='measured' "
            f"(the sway's acceleration in F[dv, phi]; --specific-force measured), got {fcfg.specific_force!r}"
        )


def make_setup(
    scheme: scheme_mod.Scheme,
    truth_spec,
    filter_spec=None,
    site=None,
    body_euler_rad=(0.0, 0.0, 0.0),
    phi0_rad=None,
    tuning=None,
    dtype=None,
    sway=None,
) -> AlignSetup:
    """:class:`AlignSetup` from library objects.

    Args:
        scheme: the turntable scheme.
        truth_spec: the IMU errors the truth draws from.
        filter_spec: the IMU spec the filter believes (default ``truth_spec``); ignored when
            ``tuning`` is given.
        site: the still base (default the paper's, :func:`aligncore.physics.earth.site`).
        body_euler_rad: body attitude [pitch, roll, yaw], rad.
        phi0_rad: attitude error (3,) of the INS start, rad (default the paper's [0.5, 0.5, 1] deg).
        tuning: the filter's tuning (default :func:`make_tuning` of the filter spec).
        dtype: float dtype of the arrays (default JAX's, float64 under x64).
        sway: the base's sway (:func:`aligncore.physics.sway.make_sway`) about the mean body
            attitude ``body_euler_rad``, or None (default): a still base. The tuning's lever
            arm (what the filter compensates) is set apart, by :func:`make_tuning`.

    Returns:
        The setup.

    Raises:
        ValueError: the site is too close to a pole for gyrocompassing, or the sway takes the
            pitch to +-90 deg.

    Example:
        >>> import aligncore
        >>> aligncore.enable_x64()
        >>> from aligncore import filter as kf
        >>> from aligncore.physics import scheme, sensor_errors
        >>> setup = kf.make_setup(scheme.preset("two-position", 60.0), sensor_errors.preset("paper"))
        >>> setup.truth.c_n_b.shape, str(setup.phi0_rad.dtype)
        ((3, 3), 'float64')
    """
    site = earth.site() if site is None else site
    earth.check_alignment_latitude(site)
    prof = scheme_mod.run_profile(scheme, dtype)
    dt = prof.duration_s.dtype
    c_n_b = frames.euler_to_dcm(host_array(body_euler_rad, dt))
    if tuning is None:
        tuning = make_tuning(truth_spec if filter_spec is None else filter_spec)
    phi0 = _radians(host_array(PAPER_INITIAL_ATTITUDE_ERROR_DEG, dt)) if phi0_rad is None else host_array(phi0_rad, dt)
    if sway is None:
        return AlignSetup(motion.Truth(prof, site, c_n_b), truth_spec, tuning, phi0)
    if not isinstance(sway, sway_mod.Sway):
        raise ValueError(f"sway: expected a Sway (aligncore.physics.sway.make_sway), got {sway!r}")
    sway_mod.check_attitude(sway, body_euler_rad)
    sway = sway_mod.Sway(*(host_array(x, dt) for x in sway))
    return AlignSetup(motion.Truth(prof, site, c_n_b, sway), truth_spec, tuning, phi0)


# One program (not one per operation) when a setup is made outside jit.
_radians = jax.jit(jnp.radians)
