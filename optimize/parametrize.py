"""Unconstrained variables <-> feasible alignment schemes.

A template fixes the structure: P dwell positions separated by P-1 rotations about given
IMU axes, the total time T, a minimum dwell, a maximum |angle| (or an angle range), a peak-rate
limit and optionally a peak-acceleration limit.
Every value of the unconstrained variables is a feasible scheme:

* angle_i = max_angle * tanh(a_i); with an angle range R (cable wrap), the table's position
  about the turn's axis after turn i is R tanh(a_i) instead, and angle_i is the step from
  the position before it, so the table never leaves +-R
* rotation duration_i = sqrt((2 |angle_i| / rate_limit)^2 + 6 |angle_i| / accel_limit +
  min_rotation^2): the S-curve's peak rate ``2|angle|/duration`` and peak acceleration
  ``6|angle|/duration^2`` never exceed the limits, and it is smooth in the angle
* dwell_j = min_dwell + softmax(w)_j * (T - sum of rotation durations - P min_dwell), so the
  total is exactly T.
"""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aligncore import units
from aligncore._base import validate
from aligncore.physics import scheme


class Template(NamedTuple):
    """Static structure of a scheme family (SI); :func:`check_template` validates it.

    Attributes:
        axes: the turn axes, ``"x"``, ``"y"`` or ``"z"`` (IMU axes), one per turn.
        total_s: the total alignment time, s.
        rate_limit_radps: the turntable's peak rate limit, rad/s.
        min_dwell_s: the shortest dwell, s.
        min_rotation_s: the shortest turn, s (a turn of angle 0 lasts this long).
        max_angle_rad: the largest |turn angle|, rad (without an angle range).
        accel_limit_radps2: the turntable's peak acceleration limit, rad/s^2 (None: none).
        angle_range_rad: the turntable's angle range about each axis, +-rad from the start
            (cable wrap; None: none); with it the turns reach at most 2 R.

    Example:
        >>> t = Template(axes=("z", "z"), total_s=300.0)
        >>> t.positions
        3
    """

    axes: tuple  # rotation axes, "x" / "y" / "z", one per rotation
    total_s: float = 600.0
    rate_limit_radps: float = units.DEG * scheme.DEFAULT_RATE_LIMIT_DPS
    min_dwell_s: float = 10.0
    min_rotation_s: float = 2.0
    max_angle_rad: float = 1.25 * math.pi
    accel_limit_radps2: float | None = None
    angle_range_rad: float | None = None

    @property
    def largest_turn_rad(self) -> float:
        """The largest |turn angle| of the template, rad."""
        return self.max_angle_rad if self.angle_range_rad is None else 2.0 * self.angle_range_rad

    @property
    def positions(self) -> int:
        """The number of dwell positions, one more than the turns."""
        return len(self.axes) + 1


class Params(NamedTuple):
    """The unconstrained design variables (a pytree); every value is a feasible scheme.

    Attributes:
        dwell_logits: (P,) logits of the dwells' shares of the free time.
        angle_raw: (P-1,) ``arctanh(angle / max_angle)`` of the turns; with an angle range,
            ``arctanh(position / R)`` of the table's position about each turn's axis after it.
    """

    dwell_logits: jnp.ndarray  # (P,)
    angle_raw: jnp.ndarray  # (P-1,)


