"""Kerf extraction on synthetic targets with known notches (awj_jax/kerf.py)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax.kerf import kerf_of_particles, smooth_surface_profile

DX = 1e-5
W, H = 2e-3, 1e-3  # target width and height [m]


def lattice():
    nx, ny = int(round(W / DX)), int(round(H / DX))
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    return np.stack([(i.ravel() + 0.5) * DX - W / 2, (j.ravel() + 0.5) * DX - H], axis=1)  # surface at y = 0


def notched(top_width, bottom_width, depth):
    """Lattice with a trapezoidal notch (symmetric about x = 0) removed."""
    x = lattice()
    y = -x[:, 1]  # depth below the surface of the particle centre
    half = 0.5 * top_width - (top_width - bottom_width) * 0.5 * np.clip(y / depth, 0, 1)
    inside = (y < depth) & (np.abs(x[:, 0]) < half)
    return x[~inside]


def test_rectangular_notch_is_recovered_exactly():
    x = notched(4e-4, 4e-4, 3e-4)
    k, _, _ = kerf_of_particles(x, np.ones(len(x), bool), (-W / 2, W / 2), DX, 0.0)
    print(k)
    assert k.depth == pytest.approx(3e-4, abs=1e-9)
    assert k.top_width == pytest.approx(4e-4, abs=1e-9)
    assert k.bottom_width == pytest.approx(4e-4, abs=1e-9)
    assert k.taper_deg == pytest.approx(0.0, abs=1e-9)
    assert k.removed_area == pytest.approx(4e-4 * 3e-4, rel=1e-9)
    assert k.wall_roughness < 1e-12 or math.isnan(k.wall_roughness)


def test_trapezoidal_notch_taper():
    top, bot, depth = 6e-4, 2e-4, 4e-4
    x = notched(top, bot, depth)
    k, _, _ = kerf_of_particles(x, np.ones(len(x), bool), (-W / 2, W / 2), DX, 0.0, band=0.0)
    expected = math.degrees(math.atan((top - bot) / (2 * depth)))
    print(k, expected)
    assert k.depth == pytest.approx(depth, abs=DX)
    assert k.top_width == pytest.approx(top, abs=2 * DX)
    assert k.bottom_width == pytest.approx(bot, abs=2 * DX)
    assert k.taper_deg == pytest.approx(expected, abs=math.degrees(2 * DX / depth))
    assert k.removed_area == pytest.approx(0.5 * (top + bot) * depth, rel=0.03)
    assert k.wall_roughness < 0.5 * DX  # straight walls, lattice steps only


def test_no_cut_and_excluded_particles():
    x = lattice()
    k, _, _ = kerf_of_particles(x, np.ones(len(x), bool), (-W / 2, W / 2), DX, 0.0)
    assert k.depth == pytest.approx(0.0, abs=1e-12) and k.top_width == 0.0
    # particles flagged as not intact (failed) count as removed
    intact = ~((np.abs(x[:, 0]) < 1e-4) & (x[:, 1] > -2e-4))
    k, _, _ = kerf_of_particles(x, intact, (-W / 2, W / 2), DX, 0.0)
    assert k.depth == pytest.approx(2e-4, abs=1e-9) and k.top_width == pytest.approx(2e-4, abs=1e-9)


def test_smooth_profile_tends_to_the_column_maximum_and_is_differentiable():
    x = notched(4e-4, 4e-4, 3e-4)
    centres = np.array([-5e-4, 0.0, 5e-4])
    ys = np.asarray(smooth_surface_profile(x, np.ones(len(x)), centres, width=0.3 * DX, tau=0.05 * DX, dx=DX))
    np.testing.assert_allclose(ys, [0.0, -3e-4, 0.0], atol=0.2 * DX)
    g = jax.grad(lambda xx: jnp.sum(smooth_surface_profile(xx, jnp.ones(len(x)), centres, 2 * DX, 0.5 * DX, DX)))(
        jnp.asarray(x))
    assert np.all(np.isfinite(np.asarray(g))) and float(jnp.abs(g).max()) > 0
