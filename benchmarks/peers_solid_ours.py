"""Our side of the solid peer comparison (benchmarks/peers_solid.py): each function is one measurement,
meant to run in a fresh process (``python peers_solid_ours.py --sph|--fem|--throughput ...`` prints its
JSON on the last stdout line), because float64 is process-wide in JAX and a fresh process keeps one
run's memory and compile caches out of the next one's timing.

* :func:`sph_bar`: the validation scene ``taylor-bar-cu-146`` (axisymmetric SPH, frictionless rigid anvil,
  80 us) through :func:`awj_jax.validation.taylor_bar.simulate`, at spacing ``R0 / r0_over_dx``, with
  thermal softening off (:func:`no_softening_override`), measured by ``taylor_bar.measure``.
* :func:`fem_bar`: the same bar in the axisymmetric finite elements (:mod:`awj_jax.fem`),
  same material, ``nr`` elements across the radius, measured by ``awj_jax.fem.measure``.
* :func:`throughput`: the plane-strain copper bar section (D0 x L0 = 7.62 x 25.4 mm) at 146 m/s onto a
  rigid frictionless anvil (``domain.mirror_y``), full width (no mirror line, as the LAMMPS block),
  about ``target`` particles; compile and one warm-up chunk, then ``steps`` timed steps
  (``timing.warm_then_time``: neighbour updates and rebuilds included, compilation excluded).

Thermal softening off: the override replaces the library's copper-ofhc by the same record with
``taylor_quinney = 0``: no plastic work becomes heat, T stays at t_room, T* = 0 and the factor
(1 - T*^m) is exactly 1. (The schema caps m at 10, so "m very large" is not available from a scene;
a very high t_melt would leave a small softening.) Each bar run checks it: the largest temperature
rise at the end is recorded and must be 0.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time

COPPER = "copper-ofhc"
BAR_SCENE = "taylor-bar-cu-146"
BAR_W = 7.62e-3  # plane-strain block width: the bar's diameter D0 [m]
BAR_H = 25.4e-3  # block height: L0 [m]
VELOCITY = 146.0  # [m/s]


def no_softening_material():
    """The library's copper-ofhc with taylor_quinney = 0 (module docstring)."""
    from awj_jax.materials import LIBRARY

    base = LIBRARY[COPPER]
    return dataclasses.replace(base, taylor_quinney=0.0,
                               source=f"{base.source}; taylor_quinney set to 0: no heating, no thermal softening")


def no_softening_override() -> str:
    """``materials=[{...}]`` override (a ``--set`` value) that puts :func:`no_softening_material` in a scene."""
    from awj_jax.schema import to_dict

    fields = to_dict(no_softening_material())
    return "materials=[{" + ", ".join(f"{k} = {json.dumps(v)}" for k, v in fields.items()) + "}]"


def _bar_radius_length(scene) -> tuple[float, float]:
    (bar,) = [b for b in scene.blocks if b.role == "solid"]
    return bar.upper[0] - bar.lower[0], bar.upper[1] - bar.lower[1]


