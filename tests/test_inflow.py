"""The jet inlet (awj_jax/inflow.py): books, arrivals, the band, the scene checks."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest
from scenes import block, jet_grains, scene_toml

from awj_jax.abrasives.layouts import sample_layouts
from awj_jax.abrasives.stream import layer_spacing
from awj_jax.config import parse_scene, scene_for_seed
from awj_jax.schema import ConfigError

SPEED = 300.0


def inflow_toml(precision="float64", t_end=4.0e-7, grains=True, pool=True, inflow_extra="", seed=3, jet_bottom=1.1e-4,
                jet_top=3.0e-4, velocity=(0.0, -SPEED), layout="random", inflow_jet="jet", extra_blocks=()):
    """A jet 80 um wide fed at 300 m/s through the top of a 0.2 x 0.3 mm box onto a pool of water at rest 0.1 mm
    deep (it hits at 0.03 us; the water-hammer wave reaches the inlet band: the band has a force; the pool leaves
    through the bottom and, with 24 spare slots, the water fed reuses its slots); triangles 50 um high at
    phi = 0.15, one per layer, layers 120 um apart: one in the box at t = 0, one enters at 0.19 us.

    The jet block spans y in [``jet_bottom``, ``jet_top``] at ``velocity``; ``extra_blocks`` (:func:`block`
    texts) follow the pool; ``[inflow]`` feeds the block named ``inflow_jet`` (``inflow_extra``: its other keys)."""
    blocks = [block("water", (-4.0e-5, jet_bottom), (4.0e-5, jet_top), name="jet", velocity=velocity)]
    blocks += [block("water", (-1.0e-4, 0.0), (1.0e-4, 1.0e-4), name="pool")] if pool else []
    grain_group = jet_grains(5.0e-5, concentration=0.15, seed=seed, layout=layout) if grains else ""
    return scene_toml(*blocks, *extra_blocks, lower=(-1.0e-4, 0.0), upper=(1.0e-4, 3.0e-4), dx=1.0e-5,
                      name="inflow-test", precision=precision, t_end=t_end, chunk_steps=40, snapshots=0,
                      extra=f'{grain_group}[inflow]\njet = "{inflow_jet}"\n{inflow_extra}\n')


@pytest.fixture(scope="module")
def fed_run(x64_module):
    """The inflow scene run to 0.4 us in float64 (x64 on for the module from here on)."""
    from awj_jax.simulate import prepare

    scene = parse_scene(inflow_toml(inflow_extra="reserve = 24"))
    prep = prepare(scene)
    state, nbrs = prep.start()
    res = prep.runner.run(state, nbrs, scene.time.t_end)
    return scene, prep, state, res


def test_mass_books_close_to_round_off(fed_run):
    scene, prep, state0, res = fed_run
    d = res.diagnostics
    p0, p = state0.particles, res.state.particles
    m0 = float(np.asarray(p0.mass)[np.asarray(p0.active)].sum())
    m = float(np.asarray(p.mass)[np.asarray(p.active)].sum())
    fed, out = float(d["inflow_mass"][-1]), float(d["mass_outflow"][-1])
    print(f"mass: box {m:.12g} + out {out:.12g} - start {m0:.12g} - fed {fed:.12g} = {m + out - m0 - fed:.3g} kg/m")
    assert fed > 0.25 * m0 and out > 0.0 and float(res.state.inflow.recycled_mass) > 0.0  # slots were reused
    assert abs(m + out - m0 - fed) <= 1e-12 * (m0 + fed)
    assert int(d["inflow_missing"][-1]) == 0 and int(d["inflow_missing_grains"][-1]) == 0


def test_momentum_and_energy_books_close(fed_run):
    """P_box + P_out = P_0 + P_fed + J_inlet to round-off (pair forces are antisymmetric; no walls); the energy
    books close to the integrator's error."""
    from awj_jax.integrate import diagnostics

    scene, prep, state0, res = fed_run
    d, d0 = res.diagnostics, {k: float(v) for k, v in diagnostics(state0).items()}
    scale = abs(float(d["inflow_py"][-1]))
    assert abs(float(d["inlet_impulse_y"][-1])) > 1e-4 * scale  # the water hammer reached the band
    for axis in ("x", "y"):
        miss = (d[f"p{axis}"][-1] + d[f"outflow_p{axis}"][-1] - d0[f"p{axis}"] - d[f"inflow_p{axis}"][-1]
                - d[f"inlet_impulse_{axis}"][-1])
        print(f"momentum {axis}: miss {miss:.3g} of fed {scale:.4g} kg/s; inlet impulse "
              f"{d[f'inlet_impulse_{axis}'][-1]:.3g} N s/m")
        assert abs(miss) <= 1e-10 * scale
    e = d["kinetic"] + d["internal"] + d["contact"] + d["outflow_kinetic"] + d["outflow_internal"]
    fed = d["inflow_kinetic"] + d["inflow_internal"] + d["inlet_work"]
    miss = e[-1] - fed[-1] - (d0["kinetic"] + d0["internal"] + d0["contact"])
    print(f"energy: miss {miss:.3g} J/m of fed {fed[-1]:.4g} J/m")
    assert abs(miss) <= 1e-3 * fed[-1]


