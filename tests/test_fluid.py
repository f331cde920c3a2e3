"""The SPH right-hand side (physics/fluid.py, its pair sums physics/pair_terms.py) on its own: no spurious force,
antisymmetric pair sums.

The rates are checked at one state (no time stepping, see test_conservation.py for that): in a doubly
periodic box every pair term is antisymmetric in (i, j), so the momentum rate sum_i m_i dv_i vanishes to
round-off, and the energy terms are the exact work of the pair forces, so sum_i m_i (v_i . dv_i + de_i) does too.
"""

import jax.numpy as jnp
import numpy as np
from helpers import box, stirred

from awj_jax.physics import fluid
from awj_jax.pytree import replace


def _rates(prep, parts):
    nbrs = prep.runner.search.allocate(parts.x)
    return fluid.rates(prep.built.model, prep.built.params, parts, nbrs.idx)


def _jiggled(prep, seed=0, amplitude=30.0):
    """Stirred particles, displaced by up to 0.2 dx and with +-1 % density noise."""
    p = stirred(prep, amplitude, seed)
    rng = np.random.default_rng(seed + 1)
    dx = prep.built.model.dx
    x = prep.built.model.domain.wrap(p.x + jnp.asarray(0.2 * dx * rng.uniform(-1, 1, p.x.shape)))
    rho = p.rho * jnp.asarray(1.0 + 0.01 * rng.uniform(-1, 1, p.n))
    return replace(p, x=x, rho=rho)


def test_uniform_pressure_in_a_periodic_box_exerts_no_force(x64):
    """A lattice at rest compressed 1 % (p ~ 23 MPa everywhere): dv, drho, de vanish to round-off."""
    _, prep = box(n=12)
    p = prep.built.particles
    r, out = _rates(prep, replace(p, rho=p.rho * 1.01))
    pressure = float(out.p[0])
    assert pressure > 1e7 and np.allclose(np.asarray(out.p), pressure, rtol=1e-12)
    scale = pressure / (1010.0 * prep.built.model.dx)  # the force of one unbalanced neighbour
    assert float(jnp.abs(r.dv).max()) < 1e-10 * scale
    assert float(jnp.abs(r.drho).max()) == 0.0 and float(jnp.abs(r.de).max()) == 0.0


def test_pair_sums_conserve_momentum_and_energy(x64):
    _, prep = box(n=12)
    p = _jiggled(prep)
    r, out = _rates(prep, p)
    m = np.asarray(out.mass)[:, None]
    dv, v = np.asarray(r.dv), np.asarray(out.v)
    force = m * dv
    assert np.abs(force).max() > 0.0
    np.testing.assert_allclose(force.sum(0), 0.0, atol=1e-12 * np.abs(force).sum())
    power = (m[:, 0] * ((v * dv).sum(1) + np.asarray(r.de)))
    scale = np.abs(m[:, 0] * (v * dv).sum(1)).sum()
    assert abs(power.sum()) < 1e-12 * scale, (power.sum(), scale)


def test_rates_are_galilean_invariant(x64):
    """Adding one velocity to every particle changes no rate (all terms see v_ij only)."""
    _, prep = box(n=12)
    p = _jiggled(prep, seed=3)
    r0, _ = _rates(prep, p)
    r1, _ = _rates(prep, replace(p, v=p.v + jnp.asarray([170.0, -40.0])))
    for a, b in ((r0.dv, r1.dv), (r0.drho, r1.drho), (r0.de, r1.de)):
        a, b = np.asarray(a), np.asarray(b)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max())


def test_inactive_particles_get_no_rates_and_exert_no_force(x64):
    """Padding / outflow particles (active = False) neither move nor push their neighbours."""
    _, prep = box(n=12)
    p = _jiggled(prep, seed=5)
    gone = np.zeros(p.n, bool)
    gone[[7, 40]] = True
    q = replace(p, active=jnp.asarray(~gone))
    r, _ = _rates(prep, q)
    assert float(jnp.abs(r.dv[gone]).max()) == 0.0 and float(jnp.abs(r.de[gone]).max()) == 0.0
    # moving them anywhere (onto a neighbour, even) changes nobody's rates
    x = q.x.at[7].set(q.x[8] + 1e-9)
    r2, _ = _rates(prep, replace(q, x=x, v=q.v.at[40].set(jnp.asarray([1e3, 1e3]))))
    np.testing.assert_allclose(np.asarray(r2.dv), np.asarray(r.dv), rtol=0, atol=1e-10 * float(jnp.abs(r.dv).max()))


def test_summation_density_of_a_lattice_is_its_own_kernel_sum(x64):
    """rho_i = m_i W(0) + sum_j m_j W_ij: on the uniform lattice every row gets the same density, the lattice's."""
    _, prep = box(n=12)
    p = prep.built.particles
    model = prep.built.model
    nbrs = prep.runner.search.allocate(p.x)
    from awj_jax.physics.pairs import build_pairs

    pairs = build_pairs(model, p.x, p.active, nbrs.idx, jnp.arange(p.n))
    rho = np.asarray(fluid.summation_density(model, p, pairs))
    np.testing.assert_allclose(rho, rho[0], rtol=1e-12)
    np.testing.assert_allclose(rho[0], 1000.0, rtol=0.02)  # the kernel's sum on a square lattice: ~1