def check_template(t: Template) -> Template:
    """``t`` if it is valid and every value of its variables is a feasible scheme.

    Args:
        t: the template.

    Returns:
        ``t``.

    Raises:
        ValueError: naming the field and the value: no turns, an unknown axis, a time, rate
            or dwell that is not positive, or a total time too short for the longest turns.

    Example:
        >>> check_template(Template(axes=("z", "z"), total_s=50.0))
        Traceback (most recent call last):
        ValueError: total_time_s: 50 s cannot hold 3 dwells of 10 s and 2 turns of up to 225 deg at 36 deg/s
    """
    if not t.axes:
        raise ValueError("axes: a template needs at least one rotation")
    for i, a in enumerate(t.axes):
        validate.one_of(f"axes[{i}]", a, scheme.AXES)
    validate.positive("total_time_s", t.total_s)
    validate.positive("rate_limit_dps", units.rad_to_deg(t.rate_limit_radps))
    validate.positive("min_dwell_s", t.min_dwell_s)
    if t.accel_limit_radps2 is not None:
        validate.positive("accel_limit_dps2", units.rad_to_deg(t.accel_limit_radps2))
    if t.angle_range_rad is not None:
        validate.positive("angle_range_deg", units.rad_to_deg(t.angle_range_rad))
    worst = (t.positions - 1) * float(rotation_durations(t, jnp.asarray([t.largest_turn_rad]))[0]) + t.positions * t.min_dwell_s
    if worst >= t.total_s:
        accel = "" if t.accel_limit_radps2 is None else f" and {units.rad_to_deg(t.accel_limit_radps2):g} deg/s^2"
        raise ValueError(
            f"total_time_s: {t.total_s:g} s cannot hold {t.positions} dwells of {t.min_dwell_s:g} s and "
            f"{t.positions - 1} turns of up to {units.rad_to_deg(t.largest_turn_rad):g} deg "
            f"at {units.rad_to_deg(t.rate_limit_radps):g} deg/s" + accel
        )
    return t


def angles(t: Template, p: Params):
    """The turn angles ``max_angle tanh(angle_raw)``, or with an angle range the steps between table positions.

    Args:
        t: the template.
        p: the variables.

    Returns:
        (P-1,) angles, rad.

    Example:
        >>> import math
        >>> t = Template(axes=("z", "y", "z"), angle_range_rad=math.pi / 2)
        >>> [round(math.degrees(a), 3) for a in angles(t, Params(jnp.zeros(4), jnp.arctanh(jnp.asarray([0.5, 0.5, -1 / 3]))))]
        [45.0, 45.0, -75.0]
    """
    if t.angle_range_rad is None:
        return t.max_angle_rad * jnp.tanh(p.angle_raw)
    pos = t.angle_range_rad * jnp.tanh(p.angle_raw)
    out = []
    for i, a in enumerate(t.axes):
        before = [j for j in range(i) if t.axes[j] == a]
        out.append(pos[i] - pos[before[-1]] if before else pos[i])
    return jnp.stack(out)


def rotation_durations(t: Template, ang):
    """The rate- and acceleration-limited turn durations.

    ``sqrt((2 |angle| / rate_limit)^2 + 6 |angle| / accel_limit + min_rotation^2)``.

    Args:
        t: the template.
        ang: turn angles, rad.

    Returns:
        The turn durations, s (the S-curve's peak rate ``2 |angle| / duration`` and peak
        acceleration ``6 |angle| / duration^2`` stay below the limits).

    Example:
        >>> import math
        >>> t = Template(axes=("z",), min_rotation_s=0.0)
        >>> round(float(rotation_durations(t, jnp.asarray([math.pi]))[0]), 3)
        10.0
        >>> round(float(rotation_durations(t._replace(accel_limit_radps2=math.radians(2.0)), jnp.asarray([math.pi]))[0]), 3)
        25.298
    """
    d2 = (2.0 * ang / t.rate_limit_radps) ** 2 + t.min_rotation_s**2
    if t.accel_limit_radps2 is not None:
        d2 = d2 + 6.0 * jnp.abs(ang) / t.accel_limit_radps2
    return jnp.sqrt(d2)


def dwells(t: Template, p: Params):
    """The dwell durations: the minimum dwell plus a softmax share of the free time.

    Args:
        t: the template.
        p: the variables.

    Returns:
        (P,) dwell durations, s; with the turns they sum to ``t.total_s``.
    """
    rot = rotation_durations(t, angles(t, p))
    free = t.total_s - jnp.sum(rot) - t.positions * t.min_dwell_s
    return t.min_dwell_s + jax.nn.softmax(p.dwell_logits) * free


