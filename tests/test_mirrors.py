"""Ghost images across the symmetry planes (physics/mirrors.py): the mirrored pair geometry, the image of a
particle on a plane, the mirrored pass of a row sum and the pass over all rows (pair_pass), on a copper block
in the corner of x = 0 and y = 0."""

import dataclasses

import jax.numpy as jnp
import numpy as np
from scenes import one_block_toml

from awj_jax.config import parse_scene
from awj_jax.physics.mirrors import mirror, pair_pass, with_mirrors
from awj_jax.physics.pairs import build_pairs, map_rows
from awj_jax.scene import build

DX = 1.0e-3


def _corner():
    """A 12 x 10 block against both planes (plane strain, mirror_x and mirror_y), its model and list."""
    b = build(parse_scene(one_block_toml("copper-ofhc", (0.0, 0.0), (12 * DX, 10 * DX), name="corner",
                                         lower=(0.0, 0.0), upper=(20 * DX, 16 * DX), dx=DX, precision="float64",
                                         t_end=1e-6, domain="mirror_x = true\nmirror_y = true")))
    model, p = b.model, b.particles
    return model, p, model.search.allocate(p.x).idx


def test_both_planes_give_three_images(x64):
    model, _, _ = _corner()
    assert model.reflections == ((-1, 1), (1, -1), (-1, -1))


