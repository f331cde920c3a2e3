"""First-order (linear) gradient correction of SPH: the moment sums, their inverse and the corrected gradient.

    M_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij,   L_i M_i^-1

with L_i = sum_j V_j (f_j - f_i) (x) grad_i W_ij the plain SPH gradient of a field f: the kernel gradient
renormalised by M_i^-1 (Randles & Libersky 1996; Bonet & Lok 1999) makes the gradient exact for any linear
field, also near free surfaces and on disordered particles. The strain rate and spin of the solids follow
from the corrected velocity gradient as eps_dot = (L + L^T)/2 and Omega = (L - L^T)/2.

The velocity gradients of the project take their plain sums L from :func:`gradient_sums`, in the pair pass
(physics/pair_terms.py, corrected in physics/fluid.py) and in the pre-passes
(:func:`awj_jax.physics.pair_state.velocity_gradient_sums`: physics/balsara.py, av_reconstruction.py), and
their correction from the three functions below, which the corrected stress force's pre-pass
(physics/force_correction.py) shares.
"""

from __future__ import annotations

import jax.numpy as jnp


def gradient_sums(vol, du, dw, pairs):
    """(lxx, lxy, lyx, lyy), each (B,): the plain SPH velocity gradient L_ab = sum_j V_j (v_j - v_i)_a grad_i W_ij,b
    of one block, with the areas ``vol`` (B, K) (zero on the pairs that do not count) and the velocity
    differences (du, dw) = v_i - v_j (B, K) each (a mirror image's velocity reflected)."""
    gx, gy = pairs.f * pairs.dx, pairs.f * pairs.dy
    return (jnp.sum(-vol * du * gx, axis=1), jnp.sum(-vol * du * gy, axis=1),
            jnp.sum(-vol * dw * gx, axis=1), jnp.sum(-vol * dw * gy, axis=1))


def moment_sums(vol, pairs):
    """(mxx, mxy, myx, myy), each (B,): the correction moments M[a, b] = sum_j V_j (x_j - x_i)_a grad_i W_ij,b
    of one block's pairs, with the areas ``vol`` (B, K) (zero on the pairs that do not count; the pairs may be
    mirror images: their dx, dy are). The one sum that the pair pass (``gradient_correction``) and the
    corrected force's pre-pass (physics/force_correction.py) share."""
    gx, gy = pairs.f * pairs.dx, pairs.f * pairs.dy
    return (jnp.sum(-vol * pairs.dx * gx, axis=1), jnp.sum(-vol * pairs.dx * gy, axis=1),
            jnp.sum(-vol * pairs.dy * gx, axis=1), jnp.sum(-vol * pairs.dy * gy, axis=1))


def apply_correction(grad, mxx, mxy, myx, myy):
    """L M^-1 for gradients grad (B, 2, 2) and the moment sums M = sum_j V_j (x_j - x_i) (x) grad_i W_ij,
    given by components (B,) each; rows with a degenerate M (isolated particle) stay uncorrected."""
    return grad @ inverse_moment(mxx, mxy, myx, myy, grad.dtype)


def inverse_moment(mxx, mxy, myx, myy, dtype):
    """M^-1 (B, 2, 2) of the moment sums M[a, b] = sum_j V_j (x_j - x_i)_a grad_i W_ij,b (components (B,)
    each); the identity where M is degenerate (an isolated or few-neighbour particle: plain gradient).

    The corrected kernel gradient is M^-T grad_i W_ij: sum_j V_j (f_j - f_i) M^-T grad_i W_ij is exact
    for any linear f."""
    det = mxx * myy - mxy * myx
    ok = jnp.abs(det) > 1e-6 * (mxx * mxx + myy * myy + 1e-300)
    inv_det = jnp.where(ok, 1.0 / jnp.where(ok, det, 1.0), 0.0)
    minv = jnp.stack([jnp.stack([myy, -mxy], -1), jnp.stack([-myx, mxx], -1)], -2) * inv_det[:, None, None]
    return jnp.where(ok[:, None, None], minv, jnp.eye(2, dtype=dtype))
