"""Kinematics and stress of the total-Lagrangian SPH solid: from the displacement u to F, E, S, P and sigma.

2D plane strain (F_zz = 1, E_zz = 0); g_ij are the fixed gradient weights of the reference
(awj_jax.total_lagrangian.reference_configuration).

* Deformation gradient            F_i = I + sum_j (u_j - u_i) (x) g_ij, with the order-1 weights
                                  F_i = I + sum_j V0_j (u_j - u_i) (x) B_i dW_ij
* Green-Lagrange strain           E_i = (F_i^T F_i - I) / 2
* St Venant-Kirchhoff, plane strain (E_zz = 0), second Piola-Kirchhoff stress and energy density
                                  S_i = lambda tr(E_i) I + 2 mu E_i,
                                  psi_i = lambda / 2 tr(E_i)^2 + mu E_i : E_i,
  lambda = K - 2G/3, mu = G, K = rho0 c0^2 (the scene's linear EOS) and G the shear modulus, so that
  E = 9KG / (3K + G), nu = (3K - 2G) / (2 (3K + G)) as validation/oscillating_plate.elastic_constants.
  S depends on F only through C = F^T F: a rigid rotation (F = R) gives E = 0 and no stress.
* First Piola-Kirchhoff stress    P_i = F_i S_i
* Cauchy stress                   sigma_i = F_i S_i F_i^T / J_i, J_i = det F_i, sigma_zz = lambda tr(E_i) / J_i

Public functions take and return 2x2 tensors as (N, 2, 2) arrays. The per-step path (the forces) works on
a tensor as the tuple of its components (t_xx, t_xy, t_yx, t_yy), each (N,) (:func:`components`,
:func:`product`, :func:`deformation_components`, :func:`svk_components`): written out this way, XLA fuses
the whole pair pass on CPU (einsum over (N, K, 2, 2) becomes slow batched dots there).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.physics import strength
from awj_jax.total_lagrangian.reference_configuration import Reference


def _stack(t) -> jax.Array:
    """(t_xx, t_xy, t_yx, t_yy) -> (N, 2, 2)."""
    return jnp.stack([jnp.stack([t[0], t[1]], -1), jnp.stack([t[2], t[3]], -1)], -2)


def components(T: jax.Array):
    """(N, 2, 2) -> (t_xx, t_xy, t_yx, t_yy)."""
    return T[..., 0, 0], T[..., 0, 1], T[..., 1, 0], T[..., 1, 1]


def product(a, b):
    """Product of 2x2 tensors in components."""
    return (a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3],
            a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3])


def deformation_components(ref: Reference, u: jax.Array):
    """(u_j - u_i (N, K, 2), F in components): F_ab = delta_ab + sum_j (u_j - u_i)_a g_ij,b."""
    du = u[ref.nbr] - u[:, None, :]
    gx, gy = ref.g[..., 0], ref.g[..., 1]
    dx, dy = du[..., 0], du[..., 1]
    F = (1.0 + jnp.sum(dx * gx, axis=1), jnp.sum(dx * gy, axis=1),
         jnp.sum(dy * gx, axis=1), 1.0 + jnp.sum(dy * gy, axis=1))
    return du, F


def svk_components(F, lam, mu):
    """(E, S, psi) of St Venant-Kirchhoff from F in components (E, S symmetric: (xx, xy, xy, yy))."""
    exx = 0.5 * (F[0] * F[0] + F[2] * F[2] - 1.0)
    eyy = 0.5 * (F[1] * F[1] + F[3] * F[3] - 1.0)
    exy = 0.5 * (F[0] * F[1] + F[2] * F[3])
    tr = exx + eyy
    S = (lam * tr + 2.0 * mu * exx, 2.0 * mu * exy, 2.0 * mu * exy, lam * tr + 2.0 * mu * eyy)
    psi = 0.5 * lam * tr * tr + mu * (exx * exx + eyy * eyy + 2.0 * exy * exy)
    return (exx, exy, exy, eyy), S, psi


def deformation_gradient(ref: Reference, u: jax.Array) -> jax.Array:
    """F_i = I + sum_j (u_j - u_i) (x) g_ij (order 1: g_ij = V0_j B_i dW_ij), shape (N, 2, 2); u (N, 2) [m]."""
    return _stack(deformation_components(ref, u)[1])


def green_lagrange(F: jax.Array) -> jax.Array:
    """E = (F^T F - I) / 2, shape (..., 2, 2) (in-plane; E_zz = 0 in plane strain)."""
    return 0.5 * (jnp.swapaxes(F, -1, -2) @ F - jnp.eye(2, dtype=F.dtype))


def svk_stress(E: jax.Array, lam: jax.Array, mu: jax.Array) -> jax.Array:
    """St Venant-Kirchhoff second Piola-Kirchhoff stress S = lambda tr(E) I + 2 mu E (in-plane, plane strain).

    E (N, 2, 2); lam, mu (N,) [Pa]. Returns (N, 2, 2) [Pa]. (S_zz = lambda tr E, see :func:`cauchy_stress`.)
    """
    tr = E[..., 0, 0] + E[..., 1, 1]
    return (lam * tr)[..., None, None] * jnp.eye(2, dtype=E.dtype) + 2.0 * mu[..., None, None] * E


def strain_energy_density(E: jax.Array, lam: jax.Array, mu: jax.Array) -> jax.Array:
    """psi = lambda / 2 tr(E)^2 + mu E : E per reference volume [J/m^3], shape (N,)."""
    tr = E[..., 0, 0] + E[..., 1, 1]
    return 0.5 * lam * tr * tr + mu * jnp.sum(E * E, axis=(-2, -1))


def first_piola(F: jax.Array, S: jax.Array) -> jax.Array:
    """P = F S, shape (N, 2, 2) [Pa]."""
    return F @ S


def cauchy_stress(ref: Reference, u: jax.Array) -> jax.Array:
    """Cauchy stress sigma = F S F^T / J, (N, 4) = (xx, yy, xy, zz) [Pa]; sigma_zz = lambda tr(E) / J."""
    F = deformation_gradient(ref, u)
    E = green_lagrange(F)
    S = svk_stress(E, ref.lam, ref.mu)
    J = jnp.linalg.det(F)
    sig = F @ S @ jnp.swapaxes(F, -1, -2) / J[:, None, None]
    szz = ref.lam * (E[:, 0, 0] + E[:, 1, 1]) / J
    return jnp.stack([sig[:, 0, 0], sig[:, 1, 1], sig[:, 0, 1], szz], axis=1)


def von_mises(sigma: jax.Array) -> jax.Array:
    """Von Mises stress of (N, 4) = (xx, yy, xy, zz) stresses [Pa], shape (N,): that of their deviator
    (awj_jax.physics.strength.von_mises, the updated-Lagrangian solid's, which takes the deviator in the same
    layout; the Cauchy stress here has its mean, which is removed first)."""
    mean = (sigma[:, 0] + sigma[:, 1] + sigma[:, 3]) / 3.0
    return strength.von_mises(sigma - mean[:, None] * jnp.array([1.0, 1.0, 0.0, 1.0], sigma.dtype))


def jacobian(ref: Reference, u: jax.Array) -> jax.Array:
    """J = det F (N,): current over reference volume (rho = rho0 / J)."""
    F = deformation_components(ref, u)[1]
    return F[0] * F[3] - F[1] * F[2]


def hourglass_error(ref: Reference, u: jax.Array) -> jax.Array:
    """Mean over i's neighbours of |F_i X_ij - x_ij| / |X_ij| (N,) [-]: how far the particles are from the
    linear map F predicts (0 for an affine motion; grows with hourglass modes)."""
    du, F = deformation_components(ref, u)
    X_ij = ref.X[ref.nbr] - ref.X[:, None, :]
    ex = F[0][:, None] * X_ij[..., 0] + F[1][:, None] * X_ij[..., 1] - X_ij[..., 0] - du[..., 0]
    ey = F[2][:, None] * X_ij[..., 0] + F[3][:, None] * X_ij[..., 1] - X_ij[..., 1] - du[..., 1]
    err = jnp.where(ref.mask, jnp.sqrt(ex * ex + ey * ey) / ref.r0, 0.0)
    return jnp.sum(err, axis=1) / jnp.maximum(jnp.sum(ref.mask, axis=1), 1)
