"""A rigid cylinder into Ti-6Al-4V (``cylinder-impact-tc4-fem``): the SPH crater, measured as the finite
elements measure theirs.

The scene (awj_jax/scenes/cylinder-impact-tc4-fem.toml): a rigid steel cylinder of radius R (a 64-sided
polygon grain) at normal incidence, speed V, into a Ti-6Al-4V block with Johnson-Cook strength and no
damage, clamped at its base and sides; the cutting scenes' numerics. :func:`run_cylinder` runs it at one dx
and speed and measures, with :func:`awj_jax.crater_metrics.crater_metrics` (the finite elements' rules):

* the indenter's lowest point z_tip(t) = Y(t) - R - y_0 (Y its centre, y_0 the initial surface: the top
  target row's centre + dx/2) and its vertical velocity, sampled ``samples`` times over the run;
* the crater floor on the axis f(t): the highest intact target particle within dx of x = 0, + dx/2,
  above y_0, sampled with z_tip; its lowest value is ``floor_depth_max`` and z_tip - f at the deepest tip is
  the contact's cushion (the gap the contact keeps between the grain and the target); its mean and spread
  over the run's second half (t >= REBOUND_WINDOW t_end, after the rebound) are ``depth_rebound_mean`` and
  ``depth_rebound_spread`` (:func:`awj_jax.crater_metrics.rebound_depth`);
* the final surface: the highest intact target particle of each column dx wide (+ dx/2,
  :func:`awj_jax.profile.surface_profile`), folded about the axis x = 0 (the mean of the two sides), as
  height above y_0 against |x|.

Metrics: deepest penetration, crater depth after rebound, diameter at the original surface, pile-up,
rebound speed and restitution.

The validation case ``cylinder-impact-tc4-fem`` (:data:`CASE`, code to code) runs the scene's dx at both of its
speeds and compares every figure of :data:`COMPARED` with :data:`FEM_REFERENCE`, the finite elements' converged
crater (:func:`compared_figures`); it passes when every figure is within its tolerance.
"""

from __future__ import annotations

import math

import numpy as np

from awj_jax.config import load_scene
from awj_jax.crater_metrics import crater_metrics, rebound_depth
from awj_jax.profile import surface_profile
from awj_jax.schema import ConfigError
from awj_jax.simulate import prepare
from awj_jax.validation import Case, CaseResult, joined_diagnostics, run_in_pieces

SCENE = "cylinder-impact-tc4-fem"
SAMPLES = 120
REBOUND_WINDOW = 0.5  # the crater after rebound: the floor's mean over t >= REBOUND_WINDOW t_end


def after_rebound(t, depth, t_end: float) -> dict:
    """The crater after rebound, read the same way for both solvers: {"depth_rebound_mean",
    "depth_rebound_spread"} [m] of the floor's depth ``depth`` (T,) [m, > 0 down] at the times t (T,) [s]
    over t >= REBOUND_WINDOW t_end (:func:`awj_jax.crater_metrics.rebound_depth`)."""
    mean, spread = rebound_depth(t, depth, REBOUND_WINDOW * t_end)
    return {"depth_rebound_mean": mean, "depth_rebound_spread": spread}


def radius(scene) -> float:
    """The cylinder's radius [m]: the largest distance of a polygon vertex from the origin."""
    return float(np.max(np.linalg.norm(np.asarray(scene.grains[0].vertices, np.float64), axis=1)))


def cylinder_scene(dx: float, speed: float, overrides=()):
    """The scene at dx [m] with the cylinder at ``speed`` [m/s] downward, its lowest point case.gap above
    the block (the same gap at every dx)."""
    scene, _ = load_scene(SCENE, overrides)
    r = radius(scene)
    gap = float(scene.case.get("gap", 6.25e-6))
    top = float(scene.blocks[0].upper[1])
    sc, _ = load_scene(SCENE, tuple(overrides) + (
        f"discretisation.dx={dx!r}", f"grains[0].velocity=[0.0, {-float(speed)!r}]",
        f"grains[0].centres=[[0.0, {top + r + gap!r}]]"))
    return sc


