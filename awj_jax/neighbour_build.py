"""Dense neighbour-list build over jax-md's cell list: one distance pass and a bit-select compaction.

Same list as ``jax_md.partition.neighbor_list(..., format=Dense)`` (jax-md 0.2.29) with a cell list and
``mask_self``: the same neighbours in the same order within each row, padding N, the same width, occupancy,
overflow bits and error code, bit for bit. The cell list stays jax-md's (``partition.cell_list``); what is
replaced is the candidate and prune stage.

The rule. With the cell list's id buffer ``ids`` (cells, C) (empty slot = N), its position buffer and each
particle's cell (ix, iy), particle i's candidates are the C slots of each of the 9 cells
(ix + sx, iy + sy) mod (nx, ny), shifts in jax-md's order sx, sy = -1, 0, 1 with sy fastest. Candidate
j = ids[c, t] is a neighbour of i when

    j < N,  j != i,  |x_i - x_j|^2 < (cutoff + skin)^2   (the squared minimum-image distance, float)

and row i of the list holds i's neighbours in candidate order (shift, then slot), padded with N to the
width min(max_occupancy, 9 C). occupancy = the largest neighbour count (also of rows cut at the width);
a count above max_occupancy sets NEIGHBOR_LIST_OVERFLOW, a cell holding more than C sets CELL_LIST_OVERFLOW.

How. jax-md gathers the (N, 9C) candidate ids and positions, computes the distances, gathers the positions
again and computes the same distances a second time, then compacts each row with a cumsum and an (N, 9C)
scatter. Here the distance is computed once, on x and y apart; each (particle, cell) gives one word of C
mask bits (cells of more than 32 slots give several words: "segments" of <= 32 slots), and output column k
of row i is found without a scatter: the segment holding i's k-th neighbour from the segment counts'
prefix (popcounts), then the bit within the word by a 5-step popcount bisection, then one (N, width)
gather from the id buffer. One pass gives jax-md's mask because its two passes compute the same float
from the same operands (the position buffer holds position[id] bit for bit, and dx*dx + dy*dy is
``square_distance``'s sum of two squares); the tests compare the lists with jax-md's.

Measured (CPU, float32, least of 9 calls in one process, the two alternating from the same state): a forced
rebuild (``NeighbourSearch.rebuild``: grid positions, cell list, candidates, prune)

    scene                        N      width  C    jax-md                         this module
    cutting (2 chunks warm)      4226   41     15   41 ms: cell list 0.9,           3.1 ms: cell list 1.0,
                                                    candidates 19, prune 24         mask 1.1, compaction 1.3
                                                    (distances 17, cumsum 4,
                                                    scatter 3)
    Taylor-Green 40k (1 chunk)   40000  46     20   520-680 ms: cell list 7.5,      28 ms: cell list 7.3,
                                                    candidates 287, prune 372       mask 5.8, compaction 16
                                                    (distances 264, cumsum 75,
                                                    scatter 76)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
from jax import lax
from jax_md import partition, space, util

SEGMENT_BITS = 32  # mask bits per word (uint32)


def candidate_cells(particle_cell, cells_per_side: tuple[int, int]):
    """(N, 9) int32 flat cell index c = cx + cy * nx of the 9 cells around each particle.

    particle_cell   (N, 2) int32 (ix, iy), the cell list's ``particle_cell_id``
    cells_per_side  (nx, ny)
    Shifts in jax-md's order: (sx, sy) for sx in -1, 0, 1 for sy in -1, 0, 1, wrapped mod (nx, ny).
    """
    nx, ny = cells_per_side
    ix, iy = particle_cell[:, 0], particle_cell[:, 1]
    return jnp.stack([jnp.mod(ix + sx, nx) + jnp.mod(iy + sy, ny) * nx
                      for sx in (-1, 0, 1) for sy in (-1, 0, 1)], axis=1)


def neighbour_mask(position, cells, ids, cell_position, cutoff_sq, separation: Callable):
    """(N, 9, C) bool: slot t of candidate cell s holds a neighbour of particle i.

    position       (N, 2) positions the cell list was built from
    cells          (N, 9) candidate cells (:func:`candidate_cells`)
    ids            (cells, C) int32 particle ids per cell slot, N where empty
    cell_position  (cells, C, 2) their positions
    separation     (dx, dy) -> (dx, dy): raw coordinate differences to minimum-image ones
    Rule: j = ids[c, t] < N, j != i and dx^2 + dy^2 < cutoff_sq with (dx, dy) = separation(x_i - x_j).
    """
    n = position.shape[0]
    cand = ids[cells]  # (N, 9, C)
    dx, dy = separation(position[:, 0, None, None] - cell_position[..., 0][cells],
                        position[:, 1, None, None] - cell_position[..., 1][cells])
    r2 = dx * dx + dy * dy
    return (r2 < cutoff_sq) & (cand < n) & (cand != jnp.arange(n, dtype=cand.dtype)[:, None, None])


def compact(mask, cells, ids, width: int):
    """Rows of the neighbour list from the mask: (idx (N, width) int32, occupancy () int32).

    mask   (N, 9, C) bool (:func:`neighbour_mask`); cells (N, 9); ids (cells, C)
    idx[i, k] is the id of i's k-th neighbour in candidate order (cell, then slot), N past i's count;
    occupancy is the largest count. Each (i, cell) row of C slots is cut into W = ceil(C / 32) segments
    of B <= 32 slots, each packed into a uint32 word; the segment of the k-th neighbour is the one whose
    prefix of popcounts P_s <= k < P_{s+1}, and its bit the (k - P_s)-th set bit (popcount bisection).
    """
    n, n_cells, c = mask.shape
    b = min(c, SEGMENT_BITS)
    w = math.ceil(c / b)
    if w * b != c:
        mask = jnp.pad(mask, ((0, 0), (0, 0), (0, w * b - c)))
    bits = jnp.sum(mask.reshape(n, n_cells * w, b).astype(jnp.uint32) << jnp.arange(b, dtype=jnp.uint32),
                   axis=-1, dtype=jnp.uint32)  # (N, S) one word per segment
    counts = lax.population_count(bits).astype(jnp.int32)
    prefix = jnp.concatenate([jnp.zeros((n, 1), jnp.int32), jnp.cumsum(counts, axis=1)], axis=1)  # (N, S + 1)
    total = prefix[:, -1]
    k = jnp.arange(width, dtype=jnp.int32)[None, :]
    word = jnp.zeros((n, width), jnp.uint32)
    rank = jnp.zeros((n, width), jnp.int32)
    slot = jnp.zeros((n, width), jnp.int32)  # flat slot in ids of the segment's first bit
    for s in range(n_cells * w):
        here = (prefix[:, s, None] <= k) & (k < prefix[:, s + 1, None])
        word = jnp.where(here, bits[:, s, None], word)
        rank = jnp.where(here, k - prefix[:, s, None], rank)
        slot = jnp.where(here, cells[:, s // w, None] * c + (s % w) * b, slot)
    for half in (16, 8, 4, 2, 1):  # the rank-th set bit of word
        low = lax.population_count(word & jnp.uint32((1 << half) - 1)).astype(jnp.int32)
        up = rank >= low
        rank = jnp.where(up, rank - low, rank)
        word = jnp.where(up, word >> half, word)
        slot = jnp.where(up, slot + half, slot)
    idx = _gather_apart(ids.reshape(-1), slot, total)
    return jnp.where(k < total[:, None], idx, n).astype(jnp.int32), jnp.max(total)


def _gather_apart(table, index, total):
    """table[index] for index (N, K), behind a ``lax.cond`` whose predicate (every count total (N,) >= 0) always
    holds but is data to XLA.

    XLA fuses elementwise index arithmetic into a gather, and a fused loop with a gather in it runs
    unvectorised (the compaction then costs x3 on Taylor-Green 40k, x4 on the cutting scene); a cond's
    operands are buffers of their own, so the arithmetic stays a vectorised loop apart. (A while loop's
    invariant gather is hoisted out of it, and ``lax.optimization_barrier`` is dropped before fusion.)
    Under ``vmap`` the cond becomes a select and the gather fuses again: slower, the same values."""
    return lax.cond(jnp.all(total >= 0), lambda: table[index], lambda: jnp.zeros_like(index))


def dense_build(cell_list: partition.CellList, position, width: int, cutoff_sq, separation: Callable):
    """(idx (N, min(width, 9C)) int32, occupancy () int32) from a jax-md cell list built at ``position`` (N, 2):
    :func:`candidate_cells`, :func:`neighbour_mask`, :func:`compact`."""
    ny, nx, c = cell_list.id_buffer.shape[:3]
    ids = cell_list.id_buffer.reshape(ny * nx, c)
    cell_position = cell_list.position_buffer.reshape(ny * nx, c, position.shape[1])
    cells = candidate_cells(cell_list.particle_cell_id, (nx, ny))
    mask = neighbour_mask(position, cells, ids, cell_position, cutoff_sq, separation)
    return compact(mask, cells, ids, min(int(width), 9 * c))


@functools.cache
def _cell_list_fns(box: tuple[float, ...], cell_size: float, capacity_multiplier: float) -> partition.CellListFns:
    """jax-md's cell-list functions for one box, one per (box, cell size, multiplier): the list keeps them as a
    static field, so a list allocated afresh at the same capacities must hold the same object, or its pytree
    structure differs and every jit of it (the runner's chunk) compiles again."""
    import numpy as np

    return partition.cell_list(np.asarray(box, np.float32), cell_size, capacity_multiplier)


def cell_list_fits(box, r_cutoff: float, dr_threshold: float) -> bool:
    """Whether jax-md keeps its cell list for this box (every side longer than 3 cells); if not, it falls
    back to all N^2 candidates and so must :func:`neighbor_list_fns`' caller."""
    return bool(jnp.all(r_cutoff + dr_threshold < util.f32(box) / 3.0))


def neighbor_list_fns(displacement: Callable, separation: Callable, box, r_cutoff: float, dr_threshold: float,
                      capacity_multiplier: float) -> partition.NeighborListFns:
    """jax-md's Dense neighbour list (cell list, ``mask_self``) with :func:`dense_build` as its build.

    displacement  (..., 2), (..., 2) -> (..., 2) minimum-image x_a - x_b (the skin test)
    separation    (dx, dy) -> (dx, dy), the same convention on coordinate differences (the build)
    box           (2,) the cell list's box [m]; every side must hold 3 cells (:func:`cell_list_fits`)
    Allocation, update, the skin test |x - x_ref|^2 > (skin / 2)^2 under ``lax.cond``, the capacities and
    the error bits follow ``jax_md.partition.neighbor_list``; the lists it makes are jax-md NeighborLists.
    """
    box = util.f32(box)
    r_cutoff = lax.stop_gradient(r_cutoff)
    dr_threshold = lax.stop_gradient(dr_threshold)
    cutoff = r_cutoff + dr_threshold
    cutoff_sq = cutoff**2
    threshold_sq = (dr_threshold / util.f32(2)) ** 2
    if not cell_list_fits(box, r_cutoff, dr_threshold):
        raise ValueError("neighbor_list_fns: the box holds fewer than 3 cells along a side")

    def metric_sq(a, b):
        return space.square_distance(displacement(a, b))

    build = jax.jit(lambda cl, x, width: dense_build(cl, x, width, cutoff_sq, separation), static_argnums=2)

    def neighbor_list_fn(position, neighbors=None, extra_capacity: int = 0, **kwargs):
        if kwargs:
            raise TypeError(f"neighbor_list_fn: unsupported arguments {sorted(kwargs)}")

        def neighbor_fn(position_and_error, max_occupancy=None):
            position, err = position_and_error
            n = position.shape[0]
            if neighbors is None:
                cell_size = cutoff
                cl_fn = _cell_list_fns(tuple(float(b) for b in box), float(cell_size), float(capacity_multiplier))
                cl = cl_fn.allocate(position, extra_capacity=extra_capacity)
            else:
                cell_size = neighbors.cell_size
                cl_fn = neighbors.cell_list_fn
                cl = cl_fn.update(position, neighbors.cell_list_capacity)
            err = err.update(partition.PEC.CELL_LIST_OVERFLOW, cl.did_buffer_overflow)
            full = 9 * cl.cell_capacity
            idx, occupancy = build(cl, position, full if max_occupancy is None else max_occupancy)
            if max_occupancy is None:
                max_occupancy = min(int(occupancy * capacity_multiplier + extra_capacity), full, n - 1)
                idx = idx[:, :max_occupancy]
            return partition.NeighborList(
                idx, position, err.update(partition.PEC.NEIGHBOR_LIST_OVERFLOW, occupancy > max_occupancy),
                cl.cell_capacity, max_occupancy, partition.NeighborListFormat.Dense, cell_size, cl_fn,
                neighbor_list_fn if neighbors is None else neighbors.update_fn,
            )

        if neighbors is None:
            return neighbor_fn((position, partition.PartitionError(jnp.zeros((), jnp.uint8))))
        k = neighbors.max_occupancy
        if dr_threshold == 0:
            return neighbor_fn((position, neighbors.error), k)
        moved = jnp.any(jax.vmap(metric_sq)(position, neighbors.reference_position) > threshold_sq)
        return lax.cond(moved, lambda arg: neighbor_fn(arg, k), lambda arg: neighbors, (position, neighbors.error))

    def allocate_fn(position, extra_capacity: int = 0, **kwargs):
        return neighbor_list_fn(position, extra_capacity=extra_capacity, **kwargs)

    def update_fn(position, neighbors, **kwargs):
        return neighbor_list_fn(position, neighbors, **kwargs)

    return partition.NeighborListFns(allocate_fn, update_fn)
