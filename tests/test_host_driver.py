"""The host's half of the stepping loops (awj_jax/host_driver.py): the one overflow-and-rerun loop that the runner
and the batch share, the non-finite stop and the run-time guards, on stand-ins (no physics compiled here; the
runs that drive them: tests/test_rollout.py, tests/test_neighbours.py, tests/test_batch.py)."""

from types import SimpleNamespace

import numpy as np
import pytest

from awj_jax.host_driver import RunStops, chunk_without_overflow, nonfinite_stop, stop_books, stops_argument


def _parts(x, active):
    return SimpleNamespace(x=np.asarray(x, float), active=np.asarray(active, bool))


class _Sizes:
    """A runner's sizing state, with a search whose regrown records what it was asked."""

    def __init__(self):
        self.width, self.cell_capacity, self.reallocations = 0, 0, 0
        self.asked = []
        self.search = SimpleNamespace(regrown=self._regrown)

    def _regrown(self, nbrs, xs, actives):
        self.asked.append((nbrs, [np.asarray(x).copy() for x in xs], [np.asarray(a).copy() for a in actives]))
        return self.width + 8, self.cell_capacity + 2


def _chunk(overflowing: list[list[bool]]):
    """A stand-in compiled chunk: each call moves every particle by +1 and raises the overflow flags of its
    call (one list per call: a flag per member), recording the lists it was given."""
    calls = []

    def advance(state, nbrs):
        flags = overflowing[min(len(calls), len(overflowing) - 1)]
        calls.append(nbrs)
        new = SimpleNamespace(particles=_parts(state.particles.x + 1.0, state.particles.active))
        out = SimpleNamespace(did_buffer_overflow=np.asarray(flags if len(flags) > 1 else flags[0]), name="out")
        return new, out, {"step": len(calls)}

    return advance, calls


def test_one_run_without_overflow_is_one_call():
    sizes = _Sizes()
    advance, calls = _chunk([[False]])
    state = SimpleNamespace(particles=_parts([[0.0, 0.0], [1.0, 0.0]], [True, True]))
    new, nbrs, diags = chunk_without_overflow(advance, sizes, lambda p: pytest.fail("no reallocation"), state, "lists")
    assert calls == ["lists"] and diags == {"step": 1} and nbrs.name == "out"
    assert (sizes.width, sizes.cell_capacity, sizes.reallocations) == (0, 0, 0) and not sizes.asked


def test_an_overflow_regrows_from_the_chunk_start_and_end_and_reruns_from_the_start():
    sizes = _Sizes()
    advance, calls = _chunk([[True], [True], [False]])  # two overflows, then a clean chunk
    state = SimpleNamespace(particles=_parts([[0.0, 0.0], [1.0, 0.0]], [True, False]))
    allocated, seen = [], []

    def allocate(parts):
        allocated.append((np.asarray(parts.x).copy(), sizes.width, sizes.cell_capacity))
        return f"lists{len(allocated)}"

    new, _, diags = chunk_without_overflow(advance, sizes, allocate, state, "lists0", on_overflow=seen.append)
    assert calls == ["lists0", "lists1", "lists2"] and diags == {"step": 3}
    assert seen == [[0], [0]] and sizes.reallocations == 2 and (sizes.width, sizes.cell_capacity) == (16, 4)
    for _, xs, actives in sizes.asked:  # sized from the start and the end positions of the chunk
        np.testing.assert_array_equal(xs[0], state.particles.x)
        np.testing.assert_array_equal(xs[1], state.particles.x + 1.0)
        assert [a.tolist() for a in actives] == [[True, False]] * 2
    # reallocated at the start positions with the grown sizes, and the result is the rerun's from the start
    assert [(x.tolist(), w, c) for x, w, c in allocated] == [(state.particles.x.tolist(), 8, 2),
                                                             (state.particles.x.tolist(), 16, 4)]
    np.testing.assert_array_equal(new.particles.x, state.particles.x + 1.0)


def test_an_overflow_that_no_regrowth_clears_stops_the_run_in_one_line():
    """A chunk that overflows at every size (its particles pack inside it, not at its ends) is rerun MAX_RERUNS
    times, then stops with a SimulationError naming the time, the sizes reached and a remedy, instead of
    growing (and recompiling) on."""
    from awj_jax.errors import SimulationError
    from awj_jax.host_driver import MAX_RERUNS

    sizes = _Sizes()
    advance, calls = _chunk([[True]])
    state = SimpleNamespace(particles=_parts([[0.0, 0.0], [1.0, 0.0]], [True, True]), time=np.float32(2.5e-7))
    with pytest.raises(SimulationError, match=r"overflowed in 12 reruns of the chunk from t = 2\.5e-07 s, up to "
                                              r"width 96 and cell capacity 24: .* try a smaller time.chunk_steps") as e:
        chunk_without_overflow(advance, sizes, lambda p: "lists", state, "lists0")
    assert MAX_RERUNS == 12 and len(calls) == MAX_RERUNS + 1 and sizes.reallocations == MAX_RERUNS
    assert "\n" not in str(e.value) and e.value.report["stop"] == "neighbour_overflow"
    advance, calls = _chunk([[True]] * MAX_RERUNS + [[False]])  # clean at the last rerun: a result, no stop
    chunk_without_overflow(advance, _Sizes(), lambda p: "lists", state, "lists0")
    assert len(calls) == MAX_RERUNS + 1


