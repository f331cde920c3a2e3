"""A batch of random layouts (awj_jax/batch.py) gives each member the result of its own run: unsharded,
sharded over two (forced) CPU devices, and when one member's neighbour list overflows."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scenes import jet_grains, jet_on_plate_toml

from awj_jax.batch import BatchRunner, build_batch, scene_for_seed
from awj_jax.config import parse_scene
from awj_jax.schema import ConfigError
from awj_jax.simulate import prepare


def tiny_toml(precision="float64", t_end=6e-8, layout="random", numerics="sort_every_chunks = 0"):
    """0.3 mm of TC4 on a clamp under a 170 m/s water jet carrying 2 garnet triangles (h = 30 um) at random."""
    return jet_on_plate_toml(plate=((-1.5e-4, -1.0e-4), (1.5e-4, 0.0)), clamp=((-1.5e-4, -1.2e-4), (1.5e-4, -1.0e-4)),
                             jet=((-6.0e-5, 2.0e-5), (6.0e-5, 1.3e-4)), speed=170.0, plate_name="target",
                             jet_first=False, lower=(-1.5e-4, -1.2e-4), upper=(1.5e-4, 1.4e-4), dx=1.0e-5,
                             name="tiny-random", precision=precision, t_end=t_end, chunk_steps=50, snapshots=3,
                             numerics=numerics, extra=jet_grains(3.0e-5, count=2, layout=layout))


def tiny(precision="float64", t_end=6e-8, overrides=()):
    return parse_scene(tiny_toml(precision, t_end), list(overrides))


def single(scene, seed, chunk_steps=50):
    prep = prepare(scene_for_seed(scene, seed))
    prep.runner.chunk_steps = chunk_steps
    state, nbrs = prep.start()
    return prep.run(state, nbrs).state, prep.built.particles.n


def assert_member_matches(states, b, ref, n):
    np.testing.assert_allclose(np.asarray(states.particles.x[b][:n]), np.asarray(ref.particles.x), rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.asarray(states.particles.v[b][:n]), np.asarray(ref.particles.v), rtol=1e-12,
                               atol=1e-9)
    np.testing.assert_allclose(np.asarray(states.bodies.X[b]), np.asarray(ref.bodies.X), rtol=0, atol=1e-14)
    assert float(states.time[b]) == pytest.approx(float(ref.time), rel=1e-14)


@pytest.fixture(scope="module")
def plain():
    """(scene, batch, result) of seeds 0 and 2 of the float64 tiny scene run to its end, nothing tripped (the
    reference of the stopped-member tests, which reuse its compiled chunk)."""
    from awj_jax import precision

    with precision.float64():  # the tests that use it take x64 too
        scene = tiny()
        batch = build_batch(scene, [0, 2])  # 20 and 19 grain nodes: the node passes' filler row is used
        return scene, batch, BatchRunner(batch).run(scene.time.t_end, sample_times=SAMPLES, on_sample=_times)


SAMPLES = (0.0, 2e-8, 4e-8, 6e-8)


def _times(states, t):
    """A sampler: the members' times."""
    return np.asarray(states.time).tolist()


def test_batch_equals_separate_runs(x64, plain):
    scene, batch, res = plain
    assert len({b.model.n_nodes for b in batch.built}) == 2
    assert res.steps > 50 and not res.overflows
    assert [s["status"] for s in res.status] == ["done", "done"] and not res.stopped
    assert [s["samples"] for s in res.status] == [4, 4] and len(res.samples) == 4
    for b, seed in enumerate((0, 2)):
        ref, n = single(scene, seed)
        assert_member_matches(res.states, b, ref, n)
    assert float(np.abs(np.asarray(res.states.bodies.X[0] - res.states.bodies.X[1])).max()) > 1e-6


def _change_after(runner, chunk_no: int, change):
    """Make ``runner`` apply ``change(batched state)`` to the state its chunk ``chunk_no`` ends on, before the
    checks after that chunk see it (a member blown up between chunks)."""
    real = runner.run_chunk

    def run_chunk(state, nbrs, t_end, overflows, chunk):
        new, nbrs, diags = real(state, nbrs, t_end, overflows, chunk)
        return (change(new) if chunk == chunk_no else new), nbrs, diags

    runner.run_chunk = run_chunk


