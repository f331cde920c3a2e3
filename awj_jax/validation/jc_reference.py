"""Reference of the jc-patch cases: the J2 / Johnson-Cook stress path of a homogeneous motion as a stiff ODE.

Independent of :mod:`awj_jax.physics` (numpy + scipy's stiff ODE solver), so that it checks the SPH code
path rather than repeating it. The same material model for the homogeneous deformation, written as an
ODE in 3x3 tensors with D = sym(L), W = skew(L) (L embedded in 3D, plane strain):

  dS/dt     = 2G (D - tr(D)/3 I) - 2G eps_dot_p (3/2) S / sigma_eq + W S - S W      (Jaumann)
  deps_p/dt = eps_dot_p
  dT/dt     = beta sigma_eq eps_dot_p / (rho cp)                                     (adiabatic)
  drho/dt   = -rho tr(D)

where eps_dot_p follows from the Johnson-Cook flow rule sigma_eq = sigma_y(eps_p, eps_dot_p, T) solved
for the rate (the JC rate term inverted, i.e. an overstress law):

  sigma_st  = (A + B eps_p^n)(1 - T*^m)
  eps_dot_p = eps_dot0 exp((sigma_eq / sigma_st - 1) / C)   if sigma_eq > sigma_st, else 0.

(At sigma_eq = sigma_st the JC rate is anywhere in [0, eps_dot0]; the jump of eps_dot0 = 4e-4 /s is
negligible next to the driven rates.) It is integrated with Radau IIA (rtol 1e-10). In the plastic
range it approaches the closed-form JC curve sigma_y(eps_p, eps_dot_p, T) with the rigid-plastic rate
eps_dot_p = (2/3) r (uniaxial strain) or g / sqrt(3) (shear), which is reported alongside
(:func:`rigid_plastic_curve`). Constants come from the scene's material record, so
``--set materials[0].jc_b=...`` moves the reference with the run.
"""

from __future__ import annotations

import math

import numpy as np


def von_mises_3x3(S):
    """Von Mises stress sqrt(3/2 S:S) [Pa] of full 3x3 deviators S (..., 3, 3) [Pa]. Shape (..., 3, 3) -> (...)."""
    return np.sqrt(1.5 * np.sum(S * S, axis=(-2, -1)))


def _flow(material):
    """Closures (static_stress(eps_p, T), overstress_rate(seq, eps_p, T)) of the JC constants."""
    A, B, n, C, m = material.jc_a, material.jc_b, material.jc_n, material.jc_c, material.jc_m
    t_room, t_melt, eps0 = material.t_room, material.t_melt, material.eps_dot0

    def static_stress(eps_p, T):
        t_star = min(max((T - t_room) / (t_melt - t_room), 0.0), 1.0)
        return (A + B * max(eps_p, 0.0) ** n) * (1.0 - t_star**m)

    def rate(seq, eps_p, T):
        st = static_stress(eps_p, T)
        if st <= 0.0:
            return 0.0 if seq <= 0.0 else math.inf
        if seq <= st:
            return 0.0
        return eps0 * math.exp(min((seq / st - 1.0) / C, 60.0))  # cap: only Newton trial states get there

    return static_stress, rate


def reference_path(material, L2, times):
    """J2 / Johnson-Cook ODE of the module docstring for the homogeneous motion with gradient L2 (2, 2).

    material: :class:`~awj_jax.materials.Material` (Johnson-Cook, C > 0); times (k,) [s], increasing.
    Returns dict of arrays over ``times``: S (k, 3, 3) [Pa], seq (k,) [Pa], eps_p (k,), T (k,) [K],
    rho (k,) [kg/m^3].
    """
    from scipy.integrate import solve_ivp

    G, beta, cp = material.shear_modulus, material.taylor_quinney, material.cp
    L = np.zeros((3, 3))
    L[:2, :2] = L2
    D = 0.5 * (L + L.T)
    W = 0.5 * (L - L.T)
    Dev = D - np.trace(D) / 3.0 * np.eye(3)
    trD = np.trace(D)
    _, rate = _flow(material)
    s_scale = material.jc_a  # stress unit of the state vector

    def rhs(_, y):
        S = y[:9].reshape(3, 3) * s_scale
        eps_p, T, rho = y[9], y[10], y[11]
        seq = float(von_mises_3x3(S))
        edp = rate(seq, eps_p, T)
        dS = 2.0 * G * Dev + W @ S - S @ W
        if edp > 0.0:
            dS = dS - 2.0 * G * edp * 1.5 * S / seq
        dT = beta * seq * edp / (rho * cp)
        return np.concatenate([dS.ravel() / s_scale, [edp, dT, -rho * trD]])

    y0 = np.concatenate([np.zeros(9), [0.0, material.t_room, material.rho0]])
    atol = np.concatenate([np.full(9, 1e-12), [1e-13, 1e-9, 1e-9]])
    with np.errstate(over="ignore", invalid="ignore"):  # far-off Newton trial states are rejected by Radau
        sol = solve_ivp(rhs, (0.0, float(times[-1])), y0, method="Radau", t_eval=np.asarray(times, float),
                        rtol=1e-10, atol=atol)
    if not sol.success:
        raise RuntimeError(f"reference ODE failed: {sol.message}")
    y = sol.y.T
    S = y[:, :9].reshape(-1, 3, 3) * s_scale
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    seq = von_mises_3x3(S)
    return {"S": S, "seq": seq, "eps_p": y[:, 9], "T": y[:, 10], "rho": y[:, 11]}


def rigid_plastic_curve(material, eps_p, eps_dot_p, T):
    """Closed-form Johnson-Cook flow stress sigma_y(eps_p, eps_dot_p, T) [Pa] (numpy, scalars or arrays)."""
    t_star = np.clip((np.asarray(T) - material.t_room) / (material.t_melt - material.t_room), 0.0, 1.0)
    rate = 1.0 + material.jc_c * np.log(np.maximum(np.asarray(eps_dot_p) / material.eps_dot0, 1.0))
    return (material.jc_a + material.jc_b * np.asarray(eps_p) ** material.jc_n) * rate * (1.0 - t_star**material.jc_m)

