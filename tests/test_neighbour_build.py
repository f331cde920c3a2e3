"""awj_jax.neighbour_build gives jax-md's Dense lists bit for bit: idx, width, occupancy and error code."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax_md import partition
from jax_md.partition import PartitionErrorCode

from awj_jax import neighbour_build
from awj_jax.neighbours import Domain, NeighbourSearch


def _jax_md_fns(search: NeighbourSearch) -> partition.NeighborListFns:
    """jax-md's own Dense list for ``search``, the reference."""
    return partition.neighbor_list(lambda a, b, **unused: search.domain.displacement(a, b), search.grid_box,
                                   r_cutoff=search.cutoff, dr_threshold=search.skin,
                                   capacity_multiplier=search.capacity_multiplier,
                                   format=partition.NeighborListFormat.Dense)


def _forced(nbrs, xg, width=None, cell_capacity=None):
    """A rebuild at grid positions xg whatever the skin test says, as NeighbourSearch.rebuild forces it."""
    changes = {}
    if width is not None:
        n = nbrs.idx.shape[0]
        changes.update(idx=jnp.full((n, width), n, nbrs.idx.dtype), max_occupancy=width)
    if cell_capacity is not None:
        changes["cell_list_capacity"] = cell_capacity
    return jax.jit(lambda nb, x: nb.update(x))(dataclasses.replace(nbrs, reference_position=xg + 1.0, **changes), xg)


def _assert_same(ours, ref):
    assert ours.idx.shape == ref.idx.shape and ours.idx.dtype == ref.idx.dtype
    np.testing.assert_array_equal(np.asarray(ours.idx), np.asarray(ref.idx))
    np.testing.assert_array_equal(np.asarray(ours.error.code), np.asarray(ref.error.code))
    np.testing.assert_array_equal(np.asarray(ours.reference_position), np.asarray(ref.reference_position))
    assert ours.max_occupancy == ref.max_occupancy
    assert ours.cell_list_capacity == ref.cell_list_capacity
    assert ours.cell_size == ref.cell_size


def _check(search, xs, active=None, width=None, cell_capacity=None, codes=None):
    """Allocate at xs[0] with both, then force a rebuild at each of xs (optionally at new capacities)."""
    ref_fns = _jax_md_fns(search)
    xg = [search.grid_positions(x, active) for x in xs]
    ours, ref = search.fns.allocate(xg[0]), ref_fns.allocate(xg[0])
    _assert_same(ours, ref)
    for x in xg:
        ours, ref = _forced(ours, x, width, cell_capacity), _forced(ref, x, width, cell_capacity)
        _assert_same(ours, ref)
    if codes is not None:
        assert int(ours.error.code) == int(codes)
    return ours


def _cloud(n, box, seed):
    return jnp.asarray(np.random.default_rng(seed).uniform([0, 0], box, size=(n, 2)), jnp.float32)


def test_random_cloud_bounded_box():
    search = NeighbourSearch(Domain(box=(1.0, 0.7)), cutoff=0.06, skin=0.01)
    xs = [_cloud(900, (1.0, 0.7), s) for s in (0, 1)]
    nb = _check(search, xs, codes=0)
    assert nb.idx.shape[1] < 9 * nb.cell_list_capacity  # allocated narrower than the candidates


def test_lattice_with_ties_at_the_cutoff():
    """A square lattice of spacing dx with cutoff + skin = 2 dx: pairs exactly at the cutoff (r^2 == rc^2 in
    floats or not) fall on the same side as in jax-md."""
    dx = 0.01
    g = (np.arange(40) + 0.5) * dx
    x = jnp.asarray(np.stack(np.meshgrid(g, g), -1).reshape(-1, 2), jnp.float32)
    search = NeighbourSearch(Domain(box=(0.4, 0.4)), cutoff=1.5 * dx, skin=0.5 * dx)
    _check(search, [x, x + 1e-3 * dx], codes=0)


def test_periodic_box_and_mixed_periodicity():
    for periodic in ((True, True), (True, False), (False, True)):
        search = NeighbourSearch(Domain(box=(1.0, 0.8), periodic=periodic), cutoff=0.07, skin=0.01)
        _check(search, [_cloud(700, (1.0, 0.8), 2), _cloud(700, (1.0, 0.8), 3)], codes=0)


def test_float64(x64):
    search = NeighbourSearch(Domain(box=(1.0, 0.8), periodic=(True, False)), cutoff=0.07, skin=0.01)
    x = jnp.asarray(np.random.default_rng(4).uniform([0, 0], (1.0, 0.8), size=(600, 2)))
    _check(search, [x, x[::-1]], codes=0)


