"""Forces of the total-Lagrangian SPH solid: stress, hourglass control, artificial viscosity, gravity.

Notation as in awj_jax.total_lagrangian.reference_configuration (g_ij the gradient weights,
g_rev_ij = V0_j g_ji / V0_i) and awj_jax.total_lagrangian.constitutive (F, S, P = F S). Shapes: N
particles, K neighbour slots.

Momentum
--------
    dv_i/dt = (P_i sum_j g_ij - sum_j P_j g_rev_ij) / rho0_i,

which is exactly -1/m_i d/du_i of the discrete strain energy W_el = sum_i V0_i psi(F_i). With the
order-1 weights it is the familiar   dv_i/dt = 1/rho0_i sum_j V0_j (P_i B_i + P_j B_j) dW_ij.
The stress forces are conservative and pairwise antisymmetric (the pair (i, j) puts
V0_i P_i g_ij - V0_j P_j g_ji on i and the opposite on j), so linear momentum is conserved to round-off.

Hourglass control (Ganzenmueller 2015, CMAME 286, "An hourglass control algorithm for Lagrangian SPH")
-----------------------------------------------------------------------------------------------------
F_i sees only the linear part of the displacement around i; modes that leave F unchanged (zero-energy,
"hourglass" modes) are not resisted. With the current separation x_ij = x_j - x_i, r_ij = |x_ij|, the
error of the separation F predicts, projected on the pair line, from both ends of the pair,

    delta_ij = ((F_i + F_j) X_ij - 2 x_ij) . x_ij / r_ij,

is penalised by a central pair force on i (the opposite on j)

    f_ij = -alpha / 2  V0_i V0_j W_ij E_Y / |X_ij|^2  delta_ij  x_ij / r_ij,

E_Y Young's modulus (the pair mean), W_ij the reference kernel value. alpha = ``hourglass``; the default
DEFAULT_HOURGLASS = 0 leaves it out (measured on the oscillating plate: not needed for stability, energy
conserved to 1e-5 without it; alpha = 1 shortens the period by 0.2 - 2 % and takes 0.2 - 3 % of the
energy, validation/oscillating_plate.py). It conserves linear and angular momentum; it acts as a
stiffness, but it is not the gradient of a potential, so it is not in the elastic energy and its work
shows as a change of kinetic + elastic energy (for a random velocity field, which excites hourglass modes,
-18 % over 400 steps at alpha = 1: tests/test_total_lagrangian.py). For a smooth deformation delta is
O(dx^2 |grad F|), so the term vanishes with resolution.

Artificial viscosity (optional, default off)
--------------------------------------------
A Monaghan (1992) pair viscosity acting along the current pair line, with the reference kernel factor:
for v_ij . x_ij < 0 (v_ij = v_i - v_j, x_ij = x_i - x_j here)

    dv_i/dt += -sum_j m_j Pi_ij F(r0_ij) x_ij,   Pi_ij = -a c_L h (v_ij . x_ij) / (r_ij^2 + 0.01 h^2) / rho0,

a = ``viscosity``. It dissipates energy and conserves linear and angular momentum.

Gravity (scene numerics.gravity) is a body acceleration; clamped particles get none of these.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.config import TL_HOURGLASS, TL_VISCOSITY
from awj_jax.pytree import pytree_dataclass, static_field
from awj_jax.total_lagrangian.constitutive import components, deformation_components, product, svk_components
from awj_jax.total_lagrangian.reference_configuration import Reference

DEFAULT_HOURGLASS = TL_HOURGLASS  # alpha of the hourglass control: the scene's numerics.tl_hourglass default (0, off)
DEFAULT_VISCOSITY = TL_VISCOSITY  # artificial viscosity coefficient: numerics.tl_viscosity's default (0, off)


@pytree_dataclass
class Params:
    """Coefficients of the stabilising terms (traced: changing them does not recompile).

    hourglass  ()  alpha of Ganzenmueller's hourglass control
    viscosity  ()  coefficient a of the artificial pair viscosity
    gravity    (2,) body acceleration [m/s^2]
    use_hourglass, use_viscosity: static switches (compiled in or not); :func:`make_params` sets them
    from the coefficients (> 0)
    """

    hourglass: jax.Array
    viscosity: jax.Array
    gravity: jax.Array
    use_hourglass: bool = static_field()
    use_viscosity: bool = static_field()


def make_params(hourglass: float = DEFAULT_HOURGLASS, viscosity: float = DEFAULT_VISCOSITY, gravity=(0.0, 0.0),
                dtype=jnp.float32) -> Params:
    """:class:`Params` with the terms whose coefficient is > 0 compiled in."""
    if hourglass < 0.0 or viscosity < 0.0:
        raise ValueError(f"hourglass = {hourglass} and viscosity = {viscosity} must be >= 0")
    return Params(hourglass=jnp.asarray(hourglass, dtype), viscosity=jnp.asarray(viscosity, dtype),
                  gravity=jnp.asarray(gravity, dtype), use_hourglass=hourglass > 0.0, use_viscosity=viscosity > 0.0)


def _stress_acc(ref: Reference, P):
    """dv_i/dt = (P_i sum_j g_ij - sum_j P_j g_rev_ij) / rho0_i from P in components; (N, 2).

    This is -1/m_i dW_el/du_i for F_i = I + sum_j (u_j - u_i) (x) g_ij; with the linear weights
    g_ij = V0_j B_i dW_ij it is 1/rho0_i sum_j V0_j (P_i B_i + P_j B_j) dW_ij.
    """
    Pn = jnp.stack(P, axis=1)[ref.nbr]  # (N, K, 4): P_j
    wx, wy = ref.g_rev[..., 0], ref.g_rev[..., 1]
    sx, sy = ref.g_sum[:, 0], ref.g_sum[:, 1]
    ax = P[0] * sx + P[1] * sy - jnp.sum(Pn[..., 0] * wx + Pn[..., 1] * wy, axis=1)
    ay = P[2] * sx + P[3] * sy - jnp.sum(Pn[..., 2] * wx + Pn[..., 3] * wy, axis=1)
    return jnp.stack([ax, ay], axis=1) / ref.rho0[:, None]


def _hourglass_acc(ref: Reference, F, du, alpha):
    """Ganzenmueller's hourglass force over mass from F in components and u_j - u_i; (N, 2)."""
    Fn = jnp.stack(F, axis=1)[ref.nbr]  # (N, K, 4)
    X_ij = ref.X[ref.nbr] - ref.X[:, None, :]
    Xx, Xy = X_ij[..., 0], X_ij[..., 1]
    xx, xy = Xx + du[..., 0], Xy + du[..., 1]
    ex = (F[0][:, None] + Fn[..., 0]) * Xx + (F[1][:, None] + Fn[..., 1]) * Xy - 2.0 * xx
    ey = (F[2][:, None] + Fn[..., 2]) * Xx + (F[3][:, None] + Fn[..., 3]) * Xy - 2.0 * xy
    r2 = jnp.where(ref.mask, xx * xx + xy * xy, 1.0)
    young = 0.5 * (ref.young[:, None] + ref.young[ref.nbr])
    # f_ij = -alpha/2 V0_i V0_j W E_Y / |X_ij|^2 * delta_ij * x_ij / r_ij,  delta_ij = e . x_ij / r_ij
    c = -0.5 * alpha * ref.V0[:, None] * ref.Vn * ref.W * young / (ref.r0 * ref.r0) * (ex * xx + ey * xy) / r2
    f = jnp.stack([jnp.sum(c * xx, axis=1), jnp.sum(c * xy, axis=1)], axis=1)
    return f / ref.mass[:, None]


