"""The particle-scale density mode: the pre-pass of the noise-only density diffusion.

Molteni & Colagrossi's diffusion (physics/continuity.py) acts on the density itself, as a Laplacian
delta h c lap(rho). In a solid the continuity density carries the elastic volumetric strain, so that form
also smooths a physical strain field, and at a free surface it diffuses even a linear gradient at O(h).
Antuono's form (physics/density_gradient.py) removes the linear part.

This form diffuses only what a linear-exact kernel smoothing does not explain, the residual

    r_i = rho_i - rhobar_i,    rhobar_i = S_i - g_i . c_i,

    S_i = sum_j V_j rho_j W_ij / sum_j V_j W_ij,     c_i = sum_j V_j x_ji W_ij / sum_j V_j W_ij,

with the particle itself in both sums (j = i, x_ii = 0), V_j = m_j / eta_j, and g_i the renormalised density
gradient of physics/density_gradient.py. For a linear field rho_j = rho_i + g . x_ji, so
S_i = rho_i + g . c_i and r_i = 0 at every particle, free surfaces and mirror planes included. For a
smooth field of wavelength L >> h, r = O((h / L)^2) of the field: the diffusion of r is then of fourth
order in the gradients and barely acts. The particle-scale checkerboard, which the kernel smoothing
averages out, keeps its full amplitude in r and is diffused as by Molteni's form. The diffusion itself is
Molteni's difference applied to r (physics/continuity.py), so it stays antisymmetric and moves density
only within a material.

The partners are those of the diffusion: the row's own material, never a grain's nodes. A mirror image
carries its particle's density. Rows that are not moving get r = 0. Scene key
``numerics.density_diffusion_form = "noise"``.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics import gradients
from awj_jax.physics.density_gradient import diffusion_areas, gradient_terms
from awj_jax.physics.mirrors import pair_pass


def density_noise(model, inp, parts, idx, pairs_of):
    """Residual r (N,) [kg/m^3] of the density about its linear-exact kernel smoothing (module docstring).

    inp: the step's :class:`~awj_jax.physics.pair_inputs.PairInputs`; parts: Particles; idx (N, K) Dense
    neighbour index; pairs_of(idx_b, rows) -> the Pairs of a block of rows.
    """
    gx, gy, mxx, mxy, myx, myy, sw, swr, swx, swy = pair_pass(
        model, parts.x, idx, pairs_of, lambda pr, refl: noise_terms(model, inp, pr))
    minv = gradients.inverse_moment(mxx, mxy, myx, myy, gx.dtype)  # (N, 2, 2)
    g = jnp.einsum("nb,nba->na", jnp.stack([gx, gy], -1), minv)  # renormalised gradient (N, 2)
    self_w = inp.mass / inp.eta * model.kernel_fn.w(jnp.zeros_like(inp.rho), model.h)
    total = sw + self_w  # the particle itself is in the smoothing
    # r = rho - (S - g . c) = -(S - rho) + g . c, with S - rho = swr / total (the self term adds nothing)
    r = (-swr + g[:, 0] * swx + g[:, 1] * swy) / total
    return jnp.where(parts.moving, r, 0.0)


def noise_terms(model, inp, pairs):
    """Row sums of one block: the six of :func:`~awj_jax.physics.density_gradient.gradient_terms`, then
    sum_j V_j W_ij, sum_j V_j (rho_j - rho_i) W_ij and sum_j V_j x_ji W_ij (two components), each (B,)."""
    vol = diffusion_areas(model, inp, pairs)
    drho = pairs.gather(inp.rho) - pairs.own(inp.rho)[:, None]
    w = vol * model.kernel_fn.w(pairs.r2, model.h)
    # x_ji = x_j - x_i = -(dx, dy)
    return (*gradient_terms(model, inp, pairs, vol, drho), jnp.sum(w, axis=1), jnp.sum(w * drho, axis=1),
            -jnp.sum(w * pairs.dx, axis=1), -jnp.sum(w * pairs.dy, axis=1))
