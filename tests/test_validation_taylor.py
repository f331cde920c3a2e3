"""Taylor bar cases (axisymmetric OFHC copper at 146 m/s, 42CrMo4 steel at 287 m/s): measurement helpers and
the cases themselves."""

import numpy as np
import pytest

from awj_jax.config import load_scene
from awj_jax.scene import build
from awj_jax.schema import ConfigError
from awj_jax.validation import run_case
from awj_jax.validation.taylor_bar import FACE_DIAMETER_MM, FINAL_LENGTH_MM, STEEL_287, fem_reference, measure


def test_measure_reads_the_undeformed_bar():
    scene, _ = load_scene("taylor-bar-cu-146")
    parts = build(scene).particles
    length, diameter = measure(parts, scene.discretisation.dx)
    assert length == pytest.approx(25.4e-3, rel=1e-6)
    assert diameter == pytest.approx(7.62e-3, rel=1e-6)
    assert (FINAL_LENGTH_MM, FACE_DIAMETER_MM) == (18.69, 10.67)


def test_the_fits_and_the_validation_measure_the_bar_by_one_rule():
    """observables.bar_length / bar_face_diameter (the fits') and taylor_bar.measure (awj validate) are one rule
    (observables.bar_extent on the intact particles): a failed top row is left out of both."""
    from types import SimpleNamespace

    from awj_jax import observables as ob
    from awj_jax.pytree import replace

    scene, _ = load_scene("taylor-bar-cu-146")
    built = build(scene)
    dx = scene.discretisation.dx
    parts = built.particles
    y = np.asarray(parts.x[:, 1])
    top = y > y.max() - 0.5 * dx
    parts = replace(parts, solid=replace(parts.solid, failed=parts.solid.failed | top))
    length, diameter = measure(parts, dx)
    assert length == pytest.approx(25.4e-3 - dx, rel=1e-6) and diameter == pytest.approx(7.62e-3, rel=1e-6)
    state = SimpleNamespace(particles=parts)
    assert float(ob.bar_length(scene)(built, state)) == pytest.approx(length, rel=1e-6)
    assert float(ob.bar_face_diameter(scene)(built, state)) == pytest.approx(diameter, rel=1e-6)
    assert measure(built.particles, dx) == bar_extent_of(built.particles, dx)


def bar_extent_of(particles, dx):
    """The rule written out on the host: the highest active particle + dx/2, the lowest row's widest + dx/2."""
    x = np.asarray(particles.x, dtype=np.float64)[np.asarray(particles.active)]
    face = x[:, 1] < x[:, 1].min() + 0.5 * dx
    return float(x[:, 1].max() + 0.5 * dx), float(2.0 * (x[face, 0].max() + 0.5 * dx))


def test_steel_scene_is_the_benchmark_bar():
    scene, _ = load_scene(STEEL_287.scene)
    parts = build(scene).particles
    length, diameter = measure(parts, scene.discretisation.dx)
    assert length == pytest.approx(32.4e-3, rel=1e-6)
    assert diameter == pytest.approx(6.4e-3, rel=1e-6)
    assert float(-parts.v[:, 1].max()) == pytest.approx(287.0)
    assert (STEEL_287.length_mm, STEEL_287.diameter_mm) == pytest.approx((26.54, 11.155))


@pytest.mark.parametrize("case", ["taylor-bar-cu-146", STEEL_287.scene])
@pytest.mark.parametrize("override, msg", [("blocks[0].velocity=[0.0, 146.0]", "towards the anvil"),
                                           ("discretisation.dx=3.81e-4", "must divide the bar (length|radius)")])
def test_case_parameters_are_checked(case, override, msg):
    if "dx=" in override and case == STEEL_287.scene:
        override = "discretisation.dx=3.0e-4"  # divides neither 3.2 nor 32.4 mm
    with pytest.raises(ConfigError, match=msg):
        run_case(case, [override])


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="final length 19.81 mm vs 18.69 mm (+6.0 %) at R0/dx = 15; finite elements "
                   "with the same constants give 19.81 mm (+6 %): the Johnson-Cook constants, not the numerics")
def test_taylor_bar_matches_johnson_cook_1983():
    r = run_case("taylor-bar-cu-146")
    print(r.summary(), r.details)
    assert np.isfinite(r.measured)
    assert r.details["kinetic_energy_left"] < 0.01  # the bar has come to rest
    assert r.passed, r.summary()


