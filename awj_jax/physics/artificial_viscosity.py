"""Monaghan's artificial viscosity: the pair pressure Pi_ij of an approaching pair (``model.artificial_viscosity``).

For v_ij . x_ij < 0 (the pair approaches; zero otherwise):

    Pi_ij = (-alpha cbar_ij phi_ij + beta phi_ij^2) / etabar_ij,   phi_ij = h a_ij / (r_ij^2 + 0.01 h^2),

cbar_ij = (c_i + c_j) / 2, etabar_ij = (eta_i + eta_j) / 2 (eta = rho, r rho in r-z) and a_ij = v_ij . x_ij.
Pi_ij is symmetric in (i, j), so it enters the pair coefficient beside the pressure
(physics/stress_force.py) and its force is antisymmetric.

* ``model.av_balsara``: Pi_ij times the pair's mean Balsara factor (f_i + f_j) / 2 (physics/balsara.py); a
  boundary partner (wall, rigid node) takes the row's factor.
* ``model.av_reconstruction``: a_ij = min(0, max(v^_ij . x_ij, k v_ij . x_ij)), k = RECONSTRUCTION_CAP, with
  v^_ij . x_ij the approach left once the linear parts of both velocity fields are removed
  (:func:`reconstructed_approach`; physics/av_reconstruction.py has the derivation), blended back to
  min(0, v_ij . x_ij) within AXIS_BAND h of the r-z axis.
"""

from __future__ import annotations

import jax.numpy as jnp

# The reconstructed viscosity (physics/av_reconstruction.py): how many times Monaghan's approach the
# reconstructed one may reach, and the band by the r-z axis (in h) where Monaghan's term is kept whole.
RECONSTRUCTION_CAP = 8.0
AXIS_BAND = 1.0


def mean_sound_speed(inp, pairs):
    """cbar_ij = (c_i + c_j) / 2 (B, K) [m/s], the pair's mean sound speed."""
    return 0.5 * (pairs.own(inp.c)[:, None] + pairs.gather(inp.c))


def reconstructed_approach(inp, pairs, refl, vx):
    """v^_ij . x_ij (B, K) [m^2/s]: the pair's approach with the linear parts of both velocity fields
    removed, limited by van Leer's Phi_ij (physics/av_reconstruction.py); vx (B, K) is v_ij . x_ij.

    v^_ij . x_ij = v_ij . x_ij - Phi_ij (s_i + s_j) / 2, s = x_ij . (G x_ij), Phi_ij = 4 s_i s_j / (s_i + s_j)^2
    where s_i s_j > 0, else 0; G = inp.vgrad (N, 4), a mirror image's R G R (R = diag(sx, sy))."""
    sx, sy = refl
    g, own = pairs.gather, pairs.own
    X, Y = pairs.dx, pairs.dy
    Gi = own(inp.vgrad)[:, None, :]
    Gj = g(inp.vgrad)
    sxy = sx * sy  # a ghost's gradient is R G R, R = diag(sx, sy): the off-diagonal terms take sx sy
    si = X * (Gi[..., 0] * X + Gi[..., 1] * Y) + Y * (Gi[..., 2] * X + Gi[..., 3] * Y)
    sj = X * (Gj[..., 0] * X + sxy * Gj[..., 1] * Y) + Y * (sxy * Gj[..., 2] * X + Gj[..., 3] * Y)
    prod = si * sj
    total = si + sj
    same_sign = prod > 0.0
    phi = jnp.where(same_sign, 4.0 * prod / jnp.where(same_sign, total * total, 1.0), 0.0)
    return vx - 0.5 * phi * total


def approach(model, inp, pairs, refl, vx):
    """a_ij (B, K) [m^2/s], the approach the viscosity acts on (module docstring): v_ij . x_ij (vx), or its
    reconstructed value with ``model.av_reconstruction``. Only a_ij < 0 is an approach."""
    if not model.av_reconstruction:
        return vx
    rec = reconstructed_approach(inp, pairs, refl, vx)
    a = jnp.minimum(jnp.maximum(rec, RECONSTRUCTION_CAP * vx), 0.0)
    if model.axisymmetric:  # Monaghan's whole term by the axis, blended out over one h
        plain = jnp.minimum(vx, 0.0)
        r_min = 1.0 / jnp.maximum(pairs.own(inp.inv_r)[:, None], pairs.gather(inp.inv_r))
        w = jnp.clip((r_min - AXIS_BAND * model.h) / model.h, 0.0, 1.0)
        a = plain + w * (a - plain)
    return a


def artificial_viscosity(model, inp, pairs, refl, st):
    """Pi_ij (B, K), a pair pressure over eta rho (the units of ``PairInputs.Ap`` = p / (eta rho)), zero
    unless the pair approaches (module docstring). st: the block's :class:`~awj_jax.physics.pair_state.PairState`."""
    h = model.h
    a = approach(model, inp, pairs, refl, st.vx)
    phi = h * a / (pairs.r2 + 0.01 * h * h)
    pi = (-inp.av_alpha * mean_sound_speed(inp, pairs) * phi + inp.av_beta * phi**2) / (0.5 * (st.etai + st.etaj))
    if model.av_balsara:  # a boundary partner (wall, rigid node) takes the row's factor
        fi = pairs.own(inp.balsara)[:, None]
        pi = pi * 0.5 * (fi + jnp.where(pairs.gather(inp.moving), pairs.gather(inp.balsara), fi))
    return jnp.where(a < 0.0, pi, 0.0)
