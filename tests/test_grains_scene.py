"""[[grains]] in scenes: placement, the fluid they displace, and clear errors for bad input."""

import numpy as np
import pytest
from scenes import jet_on_plate_toml

from awj_jax.abrasives import triangle
from awj_jax.abrasives.insert import signed_distance
from awj_jax.config import parse_scene
from awj_jax.scene import build
from awj_jax.schema import ConfigError


def base(domain=""):
    """A water jet 1.6 mm long at 170 m/s above a TC4 plate 0.1 mm thick (``domain``: extra [domain] lines)."""
    return jet_on_plate_toml(plate=((-5.0e-4, 0.0), (5.0e-4, 1.0e-4)), jet=((-4.0e-4, 2.0e-4), (4.0e-4, 1.8e-3)),
                             speed=170.0, name="g", lower=(-5.0e-4, 0.0), upper=(5.0e-4, 2.0e-3), dx=2.0e-5,
                             t_end=1e-7, domain=domain)


def grains(body, domain=""):
    return base(domain) + "[[grains]]\n" + body


def test_random_layout_fills_the_jet_and_displaces_its_water():
    scene = parse_scene(grains('size = 1.0e-4\nlayout = "random"\njet = "jet"\nconcentration = 0.05\nseed = 3\n'))
    b = build(scene)
    p = b.particles
    body = np.asarray(p.body)
    n = int(b.bodies.n)
    h = 1.0e-4
    assert n == round(0.05 * 8e-4 * 1.6e-3 / (np.sqrt(3) * h * h / 3))
    # every grain moves with the jet, at a random angle
    np.testing.assert_allclose(np.asarray(b.bodies.V), np.tile([0.0, -170.0], (n, 1)))
    assert np.std(np.asarray(b.bodies.theta)) > 0.1
    # no water particle within 0.5 dx of a grain; water that was there is gone
    water = (body < 0) & (np.asarray(p.mat) == b.materials.names.index("water"))
    x = np.asarray(p.x, np.float64)
    d = signed_distance(triangle(h), np.asarray(b.bodies.X, np.float64), np.asarray(b.bodies.theta, np.float64),
                        x[water])
    assert d.min() >= 0.5 * 2e-5 * (1 - 1e-4)
    lattice_water = 40 * 80
    assert water.sum() < lattice_water - n * 0.9 * (np.sqrt(3) * h * h / 3) / (2e-5) ** 2
    # the nodes of a grain: its centroid is the body's centre (up to the float32 lattice)
    for k in range(n):
        nodes = x[body == k]
        assert nodes.shape[0] > 20
        m = np.asarray(p.mass)[body == k]
        com = (m[:, None] * nodes).sum(0) / m.sum()
        np.testing.assert_allclose(com, np.asarray(b.bodies.X)[k], atol=1e-3 * 2e-5)


def test_same_seed_same_grains_other_seed_other_grains():
    a = build(parse_scene(grains('size = 1.0e-4\nlayout = "random"\njet = "jet"\ncount = 6\nseed = 1\n')))
    b = build(parse_scene(grains('size = 1.0e-4\nlayout = "random"\njet = "jet"\ncount = 6\nseed = 1\n')))
    c = build(parse_scene(grains('size = 1.0e-4\nlayout = "random"\njet = "jet"\ncount = 6\nseed = 2\n')))
    np.testing.assert_array_equal(np.asarray(a.bodies.X), np.asarray(b.bodies.X))
    assert np.abs(np.asarray(a.bodies.X) - np.asarray(c.bodies.X)).max() > 1e-6


@pytest.mark.parametrize("layout", ["single-row", "double-row", "uniform"])
def test_comparison_layouts_build(layout):
    b = build(parse_scene(grains(f'size = 1.0e-4\nlayout = "{layout}"\njet = "jet"\ncount = 6\n')))
    X = np.asarray(b.bodies.X) + np.asarray(b.origin)
    assert b.bodies.n == 6
    if layout == "single-row":
        np.testing.assert_allclose(X[:, 0], 0.0, atol=1e-9)
    if layout == "double-row":
        np.testing.assert_allclose(np.abs(X[:, 0]), 2e-4, rtol=1e-6)


@pytest.mark.parametrize("body, words", [
    ('shape = "polygon"\n', "at least 3 vertices"),
    ('size = 1e-4\ncentres = [[0.0, 1e-3]]\nangles = []\n', "one angle per grain"),
    ('size = 1e-4\nlayout = "random"\nconcentration = 0.05\n', "needs jet"),
    ('size = 1e-4\nlayout = "random"\njet = "nozzle"\nconcentration = 0.05\n', "names no block"),
    ('size = 1e-4\nlayout = "random"\njet = "plate"\nconcentration = 0.05\n', "rectangular fluid block"),
    ('size = 1e-4\nconcentration = 1.5\nlayout = "random"\njet = "jet"\n', "concentration"),
])
def test_bad_grain_specs_name_the_problem(body, words):
    with pytest.raises(ConfigError, match=words):
        parse_scene(grains(body))


@pytest.mark.parametrize("body, words", [
    ('size = 1e-4\nlayout = "random"\njet = "jet"\nconcentration = 0.6\n', "fit"),
    ('size = 1e-4\ncentres = [[0.0, 1.0e-4]]\nangles = [0.0]\n', "wall or solid particle"),
    ('size = 1e-4\ncentres = [[0.0, 1.0e-3], [0.5e-4, 1.0e-3]]\nangles = [0.0, 0.0]\n', "overlap"),
    ('size = 1e-4\ncentres = [[4.9e-4, 1.0e-3]]\nangles = [0.0]\n', "pokes out of the domain"),
])
def test_impossible_placements_are_errors(body, words):
    with pytest.raises(ConfigError, match=words):
        build(parse_scene(grains(body)))


def test_grains_refuse_symmetry_planes():
    text = grains('size = 1e-4\ncentres = [[0.0, 1.0e-3]]\nangles = [0.0]\n', domain="mirror_y = true")
    with pytest.raises(ConfigError, match="mirror planes"):
        parse_scene(text)


def test_the_fed_jet_is_taken_once_and_its_stream_slots_fill_the_inlet():
    """scene_grains: the fed jet's lattice (columns, top row, band) and the stream's node slots are what the
    built Inlet holds."""
    from awj_jax.config import load_scene
    from awj_jax.scene_grains import fed_jet, grain_shape

    scene, _ = load_scene("cutting-long")
    fed = fed_jet(scene)
    built = build(scene)
    inlet = built.model.inflow
    assert (inlet.block, inlet.columns, inlet.x0, inlet.y_row, inlet.band) == (
        fed.block, fed.columns, fed.x0, fed.y_row, fed.band)
    shape = grain_shape(scene.grains[fed.stream])
    assert inlet.entry == fed.entry(shape) - scene.domain.lower[1]
    dx = scene.discretisation.dx
    assert fed.band == pytest.approx(fed.y_row + 0.5 * dx - fed.band_rows * dx)
    assert inlet.sets * inlet.set_rows == int(np.asarray(built.particles.body >= 0).sum())
    assert fed_jet(load_scene("cutting")[0]) is None
