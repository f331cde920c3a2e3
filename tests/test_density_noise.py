"""The noise-only density diffusion (numerics.density_diffusion_form = "noise", physics/density_noise.py): the
residual of a linear density about its linear-exact smoothing is zero, free surfaces and mirror planes
included; the particle-scale checkerboard keeps its amplitude in the residual and is diffused as fast as
by Molteni & Colagrossi's form, mass exchanged within pairs; a smooth field (a crater's strain bulb) is
diffused at fourth order in its gradients, far less than by Molteni's form."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import run_pre_pass
from test_density_gradient import DX, RHO0, SLOPE, N, _block, _drho, _linear

from awj_jax.physics import density_noise
from awj_jax.pytree import replace


def _residual(prep, rho):
    p = replace(prep.built.particles, rho=jnp.asarray(rho))
    return np.asarray(run_pre_pass(prep, p, density_noise.density_noise))


def _checkerboard(prep, amplitude=1e-3):
    x = np.asarray(prep.built.particles.x)
    sign = (-1.0) ** np.rint(x / DX - 0.5).astype(int).sum(axis=1)
    return RHO0 * (1.0 + amplitude * sign), sign


def _bump(prep, width):
    """rho0 (1 + 1e-3 exp(-|x - centre|^2 / width^2)): a smooth field of the scale ``width``."""
    x = np.asarray(prep.built.particles.x)
    d2 = np.sum((x - x.mean(axis=0)) ** 2, axis=1)
    return RHO0 * (1.0 + 1e-3 * np.exp(-d2 / width**2))


@pytest.mark.parametrize("mirrors", [False, True], ids=["free-surfaces", "mirror-planes"])
def test_the_residual_of_a_linear_density_is_zero(x64, mirrors):
    """rho = rho0 + g . x: r = 0 at every particle (surface and corner rows included; even across the mirror
    planes), and so is the noise-only diffusion."""
    prep = _block("noise", mirrors)
    rho = _linear(prep, centre=np.zeros(2) if mirrors else None)
    r = _residual(prep, rho)
    x = np.asarray(prep.built.particles.x)
    inner = np.all((x > 2.6 * DX) & (x < N * DX - 2.6 * DX), axis=1) if mirrors else np.ones(len(x), bool)
    span = np.abs(SLOPE).max() * N * DX
    print(f"linear density: largest |r| {np.abs(r[inner]).max():.1e} kg/m^3 against a span of {span:.1f}")
    assert np.abs(r[inner]).max() < 1e-9 * span
    if not mirrors:
        assert np.abs(_drho(prep, rho)).max() < 1e-8 * np.abs(_drho(_block("molteni"), rho)).max()


def test_the_checkerboard_keeps_its_amplitude_and_is_diffused_in_pairs(x64):
    """The checkerboard: r has the excess's sign and most of its size inside the block, the diffusion lowers it
    at every particle at Molteni's rate (within 5 %), and sum_i V_i drho_i = 0 to round-off."""
    prep, molteni = _block("noise"), _block("molteni")
    rho, sign = _checkerboard(prep)
    r = _residual(prep, rho)
    x = np.asarray(prep.built.particles.x)
    inner = np.all((x > 6.6 * DX) & (x < (N + 1.4) * DX), axis=1)
    kept = np.abs(r[inner]).mean() / (1e-3 * RHO0)
    drho, drho_m = _drho(prep, rho), _drho(molteni, rho)
    rate = np.abs(drho[inner]).mean() / np.abs(drho_m[inner]).mean()
    vol = np.asarray(prep.built.particles.mass) / rho
    exchanged, scale = np.sum(vol * drho), np.sum(vol * np.abs(drho))
    print(f"checkerboard: residual {kept:.3f} of the amplitude inside, rate {rate:.3f} of Molteni's, "
          f"sum V drho {exchanged / scale:.1e} of its scale")
    assert np.all(r * sign > 0.0)
    assert kept > 0.95
    assert np.all(drho * sign < 0.0)
    assert abs(rate - 1.0) < 0.05
    assert abs(exchanged) < 1e-12 * scale


def test_a_smooth_field_is_diffused_at_fourth_order(x64):
    """A Gaussian density bump: at 4 spacings wide (a coarse crater's strain bulb) the noise-only form diffuses its
    centre at under 0.15 of Molteni's rate, and doubling the width cuts that ratio by more than three, as a
    fourth-order term does against Molteni's Laplacian (four for an exact (h / L)^2)."""
    prep, molteni = _block("noise"), _block("molteni")
    x = np.asarray(prep.built.particles.x)
    centre = np.argmin(np.sum((x - x.mean(axis=0)) ** 2, axis=1))
    ratio = {}
    for width in (4.0, 8.0):
        rho = _bump(prep, width * DX)
        ratio[width] = abs(_drho(prep, rho)[centre]) / abs(_drho(molteni, rho)[centre])
    print(f"bump: noise-only over Molteni's rate at its centre, {ratio[4.0]:.3f} at 4 dx wide, "
          f"{ratio[8.0]:.3f} at 8 dx")
    assert ratio[4.0] < 0.15
    assert ratio[4.0] / ratio[8.0] > 3.0
