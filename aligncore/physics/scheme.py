"""Alignment schemes: segments, presets, smooth turntable profiles and TOML files.

A scheme is a sequence of segments, each a ``Dwell`` (the turntable holds still) or a
``Rotate`` (the IMU turns by ``angle_rad`` about its own x, y or z axis relative to
the body). Segments follow one another; a rotation about the IMU's own axis composes
on the right, so the turntable attitude at time t is::

    C_b_p(t) = R_1(theta_1(t)) @ R_2(theta_2(t)) @ ... @ R_K(theta_K(t))

where theta_j(t) runs from 0 to the segment's angle while segment j is active.

Rate profile of a rotate segment of duration d, angle A and ramp time tau (0 < tau <= d/2):
the rate rises from 0 to the cruise rate ``w_c = A / (d - tau)`` with the cubic smoothstep
``S(x) = 3x^2 - 2x^3`` over ``tau``, cruises, and falls back symmetrically. Rate and
acceleration are continuous; angle, rate and acceleration are closed-form functions
of time (:func:`segment_angles`, :func:`segment_rates`, :func:`segment_accels`) and are
differentiable in the durations, angles and ramp fractions held by :class:`Profile`.
``tau = d/2`` (the default) is a pure S-curve with peak rate ``2A/d``.
"""

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .. import units
from .._base import validate
from .._base.arrays import host_array
from . import frames

AXES = ("x", "y", "z")
#: Longest run or scheme, s (a day; alignments last minutes).
MAX_RUN_TIME_S = 86400.0


class _DwellFields(NamedTuple):
    duration_s: float


class Dwell(_DwellFields):
    """The turntable holds still for ``duration_s`` (> 0) s.

    Example:
        >>> Dwell(-5.0)
        Traceback (most recent call last):
        ValueError: duration_s: must be > 0, got -5
    """

    __slots__ = ()

    def __new__(cls, duration_s: float):
        """Validate the duration."""
        return super().__new__(cls, validate.positive("duration_s", duration_s))

    def _replace(self, **changes) -> "Dwell":
        """A copy with ``changes``, validated as a new one is (:func:`aligncore._base.validate.replaced`)."""
        return validate.replaced(self, changes)


class _RotateFields(NamedTuple):
    axis: str
    angle_rad: float
    duration_s: float
    ramp_s: float


class Rotate(_RotateFields):
    """The IMU turns by ``angle_rad`` (non-zero) about its own ``axis`` ("x", "y" or "z") in ``duration_s`` s.

    ``ramp_s`` (0 < ramp_s <= duration_s / 2, default half the duration: a pure S-curve) is
    the acceleration ramp of the rate profile (see the module docstring).

    Example:
        >>> Rotate("z", 3.141592653589793, 10.0).ramp_s
        5.0
    """

    __slots__ = ()

    def __new__(cls, axis: str, angle_rad: float, duration_s: float, ramp_s: float | None = None):
        """Validate the fields (see the class docstring)."""
        validate.one_of("axis", axis, AXES)
        a = validate.number("angle_rad", angle_rad, lo=-MAX_TURN_RAD, hi=MAX_TURN_RAD)
        if a == 0.0:
            raise ValueError(f"angle_rad: a rotation needs a non-zero angle, got {angle_rad!r} (use a Dwell)")
        d = validate.positive("duration_s", duration_s)
        r = 0.5 * d if ramp_s is None else validate.number("ramp_s", ramp_s, lo=0.0, lo_open=True)
        if r > 0.5 * d * (1 + 1e-12):
            raise ValueError(f"ramp_s: must be <= half the duration, {0.5 * d:g} s, got {r:g}")
        return super().__new__(cls, axis, a, d, min(r, 0.5 * d))

    def _replace(self, **changes) -> "Rotate":
        """A copy with ``changes``, validated as a new one is (:func:`aligncore._base.validate.replaced`)."""
        return validate.replaced(self, changes)