def test_a_mirrored_pair_is_separated_by_the_sum_across_the_plane(x64):
    """dx = x_i + x_j across x = 0 (and dy = y_i + y_j across y = 0); the other axis, i, j and the mask
    stay those of the real pair; r2 and the kernel factor are the ghost's."""
    model, p, idx = _corner()
    pairs = build_pairs(model, p.x, p.active, idx, jnp.arange(p.n))
    x = np.asarray(p.x)
    xi, xj = x[np.asarray(pairs.i)][:, None, :], x[np.asarray(pairs.j)]
    for sx, sy in model.reflections:
        g = mirror(model, p.x, pairs, (sx, sy))
        want_dx = xi[..., 0] + xj[..., 0] if sx < 0 else xi[..., 0] - xj[..., 0]
        want_dy = xi[..., 1] + xj[..., 1] if sy < 0 else xi[..., 1] - xj[..., 1]
        np.testing.assert_array_equal(np.asarray(g.dx), want_dx)
        np.testing.assert_array_equal(np.asarray(g.dy), want_dy)
        np.testing.assert_array_equal(np.asarray(g.r2), want_dx**2 + want_dy**2)
        np.testing.assert_array_equal(np.asarray(g.f), np.asarray(model.kernel_fn.grad_factor(g.r2, model.h)))
        for a, b in ((g.i, pairs.i), (g.j, pairs.j), (g.mask, pairs.mask)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_the_image_of_a_particle_on_the_plane_is_itself(x64):
    """A particle's own image across x = 0 is 2 x_i away; on the plane (x_i = 0) it coincides with it."""
    model, p, _ = _corner()
    x = np.asarray(p.x).copy()
    k = int(np.argmin(x[:, 0] + 1e-3 * np.abs(x[:, 1] - 5 * DX)))  # first column, mid-height
    x[k, 0] = 0.0
    x = jnp.asarray(x)
    rows = jnp.arange(p.n)
    own = mirror(model, x, build_pairs(model, x, p.active, rows[:, None], rows), (-1, 1))
    np.testing.assert_array_equal(np.asarray(own.dx)[:, 0], 2 * np.asarray(x)[:, 0])
    np.testing.assert_array_equal(np.asarray(own.dy), 0.0)
    assert float(own.r2[k, 0]) == 0.0 and float(own.dx[k, 0]) == 0.0


def _count(cutoff):
    """Row sums: the partners (real or ghost) within ``cutoff`` of the row, (B,)."""
    return lambda pr, refl: jnp.sum(pr.mask & (pr.r2 < cutoff * cutoff), axis=1).astype(pr.r2.dtype)


def test_the_mirrored_pass_finds_every_ghost_within_the_support(x64):
    """The ghost pairs are a subset of the real list plus each row's own image: the neighbours within the
    kernel support that with_mirrors counts are those of a brute-force search over all real particles and
    all their images."""
    model, p, idx = _corner()
    pairs_of = lambda ib, r: build_pairs(model, p.x, p.active, ib, r)  # noqa: E731
    rows = jnp.arange(p.n)
    got = np.asarray(with_mirrors(model, p.x, pairs_of(idx, rows), rows, pairs_of, _count(model.cutoff)))
    x = np.asarray(p.x)
    cut2 = model.cutoff**2
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    real = (d2 < cut2).sum(1) - 1  # real neighbours, the row itself excluded
    want = real
    for s in model.reflections:
        ghosts = x * np.asarray(s, float)
        want = want + (((x[:, None, :] - ghosts[None, :, :]) ** 2).sum(-1) < cut2).sum(1)
    np.testing.assert_array_equal(got, want)
    edge = (x[:, 0] < DX) | (x[:, 1] < DX)
    assert np.all(got[edge] > real[edge])  # the rows along the planes do meet ghosts
    assert got[edge].max() == got[~edge].max()  # a full support at the planes, as in the interior


def test_a_block_far_from_the_planes_skips_the_mirrored_pass(x64):
    """Rows farther than the support from both planes get the real sums only, even for a term that ghosts
    would change at any distance (the pair count); a block with a row near a plane gets the ghosts'."""
    model, p, idx = _corner()
    pairs_of = lambda ib, r: build_pairs(model, p.x, p.active, ib, r)  # noqa: E731
    x = np.asarray(p.x)
    count = lambda pr, refl: jnp.sum(pr.mask, axis=1).astype(pr.r2.dtype)  # noqa: E731
    far = jnp.asarray(np.nonzero((x[:, 0] > model.cutoff) & (x[:, 1] > model.cutoff))[0])
    real = np.asarray(count(pairs_of(idx[far], far), (1, 1)))
    np.testing.assert_array_equal(np.asarray(with_mirrors(model, p.x, pairs_of(idx[far], far), far, pairs_of,
                                                          count)), real)
    near = jnp.concatenate([far, jnp.asarray([int(np.argmin(x[:, 0]))])])
    out = np.asarray(with_mirrors(model, p.x, pairs_of(idx[near], near), near, pairs_of, count))
    real = np.asarray(count(pairs_of(idx[near], near), (1, 1)))
    # each reflection adds the row's real pairs again (mirrored) and its own image
    np.testing.assert_array_equal(out, real * (1 + len(model.reflections)) + len(model.reflections))


def test_the_pair_pass_is_the_mirrored_sum_of_each_block_of_rows(x64):
    """pair_pass over blocks of rows gives, row by row, with_mirrors of all rows at once (the real pairs and the
    three images), and its second function sees the real pairs of the same rows only."""
    model, p, idx = _corner()
    pairs_of = lambda ib, r: build_pairs(model, p.x, p.active, ib, r)  # noqa: E731
    # the pairs within the support: an image beyond it counts nothing, so skipping a far block changes nothing
    count = lambda pr, refl: jnp.sum(pr.mask & (pr.r2 < model.cutoff**2), axis=1).astype(pr.r2.dtype)  # noqa: E731
    rows = jnp.arange(p.n)
    want = np.asarray(with_mirrors(model, p.x, pairs_of(idx, rows), rows, pairs_of, count))
    blocked = dataclasses.replace(model, row_block=17)
    got, real = pair_pass(blocked, p.x, idx, pairs_of, count, real=lambda pr: count(pr, (1, 1)))
    np.testing.assert_array_equal(np.asarray(got), want)
    np.testing.assert_array_equal(np.asarray(real), np.asarray(map_rows(0, lambda ib, r: count(pairs_of(ib, r), 0),
                                                                        idx)))
    assert np.all(np.asarray(got) >= np.asarray(real)) and np.any(np.asarray(got) > np.asarray(real))  # images
    np.testing.assert_array_equal(np.asarray(pair_pass(model, p.x, idx, pairs_of, count)), want)
