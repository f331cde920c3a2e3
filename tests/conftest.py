"""Shared fixtures: float64 switched on per test, and the float64 switch scoped to the test that set it.

JAX's x64 mode is process-wide, and building a float64 scene switches it on (awj_jax.scene.dtype_of).
Two autouse fixtures keep one test's setting from reaching another: each module starts with the setting
the process had before it and gives it back at its end, and each test gives back the setting it found
(after the module's own fixtures ran, so a module whose fixture builds a float64 scene keeps float64 for
its tests, and only for them).

The tests call the command line in-process, and the command line turns on JAX's persistent compilation
cache for the whole process (awj_jax/compile_cache.py). The suite turns it off (AWJ_COMPILE_CACHE=off,
which subprocesses inherit): tests do not write into the user's cache, and two xdist workers do not share
one folder that JAX writes without locking. tests/test_compile_cache.py sets the variable itself.
"""

from __future__ import annotations

import os

import jax
import pytest

os.environ["AWJ_COMPILE_CACHE"] = "off"


def _restore(old: bool) -> None:
    if jax.config.jax_enable_x64 != old:
        jax.config.update("jax_enable_x64", old)


@pytest.fixture(scope="module", autouse=True)
def _x64_per_module():
    old = jax.config.jax_enable_x64
    yield
    _restore(old)


@pytest.fixture(autouse=True)
def _x64_per_test():
    old = jax.config.jax_enable_x64
    yield
    _restore(old)


@pytest.fixture
def x64():
    """Run a test in float64 (restores the previous setting afterwards)."""
    old = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    yield
    _restore(old)
