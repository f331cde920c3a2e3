"""The Bonet & Lok (1999) corrected solid stress force (numerics.solid_force_correction).

F_i = m_i sum_j m_j (sigma_i B_i / (eta_i rho_i) + sigma_j B_j / (eta_j rho_j)) grad_i W_ij, B_i = M_i^-T,
on a free (non-periodic) garnet lattice with free surfaces on all four sides, at rest and at uniform
density (p = 0), so only the deviatoric stress we set drives the force.

What the form guarantees, and what it does not: it is variationally consistent -- for ANY stress field the
virtual work of the forces on a linear velocity field w equals -sum_i V_i sigma_i : grad w, up to the
surface rows (the plain form misses it by ~8 % on this lattice) -- so it conserves linear and, at uniform
density, angular momentum. Being antisymmetric in (i, j) its forces sum to zero, so no such form can give
div sigma at every particle of a free body for a stress with non-zero traction at the surface; even for a
traction-free linear stress the surface rows are not exact (the B_j of the neighbours differ from B_i), but
the error there drops from -23 % (plain) to -7 % in the surface row (+6 % in the row below), and the deep
interior becomes exact (the plain form carries the ~1 % kernel-sum error of h = 1.3 dx).
"""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import stirred, totals
from test_solid_step import solid_box_toml

from awj_jax.config import parse_scene
from awj_jax.integrate import compute_rates
from awj_jax.pytree import replace
from awj_jax.scene import build
from awj_jax.simulate import prepare

NUMERICS = "artificial_stress = 0.0\nav_alpha = 0.0\nav_beta = 0.0\n"


def free_lattice_toml(corrected: bool, n: int = 20) -> str:
    num = NUMERICS + f"solid_force_correction = {'true' if corrected else 'false'}"
    return (solid_box_toml(n=n, material="garnet", numerics=num)
            .replace("periodic_x = true", "periodic_x = false").replace("periodic_y = true", "periodic_y = false"))


def accelerations(built, S):
    """dv (N, 2) of the lattice at rest with the deviatoric stress S (N, 4)."""
    p = built.particles
    p = replace(p, solid=replace(p.solid, S=jnp.asarray(S)))
    rates, _ = compute_rates(built.model, built.params, p, built.model.search.allocate(p.x).idx)
    return np.asarray(rates.dv)


@pytest.mark.parametrize("corrected", [False, True])
def test_linear_stress_divergence(x64, corrected):
    """sigma_xx = a x + b y (traction-free on the top and bottom faces): div sigma = (a, 0).

    Deep interior (rows >= 3 dx from every face): exact with the correction, the plain form's kernel sum
    error (~1 %) without. Surface row (top and bottom, away from the side faces): -23 % plain, -7 %
    corrected."""
    built = build(parse_scene(free_lattice_toml(corrected)))
    x = np.asarray(built.particles.x)
    rho = np.asarray(built.particles.rho)
    X = x - x.mean(0)
    a, b = 1e12, 3e11
    S = np.zeros((x.shape[0], 4))
    S[:, 0] = a * X[:, 0] + b * X[:, 1]
    ratio = accelerations(built, S)[:, 0] * rho / a  # 1 where exact
    dx, h = built.model.dx, built.model.h
    lo, hi = x.min(0), x.max(0)
    depth = np.minimum(x - lo, hi - x).min(axis=1)  # distance to the nearest face
    deep = depth > 2.0 * h + 0.5 * dx
    surface = (np.minimum(x[:, 1] - lo[1], hi[1] - x[:, 1]) < 0.5 * dx) & (np.abs(X[:, 0]) < 3 * h)
    deep_err = np.abs(ratio[deep] - 1.0).max()
    surf_err = np.abs(ratio[surface] - 1.0).max()
    print(f"corrected={corrected}: deep interior error {deep_err:.2e}, surface row error {surf_err:.3f}")
    if corrected:
        assert deep_err < 1e-9
        assert surf_err < 0.1
    else:
        assert 0.005 < deep_err < 0.02
        assert surf_err > 0.2


@pytest.mark.parametrize("corrected", [False, True])
def test_virtual_work_and_angular_momentum(x64, corrected):
    """Random stress, linear virtual velocity w = G x: sum_i m_i dv_i . w_i = -sum_i V_i sigma_i : G to
    round-off with the correction (free surfaces included); with G antisymmetric that is the torque, so
    angular momentum is conserved. The plain form misses both at the surfaces. Linear momentum: both."""
    built = build(parse_scene(free_lattice_toml(corrected)))
    p = built.particles
    x = np.asarray(p.x)
    X = x - x.mean(0)
    m, V = np.asarray(p.mass), np.asarray(p.mass / p.rho)
    rng = np.random.default_rng(0)
    S = rng.normal(size=(p.n, 4)) * 1e8
    f = m[:, None] * accelerations(built, S)
    scale = np.abs(f).sum()
    G = rng.normal(size=(2, 2))
    work = np.sum(f * (X @ G.T))
    exact = -np.sum(V * (S[:, 0] * G[0, 0] + S[:, 1] * G[1, 1] + S[:, 2] * (G[0, 1] + G[1, 0])))
    torque = np.sum(X[:, 0] * f[:, 1] - X[:, 1] * f[:, 0])
    work_err = abs(work - exact) / abs(exact)
    torque_rel = abs(torque) / (scale * np.abs(X).max())
    force_rel = np.abs(f.sum(0)).max() / scale
    print(f"corrected={corrected}: virtual work error {work_err:.2e}, torque {torque_rel:.2e}, force {force_rel:.2e}")
    assert force_rel < 1e-14
    if corrected:
        assert work_err < 1e-12
        assert torque_rel < 1e-14
    else:
        assert work_err > 0.01
        assert torque_rel > 1e-6


def test_corrected_block_conserves_momentum(x64):
    """A stirred free garnet block (free surfaces on all sides, stress, pressure and artificial viscosity
    all active), 100 steps with the correction: linear momentum to round-off; angular momentum drift printed
    beside that of the plain form (density varies, so neither is exact)."""
    drift = {}
    for corrected in (False, True):
        toml = free_lattice_toml(corrected, n=16).replace(NUMERICS, "artificial_stress = 0.3\n")
        prep = prepare(parse_scene(toml, ["time.dt=2e-9"]))
        parts = stirred(prep, 40.0)
        state, nbrs = prep.start(parts)

        def ang(st):
            q = st.particles
            x, v, mm = np.asarray(q.x), np.asarray(q.v), np.asarray(q.mass)
            return float(np.sum(mm * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])))

        mom0, _, _ = totals(state)
        l0 = ang(state)
        state, nbrs, _ = prep.runner.run_chunk(state, nbrs, 1.0, 100)
        assert np.all(np.isfinite(np.asarray(state.particles.x)))
        mom1, _, _ = totals(state)
        x0, v0 = np.asarray(parts.x), np.asarray(parts.v)
        m = np.asarray(parts.mass)
        scale = float(np.sum(m * np.linalg.norm(v0, axis=1)))
        lscale = float(np.sum(m * np.linalg.norm(x0 - x0.mean(0), axis=1) * np.linalg.norm(v0, axis=1)))
        drift[corrected] = (np.abs(mom1 - mom0).max() / scale, abs(ang(state) - l0) / lscale)
        print(f"corrected={corrected}: momentum drift {drift[corrected][0]:.2e}, "
              f"angular momentum drift {drift[corrected][1]:.2e}")
    assert drift[True][0] < 1e-13
    assert drift[True][1] < drift[False][1]  # measured 5.2e-5 against 3.0e-4