def assert_member_bitwise(states, ref, b):
    """Every leaf of member b of the batched ``states`` has ``ref``'s dtype, shape and bytes."""
    import jax

    leaves, ref_leaves = jax.tree_util.tree_leaves(states), jax.tree_util.tree_leaves(ref)
    assert len(leaves) == len(ref_leaves) > 10
    for x, y in zip(leaves, ref_leaves):
        x, y = np.asarray(x[b]), np.asarray(y[b])
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


def test_a_member_gone_non_finite_is_stopped_and_marked_and_the_other_goes_on(x64, plain):
    """A NaN put into one particle's energy of member 1 as its second chunk ends: the check after that chunk
    stops member 1 at its last good state (that chunk's start, step 50), frozen there, and marks it; member 0 runs
    to t_end, bitwise as in the batch where nothing tripped; the run raises nothing."""
    import jax.numpy as jnp

    from awj_jax.batch import member
    from awj_jax.nonfinite import nonfinite_report
    from awj_jax.pytree import replace

    scene, batch, ref = plain
    runner = BatchRunner(batch)
    k = int(np.nonzero(np.asarray(batch.particles.active[1]))[0][3])
    pid = int(batch.particles.pid[1, k])

    def poison(s):
        return replace(s, particles=replace(s.particles, e=s.particles.e.at[1, k].set(jnp.nan)))

    _change_after(runner, 1, poison)
    res = runner.run(scene.time.t_end, sample_times=SAMPLES, on_sample=_times)
    done, stopped = res.status
    assert res.stopped == [1] and done["status"] == "done" and done["message"] == ""
    assert stopped["status"] == "nonfinite" and stopped["step"] == 50
    assert stopped["message"].startswith("non-finite state within steps 50..")
    assert "last good state at step 50" in stopped["message"] and f"{{'e': [{pid}]}}" in stopped["message"]
    # member 1 is frozen at the end of its first chunk, the state the untripped batch had there
    assert stopped["time"] == float(ref.diagnostics["time"][1, 49]) == float(res.states.time[1])
    assert int(res.states.step[1]) == 50 and nonfinite_report(member(res.states, 1)) is None
    # its samples up to the stop are those of the untripped batch; the later ones show it frozen
    n = stopped["samples"]
    assert 1 <= n < 4 and len(res.samples) == 4 and res.samples[:n] == ref.samples[:n]
    assert [row[1] for row in res.samples[n:]] == [stopped["time"]] * (4 - n)
    assert done["time"] == float(ref.states.time[0]) == pytest.approx(scene.time.t_end, rel=1e-12)
    assert_member_bitwise(res.states, ref.states, 0)
    np.testing.assert_array_equal(res.diagnostics["time"][0], ref.diagnostics["time"][0])


def test_a_stopped_member_stays_stopped_across_a_resume(x64, plain):
    """Member 0 poisoned (NaN positions) as the first chunk ends: it is put back to t = 0 and frozen there. The
    checkpoint taken at that chunk end (with BatchRunner.members through JSON, as the Monte Carlo stores it)
    resumes, in a fresh runner, to the uninterrupted run's end: bitwise the same states, the same status."""
    import json

    import jax.numpy as jnp

    from awj_jax.pytree import replace

    scene, batch, ref = plain
    runner = BatchRunner(batch)
    _change_after(runner, 0, lambda s: replace(s, particles=replace(s.particles, x=s.particles.x.at[0].set(jnp.nan))))
    saved = []

    def checkpoint(state, nbrs, samples, chunk):
        saved.append({"state": state, "nbrs": nbrs, "samples": list(samples), "chunk": chunk,
                      "members": json.loads(json.dumps(runner.members))})

    res = runner.run(scene.time.t_end, sample_times=SAMPLES, on_sample=_times, checkpoint=checkpoint)
    stopped, done = res.status
    assert res.stopped == [0] and stopped["status"] == "nonfinite" and stopped["step"] == 0 and stopped["time"] == 0.0
    assert stopped["samples"] == 1 and [row[0] for row in res.samples] == [0.0] * 4
    assert saved[0]["chunk"] == 1 and saved[0]["members"][0]["status"] == "nonfinite"
    again = BatchRunner(batch).run(scene.time.t_end, sample_times=SAMPLES, on_sample=_times, resume=saved[0])
    assert again.status == res.status and again.samples == res.samples
    for b in range(2):
        assert_member_bitwise(again.states, res.states, b)
    assert_member_bitwise(res.states, ref.states, 1)


