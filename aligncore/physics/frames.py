# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""Frames, rotations and the attitude-error convention, written once.

Frames
    n  navigation = local geographic East-North-Up (ENU).
    b  body: x right, y forward, z up.
    p  IMU (sensor) frame, turned against the body by the turntable;
       p == b when every turntable angle is zero.
Direction cosine matrices are named ``C_a_b`` (maps b-frame vectors into a):
``v_a = C_a_b @ v_b``.

Euler angles are ``[pitch, roll, yaw]`` (rad) with
``C_n_b = Rz(yaw) @ Rx(pitch) @ Ry(roll)``, active rotation matrices, yaw positive
counter-clockwise seen from above (the PSINS convention).

Attitude error phi (rad, n frame) of an estimate ``C_est`` of ``C_true`` (both n <- b)::

    C_true @ C_est.T = I + [phi x]   (to first order; exactly: = exp([phi x]))

so ``C_est = exp(-[phi x]) @ C_true``: phi is the small rotation that carries the
computed navigation frame onto the true one. The error equations of the filter
(``phi_dot = phi x w_in + dw_in - C_n_p dw_ip``) use this sign.

Quaternions are ``[w, x, y, z]`` (scalar first), Hamilton product; ``q_a_b`` rotates
b-frame vectors into a, and ``quat_to_dcm(q_a_b) == C_a_b``.
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

_SMALL_ANGLE_SQ = 1e-12  # rad^2: below this the series forms are exact in float64


def skew(v: Float[ArrayLike, "*batch 3"]) -> Float[Array, "*batch 3 3"]:
    """[v x]: the (..., 3, 3) matrix with ``skew(v) @ w == cross(v, w)`` for v (..., 3).

    Example:
        >>> (skew(jnp.asarray([1.0, 2.0, 3.0])) @ jnp.asarray([0.0, 0.0, 1.0])).tolist()
        [2.0, -1.0, 0.0]
    """
    v = jnp.asarray(v)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = jnp.zeros_like(x)
    return jnp.stack([jnp.stack([o, -z, y], -1), jnp.stack([z, o, -x], -1), jnp.stack([-y, x, o], -1)], -2)


def vee(m: Float[Array, "*batch 3 3"]) -> Float[Array, "*batch 3"]:
    """Inverse of :func:`skew`: the vector (..., 3) of the antisymmetric part of ``m`` (..., 3, 3)."""
    a = 0.5 * (m - jnp.swapaxes(m, -1, -2))
    return jnp.stack([a[..., 2, 1], a[..., 0, 2], a[..., 1, 0]], -1)