def folded_surface(x, use, half_width: float, dx: float, surface0: float):
    """(|x| column centres (C,), surface height above surface0 (C,)) of the particles ``use`` of x (N, 2)
    [m], columns dx wide over [-half_width, half_width], the two sides of x = 0 averaged."""
    n = int(round(half_width / dx))
    edges = dx * np.arange(-n, n + 1)
    centres, top = surface_profile(x, use, edges, dx)
    right = top[n:]
    left = top[:n][::-1]
    return centres[n:], 0.5 * (left + right) - surface0


def run_cylinder(dx: float, speed: float, overrides=(), samples: int = SAMPLES) -> dict:
    """One SPH impact: the crater metrics (:class:`~awj_jax.crater_metrics.CraterMetrics` as a dict), the
    histories, the energy drift, particles, steps and wall time [s]."""
    scene = cylinder_scene(dx, speed, overrides)
    r = radius(scene)
    prep = prepare(scene)
    built = prep.built
    start, nbrs = prep.start()
    p = start.particles
    solid = (np.asarray(p.body) < 0) & ~np.asarray(p.clamped)
    y = np.asarray(p.x, np.float64)[:, 1] + built.origin[1]
    surface0 = float(y[solid].max()) + 0.5 * dx

    def tip_and_v(st):
        Y = float(np.asarray(st.bodies.X, np.float64)[0, 1]) + built.origin[1]
        return Y - r - surface0, float(np.asarray(st.bodies.V, np.float64)[0, 1])

    def floor(st):
        q = st.particles
        x_ = np.asarray(q.x, np.float64) + np.asarray(built.origin)
        axis = solid & np.asarray(q.active) & (np.abs(x_[:, 0]) < dx)
        return float(x_[axis, 1].max()) + 0.5 * dx - surface0

    z, v, f = [tip_and_v(start)[0]], [tip_and_v(start)[1]], [floor(start)]
    pieces = []
    state = start
    for state, res in run_in_pieces(prep, start, nbrs, scene.time.t_end, samples):
        pieces.append(res)
        zt, vt = tip_and_v(state)
        z.append(zt)
        v.append(vt)
        f.append(floor(state))
    d = joined_diagnostics(pieces)
    p = state.particles
    use = solid & np.asarray(p.active)
    x = np.asarray(p.x, np.float64) + np.asarray(built.origin)
    half = float(scene.blocks[0].upper[0])
    xs, ys = folded_surface(x, use, half, dx, surface0)
    m = crater_metrics(xs, ys, np.asarray(z), np.asarray(v))
    energy = d["kinetic"] + d["internal"] + d["contact"]
    deepest = int(np.argmin(z))
    times = [scene.time.t_end * k / samples for k in range(samples + 1)]
    return m.as_dict() | {
        **after_rebound(times, -np.asarray(f), scene.time.t_end),
        "floor_depth_max": float(-min(f)), "cushion_at_deepest": float(z[deepest] - f[deepest]),
        "dx": dx, "radius_over_dx": r / dx, "speed": float(speed), "time": times,
        "z_tip": z, "v": v, "floor": f, "surface_x": xs.tolist(), "surface_y": ys.tolist(),
        "energy_drift": float(np.max(np.abs(energy - energy[0])) / energy[0]),
        "separated": bool(float(d["contact"][-1]) == 0.0),
        "particles": int(p.n), "steps": int(sum(r_.steps for r_ in pieces)),
        "wall_s": float(sum(r_.wall_s for r_ in pieces))}


