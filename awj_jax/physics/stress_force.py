"""The stress force of the pair pass and its work: pressure with the artificial viscosity, the solid's
deviatoric stress with Monaghan's artificial stress, and Bonet & Lok's corrected gradient.

With sigma = -p I + S, A_i = sigma_i / (eta_i rho_i) (eta = rho, r rho in r-z) and the interface weights
ci, cj of physics/pair_state.py:

  pressure     d v_i/dt  = -sum_j m_j (P_ij + Pi_ij) grad_i W_ij,   P_ij = Ap_i ci + Ap_j cj, Ap = p / (eta rho)
               d e_i/dt  = sum_j h_ij m_j (P_ij + Pi_ij) v_ij . grad_i W_ij
  deviatoric   d v_i/dt += sum_j m_j (As_i ci + As_j cj + (R_i + R_j) f_ij^n) . grad_i W_ij
               d e_i/dt -= 1/2 sum_j v_ij . (the same pair force)

with Pi_ij the artificial viscosity (physics/artificial_viscosity.py), h_ij the row's share of the pair's
work (1/2; 1 towards a rigid node, which has no internal energy), As = S / (eta rho), R = -eps T / (eta rho)
Monaghan's artificial stress (T: :func:`awj_jax.physics.solid.tensile_part`) and f_ij = W(r_ij) / W(dx). Each
pair force is antisymmetric (m_i times the row's force on j is minus m_j times j's on i) and its energy term
is its exact work, so momentum is conserved to round-off and kinetic + internal energy up to the time
integration. A uniform stress is force-free on a full lattice.

Contact carries no tension from a solid: across an interface a solid enters with its stress minus its
tensile principal part (``As_c`` of :class:`~awj_jax.physics.pair_inputs.PairInputs`).

One-sided anvil (``model.anvil_y``, scene key ``domain.anvil_y``): a mirror plane at y = 0
holds tension (a ghost pair pulls as hard as it pushes), a real anvil does not. Across that plane only
(the images with sy < 0, the doubly mirrored one included; the axis mirror x = 0 of r-z stays a true
symmetry) both partners of a solid pair enter with sigma minus its tensile principal part T
(``As_c``, as across a material interface), so the pair stress is the compressive part sigma - T and
the plane pushes, never pulls. T is taken of the whole sigma = -p I + S, so the pressure is treated
with it: a particle in hydrostatic tension (p < 0, S = 0) has sigma - T = 0 and feels nothing from
the plane, one in compression (every principal stress <= 0) has T = 0 and the pair is the symmetry
pair to the bit. The pressure coefficient (``Ap``, with the corrected gradient under
solid_force_correction) is untouched; the ``As_c`` part cancels its tensile share. Monaghan's
artificial stress is dropped across the plane: it is a repulsion sized by the tension a pair carries,
to stop that tension clumping particles, and a pair that carries none needs none (kept, it would push
a bar in tension off the plane). Continuity, the velocity gradient and the artificial viscosity
(repulsive on approach only) stay those of the symmetry pair, so a particle leaving the plane still
sees its ghost recede while within 2h. Fluids have no tensile part (T = 0): the plane still holds
their negative pressure. Measured on the Taylor bars (docs/physics.md, Symmetry planes): alone it
rectifies the particle-scale pressure noise of the foot and pumps the bar up; with density diffusion
the bar lifts off near the finite-element bar's time and speed.

Corrected force (``model.solid_force_correction``): between the solid particles of one material the
pair force is (sigma_i B_i + sigma_j B_j) . grad_i W_ij / (eta rho) with B = M^-T of physics/force_correction.py
(its pressure part leaves the pair coefficient P_ij there); elsewhere the plain form above.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics.artificial_viscosity import artificial_viscosity
from awj_jax.physics.pair_state import RowRates
from awj_jax.safe_math import safe_pow


def pressure_coefficient(inp, pairs, st):
    """P_ij = Ap_i ci + Ap_j cj (B, K), zero on the pairs with the corrected gradient (st.corr)."""
    coef = pairs.own(inp.Ap)[:, None] * st.ci + pairs.gather(inp.Ap) * st.cj
    if st.corr is not None:  # the solid pairs of one material take their pressure force with the corrected gradient
        coef = jnp.where(st.corr, 0.0, coef)
    return coef


def pressure_force(model, inp, pairs, refl, st) -> RowRates:
    """(dvx, dvy, de), (B,) each, of the scalar pair coefficient P_ij + Pi_ij (module docstring; Pi_ij with
    ``model.artificial_viscosity``). st: the block's :class:`~awj_jax.physics.pair_state.PairState`."""
    coef = pressure_coefficient(inp, pairs, st)
    if model.artificial_viscosity:
        coef = coef + artificial_viscosity(model, inp, pairs, refl, st)
    a = st.mj * coef * pairs.f
    return RowRates(dvx=-jnp.sum(a * pairs.dx, axis=1), dvy=-jnp.sum(a * pairs.dy, axis=1),
                    de=jnp.sum(st.half * a * st.vx, axis=1))


def anvil_pair(model, refl) -> bool:
    """Whether the partners of this reflection are the ghosts across a one-sided anvil (module docstring)."""
    return model.anvil_y and refl[1] < 0