def rot_x(angle: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3 3"]:
    """Active rotation (..., 3, 3) by ``angle`` (...,) rad about x."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    o, i = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([i, o, o], -1), jnp.stack([o, c, -s], -1), jnp.stack([o, s, c], -1)], -2)


def rot_y(angle: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3 3"]:
    """Active rotation (..., 3, 3) by ``angle`` (...,) rad about y."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    o, i = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, o, s], -1), jnp.stack([o, i, o], -1), jnp.stack([-s, o, c], -1)], -2)


def rot_z(angle: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3 3"]:
    """Active rotation (..., 3, 3) by ``angle`` (...,) rad about z."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    o, i = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, o], -1), jnp.stack([s, c, o], -1), jnp.stack([o, o, i], -1)], -2)


def axis_angle_dcm(axis_unit: Float[Array, "*axes 3"], angle: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 3 3"]:
    """Rodrigues: the rotation (..., 3, 3) by ``angle`` (...,) rad about ``axis_unit``.

    Args:
        axis_unit: unit rotation axis (3,), or one per angle (..., 3) broadcast against
            ``angle``; zero gives the identity, which lets a dwell segment share the rotate
            segment's formula.
        angle: rotation angle (...,), rad.
    """
    k = skew(axis_unit)
    s, c = jnp.sin(angle), jnp.cos(angle)
    eye = jnp.eye(3, dtype=k.dtype)
    return eye + s[..., None, None] * k + (1.0 - c)[..., None, None] * (k @ k)


def _sinc_terms(theta_sq):
    """sin(t)/t and (1-cos t)/t^2 with series below the small-angle threshold (grad-safe)."""
    small = theta_sq < _SMALL_ANGLE_SQ
    safe = jnp.where(small, 1.0, theta_sq)
    t = jnp.sqrt(safe)
    a = jnp.where(small, 1.0 - theta_sq / 6.0, jnp.sin(t) / t)
    b = jnp.where(small, 0.5 - theta_sq / 24.0, (1.0 - jnp.cos(t)) / safe)
    return a, b


def rotvec_to_dcm(rv: Float[ArrayLike, "*batch 3"]) -> Float[Array, "*batch 3 3"]:
    """``exp([rv x])`` (..., 3, 3) of a rotation vector ``rv`` (..., 3) rad (grad-safe at zero)."""
    rv = jnp.asarray(rv)
    a, b = _sinc_terms(jnp.sum(rv * rv, -1))
    k = skew(rv)
    eye = jnp.eye(3, dtype=k.dtype)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def dcm_to_rotvec(c: Float[ArrayLike, "*batch 3 3"]) -> Float[Array, "*batch 3"]:
    """Rotation vector (..., 3) rad of a DCM (..., 3, 3): the inverse of :func:`rotvec_to_dcm` for angles < pi."""
    return quat_to_rotvec(dcm_to_quat(c))


def mat_vec(m: Float[Array, "*#b r c"], v: Float[Array, "*#b c"]) -> Float[Array, "*#b r"]:
    """``m @ v`` written out as a sum of column times entry, in column order.

    Under vmap a dot becomes a batched matrix product, whose bits on XLA:CPU can depend on
    the batch (measured 2026-12-17: the per-step noise's ``dtheta @ M.T`` over a step's (k, 3)
    increments gave other bits on two devices than on one; the NEES whitening ``W @ e`` gave
    other bits for 512 runs than for 104). Written out elementwise, every run gets the same bits
    in any full SIMD lane (the Monte Carlo's determinism rule).
    """
    out = m[..., :, 0] * v[..., 0:1]
    for j in range(1, m.shape[-1]):
        out = out + m[..., :, j] * v[..., j : j + 1]
    return out


def quat_mul(p: Float[Array, "*batch 4"], q: Float[Array, "*batch 4"]) -> Float[Array, "*batch 4"]:
    """Hamilton product ``p * q`` (..., 4) of scalar-first quaternions (..., 4)."""
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        -1,
    )


def quat_conj(q: Float[Array, "*batch 4"]) -> Float[Array, "*batch 4"]:
    """Conjugate (the inverse of a unit quaternion) of scalar-first quaternions (..., 4)."""
    return q * jnp.asarray([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def quat_normalize(q: Float[Array, "*batch 4"]) -> Float[Array, "*batch 4"]:
    """Quaternions (..., 4) scaled to unit norm."""
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def rotvec_to_quat(rv: Float[ArrayLike, "*batch 3"]) -> Float[Array, "*batch 4"]:
    """Unit quaternion (..., 4) of the rotation vector ``rv`` (..., 3) rad, grad-safe at zero."""
    rv = jnp.asarray(rv)
    theta_sq = jnp.sum(rv * rv, -1)
    small = theta_sq < _SMALL_ANGLE_SQ
    safe = jnp.where(small, 1.0, theta_sq)
    t = jnp.sqrt(safe)
    half_sinc = jnp.where(small, 0.5 - theta_sq / 48.0, jnp.sin(0.5 * t) / t)
    w = jnp.where(small, 1.0 - theta_sq / 8.0, jnp.cos(0.5 * t))
    return jnp.concatenate([w[..., None], half_sinc[..., None] * rv], -1)


def small_rotvec_to_quat(rv: Float[Array, "*batch 3"]) -> Float[Array, "*batch 4"]:
    """Quaternion (..., 4) of a rotation vector (..., 3) known to be small (|rv| <= 1e-3 rad), by series.

    The error is below |rv|^6 / 46080 (2e-23 at the bound). For the navigation-frame
    rotation of one sample (earth and transport rate times dt, ~1e-6 rad).
    """
    t2 = jnp.sum(rv * rv, -1)
    w = 1.0 - t2 / 8.0 + t2 * t2 / 384.0
    s = 0.5 - t2 / 48.0 + t2 * t2 / 3840.0
    return jnp.concatenate([w[..., None], s[..., None] * rv], -1)


def quat_to_rotvec(q: Float[Array, "*batch 4"]) -> Float[Array, "*batch 3"]:
    """Rotation vector (..., 3) rad of a unit quaternion (..., 4); the sign is chosen so the angle is <= pi."""
    q = jnp.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s_sq = jnp.sum(v * v, -1)
    small = s_sq < _SMALL_ANGLE_SQ
    s = jnp.sqrt(jnp.where(small, 1.0, s_sq))
    scale = jnp.where(small, 2.0 / q[..., 0] * (1.0 - s_sq / (3.0 * q[..., 0] ** 2)), 2.0 * jnp.arctan2(s, q[..., 0]) / s)
    return scale[..., None] * v


def quat_to_dcm(q: Float[Array, "*batch 4"]) -> Float[Array, "*batch 3 3"]:
    """DCM ``C_a_b`` (..., 3, 3) of a unit quaternion ``q_a_b`` (..., 4)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def dcm_to_quat(c: Float[ArrayLike, "*batch 3 3"]) -> Float[Array, "*batch 4"]:
    """Unit quaternion (..., 4), w >= 0, of a DCM (..., 3, 3), by Shepperd's method (branch-free select)."""
    c = jnp.asarray(c)
    m00, m11, m22 = c[..., 0, 0], c[..., 1, 1], c[..., 2, 2]
    tr = m00 + m11 + m22
    cands = jnp.stack(
        [
            jnp.stack([1 + tr, c[..., 2, 1] - c[..., 1, 2], c[..., 0, 2] - c[..., 2, 0], c[..., 1, 0] - c[..., 0, 1]], -1),
            jnp.stack(
                [c[..., 2, 1] - c[..., 1, 2], 1 + 2 * m00 - tr, c[..., 0, 1] + c[..., 1, 0], c[..., 0, 2] + c[..., 2, 0]], -1
            ),
            jnp.stack(
                [c[..., 0, 2] - c[..., 2, 0], c[..., 0, 1] + c[..., 1, 0], 1 + 2 * m11 - tr, c[..., 1, 2] + c[..., 2, 1]], -1
            ),
            jnp.stack(
                [c[..., 1, 0] - c[..., 0, 1], c[..., 0, 2] + c[..., 2, 0], c[..., 1, 2] + c[..., 2, 1], 1 + 2 * m22 - tr], -1
            ),
        ],
        -2,
    )
    pick = jnp.argmax(jnp.stack([tr, m00, m11, m22], -1), -1)
    q = jnp.take_along_axis(cands, pick[..., None, None], -2)[..., 0, :]
    q = quat_normalize(q)
    return jnp.where(q[..., :1] < 0, -q, q)


@jax.jit  # one program, not one per operation, when a setup or a log's start is made outside jit
def euler_to_dcm(pitch_roll_yaw: Float[ArrayLike, "*batch 3"]) -> Float[Array, "*batch 3 3"]:
    """``C_n_b = Rz(yaw) Rx(pitch) Ry(roll)`` (..., 3, 3) from ``[pitch, roll, yaw]`` (..., 3) rad."""
    a = jnp.asarray(pitch_roll_yaw)
    return rot_z(a[..., 2]) @ rot_x(a[..., 0]) @ rot_y(a[..., 1])


def dcm_to_euler(c_n_b: Float[Array, "*batch 3 3"]) -> Float[Array, "*batch 3"]:
    """``[pitch, roll, yaw]`` (..., 3) rad of ``C_n_b`` (..., 3, 3); pitch in [-pi/2, pi/2], roll and yaw in (-pi, pi]."""
    pitch = jnp.arcsin(jnp.clip(c_n_b[..., 2, 1], -1.0, 1.0))
    roll = jnp.arctan2(-c_n_b[..., 2, 0], c_n_b[..., 2, 2])
    yaw = jnp.arctan2(-c_n_b[..., 0, 1], c_n_b[..., 1, 1])
    return jnp.stack([pitch, roll, yaw], -1)


def attitude_error(c_true: Float[Array, "*batch 3 3"], c_est: Float[Array, "*batch 3 3"]) -> Float[Array, "*batch 3"]:
    """The attitude error of an estimate (module docstring).

    Args:
        c_true: true attitude (..., 3, 3), n <- b.
        c_est: its estimate (..., 3, 3), n <- b.

    Returns:
        phi (..., 3) rad, n frame, with ``C_true C_est^T = exp([phi x])``.
    """
    return dcm_to_rotvec(c_true @ jnp.swapaxes(c_est, -1, -2))


def apply_attitude_error(c_true: Float[Array, "*batch 3 3"], phi: Float[ArrayLike, "*batch 3"]) -> Float[Array, "*batch 3 3"]:
    """The estimate ``C_est = exp(-[phi x]) C_true`` (..., 3, 3) that has attitude error ``phi`` (..., 3) rad."""
    # ArrayLike's union holds Python scalars pyright will not negate as a whole; every array type negates
    return rotvec_to_dcm(-phi) @ c_true  # pyright: ignore[reportOperatorIssue]


def euler_error(c_true: Float[Array, "*batch 3 3"], c_est: Float[Array, "*batch 3 3"]) -> Float[Array, "*batch 3"]:
    """Estimated minus true ``[pitch, roll, yaw]`` (..., 3) rad of two DCMs (..., 3, 3), each wrapped to (-pi, pi]."""
    d = dcm_to_euler(c_est) - dcm_to_euler(c_true)
    return (d + jnp.pi) % (2 * jnp.pi) - jnp.pi
