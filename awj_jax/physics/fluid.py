"""Right-hand side of the SPH equations for fluids and solids: :func:`rates` (docs/physics.md).

One evaluation, in order: the density by kernel summation (``model.summation_density``), pressure and
sound speed from the EOS, the wall (Adami) and rigid-node extrapolation (physics/walls.py), the
per-particle :class:`~awj_jax.physics.pair_inputs.PairInputs`, the Balsara factor (physics/balsara.py),
the reconstructed viscosity's velocity gradient (physics/av_reconstruction.py), the renormalised density
gradient of Antuono's density diffusion (physics/density_gradient.py), the corrected-gradient moments
(physics/force_correction.py, numerics.solid_force_correction), the
pair pass (physics/pair_terms.py, with the ghosts of the symmetry planes, physics/mirrors.py) and the
shifting (physics/shifting.py), the contact forces (physics/contact.py), the stress rate
(physics/solid.py), then the per-particle terms below and the rigid nodes' force.

Per particle, after the pair sums:

* axisymmetric (x = r, y = z, ring masses per radian m = rho r dA): the r-weighted pair sums give
  (1/(r rho)) div(r sigma) (physics/pair_terms.py) and the hoop terms add
  d rho_i/dt -= rho_i v_r,i / r_i,  d v_r,i/dt -= sigma_thth,i / (rho_i r_i),
  d e_i/dt += sigma_thth,i v_r,i / (rho_i r_i),  eps_dot_thth = v_r / r,
  with 1/r = 1/max(r, dx/4); axial momentum and energy are conserved as in plane strain.
  Known limitation: the mirror ghosts of the axis enter with positive mass,
  which damps the SPH grad(eta) within ~2h of the axis, so at a uniform
  pressure the first particle row feels a net outward push of ~p/(rho dx)
  (tests/test_axisymmetric.py measures it). Two remedies were tried and
  rejected because they made the Taylor bar unstable near the axis: odd ghost
  masses, and replacing 1/r_i in the hoop terms by the pair sum's own
  estimate of it; the analytic 1/r is the restoring force that keeps
  particles off the axis.
* gravity: d v_i/dt += g.

Failed material (Johnson-Cook damage D >= 1) stays in the sums with S = 0 and
its pressure clipped at p >= 0: it carries compression, never tension or shear,
so eroded debris is pushed aside instead of flying through intact material.
With the smooth damage relaxation (numerics.damage_band > 0) a damaged particle
carries keep = 1 - omega(D) of its deviatoric stress and tension
(physics/damage.softening).
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics import av_reconstruction, density_gradient, density_noise, force_correction, gradients
from awj_jax.physics import balsara as balsara_lib
from awj_jax.physics import contact as contact_lib
from awj_jax.physics import damage as damage_lib
from awj_jax.physics import shifting as shifting_lib
from awj_jax.physics import solid as solid_lib
from awj_jax.physics import walls as walls_lib
from awj_jax.physics.mirrors import pair_pass
from awj_jax.physics.pair_inputs import PairInputs, PairSums
from awj_jax.physics.pair_state import row_mask
from awj_jax.physics.pair_terms import pair_terms
from awj_jax.physics.pairs import build_pairs, map_rows
from awj_jax.pytree import replace
from awj_jax.state import Rates


def rates(model, params, parts, idx, accel=None):
    """Rates of change and the particles with updated p, c (and wall state).

    params: the traced :class:`~awj_jax.params.Params`;
    parts: Particles at the evaluation point; idx: (N, K) Dense neighbour index;
    accel: (N, 2) acceleration of the rigid nodes (moving boundaries), or None.
    Returns (Rates, Particles). Row-local passes run over blocks of
    ``model.row_block`` rows (see :func:`~awj_jax.physics.pairs.map_rows`).
    """
    materials, num = params.materials, params.numerics
    gravity = num.gravity if model.has_gravity else None
    interacting = parts.interacting

    def pairs_of(idx_b, rows):
        return build_pairs(model, parts.x, interacting, idx_b, rows)

    if model.summation_density:
        rho = map_rows(model.row_block, lambda ib, r: summation_density(model, parts, pairs_of(ib, r)), idx)
        parts = replace(parts, rho=jnp.where(parts.moving, rho, parts.rho))
    p, c = materials.pressure_and_sound_speed(model.kinds, parts.mat, parts.rho, parts.e)
    keep = None
    if model.failure:
        # failed (and, with the smooth relaxation, damaged) material: no tension, no deviatoric stress
        keep = 1.0 - damage_lib.softening(parts.solid.damage, parts.solid.failed,
                                          num.damage_band if model.damage_softening else None)
        p = jnp.where(p < 0.0, keep * p, p)
    parts = replace(parts, p=jnp.where(parts.boundary, parts.p, p), c=c)

    v_visc = parts.v
    fluid = nodes = None
    if model.rigid:
        fluid = parts.moving & interacting & ~model.kinds.is_solid(parts.mat)
        # the rigid nodes' indices (their count is static; particle sorting moves them around)
        # (a batch of layouts shares the largest count: a member with fewer nodes fills the rest with its
        # last particle, an inactive padding particle, whose rows carry nothing)
        nodes = jnp.nonzero(parts.rigid, size=model.n_nodes, fill_value=parts.n - 1)[0]
    if model.walls:
        sums = map_rows(model.row_block,
                        lambda ib, r: walls_lib.shepard(model, parts, pairs_of(ib, r), fluid, accel, gravity), idx)
        parts, v_visc = walls_lib.apply(model.kinds, materials, parts, *sums)
    elif model.rigid:  # only the nodes are boundaries: a pass over their rows
        sums = map_rows(model.row_block, lambda ib, r: walls_lib.shepard(
            model, parts, pairs_of(ib, nodes[r]), fluid, accel, gravity), idx[nodes])
        sums = [jnp.zeros_like(parts.rho).at[nodes].set(a) for a in sums]
        parts, v_visc = walls_lib.apply(model.kinds, materials, parts, *sums)
    inp = _inputs(model, params, parts, v_visc, keep, fluid)
    if model.av_balsara and model.artificial_viscosity:
        inp = replace(inp, balsara=balsara_lib.factor(model, inp, parts, idx, pairs_of))
    if model.av_reconstruction and model.artificial_viscosity:
        inp = replace(inp, vgrad=av_reconstruction.velocity_gradient(model, inp, parts, idx, pairs_of))
    if model.density_diffusion_renormalised:  # (set only with density_diffusion)
        inp = replace(inp, rho_grad=density_gradient.density_gradient(model, inp, parts, idx, pairs_of))
    if model.density_diffusion_noise:  # (set only with density_diffusion)
        inp = replace(inp, rho_noise=density_noise.density_noise(model, inp, parts, idx, pairs_of))
    minv = None
    if model.solids and model.solid_force_correction:  # Bonet & Lok: the moments before the force pass
        minv = force_correction.inverse_moments(model, inp, parts, idx, pairs_of)
        inp = replace(inp, Bc=jnp.swapaxes(minv, 1, 2).reshape(-1, 4))

    def terms(pairs, refl):
        return pair_terms(model, inp, pairs, refl)

    shift = None
    if model.shifting:  # over the real pairs, in the same blocks
        sums, shift = pair_pass(model, parts.x, idx, pairs_of, terms, real=lambda pairs: shifting_lib.shift(
            model, num.shifting, parts, pairs, row_mask(parts.moving, pairs)))
    else:
        sums = pair_pass(model, parts.x, idx, pairs_of, terms)
    if model.contact:
        cf, cu = contact_lib.forces(model, contact_lib.inputs(model, params, parts), parts, idx, nodes, pairs_of)
    dvx, dvy, drho, de = sums.dvx, sums.dvy, sums.drho, sums.de
    vr_over_r = inp.inv_r * parts.v[:, 0] if model.axisymmetric else 0.0  # hoop strain rate
    dS = None
    if model.solids:
        dS = solid_lib.stress_rate(model.kinds, materials, parts, _gradient(sums, minv), vr_over_r)
    if model.axisymmetric:
        sig_hoop = -parts.p + (inp.S[:, 3] if model.solids else 0.0)
        drho = drho - parts.rho * vr_over_r
        dvx = dvx - sig_hoop / parts.rho * inp.inv_r
        de = de + sig_hoop / parts.rho * vr_over_r
    if model.has_gravity:
        dvx = dvx + gravity[0]
        dvy = dvy + gravity[1]
    moving = parts.moving & interacting
    force = contact = None
    if model.rigid:
        # rigid nodes: the force of the fluid pairs (m_k times the pair sum) plus contact; the body
        # dynamics turns it into the node's rigid-body acceleration
        force = parts.mass[:, None] * jnp.stack([dvx, dvy], axis=-1)
        contact = jnp.zeros_like(parts.rho)
        if model.contact:  # cu is nonzero on interacting node rows only (masked pairs carry none)
            force, contact = force + cf, cu
            dvx, dvy = dvx + cf[:, 0] / parts.mass, dvy + cf[:, 1] / parts.mass
        force = jnp.where((parts.rigid & interacting)[:, None], force, 0.0)
    out = Rates(
        dv=jnp.where(moving[:, None], jnp.stack([dvx, dvy], axis=-1), 0.0),
        drho=jnp.where(moving, drho, 0.0),
        de=jnp.where(moving, de, 0.0),
        shift=shift,
        dS=dS,
        force=force,
        contact=contact,
    )
    return out, parts


def _inputs(model, params, parts, v_visc, keep=None, fluid=None) -> PairInputs:
    """The :class:`~awj_jax.physics.pair_inputs.PairInputs` of one evaluation.

    keep (N,): 1 - damage weight, the fraction of the deviatoric stress a particle carries (None: all);
    fluid (N,): the fluid particles that meet rigid nodes (with ``model.rigid``).
    """
    materials, num = params.materials, params.numerics
    eta = parts.rho
    inv_r = None
    if model.axisymmetric:
        inv_r = 1.0 / jnp.maximum(parts.x[:, 0], 0.25 * model.dx)  # particles sit at r >= dx/2
        eta = parts.x[:, 0] * parts.rho
    solids = {}
    if model.solids:
        S = parts.solid.S if keep is None else parts.solid.S * keep[:, None]
        As = S[:, :3] / (eta * parts.rho)[:, None]
        solids = {"S": S, "As": As}
        solid = model.kinds.is_solid(parts.mat)
        tension_free = model.interfaces or model.anvil_y
        if tension_free or model.artificial_stress:
            tension = solid_lib.tensile_part(parts.p, S, parts.rho, solid)  # computed once for both uses
        if tension_free:
            # Contact stress between different materials, and across a one-sided anvil: sigma minus its
            # tensile principal part (a contact carries no tension).
            solids.update(As_c=As - tension * (parts.rho / eta)[:, None])
        if model.interfaces:
            solids.update(solid=solid)
        if model.artificial_stress:
            # Monaghan's artificial stress R = -eps (tensile part) / rho^2 (none on failed particles)
            R = jnp.where(parts.solid.failed[:, None], 0.0, -num.artificial_stress * tension)
            solids.update(as_exponent=num.artificial_stress_exponent,
                          R=R * (parts.rho / eta)[:, None] if model.axisymmetric else R)
    rigid = {}
    if model.rigid:
        rigid = {"rigid": parts.rigid, "fluid": fluid, "rows": (parts.moving | parts.rigid) & parts.interacting}
    return PairInputs(
        mass=parts.mass, rho=parts.rho, c=parts.c, vx=v_visc[:, 0], vy=v_visc[:, 1], ux=parts.v[:, 0],
        uy=parts.v[:, 1], mat=parts.mat, moving=parts.moving, eta=eta, Ap=parts.p / (eta * parts.rho),
        inv_r=inv_r, **solids, **rigid,
        mu=materials.viscosity[parts.mat] if model.viscosity else None,
        av_alpha=num.av_alpha if model.artificial_viscosity else None,
        av_beta=num.av_beta if model.artificial_viscosity else None,
        delta=num.density_diffusion if model.density_diffusion else None)


def _gradient(sums: PairSums, minv=None):
    """Velocity gradient (N, 2, 2) from the pair sums' ``grad`` (corrected by ``moment`` when present, or
    times the pre-pass's M^-1 (N, 2, 2) when given)."""
    lxx, lxy, lyx, lyy = sums.grad
    grad = jnp.stack([jnp.stack([lxx, lxy], -1), jnp.stack([lyx, lyy], -1)], -2)
    if minv is not None:
        return grad @ minv
    return grad if sums.moment is None else gradients.apply_correction(grad, *sums.moment)


def summation_density(model, parts, pairs):
    """rho_i = m_i W(0) + sum_j m_j W_ij over moving neighbours, (B,)."""
    w = model.kernel_fn.w(pairs.r2, model.h)
    use = pairs.mask & pairs.gather(parts.moving)
    w0 = model.kernel_fn.w(jnp.zeros((), pairs.r2.dtype), model.h)
    return pairs.own(parts.mass) * w0 + jnp.sum(jnp.where(use, pairs.gather(parts.mass) * w, 0.0), axis=1)
