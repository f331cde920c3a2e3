"""Balsara (1995) limiter of the artificial viscosity: the factor f_i and the div v / curl v pass it needs.

    f_i = |div v|_i / (|div v|_i + |curl v|_i + 1e-4 c_i / h),   in [0, 1)

div v and curl v = dv_y/dx - dv_x/dy come from a pass of their own over the pairs (mirror images
included), with the areas V_j = m_j / eta_j and the material rule of the solid's velocity gradient:

    div v_i  = -sum_j V_j (u_ij gx_ij + w_ij gy_ij)
    curl v_i = -sum_j V_j (w_ij gx_ij - u_ij gy_ij)

with (u_ij, w_ij) = v_i - v_j and (gx_ij, gy_ij) = grad_i W_ij = F_ij x_ij.

In r-z div v includes the hoop rate v_r / r; the hoop direction adds no vorticity. The artificial
viscosity of a pair is scaled by (f_i + f_j) / 2 (physics/artificial_viscosity.py): ~1 in compression, ~0 in
shearing or rotating flow (plastic flow is nearly isochoric), where Monaghan's term acts as a shear
viscosity ~ alpha c h / 8 that would add to the material's strength.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics.mirrors import pair_pass
from awj_jax.physics.pair_state import velocity_gradient_sums


def factor(model, inp, parts, idx, pairs_of):
    """Balsara factor f_i (module docstring), (N,) in [0, 1); 1 on boundaries.

    inp: the step's :class:`~awj_jax.physics.pair_inputs.PairInputs`; parts: Particles; idx (N, K) Dense
    neighbour index; pairs_of(idx_b, rows) -> the Pairs of a block of rows. A boundary particle (wall,
    rigid node) takes its partner's factor in the pair terms, so its own value is never read there.
    """
    div, curl = pair_pass(model, parts.x, idx, pairs_of,
                          lambda pr, refl: velocity_derivative_terms(model, inp, pr, refl))
    if model.axisymmetric:
        div = div + inp.inv_r * parts.v[:, 0]  # the hoop direction adds no vorticity
    a, b = jnp.abs(div), jnp.abs(curl)
    f = a / (a + b + 1e-4 * parts.c / model.h)
    return jnp.where(parts.moving, f, 1.0)  # boundaries take their partner's factor (artificial_viscosity)


def velocity_derivative_terms(model, inp, pairs, refl):
    """Row sums (div v, curl v) (in-plane parts), each (B,), with the velocity-gradient weights.

    pairs: a block of B rows (partners mirrored by refl = (sx, sy) where negative).
    """
    (lxx, lxy, lyx, lyy), _ = velocity_gradient_sums(model, inp, pairs, refl)
    return lxx + lyy, lyx - lxy
