# ruff: noqa: F722  (jaxtyping shape strings such as "n n" are not Python expressions)
"""Nonlinear strapdown in ENU: an (init, step) pair of pure functions.

State: quaternion ``q_n_p`` (IMU frame -> n), velocity ``v_n_mps`` (ENU, m/s), position
``pos`` = [lat rad, lon rad, h m], and the previous sample's increments (for the
two-sample coning and sculling terms). One step with increments (dtheta, dv) over dt::

    w_in = w_ie^n + w_en^n(v)
    dv_n  = (I - [w_in dt x]/2) C_n_p (dv + dtheta x dv / 2 + sculling)
    v    += dv_n + (g^n - (2 w_ie^n + w_en^n) x v) dt
    q_n_p = q(-w_in dt) * q_n_p * q(dtheta + coning)

with ``coning = dtheta_prev x dtheta / 12`` and
``sculling = (dtheta_prev x dv + dv_prev x dtheta) / 12 + dtheta x (dtheta x dv) / 6`` when
enabled. The last term is the rotation compensation's second order: without it a steady
turn about a tilted axis leaves a velocity error growing at ``(|dtheta|^2 / 6) g_perp``
(2.5e-6 m/s^2 at 10 deg/s, 100 Hz; g_perp: gravity normal to the axis); with it the
600 s error is 4e-7 m/s (``tests/physics/test_strapdown_references.py``). Position stays at
the site unless ``integrate_position`` is set (a static-base alignment holds it fixed).
A run is one ``lax.scan`` over steps (see :mod:`aligncore.physics.motion`).
"""

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from . import earth, frames


class NavState(NamedTuple):
    """The strapdown state (a pytree).

    Attributes:
        q_n_p: attitude quaternion (4,), IMU frame -> n, scalar first.
        v_n_mps: velocity (3,), ENU, m/s.
        pos: position (3,): latitude rad, longitude rad, height m.
        dtheta_prev: the previous sample's angle increment (3,), rad.
        dv_prev: the previous sample's velocity increment (3,), m/s.
    """

    q_n_p: Float[Array, "4"]
    v_n_mps: Float[Array, "3"]
    pos: Float[Array, "3"]
    dtheta_prev: Float[Array, "3"]
    dv_prev: Float[Array, "3"]


class StrapdownConfig(NamedTuple):
    """Static strapdown options (hashable).

    Attributes:
        integrate_position: integrate the position (else it stays at the site).
        coning_sculling: apply the two-sample coning and sculling terms.
    """

    integrate_position: bool = False
    coning_sculling: bool = True


def init(c_n_p: Float[ArrayLike, "3 3"], site: earth.Site, v_n_mps: Float[ArrayLike, "3"] | None = None) -> NavState:
    """The strapdown state at the start.

    Args:
        c_n_p: initial attitude C_n_p (3, 3); its dtype is the state's.
        site: the start position.
        v_n_mps: initial velocity (3,) ENU, m/s (default zero).

    Returns:
        :class:`NavState` with no previous increments.
    """
    c_n_p = jnp.asarray(c_n_p)
    dt = c_n_p.dtype
    v = jnp.zeros(3, dt) if v_n_mps is None else jnp.asarray(v_n_mps, dt)
    pos = jnp.stack([jnp.asarray(site.lat_rad, dt), jnp.asarray(site.lon_rad, dt), jnp.asarray(site.height_m, dt)])
    z = jnp.zeros(3, dt)
    return NavState(frames.dcm_to_quat(c_n_p), v, pos, z, z)


def c_n_p(state: NavState) -> Float[Array, "3 3"]:
    """The attitude C_n_p (3, 3) of ``state``."""
    return frames.quat_to_dcm(state.q_n_p)