#: Most segments of one scheme (the rotation preset has 20; every sample evaluates each segment's rate).
MAX_SEGMENTS = 256
#: Largest angle of one rotate segment, rad (100 turns; a turntable's cable wrap allows a few).
MAX_TURN_RAD = 200.0 * math.pi
#: Shortest acceleration ramp, in IMU samples: the quadrature of a sample that holds a ramp's
#: start or end errs by about dt^3 times the jump in the rate's second derivative, 6 A/(d tau^2);
#: a 180 deg turn in 10 s at 100 Hz has a worst transient z-angle error of 0.66" with 1-sample
#: ramps, 0.083" with 2, 0.0053" with 5, 6.7e-4" with 10, and the ends cancel. Shorter ramps
#: (0.1 sample: 223") are refused by :func:`check_sampling`.
MIN_RAMP_SAMPLES = 5


def check_sampling(profile, fs_hz: float, name: str | None = None):
    """``profile`` (a :class:`Profile` or :class:`Scheme`) if every ramp lasts >= MIN_RAMP_SAMPLES samples at ``fs_hz``.

    Traced profiles (under ``jit``/``grad``) are not checked.
    """
    if isinstance(profile, Scheme):
        name, prof = profile.name, to_profile(profile)
    else:
        prof = profile
    try:
        d = np.asarray(prof.duration_s, dtype=float)
        ramp = np.asarray(prof.ramp_frac, dtype=float) * d
        turns = np.asarray(prof.angle_rad, dtype=float) != 0.0
    except Exception:  # a tracer has no concrete value
        return profile
    dt = 1.0 / float(fs_hz)
    for i in np.flatnonzero(turns & (ramp < MIN_RAMP_SAMPLES * dt * (1 - 1e-9))):
        of = "" if name is None else f" of scheme {name!r}"
        raise ValueError(
            f"segments[{i}].ramp: {ramp[i]:g} s{of} is shorter than {MIN_RAMP_SAMPLES} samples "
            f"({MIN_RAMP_SAMPLES * dt:g} s at {float(fs_hz):g} Hz): the increments of a sample that holds a ramp's "
            "start or end would not integrate it; lengthen the ramp or raise the sample rate"
        )
    return profile


class _SchemeFields(NamedTuple):
    name: str
    segments: tuple


class Scheme(_SchemeFields):
    """A named, non-empty sequence of :class:`Dwell` and :class:`Rotate` segments.

    Example:
        >>> s = Scheme("two-position", [Dwell(295.0), Rotate("z", 3.141592653589793, 10.0), Dwell(295.0)])
        >>> total_time_s(s)
        600.0
    """

    __slots__ = ()

    def __new__(cls, name: str, segments):
        """Validate the name and every segment."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"name: expected a non-empty string, got {name!r}")
        segments = tuple(segments)
        if not segments:
            raise ValueError(f"segments: scheme {name!r} has no segments")
        if len(segments) > MAX_SEGMENTS:
            raise ValueError(
                f"segments: scheme {name!r} has {len(segments)} segments, more than {MAX_SEGMENTS} "
                "(every IMU sample evaluates every segment's rate)"
            )
        for i, seg in enumerate(segments):
            if not isinstance(seg, (Dwell, Rotate)):
                raise ValueError(f"segments[{i}]: expected Dwell or Rotate, got {seg!r}")
            try:
                # a segment built with _make or _replace skipped its checks (pyright cannot pair the fields of
                # a Dwell | Rotate with the constructor of its own type)
                type(seg)(*seg)  # pyright: ignore[reportArgumentType]
            except ValueError as e:
                raise ValueError(f"segments[{i}].{e}") from None
        total = math.fsum(seg.duration_s for seg in segments)
        if total > MAX_RUN_TIME_S:
            raise ValueError(f"segments: scheme {name!r} lasts {total:g} s, more than the {MAX_RUN_TIME_S:g} s a run may last")
        return super().__new__(cls, name, segments)

    def _replace(self, **changes) -> "Scheme":
        """A copy with ``changes``, validated as a new one is (:func:`aligncore._base.validate.replaced`)."""
        return validate.replaced(self, changes)


class Profile(NamedTuple):
    """Array form of a scheme of K segments (a pytree; jit, vmap and grad act on its leaves).

    Attributes:
        duration_s: duration (K,) of each segment, s.
        angle_rad: angle (K,), rad (0 for a dwell).
        ramp_frac: ramp time (K,) as a fraction of the duration, in (0, 0.5].
        axis: unit rotation axis (K, 3) in the IMU frame (zero for a dwell).
    """

    duration_s: jnp.ndarray
    angle_rad: jnp.ndarray
    ramp_frac: jnp.ndarray
    axis: jnp.ndarray


def total_time_s(scheme: Scheme) -> float:
    """Length of ``scheme``, s: the sum of its segments' durations."""
    return float(sum(s.duration_s for s in scheme.segments))


