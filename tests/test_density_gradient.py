"""Renormalised density gradient and Antuono's density diffusion (numerics.density_diffusion_form = "antuono",
physics/density_gradient.py): the gradient of a linear density field is exact, free surfaces and mirror planes
included; the diffusion leaves a linear field alone where Molteni & Colagrossi's form changes it at the free
surfaces; both diffuse the particle-scale checkerboard, exchanging density within pairs."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import run_pre_pass
from scenes import one_block_toml

from awj_jax.config import parse_scene
from awj_jax.integrate import compute_rates
from awj_jax.physics import density_gradient
from awj_jax.pytree import replace
from awj_jax.simulate import prepare

DX, N = 1.0e-4, 16
RHO0 = 4430.0
SLOPE = np.array([0.02, -0.01]) * RHO0 / (N * DX)  # [kg/m^4]: 2 % and -1 % across the block


def _block(form, mirrors=False):
    """A free N x N Ti-6Al-4V block at rest (with mirrors: against the planes x = 0 and y = 0)."""
    lo = (0.0, 0.0) if mirrors else (4 * DX, 4 * DX)
    hi = (lo[0] + N * DX, lo[1] + N * DX)
    domain = "mirror_x = true\nmirror_y = true" if mirrors else ""
    numerics = f'density_diffusion = 0.1\ndensity_diffusion_form = "{form}"\nartificial_stress = 0.0'
    text = one_block_toml("ti6al4v", lo, hi, lower=(0.0, 0.0), upper=(hi[0] + 4 * DX, hi[1] + 4 * DX), dx=DX,
                          precision="float64", domain=domain, numerics=numerics)
    return prepare(parse_scene(text))


def _drho(prep, rho):
    """Density rate (N,) of the block at rest with the densities rho (N,): the diffusion alone."""
    model, params = prep.built.model, prep.built.params
    p = replace(prep.built.particles, rho=jnp.asarray(rho))
    r, _ = compute_rates(model, params, p, model.search.allocate(p.x).idx)
    return np.asarray(r.drho)


def _linear(prep, centre=None):
    x = np.asarray(prep.built.particles.x)
    c = x.mean(axis=0) if centre is None else centre
    return RHO0 + (x - c) @ SLOPE


@pytest.mark.parametrize("mirrors", [False, True], ids=["free-surfaces", "mirror-planes"])
def test_the_gradient_of_a_linear_density_is_exact(x64, mirrors):
    """rho = rho0 + g . x: the pre-pass gives g at every particle, surface and corner rows included; against the
    mirror planes the field is taken even across them (rho depends on |x|, |y|), so the gradient is exact
    there too."""
    prep = _block("antuono", mirrors)
    rho = _linear(prep, centre=np.zeros(2) if mirrors else None)
    p = replace(prep.built.particles, rho=jnp.asarray(rho))
    g = np.asarray(run_pre_pass(prep, p, density_gradient.density_gradient))
    x = np.asarray(p.x)
    inner = np.all((x > 2.6 * DX) & (x < N * DX - 2.6 * DX), axis=1) if mirrors else np.ones(len(x), bool)
    err = np.abs(g[inner] - SLOPE).max() / np.abs(SLOPE).max()
    print(f"density gradient of a linear field: worst relative error {err:.1e} over {inner.sum()} particles")
    assert err < 1e-9


def test_antuono_leaves_a_linear_density_alone_where_molteni_changes_the_surface(x64):
    """A free block with rho = rho0 + g . x at rest: Molteni & Colagrossi's diffusion moves the surface rows'
    density (O(h) of the gradient), Antuono's is zero to round-off everywhere."""
    molteni, antuono = _block("molteni"), _block("antuono")
    rho = _linear(molteni)
    m, a = _drho(molteni, rho), _drho(antuono, rho)  # at rest the continuity sum is zero: the diffusion alone
    print(f"linear density: largest |drho/dt| Molteni {np.abs(m).max():.3e}, Antuono {np.abs(a).max():.3e} "
          "kg/m^3/s")
    assert np.abs(m).max() > 1e3
    assert np.abs(a).max() < 1e-8 * np.abs(m).max()


@pytest.mark.parametrize("form", ["molteni", "antuono"])
def test_both_forms_diffuse_the_checkerboard_and_exchange_density_in_pairs(x64, form):
    """rho = rho0 (1 + 1e-3 (-1)^(i + j)): the diffusion lowers the checkerboard at every particle (drho opposite
    to the excess), and its pair terms are antisymmetric, so sum_i V_i drho_i = 0 with V_i = m_i / rho_i (the
    mass estimate sum_i V_i rho_i is exchanged within pairs, not made or lost) to round-off."""
    prep = _block(form)
    x = np.asarray(prep.built.particles.x)
    ij = np.rint(x / DX - 0.5).astype(int)
    sign = (-1.0) ** ij.sum(axis=1)
    rho = RHO0 * (1.0 + 1e-3 * sign)
    drho = _drho(prep, rho)
    vol = np.asarray(prep.built.particles.mass) / rho
    exchanged = np.sum(vol * drho)
    scale = np.sum(vol * np.abs(drho))
    print(f"{form}: checkerboard relaxation rate {np.abs(drho).mean() / (1e-3 * RHO0):.3e} 1/s, "
          f"sum V drho {exchanged / scale:.1e} of its scale")
    assert np.all(drho * sign < 0.0)
    assert abs(exchanged) < 1e-12 * scale
