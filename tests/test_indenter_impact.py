"""The SPH cylinder impact (awj_jax/validation/indenter_impact.py): the scene at any dx and speed, the
folded surface its crater is measured on, and (heavy) the coarsest run against the finite elements (the
resolution study itself is in benchmarks/crater.py)."""

import numpy as np
import pytest

from awj_jax.lattice import LATTICE_TOL, spacing_deviations
from awj_jax.validation.indenter_impact import cylinder_scene, folded_surface, radius


@pytest.mark.parametrize("per_radius", [8, 12, 16])
def test_the_cylinder_scene_keeps_its_geometry_at_every_resolution(per_radius):
    dx = 5e-5 / per_radius
    scene = cylinder_scene(dx, 400.0)
    assert scene.discretisation.dx == dx
    assert spacing_deviations(scene, tol=LATTICE_TOL) == []  # every block a whole number of dx
    r = radius(scene)
    assert r == pytest.approx(5e-5, rel=1e-9)
    centre = scene.grains[0].centres[0]
    assert centre[1] - r == pytest.approx(6.25e-6, rel=1e-9)  # the same gap above the block at every dx
    assert tuple(scene.grains[0].velocity) == (0.0, -400.0)


def test_the_folded_surface_averages_both_sides_of_the_axis():
    """A lattice with a V-shaped dent, deeper on the right: the folded profile is the mean of both sides."""
    dx = 1e-6
    xs = (np.arange(-20, 20) + 0.5) * dx
    ys = (np.arange(-10, 0) + 0.5) * dx
    X, Y = np.meshgrid(xs, ys)
    pts = np.stack([X.ravel(), Y.ravel()], axis=1)
    dent = np.where(pts[:, 0] > 0, 4, 2) * dx - np.abs(pts[:, 0])  # right side 4 dx deep at the axis, left 2 dx
    use = pts[:, 1] < -dent.clip(0)
    centres, height = folded_surface(pts, use, 20 * dx, dx, 0.0)
    assert np.allclose(centres, xs[20:], atol=1e-15)
    right = np.array([pts[use & np.isclose(pts[:, 0], c)][:, 1].max() for c in xs[20:]]) + 0.5 * dx
    left = np.array([pts[use & np.isclose(pts[:, 0], -c)][:, 1].max() for c in xs[20:]]) + 0.5 * dx
    np.testing.assert_allclose(height, 0.5 * (left + right), atol=1e-15)
    assert height[0] == pytest.approx(-0.5 * (4 + 2) * dx, abs=1.01 * dx)  # the dent's mean depth at the axis
    assert height[-1] == pytest.approx(0.0, abs=1e-15)  # intact far away


def test_the_coarse_sph_crater_is_near_the_finite_elements():
    """Code to code at the coarsest resolution of the study (R/dx = R/h = 8, 150 m/s, the scene's numerics):
    the crater floor at its deepest within 10 % of the finite elements' depth (measured -7.6 %; the finest
    runs are compared in benchmarks/crater.py, docs/validation.md), and the restitution within 15 %
    (measured +12.7 %). The finite elements see the same block, material, cylinder and time, and their
    kinetic energy is the cylinder's own (half of it on the half model): with the whole cylinder's mass on
    the half model their crater was 64 % deeper."""
    from awj_jax.validation.indenter_impact import fem_cylinder, run_cylinder

    sph = run_cylinder(6.25e-6, 150.0)
    fem = fem_cylinder(8, 150.0)
    err = sph["floor_depth_max"] / fem["depth_max"] - 1.0
    e_err = sph["restitution"] / fem["restitution"] - 1.0
    print(f"floor {sph['floor_depth_max'] * 1e6:.3f} um against {fem['depth_max'] * 1e6:.3f} um ({err:+.1%}); "
          f"e {sph['restitution']:.3f} against {fem['restitution']:.3f} ({e_err:+.1%})")
    assert abs(err) < 0.10
    assert abs(e_err) < 0.15
    assert sph["cushion_at_deepest"] > 0.0  # the tip stays above the floor it presses (the contact's reach)
    assert sph["energy_drift"] < 0.01


def test_the_case_grades_the_figure_furthest_outside_its_tolerance():
    """compared_figures signs each error against the reference and grades only figures with a tolerance and a
    reference; worst_figure picks the largest |error| / tolerance, so the case passes only when all do."""
    import math

    from awj_jax.validation.indenter_impact import compared_figures, worst_figure

    ref = {"depth_max": 10.0, "depth_after_rebound": 8.0, "depth_final_instant": 8.0, "restitution": 0.5,
           "diameter": math.nan, "pile_up": 2.0, "indenter_tip": 10.0}
    run = {"floor_depth_max": 9.7, "depth_rebound_mean": 8.2, "depth_final": 1.0, "restitution": 0.51,
           "diameter": 5.0, "pile_up": 2.3, "depth_max": 1.0}
    row = compared_figures(run, ref)
    assert row["depth_max"]["rel_error"] == pytest.approx(-0.03)
    assert row["depth_max"]["passed"] is True
    assert row["depth_final_instant"]["passed"] is None  # no tolerance: reported, not graded
    assert row["diameter"]["passed"] is None and math.isnan(row["diameter"]["rel_error"])  # no reference
    assert row["pile_up"]["passed"] is False  # +15 % against 10 %
    speed, name, worst = worst_figure({"150": row})
    assert (speed, name) == ("150", "pile_up")  # 1.5 x its tolerance; rebound depth +2.5 % is 0.5 x
    row["pile_up"] = row["pile_up"] | {"rel_error": 0.05, "passed": True}
    assert worst_figure({"150": row})[1] == "depth_max"  # -3 % of 5 % beats +5 % of 10 %


def test_a_case_speed_without_a_reference_is_one_line_before_any_run():
    from awj_jax.schema import ConfigError
    from awj_jax.validation.indenter_impact import run_case

    with pytest.raises(ConfigError, match=r"case.speed = 200 m/s has no finite-element reference: the case "
                                          r"compares at 150, 400 m/s"):
        run_case(("case.speed=200.0",))


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="R/dx 16, the cutting scenes' numerics: the restitution at 400 m/s is +17.1 % "
                   "(0.310 against 0.264), the crater after rebound -12.3 % / -9.4 % at 150 / 400 m/s; tolerance 5 %")
def test_the_cylinder_case_passes():
    """``awj validate cylinder-impact-tc4-fem``: every graded figure within its tolerance (~4 min alone)."""
    from awj_jax.validation import run_case

    r = run_case("cylinder-impact-tc4-fem")
    print(r.summary())
    assert r.passed and r.details["all_passed"]