@pytest.mark.slow
def test_steel_taylor_bar_matches_fem():
    """At R0/dx = 16 with the scene's reconstructed viscosity and density diffusion: 26.66 mm (+0.45 %) and an
    11.32 mm face (+1.5 %) against DynELA/Abaqus, energy error 0.20 % (taylor_bar.simulate); without the
    diffusion the energy error was 5.1 % (a few foot particles blew up at 77 us), with Monaghan's plain term the
    face was 10.26 mm (-8.0 %). At rest: energy error and kinetic energy left under 1 % of the impact's."""
    r = run_case(STEEL_287.scene)
    print(r.summary(), r.details)
    assert r.details["kinetic_energy_left"] < 0.01 and r.details["energy_error"] < 0.01
    assert r.passed, r.summary()


def test_fem_reference_runs_the_scene_bar():
    """The code-to-code copper case builds its finite-element bar from the scene (radius, length, speed,
    material, end time); on a coarse mesh the bar shortens and spreads and comes to rest."""
    scene, _ = load_scene("taylor-bar-cu-146")
    length, diameter, res = fem_reference(scene, nr=2)
    assert (res.nr, res.nz) == (2, 13)
    assert res.t_end >= scene.time.t_end
    assert 0.7 * 25.4e-3 < length < 0.85 * 25.4e-3
    assert 1.3 * 7.62e-3 < diameter < 1.8 * 7.62e-3
    assert res.kinetic_left < 0.01


@pytest.mark.slow
def test_fem_steel_bar_matches_dynela_and_abaqus():
    """The finite-element reference itself against the other codes' steel bar (DynELA/Abaqus, docs/references.md):
    length to 1 %, face diameter to 3 % at 8 elements across the radius."""
    scene, _ = load_scene(STEEL_287.scene)
    length, diameter, res = fem_reference(scene, nr=8)
    print(f"FEM steel bar: length {1e3 * length:.3f} mm (ref {STEEL_287.length_mm}), face diameter "
          f"{1e3 * diameter:.3f} mm (ref {STEEL_287.diameter_mm}), {res.steps} steps, {res.wall_s:.0f} s")
    assert abs(1e3 * length / STEEL_287.length_mm - 1.0) < 0.01
    assert abs(1e3 * diameter / STEEL_287.diameter_mm - 1.0) < 0.03


@pytest.mark.slow
def test_copper_taylor_bar_matches_fem():
    """At the scene's R0/dx = 15 (reconstructed viscosity, density diffusion 0.1): 19.81 mm (-0.03 %) and an
    11.83 mm face (-2.1 %) against the finite elements, energy error 0.06 %; without the diffusion
    +0.60 % and -6.5 %, which failed on the face."""
    r = run_case("taylor-bar-cu-146-fem")
    print(r.summary(), r.details)
    assert r.details["fem"]["kinetic_energy_left"] < 0.01 and r.details["kinetic_energy_left"] < 0.01
    assert r.details["energy_error"] < 0.01
    assert r.passed, r.summary()


@pytest.mark.slow
def test_copper_taylor_bar_matches_fem_at_r0_dx_30():
    """At R0/dx = 30 (6000 particles): 19.87 mm (+0.30 %) and a 12.03 mm face (-0.44 %)
    against the finite elements, energy error 0.016 % (the resolution study; without the density diffusion
    +0.58 % and -3.85 %)."""
    r = run_case("taylor-bar-cu-146-fem", ["discretisation.dx=0.000127"])
    print(r.summary(), r.details)
    assert r.details["fem"]["kinetic_energy_left"] < 0.01 and r.details["kinetic_energy_left"] < 0.01
    assert r.details["energy_error"] < 0.01
    assert r.passed, r.summary()


@pytest.mark.slow
def test_fitted_copper_taylor_bar_matches_johnson_cook_1983():
    """copper-ofhc-fit (fitted through the finite elements) in the SPH bar at R0/dx = 15 with the scene's
    reconstructed viscosity and density diffusion: 18.66 mm (-0.18 %) and a 10.43 mm face (-2.2 %) against the
    1983 test (without the diffusion 18.95 mm, +1.4 %, and 10.37 mm, -2.8 %)."""
    r = run_case("taylor-bar-cu-fit")
    print(r.summary(), r.details)
    assert r.details["kinetic_energy_left"] < 0.01
    assert r.passed, r.summary()