def test_a_member_whose_energy_grows_is_stopped_by_the_energy_guard(x64, plain):
    """Member 1's velocities doubled as its first chunk ends (a finite state, four times the kinetic energy):
    the energy guard (the scene's numerics.max_energy_growth = 0.5, the default the batch takes) trips on its
    second chunk's diagnostics, and member 1 keeps that chunk's end state; member 0 runs on, bitwise as in the
    batch where nothing tripped."""
    from awj_jax.pytree import replace

    scene, batch, ref = plain
    runner = BatchRunner(batch)
    _change_after(runner, 0, lambda s: replace(s, particles=replace(s.particles, v=s.particles.v.at[1].multiply(2.0))))
    res = runner.run(scene.time.t_end)
    done, stopped = res.status
    assert res.stopped == [1] and done["status"] == "done"
    assert stopped["status"] == "energy" and "more than numerics.max_energy_growth = 0.5" in stopped["message"]
    assert 50 < stopped["step"] <= 100 and float(res.states.time[1]) == stopped["time"]
    assert res.diagnostics["time"][1, -1] == stopped["time"]  # frozen after the chunk the guard judged
    assert_member_bitwise(res.states, ref.states, 0)


@pytest.mark.slow  # ~3 min on 2 cores
def test_overflowing_member_does_not_corrupt_the_others(x64):
    scene = tiny(overrides=["numerics.capacity_multiplier=1.0"])  # lists exactly as wide as needed
    batch = build_batch(scene, [0, 1])  # seed 1's list needs more room than seed 0's
    search = batch.model.search
    p = batch.particles
    own = [search.allocate(p.x[b], 0, p.active[b]) for b in range(2)]
    assert own[1].idx.shape[1] > own[0].idx.shape[1]
    from awj_jax.batch import stack

    narrow = stack([search.rebuild(p.x[b], own[0], max_occupancy=own[0].idx.shape[1], active=p.active[b])
                    for b in range(2)])  # both members start with seed 0's capacity
    runner = BatchRunner(batch)
    res = runner.run(scene.time.t_end, nbrs=narrow)
    print(res.overflows)
    assert res.overflows and res.overflows[0]["members"] == [1] and runner.reallocations >= 1
    for b, seed in enumerate((0, 1)):
        ref, n = single(scene, seed)
        assert_member_matches(res.states, b, ref, n)


SHARDED = textwrap.dedent("""
    import json, sys
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    sys.path.insert(0, {tests!r})
    from test_batch import tiny
    from awj_jax.batch import BatchRunner, build_batch, seeds_mesh
    scene = tiny()
    batch = build_batch(scene, [0, 1, 2])  # 3 members on 2 devices: padded to 4
    plain = BatchRunner(batch).run(scene.time.t_end).states
    mesh = seeds_mesh()
    sharded_runner = BatchRunner(batch, mesh=mesh)
    state, _ = sharded_runner.initial_state()
    devices = len(state.particles.x.sharding.device_set)
    sharded = sharded_runner.run(scene.time.t_end).states
    dx = float(np.abs(np.asarray(plain.particles.x) - np.asarray(sharded.particles.x)).max())
    dv = float(np.abs(np.asarray(plain.particles.v) - np.asarray(sharded.particles.v)).max())
    print(json.dumps({{"devices": len(jax.devices()), "state_devices": devices, "members": int(sharded.time.shape[0]),
                      "padded": sharded_runner.padded, "max_dx": dx, "max_dv": dv}}))
""")


@pytest.mark.slow  # ~4.5 min on 2 cores: two devices in a subprocess compile the batch step again
def test_sharded_over_two_devices_equals_unsharded():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    code = SHARDED.format(tests=os.path.dirname(__file__))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    print(r)
    assert r["devices"] == 2 and r["state_devices"] == 2 and r["padded"] == 4 and r["members"] == 3
    assert r["max_dx"] <= 1e-14 and r["max_dv"] <= 1e-9


def test_a_seed_needs_a_random_layout():
    scene = parse_scene(tiny_toml("float32", 1e-8, layout="uniform"))
    with pytest.raises(ConfigError, match="no \\[\\[grains\\]\\] group with layout = 'random'"):
        scene_for_seed(scene, 1)
    with pytest.raises(ConfigError, match="seed = -1 is out of range"):
        scene_for_seed(tiny(precision="float32"), -1)