def test_band_moves_at_the_jet_velocity(fed_run):
    from awj_jax.inflow import band_mask

    scene, prep, state0, res = fed_run
    p = res.state.particles
    band = np.asarray(band_mask(prep.built.model, p))
    assert band.sum() >= prep.built.model.inflow.columns  # the band holds water
    np.testing.assert_array_equal(np.asarray(p.v)[band], np.broadcast_to([0.0, -SPEED], (int(band.sum()), 2)))


def test_grains_enter_as_their_layout_says(fed_run):
    """The grains fed by t are those of the layout whose centre crossed the entry line by t."""
    scene, prep, state0, res = fed_run
    inlet = prep.built.model.inflow
    y0 = np.asarray(state0.bodies.X)[:, 1]
    d = res.diagnostics
    in_box = int((~np.asarray(state0.inflow.waiting)).sum())
    for k in np.linspace(0, len(d["time"]) - 1, 8).astype(int):
        t = float(d["time"][k])
        due = int((np.asarray(state0.inflow.waiting) & (y0 - SPEED * t <= inlet.entry)).sum())
        # the step that crosses the line feeds it: allow the one step of a crossing at t
        assert abs(int(d["inflow_grains"][k]) - due) <= 1, (t, int(d["inflow_grains"][k]), due)
    assert int(d["inflow_grains"][-1]) >= 1 and in_box >= 1


def test_a_grain_due_next_to_a_grain_in_the_box_is_dropped_not_fed(fed_run):
    """The stream's waiting grain is put just below the entry line. With the grain in the box held within the
    contact support of its disc (slowed near the inlet), it is dropped: not fed, counted, parked at rest far
    above the box and weightless (still waiting), its node slot left inactive. With that grain away it enters."""
    from awj_jax.inflow import feed
    from awj_jax.kernels import SUPPORT
    from awj_jax.physics import rigid as rigid_lib
    from awj_jax.pytree import replace

    scene, prep, state0, res = fed_run
    model, params = prep.built.model, prep.built.params
    inlet = model.inflow
    waiting = np.asarray(state0.inflow.waiting)
    new, old = int(np.flatnonzero(waiting)[0]), int(np.flatnonzero(~waiting)[0])
    X = np.asarray(state0.bodies.X).copy()
    X[new] = [0.0, inlet.entry - 0.1 * model.dx]
    reach = inlet.radius + SUPPORT * model.contact_h

    def fed_with_the_box_grain_at(y):
        X[old] = [0.0, y]
        bodies = replace(state0.bodies, X=jax.numpy.asarray(X))
        parts = rigid_lib.place_nodes(model, state0.particles, bodies)
        p, _, b, inflow = feed(model, params, state0.inflow, parts, state0.rates, bodies, state0.time)
        slot = np.asarray(p.body) == new
        return p, b, inflow, slot

    arms = np.asarray(rigid_lib.node_arm(state0.particles, state0.bodies))[np.asarray(state0.particles.body) == old]
    top = float(np.max(arms[:, 1]))  # the box grain's highest node above its centre
    p, b, inflow, slot = fed_with_the_box_grain_at(X[new, 1] - 0.5 * reach - top)  # that node within reach
    assert int(inflow.blocked_grains) == 1 and int(inflow.grains) == 0
    assert bool(inflow.waiting[new]) and not slot.any()  # not fed: no node carries its body id
    assert float(b.X[new, 1]) > 100.0 * scene.domain.upper[1] and float(np.abs(b.V[new]).max()) == 0.0
    assert float(inflow.grain_mass) == 0.0
    p, b, inflow, slot = fed_with_the_box_grain_at(X[new, 1] - 2.0 * reach - top)  # every node beyond reach
    assert int(inflow.blocked_grains) == 0 and int(inflow.grains) == 1 and slot.any()
    assert not bool(inflow.waiting[new]) and np.asarray(p.active)[slot].all()


def _stream(scene, seed):
    from awj_jax.scene_grains import grain_layout_params

    _, params, _ = grain_layout_params(scene, 0)
    return jax.tree_util.tree_map(lambda a: np.asarray(a[0]), sample_layouts(params, jax.random.PRNGKey(seed)[None]))


