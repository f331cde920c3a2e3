"""Neighbour search: a thin layer over ``jax_md.partition.neighbor_list``'s Dense lists.

The lists are jax-md's (its NeighborList, cell list and skin test); their build over the cell list is
:mod:`awj_jax.neighbour_build`'s, which gives the same lists bit for bit, cheaper.

* :class:`Domain` is the static box: lengths and which axes are periodic.
  Positions are relative to the box's lower corner.
* :class:`NeighbourSearch` allocates a Dense jax-md neighbour list outside
  ``jit`` and updates it inside the scan. The list carries a skin: it is
  rebuilt only when some particle has moved more than ``skin/2`` since the
  last build. ``nbrs.did_buffer_overflow`` records an overflow, which the
  runner turns into a reallocation and a rerun of the chunk.

Inactive particles (outflow, eroded) must not crowd the cells at the box
edge: with ``parking = N`` the grid box gets a parking strip beyond one
non-periodic side, and each inactive particle sits alone in its own parking
cell, a cell away from the domain, where it meets no one.

Thin domains: jax-md silently drops its cell list (and becomes O(N^2)) when a
box side is shorter than three cells. Non-periodic sides are padded here to at
least three cells (positions are clipped into the padded box, distances are
measured without wrap), and a periodic side that is too short is an error.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax_md import partition
from jax_md.partition import PartitionErrorCode

from awj_jax import neighbour_build

CELL_MARGIN = 3.05  # cells per side needed for jax-md to keep its cell list


def minimum_image(d, length: float, periodic: bool):
    """One component of a separation under the minimum-image convention: d - L round(d / L) along a periodic
    axis of length L [m], d itself along a bounded one. Any shape; the one place the convention is written."""
    return d - length * jnp.round(d / length) if periodic else d


@dataclasses.dataclass(frozen=True)
class Domain:
    """Static simulation box. ``box`` lengths [m]; ``periodic`` per axis."""

    box: tuple[float, float]
    periodic: tuple[bool, bool] = (False, False)

    def displacement(self, xa, xb):
        """Minimum-image x_a - x_b, shape (..., 2) (:func:`minimum_image` per axis)."""
        d = xa - xb
        return jnp.stack([minimum_image(d[..., a], self.box[a], self.periodic[a]) for a in (0, 1)], axis=-1)

    def wrap(self, x):
        """Map positions (N,2) back into the box along periodic axes."""
        box = jnp.asarray(self.box, dtype=x.dtype)
        return jnp.where(jnp.asarray(self.periodic), jnp.mod(x, box), x)

    def outside(self, x):
        """(N,) bool: particle outside the box along a non-periodic axis."""
        box = jnp.asarray(self.box, dtype=x.dtype)
        out = (x < 0.0) | (x >= box)
        return jnp.any(out & ~jnp.asarray(self.periodic), axis=-1)


@dataclasses.dataclass(frozen=True)
class NeighbourSearch:
    """Allocation and update of a Dense neighbour list for one domain.

    cutoff  interaction radius (kernel support 2h) [m]
    skin    extra radius; rebuild when a particle moved more than skin/2 [m]
    capacity_multiplier  head-room on allocation (jax-md's multiplier)
    parking  number of parking slots for inactive particles (N, or 0: none)
    """

    domain: Domain
    cutoff: float
    skin: float
    capacity_multiplier: float = 1.5
    parking: int = 0

    def __post_init__(self):
        cell = self.cutoff + self.skin
        for axis, (length, per) in enumerate(zip(self.domain.box, self.domain.periodic)):
            if per and length < CELL_MARGIN * cell:
                raise ValueError(
                    f"domain.periodic axis {axis}: length {length:.4g} m is shorter than "
                    f"{CELL_MARGIN} neighbour cells ({CELL_MARGIN * cell:.4g} m = {CELL_MARGIN} x "
                    f"(cutoff + skin)); widen the periodic direction"
                )

    @property
    def _parking_axis(self) -> int | None:
        if self.parking <= 0:
            return None
        free = [a for a in (1, 0) if not self.domain.periodic[a]]
        return free[0] if free else None  # fully periodic: nothing can leave

    def _padded_box(self) -> np.ndarray:
        cell = self.cutoff + self.skin
        return np.array([
            length if per else max(length, CELL_MARGIN * cell) * 1.0001
            for length, per in zip(self.domain.box, self.domain.periodic)
        ])

    def _parking_layout(self):
        """(axis, columns, strip start) of the parking lot."""
        axis = self._parking_axis
        cell = (self.cutoff + self.skin) * 1.0001
        box = self._padded_box()
        cols = max(1, int(box[1 - axis] // cell))
        return axis, cols, box[axis] + cell

    @property
    def grid_box(self) -> np.ndarray:
        """Box handed to jax-md: non-periodic sides padded to >= 3 cells, plus
        the parking strip if there is one."""
        box = self._padded_box()
        if self._parking_axis is not None:
            axis, cols, start = self._parking_layout()
            rows = -(-self.parking // cols)
            box[axis] = start + (rows + 1) * (self.cutoff + self.skin) * 1.0001
        return box

    @property
    def fns(self) -> partition.NeighborListFns:
        return _neighbour_fns(self)

    def grid_positions(self, x, active=None):
        """Positions as the cell list sees them: wrapped / clipped into its box,
        inactive particles (if ``active`` (N,) is given) in their parking cells."""
        x = self.domain.wrap(x)
        hi = jnp.asarray(self._padded_box(), dtype=x.dtype) * (1.0 - 1e-6)
        x = jnp.clip(x, 0.0, hi)
        if active is None or self._parking_axis is None:
            return x
        axis, cols, start = self._parking_layout()
        cell = (self.cutoff + self.skin) * 1.0001
        k = jnp.arange(x.shape[0])
        across = (k % cols + 0.5) * cell
        along = start + (k // cols + 0.5) * cell
        parked = jnp.stack([along, across] if axis == 0 else [across, along], axis=-1).astype(x.dtype)
        return jnp.where(active[:, None], x, parked)

    def allocate(self, x, extra_capacity: int = 0, active=None) -> partition.NeighborList:
        """Allocate a list for positions ``x`` (N,2). Not jit-able."""
        return self.fns.allocate(self.grid_positions(x, active), extra_capacity=extra_capacity)

    def update(self, x, nbrs, active=None):
        """Update inside jit; rebuilds only when the skin is exhausted."""
        return nbrs.update(self.grid_positions(x, active))

    def may_rebuild(self, xg, nbrs):
        """() bool: whether :meth:`update` at grid positions xg (N, 2) (:meth:`grid_positions`) may rebuild.

        jax-md rebuilds when some particle moved more than skin / 2 since the last build,
        |xg_i - x_ref_i|^2 > (skin / 2)^2; this tests against 0.99 of that bound, so it is true
        whenever jax-md's test is (a batch uses it to skip every member's rebuild at once).
        """
        d = jax.vmap(self.domain.displacement)(xg, nbrs.reference_position)
        return jnp.any(jnp.sum(d * d, axis=-1) > 0.99 * (0.5 * self.skin) ** 2)

    def rebuild(self, x, nbrs, max_occupancy: int | None = None, cell_capacity: int | None = None,
                active=None):
        """Force a rebuild at ``x``, optionally with new static capacities.

        Used to give every member of a batch the same capacities and to
        rebuild after particles were reordered.
        """
        changes = {}
        if max_occupancy is not None:
            k = int(max_occupancy)
            n = nbrs.idx.shape[0]
            # both branches of jax-md's rebuild-or-keep cond need the new width
            changes["idx"] = jnp.full((n, k), n, dtype=nbrs.idx.dtype)
            changes["max_occupancy"] = k
        if cell_capacity is not None and nbrs.cell_list_capacity is not None:
            changes["cell_list_capacity"] = int(cell_capacity)
        xg = self.grid_positions(x, active)
        far = xg + 0.5 * jnp.asarray(self.grid_box, dtype=xg.dtype)
        nbrs = dataclasses.replace(nbrs, reference_position=far, **changes)
        return nbrs.update(xg)

    def capacities(self, x, active=None) -> tuple[int, int]:
        """(list width, cell capacity) that a fresh allocation at x (N, 2) gives: the largest
        neighbour count and the fullest cell, each times ``capacity_multiplier``."""
        nb = self.allocate(x, 0, active)
        return int(nb.idx.shape[1]), int(nb.cell_list_capacity or 0)

    def regrown(self, nbrs, xs, actives=None) -> tuple[int, int]:
        """(list width, cell capacity) to reallocate with after ``nbrs`` overflowed.

        nbrs     the overflowed list, one or batched: its error code says which buffer overflowed
        xs       position arrays (N, 2) the new list must hold, e.g. a chunk's start and end
                 positions (end positions that are not finite are skipped)
        actives  matching (N,) bool arrays, or None

        Only the buffer that overflowed grows: the neighbour width (max neighbours per particle,
        the cost of every pair pass) or the cell capacity (max particles per cell, a cost of
        rebuilds only). It grows to what an allocation at each of ``xs`` asks and at least by an
        eighth, so a rerun that overflows again still makes progress. A cell overflow alone (a
        locally dense spot, as at a jet's impact) thus leaves the width alone.
        """
        actives = [None] * len(xs) if actives is None else actives
        code = int(np.bitwise_or.reduce(np.asarray(nbrs.error.code).ravel()))
        k, c = int(nbrs.idx.shape[-1]), int(nbrs.cell_list_capacity or 0)
        need = [self.capacities(x, a) for x, a in zip(xs, actives) if np.isfinite(np.asarray(x)).all()]
        k_need = max((n[0] for n in need), default=0)
        c_need = max((n[1] for n in need), default=0)
        neighbours = code & int(PartitionErrorCode.NEIGHBOR_LIST_OVERFLOW)
        cells = code & int(PartitionErrorCode.CELL_LIST_OVERFLOW)
        if neighbours or not cells:
            k = min(max(k_need, k + max(4, -(-k // 8))), max(int(nbrs.idx.shape[-2]) - 1, 1))
        if cells or not neighbours:
            c = max(c_need, c + max(2, -(-c // 8)))
        return k, c

    def sized(self, x, width: int = 0, cell_capacity: int = 0, active=None) -> partition.NeighborList:
        """A list at x (N, 2) at least ``width`` wide with cells holding at least ``cell_capacity``
        (each raised to what an allocation at x needs). Not jit-able."""
        nb = self.allocate(x, 0, active)
        k, c = max(int(width), nb.idx.shape[1]), max(int(cell_capacity), nb.cell_list_capacity or 0)
        if (k, c) == (nb.idx.shape[1], nb.cell_list_capacity or 0):
            return nb
        return self.rebuild(x, nb, max_occupancy=k, cell_capacity=c, active=active)

    def allocate_batch(self, xs, extra_capacity: int = 0, actives=None, width: int = 0, cell_capacity: int = 0):
        """Lists for a batch of position arrays xs (B, N, 2), stacked on axis 0.

        Every member gets the largest capacity any member needs (and at least
        ``width`` and ``cell_capacity``), and all share one set of static fields
        (jax-md closures), so the stack is a valid pytree for ``jax.vmap``.
        ``actives`` (B, N) bool parks inactive particles.
        """
        actives = [None] * len(xs) if actives is None else actives
        lists = [self.allocate(x, extra_capacity, a) for x, a in zip(xs, actives)]
        widest = max(lists, key=lambda nb: (nb.idx.shape[1], nb.cell_list_capacity or 0))
        k = max(widest.idx.shape[1], int(width))
        c = max(max(nb.cell_list_capacity or 0 for nb in lists), int(cell_capacity))
        members = [self.rebuild(x, widest, max_occupancy=k, cell_capacity=c, active=a) for x, a in zip(xs, actives)]
        return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *members)

    def cell_order(self, x) -> jax.Array:
        """Permutation (N,) that sorts particles by neighbour cell (row-major)."""
        cell = self.cutoff + self.skin
        xg = self.grid_positions(x)
        ij = jnp.floor(xg / cell).astype(jnp.int32)
        ncol = int(np.ceil(self.grid_box[0] / cell)) + 1
        return jnp.argsort(ij[:, 1] * ncol + ij[:, 0], stable=True)


@functools.cache
def _neighbour_fns(search: NeighbourSearch) -> partition.NeighborListFns:
    """The allocate/update pair for ``search`` (memoised per search, so the update closure is the same
    object between calls and jit caches hit): jax-md's Dense list with :mod:`awj_jax.neighbour_build`'s
    build over jax-md's cell list (the same lists, cheaper), or jax-md's own where no cell list fits."""
    domain = search.domain

    def disp(a, b, **unused):  # jax-md probes with keyword arguments such as t=
        return domain.displacement(a, b)

    def separation(dx, dy):
        return tuple(minimum_image(d, domain.box[a], domain.periodic[a]) for a, d in enumerate((dx, dy)))

    if neighbour_build.cell_list_fits(search.grid_box, search.cutoff, search.skin):
        return neighbour_build.neighbor_list_fns(disp, separation, search.grid_box, search.cutoff, search.skin,
                                                 search.capacity_multiplier)
    return partition.neighbor_list(
        disp,
        search.grid_box,
        r_cutoff=search.cutoff,
        dr_threshold=search.skin,
        capacity_multiplier=search.capacity_multiplier,
        format=partition.NeighborListFormat.Dense,
    )
