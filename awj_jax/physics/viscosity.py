"""Newtonian viscosity, Morris, Fox & Zhu (1997) (``model.viscosity``, scene key numerics.viscosity).

    d v_i/dt += sum_j k_ij v_ij,    k_ij = m_j (mu_i + mu_j) F_ij r_ij^2 / (rho_i rho_j (r_ij^2 + eta^2))
    d e_i/dt -= sum_j h_ij k_ij |v_ij|^2

with eta^2 = VISCOUS_ETA2 h^2 and h_ij the row's share of the pair's work (1/2; 1 towards a rigid node).
k_ij is symmetric and v_ij antisymmetric, so m_i k_ij v_ij = -m_j k_ji v_ji (momentum is conserved), and the
heating is the work the pair's viscous forces do. A wall partner enters with its no-slip velocity (Adami et
al. 2012: ``PairInputs.vx, vy``). Zero for a uniform velocity.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics.pair_state import RowRates

# eta^2 / h^2: regularises r -> 0 only; 0.01 h^2 (Monaghan's AV value) would damp the nearest-neighbour weight
# by ~2 % at h = 1.5 dx and bias the viscosity low.
VISCOUS_ETA2 = 1e-3


def no_slip_differences(model, inp, pairs, refl, st):
    """(u_ij, w_ij) (B, K) each: v_i - v_j with a wall partner's no-slip velocity (``model.walls``; the
    row's own velocity otherwise, st.du, st.dw)."""
    if not model.walls:
        return st.du, st.dw
    sx, sy = refl
    return (pairs.own(inp.ux)[:, None] - sx * pairs.gather(inp.vx),
            pairs.own(inp.uy)[:, None] - sy * pairs.gather(inp.vy))


def morris_coefficient(model, inp, pairs, st):
    """k_ij (B, K) [1/s] (module docstring), zero on the pairs that do not enter."""
    mu = inp.mu
    r2 = pairs.r2
    return st.mj * (pairs.own(mu)[:, None] + pairs.gather(mu)) * pairs.f * r2 / (
        st.rhoi * st.rhoj * (r2 + VISCOUS_ETA2 * model.h * model.h))


def morris_viscosity(model, inp, pairs, refl, st) -> RowRates:
    """The viscous rates (dvx, dvy, de), (B,) each (module docstring). st: the block's
    :class:`~awj_jax.physics.pair_state.PairState`."""
    visc = morris_coefficient(model, inp, pairs, st)
    du, dw = no_slip_differences(model, inp, pairs, refl, st)
    return RowRates(dvx=jnp.sum(visc * du, axis=1), dvy=jnp.sum(visc * dw, axis=1),
                    de=-jnp.sum(st.half * visc * (du * du + dw * dw), axis=1))