def sph_bar(r0_over_dx: float, precision: str = "float32") -> dict:
    """Our SPH Taylor bar without thermal softening at dx = R0 / r0_over_dx (module docstring)."""
    import numpy as np

    from awj_jax.config import load_scene
    from awj_jax.validation import taylor_bar

    radius, _ = _bar_radius_length(load_scene(BAR_SCENE)[0])
    dx = radius / r0_over_dx
    overrides = [f"discretisation.dx={dx!r}", f"discretisation.precision={precision}", no_softening_override()]
    t0 = time.perf_counter()
    scene, res, length, diameter = taylor_bar.simulate(overrides, taylor_bar.COPPER_146)
    process_s = time.perf_counter() - t0
    parts = res.state.particles
    (material,) = [m for m in scene.materials if m.name == COPPER]
    d = res.diagnostics
    energy = d["kinetic"] + d["internal"]
    return {"code": "awj_jax SPH (axisymmetric, updated-Lagrangian)", "scene": BAR_SCENE, "thermal_softening": False,
            "r0_over_dx": r0_over_dx,
            "dx_m": dx, "precision": precision, "particles": int(res.particles), "steps": int(res.steps),
            "t_end_s": float(res.state.time), "wall_s": res.wall_s, "process_s": process_s,
            "wall_s_definition": "Runner.run stepping wall time (includes the chunk's one compilation)",
            "length_mm": 1e3 * length, "face_mm": 1e3 * diameter,
            "measure": "awj_jax.validation.taylor_bar.measure: highest particle + dx/2; 2 (largest radius in the "
                       "lowest row + dx/2)",
            "max_temperature_rise_K": float(np.asarray(parts.solid.T).max() - material.t_room),
            "taylor_quinney": material.taylor_quinney,
            "kinetic_energy_left": float(d["kinetic"][-1] / d["kinetic"][0]),
            "energy_error": float(np.abs(energy - energy[0]).max() / energy[0]),
            "max_plastic_strain": float(np.asarray(parts.solid.eps_p).max()),
            "particles_left_box": int((~np.asarray(parts.active)).sum()),
            "overrides": overrides}


def fem_bar(nr: int, softening: bool = False) -> dict:
    """Our finite-element Taylor bar, nr elements across the radius (float64), without thermal softening
    (``softening``: with it, the library's copper-ofhc, to show what switching it off changes)."""
    import jax
    import numpy as np

    from awj_jax import fem
    from awj_jax.config import load_scene

    scene, _ = load_scene(BAR_SCENE)
    radius, length = _bar_radius_length(scene)
    (bar,) = [b for b in scene.blocks if b.role == "solid"]
    if softening:
        from awj_jax.materials import LIBRARY

        material = LIBRARY[COPPER]
    else:
        material = no_softening_material()
    nz = max(1, round(nr * length / radius))
    with jax.enable_x64(True):
        model, state, mesh = fem.build(material, radius, length, -bar.velocity[1], nr, nz)
        ke0 = float(fem.kinetic_energy(model, state))
        t0 = time.perf_counter()
        jax.block_until_ready(fem.advance(model, state, 0.0))  # compiles (no step taken)
        compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        state = jax.block_until_ready(fem.advance(model, state, scene.time.t_end))
        wall = time.perf_counter() - t0
        L, D = fem.measure(state, mesh)
        ke = float(fem.kinetic_energy(model, state))
        total = ke + float(fem.internal_energy(model, state))
        temp_rise = float(np.asarray(state.T).max() - material.t_room)
        eps_max = float(np.asarray(state.eps_p).max())
        lift = float(np.asarray(state.x)[:, 1].min())
        steps, t_end = int(state.steps), float(state.t)
    return {"code": "awj_jax finite elements (axisymmetric Q4, awj_jax.fem)", "scene": BAR_SCENE,
            "thermal_softening": softening, "elements_across": nr, "elements_along": nz, "elements": nr * nz,
            "nodes": (nr + 1) * (nz + 1),
            "precision": "float64", "steps": steps, "t_end_s": t_end, "wall_s": wall, "compile_s": compile_s,
            "wall_s_definition": "fem.advance to t_end, compilation excluded",
            "length_mm": 1e3 * L, "face_mm": 1e3 * D,
            "measure": "awj_jax.fem.measure: highest minus lowest node; 2 x largest radius "
                       "within half an element height of the lowest node",
            "max_temperature_rise_K": temp_rise, "taylor_quinney": material.taylor_quinney,
            "kinetic_energy_left": ke / ke0, "energy_at_end_over_initial": total / ke0,
            "max_plastic_strain": eps_max, "lift_off_mm": 1e3 * lift}


