"""The reference configuration of a total-Lagrangian SPH body: neighbours, kernel and gradient weights.

Everything the TLSPH force needs that does not change in a run is built here once, in float64, from the
reference positions X (:func:`reference`). Shapes: N particles, K neighbour slots per particle (padded).

Discretisation (i: particle, j: its reference neighbours within the kernel support 2h, X_ij = X_j - X_i)
-------------------------------------------------------------------------------------------------------
* Reference volume                V0_i = m_i / rho0_i
* Reference kernel gradient       dW_ij = grad_{X_i} W(|X_i - X_j|, h) = F(r0) (X_i - X_j)
* Gradient correction (2x2)       B_i = M_i^-1,  M_i = sum_j V0_j X_ij (x) dW_ij
  (M_i is symmetric for a radial kernel, so B_i^T = B_i and either index order gives the same B_i).
* Gradient weights g_ij, fixed: grad f_i = sum_j (f_j - f_i) g_ij, of one of two orders:
    order 1 (Bonet & Lok 1999, as in SPHinXsys):  g_ij = V0_j B_i dW_ij, exact for linear fields (free
            surfaces too);
    order 2 (the default, :data:`DEFAULT_ORDER` = the scene's numerics.tl_gradient_order): weighted least
            squares of a quadratic (:func:`quadratic_weights`), exact for quadratic fields.
  In bending the displacement is quadratic; at a free surface the one-sided neighbourhood then makes the
  order-1 F miss O(h / H) of the outer fibres' strain (13 % at H/dx = 6, 7 % at 10, 4 % at 16), and the
  plate is too soft: the discrete energy of an imposed pure bending is 0.84, 0.93, 0.97 of the continuum's
  at H/dx = 6, 10, 16, against 0.972, 0.990, 0.996 with order 2 (the particle quadrature sum V0 y^2 itself).
* Reverse weights                 g_rev_ij = V0_j g_ji / V0_i, the weight of the pair seen from j (the
  momentum equation, awj_jax.total_lagrangian.accelerations).
* Material constants per particle: lambda = K - 2G/3, mu = G, K = rho0 c0^2 (the scene's linear EOS) and G
  the shear modulus, Young's modulus E = 9KG / (3K + G) and the longitudinal speed
  c_L = sqrt((K + 4G/3) / rho0).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial import cKDTree

from awj_jax.config import TL_GRADIENT_ORDER
from awj_jax.kernels import SUPPORT, get_kernel
from awj_jax.pytree import pytree_dataclass, static_field

# gradient weights: 1 = linear correction B (Bonet & Lok), 2 = quadratic least squares; the scene schema's default
DEFAULT_ORDER = TL_GRADIENT_ORDER


@pytree_dataclass
class Reference:
    """The fixed reference structure of a TLSPH body (built once, :func:`reference`).

    X        (N, 2)    reference positions [m]
    mass     (N,)      mass [kg/m]
    V0       (N,)      reference volume m / rho0 [m^2]
    rho0     (N,)      reference density [kg/m^3]
    lam, mu  (N,)      plane-strain Lame constants lambda = K - 2G/3, mu = G [Pa]
    young    (N,)      Young's modulus 9KG / (3K + G) [Pa] (hourglass control)
    c_long   (N,)      longitudinal wave speed sqrt((K + 4G/3) / rho0) [m/s]
    clamped  (N,)      bool: held at u = 0, v = 0
    nbr      (N, K)    int32 reference neighbours (padding: the particle itself)
    mask     (N, K)    bool, True on real neighbour slots
    Vn       (N, K)    V0 of the neighbour, 0 on padding [m^2]
    r0       (N, K)    reference distance |X_ij| (1 on padding) [m]
    W        (N, K)    W(|X_ij|, h), 0 on padding [1/m^2]
    Fr       (N, K)    kernel factor F(r0) = (1/r) dW/dr, 0 on padding [1/m^4]
    dW       (N, K, 2) reference kernel gradient grad_{X_i} W_ij = F(r0) (X_i - X_j), 0 on padding [1/m^3]
    B        (N, 2, 2) linear gradient correction M_i^-1 [-]
    g        (N, K, 2) gradient weights: grad f_i = sum_j (f_j - f_i) g_ij; order 1: g_ij = V0_j B_i dW_ij,
                       order 2: the quadratic least-squares weights (:func:`quadratic_weights`) [1/m]
    g_rev    (N, K, 2) V0_j g_ji / V0_i, the weight of the pair seen from j (0 on padding) [1/m]
    g_sum    (N, 2)    sum_j g_ij [1/m] (zero in the interior of a regular lattice)
    h        ()        smoothing length [m]
    order    static    1 or 2: the order of the polynomials the gradient weights reproduce exactly
    """

    X: jax.Array
    mass: jax.Array
    V0: jax.Array
    rho0: jax.Array
    lam: jax.Array
    mu: jax.Array
    young: jax.Array
    c_long: jax.Array
    clamped: jax.Array
    nbr: jax.Array
    mask: jax.Array
    Vn: jax.Array
    r0: jax.Array
    W: jax.Array
    Fr: jax.Array
    dW: jax.Array
    B: jax.Array
    g: jax.Array
    g_rev: jax.Array
    g_sum: jax.Array
    h: jax.Array
    order: int = static_field(default=DEFAULT_ORDER)

    @property
    def n(self) -> int:
        return self.X.shape[0]

def reference_neighbours(X: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Padded neighbour matrix of the points X (N, 2) within ``radius`` (self excluded), built once.

    Returns nbr (N, K) int32 (padding slots hold the row's own index) and mask (N, K) bool; K is the
    largest neighbour count.
    """
    X = np.asarray(X, dtype=np.float64)
    n = len(X)
    pairs = cKDTree(X).query_pairs(radius, output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    counts = np.bincount(i, minlength=n)
    k = max(int(counts.max()) if n else 0, 1)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(i)) - start[i]
    nbr = np.repeat(np.arange(n)[:, None], k, axis=1)
    mask = np.zeros((n, k), bool)
    nbr[i, slot] = j
    mask[i, slot] = True
    return nbr.astype(np.int32), mask


