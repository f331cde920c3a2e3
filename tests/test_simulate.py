"""A scene run to its run file (awj_jax/simulate.py): prepare, the metadata, run_scene."""

import numpy as np
from scenes import periodic_box_toml

from awj_jax import __version__
from awj_jax.config import parse_scene
from awj_jax.io import read_run
from awj_jax.simulate import prepare, run_meta, run_scene

TEXT = periodic_box_toml(n=12, precision="float32", t_end=2e-8).replace("snapshots = 0", "snapshots = 2")


def test_prepare_builds_the_scene_and_a_runner_for_it():
    scene = parse_scene(TEXT)
    prep = prepare(scene)
    assert prep.scene is scene and prep.built.particles.n == 144
    assert prep.runner.chunk_steps == scene.time.chunk_steps
    state, nbrs = prep.start()
    assert float(state.time) == 0.0 and nbrs.idx.shape[0] == 144
    meta = run_meta(scene, prep)
    assert meta["awj_jax_version"] == __version__ and meta["particles"] == 144 and meta["precision"] == "float32"
    assert meta["materials"] == "water" and parse_scene(meta["resolved_toml"]) == scene


def test_run_scene_writes_the_snapshots_and_stops_at_t_end(tmp_path):
    scene = parse_scene(TEXT)
    out = tmp_path / "box.h5"
    res = run_scene(scene, TEXT, out, progress=False)
    assert float(res.state.time) >= 2e-8 * (1 - 1e-6) and res.steps > 0
    run = read_run(out)
    last = run.last_snapshot()
    assert last["x"].shape[:1] == (144,)
    np.testing.assert_allclose(last["x"][:, :2], np.asarray(res.state.particles.x), rtol=1e-6)  # origin (0, 0)
    assert len(run.times) >= 2 and run.times[0] == 0.0 and np.isclose(run.times[-1], float(res.state.time), rtol=1e-6)
