"""Morris' viscosity (physics/viscosity.py) on its own: no force in a uniform motion, equal and opposite pair
forces (momentum), heating that is minus the forces' work, and the no-slip velocity of a wall partner."""

import jax.numpy as jnp
import numpy as np
from helpers import box, pair_block, pair_matrix

from awj_jax.physics import viscosity
from awj_jax.pytree import replace


def _stirred_box(seed):
    _, prep = box(n=12, overrides=["numerics.viscosity=true"])
    p = prep.built.particles
    rng = np.random.default_rng(seed)
    p = replace(p, x=p.x + jnp.asarray(0.2 * prep.built.model.dx * rng.uniform(-1, 1, p.x.shape)),
                v=jnp.asarray(5.0 * rng.standard_normal(p.v.shape)))
    return prep, p


def test_a_uniform_velocity_has_no_viscous_force_or_heating(x64):
    prep, p = _stirred_box(0)
    p = replace(p, v=jnp.broadcast_to(jnp.asarray([60.0, 20.0]), p.v.shape))
    model, inp, pairs, st = pair_block(prep, p, mu=jnp.full(p.n, 1e-3))
    assert model.viscosity and not model.walls
    out = viscosity.morris_viscosity(model, inp, pairs, (1, 1), st)
    for a in (out.dvx, out.dvy, out.de):
        assert float(np.abs(np.asarray(a)).max()) == 0.0


def test_the_viscous_pair_forces_are_equal_and_opposite_and_heat_by_their_work(x64):
    prep, p = _stirred_box(1)
    mu = jnp.asarray(1e-3 * (1.0 + np.random.default_rng(2).uniform(0, 1, p.n)))
    model, inp, pairs, st = pair_block(prep, p, mu=mu)
    k = np.asarray(viscosity.morris_coefficient(model, inp, pairs, st))
    m = np.asarray(inp.mass)[:, None]
    for d in (st.du, st.dw):
        fij = pair_matrix(pairs, m * k * np.asarray(d))
        assert np.abs(fij).max() > 0.0
        np.testing.assert_allclose(fij, -fij.T, rtol=0, atol=1e-12 * np.abs(fij).max())
    out = viscosity.morris_viscosity(model, inp, pairs, (1, 1), st)
    m, v = np.asarray(p.mass), np.asarray(p.v)
    work = m * (v[:, 0] * np.asarray(out.dvx) + v[:, 1] * np.asarray(out.dvy))
    heat = m * np.asarray(out.de)
    assert np.all(heat >= 0.0) and heat.sum() > 0.0
    assert abs(work.sum() + heat.sum()) < 1e-12 * np.abs(work).sum()


def test_a_wall_partner_enters_with_its_no_slip_velocity(x64):
    import dataclasses

    prep, p = _stirred_box(3)
    model = dataclasses.replace(prep.built.model, walls=True)
    no_slip = jnp.asarray(np.random.default_rng(4).standard_normal(p.v.shape))
    _, inp, pairs, st = pair_block(prep, p, model=model, mu=jnp.full(p.n, 1e-3))
    inp = replace(inp, vx=no_slip[:, 0], vy=no_slip[:, 1])
    du, dw = viscosity.no_slip_differences(model, inp, pairs, (1, -1), st)
    i, j = np.asarray(pairs.i), np.asarray(pairs.j)
    v, w = np.asarray(p.v), np.asarray(no_slip)
    np.testing.assert_array_equal(np.asarray(du), v[i, 0][:, None] - w[j, 0])
    np.testing.assert_array_equal(np.asarray(dw), v[i, 1][:, None] + w[j, 1])  # the mirrored partner's sign
    du, dw = viscosity.no_slip_differences(prep.built.model, inp, pairs, (1, 1), st)
    assert du is st.du and dw is st.dw
