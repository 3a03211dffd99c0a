# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""Kalman algebra in scaled units: predict, gain, Joseph update, health of P and run checks.

Every matrix here is in the filter's scaled units (``x = S x_s``, so P is O(1)); n is the
number of states, 3 the size of the velocity measurement. The gain is solved by Cholesky
(no explicit inverse) and every updated covariance is symmetrised.

:func:`check_records` is the failure policy of a run asked for ``checks=True``: it adds
``jax.experimental.checkify`` checks on the records (nothing is added without it), and
:func:`raise_failure` turns a failed check into :class:`FilterFailure`.
"""

from functools import reduce
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.experimental import checkify
from jaxtyping import Array, ArrayLike, Bool, Float

from ..physics import frames


class StepModel(NamedTuple):
    """The discrete model of one filter step, scaled units.

    Attributes:
        phi: Phi (n, n), the state transition accumulated over the step's samples.
        q: Q (n, n), the process noise accumulated over the step.
    """

    phi: Float[Array, "n n"]
    q: Float[Array, "n n"]


def accumulate(model: StepModel, F_s: Float[Array, "n n"], Q_s: Float[Array, "n n"], dt: Float[ArrayLike, ""],
               order: int = 2) -> StepModel:
    """Append one interval to a filter step: ``Phi <- Phi_i Phi``, ``Q <- Phi_i Q Phi_i^T + Q_i dt``.

    Args:
        model: the step so far.
        F_s: scaled continuous F (n, n), 1/s.
        Q_s: scaled continuous Q (n, n), 1/s.
        dt: the interval, s.
        order: order of the series of :func:`transition` (static).

    Returns:
        The step with the interval appended.
    """
    p = transition(F_s, dt, order)
    return StepModel(p @ model.phi, p @ model.q @ p.T + Q_s * dt)


def empty_step(n: int, dtype) -> StepModel:
    """The step of no interval: ``Phi = I`` (n, n), ``Q = 0`` (n, n)."""
    return StepModel(jnp.eye(n, dtype=dtype), jnp.zeros((n, n), dtype))


def symmetrize(p: Float[Array, "n n"]) -> Float[Array, "n n"]:
    """``(P + P^T) / 2``."""
    return 0.5 * (p + p.T)


def predict(x: Float[Array, " n"], P: Float[Array, "n n"], model: StepModel) -> tuple[Float[Array, " n"], Float[Array, "n n"]]:
    """Propagate the state and covariance through one step.

    Returns:
        (``Phi x`` (n,), ``Phi P Phi^T + Q`` (n, n), symmetrised).
    """
    return model.phi @ x, symmetrize(model.phi @ P @ model.phi.T + model.q)


def innovation_covariance(P: Float[Array, "n n"], H: Float[Array, "3 n"], R: Float[Array, "3 3"]) -> Float[Array, "3 3"]:
    """``S = H P H^T + R`` (symmetrised) of a measurement with prior covariance P (n, n)."""
    return symmetrize(H @ P @ H.T + R)


def gain(P: Float[Array, "n n"], H: Float[Array, "3 n"], R: Float[Array, "3 3"]) -> Float[Array, "n 3"]:
    """``K = P H^T (H P H^T + R)^-1`` (n, 3) by Cholesky solve (no explicit inverse)."""
    c = jax.scipy.linalg.cho_factor(innovation_covariance(P, H, R))
    return jax.scipy.linalg.cho_solve(c, H @ P).T


def update_covariance(P: Float[Array, "n n"], K: Float[Array, "n 3"], H: Float[Array, "3 n"],
                      R: Float[Array, "3 3"]) -> Float[Array, "n n"]:
    """Joseph form ``(I - K H) P (I - K H)^T + K R K^T`` (n, n), symmetrised."""
    a = jnp.eye(P.shape[0], dtype=P.dtype) - K @ H
    return symmetrize(a @ P @ a.T + K @ R @ K.T)


def update(x: Float[Array, " n"], P: Float[Array, "n n"], z: Float[Array, " 3"], H: Float[Array, "3 n"],
           R: Float[Array, "3 3"]) -> tuple[Float[Array, " n"], Float[Array, "n n"], Float[Array, "n 3"]]:
    """One velocity update of state x (n,) with measurement z (3,).

    Returns:
        (x+ (n,), P+ (n, n), K (n, 3)).
    """
    K = gain(P, H, R)
    return x + K @ (z - H @ x), update_covariance(P, K, H, R), K


class Health(NamedTuple):
    """Numerical diagnostics of P (scalars per P; (R,) over a run's records).

    Attributes:
        min_eig: smallest eigenvalue of the symmetrised P, scaled units (> 0: positive definite).
        sym_err: largest ``|P - P^T|``, scaled units.
        nan: whether P holds a NaN or an infinity.
    """

    min_eig: Float[Array, "*records"]
    sym_err: Float[Array, "*records"]
    nan: Bool[Array, "*records"]


def health(P: Float[Array, "n n"]) -> Health:
    """:class:`Health` of one covariance P (n, n)."""
    return Health(jnp.linalg.eigvalsh(symmetrize(P))[0], jnp.max(jnp.abs(P - P.T)), jnp.any(~jnp.isfinite(P)))


def normalized_error(P: Float[Array, "q q"], e: Float[Array, " q"]) -> Float[Array, ""]:
    """``e^T P^-1 e`` for a covariance P (q, q) and error e (q,), same units.

    Through the whitening matrix L^-1 (P = L L^T) and a product: when P is shared by the
    vmapped runs (nominal mode), L^-1 is formed once and each run costs one mat-vec (a
    batched triangular solve per run cost a third of the Monte Carlo's time).

    A state whose variance is exactly zero (an error term the IMU does not have: P0 = 0 and
    no process noise keep its row and column zero) is left out, so the value has one degree
    of freedom less per such state (:func:`aligncore.studies.consistency.report` counts them).
    P positive definite otherwise is unchanged bit for bit.
    """
    absent = jnp.diagonal(P) == 0
    L = jnp.linalg.cholesky(symmetrize(P) + jnp.diag(absent.astype(P.dtype)))
    W = jax.scipy.linalg.solve_triangular(L, jnp.eye(P.shape[-1], dtype=P.dtype), lower=True)
    y = frames.mat_vec(W, jnp.where(absent, 0.0, e))  # elementwise: the same bits for any batch
    total = y[..., 0] * y[..., 0]
    for i in range(1, y.shape[-1]):
        total = total + y[..., i] * y[..., i]
    return total


def transition(F_s: Float[Array, "n n"], dt: Float[ArrayLike, ""], order: int = 2) -> Float[Array, "n n"]:
    """``Phi = sum_{i <= order} (F dt)^i / i!`` (n, n): order 2 over one IMU sample, 4 for longer steps."""
    a = F_s * dt
    term = jnp.eye(a.shape[0], dtype=a.dtype)
    phi = term
    for i in range(1, order + 1):
        term = term @ a / i
        phi = phi + term
    return phi


def riccati_update(P: Float[Array, "n n"], model: StepModel, H: Float[Array, "3 n"],
                   R: Float[Array, "3 3"]) -> tuple[Float[Array, "n n"], Float[Array, "n 3"], Float[Array, "n n"]]:
    """One step of the Riccati recursion: P through ``model``, the gain, the Joseph update.

    Returns:
        (P+ (n, n), K (n, 3), P- (n, n)), scaled units.
    """
    _, Pp = predict(jnp.zeros(P.shape[-1], P.dtype), P, model)
    K = gain(Pp, H, R)
    return update_covariance(Pp, K, H, R), K, Pp


class FilterFailure(FloatingPointError):
    """A run asked for ``checks=True`` lost its covariance or turned a value non-finite.

    The message names what failed first and at which record (index and time).
    """


def _non_finite_rows(a: Float[Array, "records ..."]) -> Bool[Array, " records"]:
    """Mask (R,) of the records (first axis) of ``a`` that hold a NaN or an infinity."""
    return ~jnp.all(jnp.isfinite(a.reshape(a.shape[0], -1)), axis=-1)


def check_records(t_s: Float[Array, " records"], failures: dict, where: str = "alignment filter") -> None:
    """Checkify checks (trace inside ``checkify.checkify``) that no record of a run failed.

    Args:
        t_s: time of each record (R,), s.
        failures: ``{what: mask}`` or ``{what: (mask, values)}``, in the order to report
            them: mask (R,) bool marks the records where ``what`` failed; ``values`` is a dict
            of (R,) arrays that ``what`` formats (``{name}``) at the failing record.
        where: what the message starts with.

    Of the earliest failing record, the first failure in ``failures`` is reported, e.g.
    ``alignment filter: the covariance P lost positive definiteness (...) at record 12 (t = 13.0 s)``.
    """
    items = [(w, f if isinstance(f, tuple) else (f, {})) for w, f in failures.items()]
    any_bad = reduce(jnp.logical_or, [m for _, (m, _) in items])
    first = jnp.argmax(any_bad)
    clean = ~any_bad[first]
    for what, (mask, values) in items:
        fmt = {k: v[first] for k, v in values.items()}
        checkify.check(clean | ~mask[first], f"{where}: {what} at record {{record}} (t = {{t_s}} s)",
                       record=first, t_s=t_s[first], **fmt)


def raise_failure(err: checkify.Error) -> None:
    """Raise :class:`FilterFailure` with the message of a failed check of :func:`check_records`."""
    msg = err.get()
    if msg is not None:
        raise FilterFailure(msg.removesuffix(" (`check` failed)"))