def test_arrival_count_follows_the_concentration_within_its_poisson_interval():
    """Over 0.7 ms (1750 layers) the grains that enter are phi d_w v T / A within its Poisson 95 % interval."""
    scene = parse_scene(inflow_toml(precision="float32", t_end=1.0e-3))
    g = scene.grains[0]
    from awj_jax.scene_grains import grain_shape

    shape = grain_shape(g)
    width = 8.0e-5
    lay = _stream(scene, 7)
    dx = scene.discretisation.dx
    entry = scene.domain.upper[1] - shape.circumradius - 0.5 * dx
    y = lay.centres[:, 1] + 1.1e-4  # centres from the jet's lower edge
    t_arrive = np.maximum((y - entry) / SPEED, 0.0)
    window = (0.2e-3, 0.9e-3)
    n = int(((t_arrive > window[0]) & (t_arrive <= window[1])).sum())
    lam = g.concentration * width * SPEED * (window[1] - window[0]) / shape.area
    half = 1.96 * math.sqrt(lam)
    print(f"arrivals in {window} s: {n}, expected {lam:.1f} +- {half:.1f}")
    assert lam > 500
    assert abs(n - lam) <= half
    k, spacing = layer_spacing(shape, width, g.concentration)
    assert spacing >= shape.diameter and k == 1 and len(lay.centres) > 2000


def test_same_key_same_arrivals_and_members_differ():
    from awj_jax.batch import draw_layouts
    from awj_jax.scene import build

    scene = parse_scene(inflow_toml(precision="float32"))
    a = np.asarray(build(scene_for_seed(scene, 5)).bodies.X)
    b = np.asarray(build(scene_for_seed(scene, 5)).bodies.X)
    c = np.asarray(build(scene_for_seed(scene, 6)).bodies.X)
    np.testing.assert_array_equal(a, b)
    assert a.shape == c.shape and not np.array_equal(a[:, 0], c[:, 0])
    batch = draw_layouts(scene, [5, 6])[0]  # one vmapped draw for the batch: member b is seed b alone
    for m, ref in enumerate((a, c)):  # as scene_grains.grain_placement places them, in the run's precision
        centres = np.asarray(batch.centres[m], float) + np.array([0.0, 1.1e-4]) - np.asarray(scene.domain.lower)
        np.testing.assert_array_equal(centres.astype(ref.dtype), ref)


def test_scene_without_inflow_compiles_no_inlet():
    from awj_jax.scene import build

    built = build(parse_scene(inflow_toml(precision="float32", grains=False).split("[inflow]")[0]))
    assert built.model.inflow is None and built.particles.n == 19 * 8 + 10 * 20  # no spare slots either


def test_a_longer_stream_keeps_the_layers_of_a_shorter_one():
    """Layer j is drawn from fold_in(key, j): a longer run (or another speed) sees the same first grains."""
    from awj_jax.scene import build

    short = build(parse_scene(inflow_toml(precision="float32"))).bodies
    long = build(parse_scene(inflow_toml(precision="float32", t_end=2.0e-6))).bodies
    assert long.n > short.n
    np.testing.assert_array_equal(np.asarray(long.X)[:short.n], np.asarray(short.X))
    np.testing.assert_array_equal(np.asarray(long.theta)[:short.n], np.asarray(short.theta))


@pytest.mark.parametrize("change, message", [
    ("band_rows = 20", "overlaps blocks[1] (target, role = 'solid')"),
    ("band_rows = 9", "reaches below the jet block"),
])
def test_an_inflow_band_over_a_solid_is_a_clear_error(change, message):
    target = block("ti6al4v", (-1.0e-4, 0.0), (1.0e-4, 1.2e-4), role="solid", name="target")
    text = inflow_toml(precision="float32", grains=False, pool=False, inflow_extra=change, jet_bottom=2.2e-4,
                       extra_blocks=[target])
    with pytest.raises(ConfigError) as err:
        parse_scene(text)
    assert message in str(err.value)


@pytest.mark.parametrize("change, message", [
    ({"jet_top": 2.9e-4}, "must be the domain's upper edge"),
    ({"velocity": (10.0, -SPEED)}, "feeds along -y"),
    ({"inflow_jet": "nozzle"}, "names no block"),
    ({"layout": "uniform"}, "needs layout = 'random' with concentration"),
])
def test_bad_inflow_scenes_are_clear_errors(change, message):
    with pytest.raises(ConfigError) as err:
        parse_scene(inflow_toml(precision="float32", **change))
    assert message in str(err.value)
