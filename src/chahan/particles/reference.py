"""Brute-force O(N^2) contact step in plain numpy: the test oracle of the contact stage.

Every body particle is tested against every other particle and every active
static, with the same contact model as the engine (eqs. 29-39, Cundall & Strack
1979) but none of their machinery: no grid, no per-particle history lists. The
contact history is a dense matrix over all (body particle, partner) pairs.
Meant for a few hundred particles.

Partner columns: 0..P-1 are the body particles, P..P+S-1 the statics.
"""

from __future__ import annotations

import numpy as np


def contact_forces(radius, k_n, k_s, eta, mu_s, mu_k, dt,
                   particle_position, particle_velocity, particle_angular_velocity,
                   particle_body, static_position, static_velocity, static_active,
                   shear, sliding, particle_mu_s=None, particle_mu_k=None, mu_r=0.0,
                   roll=None, impact=None, impact_speed=0.0, k_impact=0.0):
    """One evaluation of the contact forces, and the advanced contact history.

    particle_position, particle_velocity (P, 3) [m], [m/s]: body particles;
    particle_angular_velocity (P, 3) [rad/s]: of each particle's body;
    particle_body (P,): body index; static_position, static_velocity (S, 3);
    static_active (S,) bool; shear (P, P+S, 3) [m]: shear springs of the pairs in
    contact before this step (zero elsewhere); sliding (P, P+S) bool;
    particle_mu_s, particle_mu_k (P,): the friction of each particle's body (None:
    the world's ``mu_s``, ``mu_k`` everywhere). A body-body pair takes the smaller
    mu_s and the smaller mu_k of its two bodies, a body-static pair the smaller of
    the body's and the world's. mu_r: rolling resistance (Ai et al. 2011 model C,
    as in the engine); roll (P, P+S, 3) [N m]: the pairs' rolling moments before
    this step (None: zero). impact (P, P+S) int: 1 a latched impact, 0 a contact that is not,
    -1 no contact before this step (None: no impacts, k_impact unused); impact_speed [m/s],
    k_impact [N/m]: the engine's impact spring (contacts._pair_force).

    Returns force (P, 3) [N], torque (P, 3) [N m] about each particle's centre,
    new shear (P, P+S, 3), new sliding (P, P+S), contact (P, P+S) bool, new rolling
    moment (P, P+S, 3); and, when ``impact`` is given, the new impact (P, P+S) (0/1).
    """
    P = particle_position.shape[0]
    S = static_position.shape[0]
    X = np.concatenate([particle_position, static_position])
    V = np.concatenate([particle_velocity, static_velocity])
    W = np.concatenate([particle_angular_velocity, np.zeros((S, 3))])
    body = np.concatenate([particle_body, np.full(S, -1)])
    active = np.concatenate([np.ones(P, dtype=bool), static_active])

    dx = X[None, :, :] - particle_position[:, None, :]           # x_j - x_i
    d2 = np.einsum("ijk,ijk->ij", dx, dx)
    contact = ((d2 <= (2.0 * radius) ** 2) & (d2 > 0.0)
               & (body[None, :] != particle_body[:, None]) & active[None, :])
    d = np.sqrt(np.where(contact, d2, 1.0))
    n = dx / d[:, :, None]                                         # n_ij (30)
    delta = 2.0 * radius - d
    lever = 0.5 * dx
    u_i = particle_velocity[:, None, :] + np.cross(particle_angular_velocity[:, None, :], lever)
    u_j = V[None, :, :] + np.cross(W[None, :, :], -lever)
    w = u_i - u_j
    wn = np.einsum("ijk,ijk->ij", w, n)
    wt = w - wn[:, :, None] * n
    fn = k_n * delta
    if impact is not None:
        new_impact = np.where(impact < 0, (k_impact > 0.0) & (wn > impact_speed) & (delta <= wn * dt),
                              (impact > 0) & (wn > 0.0)) & contact
        fn = fn + np.where(new_impact, k_impact * delta, 0.0)
    if particle_mu_s is None:
        particle_mu_s = np.full(P, mu_s)
        particle_mu_k = np.full(P, mu_k)
    partner_mu_s = np.concatenate([particle_mu_s, np.full(S, mu_s)])
    partner_mu_k = np.concatenate([particle_mu_k, np.full(S, mu_k)])
    pair_mu_s = np.minimum(particle_mu_s[:, None], partner_mu_s[None, :])
    pair_mu_k = np.minimum(particle_mu_k[:, None], partner_mu_k[None, :])
    F = -(fn + eta * wn)[:, :, None] * n                           # (30) + normal (38)

    s = shear - np.einsum("ijk,ijk->ij", shear, n)[:, :, None] * n + wt * dt
    ft = -k_s * s - eta * wt                                        # (33) + tangential (38)
    ft_norm = np.sqrt(np.einsum("ijk,ijk->ij", ft, ft))
    cap = np.where(sliding, pair_mu_k * fn, pair_mu_s * fn)
    slide = ft_norm > cap                                           # (35)-(37)
    scale = np.where(slide, pair_mu_k * fn / np.where(ft_norm > 0.0, ft_norm, 1.0), 1.0)
    ft = ft * scale[:, :, None]
    if k_s > 0.0:
        s = np.where(slide[:, :, None], -(ft + eta * wt) / k_s, s)
    F = np.where(contact[:, :, None], F + ft, 0.0)

    # rolling: turned with the tangent plane, wound by the relative rotation's
    # tangential part, capped at mu_r (r/2) k_n delta
    m = np.zeros_like(F) if roll is None else roll
    m = m - np.einsum("ijk,ijk->ij", m, n)[:, :, None] * n
    omega = particle_angular_velocity[:, None, :] - W[None, :, :]
    omega_t = omega - np.einsum("ijk,ijk->ij", omega, n)[:, :, None] * n
    k_r = 2.25 * k_n * mu_r ** 2 * (0.5 * radius) ** 2
    m = m - k_r * omega_t * dt
    m_cap = mu_r * 0.5 * radius * fn
    m_norm = np.sqrt(np.einsum("ijk,ijk->ij", m, m))
    m = m * np.where(m_norm > m_cap, m_cap / np.where(m_norm > 0.0, m_norm, 1.0), 1.0)[:, :, None]
    m = np.where(contact[:, :, None], m, 0.0)

    force = F.sum(axis=1)
    torque = (np.cross(lever, F) + m).sum(axis=1)
    new_shear = np.where(contact[:, :, None], s, 0.0)
    new_sliding = contact & slide
    if impact is not None:
        return force, torque, new_shear, new_sliding, contact, m, new_impact.astype(np.int64)
    return force, torque, new_shear, new_sliding, contact, m


