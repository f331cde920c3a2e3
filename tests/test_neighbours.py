import jax.numpy as jnp
import numpy as np
import pytest
from helpers import box, stirred
from jax_md.partition import PartitionErrorCode

from awj_jax.neighbours import Domain, NeighbourSearch
from awj_jax.pytree import replace
from awj_jax.rollout import Runner


def _pairs_from_list(nbrs, n):
    idx = np.asarray(nbrs.idx)
    return {(i, int(j)) for i in range(n) for j in idx[i] if j < n}


def test_list_matches_brute_force_with_mixed_periodicity(x64):
    rng = np.random.default_rng(0)
    dom = Domain(box=(1.0, 0.6), periodic=(True, False))
    search = NeighbourSearch(dom, cutoff=0.08, skin=0.01)
    x = jnp.asarray(rng.uniform([0, 0], [1.0, 0.6], size=(600, 2)))
    nbrs = search.allocate(x)
    d = np.asarray(dom.displacement(x[:, None, :], x[None, :, :]))
    r = np.linalg.norm(d, axis=-1)
    brute = {(i, j) for i, j in zip(*np.nonzero(r < 0.08)) if i != j}
    listed = _pairs_from_list(nbrs, 600)
    assert brute <= listed  # every true pair is in the list (the list may add skin pairs)
    dl = np.array([r[i, j] for i, j in listed])
    assert dl.max() < 0.09 + 1e-12


def test_thin_plate_keeps_the_cell_list():
    """A plate only 3 particles thick must not fall back to an O(N^2) candidate list."""
    dom = Domain(box=(0.02, 3e-5), periodic=(False, False))
    search = NeighbourSearch(dom, cutoff=2.6e-5, skin=4e-6)
    xs = np.arange(2000) * 1e-5 + 5e-6
    x = jnp.asarray(np.stack(np.meshgrid(xs, [5e-6, 1.5e-5, 2.5e-5]), -1).reshape(-1, 2), jnp.float32)
    nbrs = search.allocate(x)
    assert nbrs.cell_list_fn is not None
    assert nbrs.idx.shape[1] < 100  # not N wide
    assert search.grid_box[1] >= 3 * (2.6e-5 + 4e-6)


def test_too_thin_periodic_axis_is_a_clear_error():
    with pytest.raises(ValueError, match="periodic axis 1"):
        NeighbourSearch(Domain(box=(1.0, 0.01), periodic=(False, True)), cutoff=0.01, skin=0.001)


def _stirred_box():
    """(model, materials, particles, state, neighbour list, fresh Runner) of a stirred 20 x 20 box."""
    scene, prep = box(n=20)
    model, mats = prep.built.model, prep.built.params
    parts = stirred(prep, amplitude=20.0, seed=5)
    state, nbrs = prep.start(parts)
    return model, mats, parts, state, nbrs, Runner(model, mats, chunk_steps=30)


def test_overflow_is_detected_recovered_and_rerun_from_chunk_start(x64):
    model, mats, parts, good_state, good_nbrs, runner = _stirred_box()

    # A list with room for only 12 neighbours per particle (about 21 are needed).
    sparse = runner.search.rebuild(parts.x, good_nbrs, max_occupancy=12)
    assert sparse.idx.shape[1] == 12
    from awj_jax.rollout import advance

    _, overflowed, _ = advance(model, mats, good_state, sparse, 30, jnp.asarray(1.0))
    assert bool(overflowed.did_buffer_overflow)  # jax-md flags it...

    state, nbrs, _ = runner.run_chunk(good_state, sparse, 1.0)  # ...and the runner recovers
    assert runner.reallocations >= 1
    assert not bool(nbrs.did_buffer_overflow)
    ref, _, _ = Runner(model, mats, chunk_steps=30).run_chunk(good_state, good_nbrs, 1.0)
    np.testing.assert_allclose(np.asarray(state.particles.x), np.asarray(ref.particles.x), atol=1e-15)
    np.testing.assert_allclose(np.asarray(state.particles.v), np.asarray(ref.particles.v), rtol=1e-10,
                               atol=1e-10)


