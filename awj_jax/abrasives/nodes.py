"""Filling a grain with SPH nodes (source paper, section 3 and Fig. 5).

A placed grain (reference polygon rotated by theta about its centroid and
moved to x0) is represented by

* surface nodes on its edges: edge k of length L_k is cut into
  n_k = max(1, round(L_k / dx)) equal segments, so the spacing is ~dx and a
  node sits on every vertex. The outward unit normal at surface node k+1
  uses its two ring neighbours k and k+2 (source paper Fig. 5):

      n_{k+1} = (y_{k+2} - y_k, -(x_{k+2} - x_k)) / |x_{k+2} - x_k|

  (the + sign is outward for counter-clockwise vertices). Inside an edge it
  is the edge normal; on a vertex it is the direction between the two edge
  normals.
* interior nodes on the fluid's square lattice x = origin + (i, j) dx, kept
  where they lie deeper than ``margin`` dx inside every edge, so the grain's
  nodes line up with the fluid lattice around it.

Mass M = rho A (per unit depth) is an area partition of the polygon,
evaluated by quadrature on q x q sample points per lattice cell: a sample
point inside the polygon belongs to its lattice cell's node when that node is
an interior node, otherwise to the surface node nearest to its projection on
the nearest edge. Node k carries m_k = rho A a_k / sum(a), a_k the area it
collects, so interior nodes carry ~rho dx^2 and surface nodes the strip
between the surface and the first interior layer. The truncated lattice
leaves the nodes' centre of mass up to ~0.09 dx off the centroid; a linear
tilt puts it back exactly and keeps the masses positive:

    m_k <- c m_k (1 + a . r_k),   a = -(sum m r r^T)^-1 sum m r,   r = x - x_c,

with c restoring sum m_k = rho A (the tilt changes a mass by at most ~6 % for
a grain of height 10 dx, ~20 % at 4 dx).

Array shapes are static for a given (shape, dx): the interior candidates are
the (B, B) lattice points of a box of side 2 r_c + 2 dx around the centre,
padding slots have ``active = False`` and zero mass, so ``fill_grain``
runs under ``jit`` and ``vmap`` (over centres and angles of a layout).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from awj_jax.abrasives.geometry import GARNET_DENSITY, GrainShape, rotate
from awj_jax.pytree import pytree_dataclass

_INSIDE_TOL = 1e-3  # in units of dx: lattice points this close to the margin are left out


@pytree_dataclass
class GrainNodes:
    """SPH nodes of one grain (a leading batch axis may be added by ``vmap``).

    x       (n, 2) node position relative to the grain centroid [m], world orientation
    mass    (n,)   node mass per unit depth [kg/m]; 0 on padding slots
    surface (n,)   bool: node on the grain's surface
    normal  (n, 2) outward unit normal on surface nodes, 0 on interior and padding nodes
    active  (n,)   bool: False for padding slots (lattice candidates outside the grain)

    Surface nodes come first (``n_surface_nodes(shape, dx)`` of them, in ring
    order counter-clockwise from vertex 0), then the interior candidates.
    """

    x: jnp.ndarray
    mass: jnp.ndarray
    surface: jnp.ndarray
    normal: jnp.ndarray
    active: jnp.ndarray

    @property
    def n(self) -> int:
        return self.x.shape[-2]

    def compact(self) -> GrainNodes:
        """The active nodes only, as numpy arrays (set-up time, outside jit; unbatched)."""
        keep = np.asarray(self.active)
        return GrainNodes(
            x=np.asarray(self.x)[keep],
            mass=np.asarray(self.mass)[keep],
            surface=np.asarray(self.surface)[keep],
            normal=np.asarray(self.normal)[keep],
            active=keep[keep],
        )


def _surface_ring(shape: GrainShape, dx: float):
    """Reference-frame surface ring at spacing ~dx.

    Returns positions (S, 2), outward normals (S, 2), the number of segments
    of each edge (E,) and the ring index of each edge's first node (E,).
    """
    v = shape.array
    counts = np.maximum(1, np.rint(shape.edge_lengths / dx).astype(int))
    edge = np.repeat(np.arange(len(v)), counts)
    frac = np.concatenate([np.arange(c) / c for c in counts])
    w = np.roll(v, -1, axis=0)
    pos = v[edge] + frac[:, None] * (w[edge] - v[edge])
    chord = np.roll(pos, -1, axis=0) - np.roll(pos, 1, axis=0)  # x_{k+2} - x_k around node k+1
    normal = np.stack([chord[:, 1], -chord[:, 0]], axis=1) / np.linalg.norm(chord, axis=1, keepdims=True)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return pos, normal, counts, first


def n_surface_nodes(shape: GrainShape, dx: float) -> int:
    """Number of surface nodes of ``shape`` at spacing ~dx (independent of the orientation)."""
    return int(np.sum(np.maximum(1, np.rint(shape.edge_lengths / dx).astype(int))))


def lattice_box_size(shape: GrainShape, dx: float) -> int:
    """Side B of the (B, B) box of lattice candidates for the interior nodes."""
    return int(math.ceil(2.0 * shape.circumradius / dx)) + 2


def fill_grain(shape: GrainShape, centre, theta, dx: float, origin=(0.0, 0.0), rho=GARNET_DENSITY,
               margin: float = 0.6, quadrature: int = 8) -> GrainNodes:
    """SPH nodes of a grain placed at ``centre`` with orientation ``theta``.

    shape       GrainShape (static)
    centre      (2,) grain centroid [m]
    theta       () rotation [rad], counter-clockwise
    dx          lattice spacing [m] (static), the fluid particle spacing
    origin      (2,) a point of the fluid lattice [m]
    rho         grain density [kg/m^3] (garnet 4100 by default)
    margin      interior nodes lie deeper than margin*dx inside every edge (static)
    quadrature  q: the area partition samples q x q points per lattice cell (static)

    Returns GrainNodes with n = S + B^2 slots (S = n_surface_nodes, B = lattice_box_size).
    The active masses sum to rho * area and their centre of mass is the centroid. Two parts:
    :func:`grain_partition` (the nodes and the areas of the quadrature) and :func:`grain_masses`.
    """
    return grain_masses(shape, grain_partition(shape, centre, theta, dx, origin, margin, quadrature), rho)


def grain_partition(shape: GrainShape, centre, theta, dx: float, origin=(0.0, 0.0), margin: float = 0.6,
                    quadrature: int = 8) -> dict:
    """The geometry half of :func:`fill_grain`: {x_s (S, 2), normal_s (S, 2) surface nodes relative to the
    centroid and their outward normals, x_i (B^2, 2) interior candidates, inside (B^2,) the kept ones, a_s
    (S,), a_i (B^2,) the areas the quadrature gives each [m^2]}."""
    dtype = jnp.promote_types(jnp.asarray(centre).dtype, jnp.float32)
    centre = jnp.asarray(centre, dtype=dtype)
    theta = jnp.asarray(theta, dtype=dtype)
    origin = jnp.asarray(origin, dtype=dtype)
    v = jnp.asarray(shape.array, dtype=dtype)
    en = jnp.asarray(shape.outward_normals, dtype=dtype)
    offset = jnp.sum(v * en, axis=1)  # (E,) edge e is {p : p . n_e = offset_e}

    def heights(p_ref):  # (..., 2) reference frame -> (..., E) signed distance outside each edge
        return jnp.einsum("...d,ed->...e", p_ref, en) - offset

    # Surface ring: static in the reference frame, rotated into place.
    pos_s, nrm_s, counts, first_node = _surface_ring(shape, dx)
    n_s = pos_s.shape[0]
    x_s = rotate(jnp.asarray(pos_s, dtype=dtype), theta)
    normal_s = rotate(jnp.asarray(nrm_s, dtype=dtype), theta)

    # Interior: lattice points of a box around the centre, kept inside the polygon shrunk by margin*dx.
    b = lattice_box_size(shape, dx)
    corner = jnp.floor((centre - shape.circumradius - origin) / dx)  # (2,) lattice index of the box corner
    ij = jnp.stack(jnp.meshgrid(jnp.arange(b), jnp.arange(b), indexing="ij"), axis=-1).reshape(-1, 2)
    x_i = origin + (corner + ij.astype(dtype)) * dx - centre  # (B^2, 2) relative to the centroid
    inside = jnp.max(heights(rotate(x_i, -theta)), axis=1) < -(margin + _INSIDE_TOL) * dx

    # Area partition by quadrature: q x q sample points in every lattice cell. A point inside the
    # polygon belongs to its cell's node if that node is an interior node, otherwise to the surface
    # node nearest to its projection on the nearest edge.
    q = quadrature
    sub = (np.arange(q) + 0.5) / q - 0.5
    sub = jnp.asarray(np.stack(np.meshgrid(sub, sub, indexing="ij"), axis=-1).reshape(-1, 2), dtype=dtype)
    pts = rotate(x_i[:, None, :] + sub[None, :, :] * dx, -theta)  # (B^2, q^2, 2) reference frame
    h = heights(pts)  # (B^2, q^2, E)
    in_poly = jnp.max(h, axis=-1) <= 0.0
    edge = jnp.argmax(h, axis=-1)  # nearest edge of an inside point
    vs = v[edge]
    tangent = jnp.roll(v, -1, axis=0)[edge] - vs
    u = jnp.clip(jnp.sum((pts - vs) * tangent, axis=-1) / jnp.sum(tangent**2, axis=-1), 0.0, 1.0)
    counts_j = jnp.asarray(counts)
    node = (jnp.asarray(first_node)[edge] + jnp.rint(u * counts_j[edge]).astype(jnp.int32)) % n_s
    to_surface = in_poly & ~inside[:, None]
    cell = (dx / q) ** 2
    a_i = jnp.sum(in_poly & inside[:, None], axis=1) * cell  # (B^2,) [m^2]
    a_s = jnp.zeros(n_s, dtype).at[node.reshape(-1)].add(jnp.where(to_surface, cell, 0.0).reshape(-1))
    return {"x_s": x_s, "normal_s": normal_s, "x_i": x_i, "inside": inside, "a_s": a_s, "a_i": a_i}


def grain_masses(shape: GrainShape, part: dict, rho=GARNET_DENSITY) -> GrainNodes:
    """The mass half of :func:`fill_grain`: node masses from the areas of ``part`` (:func:`grain_partition`)."""
    x_s, normal_s, x_i, inside, a_s, a_i = (part[k] for k in ("x_s", "normal_s", "x_i", "inside", "a_s", "a_i"))
    dtype, n_s, n_int = x_s.dtype, x_s.shape[0], x_i.shape[0]
    total = jnp.sum(a_i) + jnp.sum(a_s)  # the quadrature estimate of the area
    m_i = rho * shape.area * a_i / total
    m_s = rho * shape.area * a_s / total
    # Centre of mass onto the centroid: m_k <- c m_k (1 + a . r_k), with a (2,) from the 2x2 system
    # sum m_k (1 + a . r_k) r_k = 0 and c restoring the total (a linear tilt of a few per cent).
    m = jnp.concatenate([m_s, m_i])
    r = jnp.concatenate([x_s, x_i], axis=0)
    second = jnp.einsum("k,ki,kj->ij", m, r, r)
    a = -jnp.linalg.solve(second, jnp.sum(m[:, None] * r, axis=0))
    m = m * (1.0 + r @ a)
    m = m * (rho * shape.area / jnp.sum(m))
    return GrainNodes(
        x=jnp.concatenate([x_s, x_i], axis=0),
        mass=m,
        surface=jnp.concatenate([jnp.ones(n_s, bool), jnp.zeros(n_int, bool)]),
        normal=jnp.concatenate([normal_s, jnp.zeros((n_int, 2), dtype)], axis=0),
        active=jnp.concatenate([jnp.ones(n_s, bool), inside]),
    )
