"""Neighbour pairs (physics/pairs.py): minimum image, masks, and row blocks that do not change the sums."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import box

from awj_jax.physics.pairs import build_pairs, map_rows


def test_a_pair_across_the_periodic_boundary_takes_the_minimum_image(x64):
    _, prep = box(n=12)
    model = prep.built.model
    L, dx = model.domain.box[0], model.dx
    x = jnp.asarray([[0.1 * dx, 0.5 * L], [L - 0.1 * dx, 0.5 * L + 0.3 * dx]])
    idx = jnp.asarray([[1, 2], [0, 2]])  # column 1: padding (j == N)
    pairs = build_pairs(model, x, jnp.asarray([True, True]), idx, jnp.arange(2))
    dxs, dys = np.asarray(pairs.dx), np.asarray(pairs.dy)
    np.testing.assert_allclose(dxs[:, 0], [0.2 * dx, -0.2 * dx], rtol=1e-9)  # not -/+ (L - 0.2 dx)
    np.testing.assert_allclose(dys[:, 0], [-0.3 * dx, 0.3 * dx], rtol=1e-9)
    assert np.all(np.abs(dxs[:, 0]) < L / 2)
    np.testing.assert_allclose(np.asarray(pairs.r2)[:, 0], (0.2 * dx) ** 2 + (0.3 * dx) ** 2, rtol=1e-9)
    assert np.asarray(pairs.mask).tolist() == [[True, False], [True, False]]
    assert np.all(np.asarray(pairs.j) < 2)  # a padding entry gathers a valid row (masked out)
    assert np.all(np.asarray(pairs.f)[:, 0] < 0.0)  # (1/r) dW/dr < 0 inside the support


def test_an_inactive_partner_masks_the_pair_on_both_sides(x64):
    _, prep = box(n=12)
    parts = prep.built.particles
    nbrs = prep.runner.search.allocate(parts.x)
    active = np.ones(parts.n, bool)
    active[5] = False
    pairs = build_pairs(prep.built.model, parts.x, jnp.asarray(active), nbrs.idx, jnp.arange(parts.n))
    mask, j = np.asarray(pairs.mask), np.asarray(pairs.j)
    real = np.asarray(nbrs.idx) < parts.n
    assert not mask[5].any()  # its own row
    assert not (mask & (j == 5)).any()  # and as anybody's partner
    assert (mask == (real & (j != 5) & active[:, None])).all()


@pytest.mark.parametrize("block", [0, 7, 144])
def test_row_blocks_give_the_sums_of_one_block(x64, block):
    """map_rows over blocks of 7 rows (144 = N rows: one block; 0: no blocking) gives each row's sum."""
    _, prep = box(n=12)
    parts = prep.built.particles
    rng = np.random.default_rng(1)
    x = parts.x + jnp.asarray(0.2 * prep.built.model.dx * rng.standard_normal(parts.x.shape))
    nbrs = prep.runner.search.allocate(x)
    model = prep.built.model

    def fn(idx_b, rows):
        p = build_pairs(model, x, parts.active, idx_b, rows)
        fx = jnp.sum(jnp.where(p.mask, p.f * p.dx, 0.0), axis=1)
        return fx, jnp.stack([jnp.sum(jnp.where(p.mask, p.r2, 0.0), axis=1), p.i.astype(x.dtype)], axis=-1)

    ref = fn(nbrs.idx, jnp.arange(parts.n))
    got = map_rows(block, fn, nbrs.idx)
    assert got[0].shape == (parts.n,) and got[1].shape == (parts.n, 2)
    np.testing.assert_array_equal(np.asarray(got[1])[:, 1], np.arange(parts.n))  # rows in order, none padded
    np.testing.assert_allclose(np.asarray(got[0]), np.asarray(ref[0]), rtol=1e-12, atol=1e-12 * float(
        jnp.abs(ref[0]).max()))
    np.testing.assert_allclose(np.asarray(got[1]), np.asarray(ref[1]), rtol=1e-12)
