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
"""

from __future__ import annotations

import numpy as np

from awj_jax.config import load_scene
from awj_jax.crater_metrics import crater_metrics, rebound_depth
from awj_jax.profile import surface_profile
from awj_jax.simulate import prepare
from awj_jax.validation import joined_diagnostics, run_in_pieces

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
