"""Small scenes for tests, written as TOML so they go through validation."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from awj_jax.config import parse_scene
from awj_jax.pytree import replace
from awj_jax.simulate import prepare


def periodic_box_toml(n=16, dx=1e-4, precision="float64", t_end=1e-6, extra=""):
    """n x n water particles in a doubly periodic box (a closed system)."""
    L = n * dx
    return f"""
name = "box"
[domain]
lower = [0.0, 0.0]
upper = [{L}, {L}]
periodic_x = true
periodic_y = true
[discretisation]
dx = {dx}
precision = "{precision}"
[time]
t_end = {t_end}
chunk_steps = 50
snapshots = 0
{extra}
[[blocks]]
material = "water"
lower = [0.0, 0.0]
upper = [{L}, {L}]
"""


def stirred(prep, amplitude=30.0, seed=0):
    """Scene particles with Gaussian random velocities [m/s] (net momentum left as drawn)."""
    p = prep.built.particles
    rng = np.random.default_rng(seed)
    v = amplitude * rng.standard_normal(p.v.shape)
    return replace(p, v=jnp.asarray(v, p.v.dtype))


def box(n=16, overrides=(), **kw):
    scene = parse_scene(periodic_box_toml(n=n, **kw), overrides)
    return scene, prepare(scene)
