"""Gradient-based scheme design with optax, and the reason the optimiser stopped.

The steps are jit-compiled, every iterate is logged in physical units and the best finite
iterate is kept.

:func:`minimize` is the optimiser (it returns an :class:`Optimum` with its stop reason). Stop
reasons:

* ``"iterations exhausted"``: every requested iteration ran;
* ``"non-finite objective at iteration k"``: iterate k's objective was NaN or infinite; it is
  dropped and the best finite iterate is kept;
* ``"interrupted"``: a KeyboardInterrupt arrived after the start was evaluated; the best
  iterate so far is kept;
* ``"converged"``: with ``tol_arcsec > 0``, the best objective improved by less than
  ``tol_arcsec`` over the last :data:`PATIENCE` iterations.

With ``on_failure="raise"`` the last two raise instead (:class:`DesignError`, or the
KeyboardInterrupt itself).
"""

import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from aligncore import units
from aligncore._base import validate
from aligncore.io import json_files, scheme_files

from . import options, parametrize

METHODS = options.METHODS
ON_FAILURE = ("stop", "raise")
ITERATIONS_EXHAUSTED = "iterations exhausted"
INTERRUPTED = "interrupted"
CONVERGED = "converged"
#: Iterations over which the best objective must improve by ``tol_arcsec`` to go on.
PATIENCE = 3


def converged(values, tol_arcsec: float) -> bool:
    """Whether the best of ``values`` (the start first) improved by less than ``tol_arcsec`` over the last :data:`PATIENCE`.

    Args:
        values: the objectives so far, arcsec, iteration 0 first.
        tol_arcsec: the tolerance, arcsec (0: never converged).

    Example:
        >>> converged([17.0, 14.5, 14.2, 14.1999, 14.1999, 14.1998], 1e-3)
        True
        >>> converged([17.0, 14.5, 14.2, 14.1999, 14.1999, 14.1998], 0.0)
        False
    """
    if tol_arcsec <= 0 or len(values) <= PATIENCE:
        return False
    return min(values[:-PATIENCE]) - min(values) < tol_arcsec


def non_finite_at(iteration: int) -> str:
    """The stop reason of a non-finite objective at iterate ``iteration``.

    Args:
        iteration: the iterate whose objective was NaN or infinite (1 = the first step).

    Returns:
        ``"non-finite objective at iteration k"``.

    Example:
        >>> non_finite_at(3)
        'non-finite objective at iteration 3'
    """
    return f"non-finite objective at iteration {iteration}"


class DesignError(ValueError):
    """A design that failed.

    Raised for a non-finite objective (at the start, or later with ``on_failure="raise"``) or
    an unhealthy covariance of the best design (with ``on_failure="raise"``).

    Attributes:
        stop_reason: the reason, in the words of the stop reasons (e.g. ``"non-finite
            objective at iteration 4"``).
        history: the finite iterates (:class:`Iterate`) computed before the failure.
    """

    def __init__(self, message: str, stop_reason: str = "", history: tuple = ()):
        """Make the error of ``message``, with its stop reason and the finite iterates so far."""
        super().__init__(message)
        self.stop_reason = stop_reason
        self.history = tuple(history)


class Iterate(NamedTuple):
    """One iterate of a design, in physical units.

    Attributes:
        iteration: 0 for the start, then 1, 2, ...
        objective_arcsec: the objective, arcsec.
        dwells_s: the dwell durations, s (rounded to 1 ms).
        angles_deg: the turn angles, deg (rounded to 1e-3 deg).
        turn_durations_s: the turn durations, s (rounded to 1 ms).
        elapsed_s: wall time since the first step started, s.
    """

    iteration: int
    objective_arcsec: float
    dwells_s: list
    angles_deg: list
    turn_durations_s: list
    elapsed_s: float


class Optimum(NamedTuple):
    """What :func:`minimize` found.

    Attributes:
        params: the variables of the best finite iterate (:class:`~optimize.parametrize.Params`).
        history: every finite iterate (:class:`Iterate`), the start first.
        stop_reason: why the optimiser stopped (see the module's docstring).
    """

    params: parametrize.Params
    history: tuple
    stop_reason: str

    @property
    def best(self) -> Iterate:
        """The iterate of :attr:`params` (the lowest objective; the earliest of equal ones)."""
        return min(self.history, key=lambda h: h.objective_arcsec)


