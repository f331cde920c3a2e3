"""Neighbour pairs in Dense layout: row i, column k -> neighbour j = idx[i, k].

Every pair quantity has shape (N, K). Padding entries (j == N) and pairs with
an inactive partner are masked out. Kernel gradients follow
``grad_i W_ij = F_ij x_ij`` with ``x_ij = x_i - x_j`` (minimum image).

Vector pair quantities are kept as separate x and y arrays of shape (N, K):
XLA on CPU vectorises those several times better than (N, K, 2) arrays.

Row blocks: :func:`map_rows` evaluates a row-local function over blocks of B
rows (``lax.map``), so the (B, K) intermediates stay in cache instead of
streaming (N, K) arrays through memory; with B = 0 it is one block. Results
do not depend on B beyond round-off (each row's sum is the same computation,
vectorised differently).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.neighbours import minimum_image
from awj_jax.pytree import pytree_dataclass


@pytree_dataclass
class Pairs:
    """Geometry of the neighbour pairs of a block of B rows (B = N: all).

    i       (B,) int     row particle index
    j       (B, K) int   neighbour index (clamped to a valid row where masked)
    mask    (B, K) bool  real pair, both partners active
    dx, dy  (B, K)       components of x_i - x_j [m]
    r2      (B, K)       |x_ij|^2 [m^2]
    f       (B, K)       (1/r) dW/dr [1/m^4], zero beyond the support
    """

    i: jax.Array
    j: jax.Array
    mask: jax.Array
    dx: jax.Array
    dy: jax.Array
    r2: jax.Array
    f: jax.Array

    def gather(self, a):
        """Neighbour values a[j] of a per-particle array (N,) -> (B, K)."""
        return a[self.j]

    def own(self, a):
        """Row values a[i] of a per-particle array (N, ...) -> (B, ...)."""
        return a[self.i]

    def diff(self, a):
        """a_i - a_j for a per-particle array (N,) -> (B, K)."""
        return a[self.i][:, None] - a[self.j]


def build_pairs(model, x, active, idx, rows) -> Pairs:
    """Pairs of rows ``rows`` (B,) with neighbour index ``idx`` (B, K); x (N,2), active (N,)."""
    n = x.shape[0]
    valid = idx < n
    j = jnp.where(valid, idx, 0)
    (lx, ly), (px, py) = model.domain.box, model.domain.periodic
    xi = x[rows]
    dx = minimum_image(xi[:, 0][:, None] - x[:, 0][j], lx, px)
    dy = minimum_image(xi[:, 1][:, None] - x[:, 1][j], ly, py)
    r2 = dx * dx + dy * dy
    mask = valid & active[rows][:, None] & active[j]
    f = model.kernel_fn.grad_factor(r2, model.h)
    return Pairs(i=rows, j=j, mask=mask, dx=dx, dy=dy, r2=r2, f=f)


def map_rows(block: int, fn, idx):
    """Apply ``fn(idx_block (B,K), rows (B,)) -> pytree of (B, ...)`` over all N rows.

    Returns the pytree with leading dimension N. ``block`` = 0 or >= N: one call;
    otherwise ceil(N / block) blocks of equal size (at most ``block`` rows).
    """
    n, k = idx.shape
    if block <= 0 or block >= n:
        return fn(idx, jnp.arange(n, dtype=idx.dtype))
    nb = -(-n // block)
    block = -(-n // nb)  # balanced blocks: at most nb - 1 padding rows
    pad = nb * block - n
    idx_b = jnp.concatenate([idx, jnp.full((pad, k), n, idx.dtype)]).reshape(nb, block, k)
    rows = jnp.minimum(jnp.arange(nb * block, dtype=idx.dtype), n - 1).reshape(nb, block)
    out = jax.lax.map(lambda a: fn(*a), (idx_b, rows))
    return jax.tree_util.tree_map(lambda a: a.reshape((nb * block,) + a.shape[2:])[:n], out)
