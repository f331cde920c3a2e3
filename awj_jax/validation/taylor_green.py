"""Taylor-Green vortex at Re = rho U L / mu (100 by default).

Initial field on [0, L]^2, periodic, k = 2 pi / L:

    u = -U cos(k x) sin(k y),   v = U sin(k x) cos(k y),
    p = -rho U^2 / 4 (cos 2kx + cos 2ky),   rho = rho0 + p / c0^2.

Reference (closed form of the Navier-Stokes solution): the maximum speed
decays as U exp(-2 nu k^2 t) = U exp(-8 pi^2 t / Re) for L = 1.
The weakly compressible run uses the linear EOS with c0 = 10 U, Morris
viscosity, density diffusion and particle shifting (the scene's numerics).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from awj_jax.config import load_scene
from awj_jax.materials import resolve
from awj_jax.pytree import replace
from awj_jax.schema import ConfigError
from awj_jax.simulate import prepare
from awj_jax.validation import Case, CaseResult

TOLERANCE = 0.05


def initial_particles(scene, particles, speed):
    """Particles with the Taylor-Green velocity, pressure-consistent density and mass."""
    (fluid,) = resolve([scene.blocks[0].material], scene.materials)
    length = scene.domain.size[0]
    k = 2.0 * math.pi / length
    x = np.asarray(particles.x, dtype=np.float64)
    u = -speed * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1])
    v = speed * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])
    p = -0.25 * fluid.rho0 * speed**2 * (np.cos(2 * k * x[:, 0]) + np.cos(2 * k * x[:, 1]))
    rho = fluid.rho0 + p / fluid.c0**2
    dtype = particles.rho.dtype
    dx = scene.discretisation.dx
    return replace(particles, v=jnp.asarray(np.stack([u, v], 1), dtype), rho=jnp.asarray(rho, dtype),
                   mass=jnp.asarray(rho * dx * dx, dtype))


def reynolds(scene) -> float:
    (fluid,) = resolve([scene.blocks[0].material], scene.materials)
    if fluid.viscosity <= 0.0:
        raise ConfigError("taylor-green needs a viscous fluid: materials[0].viscosity must be > 0")
    return fluid.rho0 * scene.case.get("U", 1.0) * scene.domain.size[0] / fluid.viscosity


def simulate(overrides=()):
    """Run the Taylor-Green scene. Returns (scene, RunResult, measured, reference)."""
    scene, _ = load_scene("taylor-green", overrides)
    if scene.domain.size[0] != scene.domain.size[1] or not (scene.domain.periodic_x and scene.domain.periodic_y):
        raise ConfigError("taylor-green needs a square, doubly periodic domain")
    speed = scene.case.get("U", 1.0)
    re = reynolds(scene)
    prep = prepare(scene)
    state, nbrs = prep.start(initial_particles(scene, prep.built.particles, speed))
    res = prep.run(state, nbrs)
    t = float(res.state.time)
    vmax = float(np.max(np.linalg.norm(np.asarray(res.state.particles.v), axis=1)))
    length = scene.domain.size[0]
    reference = speed * math.exp(-2.0 * (speed * length / re) * (2 * math.pi / length) ** 2 * t)
    return scene, res, vmax, reference, re


def run_taylor_green(nx: int, steps: int | None = None, dtype: str = "float32", t_end: float = 2.0,
                     overrides=()) -> dict:
    """Benchmark entry: nx^2 particles, ``steps`` steps (or to ``t_end``).

    Returns particles, steps, wall_s (stepping only, compile excluded by a
    warm-up chunk), particle_steps_per_s, decay_rel_error, t_end.
    """
    ov = [f"discretisation.dx={1.0 / nx}", f"discretisation.precision={dtype}", f"time.t_end={t_end}",
          "time.snapshots=0", *overrides]
    if steps is not None:
        ov.append(f"time.max_steps={steps}")
    scene, _ = load_scene("taylor-green", ov)
    prep = prepare(scene)
    state, nbrs = prep.start(initial_particles(scene, prep.built.particles, scene.case.get("U", 1.0)))
    # Warm-up: compile the chunk on a throw-away copy so timing is stepping only.
    prep.runner.run_chunk(state, nbrs, scene.time.t_end)
    res = prep.run(state, nbrs)
    t = float(res.state.time)
    vmax = float(np.max(np.linalg.norm(np.asarray(res.state.particles.v), axis=1)))
    re = reynolds(scene)
    ref = math.exp(-8.0 * math.pi**2 * t / re) * scene.case.get("U", 1.0)
    return {"particles": int(res.particles), "steps": res.steps, "wall_s": res.wall_s,
            "particle_steps_per_s": res.particle_steps_per_s, "decay_rel_error": abs(vmax / ref - 1.0),
            "t_end": t, "dtype": dtype, "reallocations": res.reallocations}


def run(overrides=()) -> CaseResult:
    scene, res, vmax, reference, re = simulate(overrides)
    return CaseResult.compare(
        "taylor-green", f"max speed at t = {float(res.state.time):.3g} (Re {re:.0f})", vmax, reference,
        TOLERANCE, particles=int(res.particles), steps=res.steps, wall_s=res.wall_s, units="m/s",
        reference_source="U exp(-8 pi^2 t / Re), Taylor & Green 1937",
        details={"precision": scene.discretisation.precision, "dx": scene.discretisation.dx,
                 "kernel": scene.discretisation.kernel, "reynolds": re})


CASE = Case("taylor-green", "Taylor-Green vortex, Re 100: max-speed decay vs closed form", run)
