"""The density rate of the pair pass: the continuity equation and the density diffusion (delta-SPH).

Continuity (the source paper's rho_i sum_j m_j / rho_j form across an interface):

    d rho_i/dt = sum_j m_j w_ij v_ij . grad_i W_ij

with w_ij = 1 within a material and rho_i / rho_j across one in plane strain; in r-z (eta = r rho, ring
masses) w_ij = rho_i / eta_j. A solid's density comes from its own material only (w_ij = 0 for a partner of
another material, as for its strain rate). Zero for a uniform velocity (v_ij = 0).

Density diffusion (``model.density_diffusion``), within a material and never into a grain's nodes:

    d rho_i/dt += delta h sum_j cbar_ij V_j psi_ij,   V_j = m_j / eta_j,

* Molteni & Colagrossi (2009): psi_ij = 2 (rho_j - rho_i) (-x_ij . grad_i W_ij) / (r_ij^2 + 0.01 h^2);
* Antuono et al. (2010) (``model.density_diffusion_renormalised``): psi_ij = -2 (rho_j - rho_i) F_ij
  - (<grad rho>_i + <grad rho>_j) . grad_i W_ij with the renormalised gradients of
  physics/density_gradient.py (a mirror image's reflected), which vanishes pair by pair for a linear density;
* the noise-only form (``model.density_diffusion_noise``): Molteni's psi of the residual r of the density about
  its linear-exact kernel smoothing (physics/density_noise.py), which diffuses the particle-scale checkerboard
  and barely touches a smooth field.

psi_ij is antisymmetric and the weight cbar V_i V_j symmetric, so the diffusion moves mass between the
particles of a material: sum_i V_i d rho_i/dt of the diffusion is zero (plane strain).
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics.artificial_viscosity import mean_sound_speed
from awj_jax.physics.pair_state import RowRates


def continuity_weight(model, inp, pairs, st):
    """w_ij (B, K) of the continuity sum (module docstring), or None where it is 1 for every pair."""
    own = pairs.own
    if model.axisymmetric:
        weight = st.rhoi / st.etaj
        if model.interfaces and model.solids:
            weight = jnp.where(st.same | ~own(inp.solid)[:, None], weight, 0.0)
        return weight
    if model.interfaces:
        weight = jnp.where(st.same, 1.0, st.rhoi / st.rhoj)
        if model.solids:  # a solid's density (like its strain rate) comes from its own material
            weight = jnp.where(st.same | ~own(inp.solid)[:, None], weight, 0.0)
        return weight
    return None


def continuity(model, inp, pairs, refl, st) -> RowRates:
    """d rho_i/dt = sum_j m_j w_ij v_ij . grad_i W_ij, (B,) (module docstring). st: the block's
    :class:`~awj_jax.physics.pair_state.PairState`."""
    fv = pairs.f * st.vx  # v_ij . grad_i W_ij
    weight = continuity_weight(model, inp, pairs, st)
    return RowRates(drho=jnp.sum(st.mj * fv if weight is None else st.mj * weight * fv, axis=1))


def molteni_psi(model, pairs, difference):
    """psi_ij (B, K) of Molteni & Colagrossi: 2 (a_j - a_i) (-x_ij . grad_i W_ij) / (r_ij^2 + 0.01 h^2), with
    x_ij . grad_i W_ij = F_ij r_ij^2; difference (B, K) = a_j - a_i of the diffused field (the density, or its
    particle-scale residual)."""
    h = model.h
    return 2.0 * difference * (-pairs.f * pairs.r2) / (pairs.r2 + 0.01 * h * h)


def antuono_psi(inp, pairs, refl, st):
    """Antuono's psi (B, K): -2 (rho_j - rho_i) F - (<grad rho>_i + <grad rho>_j) . grad_i W_ij (a mirror
    image's gradient reflected). No eta^2: x_ji . grad_i W_ij / r^2 = -F is finite at r -> 0, and the linear
    part cancels exactly."""
    sx, sy = refl
    gri, grj = pairs.own(inp.rho_grad)[:, None, :], pairs.gather(inp.rho_grad)
    return (-2.0 * (st.rhoj - st.rhoi) * pairs.f
            - ((gri[..., 0] + sx * grj[..., 0]) * st.gx + (gri[..., 1] + sy * grj[..., 1]) * st.gy))


def density_diffusion(model, inp, pairs, refl, st) -> RowRates:
    """delta h sum_j cbar_ij V_j psi_ij, (B,) (module docstring): Antuono's psi where the inputs carry the
    renormalised gradient, Molteni's of the residual where they carry the particle-scale residual, Molteni's
    otherwise; zero across an interface and towards a grain's nodes."""
    if inp.rho_grad is not None:
        psi = antuono_psi(inp, pairs, refl, st)
    elif inp.rho_noise is not None:
        psi = molteni_psi(model, pairs, pairs.gather(inp.rho_noise) - pairs.own(inp.rho_noise)[:, None])
    else:
        psi = molteni_psi(model, pairs, st.rhoj - st.rhoi)
    if model.interfaces:
        psi = jnp.where(st.same, psi, 0.0)  # never diffuse density across a material interface
    if model.rigid:
        psi = jnp.where(pairs.gather(inp.rigid), 0.0, psi)  # nor into a grain's nodes
    cbar = mean_sound_speed(inp, pairs)
    return RowRates(drho=inp.delta * model.h * jnp.sum(cbar * st.mj / st.etaj * psi, axis=1))