def describe(t: parametrize.Template, p: parametrize.Params, it, value, elapsed) -> Iterate:
    """The :class:`Iterate` of variables ``p``.

    Args:
        t: the template.
        p: the variables.
        it: the iteration number.
        value: the objective, arcsec.
        elapsed: wall time, s.

    Returns:
        The iterate, with durations and angles in s and deg.

    Example:
        >>> from optimize import parametrize as pz
        >>> import jax.numpy as jnp
        >>> t = pz.Template(axes=("z",), total_s=100.0)
        >>> describe(t, pz.Params(jnp.zeros(2), jnp.zeros(1)), 0, 12.5, 0.0).dwells_s
        [49.0, 49.0]
    """
    ang = parametrize.angles(t, p)
    return Iterate(
        it,
        float(value),
        np.asarray(parametrize.dwells(t, p)).round(3).tolist(),
        np.asarray(units.rad_to_deg(ang)).round(3).tolist(),
        np.asarray(parametrize.rotation_durations(t, ang)).round(3).tolist(),
        elapsed,
    )


def check_on_failure(on_failure: str) -> str:
    """``on_failure`` if it is ``"stop"`` or ``"raise"``, else ValueError naming it.

    Example:
        >>> check_on_failure("ignore")
        Traceback (most recent call last):
        ValueError: on_failure: must be one of stop, raise; got 'ignore'
    """
    validate.one_of("on_failure", on_failure, ON_FAILURE)
    return on_failure


def _step(objective: Callable, opt, method: str):
    """One optimiser step ``(params, state) -> (params, state, value)`` of ``opt`` (optax) on ``objective``."""

    def step(p, state):
        if method == "lbfgs":
            v, g = optax.value_and_grad_from_state(objective)(p, state=state)
            upd, state = opt.update(g, state, p, value=v, grad=g, value_fn=objective)
        else:
            v, g = jax.value_and_grad(objective)(p)
            upd, state = opt.update(g, state, p)
        return optax.apply_updates(p, upd), state, v

    return step


def _optax(optimiser: options.Optimiser):
    """The optax transformation of ``optimiser``."""
    return optax.adam(optimiser.learning_rate) if optimiser.method == "adam" else optax.lbfgs()


def minimize(
    objective: Callable,
    template: parametrize.Template,
    params0: parametrize.Params,
    *,
    optimiser: options.Optimiser = options.Optimiser(),
    log: Callable[[Iterate], None] | None = None,
    on_failure: str = "stop",
) -> Optimum:
    """Minimise ``objective(params)`` (arcsec) from ``params0``.

    Method "adam": optax.adam on the unconstrained variables (every iterate feasible by the
    parametrisation); "lbfgs": optax.lbfgs with its zoom line search.

    Args:
        objective: differentiable function of :class:`~optimize.parametrize.Params`, arcsec.
        template: the template of the variables (to describe the iterates).
        params0: the start.
        optimiser: the method, its step size, the most iterations and the convergence
            tolerance (:class:`~optimize.options.Optimiser`; ``tol_arcsec > 0`` stops
            (``"converged"``) once the best objective improved by less than it over the last
            :data:`PATIENCE` iterations).
        log: called with each finite :class:`Iterate` as it is computed, the start first.
        on_failure: ``"stop"``: a non-finite objective or a KeyboardInterrupt stops the
            optimiser, which returns the best finite iterate so far and the stop reason;
            ``"raise"``: the former raises :class:`DesignError`, the latter propagates.

    Returns:
        An :class:`Optimum`: the best variables, the history and the stop reason.

    Raises:
        DesignError: the start's objective is not finite (in either mode), or a later one
            with ``on_failure="raise"``.
        ValueError: an option is not valid.

    Example:
        >>> import jax.numpy as jnp
        >>> from optimize import parametrize as pz
        >>> t = pz.Template(axes=("z",), total_s=100.0)
        >>> bowl = lambda p: jnp.sum((p.dwell_logits - jnp.array([0.5, -0.5])) ** 2) + jnp.sum(p.angle_raw ** 2)
        >>> from optimize.options import Optimiser
        >>> res = minimize(bowl, t, pz.Params(jnp.zeros(2), jnp.ones(1)), optimiser=Optimiser(iterations=3))
        >>> res.stop_reason, len(res.history), res.best.objective_arcsec < 1e-6
        ('iterations exhausted', 4, True)
    """
    options.check_optimiser(optimiser)
    check_on_failure(on_failure)
    iterations, tol_arcsec = optimiser.iterations, optimiser.tol_arcsec
    params0 = _strongly_typed(params0)
    value = jax.jit(objective)  # every value the loop reads: one program, no gradient
    opt = _optax(optimiser)
    state = _strongly_typed(opt.init(params0))
    step = jax.jit(_step(objective, opt, optimiser.method))

    history = []
    best_p, best_v = params0, float(value(params0))
    if not np.isfinite(best_v):
        raise DesignError(
            f"objective: non-finite ({best_v}) at the start (iteration 0); nothing to design from", non_finite_at(0)
        )
    p = params0
    t0 = time.perf_counter()
    it0 = describe(template, params0, 0, best_v, 0.0)
    history.append(it0)
    if log:
        log(it0)
    reason = ITERATIONS_EXHAUSTED
    try:
        for i in range(1, iterations + 1):
            p_new, state, _ = step(p, state)
            v = float(value(p_new))
            if not np.isfinite(v):
                reason = non_finite_at(i)
                if on_failure == "raise":
                    b = min(history, key=lambda h: h.objective_arcsec)
                    raise DesignError(
                        f"objective: non-finite ({v}) at iteration {i}; the best finite iterate was "
                        f"iteration {b.iteration} ({b.objective_arcsec:.3f} arcsec)",
                        reason,
                        history,
                    )
                break
            p = p_new
            it = describe(template, p, i, v, time.perf_counter() - t0)
            history.append(it)
            if v < best_v:
                best_p, best_v = p, v
            if log:
                log(it)
            if converged([h.objective_arcsec for h in history], tol_arcsec):
                reason = CONVERGED
                break
    except KeyboardInterrupt:
        if on_failure == "raise":
            raise
        reason = INTERRUPTED
    return Optimum(best_p, tuple(history), reason)


