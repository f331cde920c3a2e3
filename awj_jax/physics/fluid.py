"""Right-hand side of the fluid SPH equations (seed eqs. 14-15, 31-32).

For particle i with neighbours j (x_ij = x_i - x_j, v_ij = v_i - v_j,
grad_i W_ij = F_ij x_ij):

  continuity   d rho_i/dt = sum_j m_j v_ij . grad_i W_ij
  momentum     d v_i/dt   = - sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) grad_i W_ij
                            + sum_j m_j (mu_i + mu_j) (x_ij . grad_i W_ij)
                                    / (rho_i rho_j (r_ij^2 + 0.01 h^2)) v_ij      (Morris 1997)
                            + g
  energy       d e_i/dt   = 1/2 sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) v_ij . grad_i W_ij
                            - 1/2 sum_j m_j (mu_i + mu_j) (x_ij . grad_i W_ij)
                                    / (rho_i rho_j (r_ij^2 + 0.01 h^2)) |v_ij|^2

with Monaghan's artificial viscosity, for v_ij . x_ij < 0,
  Pi_ij = (-alpha cbar phi + beta phi^2) / rhobar,
  phi   = h v_ij . x_ij / (r_ij^2 + 0.01 h^2).

The pair terms are antisymmetric in (i, j), so momentum is conserved to
round-off, and the energy terms are the exact work of the pair forces, so
kinetic + internal energy is conserved up to the time-integration error.
Wall partners (Adami et al. 2012) enter with their extrapolated pressure and
density, zero velocity, and the no-slip velocity in the viscous term.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics import shifting as shifting_lib
from awj_jax.physics import walls as walls_lib
from awj_jax.physics.pairs import build_pairs
from awj_jax.pytree import replace
from awj_jax.state import Rates


def rates(model, materials, parts, idx):
    """Rates of change and the particles with updated p, c (and wall state).

    parts: Particles at the evaluation point; idx: (N, K) Dense neighbour index.
    Returns (Rates, Particles).
    """
    pairs = build_pairs(model, parts.x, parts.active, idx)
    if model.summation_density:
        parts = replace(parts, rho=summation_density(model, parts, pairs))
    p, c = materials.pressure_and_sound_speed(parts.mat, parts.rho, parts.e)
    parts = replace(parts, p=jnp.where(parts.wall, parts.p, p), c=c)

    v_visc = parts.v
    if model.walls:
        p_w, rho_w, v_noslip = walls_lib.extrapolate(model, materials, parts, pairs)
        parts = replace(parts, p=p_w, rho=rho_w)
        v_visc = v_noslip

    # Rows are evaluated only for moving particles; walls only act as partners.
    mask = pairs.mask & parts.moving[:, None]
    g = pairs.gather
    mj = g(parts.mass)
    rhoi, rhoj = parts.rho[:, None], g(parts.rho)
    vij = parts.v[:, None, :] - g(parts.v)
    vx = jnp.sum(vij * pairs.xij, axis=-1)  # v_ij . x_ij   (N, K)
    fv = pairs.f * vx  # v_ij . grad_i W_ij

    coef = parts.p[:, None] / rhoi**2 + g(parts.p) / rhoj**2
    if model.artificial_viscosity:
        h = model.h
        phi = h * vx / (pairs.r2 + 0.01 * h * h)
        cbar = 0.5 * (parts.c[:, None] + g(parts.c))
        rhobar = 0.5 * (rhoi + rhoj)
        pi = (-model.av_alpha * cbar * phi + model.av_beta * phi**2) / rhobar
        coef = coef + jnp.where(vx < 0.0, pi, 0.0)

    def msum(a):
        m = mask.reshape(mask.shape + (1,) * (a.ndim - 2))
        return jnp.sum(jnp.where(m, a, 0.0), axis=1)

    drho = jnp.zeros_like(parts.rho) if model.summation_density else msum(mj * fv)
    if model.density_diffusion > 0.0 and not model.summation_density:
        # Molteni & Colagrossi (2009): + 2 delta h c sum_j V_j (rho_j - rho_i) (-x_ij . grad_i W_ij)/(r^2 + eta^2)
        h = model.h
        cbar = 0.5 * (parts.c[:, None] + g(parts.c))
        psi = 2.0 * (rhoj - rhoi) * (-pairs.f * pairs.r2) / (pairs.r2 + 0.01 * h * h)
        drho = drho + model.density_diffusion * h * msum(cbar * mj / rhoj * psi)
    dv = -msum((mj * coef * pairs.f)[..., None] * pairs.xij)
    de = 0.5 * msum(mj * coef * fv)

    if model.viscosity:
        mu = materials.viscosity[parts.mat]
        h = model.h
        visc = mj * (mu[:, None] + g(mu)) * pairs.f * pairs.r2 / (rhoi * rhoj * (pairs.r2 + 0.01 * h * h))
        vij_visc = parts.v[:, None, :] - g(v_visc)
        dv = dv + msum(visc[..., None] * vij_visc)
        de = de - 0.5 * msum(visc * jnp.sum(vij_visc * vij_visc, axis=-1))

    if model.has_gravity:
        dv = dv + jnp.asarray(model.gravity, dtype=dv.dtype)

    moving = parts.moving
    out = Rates(
        dv=jnp.where(moving[:, None], dv, 0.0),
        drho=jnp.where(moving, drho, 0.0),
        de=jnp.where(moving, de, 0.0),
        shift=shifting_lib.shift(model, parts, pairs, mask) if model.shifting > 0.0 else None,
    )
    return out, parts


def summation_density(model, parts, pairs):
    """rho_i = m_i W(0) + sum_j m_j W_ij over moving neighbours, (N,); walls keep theirs."""
    w = model.kernel_fn.w(pairs.r2, model.h)
    use = pairs.mask & pairs.gather(parts.moving)
    w0 = model.kernel_fn.w(jnp.zeros((), pairs.r2.dtype), model.h)
    rho = parts.mass * w0 + jnp.sum(jnp.where(use, pairs.gather(parts.mass) * w, 0.0), axis=1)
    return jnp.where(parts.moving, rho, parts.rho)