def stress_acceleration(ref: Reference, P: jax.Array) -> jax.Array:
    """Stress acceleration (N, 2) [m/s^2] from P (N, 2, 2) [Pa]: with order-1 weights
    dv_i/dt = 1/rho0_i sum_j V0_j (P_i B_i + P_j B_j) dW_ij (see :func:`_stress_acc` for the general form)."""
    return _stress_acc(ref, components(P))


def hourglass_acceleration(ref: Reference, F: jax.Array, u: jax.Array, alpha) -> jax.Array:
    """Ganzenmueller's hourglass force over mass (module docstring), shape (N, 2) [m/s^2].

    F (N, 2, 2) deformation gradients; u (N, 2) displacements; alpha () coefficient.
    """
    return _hourglass_acc(ref, components(F), u[ref.nbr] - u[:, None, :], alpha)


def viscous_acceleration(ref: Reference, u: jax.Array, v: jax.Array, coeff) -> jax.Array:
    """Artificial pair viscosity along the current pair line (module docstring), shape (N, 2) [m/s^2]."""
    x_ij = (u[:, None, :] - u[ref.nbr]) + (ref.X[:, None, :] - ref.X[ref.nbr])  # x_i - x_j
    v_ij = v[:, None, :] - v[ref.nbr]
    vx = jnp.sum(v_ij * x_ij, axis=-1)
    r2 = jnp.sum(x_ij * x_ij, axis=-1)
    h = ref.h
    c = 0.5 * (ref.c_long[:, None] + ref.c_long[ref.nbr])
    rho = 0.5 * (ref.rho0[:, None] + ref.rho0[ref.nbr])
    pi = jnp.where(ref.mask & (vx < 0.0), -coeff * c * h * vx / (r2 + 0.01 * h * h) / rho, 0.0)
    m_j = ref.mass[ref.nbr]
    return -jnp.sum((m_j * pi * ref.Fr)[..., None] * x_ij, axis=1)


def forces(ref: Reference, params: Params, u: jax.Array, v: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(acceleration (N, 2) [m/s^2], elastic energy sum_i V0_i psi_i () [J/m]) at (u, v).

    Stress + hourglass (if params.use_hourglass) + viscosity (if params.use_viscosity) + gravity; zero on
    clamped particles.
    """
    du, F = deformation_components(ref, u)
    _, S, psi = svk_components(F, ref.lam, ref.mu)
    a = _stress_acc(ref, product(F, S))
    if params.use_hourglass:
        a = a + _hourglass_acc(ref, F, du, params.hourglass)
    if params.use_viscosity:
        a = a + viscous_acceleration(ref, u, v, params.viscosity)
    a = a + params.gravity
    a = jnp.where(ref.clamped[:, None], 0.0, a)
    return a, jnp.sum(ref.V0 * psi)
