"""awj_jax: differentiable SPH of abrasive waterjet cutting on JAX.

SI units throughout (m, kg, s, Pa, J/kg, K). See README.md for the command
line and DESIGN notes for the physics.

``awj_jax.rollout_fn(scene, observables)`` (:mod:`awj_jax.differentiable`) is the differentiable rollout;
it is imported on first use, so that ``import awj_jax`` (the command line) does not load JAX.
"""

__version__ = "0.2.0"

_LAZY = {"rollout_fn": ("awj_jax.differentiable", "rollout_fn"),
         "plan_rollout": ("awj_jax.differentiable", "plan_rollout")}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'awj_jax' has no attribute {name!r}")
