"""Moments of the Bonet & Lok (1999) corrected kernel gradient: the pre-pass of numerics.solid_force_correction.

For a solid particle i and the partners j of its own material (mirror images included, areas
V_j = m_j / eta_j as in the velocity gradient):

    M_i[a, b] = sum_j V_j (x_j - x_i)_a (grad_i W_ij)_b,        (2, 2)

and the corrected gradient is B_i grad_i W_ij with B_i = M_i^-T, so that
sum_j V_j (f_j - f_i) B_i grad_i W_ij is exact for any linear f. The stress force between solid
particles of one material, (sigma_i B_i + sigma_j B_j) . grad_i W_ij / (eta rho) (physics/stress_force.py,
``corrected_stress_force``), stays antisymmetric in (i, j) and is the exact work conjugate of the
corrected velocity gradient. M must be known before the force pass, hence a pass of its own over the rows.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics import gradients
from awj_jax.physics.mirrors import pair_pass
from awj_jax.physics.pair_state import own_material_areas


def inverse_moments(model, inp, parts, idx, pairs_of):
    """M_i^-1 (N, 2, 2) (module docstring); the identity on rows with a degenerate M
    (:func:`~awj_jax.physics.gradients.inverse_moment`) and on non-solid rows."""
    sums = pair_pass(model, parts.x, idx, pairs_of, lambda pr, refl: moment_terms(model, inp, pr))
    minv = gradients.inverse_moment(*sums, parts.rho.dtype)
    solid = model.kinds.is_solid(parts.mat) & parts.moving
    return jnp.where(solid[:, None, None], minv, jnp.eye(2, dtype=minv.dtype))


def moment_terms(model, inp, pairs):
    """Row sums (mxx, mxy, myx, myy), each (B,), of M over the pairs of one material (pairs may be
    mirrored: their dx, dy are)."""
    return gradients.moment_sums(own_material_areas(model, inp, pairs), pairs)
