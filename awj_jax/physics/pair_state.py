"""What every pair term of a block reads: the pairs that enter, the partner masses, densities and velocity
differences, the interface weights, and the record a term returns.

For row i and partner j of a block (x_ij = x_i - x_j, grad_i W_ij = F_ij x_ij, a partner that is a mirror
image takes the reflection signs refl = (sx, sy) on its velocity, physics/mirrors.py):

  u_ij, w_ij = v_i - v_j                                         (B, K) each
  v_ij . x_ij                                                    (B, K)
  (gx, gy)_ij = grad_i W_ij                                      (B, K) each
  eta = rho (plane strain) or r rho (axisymmetric)
  q_ij = 1 within a material, eta_i / eta_j across an interface
  A_i ci + A_j cj with ci = q_ij, cj = 1 / q_ij: the weights of the i and j parts of a stress coefficient

so that a uniform stress is force-free across a density jump (physics/pair_terms.py). :func:`pair_state`
computes these once per block; each term (physics/stress_force.py, artificial_viscosity.py, continuity.py,
viscosity.py) reads them and returns its share of the row sums as a :class:`RowRates`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.physics import gradients
from awj_jax.pytree import pytree_dataclass

Array = jax.Array


@pytree_dataclass
class PairState:
    """The pair quantities of one block of B rows with K partners that the pair terms share.

    mask        (B, K) bool  the pairs that enter (:func:`pair_mask`)
    mj          (B, K)  partner mass m_j [kg/m], zero on the pairs that do not enter
    rhoi, rhoj  (B, 1), (B, K)  densities [kg/m^3]
    etai, etaj  (B, 1), (B, K)  rho, or r rho in r-z
    du, dw      (B, K)  v_i - v_j, the partner's velocity mirrored [m/s]
    vx          (B, K)  v_ij . x_ij [m^2/s]
    gx, gy      (B, K)  grad_i W_ij [1/m^3]
    same        (B, K) bool  partners of the row's material (interfaces), else None
    ci, cj      (B, K) or 1.0  the weights of the i and j parts of a stress coefficient
    corr        (B, K) bool  the solid pairs of one material that take the corrected gradient
                (solid_force_correction), else None
    half        (B, K) or 0.5  the row's share of a pair's work (1 where the partner is a rigid node)
    """

    mask: Array
    mj: Array
    rhoi: Array
    rhoj: Array
    etai: Array
    etaj: Array
    du: Array
    dw: Array
    vx: Array
    gx: Array
    gy: Array
    same: Array | None = None
    ci: Array | float = 1.0
    cj: Array | float = 1.0
    corr: Array | None = None
    half: Array | float = 0.5


@pytree_dataclass
class RowRates:
    """One term's share of the row sums of a block, each (B,), None where the term adds nothing.

    dvx, dvy  momentum rate [m/s^2];  drho  density rate [kg/m^3/s];  de  specific energy rate [W/kg]
    """

    dvx: Array | None = None
    dvy: Array | None = None
    drho: Array | None = None
    de: Array | None = None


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


def velocity_differences(inp, pairs, refl):
    """(u_ij, w_ij) = v_i - v_j, each (B, K), with a mirror image's velocity reflected (refl = (sx, sy))."""
    sx, sy = refl
    g, own = pairs.gather, pairs.own
    return own(inp.ux)[:, None] - sx * g(inp.ux), own(inp.uy)[:, None] - sy * g(inp.uy)


def velocity_gradient_sums(model, inp, pairs, refl):
    """(lxx, lxy, lyx, lyy), each (B,): L_ab = sum_j V_j (v_j - v_i)_a grad_i W_ij,b of one block, uncorrected,
    with the areas V_j = m_j / eta_j, the partners of the row's own material only (a body's strain rate comes
    from its own material) and the mirrored partners' velocities (refl = (sx, sy)). The pre-passes of the
    Balsara factor (physics/balsara.py: div v, curl v) and of the reconstructed viscosity
    (physics/av_reconstruction.py: G) share it; returns also the areas (B, K)."""
    vol = own_material_areas(model, inp, pairs)
    du, dw = velocity_differences(inp, pairs, refl)
    return gradients.gradient_sums(vol, du, dw, pairs), vol


def pair_state(model, inp, pairs, refl) -> PairState:
    """The :class:`PairState` of one block (inp: :class:`~awj_jax.physics.pair_inputs.PairInputs`; pairs: a
    block's Pairs, mirror images where refl = (sx, sy) is negative)."""
    g, own = pairs.gather, pairs.own
    mask = pair_mask(model, inp, pairs)
    mj = jnp.where(mask, g(inp.mass), 0.0)  # masked once: every pair term carries m_j
    rhoi, rhoj = own(inp.rho)[:, None], g(inp.rho)
    etai, etaj = (own(inp.eta)[:, None], g(inp.eta)) if model.axisymmetric else (rhoi, rhoj)
    du, dw = velocity_differences(inp, pairs, refl)
    vx = du * pairs.dx + dw * pairs.dy  # v_ij . x_ij
    gx, gy = pairs.f * pairs.dx, pairs.f * pairs.dy
    same = corr = None
    ci = cj = 1.0
    if model.interfaces:
        same = own(inp.mat)[:, None] == g(inp.mat)
        q = jnp.where(same, 1.0, etai / etaj)
        ci, cj = q, 1.0 / q
    if model.solids and model.solid_force_correction:
        corr = mask & (same & own(inp.solid)[:, None] if model.interfaces else True)
    # Each partner takes half the work of a pair force as internal energy; a rigid node has none, so a
    # fluid particle takes all the work of its pairs with nodes (the energy stays closed).
    half = jnp.where(g(inp.rigid), 1.0, 0.5) if model.rigid else 0.5
    return PairState(mask=mask, mj=mj, rhoi=rhoi, rhoj=rhoj, etai=etai, etaj=etaj, du=du, dw=dw, vx=vx,
                     gx=gx, gy=gy, same=same, ci=ci, cj=cj, corr=corr, half=half)
