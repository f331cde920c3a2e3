"""Typed inputs and outputs of the SPH pair passes (physics/fluid.py).

:class:`PairInputs` is what a pair pass reads per particle, gathered once per step: arrays of shape (N,)
(or (N, 3) for stress coefficients) and traced constants of shape (). A field is ``None`` exactly when
the :class:`~awj_jax.model.Model` switch that compiles its term is off; no pass asks whether a field is
present, each asks the model. :class:`ContactInputs` is the contact pass's part, :class:`PairSums` the row
sums a block of rows returns, with a name per sum.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.pytree import pytree_dataclass

Array = jax.Array


@pytree_dataclass
class ContactInputs:
    """What the contact pass (physics/contact.py) reads; compiled with ``Model.contact``.

    group      (N,) int32 contact group: body id of a rigid node, TARGET, WALL or NO_CONTACT
    vol0       (N,) reference area m / rho0 [m^2]
    rigid      (N,) bool rigid-node particles
    stiffness  () contact stiffness K [Pa]
    exponent   () contact exponent n
    """

    group: Array
    vol0: Array
    rigid: Array
    stiffness: Array
    exponent: Array


@pytree_dataclass
class PairInputs:
    """Per-particle arrays (N,) and traced constants () of the fluid/solid pair terms.

    Always present:
      mass [kg/m], rho [kg/m^3], c [m/s], mat (int), moving (bool);
      vx, vy   velocity entering the viscous term [m/s] (a wall's no-slip velocity);
      ux, uy   velocity of the particle itself [m/s];
      eta      rho (plane strain) or r rho (axisymmetric);
      Ap       p / (eta rho), the pressure part of A_i = sigma_i / (eta_i rho_i).
    Present with the Model switch in brackets (else None):
      inv_r    1 / r [1/m] (axisymmetric)
      S        (N, 4) deviatoric stress carried, damage weight applied [Pa] (solids)
      As       (N, 3) in-plane S_xx, S_yy, S_xy over (eta rho) (solids)
      As_c     (N, 3) As less the tensile principal part, for pairs across an interface and, with
               domain.anvil_y, across the anvil plane (solids with interfaces or anvil_y)
      solid    (N,) bool, material has a deviatoric stress (solids and interfaces)
      Bc       (N, 4) corrected-gradient matrix B_i = M_i^-T as (B_xx, B_xy, B_yx, B_yy): the solid force
               between particles of one material uses B_i grad_i W_ij (solid_force_correction)
      R        (N, 3) Monaghan's artificial stress over the density terms; as_exponent () (artificial_stress)
      mu       (N,) dynamic viscosity [Pa s] (viscosity)
      av_alpha, av_beta  () Monaghan's coefficients (artificial_viscosity)
      balsara  (N,) Balsara factor in [0, 1) (av_balsara with artificial_viscosity)
      vgrad    (N, 4) corrected in-plane velocity gradient (G_xx, G_xy, G_yx, G_yy) [1/s] of the
               reconstructed viscosity (av_reconstruction with artificial_viscosity)
      delta    () density-diffusion coefficient (density_diffusion)
      rho_grad (N, 2) renormalised density gradient [kg/m^4] of Antuono's density diffusion
               (density_diffusion with density_diffusion_renormalised)
      rho_noise (N,) residual of the density about its linear-exact smoothing [kg/m^3] of the noise-only
               density diffusion (density_diffusion with density_diffusion_noise)
      rigid, fluid, rows  (N,) bool: rigid nodes, fluid partners of nodes, rows the pass evaluates (rigid)
    """

    mass: Array
    rho: Array
    c: Array
    vx: Array
    vy: Array
    ux: Array
    uy: Array
    mat: Array
    moving: Array
    eta: Array
    Ap: Array
    inv_r: Array | None = None
    S: Array | None = None
    As: Array | None = None
    As_c: Array | None = None
    solid: Array | None = None
    Bc: Array | None = None
    R: Array | None = None
    as_exponent: Array | None = None
    mu: Array | None = None
    av_alpha: Array | None = None
    av_beta: Array | None = None
    balsara: Array | None = None
    vgrad: Array | None = None
    delta: Array | None = None
    rho_grad: Array | None = None
    rho_noise: Array | None = None
    rigid: Array | None = None
    fluid: Array | None = None
    rows: Array | None = None


@pytree_dataclass
class PairSums:
    """Row sums of the pair terms over a block of B rows (leading dimension N once assembled).

    dvx, dvy  (B,) momentum rate [m/s^2]
    drho      (B,) density rate [kg/m^3/s] (zeros with summation density)
    de        (B,) specific internal energy rate [W/kg]
    grad      (lxx, lxy, lyx, lyy), each (B,): the velocity gradient L_ab = dv_a/dx_b before correction
              [1/s] (solids; else None)
    moment    (mxx, mxy, myx, myy), each (B,): the gradient-correction moments sum_j V_j x_ij,a grad_b W
              (solids with gradient_correction; else None)
    """

    dvx: Array
    dvy: Array
    drho: Array
    de: Array
    grad: tuple | None = None
    moment: tuple | None = None


def add(a, b):
    """Sum of two pytrees of the same structure (row sums of two passes)."""
    return jax.tree_util.tree_map(lambda u, v: u + v, a, b)


def zeros_like(a):
    """A pytree of zeros shaped like ``a``."""
    return jax.tree_util.tree_map(jnp.zeros_like, a)
