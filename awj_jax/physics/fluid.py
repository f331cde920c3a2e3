"""Right-hand side of the SPH equations for fluids and solids (source paper eqs. 14-15, 31-32; DESIGN.md s3).

For particle i with neighbours j (x_ij = x_i - x_j, v_ij = v_i - v_j,
grad_i W_ij = F_ij x_ij) and the stress sigma = -p I + S (S = 0 in fluids):

  continuity   d rho_i/dt = sum_j m_j w_ij v_ij . grad_i W_ij
  momentum     d v_i/dt   = sum_j m_j (A_i q_ij + A_j / q_ij - Pi_ij I + (R_i + R_j) f_ij^n) . grad_i W_ij
                            + Morris viscosity + g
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
  interface a solid enters with its stress minus its tensile principal part,
  and a solid's density rate and velocity gradient come from its own
  material only (otherwise water leaving a plate after the release would pull
  the plate's surface row along and stick to it).
* axisymmetric (x = r, y = z, ring masses per radian m = rho r dA): the sums
  are r-weighted, eta = r rho takes the place of rho in A_i = sigma_i/(eta_i rho_i),
  q_ij = eta_i/eta_j and the areas V_j = m_j/eta_j (continuity weight
  w_ij = rho_i/eta_j, velocity gradient), so the pair sum is
  (1/(r rho)) div(r sigma) and stays antisymmetric between ring masses:
  axial momentum and energy are conserved as in plane strain. Per particle:
  d rho_i/dt -= rho_i v_r,i / r_i,  d v_r,i/dt -= sigma_thth,i / (rho_i r_i),
  d e_i/dt += sigma_thth,i v_r,i / (rho_i r_i),  eps_dot_thth = v_r / r.
  Known limitation: the mirror ghosts of the axis enter with positive mass,
  which damps the SPH grad(eta) within ~2h of the axis, so at a uniform
  pressure the first particle row feels a net outward push of ~p/(rho dx)
  (tests/test_axisymmetric.py measures it). Two remedies were tried and
  rejected because they made the Taylor bar unstable near the axis: odd ghost
  masses, and replacing 1/r_i in the hoop terms by the pair sum's own
  estimate of it; the analytic 1/r is the restoring force that keeps
  particles off the axis.

Monaghan's artificial viscosity, for v_ij . x_ij < 0:
Pi_ij = (-alpha cbar phi + beta phi^2) / etabar, phi = h v_ij . x_ij / (r_ij^2 + 0.01 h^2).
R = -eps T is Monaghan's artificial stress (T: :func:`awj_jax.physics.solid.tensile_part`),
f_ij = W(r_ij)/W(dx).

Every pair term is antisymmetric in (i, j), so momentum is conserved to
round-off, and the energy terms are the exact work of the pair (and hoop)
forces, so kinetic + internal energy is conserved up to the time-integration
error. Elastic strain energy and plastic work both sit in e.

Symmetry planes: a mirror plane at x = 0 (the axis in r-z) and/or y = 0 of
the state coordinates acts through ghost images of the real particles. A
ghost x'_j of a particle j on the same side of the plane is never nearer to
i than j itself, so the ghost pairs are a subset of the real neighbour list
(plus each particle's own image) and need no list of their own. Ghosts carry
the mirrored velocity and shear stress.

Wall partners (Adami et al. 2012) enter with their extrapolated pressure and
density, zero velocity, and the no-slip velocity in the viscous term.

Failed material (Johnson-Cook damage D >= 1) stays in the sums with S = 0 and
its pressure clipped at p >= 0: it carries compression, never tension or shear,
so eroded debris is pushed aside instead of flying through intact material.
With the smooth damage relaxation (numerics.damage_band > 0) a damaged particle
carries keep = 1 - omega(D) of its deviatoric stress and tension
(physics/damage.softening).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.neighbors import minimum_image
from awj_jax.physics import contact as contact_lib
from awj_jax.physics import damage as damage_lib
from awj_jax.physics import gradients, pair_inputs
from awj_jax.physics import shifting as shifting_lib
from awj_jax.physics import solid as solid_lib
from awj_jax.physics import walls as walls_lib
from awj_jax.physics.pair_inputs import PairInputs, PairSums
from awj_jax.physics.pairs import Pairs, build_pairs, map_rows
from awj_jax.pytree import replace
from awj_jax.safe_math import safe_pow
from awj_jax.state import Rates

VISCOUS_ETA2 = 1e-3  # eta^2 / h^2 in the Morris viscous term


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
        inp = replace(inp, balsara=_balsara(model, inp, parts, idx, pairs_of))
    minv = None
    if model.solids and model.solid_force_correction:  # Bonet & Lok: the moments before the force pass
        minv = _inverse_moments(model, inp, parts, idx, pairs_of)
        inp = replace(inp, Bc=jnp.swapaxes(minv, 1, 2).reshape(-1, 4))

    def block(idx_b, rows):
        pairs = pairs_of(idx_b, rows)
        out = _with_mirrors(model, parts.x, pairs, rows, pairs_of, lambda pr, refl: _pair_terms(model, inp, pr, refl))
        shift = None
        if model.shifting:
            shift = shifting_lib.shift(model, num.shifting, parts, pairs, _row_mask(parts.moving, pairs))
        return out, shift

    sums, shift = map_rows(model.row_block, block, idx)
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


def _with_mirrors(model, x, pairs, rows, pairs_of, terms):
    """Row sums ``terms(pairs, refl)`` (a pytree of (B,) arrays) plus those of the mirror images.

    A ghost is at least as far from row i as i is from the plane: blocks of rows (sorted by cell) with
    no row within the kernel support of the plane skip the mirrored pass.
    """
    out = terms(pairs, (1, 1))
    zeros = pair_inputs.zeros_like(out)
    for refl in model.reflections:
        def mirrored(_, refl=refl):
            acc = zeros
            for pr in (pairs, pairs_of(rows[:, None], rows)):  # mirrored neighbours, and the own image
                acc = pair_inputs.add(acc, terms(_mirror(model, x, pr, refl), refl))
            return acc

        xr = x[rows]
        near = jnp.ones((), bool)
        for axis in (0, 1):
            if refl[axis] < 0:
                near = near & jnp.any(xr[:, axis] < model.cutoff)
        out = pair_inputs.add(out, jax.lax.cond(near, mirrored, lambda _: zeros, None))
    return out


def _balsara(model, inp, parts, idx, pairs_of):
    """Balsara (1995) factor f_i = |div v| / (|div v| + |curl v| + 1e-4 c_i / h), (N,) in [0, 1).

    div v and curl v = dv_y/dx - dv_x/dy come from a pass of their own (same areas and material rule
    as the solid's velocity gradient; axisymmetric div v includes the hoop rate v_r / r). The
    artificial viscosity of a pair is scaled by (f_i + f_j) / 2: ~1 in compression, ~0 in shearing or
    rotating flow (plastic flow is nearly isochoric), where Monaghan's term acts as a shear viscosity
    ~ alpha c h / 8 that would add to the material's strength.
    """
    def block(idx_b, rows):
        pairs = pairs_of(idx_b, rows)
        return _with_mirrors(model, parts.x, pairs, rows, pairs_of,
                             lambda pr, refl: _velocity_derivative_terms(model, inp, pr, refl))

    div, curl = map_rows(model.row_block, block, idx)
    if model.axisymmetric:
        div = div + inp.inv_r * parts.v[:, 0]  # the hoop direction adds no vorticity
    a, b = jnp.abs(div), jnp.abs(curl)
    f = a / (a + b + 1e-4 * parts.c / model.h)
    return jnp.where(parts.moving, f, 1.0)  # boundaries take their partner's factor (see _pair_terms)


def _pair_mask(model, inp, pairs):
    """(B, K) bool: the pairs of one block that enter the SPH pair terms."""
    if model.rigid:
        # A rigid node meets the fluid through these pair terms (as a moving boundary) and every other
        # body through the contact force only; two nodes never pair here.
        g, own = pairs.gather, pairs.own
        ri, rj = own(inp.rigid)[:, None], g(inp.rigid)
        sph = (~ri & ~rj) | (ri & g(inp.fluid)) | (rj & own(inp.fluid)[:, None])
        return _row_mask(inp.rows, pairs) & sph
    return _row_mask(inp.moving, pairs)


def _velocity_derivative_terms(model, inp, pairs, refl):
    """Row sums (div v, curl v) (in-plane parts), each (B,), with the velocity-gradient weights."""
    sx, sy = refl
    g, own = pairs.gather, pairs.own
    mask = _pair_mask(model, inp, pairs)
    vol = jnp.where(mask, g(inp.mass) / g(inp.eta), 0.0)
    if model.interfaces:
        vol = jnp.where(own(inp.mat)[:, None] == g(inp.mat), vol, 0.0)
    du = own(inp.ux)[:, None] - sx * g(inp.ux)
    dw = own(inp.uy)[:, None] - sy * g(inp.uy)
    gx, gy = pairs.f * pairs.dx, pairs.f * pairs.dy
    div = jnp.sum(-vol * (du * gx + dw * gy), axis=1)
    curl = jnp.sum(-vol * (dw * gx - du * gy), axis=1)
    return div, curl


def _row_mask(moving, pairs):
    """Pairs whose row is a moving particle (walls only act as partners), (B, K) bool."""
    return pairs.mask & pairs.own(moving)[:, None]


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
        if model.interfaces or model.artificial_stress:
            tension = solid_lib.tensile_part(parts.p, S, parts.rho, solid)  # computed once for both uses
        if model.interfaces:
            # Contact stress between different materials: sigma minus its tensile principal part (a contact
            # carries no tension).
            solids.update(As_c=As - tension * (parts.rho / eta)[:, None], solid=solid)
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


def _mirror(model, x, pairs: Pairs, refl) -> Pairs:
    """Pairs with partner j replaced by its mirror image across the planes x = 0 (sx < 0) / y = 0 (sy < 0)."""
    sx, sy = refl
    (lx, ly), (px, py) = model.domain.box, model.domain.periodic
    xi, yi = x[:, 0][pairs.i][:, None], x[:, 1][pairs.i][:, None]
    xj, yj = x[:, 0][pairs.j], x[:, 1][pairs.j]  # (B, K) each: component arrays vectorise well on CPU
    dx = xi + xj if sx < 0 else minimum_image(xi - xj, lx, px)
    dy = yi + yj if sy < 0 else minimum_image(yi - yj, ly, py)
    r2 = dx * dx + dy * dy
    return Pairs(i=pairs.i, j=pairs.j, mask=pairs.mask, dx=dx, dy=dy, r2=r2,
                 f=model.kernel_fn.grad_factor(r2, model.h))


def _gradient(sums: PairSums, minv=None):
    """Velocity gradient (N, 2, 2) from the pair sums' ``grad`` (corrected by ``moment`` when present, or
    times the pre-pass's M^-1 (N, 2, 2) when given)."""
    lxx, lxy, lyx, lyy = sums.grad
    grad = jnp.stack([jnp.stack([lxx, lxy], -1), jnp.stack([lyx, lyy], -1)], -2)
    if minv is not None:
        return grad @ minv
    return grad if sums.moment is None else gradients.apply_correction(grad, *sums.moment)


def _inverse_moments(model, inp, parts, idx, pairs_of):
    """M_i^-1 (N, 2, 2) of the moments M_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij of a solid's own
    material (mirror images included; the areas V_j = m_j / eta_j of the velocity gradient); the identity
    on rows with a degenerate M and on non-solid rows (gradients.inverse_moment)."""
    def block(idx_b, rows):
        return _with_mirrors(model, parts.x, pairs_of(idx_b, rows), rows, pairs_of,
                             lambda pr, refl: _moment_terms(model, inp, pr))

    minv = gradients.inverse_moment(*map_rows(model.row_block, block, idx), parts.rho.dtype)
    solid = model.kinds.is_solid(parts.mat) & parts.moving
    return jnp.where(solid[:, None, None], minv, jnp.eye(2, dtype=minv.dtype))


def _moment_terms(model, inp, pairs):
    """Row sums (mxx, mxy, myx, myy), each (B,), of M = sum_j V_j (x_j - x_i) (x) grad_i W_ij over the
    pairs of one material (pairs may be mirrored: their dx, dy are)."""
    g, own = pairs.gather, pairs.own
    vol = jnp.where(_pair_mask(model, inp, pairs), g(inp.mass) / g(inp.eta), 0.0)
    if model.interfaces:
        vol = jnp.where(own(inp.mat)[:, None] == g(inp.mat), vol, 0.0)
    gx, gy = pairs.f * pairs.dx, pairs.f * pairs.dy
    return (jnp.sum(-vol * pairs.dx * gx, axis=1), jnp.sum(-vol * pairs.dx * gy, axis=1),
            jnp.sum(-vol * pairs.dy * gx, axis=1), jnp.sum(-vol * pairs.dy * gy, axis=1))


def _corrected_stress_force(inp, pairs, corr, ai, aj, ci, cj, sxy, gx, gy):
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


def _pair_terms(model, inp: PairInputs, pairs, refl) -> PairSums:
    """Row sums of one block (:class:`~awj_jax.physics.pair_inputs.PairSums`), each (B,).

    refl = (sx, sy): +-1 per axis; partners are mirror images where negative.
    """
    sx, sy = refl
    g, own = pairs.gather, pairs.own
    mask = _pair_mask(model, inp, pairs)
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
        phi = h * vx / (pairs.r2 + eta2)
        pi = (-inp.av_alpha * cbar * phi + inp.av_beta * phi**2) / (0.5 * (etai + etaj))
        if model.av_balsara:  # a boundary partner (wall, rigid node) takes the row's factor
            fi = own(inp.balsara)[:, None]
            pi = pi * 0.5 * (fi + jnp.where(g(inp.moving), g(inp.balsara), fi))
        coef = coef + jnp.where(vx < 0.0, pi, 0.0)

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
            psi = 2.0 * (rhoj - rhoi) * (-pairs.f * pairs.r2) / (pairs.r2 + eta2)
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
        ai, aj = own(inp.As)[:, None, :], g(inp.As)
        if model.interfaces:
            ai = jnp.where(same[..., None], ai, own(inp.As_c)[:, None, :])
            aj = jnp.where(same[..., None], aj, g(inp.As_c))
        txx = ai[..., 0] * ci + aj[..., 0] * cj
        tyy = ai[..., 1] * ci + aj[..., 1] * cj
        txy = ai[..., 2] * ci + sxy * aj[..., 2] * cj
        if model.artificial_stress:
            ri, rj = own(inp.R), g(inp.R)
            fn = (model.kernel_fn.w(pairs.r2, h) / model.kernel_fn.w(jnp.asarray(model.dx**2, pairs.r2.dtype), h))
            fn = safe_pow(fn, inp.as_exponent)  # zero, with zero gradients, beyond the support
            rxx = (ri[:, 0][:, None] + rj[..., 0]) * fn
            ryy = (ri[:, 1][:, None] + rj[..., 1]) * fn
            rxy = (ri[:, 2][:, None] + sxy * rj[..., 2]) * fn
            txx, tyy, txy = txx + rxx, tyy + ryy, txy + rxy
        if corrected:
            fx, fy = _corrected_stress_force(inp, pairs, corr, ai, aj, ci, cj, sxy, gx, gy)
            if model.artificial_stress:  # with the plain gradient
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
            moment = (jnp.sum(-vol * pairs.dx * gx, axis=1), jnp.sum(-vol * pairs.dx * gy, axis=1),
                      jnp.sum(-vol * pairs.dy * gx, axis=1), jnp.sum(-vol * pairs.dy * gy, axis=1))
    return PairSums(dvx=dvx, dvy=dvy, drho=drho, de=de, grad=grad, moment=moment)


def summation_density(model, parts, pairs):
    """rho_i = m_i W(0) + sum_j m_j W_ij over moving neighbours, (B,)."""
    w = model.kernel_fn.w(pairs.r2, model.h)
    use = pairs.mask & pairs.gather(parts.moving)
    w0 = model.kernel_fn.w(jnp.zeros((), pairs.r2.dtype), model.h)
    return pairs.own(parts.mass) * w0 + jnp.sum(jnp.where(use, pairs.gather(parts.mass) * w, 0.0), axis=1)