def deviatoric_coefficients(model, inp, pairs, refl, st):
    """(ai (B, 1, 3), aj (B, K, 3)): the in-plane (xx, yy, xy) deviatoric coefficients As of the row and the
    partners; the tension-free As_c across an interface (the partner of the other material and the row
    alike) and across a one-sided anvil (module docstring)."""
    own, g = pairs.own, pairs.gather
    if anvil_pair(model, refl):
        return own(inp.As_c)[:, None, :], g(inp.As_c)
    ai, aj = own(inp.As)[:, None, :], g(inp.As)
    if model.interfaces:
        ai = jnp.where(st.same[..., None], ai, own(inp.As_c)[:, None, :])
        aj = jnp.where(st.same[..., None], aj, g(inp.As_c))
    return ai, aj


def artificial_stress(model, inp, pairs, refl):
    """Monaghan's (R_i + R_j) f_ij^n, (rxx, ryy, rxy) (B, K) each, f_ij = W(r_ij) / W(dx), n = inp.as_exponent;
    a mirror image's shear component times sx sy."""
    sxy = refl[0] * refl[1]
    ri, rj = pairs.own(inp.R), pairs.gather(inp.R)
    kernel, h = model.kernel_fn, model.h
    fn = kernel.w(pairs.r2, h) / kernel.w(jnp.asarray(model.dx**2, pairs.r2.dtype), h)
    fn = safe_pow(fn, inp.as_exponent)  # zero, with zero gradients, beyond the support
    rxx = (ri[:, 0][:, None] + rj[..., 0]) * fn
    ryy = (ri[:, 1][:, None] + rj[..., 1]) * fn
    rxy = (ri[:, 2][:, None] + sxy * rj[..., 2]) * fn
    return rxx, ryy, rxy


def corrected_stress_force(inp, pairs, corr, ai, aj, ci, cj, sxy, gx, gy):
    """Pair stress force over m_j, (fx, fy) each (B, K): (S_i - p_i I) B_i grad W / (eta_i rho_i) + the same of
    j (Bonet & Lok 1999) on the solid pairs of one material ``corr`` (B, K), where the pressure part left
    the pair coefficient; elsewhere the plain A_i ci + A_j cj of the deviatoric stress (ai, aj (B, K, 3)).
    B_j of a mirror image has its off-diagonal terms times sxy, like the shear stress."""
    g, own = pairs.gather, pairs.own
    bi, bj = own(inp.Bc)[:, None, :], g(inp.Bc)
    gix = jnp.where(corr, bi[..., 0] * gx + bi[..., 1] * gy, gx)
    giy = jnp.where(corr, bi[..., 2] * gx + bi[..., 3] * gy, gy)
    gjx = jnp.where(corr, bj[..., 0] * gx + sxy * bj[..., 1] * gy, gx)
    gjy = jnp.where(corr, sxy * bj[..., 2] * gx + bj[..., 3] * gy, gy)
    pi = jnp.where(corr, own(inp.Ap)[:, None], 0.0)
    pj = jnp.where(corr, g(inp.Ap), 0.0)
    ixx, iyy, ixy = ai[..., 0] * ci - pi, ai[..., 1] * ci - pi, ai[..., 2] * ci
    jxx, jyy, jxy = aj[..., 0] * cj - pj, aj[..., 1] * cj - pj, sxy * aj[..., 2] * cj
    fx = ixx * gix + ixy * giy + jxx * gjx + jxy * gjy
    fy = ixy * gix + iyy * giy + jxy * gjx + jyy * gjy
    return fx, fy


def deviatoric_pair_force(model, inp, pairs, refl, st):
    """The deviatoric (and artificial-stress) pair force, (fx, fy) (B, K) each, m_j included (module
    docstring): the row's force from partner j is (fx, fy) per unit mass of the row."""
    sx, sy = refl
    sxy = sx * sy  # the mirrored shear stress changes sign
    with_r = model.artificial_stress and not anvil_pair(model, refl)  # none across a one-sided anvil
    ai, aj = deviatoric_coefficients(model, inp, pairs, refl, st)
    ci, cj, gx, gy = st.ci, st.cj, st.gx, st.gy
    txx = ai[..., 0] * ci + aj[..., 0] * cj
    tyy = ai[..., 1] * ci + aj[..., 1] * cj
    txy = ai[..., 2] * ci + sxy * aj[..., 2] * cj
    if with_r:
        rxx, ryy, rxy = artificial_stress(model, inp, pairs, refl)
        txx, tyy, txy = txx + rxx, tyy + ryy, txy + rxy
    if st.corr is not None:
        fx, fy = corrected_stress_force(inp, pairs, st.corr, ai, aj, ci, cj, sxy, gx, gy)
        if with_r:  # with the plain gradient
            fx, fy = fx + rxx * gx + rxy * gy, fy + rxy * gx + ryy * gy
        return st.mj * fx, st.mj * fy
    return st.mj * (txx * gx + txy * gy), st.mj * (txy * gx + tyy * gy)


def solid_stress(model, inp, pairs, refl, st) -> RowRates:
    """(dvx, dvy, de), (B,) each, of the deviatoric pair force and its work (module docstring). st: the
    block's :class:`~awj_jax.physics.pair_state.PairState`."""
    fx, fy = deviatoric_pair_force(model, inp, pairs, refl, st)
    return RowRates(dvx=jnp.sum(fx, axis=1), dvy=jnp.sum(fy, axis=1),
                    de=-0.5 * jnp.sum(st.du * fx + st.dw * fy, axis=1))