def _strongly_typed(state):
    """``state`` (parameters or optimiser state) with no weakly typed leaf.

    The step returns strong types; a weak leaf in the first call would compile it a second time.
    """
    return jax.tree.map(lambda x: jnp.asarray(x, dtype=jnp.result_type(x)), state)


def _where(mask, new, old):
    """Per start (leading axis): ``new`` where ``mask``, else ``old``, leaf by leaf."""

    def pick(a, b):
        m = jnp.reshape(mask, mask.shape + (1,) * (jnp.ndim(a) - 1))
        return jnp.where(m, a, b)

    return jax.tree.map(pick, new, old)


def _row(tree, k):
    return jax.tree.map(lambda x: x[k], tree)


def minimize_starts(
    objective: Callable,
    template: parametrize.Template,
    starts: parametrize.Params,
    *,
    optimiser: options.Optimiser = options.Optimiser(),
    log: Callable[[int, Iterate], None] | None = None,
    on_failure: str = "stop",
    n_devices: int = 1,
) -> tuple:
    """Minimise ``objective(params)`` (arcsec) from K starts at once: one vmapped optimiser, sharded over devices.

    The same optimiser as :func:`minimize`, its steps vmapped over the starts (the leading axis
    of every leaf of ``starts``) and the batch sharded over the first ``n_devices`` local
    devices. A start whose objective turns non-finite is frozen at its best iterate (its stop
    reason says where); the others go on. A landscape with several local minima (turn signs
    left free) is why: one start finds one minimum.

    Args:
        objective: differentiable function of :class:`~optimize.parametrize.Params`, arcsec.
        template: the template of the variables.
        starts: K starts, every leaf with a leading axis of K.
        optimiser: as in :func:`minimize`; a start whose best objective improved by less than
            its ``tol_arcsec`` over the last :data:`PATIENCE` iterations is frozen as ``"converged"``.
        on_failure: ``"stop"`` or ``"raise"`` (as in :func:`minimize`, per start).
        log: called as ``log(k, iterate)`` with each finite :class:`Iterate` of start k.
        n_devices: local devices the starts are sharded over (K is padded to a multiple).

    Returns:
        One :class:`Optimum` per start, in order.

    Raises:
        DesignError: a start's objective is not finite, or a later one with ``on_failure="raise"``.
        ValueError: an option is not valid.

    Example:
        >>> import jax.numpy as jnp
        >>> from optimize import parametrize as pz
        >>> t = pz.Template(axes=("z",), total_s=100.0)
        >>> bowl = lambda p: jnp.sum((p.dwell_logits - 0.5) ** 2) + jnp.sum(p.angle_raw ** 2)
        >>> from optimize.options import Optimiser
        >>> starts = pz.Params(jnp.zeros((2, 2)), jnp.asarray([[1.0], [-2.0]]))
        >>> res = minimize_starts(bowl, t, starts, optimiser=Optimiser(iterations=3))
        >>> [r.best.objective_arcsec < 1e-6 for r in res]
        [True, True]
    """
    options.check_optimiser(optimiser)
    check_on_failure(on_failure)
    iterations, tol_arcsec = optimiser.iterations, optimiser.tol_arcsec
    if isinstance(n_devices, bool) or not isinstance(n_devices, int) or not 1 <= n_devices <= len(jax.local_devices()):
        raise ValueError(f"devices: must be between 1 and {len(jax.local_devices())}, got {n_devices!r}")
    k = int(np.shape(jax.tree.leaves(starts)[0])[0])
    pad = (-k) % n_devices
    p = _strongly_typed(
        jax.tree.map(lambda x: jnp.concatenate([jnp.asarray(x), jnp.repeat(jnp.asarray(x)[-1:], pad, axis=0)]), starts)
    )
    if n_devices > 1:
        mesh = jax.sharding.Mesh(np.asarray(jax.local_devices()[:n_devices]), ("starts",))
        p = jax.device_put(p, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("starts")))
    opt = _optax(optimiser)
    values = jax.jit(jax.vmap(objective))
    one_step = _step(objective, opt, optimiser.method)
    step = jax.jit(jax.vmap(lambda p, state: one_step(p, state)[:2]))
    state = _strongly_typed(jax.jit(jax.vmap(opt.init))(p))
    v0 = np.asarray(values(p))[:k]
    if not np.all(np.isfinite(v0)):
        bad = int(np.flatnonzero(~np.isfinite(v0))[0])
        raise DesignError(
            f"objective: non-finite ({v0[bad]}) at start {bad} (iteration 0); nothing to design from", non_finite_at(0)
        )
    t0 = time.perf_counter()
    history = [[describe(template, _row(p, j), 0, v0[j], 0.0)] for j in range(k)]
    best_p, best_v = [_row(p, j) for j in range(k)], v0.copy()
    reasons = [ITERATIONS_EXHAUSTED] * k
    active = np.ones(k + pad, bool)
    if log:
        for j in range(k):
            log(j, history[j][0])
    try:
        for i in range(1, iterations + 1):
            p_new, s_new = step(p, state)
            v = np.asarray(values(p_new))
            for j in np.flatnonzero(active[:k] & ~np.isfinite(v[:k])):
                reasons[j] = non_finite_at(i)
                if on_failure == "raise":
                    b = min(history[j], key=lambda h: h.objective_arcsec)
                    raise DesignError(
                        f"objective: non-finite ({v[j]}) at iteration {i} of start {j}; its best finite iterate was "
                        f"iteration {b.iteration} ({b.objective_arcsec:.3f} arcsec)",
                        reasons[j],
                        tuple(history[j]),
                    )
            active &= np.isfinite(v)
            mask = jnp.asarray(active)
            p, state = _where(mask, p_new, p), _where(mask, s_new, state)
            for j in np.flatnonzero(active[:k]):
                it = describe(template, _row(p, j), i, v[j], time.perf_counter() - t0)
                history[j].append(it)
                if v[j] < best_v[j]:
                    best_p[j], best_v[j] = _row(p, j), v[j]
                if log:
                    log(int(j), it)
                if converged([h.objective_arcsec for h in history[j]], tol_arcsec):
                    reasons[j] = CONVERGED
                    active[j] = False
            if not active[:k].any():
                break
    except KeyboardInterrupt:
        if on_failure == "raise":
            raise
        reasons = [INTERRUPTED if r == ITERATIONS_EXHAUSTED else r for r in reasons]
    return tuple(Optimum(best_p[j], tuple(history[j]), reasons[j]) for j in range(k))


