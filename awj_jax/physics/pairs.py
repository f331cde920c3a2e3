"""Neighbour pairs in Dense layout: row i, column k -> neighbour j = idx[i, k].

Every pair quantity has shape (N, K). Padding entries (j == N) and pairs with
an inactive partner are masked out. Kernel gradients follow
``grad_i W_ij = F_ij x_ij`` with ``x_ij = x_i - x_j`` (minimum image).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.pytree import pytree_dataclass


@pytree_dataclass
class Pairs:
    """Geometry of the neighbour pairs.

    j      (N, K) int   neighbour index (clamped to a valid row where masked)
    mask   (N, K) bool  real pair, both partners active
    xij    (N, K, 2)    x_i - x_j [m]
    r2     (N, K)       |x_ij|^2 [m^2]
    f      (N, K)       (1/r) dW/dr [1/m^4]
    """

    j: jax.Array
    mask: jax.Array
    xij: jax.Array
    r2: jax.Array
    f: jax.Array

    def gather(self, a):
        """Neighbour values a[j], shape (N, K, ...)."""
        return a[self.j]

    def sum(self, a):
        """Masked sum over neighbours of a (N, K, ...) -> (N, ...)."""
        m = self.mask.reshape(self.mask.shape + (1,) * (a.ndim - 2))
        return jnp.sum(jnp.where(m, a, 0.0), axis=1)


def build_pairs(model, x, active, idx) -> Pairs:
    """Pairs from positions (N,2), active (N,) and a Dense neighbour index (N,K)."""
    n = x.shape[0]
    valid = idx < n
    j = jnp.where(valid, idx, 0)
    xij = model.domain.displacement(x[:, None, :], x[j])
    r2 = jnp.sum(xij * xij, axis=-1)
    mask = valid & active[:, None] & active[j] & (r2 < model.cutoff**2)
    f = model.kernel_fn.grad_factor(r2, model.h)
    return Pairs(j=j, mask=mask, xij=xij, r2=r2, f=f)
