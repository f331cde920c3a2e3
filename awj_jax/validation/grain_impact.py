"""One rigid grain into a ductile target (docs/references.md, "Rigid grain into a ductile target").

``grain-impact-quasistatic``: a garnet triangle, tip first at 10 m/s, into a
rate-independent, perfectly plastic model target (Y = 2 MPa). The pass
criterion is the energy balance: kinetic (grain and target) + internal
(elastic energy, plastic work and heat all sit in e) + contact energy must
stay within 3 % of its initial value over the run. Beside it, the deepest
penetration of the grain's tip below the initial surface is reported with
the quasi-static estimate of docs/references.md,

    d = s V sqrt(3 rho_p / (8 P)),   P = 3 Y,

as the ratio measured / estimate (the estimate ignores elasticity and
the pile-up; the ratio is a figure to read, not a pass criterion).

``grain-impact-tc4``: a garnet triangle at 170 m/s into Ti-6Al-4V at normal
incidence and at ``case.oblique_deg`` from the normal (the tip along the
velocity), each at three resolutions. Reported per run:

* crater depth: the deepest the grain's tip reached below the initial
  surface (the crater at its deepest, while the grain is in it);
* residual crater depth: the kerf's depth after the grain has gone, by the
  kerf's own rule (awj_jax.kerf_history: one column per lattice column of
  the target, the intact target joined to the held body), over the columns
  within one grain side of the point of deepest penetration. A dent narrower
  than a column pair is read at its floor, and failed particles are
  removed material;
* failed particles and the removed target mass (detached, eroded and out of
  the box: awj_jax.erosion's rule) at the end;
* rebound speed, rebound angle (from the target surface, the source paper's
  alpha_r), spin, and whether the grain had left the target (no contact
  energy) at the end;
* energy: the largest drift of kinetic + internal + contact energy in the
  box, the energy carried out by particles that left the box (ejected
  fragments keep the velocity and energy they left with) and the closure
  at the end with it.

The metric is the resolution study's convergence: the normal-impact crater
depths of the finest two resolutions must agree within 10 %.
"""

from __future__ import annotations

import math

import numpy as np

from awj_jax.config import load_scene
from awj_jax.kerf_history import connected_mask, target_grid, target_mask, target_masses
from awj_jax.materials import resolve
from awj_jax.profile import surface_profile
from awj_jax.scene_grains import grain_shape
from awj_jax.simulate import prepare
from awj_jax.validation import Case, CaseResult, joined_diagnostics, run_in_pieces

SAMPLES = 60  # how often the tip penetration is sampled over a run


def _target_surface(built) -> float:
    """Initial surface height [m, scene coordinates]: top of the highest target particle."""
    p = built.particles
    y = np.asarray(p.x, np.float64)[:, 1][np.asarray(p.body) < 0] + built.origin[1]
    return float(y.max()) + 0.5 * built.model.dx


def _snapshot(built, p) -> dict:
    """The fields of a run file's snapshot that the kerf's rule reads (awj_jax.kerf_history), of particles p
    (positions relative to the build's origin, as the profile's columns)."""
    snap = {"x": np.asarray(p.x, np.float64), "mat": np.asarray(p.mat), "wall": np.asarray(p.wall),
            "body": np.asarray(p.body), "active": np.asarray(p.active), "mass": np.asarray(p.mass, np.float64),
            "clamped": np.asarray(p.clamped)}
    if p.solid is not None:
        snap["failed"] = np.asarray(p.solid.failed)
    return snap


def _target(built, snap: dict) -> np.ndarray:
    """(N,) bool: the target particles of a :func:`_snapshot` (solid material, not wall, clamp or grain node)."""
    return target_mask(snap, np.asarray(built.model.kinds.solid, bool))


def _tip_height(scene, built, bodies) -> float:
    """Lowest vertex of grain 0 [m, scene coordinates]."""
    v = grain_shape(scene.grains[0]).array
    th = float(np.asarray(bodies.theta)[0])
    X = np.asarray(bodies.X, np.float64)[0]
    y = X[1] + np.sin(th) * v[:, 0] + np.cos(th) * v[:, 1]
    return float(y.min()) + built.origin[1]