def report(template, history, best_scheme, preset_objectives, objective_name, settings, stop_reason=None, starts=None) -> str:
    """The text of report.json.

    It holds the best iterate, its scheme, the template, the presets' objectives, the history
    and the settings.

    Args:
        template: the :class:`~optimize.parametrize.Template`.
        history: the iterates (:class:`Iterate`).
        best_scheme: the designed :class:`~aligncore.physics.scheme.Scheme`.
        preset_objectives: preset name -> objective, arcsec.
        objective_name: ``"final"``, ``"anytime"`` or a custom objective's name.
        settings: JSON-ready settings.
        stop_reason: why the optimiser stopped (written after ``best_iteration``; left out when None).
        starts: JSON-ready results of every start of a multi-start design (written last; left out when None).

    Returns:
        The JSON text, indented, with a final newline.
    """
    best = min(history, key=lambda h: h.objective_arcsec)
    head = {"objective": objective_name, "best_objective_arcsec": best.objective_arcsec, "best_iteration": best.iteration}
    if stop_reason is not None:
        head["stop_reason"] = stop_reason
    doc = {
        **head,
        "scheme": scheme_files.to_dict(best_scheme),
        "template": {
            "axes": list(template.axes),
            "total_time_s": template.total_s,
            "rate_limit_dps": units.rad_to_deg(template.rate_limit_radps),
            "min_dwell_s": template.min_dwell_s,
            "max_angle_deg": units.rad_to_deg(template.max_angle_rad),
        },
        "presets_objective_arcsec": preset_objectives,
        "history": [h._asdict() for h in history],
        "settings": settings,
    }
    if starts is not None:
        doc["starts"] = starts
    return json_files.dumps(doc, indent=2) + "\n"
