"""Per-particle parts of the solid model: artificial stress, stress rate, end-of-step update.

The pair sums (momentum with the full stress sigma = -p I + S, the velocity
gradient) live in :mod:`awj_jax.physics.fluid`; this module holds what acts
on one particle at a time. Shapes: N particles, deviators S (N, 4) in the
(xx, yy, xy, zz) layout of :mod:`awj_jax.physics.strength`.

Artificial stress (Monaghan 2000; Gray, Monaghan & Swift 2001)
-------------------------------------------------------------
For each solid particle the in-plane stress sigma = -p I + S is rotated to
its principal axes; each tensile principal value sigma'_k > 0 gets
R'_k = -eps sigma'_k / rho^2 (zero otherwise), and R = Q diag(R') Q^T is
rotated back. The pair sum adds  m_j (R_i + R_j) f_ij^n  grad_i W_ij  with
f_ij = W(r_ij) / W(dx): a short-range repulsion that appears only where the
material is in tension, which removes the tensile (clumping) instability.
:func:`tensile_part` gives diag(sigma'_k > 0) rotated back, over rho^2, so
R = -eps * tensile_part; the same part is what a solid drops across a
material interface (tension-free contact: the contact stress is built in
physics/fluid.py and used in physics/stress_force.py).

Stress update within a leap-frog step
-------------------------------------
S is kicked with its Jaumann rate like v, rho and e. After the final kick the
trial deviator is returned to the Johnson-Cook surface (exact radial return of
:func:`awj_jax.physics.strength.radial_return`, with adiabatic heating), the
Johnson-Cook damage is accumulated with the end-of-step triaxiality, and a
particle whose damage reaches 1 fails: its deviatoric stress is set to zero
and from then on it carries compression only (its pressure is clipped at zero
in the rate evaluation, physics/fluid.py), so it cannot pass through intact
material; it keeps mass and momentum and is still integrated (the source
paper, s2.4). With ``numerics.damage_band`` > 0 the deviatoric stress and the
tension fall smoothly over D in [1 - band, 1] instead
(:func:`awj_jax.physics.damage.softening`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.physics import damage as damage_lib
from awj_jax.physics import strength
from awj_jax.pytree import replace
from awj_jax.safe_math import safe_sqrt


def tensile_part(p, S, rho, solid):
    """Tensile principal part of the in-plane stress over rho^2, (N, 3) = (xx, yy, xy) [Pa m^6/kg^2].

    sigma = -p I + S has principal values s1,2 = mean +- rad (mean = (sxx + syy)/2,
    rad = sqrt(((sxx - syy)/2)^2 + sxy^2)) and projectors P1 = (sigma - s2 I) / (2 rad), P2 = I - P1; the
    tensile part is max(s1, 0) P1 + max(s2, 0) P2, divided by rho^2. At an isotropic stress (rad = 0,
    every particle's initial state) it is max(s, 0) I / rho^2; the projector is then taken as I/2 with a
    guarded division, so values and gradients are finite there (no angle is computed).
    p (N,) [Pa]; S (N, 4) [Pa]; rho (N,) [kg/m^3]; solid (N,) bool (zero rows elsewhere).
    """
    sxx = -p + S[:, 0]
    syy = -p + S[:, 1]
    sxy = S[:, 2]
    mean = 0.5 * (sxx + syy)
    half = 0.5 * (sxx - syy)
    rad = safe_sqrt(half * half + sxy * sxy)
    s1, s2 = mean + rad, mean - rad  # principal values
    split = rad > 0.0
    inv = jnp.where(split, 0.5 / jnp.where(split, rad, 1.0), 0.0)
    # P1 = (sigma - s2 I) / (s1 - s2): components (half + rad, -half + rad, sxy) / (2 rad); I/2 at rad = 0
    p1xx = jnp.where(split, (half + rad) * inv, 0.5)
    p1yy = jnp.where(split, (rad - half) * inv, 0.5)
    p1xy = sxy * inv
    inv_rho2 = 1.0 / (rho * rho)
    r1 = inv_rho2 * jnp.maximum(s1, 0.0)
    r2 = inv_rho2 * jnp.maximum(s2, 0.0)
    rxx = r1 * p1xx + r2 * (1.0 - p1xx)
    ryy = r1 * p1yy + r2 * (1.0 - p1yy)
    rxy = (r1 - r2) * p1xy
    return jnp.where(solid[:, None], jnp.stack([rxx, ryy, rxy], axis=-1), 0.0)


def stress_rate(kinds, materials, parts, L, eps_dot_zz):
    """Jaumann rate dS/dt (N, 4) [Pa/s] on moving solid particles, zero elsewhere (kinds: Model.kinds)."""
    G = materials.shear_modulus[parts.mat]
    rate = strength.jaumann_rate(parts.solid.S, L, G, eps_dot_zz)
    ok = parts.moving & kinds.is_solid(parts.mat) & ~parts.solid.failed
    return jnp.where(ok[:, None], rate, 0.0)


def _gather(tree, mat):
    return jax.tree_util.tree_map(lambda a: a[mat] if jnp.ndim(a) else a, tree)


def cap_to_yield(kinds, materials, parts):
    """Scale S back onto the start-of-step yield surface where it lies outside (predictor only).

    Used for the predicted state at which the rates are evaluated; the exact
    return happens at the end of the step (:func:`end_of_step`).
    """
    sol = parts.solid
    jc = _gather(materials.jc(kinds), parts.mat)
    sy = strength.flow_stress(sol.eps_p, sol.eps_dot_p, sol.T, jc)
    seq = strength.von_mises(sol.S)
    scale = jnp.where(seq > sy, sy / jnp.where(seq > sy, seq, 1.0), 1.0)
    return replace(parts, solid=replace(sol, S=sol.S * scale[:, None]))


def end_of_step(model, materials, parts, dt):
    """Plastic return, heating, damage and failure after the final kick. Returns Particles.

    parts.solid.S holds the elastic trial deviator of the step; parts.p the
    end-of-step pressure. Only moving solid particles that have not failed change.
    """
    sol = parts.solid
    mat = parts.mat
    live = parts.moving & model.kinds.is_solid(mat) & ~sol.failed
    S, eps_p, eps_dot_p, T, damage = sol.S, sol.eps_p, sol.eps_dot_p, sol.T, sol.damage
    if model.plasticity:
        jc = _gather(materials.jc(model.kinds), mat)
        S_new, eps_new, rate_new, T_new = _radial_return(model, S, eps_p, T, dt, jc, parts.rho, live)
        d_eps = eps_new - eps_p
        S, eps_p, eps_dot_p, T = S_new, eps_new, rate_new, T_new
        if model.failure:
            dmg = _gather(materials.damage(model.kinds), mat)
            triax = damage_lib.triaxiality(parts.p, S)
            eps_f = damage_lib.failure_strain(triax, eps_dot_p, T, dmg)
            damage = damage_lib.accumulate(damage, d_eps, eps_f)
    failed = sol.failed | (live & damage_lib.failed(damage)) if model.failure else sol.failed
    new = replace(
        sol,
        S=jnp.where(failed[:, None], 0.0, jnp.where(live[:, None], S, sol.S)),
        eps_p=jnp.where(live, eps_p, sol.eps_p),
        eps_dot_p=jnp.where(live, eps_dot_p, sol.eps_dot_p),
        T=jnp.where(live, T, sol.T),
        damage=jnp.where(live, damage, sol.damage),
        failed=failed,
    )
    return replace(parts, solid=new)


YIELD_MARGIN = 1e-3  # a row is a candidate of the compacted return when sigma_eq > (1 - margin) sigma_y(d = 0)


def _radial_return(model, S, eps_p, T, dt, jc, rho, live):
    """(S, eps_p, eps_dot_p, T) after :func:`strength.radial_return`, all (N, ...).

    With ``model.plastic_rows`` = (P_1 < P_2 < ...) the return runs over the rows that may yield only, gathered
    into the smallest buffer P_k that holds them: live rows with sigma_eq(S) > (1 - YIELD_MARGIN)
    sigma_y(eps_p, 0, T), a superset of the return's own plastic test f(0) > 0 (whose sigma_y differs from this
    one by the round-off of the end temperature solve). Every other row is elastic, and the return would give it
    S, eps_p, 0 and T unchanged, which is what it keeps. The plastic rows and the Newton iteration count are the
    same as over all rows. More candidates than the largest buffer (a Taylor bar at impact): the return over all
    rows. One branch of a ``lax.switch`` runs; each buffer compiles its own copy of the return. In a batch
    (``model.members_axis``) the count is the largest member's, so every member takes the same branch.
    """
    def full(_):
        return strength.radial_return(S, eps_p, T, dt, jc, rho=rho)[:4]

    tiers = model.plastic_rows
    if not tiers:
        return full(None)
    n = S.shape[0]
    sy0 = strength.flow_stress(eps_p, jnp.zeros_like(eps_p), T, jc)
    cand = live & (strength.von_mises(S) > (1.0 - YIELD_MARGIN) * sy0)

    def compact(rows):
        def run(_):
            idx = jnp.nonzero(cand, size=rows, fill_value=n)[0]  # (P,); fill rows repeat row n - 1, dropped below
            g = jnp.minimum(idx, n - 1)
            jc_rows = jax.tree_util.tree_map(lambda a: a[g] if jnp.ndim(a) else a, jc)
            S1, e1, r1, T1, _ = strength.radial_return(S[g], eps_p[g], T[g], dt, jc_rows, rho=rho[g])
            put = lambda a, b: a.at[idx].set(b, mode="drop")  # noqa: E731
            return put(S, S1), put(eps_p, e1), put(jnp.zeros_like(eps_p), r1), put(T, T1)
        return run

    count = jnp.sum(cand)
    if model.members_axis is not None:
        count = jax.lax.pmax(count, model.members_axis)  # unbatched under vmap: the switch stays a switch
    branch = sum((count > rows).astype(jnp.int32) for rows in tiers)  # 0: the smallest buffer holds them
    return jax.lax.switch(branch, [compact(rows) for rows in tiers] + [full], None)