def dense_history(world):
    """The world's live contact history as the dense (shear, sliding, roll) of
    :func:`contact_forces`."""
    P, S = world.particle_count, world.static_count
    particle, partner, shear_list, sliding_list = world.contacts()
    column = np.where(partner >= 0, partner, P + (-partner - 1))
    shear = np.zeros((P, P + S, 3))
    sliding = np.zeros((P, P + S), dtype=bool)
    roll = np.zeros((P, P + S, 3))
    shear[particle, column] = shear_list
    sliding[particle, column] = sliding_list
    roll[particle, column] = world.rolling_moments()
    return shear, sliding, roll


def world_contact_forces(world):
    """:func:`contact_forces` on the current state and history of ``world`` (a World)."""
    st = world.state
    P, S = st.particle_count, st.static_count
    shear, sliding, roll = dense_history(world)
    body = st.particle_body[:P]
    omega = st.body_angular_velocity[body]
    p = world.params
    return contact_forces(p.radius, p.k_n, p.k_s, p.eta, p.mu_s, p.mu_k, p.dt,
                          st.particle_position[:P], st.particle_velocity[:P], omega,
                          body, st.static_position[:S], st.static_velocity[:S],
                          st.static_active[:S], shear, sliding,
                          st.body_mu_s[body], st.body_mu_k[body], p.mu_r, roll)