def test_parked_inactive_particles():
    n = 800
    search = NeighbourSearch(Domain(box=(1.0, 0.6)), cutoff=0.06, skin=0.01, parking=n)
    active = jnp.asarray(np.random.default_rng(5).uniform(size=n) > 0.3)
    _check(search, [_cloud(n, (1.0, 0.6), 6), _cloud(n, (1.0, 0.6), 7)], active=active, codes=0)


def test_width_overflow_sets_the_same_bit_and_rows():
    search = NeighbourSearch(Domain(box=(1.0, 0.7)), cutoff=0.06, skin=0.01)
    _check(search, [_cloud(900, (1.0, 0.7), 8)], width=5, codes=PartitionErrorCode.NEIGHBOR_LIST_OVERFLOW)


def test_cell_overflow_sets_the_same_bit_and_rows():
    search = NeighbourSearch(Domain(box=(1.0, 0.7)), cutoff=0.06, skin=0.01)
    x = _cloud(900, (1.0, 0.7), 9)
    nb = _check(search, [x], width=20, cell_capacity=3)  # 9 C = 27 candidates >= the width
    assert int(nb.error.code) & PartitionErrorCode.CELL_LIST_OVERFLOW


def test_cells_of_more_than_32_slots_and_a_width_past_the_candidates():
    """Cells of more than 32 slots (two mask words per cell); a width past the 9 C candidates is refused alike
    (the rebuilt list is 9 C wide, the kept one as wide as asked: lax.cond's branches differ)."""
    search = NeighbourSearch(Domain(box=(1.0, 1.0), periodic=(True, True)), cutoff=0.15, skin=0.03)
    x = _cloud(450, (1.0, 1.0), 10)
    nb = _check(search, [x, _cloud(450, (1.0, 1.0), 16)], codes=0)
    c = nb.cell_list_capacity
    assert 32 < c < 64
    for fns in (search.fns, _jax_md_fns(search)):
        with pytest.raises(TypeError, match="cond branches"):
            _forced(fns.allocate(x), x, width=9 * c + 10)


def test_no_rebuild_inside_the_skin_keeps_the_list():
    search = NeighbourSearch(Domain(box=(1.0, 0.7)), cutoff=0.06, skin=0.01)
    x = _cloud(500, (1.0, 0.7), 11)
    ours, ref = search.fns.allocate(x), _jax_md_fns(search).allocate(x)
    step = jax.jit(lambda nb, x: nb.update(x))
    for dx in (0.001, 0.004, 0.006):  # under, under, over skin / 2 for some particle
        y = x + dx * jnp.asarray(np.random.default_rng(12).normal(size=x.shape), x.dtype)
        _assert_same(step(ours, y), step(ref, y))


def test_under_vmap():
    search = NeighbourSearch(Domain(box=(1.0, 0.7), periodic=(True, False)), cutoff=0.06, skin=0.01)
    xs = jnp.stack([_cloud(600, (1.0, 0.7), s) for s in (13, 14, 15)])

    def batch(fns):
        nb = fns.allocate(xs[0])
        nb = dataclasses.replace(nb, idx=jnp.full((600, 40), 600, nb.idx.dtype), max_occupancy=40)
        stacked = jax.tree_util.tree_map(lambda a: jnp.stack([a] * 3), nb)
        stacked = dataclasses.replace(stacked, reference_position=stacked.reference_position + 1.0)
        return jax.jit(jax.vmap(lambda nb, x: nb.update(x)))(stacked, xs)

    ours, ref = batch(search.fns), batch(_jax_md_fns(search))
    _assert_same(ours, ref)


def test_a_box_of_fewer_than_three_cells_is_refused():
    with pytest.raises(ValueError, match="3 cells"):
        neighbour_build.neighbor_list_fns(lambda a, b: a - b, lambda dx, dy: (dx, dy), np.array([1.0, 0.2]),
                                          0.08, 0.01, 1.5)


def test_a_fresh_allocation_has_the_same_pytree_structure():
    """Two lists allocated afresh at the same capacities are the same pytree type (the cell-list functions
    they keep as a static field are one object), so a jit of a function taking the list compiles once:
    before, every allocation made a new structure and the runner's chunk compiled again."""
    search = NeighbourSearch(Domain((1.0, 1.0)), cutoff=0.1, skin=0.02)
    x = jnp.asarray(np.random.default_rng(3).uniform(0.0, 1.0, (200, 2)), jnp.float32)
    a, b = search.allocate(x), search.allocate(x)
    assert jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
    traces = []

    @jax.jit
    def width(nb):
        traces.append(1)
        return nb.idx.shape[1] + 0 * nb.idx[0, 0]
    width(a), width(b)
    assert len(traces) == 1
