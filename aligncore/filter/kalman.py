"""TODO"""

from typing import NamedTuple

import jax
import jax.numpy as jnp


class StepModel(NamedTuple):
    """Phi (n, n) and Q (n, n), scaled, accumulated over one filter step."""

    phi: jnp.ndarray
    q: jnp.ndarray


def accumulate(model: StepModel, F_s, Q_s, dt, order=2) -> StepModel:
    """Append one interval to a filter step: Phi <- Phi_i Phi, Q <- Phi_i Q Phi_i^T + Q_i dt."""
    p = transition(F_s, dt, order)
    return StepModel(p @ model.phi, p @ model.q @ p.T + Q_s * dt)


def empty_step(n, dtype) -> StepModel:
    return StepModel(jnp.eye(n, dtype=dtype), jnp.zeros((n, n), dtype))


def symmetrize(p):
    return 0.5 * (p + p.T)


def predict(x, P, model: StepModel):
    return model.phi @ x, symmetrize(model.phi @ P @ model.phi.T + model.q)


def innovation_covariance(P, H, R):
    """S = H P H^T + R (symmetrised) of a measurement with prior covariance P."""
    return symmetrize(H @ P @ H.T + R)


def gain(P, H, R):
    """K = P H^T (H P H^T + R)^-1 by Cholesky solve (no explicit inverse)."""
    c = jax.scipy.linalg.cho_factor(innovation_covariance(P, H, R))
    return jax.scipy.linalg.cho_solve(c, H @ P).T


def update_covariance(P, K, H, R):
    """Joseph form (I - K H) P (I - K H)^T + K R K^T, symmetrised."""
    a = jnp.eye(P.shape[0], dtype=P.dtype) - K @ H
    return symmetrize(a @ P @ a.T + K @ R @ K.T)


def update(x, P, z, H, R):
    """One velocity update: (x+, P+, K)."""
    K = gain(P, H, R)
    return x + K @ (z - H @ x), update_covariance(P, K, H, R), K


class Health(NamedTuple):
    """Numerical diagnostics of P: minimum eigenvalue (scaled units), max |P - P^T|, NaN flag."""

    min_eig: jnp.ndarray
    sym_err: jnp.ndarray
    nan: jnp.ndarray


def health(P) -> Health:
    return Health(jnp.linalg.eigvalsh(symmetrize(P))[0], jnp.max(jnp.abs(P - P.T)), jnp.any(~jnp.isfinite(P)))


def normalized_error(P, e):
    """e^T P^-1 e for a positive definite covariance P (q, q) and error e (q,), same units.

    Through the whitening matrix L^-1 (P = L L^T) and a product: when P is shared by the
    vmapped runs (nominal mode), L^-1 is formed once and each run costs one mat-vec (a
    batched triangular solve per run cost a third of the Monte Carlo's time)."""
    L = jnp.linalg.cholesky(symmetrize(P))
    W = jax.scipy.linalg.solve_triangular(L, jnp.eye(P.shape[-1], dtype=P.dtype), lower=True)
    y = W @ e
    return jnp.sum(y * y)


def transition(F_s, dt, order=2):
    """Phi = sum_{i <= order} (F dt)^i / i! (order 2 over one IMU sample; 4 for longer steps)."""
    a = F_s * dt
    term = jnp.eye(a.shape[0], dtype=a.dtype)
    phi = term
    for i in range(1, order + 1):
        term = term @ a / i
        phi = phi + term
    return phi


def riccati_update(P, model: StepModel, H, R):
    """One step of the Riccati recursion: P through ``model``, the gain, the Joseph update.

    Returns (P+ (n, n), K (n, 3), P- (n, n)), scaled units.
    """
    _, Pp = predict(jnp.zeros(P.shape[-1], P.dtype), P, model)
    K = gain(Pp, H, R)
    return update_covariance(Pp, K, H, R), K, Pp
