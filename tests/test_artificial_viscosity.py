"""Monaghan's artificial viscosity (physics/artificial_viscosity.py) on its own: a symmetric pair pressure, zero
for separating pairs and in a uniform expansion, positive on approach, off for the reconstructed form in a linear
field, and scaled by the pair's mean Balsara factor."""

import dataclasses

import jax.numpy as jnp
import numpy as np
from helpers import box, pair_block, pair_matrix

from awj_jax.physics import artificial_viscosity as av
from awj_jax.pytree import replace

GRAD = np.array([[-2e5, 4e4], [-1e4, -1.5e5]])  # a compressing linear velocity field [1/s]


def _coeffs(p):
    """Monaghan's coefficients and a sound speed c_i (the built particles have c = 0 before the EOS)."""
    return dict(av_alpha=jnp.asarray(1.0), av_beta=jnp.asarray(2.0), c=jnp.full(p.n, 1500.0))


def _free_box():
    """A 14 x 14 lattice of water in a box without periodic edges (a linear field is not periodic)."""
    _, prep = box(n=14, overrides=["domain.periodic_x=false", "domain.periodic_y=false"])
    return prep


def _linear(prep, grad, seed=None):
    p = prep.built.particles
    x = np.asarray(p.x)
    if seed is not None:
        x = x + 0.2 * prep.built.model.dx * np.random.default_rng(seed).uniform(-1, 1, x.shape)
    return replace(p, x=jnp.asarray(x), v=jnp.asarray(x @ np.asarray(grad).T))


def test_the_viscosity_is_zero_for_separating_pairs_and_positive_for_approaching_ones(x64):
    _, prep = box(n=12)
    p = prep.built.particles
    p = replace(p, v=jnp.asarray(30.0 * np.random.default_rng(0).standard_normal(p.v.shape)))
    model, inp, pairs, st = pair_block(prep, p, **_coeffs(p))
    pi = np.asarray(av.artificial_viscosity(model, inp, pairs, (1, 1), st))
    mask, vx = np.asarray(st.mask), np.asarray(st.vx)
    assert np.all(pi[mask & (vx >= 0.0)] == 0.0)
    assert np.all(pi[mask & (vx < 0.0)] > 0.0)
    pij = pair_matrix(pairs, pi)  # symmetric in (i, j): its force m_i m_j Pi_ij grad_i W_ij is antisymmetric
    np.testing.assert_allclose(pij, pij.T, rtol=1e-12, atol=0.0)


def test_a_uniform_expansion_has_no_viscosity_and_a_compression_has_it_everywhere(x64):
    prep = _free_box()
    for grad, on in ((-GRAD, False), (GRAD, True)):
        p = _linear(prep, grad, seed=1)
        model, inp, pairs, st = pair_block(prep, p, **_coeffs(p))
        pi = np.asarray(av.artificial_viscosity(model, inp, pairs, (1, 1), st))
        real = np.asarray(st.mask) & (np.asarray(pairs.r2) > 0.0)
        assert np.all(pi[real] > 0.0) if on else np.all(pi == 0.0)


def test_the_reconstructed_viscosity_is_off_in_a_linear_field(x64):
    """With each particle's exact gradient G the linear parts cancel: v^_ij . x_ij = 0 up to round-off, against
    Monaghan's full term on the same compression."""
    prep = _free_box()
    p = _linear(prep, GRAD, seed=2)
    model = dataclasses.replace(prep.built.model, av_reconstruction=True)
    vgrad = jnp.broadcast_to(jnp.asarray(GRAD.reshape(4)), (p.n, 4))
    _, inp, pairs, st = pair_block(prep, p, model=model, vgrad=vgrad, **_coeffs(p))
    rec = np.asarray(av.artificial_viscosity(model, inp, pairs, (1, 1), st))
    plain = np.asarray(av.artificial_viscosity(prep.built.model, inp, pairs, (1, 1), st))
    assert plain.max() > 0.0 and np.abs(rec).max() < 1e-9 * plain.max()
    # where the two slopes disagree in sign (particle-scale noise) Phi = 0: Monaghan's approach, min(0, v_ij . x_ij)
    sign = jnp.where(jnp.arange(p.n) % 2 == 0, 1.0, -1.0)
    _, inp, _, _ = pair_block(prep, p, model=model, vgrad=vgrad * sign[:, None], **_coeffs(p))
    a, vx = np.asarray(av.approach(model, inp, pairs, (1, 1), st.vx)), np.asarray(st.vx)
    s = np.asarray(sign)
    opposite = np.asarray(st.mask) & (s[np.asarray(pairs.i)][:, None] != s[np.asarray(pairs.j)])
    assert opposite.sum() > 0 and np.all(vx[opposite] < 0.0)
    np.testing.assert_array_equal(a[opposite], np.minimum(vx, 0.0)[opposite])

def test_the_balsara_factor_scales_the_pair_by_its_mean(x64):
    _, prep = box(n=12)
    p = prep.built.particles
    p = replace(p, v=jnp.asarray(30.0 * np.random.default_rng(3).standard_normal(p.v.shape)))
    f = jnp.asarray(np.random.default_rng(4).uniform(0.0, 1.0, p.n))
    model = dataclasses.replace(prep.built.model, av_balsara=True)
    _, inp, pairs, st = pair_block(prep, p, model=model, balsara=f, **_coeffs(p))
    scaled = np.asarray(av.artificial_viscosity(model, inp, pairs, (1, 1), st))
    plain = np.asarray(av.artificial_viscosity(prep.built.model, inp, pairs, (1, 1), st))
    fi, fj = np.asarray(f)[np.asarray(pairs.i)][:, None], np.asarray(f)[np.asarray(pairs.j)]
    np.testing.assert_allclose(scaled, plain * 0.5 * (fi + fj), rtol=1e-12, atol=0.0)
