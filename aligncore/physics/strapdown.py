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
600 s error is 4e-7 m/s (``tests/test_strapdown_references.py``). Position stays at
the site unless ``integrate_position`` is set (a static-base alignment holds it fixed).
A run is one ``lax.scan`` over steps (see :mod:`aligncore.simulate`).
"""

from typing import NamedTuple

import jax.numpy as jnp

from . import earth, frames


class NavState(NamedTuple):
    q_n_p: jnp.ndarray  # (4,)
    v_n_mps: jnp.ndarray  # (3,)
    pos: jnp.ndarray  # (3,) lat rad, lon rad, height m
    dtheta_prev: jnp.ndarray  # (3,) rad
    dv_prev: jnp.ndarray  # (3,) m/s


class StrapdownConfig(NamedTuple):
    integrate_position: bool = False
    coning_sculling: bool = True


def init(c_n_p, site: earth.Site, v_n_mps=None) -> NavState:
    c_n_p = jnp.asarray(c_n_p)
    dt = c_n_p.dtype
    v = jnp.zeros(3, dt) if v_n_mps is None else jnp.asarray(v_n_mps, dt)
    pos = jnp.stack([jnp.asarray(site.lat_rad, dt), jnp.asarray(site.lon_rad, dt), jnp.asarray(site.height_m, dt)])
    z = jnp.zeros(3, dt)
    return NavState(frames.dcm_to_quat(c_n_p), v, pos, z, z)


def c_n_p(state: NavState):
    return frames.quat_to_dcm(state.q_n_p)


def step(cfg: StrapdownConfig, state: NavState, dtheta, dv, dt, site: earth.Site | None = None) -> NavState:
    """One strapdown update; ``cfg`` is static (Python values).

    With the position held and ``site`` given, the earth terms come from the site (the
    same values as ``state.pos``), so a vmap over runs computes them once.
    """
    if cfg.integrate_position or site is None:
        lat, h = state.pos[0], state.pos[2]
    else:
        lat, h = site.lat_rad, site.height_m
    w_ie = earth.earth_rate_n(lat)
    w_en = earth.transport_rate_n(state.v_n_mps, lat, h)
    w_in = w_ie + w_en
    if cfg.coning_sculling:
        coning = jnp.cross(state.dtheta_prev, dtheta) / 12.0
        scul = (jnp.cross(state.dtheta_prev, dv) + jnp.cross(state.dv_prev, dtheta)) / 12.0
        scul = scul + jnp.cross(dtheta, jnp.cross(dtheta, dv)) / 6.0  # second-order rotation term
    else:
        coning = jnp.zeros_like(dtheta)
        scul = jnp.zeros_like(dv)
    c = frames.quat_to_dcm(state.q_n_p)
    dv_body = dv + 0.5 * jnp.cross(dtheta, dv) + scul
    dv_n = c @ dv_body - 0.5 * jnp.cross(w_in * dt, c @ dv_body)
    g_n = earth.gravity_n(lat, h)
    v_new = state.v_n_mps + dv_n + (g_n - jnp.cross(2.0 * w_ie + w_en, state.v_n_mps)) * dt
    q = frames.quat_mul(frames.small_rotvec_to_quat(-w_in * dt), frames.quat_mul(state.q_n_p, frames.rotvec_to_quat(dtheta + coning)))
    q = frames.quat_normalize(q)
    if cfg.integrate_position:
        rm, rn = earth.radii(lat, h)
        v_mid = 0.5 * (state.v_n_mps + v_new)
        pos = state.pos + dt * jnp.stack([v_mid[1] / rm, v_mid[0] / (rn * jnp.cos(lat)), v_mid[2]])
    else:
        pos = state.pos
    return NavState(q, v_new, pos, dtheta, dv)


def correct(state: NavState, phi, dv_n_mps) -> NavState:
    """Feed back an attitude error ``phi`` (rad) and velocity error (m/s): remove them from the state.

    With ``C_est = exp(-[phi x]) C_true`` the corrected attitude is ``exp([phi x]) C_est``.
    """
    q = frames.quat_normalize(frames.quat_mul(frames.rotvec_to_quat(phi), state.q_n_p))
    return state._replace(q_n_p=q, v_n_mps=state.v_n_mps - dv_n_mps)