DEFAULT_RATE_LIMIT_DPS = 36.0  # the paper's 180 deg in 10 s as a pure S-curve
#: Largest rate limit, deg/s (navigation gyros measure up to a few thousand deg/s).
MAX_RATE_LIMIT_DPS = 1e4


def peak_rate_radps(segment) -> float:
    """Peak turntable rate |A| / (d - tau) of a segment (rad/s; 0 for a dwell)."""
    if isinstance(segment, Dwell):
        return 0.0
    return abs(segment.angle_rad) / (segment.duration_s - segment.ramp_s)


def check_rate_limit(scheme: Scheme, rate_limit_dps: float = DEFAULT_RATE_LIMIT_DPS) -> Scheme:
    """``scheme`` if no rotation turns faster than ``rate_limit_dps`` (deg/s), else ValueError."""
    lim = validate.number("rate_limit_dps", rate_limit_dps, lo=0.0, lo_open=True, hi=MAX_RATE_LIMIT_DPS)
    return _check_peaks(scheme, peak_rate_radps, lim, "rate", "deg/s")


def _check_peaks(scheme: Scheme, peak_of, limit: float, what: str, unit: str) -> Scheme:
    """``scheme`` if ``peak_of(segment)`` (rad-based) of no segment exceeds ``limit`` (deg-based ``unit``).

    Else ValueError naming the first segment that does.
    """
    for i, s in enumerate(scheme.segments):
        v = units.rad_to_deg(peak_of(s))
        if v > limit * (1 + 1e-9):
            raise ValueError(
                f"segments[{i}]: peak {what} {v:g} {unit} of scheme {scheme.name!r} exceeds the {what} limit "
                f"{limit:g} {unit} (lengthen the turn or raise the limit)"
            )
    return scheme


def peak_accel_radps2(segment) -> float:
    """Peak turntable acceleration 1.5 |A| / ((d - tau) tau) of a segment, rad/s^2.

    0 for a dwell; 6 |A| / d^2 for a pure S-curve.
    """
    if isinstance(segment, Dwell):
        return 0.0
    return 1.5 * abs(segment.angle_rad) / ((segment.duration_s - segment.ramp_s) * segment.ramp_s)


def check_accel_limit(scheme: Scheme, accel_limit_dps2: float) -> Scheme:
    """``scheme`` if no rotation accelerates faster than ``accel_limit_dps2`` (deg/s^2), else ValueError.

    Example:
        >>> check_accel_limit(preset("two-position", 120.0), 5.0)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ValueError: segments[1]: peak acceleration 10.8 deg/s^2 of scheme 'two-position' exceeds the acceleration limit ...
    """
    return _check_peaks(
        scheme, peak_accel_radps2, validate.positive("accel_limit_dps2", accel_limit_dps2), "acceleration", "deg/s^2"
    )


def table_angle_extremes_rad(scheme: Scheme) -> np.ndarray:
    """(3,) the largest |accumulated turntable angle| about each IMU axis over the scheme, rad.

    Each turn runs monotonically from 0 to its angle, so the extremes are at the turns' ends.
    """
    pos, worst = np.zeros(3), np.zeros(3)
    for s in scheme.segments:
        if isinstance(s, Rotate):
            pos[AXES.index(s.axis)] += s.angle_rad
            worst = np.maximum(worst, np.abs(pos))
    return worst


def check_angle_range(scheme: Scheme, angle_range_deg: float) -> Scheme:
    """``scheme`` if its accumulated angle about every axis stays within +-``angle_range_deg`` of the start.

    The turntable's cable wrap; else ValueError naming the axis.

    Example:
        >>> check_angle_range(preset("three-position", 120.0), 90.0)
        Traceback (most recent call last):
        ValueError: scheme 'three-position': the turntable reaches 180 deg about z, outside the angle range +-90 deg
    """
    lim = validate.positive("angle_range_deg", angle_range_deg)
    worst = units.rad_to_deg(table_angle_extremes_rad(scheme))
    for i, a in enumerate(AXES):
        if worst[i] > lim * (1 + 1e-9):
            raise ValueError(
                f"scheme {scheme.name!r}: the turntable reaches {worst[i]:g} deg about {a}, outside the angle range +-{lim:g} deg"
            )
    return scheme


