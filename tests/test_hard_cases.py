"""Stability on hard cases (issue 3): strong water impact on TC4 and a TC4 bar torn apart.

Each case must run to its end time without NaN/inf (the runner raises on a
non-finite state), keep kinetic + internal energy closed to a stated
tolerance (elastic energy, plastic work and artificial-viscosity heat all sit
in e; failed particles keep their kinetic and internal energy), and report
failed particles instead of crashing.
"""

import numpy as np
import pytest
from scenes import jet_on_plate_toml, one_block_toml

from awj_jax.config import parse_scene
from awj_jax.simulate import prepare


def water_on_tc4_600(precision):
    """A water slab 1 mm thick at 600 m/s onto a 1 mm TC4 plate, periodic in x."""
    return jet_on_plate_toml(plate=((0.0, -1.0e-3), (1.2e-4, 0.0)), jet=((0.0, 0.0), (1.2e-4, 1.0e-3)), speed=600.0,
                             jet_name="slab", jet_first=False, lower=(0.0, -1.0e-3), upper=(1.2e-4, 1.6e-3),
                             dx=1.0e-5, name="water-600-on-tc4", periodic_x=True, precision=precision,
                             t_end=1.2e-7, chunk_steps=100, snapshots=0)


def tc4_bar_torn(precision, t_end=1.5e-6, snapshots=0):
    """A free TC4 bar stretched at 3.3e5 /s (ends at +-1000 m/s): its kinetic energy is far above the
    plastic work to failure, so it necks and tears; Johnson-Cook damage erodes the neck."""
    return one_block_toml("ti6al4v", (-5.0e-4, -3.0e-3), (5.0e-4, 3.0e-3), lower=(-1.5e-3, -6.0e-3),
                          upper=(1.5e-3, 6.0e-3), dx=1.0e-4, name="tc4-bar-torn", precision=precision, t_end=t_end,
                          chunk_steps=100, snapshots=snapshots)


def _energy(d):
    total = d["kinetic"] + d["internal"]
    return total, float(np.abs(total - total[0]).max() / total[0])


@pytest.mark.parametrize("precision", ["float32", pytest.param("float64", marks=pytest.mark.slow)])  # (CI time)
def test_water_at_600_m_s_on_tc4(precision, in_precision):
    prep = prepare(parse_scene(water_on_tc4_600(precision)))
    state, nbrs = prep.start()
    res = prep.run(state, nbrs)
    parts = res.state.particles
    total, err = _energy(res.diagnostics)
    water = np.asarray(parts.mat) == prep.built.materials.names.index("water")
    y = np.asarray(parts.x[:, 1]) + prep.built.origin[1]
    depth = float(-y[water].min())  # water below the original interface
    p_max = float(res.diagnostics["p_max"].max())
    print(f"{precision}: {res.steps} steps, energy error {err:.2e}, max p {p_max / 1e9:.2f} GPa, "
          f"water penetration {depth / 1e-5:.2f} dx, failed {res.n_failed}")
    assert res.state.time >= 1.2e-7 * (1 - 1e-6)
    assert err < 2e-3
    assert depth < 1.0e-5  # no interpenetration beyond one particle spacing
    assert p_max > 1.0e9  # the impact is as hard as asked (water-hammer level ~2 GPa at 600 m/s)


@pytest.mark.parametrize("precision", ["float32", pytest.param("float64", marks=pytest.mark.slow)])  # (CI time)
def test_tc4_bar_pulled_to_failure(precision, in_precision):
    prep = prepare(parse_scene(tc4_bar_torn(precision)))
    p = prep.built.particles
    y = np.asarray(p.x[:, 1]) + prep.built.origin[1]
    import jax.numpy as jnp

    from awj_jax.pytree import replace

    v = np.zeros((p.n, 2))
    v[:, 1] = 1000.0 * y / 3.0e-3
    state, nbrs = prep.start(replace(p, v=jnp.asarray(v, p.v.dtype)))
    res = prep.run(state, nbrs)
    total, err = _energy(res.diagnostics)
    sol = res.state.particles.solid
    print(f"{precision}: {res.steps} steps, energy error {err:.2e}, failed {res.n_failed} particles "
          f"(first at t = {res.failures[0]['time'] if res.failures else float('nan'):.3g} s), "
          f"max eps_p {float(sol.eps_p.max()):.3f}")
    assert res.state.time >= 1.5e-6 * (1 - 1e-6)
    assert res.n_failed > 0 and res.failures, "the bar must fail"
    assert res.failures[-1]["total"] == res.n_failed
    assert all(isinstance(i, int) for i in res.failures[0]["new_ids"])
    assert err < 5e-3
    failed = np.asarray(sol.failed)
    assert np.all(np.asarray(sol.S)[failed] == 0.0)
    assert np.all(np.isfinite(np.asarray(res.state.particles.v)[failed]))


def test_run_file_holds_damage_failed_and_stress(tmp_path):
    """The run file of a failing solid: damage, failed flags and the stress tensor in the snapshots."""
    import jax.numpy as jnp

    from awj_jax.io import read_run
    from awj_jax.pytree import replace
    from awj_jax.simulate import run_scene

    text = tc4_bar_torn("float32", t_end=8.0e-7, snapshots=2)
    scene = parse_scene(text)
    prep = prepare(scene)
    y = np.asarray(prep.built.particles.x[:, 1]) + prep.built.origin[1]
    v = np.zeros((prep.built.particles.n, 2))
    v[:, 1] = 1000.0 * y / 3.0e-3
    parts = replace(prep.built.particles, v=jnp.asarray(v, jnp.float32))
    res = run_scene(scene, text, tmp_path / "bar.h5", progress=False, particles=parts)
    last = read_run(tmp_path / "bar.h5").last_snapshot()
    failed = last["failed"].astype(bool)
    assert res.n_failed > 0 and int(failed.sum()) == res.n_failed
    assert last["damage"].max() >= 1.0
    assert last["stress"].shape == (parts.n, 3, 3)
    # failed particles carry no deviatoric stress: sigma = -p I
    assert np.allclose(last["stress"][failed][:, 0, 1], 0.0)
    assert np.allclose(last["stress"][failed][:, 0, 0], -last["p"][failed])
    assert "damage" in (tmp_path / "bar.xdmf").read_text()