def test_a_batch_reads_its_members_flags_only_and_sizes_from_every_member():
    sizes = _Sizes()
    # 2 members and a padding copy: the copy's flag alone is not an overflow
    advance, calls = _chunk([[False, True, False], [False, False, True]])
    x = np.arange(12.0).reshape(3, 2, 2)
    state = SimpleNamespace(particles=_parts(x, np.ones((3, 2), bool)))
    seen = []
    chunk_without_overflow(advance, sizes, lambda p: "grown", state, "lists", members=2, on_overflow=seen.append)
    assert seen == [[1]] and calls == ["lists", "grown"] and sizes.reallocations == 1
    (_, xs, actives), = sizes.asked
    assert len(xs) == 6 and len(actives) == 6  # the 3 rows' start positions, then their end positions
    for b in range(3):
        np.testing.assert_array_equal(xs[b], x[b])
        np.testing.assert_array_equal(xs[3 + b], x[b] + 1.0)


def _state(step=7, time=1e-7, e=(1.0, 2.0, 3.0), active=(True, True, False)):
    n = len(e)
    parts = SimpleNamespace(x=np.zeros((n, 2)), v=np.zeros((n, 2)), rho=np.ones(n), e=np.asarray(e, float),
                            p=np.zeros(n), active=np.asarray(active), pid=np.arange(10, 10 + n), solid=None)
    return SimpleNamespace(particles=parts, step=step, time=time, dt=1e-9)


def test_nonfinite_stop_names_the_particles_and_the_last_good_step():
    assert nonfinite_stop(_state(), 5, 5e-8) is None
    assert nonfinite_stop(_state(e=(1.0, 2.0, np.nan)), 5, 5e-8) is None  # an inactive particle's NaN is no stop
    report = nonfinite_stop(_state(e=(1.0, np.inf, 3.0)), 5, 5e-8)
    assert report["guard"] == "nonfinite" and report["nonfinite_particle_ids"] == {"e": [11]}
    assert report["last_good_step"] == 5 and report["last_good_time"] == 5e-8 and report["step"] == 7
    assert report["message"] == ("non-finite state within steps 5..7 (t = 5e-08 s); last good state at step 5; "
                                 "particle ids by field: {'e': [11]}")


def test_stop_books_and_the_run_stops_of_a_scene():
    parts = SimpleNamespace(active=np.array([True, True, True, False]), wall=np.array([False, True, False, False]))
    assert stop_books(parts) == {"movable0": 2, "walls": 1, "energy0": None}
    numerics = SimpleNamespace(max_outflow_fraction=0.25, max_energy_growth=0.1)
    g = RunStops.from_numerics(numerics)
    assert g == RunStops(0.25, 0.1)
    books = {"movable0": 8, "walls": 0, "energy0": None}
    rows = {"time": np.array([1.0, 2.0]), "kinetic": np.array([1.0, 1.05]), "internal": np.zeros(2),
            "n_active": np.array([8, 7])}
    assert g.check(rows, books) is None and books["energy0"] == 1.0  # set at the first check
    hot = g.check(rows | {"kinetic": np.array([1.0, 1.2])}, books)
    assert hot["guard"] == "energy" and "numerics.max_energy_growth = 0.1" in hot["message"]
    gone = g.check(rows | {"n_active": np.array([8, 5])}, books)  # 3 of 8 left: more than a quarter
    assert gone["guard"] == "outflow" and gone["left"] == 3


def test_the_old_names_of_the_run_stops_warn_and_are_the_new_ones():
    """Guards and guard_books (host_driver, and Guards re-exported by rollout) are RunStops and stop_books,
    with a DeprecationWarning, for one release; so is the keyword guards= of a run."""
    import awj_jax.host_driver as hd
    import awj_jax.rollout as rollout

    for module, old, new in ((hd, "Guards", RunStops), (hd, "guard_books", stop_books), (rollout, "Guards", RunStops)):
        with pytest.warns(DeprecationWarning, match=f"{old} is deprecated"):
            assert getattr(module, old) is new
    with pytest.raises(AttributeError):
        hd.Stops  # noqa: B018
    stops = RunStops(0.5)
    assert stops_argument(stops, None) is stops
    with pytest.warns(DeprecationWarning, match="guards= is deprecated"):
        assert stops_argument(None, stops) is stops
    with pytest.raises(TypeError), pytest.warns(DeprecationWarning):
        stops_argument(stops, stops)
