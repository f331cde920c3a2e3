"""The pair pass's composition (physics/pair_terms.py): the registered terms a model selects, added in order,
and the solids' velocity gradient, exact for a linear field once corrected by its moments."""

import dataclasses

import jax.numpy as jnp
import numpy as np
from helpers import pair_block
from scenes import periodic_box_toml

from awj_jax.config import parse_scene
from awj_jax.physics import gradients, pair_terms
from awj_jax.pytree import replace
from awj_jax.simulate import prepare

DX = 1e-4
GRAD = np.array([[3e4, -1.5e4], [7e3, 2e4]])  # [1/s]


def _solid(n=12, overrides=()):
    toml = periodic_box_toml(n=n, dx=DX, material="ti6al4v", role="solid")
    return prepare(parse_scene(toml, list(overrides)))


def _fields(p, seed):
    rng = np.random.default_rng(seed)
    rho2 = np.asarray(p.rho)[:, None] ** 2
    return dict(As=jnp.asarray(2e8 * rng.standard_normal((p.n, 3)) / rho2), R=jnp.zeros((p.n, 3)),
                as_exponent=jnp.asarray(4.0), Ap=jnp.asarray(3e8 * rng.standard_normal(p.n)) / p.rho**2,
                c=jnp.full(p.n, 5000.0), av_alpha=jnp.asarray(1.0), av_beta=jnp.asarray(1.0),
                mu=jnp.full(p.n, 1e-3), delta=jnp.asarray(0.1))


def test_the_pass_adds_the_selected_terms_in_their_order(x64):
    prep = _solid()
    p = prep.built.particles
    rng = np.random.default_rng(0)
    p = replace(p, x=p.x + jnp.asarray(0.2 * DX * rng.uniform(-1, 1, p.x.shape)),
                v=jnp.asarray(30.0 * rng.standard_normal(p.v.shape)))
    model = dataclasses.replace(prep.built.model, viscosity=True, density_diffusion=True, artificial_viscosity=True)
    _, inp, pairs, st = pair_block(prep, p, model=model, **_fields(p, 1))
    names = [t.name for t in pair_terms.TERMS if t.selected(model)]
    assert names == ["pressure and artificial viscosity", "solid stress", "Morris viscosity", "continuity",
                     "density diffusion"]
    out = pair_terms.pair_terms(model, inp, pairs, (1, 1))
    parts = [t.rates(model, inp, pairs, (1, 1), st) for t in pair_terms.TERMS]
    want = {"dvx": parts[0].dvx + parts[1].dvx + parts[2].dvx, "dvy": parts[0].dvy + parts[1].dvy + parts[2].dvy,
            "de": parts[0].de + parts[1].de + parts[2].de, "drho": parts[3].drho + parts[4].drho}
    for name, a in want.items():
        np.testing.assert_array_equal(np.asarray(getattr(out, name)), np.asarray(a))
    assert out.grad is not None and out.moment is None
    # summation density: no density term, a zero rate
    summed = dataclasses.replace(model, summation_density=True)
    assert [t.name for t in pair_terms.TERMS if t.selected(summed)] == names[:3]
    assert float(np.abs(np.asarray(pair_terms.pair_terms(summed, inp, pairs, (1, 1)).drho)).max()) == 0.0


def test_the_corrected_velocity_gradient_is_exact_for_a_linear_field(x64):
    """L M^-1 = grad v for v = G x on jiggled particles of a block with free edges (its edge rows included); the
    plain sum L is close to G inside the lattice only."""
    prep = _solid(14, ["domain.periodic_x=false", "domain.periodic_y=false", "numerics.gradient_correction=true"])
    p = prep.built.particles
    model = dataclasses.replace(prep.built.model, artificial_stress=False)
    x0 = np.asarray(p.x)
    for jitter in (0.0, 0.3):
        x = x0 + jitter * DX * np.random.default_rng(2).uniform(-0.5, 0.5, x0.shape)
        q = replace(p, x=jnp.asarray(x), v=jnp.asarray(x @ GRAD.T))
        _, inp, pairs, st = pair_block(prep, q, model=model, **_fields(q, 3))
        out = pair_terms.pair_terms(model, inp, pairs, (1, 1))
        assert out.moment is not None
        lxx, lxy, lyx, lyy = (np.asarray(a) for a in out.grad)
        plain = np.stack([np.stack([lxx, lxy], -1), np.stack([lyx, lyy], -1)], -2)
        corrected = np.asarray(gradients.apply_correction(jnp.asarray(plain), *out.moment))
        np.testing.assert_allclose(corrected, np.broadcast_to(GRAD, corrected.shape), rtol=0,
                                   atol=1e-9 * np.abs(GRAD).max())
        if jitter == 0.0:
            h = prep.scene.h
            inner = np.all((x > x0.min(0) + 3 * h) & (x < x0.max(0) - 3 * h), axis=1)
            assert np.abs(plain[inner] - GRAD).max() < 0.02 * np.abs(GRAD).max()
            assert np.abs(plain[~inner] - GRAD).max() > 0.2 * np.abs(GRAD).max()
            # on the regular lattice's interior the moments are the identity to the kernel's sum error
            m = np.stack([np.asarray(a) for a in pair_terms.correction_moments(model, pairs, st)], -1)
            np.testing.assert_allclose(m[inner], np.broadcast_to([1.0, 0.0, 0.0, 1.0], m[inner].shape), atol=0.02)