def fem_cylinder(per_radius: float, speed: float, t_end: float | None = None) -> dict:
    """The same impact in plane-strain finite elements (:mod:`awj_jax.fem.impact`, float64): half the scene's
    target block (the axis a symmetry line) on a uniform mesh of h = R / ``per_radius``, its bottom and far
    side fixed as the SPH clamps hold them, the scene's target material, to ``t_end`` [s] (default the
    scene's, so that both read the crater at the same time). Returns the crater metrics, the crater after
    rebound over the same window as :func:`run_cylinder` (the deepest surface point's mean and spread over
    t >= REBOUND_WINDOW t_end), h, elements, steps, the energy error and the wall time [s]."""
    from awj_jax.fem.impact import run
    from awj_jax.fem.target import TargetMesh
    from awj_jax.materials import resolve

    scene, _ = load_scene(SCENE)
    t_end = scene.time.t_end if t_end is None else t_end
    r = radius(scene)
    (x0, y0), (x1, y1) = scene.blocks[0].bounds
    half, depth = 0.5 * (x1 - x0), y1 - y0
    h = r / per_radius
    mesh = TargetMesh.of(h, half, depth, half, depth, 1.0)
    target, grain = resolve([scene.blocks[0].material, scene.grains[0].material], scene.materials)
    res = run(target, r, speed, mesh, plane_strain=True, density=grain.rho0, settle=1e9, t_max=t_end)
    return res.metrics.as_dict() | after_rebound(res.history["t"], res.history["depth"], t_end) | {
        "radius_over_h": per_radius, "h": h, "elements": res.elements, "steps": res.steps, "t_end": res.t_end,
        "energy_error": res.energy_error, "wall_s": res.wall_s, "separated": res.separated}


# The figures compared, as (name, the SPH run's key, the finite elements' key, tolerance or None: reported
# beside the others, not graded). The crater floor at its deepest is the SPH's "depth" (the contact keeps a
# cushion of about half a dx between the grain and the floor, so the tip's own depth is reported beside it as
# ``indenter_tip``); the crater after rebound is the floor's mean over the run's second half (the clamped
# block rings), its value at t_end reported beside it (``depth_final_instant``). Tolerances: depth and
# restitution 5 %, diameter and pile-up 10 %.
COMPARED = (("depth_max", "floor_depth_max", "depth_max", 0.05),
            ("depth_after_rebound", "depth_rebound_mean", "depth_rebound_mean", 0.05),
            ("depth_final_instant", "depth_final", "depth_final", None),
            ("restitution", "restitution", "restitution", 0.05),
            ("diameter", "diameter", "diameter", 0.10),
            ("pile_up", "pile_up", "pile_up", 0.10),
            ("indenter_tip", "depth_max", "depth_max", None))


def reference_figures(fem_speed: dict, block_width: float) -> dict:
    """The finite elements' reference {figure name of :data:`COMPARED`: value} at one speed, from its mesh study
    ``fem_speed`` ({"runs": finest first, "studies": {key: {"finest_three": {"extrapolated"}}}}, the entry
    of benchmarks/crater.py): the Richardson value of the three finest meshes where it is defined, else the
    finest mesh's. A finite-element diameter as wide as the target block (``block_width`` [m]: the surface
    stays below y = 0 out to the clamp) is no crater rim, and its pile-up is the clamped corner's 0: neither is
    a reference then (NaN)."""
    out = {}
    finest = fem_speed["runs"][0]
    for name, _, f_key, _ in COMPARED:
        ext = fem_speed["studies"].get(f_key, {}).get("finest_three", {}).get("extrapolated", math.nan)
        ref = ext if ext is not None and math.isfinite(ext) else finest[f_key]
        if f_key in ("diameter", "pile_up") and finest["diameter"] >= 0.999 * block_width:
            ref = math.nan
        out[name] = ref
    return out


def compared_figures(sph_run: dict, reference: dict) -> dict:
    """Each figure of :data:`COMPARED` that ``sph_run`` (:func:`run_cylinder`'s dict) holds, against
    ``reference`` ({name: value}, :func:`reference_figures`): {name: {"sph_figure", "sph_finest",
    "fem_reference", "rel_error" (signed, (sph - fem) / |fem|), "tolerance", "passed" (None where there is no
    tolerance or no reference)}}."""
    row = {}
    for name, s_key, _, tol in COMPARED:
        if s_key not in sph_run:
            continue
        got, ref = sph_run[s_key], reference[name]
        err = (got - ref) / abs(ref) if ref and math.isfinite(ref) else math.nan
        graded = tol is not None and math.isfinite(err)
        row[name] = {"sph_figure": s_key, "sph_finest": got, "fem_reference": ref, "rel_error": err,
                     "tolerance": tol, "passed": bool(abs(err) <= tol) if graded else None}
    return row


