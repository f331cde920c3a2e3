"""SPH velocity gradient, with optional first-order (linear) correction.

    L_i = (dv/dx)_i = sum_j V_j (v_j - v_i) (x) grad_i W_ij,   V_j = m_j / rho_j

i.e. L_i[a, b] = dv_a/dx_b. With ``corrected=True`` the kernel gradient is
renormalised by the matrix B_i = [sum_j V_j (x_j - x_i) (x) grad_i W_ij]^-1
(Randles & Libersky 1996; Bonet & Lok 1999), which makes the gradient exact
for any linear velocity field, also near free surfaces and on disordered
particles. The strain rate and spin used by solids later follow as
eps_dot = (L + L^T)/2 and Omega = (L - L^T)/2.
"""

from __future__ import annotations

import jax.numpy as jnp

from awj_jax.physics.pairs import build_pairs, map_rows


def _block_gradient(parts, pairs, corrected: bool):
    mask = pairs.mask & pairs.own(parts.moving)[:, None]
    vol = jnp.where(mask, pairs.gather(parts.mass / parts.rho), 0.0)
    gx, gy = pairs.f * pairs.dx, pairs.f * pairs.dy  # grad_i W_ij components
    du = -pairs.diff(parts.v[:, 0])  # v_j - v_i
    dw = -pairs.diff(parts.v[:, 1])
    lxx = jnp.sum(vol * du * gx, axis=1)
    lxy = jnp.sum(vol * du * gy, axis=1)
    lyx = jnp.sum(vol * dw * gx, axis=1)
    lyy = jnp.sum(vol * dw * gy, axis=1)
    grad = jnp.stack([jnp.stack([lxx, lxy], -1), jnp.stack([lyx, lyy], -1)], -2)  # (B, 2, 2)
    if not corrected:
        return grad
    # M = sum_j V_j (x_j - x_i) (x) grad_i W_ij ; the corrected gradient is L M^-1
    mxx = jnp.sum(vol * -pairs.dx * gx, axis=1)
    mxy = jnp.sum(vol * -pairs.dx * gy, axis=1)
    myx = jnp.sum(vol * -pairs.dy * gx, axis=1)
    myy = jnp.sum(vol * -pairs.dy * gy, axis=1)
    return apply_correction(grad, mxx, mxy, myx, myy)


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


def velocity_gradient(model, parts, idx, corrected: bool = False):
    """Velocity gradient L (N, 2, 2), L[i, a, b] = dv_a/dx_b at particle i; zero for non-moving rows."""

    def block(idx_b, rows):
        return _block_gradient(parts, build_pairs(model, parts.x, parts.interacting, idx_b, rows), corrected)

    return map_rows(model.row_block, block, idx)
