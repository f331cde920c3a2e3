"""Reconstructed artificial viscosity: Monaghan's term on velocities extrapolated to the pair midpoint.

Monaghan's viscosity (physics/artificial_viscosity.py) acts on the pair's velocity difference v_ij . x_ij, which in a
smooth flow is O(h |grad v|): in the plastic flow of a Taylor bar's mushroom it adds a viscous stress
~ alpha rho c h |grad v| / 8 to the material's strength on every compressing pair, an O(h) bias. As in
Christensen (1990) for finite elements and Frontiere, Raskin & Owen (2017) and Rosswog (2020, MAGMA2) for SPH,
the velocities are first extrapolated from each particle to the pair's midpoint with its own velocity
gradient, and the viscosity sees only what the linear fields do not explain:

    v^_ij . x_ij = v_ij . x_ij - Phi_ij (s_i + s_j) / 2,    s_i = x_ij . (G_i x_ij),  s_j = x_ij . (G_j x_ij),

with x_ij = x_i - x_j, v_ij = v_i - v_j and G the linearly corrected velocity gradient G_ab = dv_a/dx_b
(exact for a linear field, also at free surfaces and on mirror planes). Phi_ij is van Leer's (1974)
limiter of the ratio r = s_i / s_j of the two projected slopes,

    Phi_ij = max(0, min(1, 4 r / (1 + r)^2)) = 4 s_i s_j / (s_i + s_j)^2   where s_i s_j > 0, else 0,

so that in a linear field (s_i = s_j = v_ij . x_ij) the difference vanishes, v^_ij . x_ij = 0, and the
viscosity is off; where the two slopes disagree (a shock, particle-scale noise: slopes of opposite sign)
Phi -> 0 and the viscosity is Monaghan's. Monaghan's phi_ij is evaluated with

    a_ij = min(0, max(v^_ij . x_ij, k v_ij . x_ij)),    k = RECONSTRUCTION_CAP = 8 (physics/artificial_viscosity.py),

in place of v_ij . x_ij. It is nonzero only where the pair approaches (v_ij . x_ij < 0), so the term always
dissipates (its work is that of the pair force on the real velocities). It may exceed Monaghan's: where a
pair approaches against a field that, by both particles' slopes, should separate them, v^_ij . x_ij is
below v_ij . x_ij, and that extra damping of particle-scale noise is what keeps the Taylor bars stable (capped
at k = 1, never more than Monaghan's, the copper bar at R0/dx 15 went unstable: +58 % energy by 75 us; k = 2:
4.6 % energy error). It is continuous in the velocities, so a rollout stays piecewise smooth for its
gradients: gating v^_ij . x_ij by v_ij . x_ij < 0 alone (k -> infinity) made it jump where v_ij . x_ij
changes sign, and the Taylor bar's finite differences then disagreed with its forward-mode derivatives by
3.5e-3.

In r-z the term is blended back to Monaghan's within one h of the axis,
a_ij <- a_ij^M + w (a_ij - a_ij^M), w = clip((min(r_i, r_j) - AXIS_BAND h) / h, 0, 1), a^M = min(0, v_ij . x_ij):
the axis particles carry the known imbalance of the r-weighted sums (physics/fluid.py) and, undamped, run at
100-300 m/s after the copper bar stops (R0/dx 15: energy error 0.70 % -> 0.34 % with the band at k = 8, the
largest plastic strain 8.0 -> 3.4).

G comes from a pass of its own over the pairs (mirror images included, with the reflected velocities):

    G_i = [sum_j V_j (v_j - v_i) (x) grad_i W_ij] M_i^-1,   M_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij,

the areas V_j = m_j / eta_j and the material rule of the solid's velocity gradient (a particle's gradient
comes from its own material). Only the in-plane gradient enters (r-z: the hoop rate does not project on a
pair). Scene key ``numerics.av_switch = "reconstruction"``.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics import gradients
from awj_jax.physics.mirrors import pair_pass
from awj_jax.physics.pair_state import velocity_gradient_sums


def velocity_gradient(model, inp, parts, idx, pairs_of):
    """Corrected in-plane velocity gradient G (N, 4) as (G_xx, G_xy, G_yx, G_yy) [1/s] (module docstring).

    inp: the step's :class:`~awj_jax.physics.pair_inputs.PairInputs`; parts: Particles; idx (N, K) Dense
    neighbour index; pairs_of(idx_b, rows) -> the Pairs of a block of rows. Zero on non-moving rows.
    """
    lxx, lxy, lyx, lyy, mxx, mxy, myx, myy = pair_pass(model, parts.x, idx, pairs_of,
                                                        lambda pr, refl: gradient_terms(model, inp, pr, refl))
    grad = jnp.stack([jnp.stack([lxx, lxy], -1), jnp.stack([lyx, lyy], -1)], -2)
    G = gradients.apply_correction(grad, mxx, mxy, myx, myy).reshape(-1, 4)
    return jnp.where(parts.moving[:, None], G, 0.0)


def gradient_terms(model, inp, pairs, refl):
    """Row sums (lxx, lxy, lyx, lyy, mxx, mxy, myx, myy), each (B,): the uncorrected gradient and the
    correction moments of one block (partners mirrored by refl = (sx, sy) where negative)."""
    grad, vol = velocity_gradient_sums(model, inp, pairs, refl)
    return (*grad, *gradients.moment_sums(vol, pairs))