def _segment_columns(scheme: Scheme, n_pad: int = 0) -> tuple:
    """Duration (K,), angle (K,), ramp fraction (K,) and axis (K, 3) of the segments, then ``n_pad`` still ones (NumPy)."""
    d, a, r, ax = [], [], [], []
    for s in scheme.segments:
        d.append(s.duration_s)
        if isinstance(s, Rotate):
            a.append(s.angle_rad)
            r.append(s.ramp_s / s.duration_s)
            ax.append(np.eye(3)[AXES.index(s.axis)])
        else:
            a.append(0.0)
            r.append(0.5)
            ax.append(np.zeros(3))
    d += [PAD_DURATION_S] * n_pad
    a += [0.0] * n_pad
    r += [0.5] * n_pad
    ax += [np.zeros(3)] * n_pad
    return d, a, r, np.stack(ax)


def to_profile(scheme: Scheme, dtype=None) -> Profile:
    """The :class:`Profile` (arrays) of a scheme; ``dtype`` defaults to JAX's default float (float64 under x64)."""
    return Profile(*(host_array(x, dtype) for x in _segment_columns(scheme)))


#: A run's profile (:func:`run_profile`) has a multiple of this many segments, so that schemes
#: of 1-8 segments (every preset up to 480 s of rotation) share one compiled program per run
#: length; the still segments it adds change no bit of a run.
SEGMENT_BUCKET = 8
#: Duration of each still segment :func:`run_profile` adds after the scheme's end, s.
PAD_DURATION_S = 1.0


def run_profile(scheme: Scheme, dtype=None) -> Profile:
    """:func:`to_profile`, padded with still segments after the end to a multiple of :data:`SEGMENT_BUCKET`.

    The padding segments (``PAD_DURATION_S`` long, zero angle and axis) start after the
    scheme ends, so the turntable's angle, rate and attitude are those of the scheme
    bit for bit (each contributes an exact identity factor and exact zeros). Runs, their
    covariance and the Monte Carlo use it, so that schemes that differ only in their
    number of segments compile one program. Durations summed over a run profile include
    the padding: take a scheme's length from :func:`total_time_s`.

    Example:
        >>> s = preset("two-position", 60.0)
        >>> to_profile(s).duration_s.shape, run_profile(s).duration_s.shape
        ((3,), (8,))
        >>> bool(turntable_dcm(run_profile(s), 32.0)[0, 1] == turntable_dcm(to_profile(s), 32.0)[0, 1])
        True
    """
    n_pad = -len(scheme.segments) % SEGMENT_BUCKET
    return Profile(*(host_array(x, dtype) for x in _segment_columns(scheme, n_pad)))


def segment_starts_s(profile: Profile):
    """Start time (K,) s of each segment."""
    return jnp.cumsum(profile.duration_s) - profile.duration_s


def _smoothstep(x):
    """The ramp's rate shape 3x^2 - 2x^3 on x in [0, 1] (0 to 1 with zero slope at both ends)."""
    return x * x * (3.0 - 2.0 * x)


def _smoothstep_integral(x):
    """Its integral from 0 to x (0.5 at x = 1)."""
    return x**3 - 0.5 * x**4


def _smoothstep_slope(x):
    """Its derivative 6x (1 - x)."""
    return 6.0 * x * (1.0 - x)


def _terms(profile: Profile, t):
    """(duration, ramp time, cruise rate, time into each segment, ramp-up and ramp-down fractions) at t."""
    d = profile.duration_s
    tau = profile.ramp_frac * d
    rate_c = profile.angle_rad / (d - tau)
    u = jnp.asarray(t)[..., None] - segment_starts_s(profile)
    up = jnp.clip(u / tau, 0.0, 1.0)
    down = jnp.clip((d - u) / tau, 0.0, 1.0)
    return d, tau, rate_c, u, up, down


def segment_angles(profile: Profile, t):
    """theta_j(t) (rad) of every segment, shape (..., K) for t of shape (...)."""
    d, tau, rate_c, u, up, down = _terms(profile, t)
    cruise = jnp.clip(u - tau, 0.0, d - 2.0 * tau)
    return rate_c * (tau * _smoothstep_integral(up) + cruise + tau * (0.5 - _smoothstep_integral(down)))


