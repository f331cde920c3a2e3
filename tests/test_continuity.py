"""The density rate (physics/continuity.py) on its own: the continuity sum vanishes for a uniform velocity and
gives -rho div v inside a lattice in a linear field; the density diffusion vanishes for a uniform density
(Molteni) and for a linear one (Antuono, free edges included), and only moves mass between particles."""

import dataclasses

import jax.numpy as jnp
import numpy as np
from helpers import box, pair_block

from awj_jax.physics import continuity
from awj_jax.pytree import replace

DIFFUSION = dict(delta=jnp.asarray(0.1))  # with each particle's sound speed c (below)


def _free_box(n=14):
    _, prep = box(n=n, overrides=["domain.periodic_x=false", "domain.periodic_y=false"])
    return prep


def test_a_uniform_velocity_has_no_density_rate(x64):
    _, prep = box(n=12)
    p = prep.built.particles
    rng = np.random.default_rng(0)
    p = replace(p, x=p.x + jnp.asarray(0.2 * prep.built.model.dx * rng.uniform(-1, 1, p.x.shape)),
                v=jnp.broadcast_to(jnp.asarray([120.0, -35.0]), p.v.shape))
    model, inp, pairs, st = pair_block(prep, p)
    assert float(np.abs(np.asarray(continuity.continuity(model, inp, pairs, (1, 1), st).drho)).max()) == 0.0


def test_the_continuity_sum_is_minus_rho_div_v_inside_a_lattice(x64):
    prep = _free_box(16)
    p = prep.built.particles
    div = -3e5
    x = np.asarray(p.x)
    p = replace(p, v=jnp.asarray(0.5 * div * (x - x.mean(0))))  # v = (div/2) (x - x0): div v = div
    model, inp, pairs, st = pair_block(prep, p)
    drho = np.asarray(continuity.continuity(model, inp, pairs, (1, 1), st).drho)
    h = prep.scene.h
    inner = np.all((x > x.min(0) + 3 * h) & (x < x.max(0) - 3 * h), axis=1)
    np.testing.assert_allclose(drho[inner], -1000.0 * div, rtol=0.02)


def test_molteni_diffusion_vanishes_for_a_uniform_density_and_conserves_mass(x64):
    _, prep = box(n=12)
    p = prep.built.particles
    model = dataclasses.replace(prep.built.model, density_diffusion=True)
    _, inp, pairs, st = pair_block(prep, p, model=model, c=jnp.full(p.n, 1500.0), **DIFFUSION)
    assert float(np.abs(np.asarray(continuity.density_diffusion(model, inp, pairs, (1, 1), st).drho)).max()) == 0.0
    rng = np.random.default_rng(1)
    q = replace(p, rho=p.rho * jnp.asarray(1.0 + 0.02 * rng.uniform(-1, 1, p.n)))
    _, inp, pairs, st = pair_block(prep, q, model=model, c=jnp.full(p.n, 1500.0), **DIFFUSION)
    drho = np.asarray(continuity.density_diffusion(model, inp, pairs, (1, 1), st).drho)
    vol = np.asarray(q.mass / q.rho)
    assert np.abs(drho).max() > 0.0
    assert abs((vol * drho).sum()) < 1e-12 * np.abs(vol * drho).sum()  # sum_i V_i d rho_i/dt = 0


def test_antuono_diffusion_vanishes_for_a_linear_density_at_the_free_edges_too(x64):
    """With the exact gradient the linear part cancels pair by pair, whatever the neighbourhood; Molteni's form
    diffuses the same field at the edges."""
    prep = _free_box()
    p = prep.built.particles
    g = np.array([3e5, -1e5])  # [kg/m^4]
    x = np.asarray(p.x)
    q = replace(p, rho=jnp.asarray(1000.0 + (x - x.mean(0)) @ g))
    model = dataclasses.replace(prep.built.model, density_diffusion=True, density_diffusion_renormalised=True)
    _, inp, pairs, st = pair_block(prep, q, model=model, rho_grad=jnp.broadcast_to(jnp.asarray(g), (p.n, 2)),
                                   c=jnp.full(p.n, 1500.0), **DIFFUSION)
    antuono = np.asarray(continuity.density_diffusion(model, inp, pairs, (1, 1), st).drho)
    molteni = np.asarray(continuity.density_diffusion(model, replace(inp, rho_grad=None), pairs, (1, 1), st).drho)
    assert np.abs(molteni).max() > 0.0 and np.abs(antuono).max() < 1e-9 * np.abs(molteni).max()
