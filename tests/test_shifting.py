"""Particle shifting (physics/shifting.py): none on a uniform lattice, down the concentration gradient, capped."""

import jax.numpy as jnp
import numpy as np
from helpers import box

from awj_jax.physics.pairs import build_pairs
from awj_jax.physics.shifting import MAX_SHIFT, shift
from awj_jax.pytree import replace


def _shift(prep, parts, coefficient=0.5):
    nbrs = prep.runner.search.allocate(parts.x)
    pairs = build_pairs(prep.built.model, parts.x, parts.active, nbrs.idx, jnp.arange(parts.n))
    return np.asarray(shift(prep.built.model, coefficient, parts, pairs, pairs.mask))


def test_a_uniform_periodic_lattice_is_not_shifted(x64):
    _, prep = box(n=12)
    dr = _shift(prep, prep.built.particles)
    assert np.abs(dr).max() < 1e-12 * prep.built.model.h


def test_a_displaced_particle_is_moved_back_and_the_shift_is_capped(x64):
    _, prep = box(n=12)
    p = prep.built.particles
    h, dx = prep.built.model.h, prep.built.model.dx
    i = 77
    x = p.x.at[i, 0].add(0.3 * dx)  # crowding its right-hand neighbour
    dr = _shift(prep, replace(p, x=x))
    assert dr[i, 0] < 0.0 and abs(dr[i, 1]) < 1e-9 * abs(dr[i, 0])  # back towards its lattice site
    assert np.linalg.norm(dr, axis=1).max() <= MAX_SHIFT * h * (1 + 1e-12)
    big = _shift(prep, replace(p, x=x), coefficient=1e6)  # a huge coefficient: every shift at the cap
    np.testing.assert_allclose(np.linalg.norm(big[i]), MAX_SHIFT * h, rtol=1e-12)


def test_particles_that_do_not_move_are_not_shifted(x64):
    _, prep = box(n=12)
    p = prep.built.particles
    x = p.x.at[77, 0].add(0.3 * prep.built.model.dx)
    wall = np.zeros(p.n, bool)
    wall[77] = True
    dr = _shift(prep, replace(p, x=x, wall=jnp.asarray(wall)))
    assert np.all(dr[77] == 0.0) and np.abs(dr).max() > 0.0  # its neighbours still are