# The finite elements' converged crater (plane strain, float64, the same block, clamps, material and cylinder;
# meshes R/h = 8, 12, 16): :func:`reference_figures` of the mesh study that ``python benchmarks/crater.py --what
# fem`` writes to benchmarks/results/crater.json (cylinder.fem_same_block; tests/test_benchmark_crater.py
# checks these against it). Per speed [m/s]: lengths [m], restitution [-]; NaN: no rim at that speed.
FEM_REFERENCE = {
    150.0: {"depth_max": 6.583222132775087e-06, "depth_after_rebound": 4.242368941644195e-06,
            "depth_final_instant": 4.1668173683433626e-06, "restitution": 0.48825783826202146,
            "diameter": math.nan, "pile_up": math.nan, "indenter_tip": 6.583222132775087e-06},
    400.0: {"depth_max": 2.049621719620583e-05, "depth_after_rebound": 1.7512835209088055e-05,
            "depth_final_instant": 1.8090612445886318e-05, "restitution": 0.2644997431931772,
            "diameter": 7.810071126752279e-05, "pile_up": 6.26670788404515e-06,
            "indenter_tip": 2.049621719620583e-05},
}


def worst_figure(rows: dict) -> tuple[str, str, dict]:
    """(speed, name, row) of the graded figure furthest outside (or least inside) its tolerance, |error| /
    tolerance the largest, over ``rows`` ({speed: :func:`compared_figures`})."""
    graded = [(abs(r["rel_error"]) / r["tolerance"], speed, name, r) for speed, row in rows.items()
              for name, r in row.items() if r["passed"] is not None]
    if not graded:
        raise ValueError("no graded figure: every reference is undefined")
    _, speed, name, r = max(graded, key=lambda g: g[0])
    return speed, name, r


def run_case(overrides=()) -> CaseResult:
    """``cylinder-impact-tc4-fem``: the scene at its dx (R/dx 16) at case.speed and case.speed_fast, every
    figure against :data:`FEM_REFERENCE`; the result is the worst graded figure, so the case passes when all
    do. details: every figure at both speeds, and each run's energy drift, cushion and separation."""
    scene, _ = load_scene(SCENE, overrides)
    dx = float(scene.discretisation.dx)
    rows, runs, particles, steps, wall = {}, {}, 0, 0, 0.0
    for key in ("speed", "speed_fast"):
        speed = float(scene.case[key])
        if speed not in FEM_REFERENCE:
            raise ConfigError(f"case.{key} = {speed:g} m/s has no finite-element reference: the case compares at "
                              f"{', '.join(f'{v:g}' for v in FEM_REFERENCE)} m/s")
        out = run_cylinder(dx, speed, overrides)
        rows[f"{speed:g}"] = compared_figures(out, FEM_REFERENCE[speed])
        runs[f"{speed:g}"] = {k: out[k] for k in ("energy_drift", "cushion_at_deepest", "separated",
                                                  "radius_over_dx", "v_in", "v_out")}
        particles = max(particles, out["particles"])
        steps += out["steps"]
        wall += out["wall_s"]
    speed, name, worst = worst_figure(rows)
    n = sum(r["passed"] is not None for row in rows.values() for r in row.values())
    units = "" if name == "restitution" else "m"
    return CaseResult.compare(
        CASE_NAME, f"worst of {n} crater figures at 150 and 400 m/s: {name.replace('_', ' ')} at {speed} m/s",
        worst["sph_finest"], worst["fem_reference"], worst["tolerance"], units=units, particles=particles,
        steps=steps, wall_s=wall, reference_source="plane-strain finite elements (awj_jax.fem), mesh study "
        "R/h 8-16, Richardson value where defined (benchmarks/crater.py)",
        details={"figures": rows, "runs": runs, "all_passed": all(
            r["passed"] for row in rows.values() for r in row.values() if r["passed"] is not None)})


CASE_NAME = "cylinder-impact-tc4-fem"
CASE = Case(CASE_NAME, "rigid steel cylinder (R = 50 um) at 150 and 400 m/s into Ti-6Al-4V (strength, no "
            "damage), R/dx 16, the cutting scenes' numerics: crater depth at its deepest and after rebound, "
            "restitution (5 %), diameter and pile-up (10 %) against finite elements", run_case)
