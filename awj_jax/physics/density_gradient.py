"""Renormalised density gradient: the pre-pass of Antuono's density diffusion.

Molteni & Colagrossi's density diffusion (physics/continuity.py) diffuses the difference
2 (rho_j - rho_i) x_ji / r_ij^2. For a linear density field rho = a + g . x that sum vanishes inside a full
neighbourhood only; at a free surface it is O(1/h) x |g| h^2 = O(h) per unit delta h c and it smooths
a physical gradient, which for a solid is its elastic volumetric strain (a bending plate's tension and
compression sides). Antuono, Colagrossi, Marrone & Molteni (2010) take out the linear part,

    psi_ji = 2 (rho_j - rho_i) x_ji / r_ij^2 - (<grad rho>_i + <grad rho>_j),

with the renormalised gradient

    <grad rho>_i = [sum_j V_j (rho_j - rho_i) grad_i W_ij] M_i^-1,   M_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij,

which is exact for a linear field, at free surfaces and mirror planes too. For such a field
(g . x_ji)(x_ji . grad_i W_ij) / r_ij^2 = g . grad_i W_ij because grad_i W_ij is parallel to x_ij, so
psi_ji . grad_i W_ij = 0 pair by pair, whatever the neighbourhood: only what the linear field does not
explain (the particle-scale checkerboard of a solid's continuity density) is diffused.

The areas V_j = m_j / eta_j and the partners are those of the diffusion itself: the row's own material
(the diffusion never crosses an interface). A mirror image carries its particle's density; the image of
the gradient is reflected, R g with R = diag(sx, sy). Scene key
``numerics.density_diffusion_form = "antuono"``.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics import gradients
from awj_jax.physics.mirrors import pair_pass
from awj_jax.physics.pair_state import own_material_areas


def density_gradient(model, inp, parts, idx, pairs_of):
    """Renormalised density gradient (N, 2) [kg/m^4] (module docstring); zero on non-moving rows.

    inp: the step's :class:`~awj_jax.physics.pair_inputs.PairInputs`; parts: Particles; idx (N, K) Dense
    neighbour index; pairs_of(idx_b, rows) -> the Pairs of a block of rows.
    """
    gx, gy, mxx, mxy, myx, myy = pair_pass(model, parts.x, idx, pairs_of,
                                           lambda pr, refl: gradient_terms(model, inp, pr))
    minv = gradients.inverse_moment(mxx, mxy, myx, myy, gx.dtype)  # (N, 2, 2)
    g = jnp.einsum("nb,nba->na", jnp.stack([gx, gy], -1), minv)  # the row vector g M^-1
    return jnp.where(parts.moving[:, None], g, 0.0)


def diffusion_areas(model, inp, pairs):
    """(B, K) areas V_j of the density diffusion's partners in one block: the row's own material, never a
    grain's nodes (the partners of this pre-pass and of physics/density_noise.py)."""
    vol = own_material_areas(model, inp, pairs)
    if model.rigid:
        vol = jnp.where(pairs.gather(inp.rigid), 0.0, vol)  # the diffusion never reaches a grain's nodes
    return vol


def gradient_terms(model, inp, pairs, vol=None, drho=None):
    """Row sums (gx, gy, mxx, mxy, myx, myy), each (B,): sum_j V_j (rho_j - rho_i) grad_i W_ij and the
    correction moments of one block (mirror images carry their particle's density). vol, drho (B, K): the
    partners' areas (:func:`diffusion_areas`) and rho_j - rho_i, if the caller has them."""
    vol = diffusion_areas(model, inp, pairs) if vol is None else vol
    drho = pairs.gather(inp.rho) - pairs.own(inp.rho)[:, None] if drho is None else drho
    w = vol * drho * pairs.f
    return (jnp.sum(w * pairs.dx, axis=1), jnp.sum(w * pairs.dy, axis=1), *gradients.moment_sums(vol, pairs))
