"""The SPH pair terms of fluids and solids: the row sums of one block of rows (source paper eqs. 14-15, 31-32).

For particle i with neighbours j (x_ij = x_i - x_j, v_ij = v_i - v_j,
grad_i W_ij = F_ij x_ij) and the stress sigma = -p I + S (S = 0 in fluids):

  continuity   d rho_i/dt = sum_j m_j w_ij v_ij . grad_i W_ij
  momentum     d v_i/dt   = sum_j m_j (A_i q_ij + A_j / q_ij - Pi_ij I + (R_i + R_j) f_ij^n) . grad_i W_ij
                            + Morris viscosity
  energy       d e_i/dt   = -1/2 sum_j m_j v_ij . (A_i q_ij + A_j / q_ij - Pi_ij I + (R_i + R_j) f_ij^n) grad_i W_ij
                            - 1/2 (viscous dissipation)

with A_i = sigma_i / (eta_i rho_i), eta = rho (plane strain) or r rho (axisymmetric):

* q_ij = 1 between particles of one material,
  which is the usual sigma_i/rho_i^2 + sigma_j/rho_j^2 form; across a material
  interface q_ij = eta_i/eta_j, i.e. (sigma_i + sigma_j)/(rho_i rho_j) in plane strain, which
  keeps a uniform stress force-free across a density jump (water on a metal:
  rho ratio 4.4). The continuity weight is w_ij = 1 within a material and
  rho_i/rho_j across one (the source paper's rho_i sum_j m_j/rho_j form).
  Contact between materials carries no tension from a solid: across an
  interface a solid enters with its stress minus its tensile principal part
  (``As_c`` of :class:`~awj_jax.physics.pair_inputs.PairInputs`), and a solid's
  density rate and velocity gradient come from its own material only
  (otherwise water leaving a plate after the release would pull the plate's
  surface row along and stick to it).
* axisymmetric (x = r, y = z, ring masses per radian m = rho r dA): the sums
  are r-weighted, eta = r rho takes the place of rho in A_i = sigma_i/(eta_i rho_i),
  q_ij = eta_i/eta_j and the areas V_j = m_j/eta_j (continuity weight
  w_ij = rho_i/eta_j, velocity gradient), so the pair sum is
  (1/(r rho)) div(r sigma) and stays antisymmetric between ring masses. The
  per-particle hoop terms are added in physics/fluid.py.

Monaghan's artificial viscosity, for v_ij . x_ij < 0:
Pi_ij = (-alpha cbar phi + beta phi^2) / etabar, phi = h v_ij . x_ij / (r_ij^2 + 0.01 h^2),
scaled by the pair's mean Balsara factor with ``model.av_balsara`` (physics/balsara.py); with
``model.av_reconstruction`` v_ij . x_ij is replaced by a_ij = min(0, max(v^_ij . x_ij, k v_ij . x_ij)),
k = RECONSTRUCTION_CAP, its reconstructed value (physics/av_reconstruction.py), blended back to v_ij . x_ij
within AXIS_BAND h of the r-z axis.
R = -eps T is Monaghan's artificial stress (T: :func:`awj_jax.physics.solid.tensile_part`),
f_ij = W(r_ij)/W(dx).

Morris viscosity: sum_j m_j (mu_i + mu_j) F_ij r_ij^2 / (rho_i rho_j (r_ij^2 + eta^2)) v_ij, eta^2 =
VISCOUS_ETA2 h^2. Density diffusion (Molteni & Colagrossi 2009) adds
2 delta h sum_j cbar V_j (rho_j - rho_i) (-x_ij . grad_i W_ij) / (r_ij^2 + 0.01 h^2) within a material.

Every pair term is antisymmetric in (i, j), so momentum is conserved to
round-off, and the energy terms are the exact work of the pair forces, so
kinetic + internal energy is conserved up to the time-integration error.
Elastic strain energy and plastic work both sit in e.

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

Wall partners (Adami et al. 2012) enter with their extrapolated pressure and
density, zero velocity, and the no-slip velocity in the viscous term. The
partners may be mirror images (physics/mirrors.py): refl = (sx, sy) gives
their velocity and shear stress the mirrored signs.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics import gradients
from awj_jax.physics.pair_inputs import PairInputs, PairSums
from awj_jax.safe_math import safe_pow

VISCOUS_ETA2 = 1e-3  # eta^2 / h^2 in the Morris viscous term
# The reconstructed viscosity (physics/av_reconstruction.py): how many times Monaghan's approach the
# reconstructed one may reach, and the band by the r-z axis (in h) where Monaghan's term is kept whole.
RECONSTRUCTION_CAP = 8.0
AXIS_BAND = 1.0


def row_mask(moving, pairs):
    """Pairs whose row is a moving particle (walls only act as partners), (B, K) bool."""
    return pairs.mask & pairs.own(moving)[:, None]


def pair_mask(model, inp, pairs):
    """(B, K) bool: the pairs of one block that enter the SPH pair terms."""
    if model.rigid:
        # A rigid node meets the fluid through these pair terms (as a moving boundary) and every other
        # body through the contact force only; two nodes never pair here.
        g, own = pairs.gather, pairs.own
        ri, rj = own(inp.rigid)[:, None], g(inp.rigid)
        sph = (~ri & ~rj) | (ri & g(inp.fluid)) | (rj & own(inp.fluid)[:, None])
        return row_mask(inp.rows, pairs) & sph
    return row_mask(inp.moving, pairs)


def own_material_areas(model, inp, pairs):
    """(B, K) areas V_j = m_j / eta_j of the pairs of one block that enter the pair terms, zero where the
    partner is of another material: the partners of the corrected gradients of the pre-passes."""
    g, own = pairs.gather, pairs.own
    vol = jnp.where(pair_mask(model, inp, pairs), g(inp.mass) / g(inp.eta), 0.0)
    if model.interfaces:
        vol = jnp.where(own(inp.mat)[:, None] == g(inp.mat), vol, 0.0)
    return vol


def velocity_gradient_sums(model, inp, pairs, refl):
    """(lxx, lxy, lyx, lyy), each (B,): L_ab = sum_j V_j (v_j - v_i)_a grad_i W_ij,b of one block, uncorrected,
    with the areas V_j = m_j / eta_j, the partners of the row's own material only (a body's strain rate comes
    from its own material) and the mirrored partners' velocities (refl = (sx, sy)). The pre-passes of the
    Balsara factor (physics/balsara.py: div v, curl v) and of the reconstructed viscosity
    (physics/av_reconstruction.py: G) share it; returns also the areas (B, K)."""
    sx, sy = refl
    g, own = pairs.gather, pairs.own
    vol = own_material_areas(model, inp, pairs)
    du = own(inp.ux)[:, None] - sx * g(inp.ux)  # v_i - v_j (a ghost's mirrored velocity)
    dw = own(inp.uy)[:, None] - sy * g(inp.uy)
    gx, gy = pairs.f * pairs.dx, pairs.f * pairs.dy
    return (jnp.sum(-vol * du * gx, axis=1), jnp.sum(-vol * du * gy, axis=1),
            jnp.sum(-vol * dw * gx, axis=1), jnp.sum(-vol * dw * gy, axis=1)), vol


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


def reconstructed_approach(inp, pairs, refl, vx):
    """v^_ij . x_ij (B, K) [m^2/s]: the pair's approach with the linear parts of both velocity fields
    removed, limited by van Leer's Phi_ij (physics/av_reconstruction.py); vx (B, K) is v_ij . x_ij."""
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