def test_layouts_are_drawn_in_one_vmapped_call_and_match_the_single_builds():
    from awj_jax.batch import draw_layouts, member, seed_keys
    from awj_jax.scene import build
    from awj_jax.scene_grains import grain_placement

    scene = tiny(precision="float32")
    seeds = [0, 1, 2, 7]
    layouts = draw_layouts(scene, seeds)
    assert set(layouts) == {0} and layouts[0].centres.shape == (4, 2, 2)
    drawn = [np.asarray(layouts[0].centres[b]).tobytes() + np.asarray(layouts[0].angles[b]).tobytes()
             for b in range(4)]
    assert len(set(drawn)) == 4  # four different layouts
    batch = build_batch(scene, seeds)
    for b, s in enumerate(seeds):
        alone = scene_for_seed(scene, s)
        _, c, a, _ = grain_placement(alone, 0)  # the path of `awj run --seed s`
        _, cb, ab, _ = grain_placement(alone, 0, member(layouts[0], b))
        assert np.array_equal(c, cb) and np.array_equal(a, ab)  # bitwise
        ref = build(alone).particles
        assert batch.built[b].particles.n == ref.n
        assert np.array_equal(np.asarray(batch.built[b].particles.x), np.asarray(ref.x))
    with pytest.raises(ConfigError, match="seeds must lie in"):
        seed_keys([-1, 2])


def test_a_batch_draws_one_layout_per_seed_whatever_the_precision_or_what_ran_before():
    """The layouts are drawn in float32 whatever the scene's precision and JAX's x64 mode: a float64 batch
    drawn in a fresh process (x64 off), again once x64 is on, and a float32 batch give the same bytes, and a
    member is the layout of ``awj run --seed`` (a process's first float64 batch used to draw float32 layouts
    and every later batch float64 ones, so a resumed Monte Carlo whose first batch was a later one differed)."""
    import jax

    from awj_jax import precision
    from awj_jax.batch import draw_layouts, member
    from awj_jax.scene_grains import grain_placement

    scene = tiny(precision="float64")
    with jax.enable_x64(False):
        first = draw_layouts(scene, [0, 1])[0]
        assert first.centres.dtype == np.float32 and first.angles.dtype == np.float32
    with precision.float64():
        again = draw_layouts(scene, [0, 1])[0]
        single = draw_layouts(tiny(precision="float32"), [0, 1])[0]
        for other in (again, single):
            for a, b in ((first.centres, other.centres), (first.angles, other.angles)):
                assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
        alone = scene_for_seed(scene, 1)
        _, c, a, _ = grain_placement(alone, 0)  # the path of `awj run --seed 1`
        _, cb, ab, _ = grain_placement(alone, 0, member(first, 1))
        assert np.array_equal(c, cb) and np.array_equal(a, ab)


@pytest.mark.slow  # ~1 min on 2 cores
def test_the_batch_wide_rebuild_test_covers_jax_md_s():
    """may_rebuild is true whenever jax-md's own update rebuilds (it moves the list's reference positions)."""
    import jax.numpy as jnp

    prep = prepare(scene_for_seed(tiny(precision="float32"), 0))
    search = prep.built.model.search
    x0 = jnp.asarray(prep.built.particles.x)
    active = jnp.asarray(prep.built.particles.active)
    nbrs = search.allocate(x0, active=active)
    rng = np.random.default_rng(3)
    seen = {True: 0, False: 0}
    for scale in (0.1, 0.3, 0.45, 0.49, 0.51, 0.6, 1.0):
        for _ in range(3):
            # move one particle by about scale * skin, the others a little
            dxs = rng.normal(size=x0.shape) * 0.01 * search.skin
            k = int(rng.integers(len(x0)))
            dxs[k] = scale * search.skin * np.array([np.cos(k), np.sin(k)])
            x = x0 + jnp.asarray(dxs, x0.dtype)
            xg = search.grid_positions(x, active)
            rebuilt = not np.array_equal(np.asarray(nbrs.update(xg).reference_position),
                                         np.asarray(nbrs.reference_position))
            may = bool(search.may_rebuild(xg, nbrs))
            assert may or not rebuilt, (scale, k)
            seen[rebuilt] += 1
            if scale <= 0.3:
                assert not may
    assert seen[True] and seen[False]