def _impact(scene, samples=SAMPLES):
    """Run one impact scene. Returns the measurements and the energy series."""
    prep = prepare(scene)
    built = prep.built
    state, nbrs = prep.start()
    surface0 = _target_surface(built)
    snap0 = _snapshot(built, state.particles)
    columns, _ = target_grid(snap0, _target(built, snap0), built.model.dx)
    deepest = surface0 - _tip_height(scene, built, state.bodies)
    x_impact = float(np.asarray(state.bodies.X)[0, 0]) + built.origin[0]
    pieces = []
    start = state
    for state, res in run_in_pieces(prep, start, nbrs, scene.time.t_end, samples):
        pieces.append(res)
        depth = surface0 - _tip_height(scene, built, state.bodies)
        if depth > deepest:
            deepest = depth
            x_impact = float(np.asarray(state.bodies.X)[0, 0]) + built.origin[0]
    d = joined_diagnostics(pieces)
    steps, wall = sum(r.steps for r in pieces), sum(r.wall_s for r in pieces)
    p = state.particles
    snap = _snapshot(built, p)
    target = _target(built, snap)
    dx = built.model.dx
    joined = connected_mask(snap, target, dx)
    # the kerf's profile (lattice columns, the connected intact target) within one grain side of where the
    # grain went deepest, away from the free edges
    _, top = surface_profile(snap["x"], joined, columns, dx)
    reach = float(grain_shape(scene.grains[0]).edge_lengths[0])
    centres = 0.5 * (columns[:-1] + columns[1:]) + built.origin[0]
    near = np.abs(centres - x_impact) <= reach
    _, detached, eroded, outflow = target_masses(snap, target, joined)
    V = np.asarray(state.bodies.V, np.float64)[0]
    energy = d["kinetic"] + d["internal"] + d["contact"]
    # particles that left the domain keep the velocity and energy they left with (they are no longer
    # integrated): the energy they carried out of the box
    gone = ~np.asarray(p.active) & (np.asarray(p.body) < 0)
    m_out = np.asarray(p.mass, np.float64)[gone]
    v_out = np.asarray(p.v, np.float64)[gone]
    e_out = float(np.sum(0.5 * m_out * np.sum(v_out**2, axis=1) + m_out * np.asarray(p.e, np.float64)[gone]))
    return {
        "crater_depth": float(surface0 - (np.nanmin(top[near]) + built.origin[1])),
        "removed_mass": detached + eroded + outflow,
        "tip_penetration": deepest,
        "rebound_speed": float(np.hypot(*V)),
        "rebound_angle_deg": float(math.degrees(math.atan2(V[1], abs(V[0])))),
        "spin": float(np.asarray(state.bodies.omega)[0]),
        "energy_drift": float(np.max(np.abs(energy - energy[0])) / energy[0]),
        "energy_outflow": e_out / float(energy[0]),
        "energy_closure_end": float(abs(energy[-1] + e_out - energy[0]) / energy[0]),
        "n_failed": int(np.asarray(p.solid.failed).sum()) if p.solid is not None else 0,
        "separated": bool(float(d["contact"][-1]) == 0.0),
        # target particles that left the domain (ejected): their energy leaves the sums with them
        "n_outflow": int((~np.asarray(p.active) & (np.asarray(p.body) < 0)).sum()),
        "particles": int(p.n), "steps": steps, "wall_s": wall,
    }


def quasi_static_depth(side: float, speed: float, rho_p: float, yield_stress: float) -> float:
    """d = s V sqrt(3 rho_p / (8 P)) with P = 3 Y [m] (derived; docs/references.md)."""
    return side * speed * math.sqrt(3.0 * rho_p / (8.0 * 3.0 * yield_stress))


def run_quasistatic(overrides=()) -> CaseResult:
    scene, _ = load_scene("grain-impact-quasistatic", overrides)
    g = scene.grains[0]
    target = resolve([scene.blocks[0].material], scene.materials)[0]
    rho_p = resolve([g.material], scene.materials)[0].rho0
    side = float(grain_shape(g).edge_lengths[0])
    speed = float(np.hypot(*g.velocity))
    estimate = quasi_static_depth(side, speed, rho_p, target.jc_a)
    out = _impact(scene)
    return CaseResult.compare(
        "grain-impact-quasistatic", "largest relative drift of E = kinetic + internal + contact energy",
        out["energy_drift"], 0.0, 0.03, particles=out["particles"], steps=out["steps"], wall_s=out["wall_s"],
        reference_source="energy conservation; depth beside d = s V sqrt(3 rho_p/(8 P)), P = 3Y "
                         "(derived; docs/references.md)",
        details={"tip_penetration_m": out["tip_penetration"], "crater_depth_m": out["crater_depth"],
                 "estimate_m": estimate, "penetration_over_estimate": out["tip_penetration"] / estimate,
                 "crater_over_estimate": out["crater_depth"] / estimate, "yield_stress_Pa": target.jc_a,
                 "side_over_dx": side / scene.discretisation.dx, "rebound_speed": out["rebound_speed"]})