def pair_terms(model, inp: PairInputs, pairs, refl) -> PairSums:
    """Row sums of one block (:class:`~awj_jax.physics.pair_inputs.PairSums`), each (B,).

    refl = (sx, sy): +-1 per axis; partners are mirror images where negative.
    """
    sx, sy = refl
    g, own = pairs.gather, pairs.own
    mask = pair_mask(model, inp, pairs)
    if model.rigid:
        rj = g(inp.rigid)
    h = model.h
    eta2 = 0.01 * h * h
    mj = jnp.where(mask, g(inp.mass), 0.0)  # masked once: every pair term carries m_j
    rhoi, rhoj = own(inp.rho)[:, None], g(inp.rho)
    etai, etaj = (own(inp.eta)[:, None], g(inp.eta)) if model.axisymmetric else (rhoi, rhoj)
    du = own(inp.ux)[:, None] - sx * g(inp.ux)
    dw = own(inp.uy)[:, None] - sy * g(inp.uy)
    vx = du * pairs.dx + dw * pairs.dy  # v_ij . x_ij
    fv = pairs.f * vx  # v_ij . grad_i W_ij
    gx, gy = pairs.f * pairs.dx, pairs.f * pairs.dy

    # Weights of the i and j parts of the stress coefficient, A_i ci + A_j cj (module docstring).
    same = own(inp.mat)[:, None] == g(inp.mat) if model.interfaces else None
    if model.interfaces:
        q = jnp.where(same, 1.0, etai / etaj)
        ci, cj = q, 1.0 / q
    else:
        ci, cj = 1.0, 1.0
    coef = own(inp.Ap)[:, None] * ci + g(inp.Ap) * cj
    corrected = model.solids and model.solid_force_correction
    if corrected:  # the solid pairs of one material take their pressure force with the corrected gradient
        corr = mask & (same & own(inp.solid)[:, None] if model.interfaces else True)
        coef = jnp.where(corr, 0.0, coef)
    diffusion = model.density_diffusion
    if model.artificial_viscosity or diffusion:
        cbar = 0.5 * (own(inp.c)[:, None] + g(inp.c))  # mean sound speed of the pair
    if model.artificial_viscosity:
        approach = vx
        if model.av_reconstruction:  # the linear parts of the two velocity fields removed
            rec = reconstructed_approach(inp, pairs, refl, vx)
            approach = jnp.minimum(jnp.maximum(rec, RECONSTRUCTION_CAP * vx), 0.0)
            if model.axisymmetric:  # Monaghan's whole term by the axis, blended out over one h
                plain = jnp.minimum(vx, 0.0)
                r_min = 1.0 / jnp.maximum(own(inp.inv_r)[:, None], g(inp.inv_r))
                w = jnp.clip((r_min - AXIS_BAND * h) / h, 0.0, 1.0)
                approach = plain + w * (approach - plain)
        phi = h * approach / (pairs.r2 + eta2)
        pi = (-inp.av_alpha * cbar * phi + inp.av_beta * phi**2) / (0.5 * (etai + etaj))
        if model.av_balsara:  # a boundary partner (wall, rigid node) takes the row's factor
            fi = own(inp.balsara)[:, None]
            pi = pi * 0.5 * (fi + jnp.where(g(inp.moving), g(inp.balsara), fi))
        coef = coef + jnp.where(approach < 0.0, pi, 0.0)

    if model.summation_density:
        drho = jnp.zeros_like(pairs.i, dtype=pairs.f.dtype)
    else:
        if model.axisymmetric:
            weight = rhoi / etaj
            if model.interfaces and model.solids:
                weight = jnp.where(same | ~own(inp.solid)[:, None], weight, 0.0)
        elif model.interfaces:
            weight = jnp.where(same, 1.0, rhoi / rhoj)
            if model.solids:  # a solid's density (like its strain rate) comes from its own material
                weight = jnp.where(same | ~own(inp.solid)[:, None], weight, 0.0)
        else:
            weight = None
        drho = jnp.sum(mj * fv if weight is None else mj * weight * fv, axis=1)
        if diffusion:
            # Molteni & Colagrossi (2009): 2 delta h c sum_j V_j (rho_j - rho_i) (-x_ij . grad_i W_ij) / (r^2 + eta^2)
            if inp.rho_grad is None:
                psi = 2.0 * (rhoj - rhoi) * (-pairs.f * pairs.r2) / (pairs.r2 + eta2)
            else:
                # Antuono et al. (2010): less (<grad rho>_i + <grad rho>_j) . grad_i W_ij, the part that a linear
                # density field gives (a mirror image's gradient reflected; physics/density_gradient.py). No eta^2:
                # x_ji . grad_i W_ij / r^2 = -f is finite at r -> 0, and the linear part cancels exactly.
                gri, grj = own(inp.rho_grad)[:, None, :], g(inp.rho_grad)
                psi = (-2.0 * (rhoj - rhoi) * pairs.f
                       - ((gri[..., 0] + sx * grj[..., 0]) * gx + (gri[..., 1] + sy * grj[..., 1]) * gy))
            if same is not None:
                psi = jnp.where(same, psi, 0.0)  # never diffuse density across a material interface
            if model.rigid:
                psi = jnp.where(rj, 0.0, psi)  # nor into a grain's nodes
            drho = drho + inp.delta * h * jnp.sum(cbar * mj / etaj * psi, axis=1)

    a = mj * coef * pairs.f
    dvx = -jnp.sum(a * pairs.dx, axis=1)
    dvy = -jnp.sum(a * pairs.dy, axis=1)
    # Each partner takes half the work of a pair force as internal energy; a rigid node has none, so a
    # fluid particle takes all the work of its pairs with nodes (the energy stays closed).
    half = jnp.where(rj, 1.0, 0.5) if model.rigid else 0.5
    de = jnp.sum(half * a * vx, axis=1)

    if model.solids:
        sxy = sx * sy  # the mirrored shear stress changes sign
        # a one-sided anvil (module docstring): the ghosts across y = 0 carry tension-free stress
        anvil = model.anvil_y and sy < 0
        artificial_stress = model.artificial_stress and not anvil
        ai, aj = own(inp.As)[:, None, :], g(inp.As)
        if anvil:
            ai, aj = own(inp.As_c)[:, None, :], g(inp.As_c)
        elif model.interfaces:
            ai = jnp.where(same[..., None], ai, own(inp.As_c)[:, None, :])
            aj = jnp.where(same[..., None], aj, g(inp.As_c))
        txx = ai[..., 0] * ci + aj[..., 0] * cj
        tyy = ai[..., 1] * ci + aj[..., 1] * cj
        txy = ai[..., 2] * ci + sxy * aj[..., 2] * cj
        if artificial_stress:
            ri, rj = own(inp.R), g(inp.R)
            fn = (model.kernel_fn.w(pairs.r2, h) / model.kernel_fn.w(jnp.asarray(model.dx**2, pairs.r2.dtype), h))
            fn = safe_pow(fn, inp.as_exponent)  # zero, with zero gradients, beyond the support
            rxx = (ri[:, 0][:, None] + rj[..., 0]) * fn
            ryy = (ri[:, 1][:, None] + rj[..., 1]) * fn
            rxy = (ri[:, 2][:, None] + sxy * rj[..., 2]) * fn
            txx, tyy, txy = txx + rxx, tyy + ryy, txy + rxy
        if corrected:
            fx, fy = corrected_stress_force(inp, pairs, corr, ai, aj, ci, cj, sxy, gx, gy)
            if artificial_stress:  # with the plain gradient
                fx, fy = fx + rxx * gx + rxy * gy, fy + rxy * gx + ryy * gy
            fx, fy = mj * fx, mj * fy
        else:
            fx = mj * (txx * gx + txy * gy)
            fy = mj * (txy * gx + tyy * gy)
        dvx = dvx + jnp.sum(fx, axis=1)
        dvy = dvy + jnp.sum(fy, axis=1)
        de = de - 0.5 * jnp.sum(du * fx + dw * fy, axis=1)

    if model.viscosity:
        # eta^2 regularises r -> 0 only; 0.01 h^2 (Monaghan's AV value) would damp the
        # nearest-neighbour weight by ~2 % at h = 1.5 dx and bias the viscosity low.
        mu = inp.mu
        visc = mj * (own(mu)[:, None] + g(mu)) * pairs.f * pairs.r2 / (rhoi * rhoj * (pairs.r2 + VISCOUS_ETA2 * h * h))
        if model.walls:  # wall partners enter with their no-slip velocity
            du = own(inp.ux)[:, None] - sx * g(inp.vx)
            dw = own(inp.uy)[:, None] - sy * g(inp.vy)
        dvx = dvx + jnp.sum(visc * du, axis=1)
        dvy = dvy + jnp.sum(visc * dw, axis=1)
        de = de - jnp.sum(half * visc * (du * du + dw * dw), axis=1)

    grad = moment = None
    if model.solids:
        # L_i = sum_j V_j (v_j - v_i) (x) grad_i W_ij with the area V_j = m_j / eta_j
        vol = mj / etaj
        if model.interfaces:
            # a body's strain rate comes from its own material: a fluid (or another body) moving along or
            # away from its surface does not strain it
            vol = jnp.where(same, vol, 0.0)
        grad = (jnp.sum(-vol * du * gx, axis=1), jnp.sum(-vol * du * gy, axis=1),
                jnp.sum(-vol * dw * gx, axis=1), jnp.sum(-vol * dw * gy, axis=1))
        if model.gradient_correction and not corrected:  # (corrected: M^-1 from the pre-pass)
            moment = gradients.moment_sums(vol, pairs)
    return PairSums(dvx=dvx, dvy=dvy, drho=drho, de=de, grad=grad, moment=moment)
