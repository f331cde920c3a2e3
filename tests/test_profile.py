"""Surface and crater profiles (awj_jax/profile.py) on lattices with known answers."""

import numpy as np
import pytest

from awj_jax.profile import crater_depth, surface_profile

DX = 1.0e-5


def _lattice(nx=10, ny=6):
    """Particle centres of a block [0, nx dx] x [-ny dx, 0] (top surface at y = 0)."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    return np.stack([(i.ravel() + 0.5) * DX, -(j.ravel() + 0.5) * DX], 1)


def test_flat_surface_is_the_top_of_the_top_row():
    x = _lattice()
    centres, top = surface_profile(x, np.ones(len(x), bool), np.arange(11) * DX, DX)
    np.testing.assert_allclose(centres, (np.arange(10) + 0.5) * DX)
    np.testing.assert_allclose(top, 0.0, atol=1e-18)


def test_a_notch_of_removed_particles_is_the_crater():
    x = _lattice()
    use = np.ones(len(x), bool)
    notch = (x[:, 0] > 3 * DX) & (x[:, 0] < 6 * DX) & (x[:, 1] > -2 * DX)  # columns 3..5, top two rows
    use[notch] = False
    edges = np.arange(11) * DX
    _, top = surface_profile(x, use, edges, DX)
    np.testing.assert_allclose(top[3:6], -2 * DX, atol=1e-18)
    np.testing.assert_allclose(np.delete(top, [3, 4, 5]), 0.0, atol=1e-18)
    assert crater_depth(x, use, edges, DX, surface0=0.0) == pytest.approx(2 * DX)


def test_empty_columns_and_particles_outside_the_edges():
    x = _lattice(nx=4)
    _, top = surface_profile(x, x[:, 0] < 2 * DX, np.arange(6) * DX, DX)  # columns 2, 3 emptied; 4 outside
    assert np.isnan(top[2:]).all() and np.allclose(top[:2], 0.0)
    _, top = surface_profile(x, np.ones(len(x), bool), np.asarray([1.0, 2.0]) * DX, DX)  # one column only
    assert top.shape == (1,) and top[0] == pytest.approx(0.0, abs=1e-18)