RUN_KEYS = ("rebound_speed", "rebound_angle_deg", "spin", "separated", "energy_drift", "energy_outflow",
            "energy_closure_end", "n_failed", "n_outflow", "removed_mass")


def run_tc4_impact(dx: float, incidence_deg: float, overrides=()) -> dict:
    """One ``grain-impact-tc4`` run at dx [m] and ``incidence_deg`` from the normal (tip along the velocity):
    crater depth (tip at its deepest) and residual crater depth [m], the RUN_KEYS figures, dx, s/dx,
    particles, steps and wall time [s]."""
    scene, _ = load_scene("grain-impact-tc4", overrides)
    g = scene.grains[0]
    speed = float(np.hypot(*g.velocity))
    phi = math.radians(incidence_deg)
    vel = [speed * math.sin(phi), -speed * math.cos(phi)]
    tip = -0.5 * math.pi + phi  # vertex 0 along the velocity
    sc, _ = load_scene("grain-impact-tc4", tuple(overrides) + (
        f"discretisation.dx={dx!r}", f"grains[0].velocity=[{vel[0]!r}, {vel[1]!r}]", f"grains[0].angles=[{tip!r}]"))
    out = _impact(sc)
    side = float(grain_shape(g).edge_lengths[0])
    return {"crater_depth_m": out["tip_penetration"], "residual_crater_depth_m": out["crater_depth"]} | {
        k: out[k] for k in RUN_KEYS} | {"dx": dx, "side_over_dx": side / dx, "particles": out["particles"],
                                        "steps": out["steps"], "wall_s": out["wall_s"]}


def run_tc4(overrides=()) -> CaseResult:
    scene, _ = load_scene("grain-impact-tc4", overrides)
    case = scene.case
    g = scene.grains[0]
    speed = float(np.hypot(*g.velocity))
    resolutions = [("coarse", case.get("dx_coarse", 7.2e-6)), ("mid", scene.discretisation.dx),
                   ("fine", case.get("dx_fine", 3.6e-6))]
    side = float(grain_shape(g).edge_lengths[0])
    runs, particles, steps, wall = {}, 0, 0, 0.0
    for incidence, deg in (("normal", 0.0), ("oblique", case.get("oblique_deg", 30.0))):
        for label, dx in resolutions:
            out = run_tc4_impact(dx, deg, overrides)
            runs[f"{incidence}_{label}"] = {k: v for k, v in out.items() if k not in ("particles", "steps", "wall_s")}
            particles = max(particles, out["particles"])
            steps += out["steps"]
            wall += out["wall_s"]
    target = resolve([scene.blocks[0].material], scene.materials)[0]
    rho_p = resolve([g.material], scene.materials)[0].rho0
    estimate = quasi_static_depth(side, speed, rho_p, target.jc_a)
    fine, mid = runs["normal_fine"]["crater_depth_m"], runs["normal_mid"]["crater_depth_m"]
    return CaseResult.compare(
        "grain-impact-tc4", "normal-impact crater depth (tip at its deepest), finest dx against the next", fine,
        mid, 0.10,
        units="m", particles=particles, steps=steps, wall_s=wall,
        reference_source="resolution study (the finest two of three dx within 10 %)",
        details={"runs": runs, "quasi_static_estimate_m": estimate,
                 "crater_over_estimate_fine": fine / estimate})


QUASISTATIC = Case("grain-impact-quasistatic", "rigid triangle at 10 m/s into a perfectly plastic target: energy "
                   "within 3 %, depth against d = s V sqrt(3 rho_p/(8P))", run_quasistatic)
TC4 = Case("grain-impact-tc4", "triangle at 170 m/s into Ti-6Al-4V, normal and oblique: crater, rebound, spin; "
           "three dx, the finest two within 10 %", run_tc4)