def to_profile(t: Template, p: Params) -> scheme.Profile:
    """The turntable profile of the variables (differentiable in ``p``).

    Args:
        t: the template.
        p: the variables.

    Returns:
        A :class:`~aligncore.physics.scheme.Profile` with segments [dwell, turn, dwell, ..., dwell]
        (durations s, angles rad, ramps as half the turn).
    """
    ang = angles(t, p)
    rot = rotation_durations(t, ang)
    dw = dwells(t, p)
    P = t.positions
    dur = jnp.zeros(2 * P - 1, dw.dtype).at[0::2].set(dw).at[1::2].set(rot)
    agl = jnp.zeros(2 * P - 1, dw.dtype).at[1::2].set(ang)
    axis = np.zeros((2 * P - 1, 3))
    for i, a in enumerate(t.axes):
        axis[2 * i + 1, scheme.AXES.index(a)] = 1.0
    return scheme.Profile(dur, agl, jnp.full(2 * P - 1, 0.5, dw.dtype), jnp.asarray(axis, dw.dtype))


def to_scheme(t: Template, p: Params, name="optimized") -> scheme.Scheme:
    """The scheme of the variables (a turn of exactly 0 deg becomes a dwell of its duration).

    Args:
        t: the template.
        p: the variables.
        name: the scheme's name.

    Returns:
        A validated :class:`~aligncore.physics.scheme.Scheme` lasting ``t.total_s``.

    Example:
        >>> from aligncore.physics import scheme
        >>> t = Template(axes=("z",), total_s=100.0)
        >>> s = to_scheme(t, Params(jnp.zeros(2), jnp.ones(1)))
        >>> len(s.segments), round(scheme.total_time_s(s), 3)
        (3, 100.0)
    """
    ang = np.asarray(angles(t, p))
    rot = np.asarray(rotation_durations(t, jnp.asarray(ang)))
    dw = np.asarray(dwells(t, p))
    segs = []
    for j in range(t.positions):
        segs.append(scheme.Dwell(float(dw[j])))
        if j < len(t.axes):  # a turn of exactly 0 deg is a dwell of its duration
            segs.append(scheme.Rotate(t.axes[j], float(ang[j]), float(rot[j])) if ang[j] != 0.0 else scheme.Dwell(float(rot[j])))
    return scheme.Scheme(name, segs)


def from_scheme(t: Template, s: scheme.Scheme) -> Params:
    """Variables that reproduce a scheme of the template's shape.

    The scheme's turn durations are replaced by the template's rate-limited ones, so the
    dwells absorb the difference.

    Args:
        t: the template.
        s: a scheme of ``t.positions`` dwells separated by turns about ``t.axes``.

    Returns:
        The :class:`Params`.

    Raises:
        ValueError: the scheme is not of the template's shape or axes, or turns too far.
    """
    segs = s.segments
    if len(segs) != 2 * t.positions - 1 or any(isinstance(x, scheme.Rotate) != (i % 2 == 1) for i, x in enumerate(segs)):
        raise ValueError(
            f"start: scheme {s.name!r} is not {t.positions} dwells separated by {t.positions - 1} turns, one turn "
            "between two dwells (the shape a design varies)"
        )
    for i, a in enumerate(t.axes):
        if segs[2 * i + 1].axis != a:
            raise ValueError(f"axes[{i}]: template turns about {a}, scheme {s.name!r} about {segs[2 * i + 1].axis}")
    ang = np.asarray([segs[2 * i + 1].angle_rad for i in range(len(t.axes))])
    if t.angle_range_rad is None:
        if np.any(np.abs(ang) >= t.max_angle_rad):
            raise ValueError(f"start: a turn of scheme {s.name!r} exceeds the template's maximum angle")
        raw = np.arctanh(ang / t.max_angle_rad)
    else:
        pos = np.asarray([sum(ang[j] for j in range(i + 1) if t.axes[j] == t.axes[i]) for i in range(len(t.axes))])
        if np.any(np.abs(pos) >= t.angle_range_rad):
            i = int(np.argmax(np.abs(pos)))
            raise ValueError(
                f"start: scheme {s.name!r} turns the table to {units.rad_to_deg(pos[i]):g} deg about {t.axes[i]}, "
                f"not within the angle range +-{units.rad_to_deg(t.angle_range_rad):g} deg"
            )
        raw = np.arctanh(pos / t.angle_range_rad)
    dw = np.asarray([segs[2 * j].duration_s for j in range(t.positions)])
    share = np.clip(dw - t.min_dwell_s, 1e-6, None)
    share = share / share.sum()
    return Params(jnp.asarray(np.log(share)), jnp.asarray(raw))
