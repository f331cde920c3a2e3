"""The floating-point precision of a run, and JAX's x64 mode it needs.

A scene's ``discretisation.precision`` is "float32" (the default) or "float64". JAX computes in float64 only
with its x64 mode on; without it a float64 array silently becomes float32. Building a scene never switches
the mode: :func:`awj_jax.scene.build` of a float64 scene with the mode off is a ConfigError (:func:`require`).
The mode is chosen by whoever runs the program:

* the command line switches it on once, at its start (:func:`switch_on`): ``awj run``, ``montecarlo`` and
  ``fit`` when their scene asks for float64, ``awj validate`` when ``--set discretisation.precision=float64``
  does (a case whose own scene is float64 runs in its scope, below);
* a library user switches it on for a block of code (the whole build and run, the results read inside)::

      from awj_jax import precision
      with precision.float64():
          built = build(scene)
          ...

  or for the whole program at start (``JAX_ENABLE_X64=1`` in the environment, or
  ``jax.config.update("jax_enable_x64", True)`` before any array is made);
* a driver that loads its own scene and returns host numbers (a validation case, a Monte Carlo worker's
  task) runs inside :func:`scope` of that scene's precision.

The scoped switch is JAX's ``jax.enable_x64`` context: it holds for the current thread, and arrays made inside
it are used inside it (a float64 array handed to JAX outside the scope is truncated to float32).
"""

from __future__ import annotations

import contextlib

import jax

from awj_jax.schema import ConfigError

PRECISIONS = ("float32", "float64")
KEY = "discretisation.precision"


def x64_enabled() -> bool:
    """Whether JAX's x64 mode is on here (this thread, inside any scope)."""
    return bool(jax.config.jax_enable_x64)


def float64():
    """A context manager: JAX's x64 mode on inside it, the setting before it restored after."""
    return jax.enable_x64(True)


def scope(precision: str):
    """A context manager for a run in ``precision``: :func:`float64` for "float64", the current setting
    unchanged for "float32" (a float32 scene builds float32 arrays in either mode)."""
    return float64() if precision == "float64" else contextlib.nullcontext()


def requested(overrides, default: str = "float32") -> str:
    """The precision that ``--set`` overrides (``"discretisation.precision=..."`` strings) ask for, the last
    one winning; ``default`` without one. The value is checked when the scene is loaded, not here."""
    out = default
    for o in overrides or ():
        key, sep, value = str(o).partition("=")
        if sep and key.strip() == KEY:
            out = value.strip().strip("'\"")
    return out


def switch_on(precision: str) -> None:
    """For a program's start (the command line): switch JAX's x64 mode on for the whole process when
    ``precision`` is "float64"; nothing otherwise."""
    if precision == "float64" and not x64_enabled():
        jax.config.update("jax_enable_x64", True)


def require(precision: str) -> None:
    """A one-line ConfigError when ``precision`` is "float64" and JAX's x64 mode is off."""
    if precision == "float64" and not x64_enabled():
        raise ConfigError(f'{KEY} = "float64" needs JAX\'s x64 mode, which is off: build and run inside '
                          "`with awj_jax.precision.float64():`, set JAX_ENABLE_X64=1, or run through `awj` "
                          "(it switches x64 on for a float64 scene)")