def impact_scene_toml(target: int, precision: str, chunk_steps: int, h_factor: float = 1.3) -> tuple[str, float]:
    """(TOML, dx [m]) of the plane-strain throughput scene with about ``target`` particles
    (dx = sqrt(W H / target)); ``h_factor``: h / dx (the cubic kernel's support is 2 h)."""
    dx = math.sqrt(BAR_W * BAR_H / target)
    return f"""
name = "peers-solid-impact"
description = "plane-strain copper bar section at {VELOCITY} m/s on a rigid frictionless anvil"
[domain]
lower = [0.0, 0.0]
upper = [{3.0 * BAR_W!r}, {1.1 * BAR_H!r}]
geometry = "plane-strain"
mirror_y = true
[discretisation]
dx = {dx!r}
h_factor = {h_factor!r}
precision = "{precision}"
[time]
t_end = 1.0
chunk_steps = {chunk_steps}
snapshots = 0
[[blocks]]
name = "bar"
material = "{COPPER}"
role = "solid"
lower = [{BAR_W!r}, 0.0]
upper = [{2.0 * BAR_W!r}, {BAR_H!r}]
velocity = [0.0, {-VELOCITY!r}]
""", dx


def throughput(target: int, precision: str, steps: int, h_factor: float = 1.3) -> dict:
    """One throughput point of our solid step (module docstring); ``h_factor`` 1.3 is the default,
    1.005 gives the kernel support 2.01 dx of the LAMMPS runs."""
    import numpy as np
    from timing import warm_then_time

    from awj_jax import precision as precision_mode
    from awj_jax.config import parse_scene
    from awj_jax.simulate import prepare

    chunk = min(steps, 100)
    text, dx = impact_scene_toml(target, precision, chunk, h_factor)
    scene = parse_scene(text)
    precision_mode.switch_on(precision)  # a point is its own process: the program's choice, at its start
    prep = prepare(scene)
    state, nbrs = prep.start()
    res, start, warm, compile_s, reruns, realloc = warm_then_time(prep.runner, state, nbrs, steps, chunk)
    idx = np.asarray(res.nbrs.idx)
    n = res.particles
    eps_p = np.asarray(res.state.particles.solid.eps_p)
    return {"code": "awj_jax SPH (plane strain, updated-Lagrangian)", "precision": precision, "dx_m": dx,
            "h_factor": scene.discretisation.h_factor, "kernel": scene.discretisation.kernel,
            "kernel_support_over_dx": 2.0 * scene.discretisation.h_factor,
            "particles": n, "steps": res.steps, "wall_s": res.wall_s,
            "particle_steps_per_s": res.particle_steps_per_s, "compile_and_warmup_s": compile_s,
            "timed_pass_reruns": reruns, "reallocations_timed": realloc,
            "neighbor_list_width": int(idx.shape[1]),
            "neighbor_list_entries_per_particle": float((idx < n).sum() / n),
            "sim_time_s": [float(start.time), float(res.state.time)],
            "plastic_fraction_end": float((eps_p > 0).mean()), "eps_p_max_end": float(eps_p.max())}


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--sph", type=float, metavar="R0_OVER_DX")
    g.add_argument("--fem", type=int, metavar="NR")
    g.add_argument("--throughput", nargs=3, metavar=("TARGET", "PRECISION", "STEPS"))
    ap.add_argument("--precision", default="float32", help="precision of --sph (default float32)")
    ap.add_argument("--h-factor", type=float, default=1.3, help="h / dx of --throughput (default 1.3)")
    ap.add_argument("--with-softening", action="store_true", help="--fem with the library copper (softening on)")
    args = ap.parse_args(argv)
    if args.sph is not None:
        out = sph_bar(args.sph, args.precision)
    elif args.fem is not None:
        out = fem_bar(args.fem, args.with_softening)
    else:
        target, precision, steps = args.throughput
        out = throughput(int(target), precision, int(steps), args.h_factor)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
