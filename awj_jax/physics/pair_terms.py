"""The SPH pair terms of fluids and solids: the row sums of one block of rows (source paper eqs. 14-15, 31-32).

For particle i with neighbours j (x_ij = x_i - x_j, v_ij = v_i - v_j,
grad_i W_ij = F_ij x_ij) and the stress sigma = -p I + S (S = 0 in fluids):

  continuity   d rho_i/dt = sum_j m_j w_ij v_ij . grad_i W_ij  (+ density diffusion)
  momentum     d v_i/dt   = sum_j m_j (A_i q_ij + A_j / q_ij - Pi_ij I + (R_i + R_j) f_ij^n) . grad_i W_ij
                            + Morris viscosity
  energy       d e_i/dt   = -1/2 sum_j m_j v_ij . (A_i q_ij + A_j / q_ij - Pi_ij I + (R_i + R_j) f_ij^n) grad_i W_ij
                            - 1/2 (viscous dissipation)

with A_i = sigma_i / (eta_i rho_i), eta_i = rho_i (plane strain) or r_i rho_i (axisymmetric). Each term is a
function of its own, with its equation in its module's docstring, registered in :data:`TERMS`:

  pressure and artificial viscosity (Pi_ij)   physics/stress_force.py, physics/artificial_viscosity.py
  solid stress, artificial stress (R), corrected gradient, one-sided anvil   physics/stress_force.py
  Morris viscosity                            physics/viscosity.py
  continuity, density diffusion               physics/continuity.py

and, for the solids' stress rate, the velocity gradient and its correction moments below. Every term reads
the block's shared pair quantities (:class:`~awj_jax.physics.pair_state.PairState`: the mask, m_j, the
velocity differences, the interface weights) and returns its share of the sums
(:class:`~awj_jax.physics.pair_state.RowRates`); :func:`pair_terms` adds those the model selects, in the
order of :data:`TERMS`.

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

Every pair term is antisymmetric in (i, j), so momentum is conserved to
round-off, and the energy terms are the exact work of the pair forces, so
kinetic + internal energy is conserved up to the time-integration error.
Elastic strain energy and plastic work both sit in e.

Wall partners (Adami et al. 2012) enter with their extrapolated pressure and
density, zero velocity, and the no-slip velocity in the viscous term. The
partners may be mirror images (physics/mirrors.py): refl = (sx, sy) gives
their velocity and shear stress the mirrored signs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax.numpy as jnp

from awj_jax.physics import continuity, gradients, stress_force, viscosity
from awj_jax.physics.pair_inputs import PairInputs, PairSums
from awj_jax.physics.pair_state import PairState, pair_state


@dataclasses.dataclass(frozen=True)
class Term:
    """A pair term: its name, whether a model compiles it (a static test of the Model's flags), and its
    rates(model, inp, pairs, refl, st) -> :class:`~awj_jax.physics.pair_state.RowRates` of one block."""

    name: str
    selected: Callable
    rates: Callable


# The pair terms in the order their sums add up (that order is part of the rates' round-off).
TERMS = (
    Term("pressure and artificial viscosity", lambda model: True, stress_force.pressure_force),
    Term("solid stress", lambda model: model.solids, stress_force.solid_stress),
    Term("Morris viscosity", lambda model: model.viscosity, viscosity.morris_viscosity),
    Term("continuity", lambda model: not model.summation_density, continuity.continuity),
    Term("density diffusion", lambda model: model.density_diffusion and not model.summation_density,
         continuity.density_diffusion),
)


def strain_rate_areas(model, st: PairState):
    """V_j = m_j / eta_j (B, K) of the solid's velocity gradient: the partners of the row's own material only
    (a fluid, or another body, moving along or away from a body's surface does not strain it)."""
    vol = st.mj / st.etaj
    if model.interfaces:
        vol = jnp.where(st.same, vol, 0.0)
    return vol


def velocity_gradient(model, inp, pairs, refl, st: PairState):
    """(lxx, lxy, lyx, lyy), each (B,): L_i = sum_j V_j (v_j - v_i) (x) grad_i W_ij, uncorrected, with the
    areas of :func:`strain_rate_areas`. With ``model.viscosity`` a wall partner enters with the no-slip velocity
    of the viscous term (physics/viscosity.py), as it always has in this pass."""
    if model.viscosity:
        du, dw = viscosity.no_slip_differences(model, inp, pairs, refl, st)
    else:
        du, dw = st.du, st.dw
    return gradients.gradient_sums(strain_rate_areas(model, st), du, dw, pairs)


def correction_moments(model, pairs, st: PairState):
    """(mxx, mxy, myx, myy), each (B,): M_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij with the velocity gradient's
    areas (:func:`~awj_jax.physics.gradients.moment_sums`); L M^-1 is exact for a linear velocity."""
    return gradients.moment_sums(strain_rate_areas(model, st), pairs)


def pair_terms(model, inp: PairInputs, pairs, refl) -> PairSums:
    """Row sums of one block (:class:`~awj_jax.physics.pair_inputs.PairSums`), each (B,): the :data:`TERMS`
    the model selects, added in that order, and (solids) the velocity gradient and its moments.

    refl = (sx, sy): +-1 per axis; partners are mirror images where negative.
    """
    st = pair_state(model, inp, pairs, refl)
    total = {}
    for term in TERMS:
        if not term.selected(model):
            continue
        out = term.rates(model, inp, pairs, refl, st)
        for field in dataclasses.fields(out):
            name, value = field.name, getattr(out, field.name)
            if value is not None:
                total[name] = value if name not in total else total[name] + value
    drho = total.get("drho")
    if drho is None:  # summation density: the density is not integrated
        drho = jnp.zeros_like(pairs.i, dtype=pairs.f.dtype)
    grad = moment = None
    if model.solids:
        grad = velocity_gradient(model, inp, pairs, refl, st)
        if model.gradient_correction and not model.solid_force_correction:  # (corrected: M^-1 from the pre-pass)
            moment = correction_moments(model, pairs, st)
    return PairSums(dvx=total["dvx"], dvy=total["dvy"], drho=drho, de=total["de"], grad=grad, moment=moment)