def reverse_slots(nbr: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """rev (N, K): for j = nbr[i, k] (a real slot), nbr[j, rev[i, k]] = i. Padding slots point at themselves."""
    n, k = nbr.shape
    rows = np.repeat(np.arange(n), k)
    flat = np.arange(n * k)
    real = mask.ravel()
    keys = (rows * n + nbr.ravel())[real]
    order = np.argsort(keys)
    keys, where = keys[order], flat[real][order]
    back = nbr.ravel() * n + rows  # the pair (j, i)
    pos = np.clip(np.searchsorted(keys, back), 0, len(keys) - 1)
    found = real & (keys[pos] == back)
    if not np.array_equal(found, real):
        raise ValueError("the reference neighbour list is not symmetric")
    return np.where(found, where[pos] % k, flat % k).reshape(n, k)


def correction_matrix(Xij: np.ndarray, Vn: np.ndarray, dW: np.ndarray) -> np.ndarray:
    """B_i = M_i^-1, M_i = sum_j V0_j X_ij (x) dW_ij, shape (N, 2, 2) (X_ij = X_j - X_i).

    Xij (N, K, 2); Vn (N, K) neighbour volumes (0 on padding); dW (N, K, 2) reference kernel gradients.
    """
    M = np.einsum("nk,nka,nkb->nab", Vn, Xij, dW)
    return np.linalg.inv(M)


def quadratic_weights(Xij: np.ndarray, Vn: np.ndarray, W: np.ndarray, h: float) -> np.ndarray:
    """Gradient weights g (N, K, 2) exact for quadratic fields: weighted least squares of a quadratic.

    With q = (dx, dy, dx^2, dx dy, dy^2) / (h, h, h^2, h^2, h^2) of X_ij = (dx, dy) and the weights
    w_ij = V0_j W_ij, the fit f_j - f_i ~ c . q_ij gives A_i c = sum_j w_ij q_ij (f_j - f_i),
    A_i = sum_j w_ij q_ij q_ij^T (5 x 5), so grad f_i = sum_j (f_j - f_i) g_ij with
    g_ij = w_ij (A_i^-1 q_ij)[:2] / h. A_i must be well conditioned: a one-sided neighbourhood (corner)
    needs at least 5 neighbours off one line (h_factor >= 1.2 on a square lattice).
    """
    s = Xij / h
    q = np.stack([s[..., 0], s[..., 1], s[..., 0] ** 2, s[..., 0] * s[..., 1], s[..., 1] ** 2], axis=-1)
    w = Vn * W
    A = np.einsum("nk,nka,nkb->nab", w, q, q)
    cond = np.linalg.cond(A)
    if not np.all(np.isfinite(cond)) or cond.max() > 1e10:
        i = int(np.argmax(np.where(np.isfinite(cond), cond, np.inf)))
        raise ValueError(f"quadratic gradient weights: particle {i} has too few neighbours for a quadratic fit "
                         f"(condition number {cond[i]:.3g}); raise discretisation.h_factor or use order 1")
    c = np.linalg.solve(A, np.swapaxes(q, 1, 2))  # (N, 5, K)
    return np.swapaxes(c[:, :2, :], 1, 2) * w[..., None] / h


def reference(X, mass, rho0, bulk, shear, clamped, kernel: str, h: float, order: int = DEFAULT_ORDER) -> Reference:
    """Build the :class:`Reference` of N particles (numpy or jax inputs; arrays in the dtype of X; the
    corrections are solved in float64).

    X (N, 2) [m]; mass (N,) [kg/m]; rho0, bulk K, shear G (N,) [kg/m^3, Pa, Pa]; clamped (N,) bool;
    kernel: name for awj_jax.kernels.get_kernel; h [m]; order: 1 (linear correction B) or 2 (quadratic
    weights, the default :data:`DEFAULT_ORDER`). Neighbours: all reference points within 2h.
    """
    if order not in (1, 2):
        raise ValueError(f"gradient order = {order}: must be 1 (linear correction) or 2 (quadratic)")
    dtype = jnp.asarray(X).dtype
    X64 = np.asarray(X, dtype=np.float64)
    kern = get_kernel(kernel)
    nbr, mask = reference_neighbours(X64, SUPPORT * h)
    rho0 = np.asarray(rho0, np.float64)
    V0 = np.asarray(mass, np.float64) / rho0
    xi_xj = X64[:, None, :] - X64[nbr]  # X_i - X_j
    r2 = np.sum(xi_xj * xi_xj, axis=-1)
    W = np.where(mask, np.asarray(kern.w(jnp.asarray(r2, dtype), h), np.float64), 0.0)
    Fr = np.where(mask, np.asarray(kern.grad_factor(jnp.asarray(r2, dtype), h), np.float64), 0.0)
    dW = Fr[..., None] * xi_xj
    Vn = np.where(mask, V0[nbr], 0.0)
    B = correction_matrix(-xi_xj, Vn, dW)
    if order == 1:
        g = Vn[..., None] * np.einsum("nab,nkb->nka", B, dW)
    else:
        g = quadratic_weights(-xi_xj, Vn, W, h)
    rev = reverse_slots(nbr, mask)
    g_rev = np.where(mask[..., None], Vn[..., None] * g[nbr, rev] / V0[:, None, None], 0.0)
    K = np.asarray(bulk, np.float64)
    G = np.asarray(shear, np.float64)

    def f(a):
        return jnp.asarray(a, dtype)

    return Reference(X=f(X64), mass=f(mass), V0=f(V0), rho0=f(rho0), lam=f(K - 2.0 * G / 3.0), mu=f(G),
                     young=f(9.0 * K * G / (3.0 * K + G)), c_long=f(np.sqrt((K + 4.0 * G / 3.0) / rho0)),
                     clamped=jnp.asarray(clamped, bool), nbr=jnp.asarray(nbr), mask=jnp.asarray(mask), Vn=f(Vn),
                     r0=f(np.where(mask, np.sqrt(r2), 1.0)), W=f(W), Fr=f(Fr), dW=f(dW), B=f(B), g=f(g),
                     g_rev=f(g_rev), g_sum=f(g.sum(axis=1)), h=f(h), order=int(order))
