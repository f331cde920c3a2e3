"""Mirror planes: ghost images of the real particles across x = 0 and/or y = 0 (docs/physics.md, mirror planes).

A mirror plane at x = 0 (the axis in r-z) and/or y = 0 of the state coordinates acts through ghost images
of the real particles: the ghost of j is at x'_j = (sx x_j, sy y_j) for the reflection signs
refl = (sx, sy) (``model.reflections``: -1 on a mirrored axis), so the separation of row i from the ghost is

    x_ij' = (x_i - sx x_j, y_i - sy y_j),   e.g. dx = x_i + x_j across x = 0,

and a particle on the plane is its own image. A ghost x'_j of a particle j on the same side of the plane
is never nearer to i than j itself, so the ghost pairs are a subset of the real neighbour list (plus each
particle's own image) and need no list of their own. Ghosts carry the mirrored velocity and shear stress:
a pair term reads ``refl`` and gives a vector partner quantity the sign of its axis, a shear quantity the
product sx sy (density, energy and the other stress components are even). With both planes there is also
the doubly mirrored image.

The axis ghosts of r-z enter with positive mass; physics/fluid.py documents what that does near the axis.

:func:`pair_pass` is the pass over all rows that the pair pass of physics/fluid.py and its pre-passes
(physics/balsara.py, av_reconstruction.py, density_gradient.py, force_correction.py) share: the row sums of
a term over the real pairs and the mirror images, block by block.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.neighbours import minimum_image
from awj_jax.physics import pair_inputs
from awj_jax.physics.pairs import Pairs, map_rows


def mirror(model, x, pairs: Pairs, refl) -> Pairs:
    """Pairs with partner j replaced by its mirror image across the planes x = 0 (sx < 0) / y = 0 (sy < 0).

    x (N, 2) positions; pairs: a block of B rows, (B, K) pair arrays; refl = (sx, sy) signs. An axis that
    is not mirrored keeps the minimum-image separation. Returns Pairs with the ghosts' dx, dy, r2 and
    kernel-gradient factor f (same i, j, mask).
    """
    sx, sy = refl
    (lx, ly), (px, py) = model.domain.box, model.domain.periodic
    xi, yi = x[:, 0][pairs.i][:, None], x[:, 1][pairs.i][:, None]
    xj, yj = x[:, 0][pairs.j], x[:, 1][pairs.j]  # (B, K) each: component arrays vectorise well on CPU
    dx = xi + xj if sx < 0 else minimum_image(xi - xj, lx, px)
    dy = yi + yj if sy < 0 else minimum_image(yi - yj, ly, py)
    r2 = dx * dx + dy * dy
    return Pairs(i=pairs.i, j=pairs.j, mask=pairs.mask, dx=dx, dy=dy, r2=r2,
                 f=model.kernel_fn.grad_factor(r2, model.h))


def with_mirrors(model, x, pairs, rows, pairs_of, terms):
    """Row sums ``terms(pairs, refl)`` (a pytree of (B,) arrays) plus those of the mirror images.

    x (N, 2) positions; pairs: the real pairs of rows ``rows`` (B,); pairs_of(idx_b, rows) builds the pairs
    of rows with a (B, K) index (here the (B, 1) own image); terms(pairs, refl) -> pytree of (B,) row sums.
    Each reflection of ``model.reflections`` adds the sums over the mirrored neighbours and the own image.
    A ghost is at least as far from row i as i is from the plane: blocks of rows (sorted by cell) with
    no row within the kernel support of the plane skip the mirrored pass.
    """
    out = terms(pairs, (1, 1))
    zeros = pair_inputs.zeros_like(out)
    for refl in model.reflections:
        def mirrored(_, refl=refl):
            acc = zeros
            for pr in (pairs, pairs_of(rows[:, None], rows)):  # mirrored neighbours, and the own image
                acc = pair_inputs.add(acc, terms(mirror(model, x, pr, refl), refl))
            return acc

        xr = x[rows]
        near = jnp.ones((), bool)
        for axis in (0, 1):
            if refl[axis] < 0:
                near = near & jnp.any(xr[:, axis] < model.cutoff)
        out = pair_inputs.add(out, jax.lax.cond(near, mirrored, lambda _: zeros, None))
    return out


def pair_pass(model, x, idx, pairs_of, terms, real=None):
    """Row sums of ``terms`` over every row, mirror images included: a pytree of (N,) (or (N, ...)) arrays.

    x (N, 2) positions; idx (N, K) Dense neighbour index; pairs_of(idx_b, rows) -> the Pairs of a block of
    rows; terms(pairs, refl) -> pytree of (B,) row sums of one block (:func:`with_mirrors`). The rows run in
    blocks of ``model.row_block`` (:func:`~awj_jax.physics.pairs.map_rows`). ``real(pairs)``, if given, is
    a second row-local function of the real pairs only (no mirror images; the shifting), evaluated in the
    same blocks: the pass then returns (sums of terms, sums of real).
    """
    def block(idx_b, rows):
        pairs = pairs_of(idx_b, rows)
        out = with_mirrors(model, x, pairs, rows, pairs_of, terms)
        return out if real is None else (out, real(pairs))

    return map_rows(model.row_block, block, idx)
