"""Gradient-based scheme design with optax: jit-compiled steps, every iterate logged in
physical units, best feasible iterate kept."""

import json
import time
from typing import Callable, NamedTuple

import jax
import numpy as np
import optax

from aligncore import units
from aligncore.io import scheme_files

from . import parametrize


class Iterate(NamedTuple):
    iteration: int
    objective_arcsec: float
    dwells_s: list
    angles_deg: list
    turn_durations_s: list
    elapsed_s: float


def describe(t: parametrize.Template, p: parametrize.Params, it, value, elapsed) -> Iterate:
    ang = parametrize.angles(t, p)
    return Iterate(it, float(value), np.asarray(parametrize.dwells(t, p)).round(3).tolist(),
                   np.asarray(units.rad_to_deg(ang)).round(3).tolist(),
                   np.asarray(parametrize.rotation_durations(t, ang)).round(3).tolist(), elapsed)


def optimize(objective: Callable, template: parametrize.Template, params0: parametrize.Params, method="lbfgs",
             iterations=40, learning_rate=0.05, log: Callable[[Iterate], None] | None = None):
    """Minimise ``objective(params)`` (arcsec). Returns (best params, list of Iterate).

    method "adam": optax.adam on the unconstrained variables (every iterate feasible by the
    parametrisation); "lbfgs": optax.lbfgs with its zoom line search.
    """
    value_and_grad = jax.jit(jax.value_and_grad(objective))
    if method == "adam":
        opt = optax.adam(learning_rate)
    elif method == "lbfgs":
        opt = optax.lbfgs()
    else:
        raise ValueError(f"method: must be one of adam, lbfgs; got {method!r}")
    state = opt.init(params0)

    @jax.jit
    def step(p, state):
        if method == "lbfgs":
            v, g = optax.value_and_grad_from_state(objective)(p, state=state)
            upd, state = opt.update(g, state, p, value=v, grad=g, value_fn=objective)
        else:
            v, g = value_and_grad(p)
            upd, state = opt.update(g, state, p)
        return optax.apply_updates(p, upd), state, v

    history = []
    best_p, best_v = params0, float(value_and_grad(params0)[0])
    p = params0
    t0 = time.perf_counter()
    it0 = describe(template, params0, 0, best_v, 0.0)
    history.append(it0)
    if log:
        log(it0)
    for i in range(1, iterations + 1):
        p_new, state, v_prev = step(p, state)
        v = float(value_and_grad(p_new)[0]) if method == "adam" else float(objective(p_new))
        if not np.isfinite(v):
            break
        p = p_new
        it = describe(template, p, i, v, time.perf_counter() - t0)
        history.append(it)
        if log:
            log(it)
        if v < best_v:
            best_p, best_v = p, v
    return best_p, history


def report(template, history, best_scheme, preset_objectives, objective_name, settings) -> str:
    best = min(history, key=lambda h: h.objective_arcsec)
    return json.dumps({
        "objective": objective_name,
        "best_objective_arcsec": best.objective_arcsec,
        "best_iteration": best.iteration,
        "scheme": scheme_files.to_dict(best_scheme),
        "template": {"axes": list(template.axes), "total_time_s": template.total_s,
                     "rate_limit_dps": units.rad_to_deg(template.rate_limit_radps), "min_dwell_s": template.min_dwell_s,
                     "max_angle_deg": units.rad_to_deg(template.max_angle_rad)},
        "presets_objective_arcsec": preset_objectives,
        "history": [h._asdict() for h in history],
        "settings": settings,
    }, indent=2) + "\n"
