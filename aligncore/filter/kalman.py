# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""Kalman algebra in scaled units: predict, gain, Joseph update, health of P and run checks.

Every matrix here is in the filter's scaled units (``x = S x_s``, so P is O(1)); n is the
number of states, 3 the size of the velocity measurement. The gain is solved by Cholesky
(no explicit inverse) and every updated covariance is symmetrised.

Two forms of the same algebra:

* the dense form (:func:`accumulate`, :func:`predict`, :func:`gain`, :func:`update_covariance`,
  :func:`normalized_error`): dense n x n products and LAPACK (``cho_factor``, ``cholesky``,
  ``solve_triangular``). The nominal Riccati pass uses it: it runs once, unbatched.
* the fused form (:func:`accumulate_rows`, :func:`predict_rows`, :func:`velocity_gain`,
  :func:`velocity_joseph`, :func:`normalized_error_fused`): what every run of the per-run
  covariance mode does. It holds no LAPACK call, so XLA fuses it into the run's loop and a
  batch of runs holds no batched custom call (whose ``ParallelBatchMap`` sub-tasks deadlocked
  XLA:CPU's thread pool). See :func:`accumulate_rows` for what it costs and what it buys. H is
  read as slices (:func:`measured_rows`), and the products that feed other products are
  written once at a conditional (:func:`materialize`), which XLA:CPU's fusion would otherwise
  recompute in every consumer.
  It equals the dense form to rounding (1e-10 relative in P and the state, tested on every
  scheme preset and the pyins fixtures).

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


def accumulate(
    model: StepModel, F_s: Float[Array, "n n"], Q_s: Float[Array, "n n"], dt: Float[ArrayLike, ""], order: int = 2
) -> StepModel:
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


def update_covariance(
    P: Float[Array, "n n"], K: Float[Array, "n 3"], H: Float[Array, "3 n"], R: Float[Array, "3 3"]
) -> Float[Array, "n n"]:
    """Joseph form ``(I - K H) P (I - K H)^T + K R K^T`` (n, n), symmetrised."""
    a = jnp.eye(P.shape[0], dtype=P.dtype) - K @ H
    return symmetrize(a @ P @ a.T + K @ R @ K.T)


def update(
    x: Float[Array, " n"], P: Float[Array, "n n"], z: Float[Array, " 3"], H: Float[Array, "3 n"], R: Float[Array, "3 3"]
) -> tuple[Float[Array, " n"], Float[Array, "n n"], Float[Array, "n 3"]]:
    """One velocity update of state x (n,) with measurement z (3,).

    Returns:
        (x+ (n,), P+ (n, n), K (n, 3)).
    """
    K = gain(P, H, R)
    return x + K @ (z - H @ x), update_covariance(P, K, H, R), K


class Health(NamedTuple):
    """Numerical diagnostics of P (scalars per P; (R,) over a run's records).

    Attributes:
        min_pivot: smallest pivot of the LDL^T factorisation of the symmetrised P (:func:`ldl_pivots`),
            scaled units: > 0 exactly when P is positive definite, and never below P's
            smallest eigenvalue.
        sym_err: largest ``|P - P^T|``, scaled units.
        nan: whether P holds a NaN or an infinity.
    """

    min_pivot: Float[Array, "*records"]
    sym_err: Float[Array, "*records"]
    nan: Bool[Array, "*records"]


def ldl_pivots(A: Float[Array, "n n"]) -> Float[Array, " n"]:
    """The pivots d (n,) of ``A = L D L^T`` (L unit lower triangular), unrolled: no LAPACK call.

    ``d_j = A_j,j - A_j,:j A_:j,:j^-1 A_:j,j``, the variance of state j given states 0 .. j-1
    (same units as A). By Sylvester's criterion all are > 0 exactly when A is positive
    definite, and each bounds the smallest eigenvalue from above (``d_j = 1 / (A_j^-1)_jj >=
    lambda_min(A_j) >= lambda_min(A)``, A_j the leading j x j block). After a pivot <= 0 the
    elimination goes on with that pivot read as 1, so later pivots are finite but meaningless
    (the smallest pivot is then <= 0 all the same). n^3/6 multiplications.
    """
    n = A.shape[-1]
    pivots = []
    for j in range(n):
        d = A[j, j]
        pivots.append(d)
        if j + 1 < n:
            col = A[j + 1 :, j]
            A = A.at[j + 1 :, j + 1 :].add(-jnp.outer(col / jnp.where(d > 0, d, 1.0), col))
    return jnp.stack(pivots)


def health(P: Float[Array, "n n"]) -> Health:
    """:class:`Health` of one covariance P (n, n): the smallest LDL^T pivot of the symmetrised P (:func:`ldl_pivots`).

    A Cholesky-type test, not an eigenvalue: XLA fuses it (an ``eigh`` is a LAPACK ``dsyevd``
    call, which batched over runs deadlocked XLA:CPU), and its sign is the sign of the
    smallest eigenvalue. A Gershgorin bound was not taken: on the filter's strongly
    correlated P it reads negative for a healthy covariance.
    """
    return Health(jnp.min(ldl_pivots(symmetrize(P))), jnp.max(jnp.abs(P - P.T)), jnp.any(~jnp.isfinite(P)))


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


#: Order of the transition series over a whole filter step (``model_rate="step"`` and ``substeps``). Measured
#: against ``scipy.linalg.expm(F T)`` at T = 0.1 s mid-turn on the rotation scheme (13 and 33 states): order 4
#: is exact to 6e-17 absolute and 2e-9 relative in every entry above 1e-14 of the largest; order 3 leaves
#: 1e-4 relative in the entries that start at third order, order 2 leaves them out.
STEP_SERIES_ORDER = 4


def whole_step(
    F_s: Float[Array, "n n"],
    Q_s: Float[Array, "n n"],
    T: Float[ArrayLike, ""],
    rows: "Ranges | None" = None,
    order: int = STEP_SERIES_ORDER,
    boundary: "Boundary" = None,
) -> "StepModel | RowStep":
    """The model of a filter step of length T from one F, Q (``model_rate="step"``): Phi by the series, Q by the trapezoid rule.

    ``Phi = sum_{i <= order} (F T)^i / i!`` and ``Q = (Phi Qc Phi^T + Qc) T / 2``, which holds
    ``int_0^T Phi(t) Qc Phi(t)^T dt`` to first order in F T: the cross terms that carry the
    angle random walk into the velocity (``F[dv, phi] Qc_phi T^2 / 2``) within the step. With
    ``Qc T`` alone the final level sigma came out 1.7-3.9e-4 relative above the per-sample
    model's, with the trapezoid 2-4e-5 below it (paper IMU, 600 s, 10 Hz; docs/per_run_covariance.md).
    Cost: ``2 d^3`` multiplications more than ``Qc T``, once per step.

    Args:
        F_s: scaled continuous F (n, n), 1/s.
        Q_s: scaled continuous Q (n, n), 1/s.
        T: the step, s.
        rows: None: a dense :class:`StepModel` (:func:`accumulate`); the dynamic rows of F
            (static): a :class:`RowStep` (:func:`accumulate_rows`).
        order: order of the series (static).
        boundary: with rows, the series and the model are materialised (:func:`materialize`) at it.

    Returns:
        :class:`StepModel` or :class:`RowStep`, scaled units.
    """
    half, n = 0.5 * Q_s, F_s.shape[-1]
    if rows is None:
        return accumulate(StepModel(jnp.eye(n, dtype=F_s.dtype), half * T), F_s, half, T, order)
    start = empty_row_step(rows, n, F_s.dtype)._replace(q=_take(_take(half, rows, 0), rows, 1) * T)
    return materialize(accumulate_rows(start, F_s, half, T, rows, order, boundary), boundary)


def transition(F_s: Float[Array, "n n"], dt: Float[ArrayLike, ""], order: int = 2) -> Float[Array, "n n"]:
    """``Phi = sum_{i <= order} (F dt)^i / i!`` (n, n): order 2 over one IMU sample, 4 for longer steps."""
    a = F_s * dt
    term = jnp.eye(a.shape[0], dtype=a.dtype)
    phi = term
    for i in range(1, order + 1):
        term = term @ a / i
        phi = phi + term
    return phi


def riccati_update(
    P: Float[Array, "n n"], model: StepModel, H: Float[Array, "3 n"], R: Float[Array, "3 3"]
) -> tuple[Float[Array, "n n"], Float[Array, "n 3"], Float[Array, "n n"]]:
    """One step of the Riccati recursion: P through ``model``, the gain, the Joseph update.

    Returns:
        (P+ (n, n), K (n, 3), P- (n, n)), scaled units.
    """
    _, Pp = predict(jnp.zeros(P.shape[-1], P.dtype), P, model)
    K = gain(Pp, H, R)
    return update_covariance(Pp, K, H, R), K, Pp


# --- the fused form: no LAPACK call, rows of Phi that F leaves at identity skipped ------------------

Ranges = tuple  # ((start, stop), ...): static, ascending, disjoint index ranges of the state vector


def _take(a, ranges: Ranges, axis: int):
    """The entries of ``a`` in ``ranges`` along ``axis`` (static slices, concatenated)."""
    return _join([jax.lax.slice_in_dim(a, s, e, axis=axis) for s, e in ranges], axis)


def _join(parts, axis: int):
    """``parts`` concatenated along ``axis`` (XLA fuses it; a slice write into a copy it does not)."""
    return parts[0] if len(parts) == 1 else jnp.concatenate(parts, axis=axis)


Boundary = Bool[Array, ""] | None


def materialize(x, boundary: Boundary):
    """``x`` (a pytree) computed once and written to memory where ``boundary`` is given; ``x`` itself for None.

    XLA:CPU fuses an elementwise producer into each consumer and recomputes it for every element
    the consumer reads, so a product that feeds another product (the series of Phi into
    ``Phi P``, the gain into ``K (H P)``) is recomputed up to n times over. A conditional is a
    boundary that fusion does not cross (``lax.optimization_barrier`` is not: XLA:CPU expands it
    before fusion). ``boundary`` is a traced True that no vmap batches: :func:`aligncore.filter.runs.run`
    passes ``step >= 0`` of its step counter. Batched, the conditional becomes a select, which
    keeps the value and loses only the boundary; the other branch, never taken, is NaN, so a
    false ``boundary`` could not pass for a result.

    What it buys (``python benchmarks/throughput.py --boundaries``, 512 runs x 60 s): the per-run
    chunk program runs 1.42x faster with ``model_rate="step"`` and 1.30x with ``"sample"``. The
    values are the same expressions, evaluated once (the sigmas kept their bits in a test of 8
    runs; the estimate moved by 1e-15).
    """
    if boundary is None:
        return x
    return jax.lax.cond(boundary, lambda v: v, lambda v: jax.tree.map(lambda a: jnp.full_like(a, jnp.nan), v), x)


def mat_mat(a: Float[Array, "*b r m"], b: Float[Array, "*b m c"]) -> Float[Array, "*b r c"]:
    """``a @ b`` written out as a sum of column times row, in column order (as :func:`aligncore.physics.frames.mat_vec`).

    Under vmap a dot becomes a batched matrix product: on XLA:CPU a library call per run whose
    bits can depend on the batch, and slow for the small shapes of a filter step (2.4 us per run
    and IMU sample for the 6-row accumulation, measured). Written out, XLA fuses the products
    into the run's loop and every run gets the same bits in any full SIMD lane.
    """
    out = a[..., :, 0:1] * b[..., 0:1, :]
    for j in range(1, a.shape[-1]):
        out = out + a[..., :, j : j + 1] * b[..., j : j + 1, :]
    return out


def _dot(u, v):
    """``u . v`` of two vectors (m,), summed in order."""
    out = u[0] * v[0]
    for j in range(1, u.shape[-1]):
        out = out + u[j] * v[j]
    return out


def segments(rows: Ranges, n: int) -> tuple:
    """``[0, n)`` cut at the edges of ``rows``: ``((start, stop, offset), ...)`` in order.

    ``offset`` is where a segment inside ``rows`` starts among the d stacked rows of a
    :class:`RowStep` (None for a segment outside them).
    """
    cuts = sorted({0, n, *(i for r in rows for i in r)})
    out, offset = [], 0
    for s, e in zip(cuts[:-1], cuts[1:]):
        inside = any(a <= s < b for a, b in rows)
        out.append((s, e, offset if inside else None))
        offset += (e - s) if inside else 0
    return tuple(out)


class RowStep(NamedTuple):
    """The discrete model of one filter step whose F is zero outside the rows ``rows`` (d of them), scaled units.

    Outside those rows Phi is the identity and Q is zero (the sensor states are constants),
    so only these are kept.

    Attributes:
        phi: rows ``rows`` of Phi (d, n).
        q: Q on rows and columns ``rows`` (d, d).
    """

    phi: Float[Array, "d n"]
    q: Float[Array, "d d"]


def empty_row_step(rows: Ranges, n: int, dtype) -> RowStep:
    """The step of no interval: rows ``rows`` of ``I`` (d, n), ``Q = 0`` (d, d)."""
    eye = _take(jnp.eye(n, dtype=dtype), rows, 0)
    return RowStep(eye, jnp.zeros((eye.shape[0],) * 2, dtype))


def accumulate_rows(
    model: RowStep,
    F_s: Float[Array, "n n"],
    Q_s: Float[Array, "n n"],
    dt: Float[ArrayLike, ""],
    rows: Ranges,
    order: int = 2,
    boundary: Boundary = None,
) -> RowStep:
    """:func:`accumulate` for an F that is zero outside the rows ``rows``: the same Phi and Q, fewer products.

    Args:
        model: the step so far.
        F_s: scaled continuous F (n, n), 1/s; zero outside the rows ``rows``.
        Q_s: scaled continuous Q (n, n), 1/s; zero outside the rows and columns ``rows``.
        dt: the interval, s.
        rows: the d rows where F and Q may be nonzero (static; :func:`aligncore.filter.states.dynamic_rows`).
        order: order of the series of :func:`transition` (static).
        boundary: ``F dt`` and the series ``Phi_i[rows]`` are materialised (:func:`materialize`) at it.

    Returns:
        The step with the interval appended.

    What it costs and buys: the error model's F has nonzero rows only for the attitude,
    velocity and Markov states (d = 6 of 12, 13 or 21 states; 9 of 33 with the Markov and
    accelerometer blocks). Then ``Phi_i = I + F dt + (F dt)^2/2`` differs from I only in
    those rows, the product ``Phi_i Phi`` of the step only in those rows, and Q is zero
    outside them; so per IMU sample it takes ``d^2 n`` multiplications for the series,
    ``d^2 n`` for Phi and ``2 d^3`` for Q, against ``5 n^3`` dense (13 states: 1,400 against
    11,000). The products skipped are exact zeros and ones: the result is the dense one to
    rounding (not bit for bit: the sums run in another order). It holds only while F keeps
    that structure, which :func:`aligncore.filter.states.dynamic_rows` states and a test
    checks against :func:`aligncore.filter.model.continuous_model` and the open-loop Jacobian.
    """
    dtype = F_s.dtype
    n = F_s.shape[-1]
    a = materialize(_take(F_s, rows, 0) * dt, boundary)  # (d, n)
    term = a
    p = empty_row_step(rows, n, dtype).phi + a
    for i in range(2, order + 1):
        term = mat_mat(_take(term, rows, 1), a) / i
        p = p + term
    p = materialize(p, boundary)
    p_dd = _take(p, rows, 1)
    phi = mat_mat(p_dd, model.phi)
    segs = segments(rows, n)
    if any(o is None for *_, o in segs):  # columns outside ``rows``: Phi_i adds its own entries there
        phi = _join([phi[:, s:e] if o is not None else phi[:, s:e] + p[:, s:e] for s, e, o in segs], 1)
    q = mat_mat(mat_mat(p_dd, model.q), p_dd.T) + _take(_take(Q_s, rows, 0), rows, 1) * dt
    return RowStep(phi, q)


def predict_rows(
    x: Float[Array, " n"], P: Float[Array, "n n"], model: RowStep, rows: Ranges, boundary: Boundary = None
) -> tuple[Float[Array, " n"], Float[Array, "n n"]]:
    """:func:`predict` through a :class:`RowStep`: ``Phi x`` (n,) and ``Phi P Phi^T + Q`` (n, n), symmetric.

    With M = Phi[rows] P (d, n): rows ``rows`` of the result are M (their columns ``rows``:
    ``M Phi[rows]^T + Q``, symmetrised), columns ``rows`` are M^T, and the rest keeps P's
    entries. ``d n^2 + d^2 n`` multiplications against ``2 n^3``. P must be symmetric (every
    covariance here is: the start's and each update's); then so is the result, exactly. The
    result is assembled block by block (a concatenation, which XLA fuses), not written into a
    copy of P by slices: measured 4.5x faster for 512 runs of the 13-state filter. M is
    materialised (:func:`materialize`) at ``boundary``.
    """
    M = materialize(mat_mat(model.phi, P), boundary)
    top = symmetrize(mat_mat(M, model.phi.T) + model.q)
    segs = segments(rows, P.shape[-1])

    def part(r, c):
        (rs, re, ro), (cs, ce, co) = r, c
        if ro is not None and co is not None:
            return top[ro : ro + re - rs, co : co + ce - cs]
        if ro is not None:
            return M[ro : ro + re - rs, cs:ce]
        if co is not None:
            return M[co : co + ce - cs, rs:re].T
        return P[rs:re, cs:ce]

    Pp = _join([_join([part(r, c) for c in segs], 1) for r in segs], 0)
    x_rows = frames.mat_vec(model.phi, x)
    x = _join([x[s:e] if o is None else x_rows[o : o + e - s] for s, e, o in segs], 0)
    return x, Pp


def cholesky_unrolled(A: Float[Array, "m m"]) -> Float[Array, "m m"]:
    """Lower Cholesky factor L (m, m) of a symmetric positive definite A, ``A = L L^T``, unrolled (no LAPACK call).

    Column by column (``m`` static, meant for small m: the 3 x 3 innovation covariance, a
    covariance of up to some tens of states); NaN where A is not positive definite, as
    ``jnp.linalg.cholesky``. m^3/6 multiplications.
    """
    m = A.shape[-1]
    L = jnp.zeros_like(A)
    for j in range(m):
        v = A[j:, j]
        if j:
            v = v - frames.mat_vec(L[j:, :j], L[j, :j])
        L = L.at[j:, j].set(v / jnp.sqrt(v[0]))
    return L


def forward_substitute(L: Float[Array, "m m"], B: Float[Array, "m ..."]) -> Float[Array, "m ..."]:
    """``L^-1 B`` (m,) or (m, k) for lower triangular L (m, m), row by row (no LAPACK call)."""
    rows = []
    for i in range(L.shape[-1]):
        r = B[i]
        if i:
            r = r - _dot(L[i, :i], jnp.stack(rows))
        rows.append(r / L[i, i])
    return jnp.stack(rows)


def back_substitute(L: Float[Array, "m m"], B: Float[Array, "m ..."]) -> Float[Array, "m ..."]:
    """``L^-T B`` (m,) or (m, k) for lower triangular L (m, m), row by row from the last (no LAPACK call)."""
    m = L.shape[-1]
    rows = []
    for i in reversed(range(m)):
        r = B[i]
        if rows:
            r = r - _dot(L[i + 1 :, i], jnp.stack(rows[::-1]))
        rows.append(r / L[i, i])
    return jnp.stack(rows[::-1])


def cholesky_solve(A: Float[Array, "m m"], B: Float[Array, "m ..."]) -> Float[Array, "m ..."]:
    """``A^-1 B`` for a small symmetric positive definite A (m, m), by :func:`cholesky_unrolled` (no LAPACK call)."""
    L = cholesky_unrolled(A)
    return back_substitute(L, forward_substitute(L, B))


def measured_rows(P: Float[Array, "n m"], v: int, phi: int, lever: Float[Array, "3 3"] | None = None) -> Float[Array, "3 m"]:
    """``H P`` (3, m) for the velocity measurement's ``H = E_v + lever E_phi`` (3, n), without H.

    ``E_i`` (3, n) selects the three states from ``i`` (static): the velocity error at ``v``
    and, with a lever arm, the attitude error at ``phi`` (``lever``: H's attitude columns
    (3, 3), :func:`aligncore.filter.ins.lever_arm_columns`; None: they are zero). So ``H P``
    is rows ``v`` of P plus ``lever P[phi]``: ``9 m`` multiplications with a lever arm, none
    without, against ``3 n m`` for a dense H (whose products by its zeros XLA keeps: ``0 x``
    is not ``0`` in IEEE arithmetic).
    """
    rows = P[v : v + 3]
    return rows if lever is None else rows + mat_mat(lever, P[phi : phi + 3])


def velocity_innovation(
    HP: Float[Array, "3 n"], R: Float[Array, "3 3"], v: int = 3, phi: int = 0, lever: Float[Array, "3 3"] | None = None
) -> Float[Array, "3 3"]:
    """The innovation covariance ``S = H P H^T + R`` (3, 3), symmetrised, from ``H P`` (3, n) (:func:`measured_rows`)."""
    return symmetrize(measured_rows(HP.T, v, phi, lever).T + R)


def velocity_gain(
    P: Float[Array, "n n"],
    R: Float[Array, "3 3"],
    v: int = 3,
    phi: int = 0,
    lever: Float[Array, "3 3"] | None = None,
    boundary: Boundary = None,
) -> tuple[Float[Array, "n 3"], Float[Array, "3 3"], Float[Array, "3 n"]]:
    """:func:`gain` of the velocity measurement (:func:`measured_rows`), Cholesky written out: (K (n, 3), S (3, 3), H P (3, n)).

    ``S = H P H^T + R`` (symmetrised), ``S = L L^T``, ``K^T = L^-T L^-1 (H P)``: the same
    Cholesky solve as :func:`gain`, no explicit inverse and no LAPACK call, 3 square roots and
    about ``10 n`` multiplications besides H's (:func:`measured_rows`). K is materialised (:func:`materialize`)
    at ``boundary``.
    """
    HP = measured_rows(P, v, phi, lever)
    S = velocity_innovation(HP, R, v, phi, lever)
    L = cholesky_unrolled(S)
    return materialize(back_substitute(L, forward_substitute(L, HP)).T, boundary), S, HP


def velocity_joseph(
    P: Float[Array, "n n"],
    K: Float[Array, "n 3"],
    HP: Float[Array, "3 n"],
    R: Float[Array, "3 3"],
    v: int = 3,
    phi: int = 0,
    lever: Float[Array, "3 3"] | None = None,
    boundary: Boundary = None,
) -> Float[Array, "n n"]:
    """The Joseph form ``(I - K H) P (I - K H)^T + K R K^T`` (n, n), symmetrised, for the velocity measurement's H.

    ``B = P - K (H P)`` is ``(I - K H) P``, and the whole form is ``B - (B H^T - K R) K^T``:
    the same expression as :func:`update_covariance`, valid for any K (so also for the
    consider covariance's gain), and it stays the Joseph form, not ``(I - K H) P``, which
    equals it only for the optimal gain and loses definiteness with rounding. ``B H^T`` is
    :func:`measured_rows` of ``B^T``. ``6 n^2 + 9 n`` multiplications without a lever arm,
    against ``2 n^3 + 3 n^2`` dense and ``12 n^2`` for a dense H by rank-3 products (measured
    for 512 runs of the 13-state filter, gain included: 2.4x faster than the latter).

    Args:
        P: the prior covariance (n, n), scaled.
        K: the gain (n, 3).
        HP: ``H P`` (3, n), as :func:`velocity_gain` returns it.
        R: the measurement noise (3, 3), scaled.
        v: the velocity error's first state (static).
        phi: the attitude error's first state (static).
        lever: H's attitude columns (3, 3), or None (:func:`measured_rows`).
        boundary: B is materialised (:func:`materialize`) at it.
    """
    B = materialize(P - mat_mat(K, HP), boundary)
    BH = measured_rows(B.T, v, phi, lever).T
    return symmetrize(B - mat_mat(BH - mat_mat(K, R), K.T))


def normalized_error_fused(P: Float[Array, "q q"], e: Float[Array, " q"]) -> Float[Array, ""]:
    """:func:`normalized_error` ``e^T P^-1 e`` with the Cholesky and the triangular solve unrolled (no LAPACK call).

    For a covariance P (q, q) that each run holds (the per-run covariance mode), where a
    LAPACK call would be batched over the runs. A state whose variance is exactly zero is
    left out, as in :func:`normalized_error`.
    """
    absent = jnp.diagonal(P) == 0
    L = cholesky_unrolled(symmetrize(P) + jnp.diag(absent.astype(P.dtype)))
    y = forward_substitute(L, jnp.where(absent, 0.0, e))
    total = y[0] * y[0]
    for i in range(1, y.shape[-1]):
        total = total + y[i] * y[i]
    return total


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
        checkify.check(
            clean | ~mask[first], f"{where}: {what} at record {{record}} (t = {{t_s}} s)", record=first, t_s=t_s[first], **fmt
        )


def raise_failure(err: checkify.Error) -> None:
    """Raise :class:`FilterFailure` with the message of a failed check of :func:`check_records`."""
    msg = err.get()
    if msg is not None:
        raise FilterFailure(msg.removesuffix(" (`check` failed)"))