def test_inactive_particles_are_parked_alone_outside_the_domain(x64):
    dom = Domain(box=(1.0, 0.5), periodic=(True, False))
    search = NeighbourSearch(dom, cutoff=0.05, skin=0.01, parking=800)
    rng = np.random.default_rng(1)
    x = jnp.asarray(rng.uniform([0, 0], [1.0, 0.5], size=(800, 2)))
    active = jnp.asarray(rng.uniform(size=800) < 0.5)
    xg = np.asarray(search.grid_positions(x, active))
    parked = xg[~np.asarray(active)]
    assert parked[:, 1].min() > 0.5 + 0.06  # beyond the domain and a full cell away
    assert np.all(parked[:, 1] < search.grid_box[1])
    nbrs = search.allocate(x, active=active)
    idx = np.asarray(nbrs.idx)
    act = np.asarray(active)
    for i in np.nonzero(~act)[0]:  # a parked particle has no neighbour...
        assert np.all(idx[i] == 800)
    assert not np.isin(np.nonzero(~act)[0], idx[act]).any()  # ...and is nobody's neighbour
    full = search.allocate(x)  # active pairs are the same as without parking
    pairs_full = {(i, j) for i in np.nonzero(act)[0] for j in np.asarray(full.idx)[i] if j < 800 and act[j]}
    pairs_park = {(i, j) for i in np.nonzero(act)[0] for j in idx[i] if j < 800}
    assert pairs_full == pairs_park


def test_outflow_needs_no_reallocation(x64):
    """A slab leaving a non-periodic box: particles turn inactive, the list never overflows."""
    # head-room 1.5 covers the lattice aliasing against the cell grid (12 -> 16 per cell)
    scene, prep = box(n=16, overrides=["domain.periodic_y=false", "time.dt=2e-8", "numerics.capacity_multiplier=1.5"])
    parts = prep.built.particles
    parts = replace(parts, v=parts.v.at[:, 1].set(400.0))
    state, nbrs = prep.start(parts)
    state, nbrs, _ = prep.runner.run_chunk(state, nbrs, 1.0, 250)
    assert int(state.particles.active.sum()) == 0  # all gone through the top
    assert prep.runner.reallocations == 0
    assert float(jnp.sum(state.particles.mass)) == pytest.approx(float(jnp.sum(parts.mass)))


def _uniform_cloud(n=600, seed=0):
    rng = np.random.default_rng(seed)
    dom = Domain(box=(1.0, 1.0), periodic=(False, False))
    search = NeighbourSearch(dom, cutoff=0.06, skin=0.01, capacity_multiplier=1.25)
    return search, jnp.asarray(rng.uniform(0.0, 1.0, size=(n, 2)))


def test_a_cell_overflow_grows_only_the_cell_capacity(x64):
    """Cells fuller than their capacity (as water compressed at impact makes them) while no
    particle has more neighbours than the width: the width (the cost of every pair pass) must
    stay, the cell capacity grows to what the positions need."""
    search, x = _uniform_cloud()
    nbrs = search.allocate(x)
    k, c = nbrs.idx.shape[1], nbrs.cell_list_capacity
    fullest = search.capacities(x)[1] / search.capacity_multiplier
    tight = search.rebuild(x, nbrs, cell_capacity=int(fullest) - 2)
    code = int(tight.error.code)
    assert code & int(PartitionErrorCode.CELL_LIST_OVERFLOW)
    assert not code & int(PartitionErrorCode.NEIGHBOR_LIST_OVERFLOW)
    k_new, c_new = search.regrown(tight, [x])
    assert (k_new, c_new) == (k, c)  # the width unchanged, the cells back to the allocation's
    assert not bool(search.sized(x, k_new, c_new).did_buffer_overflow)


def test_a_width_overflow_grows_the_width_and_always_makes_progress(x64):
    search, x = _uniform_cloud()
    nbrs = search.allocate(x)
    k = nbrs.idx.shape[1]
    narrow = search.rebuild(x, nbrs, max_occupancy=k // 2)
    assert bool(narrow.did_buffer_overflow)
    k_new, c_new = search.regrown(narrow, [x])
    assert k_new == k and c_new == nbrs.cell_list_capacity  # as wide as an allocation; cells alone
    blind, _ = search.regrown(narrow, [])  # nothing to size from: still grows, by max(4, k/8)
    assert blind == k // 2 + max(4, -(-(k // 2) // 8))


def test_runner_after_a_cell_overflow_keeps_its_width(x64):
    """The runner's recovery from a cell-list overflow leaves the neighbour width as it was."""
    _, _, parts, state, nbrs, runner = _stirred_box()
    tight = runner.search.rebuild(parts.x, nbrs, cell_capacity=max(1, nbrs.cell_list_capacity // 3))
    new, out, _ = runner.run_chunk(state, tight, 1.0)
    assert runner.reallocations >= 1 and not bool(out.did_buffer_overflow)
    assert out.idx.shape[1] == nbrs.idx.shape[1] and out.cell_list_capacity >= nbrs.cell_list_capacity
