"""State pytrees (awj_jax/state.py): the particle flags and the permutation that sorting uses."""

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax.state import Particles, Rates, SimState


def _particles(n=5, rigid=False, clamped=False):
    f = jnp.arange(n, dtype=jnp.float32)
    return Particles(
        x=jnp.stack([f, -f], 1), v=jnp.stack([2 * f, f], 1), rho=1000.0 + f, e=f, p=f, c=f, mass=1.0 + f,
        mat=jnp.zeros(n, jnp.int32), active=jnp.asarray([True, True, True, True, False]),
        wall=jnp.asarray([False, True, False, False, False]),
        body=jnp.asarray([-1, -1, 0, -1, -1] if rigid else [-1] * n, jnp.int32), pid=jnp.arange(n, dtype=jnp.int32),
        clamped=jnp.asarray([False, False, False, True, False]) if clamped else None,
        offset=jnp.zeros((n, 2)) if rigid else None)


def test_flags_of_walls_nodes_clamps_and_inactive_particles():
    p = _particles()
    assert p.n == 5
    assert np.asarray(p.moving).tolist() == [True, False, True, True, False]  # a wall and padding do not move
    assert np.asarray(p.boundary).tolist() == [False, True, False, False, False]
    assert np.asarray(p.kinematic).tolist() == np.asarray(p.moving).tolist()  # no clamps
    assert np.asarray(p.interacting).tolist() == np.asarray(p.active).tolist()
    q = _particles(rigid=True, clamped=True)
    assert np.asarray(q.rigid).tolist() == [False, False, True, False, False]
    assert np.asarray(q.moving).tolist() == [True, False, False, True, False]  # a node moves with its body
    assert np.asarray(q.boundary).tolist() == [False, True, True, False, False]
    assert np.asarray(q.kinematic).tolist() == [True, False, False, False, False]  # the clamp holds its place


def test_permute_reorders_every_field_and_the_rates_with_them():
    p = _particles(rigid=True, clamped=True)
    order = jnp.asarray([4, 2, 0, 3, 1])
    q = p.permute(order)
    for a, b in zip(jax.tree_util.tree_leaves(p), jax.tree_util.tree_leaves(q)):
        np.testing.assert_array_equal(np.asarray(b), np.asarray(a)[np.asarray(order)])
    r = Rates.zeros_like(p)
    r = Rates(dv=r.dv + p.x, drho=r.drho + p.rho, de=r.de + p.e)
    s = SimState(particles=p, rates=r, time=jnp.zeros(()), dt=jnp.ones(()), step=jnp.zeros((), jnp.int32))
    t = s.permute(order)
    np.testing.assert_array_equal(np.asarray(t.rates.drho), np.asarray(p.rho)[np.asarray(order)])
    np.testing.assert_array_equal(np.asarray(t.particles.pid), np.asarray(order))
    assert float(t.dt) == 1.0  # scalars untouched


def test_zero_rates_have_the_particles_shapes_and_no_optional_terms():
    p = _particles()
    r = Rates.zeros_like(p)
    assert r.dv.shape == (5, 2) and r.drho.shape == (5,) and r.de.shape == (5,)
    assert r.shift is None and r.dS is None and r.force is None and r.contact is None
    assert len(jax.tree_util.tree_leaves(r)) == 3  # None leaves are no leaves: a scene without them traces none