def segment_rates(profile: Profile, t):
    """Rates d theta_j / dt (..., K) rad/s of every segment for t of shape (...)."""
    _, _, rate_c, _, up, down = _terms(profile, t)
    return rate_c * _smoothstep(up) * _smoothstep(down)


def segment_accels(profile: Profile, t):
    """d^2 theta_j / dt^2 (rad/s^2), shape (..., K)."""
    _, tau, rate_c, _, up, down = _terms(profile, t)
    return rate_c / tau * (_smoothstep_slope(up) * _smoothstep(down) - _smoothstep(up) * _smoothstep_slope(down))


def turntable_dcm(profile: Profile, t):
    """C_b_p(t): IMU frame -> body frame, shape (..., 3, 3)."""
    r = frames.axis_angle_dcm(profile.axis, segment_angles(profile, t))  # (..., K, 3, 3), one Rodrigues for all segments
    c = r[..., 0, :, :]
    for j in range(1, profile.duration_s.shape[0]):
        c = c @ r[..., j, :, :]
    return c


def turntable_rate_p(profile: Profile, t):
    """omega_bp^p(t) (rad/s): the IMU's rate against the body, in the IMU frame, shape (..., 3).

    Exact because segments never overlap: the segments after the active one still
    stand at zero angle.
    """
    return segment_rates(profile, t) @ profile.axis


def table_angles(profile: Profile, t):
    """Accumulated turntable angle about each IMU axis (rad), shape (..., 3)."""
    return segment_angles(profile, t) @ profile.axis


PAPER_ROTATION_TIME_S = 10.0


def _two_position(total_s):
    r = PAPER_ROTATION_TIME_S
    return [Dwell((total_s - r) / 2), Rotate("z", math.pi, r), Dwell((total_s - r) / 2)]


def _three_position(total_s):
    r = PAPER_ROTATION_TIME_S
    t1 = (total_s - 2 * r) / 4
    return [Dwell(t1), Rotate("z", math.pi, r), Dwell(2 * t1), Rotate("z", -math.pi, r), Dwell(t1)]


ROTATION_LEG_S = 60.0


def _rotation(total_s, ramp_s=1.0):
    n = total_s / ROTATION_LEG_S
    if abs(n - round(n)) > 1e-9 or round(n) < 1:
        raise ValueError(f"alignment_time_s: the rotation preset needs a multiple of {ROTATION_LEG_S:g} s, got {total_s:g}")
    return [Rotate("z", (1 if k % 2 == 0 else -1) * 2 * math.pi, ROTATION_LEG_S, ramp_s) for k in range(int(round(n)))]


PRESET_DOCS = {
    "static": "one dwell, no rotation",
    "two-position": "dwell, +180 deg about z in 10 s, dwell (295 s each at 600 s)",
    "three-position": "T, +180 deg z (10 s), 2T, -180 deg z (10 s), T (T = 145 s at 600 s: the paper's Figure 8)",
    "rotation": "reciprocating +-360 deg about z, 60 s per turn with 1 s ramps (cruise 6.1 deg/s)",
}


def preset(name: str, total_s: float = 600.0) -> Scheme:
    """One of the paper's schemes by name.

    Args:
        name: a key of :data:`PRESET_DOCS` ("static", "two-position", "three-position", "rotation").
        total_s: length, s (> 40; the rotation preset needs a multiple of 60 s).

    Returns:
        The scheme, scaled to ``total_s``.

    Raises:
        ValueError: an unknown name or a length the preset cannot take.

    Example:
        >>> s = preset("two-position", 60.0)
        >>> [type(g).__name__ for g in s.segments], total_time_s(s)
        (['Dwell', 'Rotate', 'Dwell'], 60.0)
    """
    validate.one_of("scheme", name, tuple(PRESET_DOCS))
    t = validate.number("alignment_time_s", total_s, lo=4 * PAPER_ROTATION_TIME_S, lo_open=True, hi=MAX_RUN_TIME_S)
    segs = {
        "static": lambda: [Dwell(t)],
        "two-position": lambda: _two_position(t),
        "three-position": lambda: _three_position(t),
        "rotation": lambda: _rotation(t),
    }[name]()
    return Scheme(name, segs)
