"""The design layer's parameter objects: the turntable's limits and the optimiser's settings.

Every design entry point (:func:`~optimize.optimize_scheme`, :func:`~optimize.sweep_time`,
:func:`~optimize.shortest_time`, :func:`~optimize.minimize`, :func:`~optimize.minimize_starts`)
takes them as ``turntable=`` and ``optimiser=`` (and the devices as ``execution=``, an
:class:`aligncore.Execution`), so each default has one home: the fields' defaults here, and
:data:`SWEEP_OPTIMISER` for the designs of a sweep or a target search. Both validate as they are
built, like :class:`aligncore.Execution`, and name the field and the value they refuse.

Example:
    >>> Turntable(rate_limit_dps=20.0, accel_limit_dps2=5.0)
    Turntable(rate_limit_dps=20.0, accel_limit_dps2=5.0, angle_range_deg=None, min_dwell_s=10.0)
    >>> Optimiser(iterations=0)
    Traceback (most recent call last):
    ValueError: iterations: must be a whole number >= 1, got 0
"""

from typing import NamedTuple

from aligncore import units
from aligncore._base import validate
from aligncore.physics import scheme as scheme_mod

from . import parametrize

#: The optimisers :class:`Optimiser` takes: optax L-BFGS with a zoom line search, or Adam.
METHODS = ("lbfgs", "adam")


class _TurntableFields(NamedTuple):
    rate_limit_dps: float
    accel_limit_dps2: float | None
    angle_range_deg: float | None
    min_dwell_s: float


class Turntable(_TurntableFields):
    """The turntable's limits that every designed scheme keeps (edge units; validated).

    Args:
        rate_limit_dps: peak rate, deg/s (> 0; default the paper's turntable,
            :data:`aligncore.physics.scheme.DEFAULT_RATE_LIMIT_DPS`).
        accel_limit_dps2: peak acceleration, deg/s^2 (> 0), or None (default): none; the turns
            lengthen to keep it (:func:`~optimize.parametrize.rotation_durations`).
        angle_range_deg: the angle range about each axis, +-deg from the start (cable wrap; > 0),
            or None (default): none.
        min_dwell_s: the shortest dwell, s (> 0; default the template's,
            :class:`~optimize.parametrize.Template`).

    Raises:
        ValueError: a limit is not a finite number > 0 (the message names the field and the value).
    """

    __slots__ = ()

    def __new__(
        cls,
        rate_limit_dps: float = scheme_mod.DEFAULT_RATE_LIMIT_DPS,
        accel_limit_dps2: float | None = None,
        angle_range_deg: float | None = None,
        min_dwell_s: float = parametrize.Template._field_defaults["min_dwell_s"],
    ):
        """Check every limit (> 0, finite; the optional ones also None) and keep it as a float."""
        opt = lambda field, v: None if v is None else validate.positive(field, v)  # noqa: E731
        return super().__new__(
            cls,
            validate.positive("rate_limit_dps", rate_limit_dps),
            opt("accel_limit_dps2", accel_limit_dps2),
            opt("angle_range_deg", angle_range_deg),
            validate.positive("min_dwell_s", min_dwell_s),
        )

    def _replace(self, **changes) -> "Turntable":
        """A copy with ``changes``, validated as a new one is (:func:`aligncore._base.validate.replaced`)."""
        return validate.replaced(self, changes)

    def template_fields(self) -> dict:
        """The :class:`~optimize.parametrize.Template` fields (SI) of these limits.

        Example:
            >>> sorted(Turntable(36.0, accel_limit_dps2=2.0).template_fields())
            ['accel_limit_radps2', 'angle_range_rad', 'min_dwell_s', 'rate_limit_radps']
        """
        rad = lambda v: None if v is None else units.deg_to_rad(v)  # noqa: E731
        return {
            "rate_limit_radps": rad(self.rate_limit_dps),
            "min_dwell_s": self.min_dwell_s,
            "accel_limit_radps2": rad(self.accel_limit_dps2),
            "angle_range_rad": rad(self.angle_range_deg),
        }

    def outside(self, s: scheme_mod.Scheme) -> str:
        """Why scheme ``s`` does not fit these limits (every reason, joined), or ``""`` where it does."""
        checks = [lambda: scheme_mod.check_rate_limit(s, self.rate_limit_dps)]
        if self.accel_limit_dps2 is not None:
            checks.append(lambda: scheme_mod.check_accel_limit(s, self.accel_limit_dps2))
        if self.angle_range_deg is not None:
            checks.append(lambda: scheme_mod.check_angle_range(s, self.angle_range_deg))
        why = []
        for check in checks:
            try:
                check()
            except ValueError as e:
                why.append(str(e))
        return "; ".join(why)


class _OptimiserFields(NamedTuple):
    method: str
    learning_rate: float
    iterations: int
    tol_arcsec: float


class Optimiser(_OptimiserFields):
    """How a design is optimised (validated).

    Args:
        method: ``"lbfgs"`` (optax L-BFGS with a zoom line search; default) or ``"adam"``.
        learning_rate: Adam's step size, no unit (> 0; unused by L-BFGS).
        iterations: the most optimiser steps (a whole number >= 1).
        tol_arcsec: stop (``"converged"``) once the best objective improved by less than this over
            the last :data:`~optimize.minimizer.PATIENCE` iterations, arcsec (>= 0; 0: every iteration).

    Raises:
        ValueError: a setting is not valid (the message names the field and the value).
    """

    __slots__ = ()

    def __new__(cls, method: str = "lbfgs", learning_rate: float = 0.05, iterations: int = 25, tol_arcsec: float = 0.0):
        """Check every setting and keep the numbers as float / int."""
        validate.one_of("method", method, METHODS)
        if not validate.is_whole(iterations) or iterations < 1:
            raise ValueError(f"iterations: must be a whole number >= 1, got {iterations!r}")
        return super().__new__(
            cls,
            method,
            validate.positive("learning_rate", learning_rate),
            int(iterations),
            validate.nonnegative("tol_arcsec", tol_arcsec),
        )

    def _replace(self, **changes) -> "Optimiser":
        """A copy with ``changes``, validated as a new one is.

        Example:
            >>> Optimiser()._replace(iterations=3).iterations
            3
        """
        return validate.replaced(self, changes)


#: The optimiser of each design in :func:`~optimize.sweep_time` and :func:`~optimize.shortest_time`:
#: more iterations, and a tolerance that stops each of the many designs once it has settled.
SWEEP_OPTIMISER = Optimiser(iterations=40, tol_arcsec=1e-3)


def check_turntable(turntable) -> Turntable:
    """``turntable`` if it is a :class:`Turntable`, else ValueError naming it."""
    if not isinstance(turntable, Turntable):
        raise ValueError(f"turntable: expected an optimize.Turntable, got {turntable!r}")
    return turntable


def check_optimiser(optimiser) -> Optimiser:
    """``optimiser`` if it is an :class:`Optimiser`, else ValueError naming it."""
    if not isinstance(optimiser, Optimiser):
        raise ValueError(f"optimiser: expected an optimize.Optimiser, got {optimiser!r}")
    return optimiser
