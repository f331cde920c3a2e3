"""Scene checks (awj_jax/scene.py): a block is filled exactly where it is written at any dx, with masses from
its spacing; a thin block whose spacing is far from dx warns (strict: any spacing off dx fails) naming the
block and the spacing; a float32 and a float64 build hold the same particles; a grain larger than its jet is
an error naming the group, the grain size and the jet width."""

import warnings

import numpy as np
import pytest
from helpers import periodic_box_toml

from awj_jax import precision
from awj_jax.cli import main
from awj_jax.config import builtin_scenes, load_scene, parse_scene
from awj_jax.lattice import LATTICE_TOL, LatticeWarning, check_lattice, spacing_deviations
from awj_jax.scene import build
from awj_jax.scene_grains import grain_layout_params
from awj_jax.schema import ConfigError

DX = 1e-4
BOX = periodic_box_toml(n=8, dx=DX, height=0.5)  # one block [0, 8 dx] x [0, 4 dx]


def test_blocks_that_are_whole_numbers_of_dx_have_spacing_dx():
    assert spacing_deviations(parse_scene(BOX), tol=LATTICE_TOL) == []


def test_a_thin_block_warns_and_strict_refuses_a_spacing_off_dx():
    scene = parse_scene(BOX, ["blocks[0].upper=[8e-4, 1.3e-4]", "blocks[0].name=slab"])  # 1.3 dx: one row
    with pytest.warns(LatticeWarning, match=r"blocks\[0\] \(slab\) is 0\.00013 m along y = 1\.3 dx: its 1 "
                                            r"particles are 0\.00013 m apart \(\+30\.00% of dx = 0\.0001 m\)"):
        check_lattice(scene)
    with pytest.raises(ConfigError, match=r"blocks\[0\] \(slab\) is 0\.00013 m along y.*whole number of dx "
                                          r"\(--strict\)"):
        check_lattice(scene, strict=True)
    mild = parse_scene(BOX, ["blocks[0].upper=[8e-4, 4.3e-4]"])  # 4 rows of 1.075 dx: no warning, strict refuses
    with warnings.catch_warnings():
        warnings.simplefilter("error", LatticeWarning)
        check_lattice(mild)
    with pytest.raises(ConfigError, match=r"\+7\.50% of dx"):
        check_lattice(mild, strict=True)


def test_the_mass_of_a_block_off_the_lattice_is_rho0_times_its_area(x64):
    """A block of 8 dx x 3.7 dx holds 8 x 4 particles of area dx x 0.925 dx: its mass is rho0 8 dx 3.7 dx."""
    scene = parse_scene(BOX, ["blocks[0].upper=[8e-4, 4.3e-4]", "blocks[0].lower=[0.0, 0.6e-4]"])
    built = build(scene)
    rho0 = float(built.params.materials.rho0[0])
    assert built.particles.n == 32
    np.testing.assert_allclose(float(np.asarray(built.particles.mass, np.float64).sum()),
                               rho0 * 8 * DX * 3.7 * DX, rtol=1e-6)


def test_builtin_scenes_are_whole_numbers_of_dx():
    """Every built-in scene, and the grain-impact-tc4 resolution study at each of its dx, fills its blocks at
    spacing dx."""
    for name in builtin_scenes():
        scene, _ = load_scene(name)
        assert spacing_deviations(scene, tol=LATTICE_TOL) == [], name
        for key in ("dx_coarse", "dx_fine"):
            if key in scene.case:
                sc, _ = load_scene(name, [f"discretisation.dx={scene.case[key]!r}"])
                assert spacing_deviations(sc, tol=LATTICE_TOL) == [], (name, key)
    check_lattice(load_scene("cutting")[0], strict=True)


