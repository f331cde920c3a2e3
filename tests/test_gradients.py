"""Gradient correction (physics/gradients.py): the moment sums M, their inverse and the corrected gradient L M^-1.

The project's velocity gradient (physics/av_reconstruction.velocity_gradient, exact for a linear field on
regular and disordered particles) is tested in tests/test_av_reconstruction.py, the pair pass's in
tests/test_pair_terms.py; here the four functions that they and the corrected stress force share: the plain
sums L (gradient_sums) and M, M^-1 and L M^-1."""

import jax.numpy as jnp
import numpy as np
from helpers import box

from awj_jax.physics.gradients import apply_correction, gradient_sums, inverse_moment, moment_sums
from awj_jax.physics.pairs import build_pairs

GRAD = np.array([[3.0, -1.5], [0.7, 2.0]])


def _plain_gradient_and_moments(prep, jitter, seed=0):
    """(x, plain SPH gradient L (N, 2, 2), moment sums M) of v = GRAD x on the box's particles moved by up to
    +-jitter/2 dx: L = sum_j V_j (v_j - v_i) (x) grad_i W_ij, V_j = m_j / rho_j."""
    p = prep.built.particles
    rng = np.random.default_rng(seed)
    x = np.asarray(p.x) + jitter * prep.scene.discretisation.dx * rng.uniform(-0.5, 0.5, p.x.shape)
    v = jnp.asarray(x @ GRAD.T)
    x = jnp.asarray(x)
    pairs = build_pairs(prep.built.model, x, p.interacting, prep.runner.search.allocate(x).idx, jnp.arange(p.n))
    vol = jnp.where(pairs.mask, pairs.gather(p.mass / p.rho), 0.0)
    lxx, lxy, lyx, lyy = gradient_sums(vol, pairs.diff(v[:, 0]), pairs.diff(v[:, 1]), pairs)
    grad = jnp.stack([jnp.stack([lxx, lxy], -1), jnp.stack([lyx, lyy], -1)], -2)
    return np.asarray(x), grad, moment_sums(vol, pairs)


def test_the_corrected_gradient_is_exact_for_a_linear_field_on_disordered_particles(x64):
    # A non-periodic box: the linear field is not periodic, and its edge rows check the correction
    scene, prep = box(n=16, overrides=["domain.periodic_x=false", "domain.periodic_y=false"])
    _, grad, moments = _plain_gradient_and_moments(prep, jitter=0.3)
    lc = np.asarray(apply_correction(grad, *moments))
    np.testing.assert_allclose(lc, np.broadcast_to(GRAD, lc.shape), rtol=1e-9, atol=1e-9)
    # the plain SPH gradient is close in the interior of a regular lattice, wrong at the edges
    x, l0, _ = _plain_gradient_and_moments(prep, jitter=0.0)
    l0 = np.asarray(l0)
    L = 16 * scene.discretisation.dx
    inner = np.all((x > 3 * scene.h) & (x < L - 3 * scene.h), axis=1)
    assert np.abs(l0[inner] - GRAD).max() < 0.02 * np.abs(GRAD).max()
    assert np.abs(l0[~inner] - GRAD).max() > 0.2 * np.abs(GRAD).max()


def test_the_inverse_moment_inverts_and_leaves_a_degenerate_row_uncorrected(x64):
    """M^-1 M = I where M is regular; the identity (the plain gradient) for an isolated particle (M = 0) and
    for a particle whose neighbours lie on one line (M of rank 1)."""
    m = np.array([[2.0, 0.3, -0.4, 1.5],  # (mxx, mxy, myx, myy)
                  [0.0, 0.0, 0.0, 0.0],
                  [1.0, 2.0, 0.5, 1.0]])  # det = 1 - 1 = 0
    minv = np.asarray(inverse_moment(*jnp.asarray(m.T), jnp.float64))
    np.testing.assert_allclose(minv[0] @ m[0].reshape(2, 2), np.eye(2), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(minv[1:], np.broadcast_to(np.eye(2), (2, 2, 2)))
    grad = jnp.asarray(np.arange(12.0).reshape(3, 2, 2))
    out = np.asarray(apply_correction(grad, *jnp.asarray(m.T)))
    np.testing.assert_allclose(out[0], np.asarray(grad[0]) @ minv[0], rtol=1e-14)
    np.testing.assert_array_equal(out[1:], np.asarray(grad[1:]))
