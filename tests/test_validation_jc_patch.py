"""Validation cases jc-uniaxial-strain and jc-simple-shear: driven patch vs the Johnson-Cook path."""

import dataclasses

import numpy as np
import pytest

from awj_jax.config import load_scene
from awj_jax.materials import TI6AL4V, resolve
from awj_jax.schema import ConfigError
from awj_jax.validation import list_cases, run_case
from awj_jax.validation.jc_patch_driver import velocity_gradient
from awj_jax.validation.jc_reference import reference_path, rigid_plastic_curve

CASES = ["jc-uniaxial-strain", "jc-simple-shear"]


def test_cases_are_registered():
    assert set(CASES) <= set(list_cases())


def test_scene_material_is_the_library_tc4_without_failure():
    scene, _ = load_scene("jc-patch")
    (mat,) = resolve([scene.blocks[0].material], scene.materials)
    assert mat.failure == "none"
    skip = {"failure", "jc_d1", "jc_d2", "jc_d3", "jc_d4", "jc_d5", "source"}
    for f in dataclasses.fields(mat):
        if f.name not in skip:
            a, b = getattr(mat, f.name), getattr(TI6AL4V, f.name)
            assert a == (pytest.approx(b, rel=1e-12) if isinstance(b, float) else b), f.name


def test_reference_approaches_the_closed_form_jc_curve():
    """In the plastic range the ODE sits on sigma_y(eps_p, rigid-plastic rate, T) (uniaxial strain: to the
    small correction of the plastic rate by the hardening, ~H/3G)."""
    rate = 1.0e4
    times = np.linspace(0.0, 0.3 / rate, 31)[1:]
    ref = reference_path(TI6AL4V, velocity_gradient("uniaxial", rate), times)
    late = times * rate > 0.1
    closed = rigid_plastic_curve(TI6AL4V, ref["eps_p"], 2.0 / 3.0 * rate, ref["T"])
    assert np.max(np.abs(ref["seq"][late] / closed[late] - 1.0)) < 1e-3
    # uniaxial strain: S = diag(s, -2s, s), so sigma_yy - sigma_xx = -sigma_eq; heating raised T
    S = ref["S"][-1]
    assert S[1, 1] - S[0, 0] == pytest.approx(-ref["seq"][-1], rel=1e-9)
    assert S[2, 2] == pytest.approx(S[0, 0], rel=1e-9)
    assert ref["T"][-1] > TI6AL4V.t_room + 50.0
    assert ref["rho"][-1] == pytest.approx(TI6AL4V.rho0 * np.exp(0.3), rel=1e-8)


@pytest.mark.parametrize("name", CASES)
def test_case_float32(name):
    r = run_case(name)
    print(r.summary())
    assert r.details["precision"] == "float32"
    assert r.details["n_failed"] == 0 and r.details["interior_particles"] >= 20
    assert all(lv["plastic"] for lv in r.details["levels"])
    assert r.passed, r.summary()


@pytest.mark.parametrize("name", CASES)
def test_case_float64(name):  # run_case scopes x64 to the case
    r = run_case(name, ["discretisation.precision=float64"])
    print(r.summary())
    assert r.details["precision"] == "float64"
    assert r.passed, r.summary()


def test_reference_follows_material_overrides():
    """--set of a material constant moves the reference (computed from the scene's record)."""
    scene, _ = load_scene("jc-patch", ["materials[0].jc_b=5.0e8"])
    (mat,) = resolve(["ti6al4v"], scene.materials)
    t = np.array([3.0e-5])
    soft = reference_path(mat, velocity_gradient("shear", 1.0e4), t)["seq"][0]
    hard = reference_path(TI6AL4V, velocity_gradient("shear", 1.0e4), t)["seq"][0]
    assert soft < 0.97 * hard


@pytest.mark.parametrize("name, override, field", [
    ("jc-uniaxial-strain", "case.uniaxial_rate=-1.0e4", "case.uniaxial_rate"),
    ("jc-simple-shear", "case.shear_rate=0.0", "case.shear_rate"),
    ("jc-simple-shear", "case.shear_strain=3.0", "case.shear_strain"),
    ("jc-uniaxial-strain", "case.steps=10", "case.steps"),
    ("jc-uniaxial-strain", "case.uniaxal_rate=1.0", "uniaxal_rate"),
])
def test_bad_case_parameter_names_the_field(name, override, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        run_case(name, [override])
