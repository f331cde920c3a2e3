"""Helpers of the fluid and solid box tests (the scenes themselves come from tests/scenes.py)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from scenes import periodic_box_toml

from awj_jax.config import parse_scene
from awj_jax.pytree import replace
from awj_jax.simulate import prepare


def stirred(prep, amplitude=30.0, seed=0):
    """Scene particles with Gaussian random velocities [m/s] (net momentum left as drawn)."""
    p = prep.built.particles
    rng = np.random.default_rng(seed)
    v = amplitude * rng.standard_normal(p.v.shape)
    return replace(p, v=jnp.asarray(v, p.v.dtype))


def totals(state):
    """(momentum (2,), kinetic, internal energy) of all particles of a state."""
    p = state.particles
    m = np.asarray(p.mass)
    v = np.asarray(p.v)
    return (m[:, None] * v).sum(0), 0.5 * (m * (v**2).sum(1)).sum(), (m * np.asarray(p.e)).sum()


def box(n=16, overrides=(), **kw):
    scene = parse_scene(periodic_box_toml(n=n, **kw), overrides)
    return scene, prepare(scene)
