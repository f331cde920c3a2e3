"""Right-hand side of the fluid SPH equations (seed eqs. 14-15, 31-32).

For particle i with neighbours j (x_ij = x_i - x_j, v_ij = v_i - v_j,
grad_i W_ij = F_ij x_ij):

  continuity   d rho_i/dt = sum_j m_j v_ij . grad_i W_ij
  momentum     d v_i/dt   = - sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) grad_i W_ij
                            + sum_j m_j (mu_i + mu_j) (x_ij . grad_i W_ij)
                                    / (rho_i rho_j (r_ij^2 + 0.001 h^2)) v_ij     (Morris 1997)
                            + g
  energy       d e_i/dt   = 1/2 sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) v_ij . grad_i W_ij
                            - 1/2 sum_j m_j (mu_i + mu_j) (x_ij . grad_i W_ij)
                                    / (rho_i rho_j (r_ij^2 + 0.001 h^2)) |v_ij|^2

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
from awj_jax.physics.pairs import build_pairs, map_rows
from awj_jax.pytree import replace
from awj_jax.state import Rates

VISCOUS_ETA2 = 1e-3  # eta^2 / h^2 in the Morris viscous term


def rates(model, materials, parts, idx):
    """Rates of change and the particles with updated p, c (and wall state).

    parts: Particles at the evaluation point; idx: (N, K) Dense neighbour index.
    Returns (Rates, Particles). Row-local passes run over blocks of
    ``model.row_block`` rows (see :func:`~awj_jax.physics.pairs.map_rows`).
    """

    def pairs_of(idx_b, rows):
        return build_pairs(model, parts.x, parts.active, idx_b, rows)

    if model.summation_density:
        rho = map_rows(model.row_block, lambda ib, r: summation_density(model, parts, pairs_of(ib, r)), idx)
        parts = replace(parts, rho=jnp.where(parts.moving, rho, parts.rho))
    p, c = materials.pressure_and_sound_speed(parts.mat, parts.rho, parts.e)
    parts = replace(parts, p=jnp.where(parts.wall, parts.p, p), c=c)

    v_visc = parts.v
    if model.walls:
        sums = map_rows(model.row_block, lambda ib, r: walls_lib.shepard(model, parts, pairs_of(ib, r)), idx)
        parts, v_visc = walls_lib.apply(materials, parts, *sums)
    mu = materials.viscosity[parts.mat] if model.viscosity else None

    def block(idx_b, rows):
        return _pair_terms(model, parts, pairs_of(idx_b, rows), v_visc, mu)

    dvx, dvy, drho, de, shift = map_rows(model.row_block, block, idx)
    if model.has_gravity:
        dvx = dvx + model.gravity[0]
        dvy = dvy + model.gravity[1]
    moving = parts.moving
    out = Rates(
        dv=jnp.where(moving[:, None], jnp.stack([dvx, dvy], axis=-1), 0.0),
        drho=jnp.where(moving, drho, 0.0),
        de=jnp.where(moving, de, 0.0),
        shift=shift,
    )
    return out, parts


def _pair_terms(model, parts, pairs, v_visc, mu):
    """Row sums of one block: (dvx, dvy, drho, de, shift or None), each (B,) / (B, 2)."""
    # Rows are evaluated only for moving particles; walls only act as partners.
    mask = pairs.mask & pairs.own(parts.moving)[:, None]
    g, own = pairs.gather, pairs.own
    h = model.h
    eta2 = 0.01 * h * h
    mj = jnp.where(mask, g(parts.mass), 0.0)  # masked once: every pair term carries m_j
    rhoi, rhoj = own(parts.rho)[:, None], g(parts.rho)
    du = pairs.diff(parts.v[:, 0])
    dw = pairs.diff(parts.v[:, 1])
    vx = du * pairs.dx + dw * pairs.dy  # v_ij . x_ij
    fv = pairs.f * vx  # v_ij . grad_i W_ij

    coef = own(parts.p)[:, None] / rhoi**2 + g(parts.p) / rhoj**2
    diffusion = model.density_diffusion > 0.0 and not model.summation_density
    if model.artificial_viscosity or diffusion:
        cbar = 0.5 * (own(parts.c)[:, None] + g(parts.c))  # mean sound speed of the pair
    if model.artificial_viscosity:
        phi = h * vx / (pairs.r2 + eta2)
        pi = (-model.av_alpha * cbar * phi + model.av_beta * phi**2) / (0.5 * (rhoi + rhoj))
        coef = coef + jnp.where(vx < 0.0, pi, 0.0)

    if model.summation_density:
        drho = jnp.zeros_like(pairs.i, dtype=pairs.f.dtype)
    else:
        drho = jnp.sum(mj * fv, axis=1)
        if diffusion:
            # Molteni & Colagrossi (2009): 2 delta h c sum_j V_j (rho_j - rho_i) (-x_ij . grad_i W_ij) / (r^2 + eta^2)
            psi = 2.0 * (rhoj - rhoi) * (-pairs.f * pairs.r2) / (pairs.r2 + eta2)
            drho = drho + model.density_diffusion * h * jnp.sum(cbar * mj / rhoj * psi, axis=1)

    a = mj * coef * pairs.f
    dvx = -jnp.sum(a * pairs.dx, axis=1)
    dvy = -jnp.sum(a * pairs.dy, axis=1)
    de = 0.5 * jnp.sum(a * vx, axis=1)

    if model.viscosity:
        # eta^2 regularises r -> 0 only; 0.01 h^2 (Monaghan's AV value) would damp the
        # nearest-neighbour weight by ~2 % at h = 1.5 dx and bias the viscosity low.
        visc = mj * (own(mu)[:, None] + g(mu)) * pairs.f * pairs.r2 / (rhoi * rhoj * (pairs.r2 + VISCOUS_ETA2 * h * h))
        if model.walls:  # wall partners enter with their no-slip velocity
            du = own(parts.v[:, 0])[:, None] - g(v_visc[:, 0])
            dw = own(parts.v[:, 1])[:, None] - g(v_visc[:, 1])
        dvx = dvx + jnp.sum(visc * du, axis=1)
        dvy = dvy + jnp.sum(visc * dw, axis=1)
        de = de - 0.5 * jnp.sum(visc * (du * du + dw * dw), axis=1)

    shift = shifting_lib.shift(model, parts, pairs, mask) if model.shifting > 0.0 else None
    return dvx, dvy, drho, de, shift


def summation_density(model, parts, pairs):
    """rho_i = m_i W(0) + sum_j m_j W_ij over moving neighbours, (B,)."""
    w = model.kernel_fn.w(pairs.r2, model.h)
    use = pairs.mask & pairs.gather(parts.moving)
    w0 = model.kernel_fn.w(jnp.zeros((), pairs.r2.dtype), model.h)
    return pairs.own(parts.mass) * w0 + jnp.sum(jnp.where(use, pairs.gather(parts.mass) * w, 0.0), axis=1)
