"""The run's precision: building a float64 scene never switches JAX's x64 mode, it needs it on (scoped or at
the program's start), and the command line switches it on for a float64 scene."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from scenes import periodic_box_toml

from awj_jax import precision
from awj_jax.config import load_scene, parse_scene
from awj_jax.scene import build
from awj_jax.schema import ConfigError


def _box(p):
    return parse_scene(periodic_box_toml(n=6, precision=p))


def test_a_float64_build_without_x64_is_a_one_line_error_naming_the_key():
    with jax.enable_x64(False):
        with pytest.raises(ConfigError) as err:
            build(_box("float64"))
        assert not jax.config.jax_enable_x64  # the build did not switch it on
    msg = str(err.value)
    assert "\n" not in msg and "discretisation.precision" in msg and "awj_jax.precision.float64()" in msg


def test_the_scoped_switch_builds_float64_and_leaves_the_mode_as_it_found_it():
    with jax.enable_x64(False):
        with precision.float64():
            assert precision.x64_enabled()
            b = build(_box("float64"))
            assert b.particles.x.dtype == np.float64 and b.particles.rho.dtype == np.float64
        assert not jax.config.jax_enable_x64
        b32 = build(_box("float32"))  # a float32 scene needs nothing
        assert b32.particles.x.dtype == np.float32
        assert not jax.config.jax_enable_x64
    np.testing.assert_array_equal(np.asarray(b.particles.x, np.float32), np.asarray(b32.particles.x))


def test_scope_is_float64_for_float64_only():
    with jax.enable_x64(False):
        with precision.scope("float32"):
            assert not precision.x64_enabled()
        with precision.scope("float64"):
            assert precision.x64_enabled()
        assert not precision.x64_enabled()


def test_requested_reads_the_last_precision_override():
    assert precision.requested([]) == "float32"
    assert precision.requested((), "float64") == "float64"
    assert precision.requested(["time.t_end=1e-6", "discretisation.precision=float64"]) == "float64"
    assert precision.requested(["discretisation.precision=float64", "discretisation.precision = 'float32'"]) \
        == "float32"


def test_switch_on_is_process_wide_and_only_for_float64():
    with jax.enable_x64(False):
        precision.switch_on("float32")
        assert not precision.x64_enabled()
    old = jax.config.jax_enable_x64
    try:
        jax.config.update("jax_enable_x64", False)
        precision.switch_on("float64")
        assert jax.config.jax_enable_x64
    finally:
        jax.config.update("jax_enable_x64", old)


def test_a_validation_case_declares_its_scenes_precision():
    """run_case scopes a case to the precision its scene asks for (Case.precision)."""
    from awj_jax.validation import _registry

    cases = _registry()
    for name in ("grain-free-motion", "grain-collision"):
        assert cases[name].precision == load_scene(name)[0].discretisation.precision == "float64"
    assert cases["water-hammer"].precision == load_scene("water-hammer")[0].discretisation.precision