def compensated_increments(
    dtheta_prev: Float[Array, "3"],
    dv_prev: Float[Array, "3"],
    dtheta: Float[Array, "3"],
    dv: Float[Array, "3"],
    coning_sculling: bool = True,
) -> tuple[Float[Array, "3"], Float[Array, "3"]]:
    """One sample's rotation (3,) rad and velocity increment (3,) m/s in the frame at its start (module docstring).

    ``(dtheta + coning, dv + dtheta x dv / 2 + sculling)`` with the two-sample terms of the
    previous sample's increments ``dtheta_prev``, ``dv_prev`` (zero when ``coning_sculling`` is off).
    """
    if coning_sculling:
        coning = jnp.cross(dtheta_prev, dtheta) / 12.0
        scul = (jnp.cross(dtheta_prev, dv) + jnp.cross(dv_prev, dtheta)) / 12.0
        scul = scul + jnp.cross(dtheta, jnp.cross(dtheta, dv)) / 6.0  # second-order rotation term
    else:
        coning = jnp.zeros_like(dtheta)
        scul = jnp.zeros_like(dv)
    return dtheta + coning, dv + 0.5 * jnp.cross(dtheta, dv) + scul


def step(
    cfg: StrapdownConfig,
    state: NavState,
    dtheta: Float[Array, "3"],
    dv: Float[Array, "3"],
    dt: Float[ArrayLike, ""],
    site: earth.Site | None = None,
) -> NavState:
    """One strapdown update (module docstring).

    Args:
        cfg: options (static, Python values).
        state: the state before the sample.
        dtheta: angle increment (3,) over the sample, rad, IMU frame.
        dv: velocity increment (3,) over the sample, m/s, IMU frame.
        dt: sample interval, s.
        site: with the position held and ``site`` given, the earth terms come from the site
            (the same values as ``state.pos``), so a vmap over runs computes them once.

    Returns:
        The state after the sample.

    Example:
        >>> import jax.numpy as jnp, aligncore
        >>> aligncore.enable_x64()
        >>> from aligncore.physics import earth, strapdown
        >>> site = earth.site()
        >>> s = strapdown.init(jnp.eye(3), site)
        >>> g = earth.gravity(site.lat_rad, site.height_m)
        >>> w = earth.earth_rate_n(site.lat_rad)            # a level IMU at rest, x East
        >>> cfg, dv = strapdown.StrapdownConfig(), jnp.stack([0.0, 0.0, g * 0.01])
        >>> for _ in range(10):                             # 0.1 s at 100 Hz
        ...     s = strapdown.step(cfg, s, w * 0.01, dv, 0.01, site)
        >>> bool(jnp.max(jnp.abs(s.v_n_mps)) < 1e-9)        # it stays at rest
        True
    """
    if cfg.integrate_position or site is None:
        lat, h = state.pos[0], state.pos[2]
    else:
        lat, h = site.lat_rad, site.height_m
    w_ie = earth.earth_rate_n(lat)
    w_en = earth.transport_rate_n(state.v_n_mps, lat, h)
    w_in = w_ie + w_en
    rot, dv_body = compensated_increments(state.dtheta_prev, state.dv_prev, dtheta, dv, cfg.coning_sculling)
    c = frames.quat_to_dcm(state.q_n_p)
    dv_n = c @ dv_body - 0.5 * jnp.cross(w_in * dt, c @ dv_body)
    g_n = earth.gravity_n(lat, h)
    v_new = state.v_n_mps + dv_n + (g_n - jnp.cross(2.0 * w_ie + w_en, state.v_n_mps)) * dt
    q = frames.quat_mul(frames.small_rotvec_to_quat(-w_in * dt), frames.quat_mul(state.q_n_p, frames.rotvec_to_quat(rot)))
    q = frames.quat_normalize(q)
    if cfg.integrate_position:
        rm, rn = earth.radii(lat, h)
        v_mid = 0.5 * (state.v_n_mps + v_new)
        pos = state.pos + dt * jnp.stack([v_mid[1] / rm, v_mid[0] / (rn * jnp.cos(lat)), v_mid[2]])
    else:
        pos = state.pos
    return NavState(q, v_new, pos, dtheta, dv)


def correct(state: NavState, phi: Float[Array, "3"], dv_n_mps: Float[Array, "3"]) -> NavState:
    """Feed back estimated errors: remove them from the state.

    With ``C_est = exp(-[phi x]) C_true`` the corrected attitude is ``exp([phi x]) C_est``.

    Args:
        state: the state.
        phi: estimated attitude error (3,), rad, n frame.
        dv_n_mps: estimated velocity error (3,), m/s, ENU.

    Returns:
        The corrected state.
    """
    q = frames.quat_normalize(frames.quat_mul(frames.rotvec_to_quat(phi), state.q_n_p))
    return state._replace(q_n_p=q, v_n_mps=state.v_n_mps - dv_n_mps)