@pytest.mark.parametrize("dx", [2e-5, 1.4e-5, 7e-6])
def test_a_resolution_study_changes_dx_only(dx):
    """The cutting scene at another dx: every block covers the extent it is written with, its mass is rho0
    times that area, the grain layout of a seed is the one of the scene's own dx, and float32 and float64
    hold the same particles."""
    base = build(load_scene("cutting")[0])
    builds = {}
    for p in ("float32", "float64"):
        with precision.scope(p):
            builds[p] = build(load_scene("cutting", [f"discretisation.dx={dx!r}", f"discretisation.precision={p}"])[0])
    b32, b64 = builds["float32"], builds["float64"]
    scene = load_scene("cutting", [f"discretisation.dx={dx!r}"])[0]
    assert b32.particles.n == b64.particles.n
    np.testing.assert_array_equal(np.asarray(b32.particles.x), np.asarray(b64.particles.x, np.float32))
    np.testing.assert_array_equal(np.asarray(b32.particles.body), np.asarray(b64.particles.body))
    for b in (b32, base):  # one layout at every dx (positions and angles as drawn, float32)
        np.testing.assert_array_equal(np.asarray(b.bodies.X, np.float32), np.asarray(b64.bodies.X, np.float32))
        np.testing.assert_array_equal(np.asarray(b.bodies.theta), np.asarray(b64.bodies.theta, np.float32))
    x = np.asarray(b64.particles.x) + np.asarray(b64.origin)
    mass = np.asarray(b64.particles.mass)
    rho0 = np.asarray(b64.params.materials.rho0)[np.asarray(b64.particles.mat)]
    for i, block in enumerate(scene.blocks):
        mine = (np.asarray(b64.block) == i) & (np.asarray(b64.particles.body) < 0)
        (x0, y0), (x1, y1) = block.bounds
        if block.role != "fluid":  # the jet's water around the grains is displaced
            np.testing.assert_allclose(mass[mine].sum(), rho0[mine][0] * (x1 - x0) * (y1 - y0), rtol=1e-12)
        sx, sy = (np.ptp(np.unique(x[mine][:, a])) / (len(np.unique(x[mine][:, a])) - 1) for a in (0, 1))
        np.testing.assert_allclose([x[mine][:, 0].min() - sx / 2, x[mine][:, 0].max() + sx / 2], [x0, x1], rtol=0,
                                   atol=1e-12)
        np.testing.assert_allclose(x[mine][:, 1].max() + sy / 2, y1, rtol=0, atol=1e-12)


def test_strict_run_stops_before_running(tmp_path, capsys):
    out = tmp_path / "off.h5"
    assert main(["run", "cutting", "--strict", "--set", "blocks[0].upper=[4.0e-4, 0.3e-5]", "--out", str(out),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "blocks[0] (target) is 0.000243 m along y = 24.3 dx: its 24 particles are 1.0125e-05 m apart" in err
    assert "--strict" in err
    assert not out.exists()


@pytest.mark.parametrize("override, what, extent", [
    ("grains[0].size=4e-4", "width d_w", "0.0004"),  # D = 4/3 h = 533 um across a 400 um jet
    ("blocks[4].upper=[2.0e-4, 1.1e-4]", "length l_w", "8e-05"),  # the 80 um long jet, D = 133 um
])
def test_a_grain_larger_than_its_jet_is_an_error(override, what, extent):
    scene, _ = load_scene("cutting", [override])
    with pytest.raises(ConfigError) as err:
        grain_layout_params(scene, 0)
    msg = str(err.value)
    print(msg)
    assert msg.startswith("grains[0] (garnet): the triangle grain (size = ")
    assert "circumscribed diameter D = " in msg and f"larger than its jet 'jet': jet {what} = {extent} m < D" in msg


def test_a_grain_that_just_fits_is_accepted():
    d = 4.0 / 3.0 * 1e-4  # the cutting scene's grain: h = 100 um, D = 133 um; a jet exactly D wide
    scene, _ = load_scene("cutting", [f"blocks[4].lower=[{-d / 2!r}, 3.0e-5]", f"blocks[4].upper=[{d / 2!r}, 4.8e-4]",
                                      "grains[0].layout=single-row"])
    shape, params, _ = grain_layout_params(scene, 0)
    assert params.n_grains == 1 and np.isclose(shape.diameter, d)
