"""Rigid grains on their own: free motion and a grain-grain collision (float64).

``grain-free-motion``: a spinning, translating triangle with nothing to act
on it. Its linear momentum M V, its angular momentum I omega + M X x V
(about the domain origin) and its shape (every node-node distance) must
keep their initial values to round-off. The metric is the largest of the
three relative drifts; tolerance 1e-12.

``grain-collision``: a triangle and a spinning square collide off-centre;
only the contact force (source paper eq. 30) acts. Pair forces are central and
equal and opposite, so total linear and angular momentum are conserved to
round-off: the metric is the larger relative drift, |dP| / |P| and
|dL| / |L| (tolerance 1e-10, the issue's figure). Interpenetration is checked
over the run: no node of one grain may come inside the other grain's
polygon (the smallest signed distance of a node to the other polygon must
stay positive; it is reported over dx). A collision that never happens
(the contact energy stays zero) fails, as does kinetic + contact energy
drifting by more than 1 %.
"""

from __future__ import annotations

import numpy as np

from awj_jax.abrasives.insert import signed_distance
from awj_jax.config import load_scene
from awj_jax.scene_grains import grain_shape
from awj_jax.simulate import prepare
from awj_jax.validation import Case, CaseResult, joined_diagnostics, run_in_pieces

SAMPLES = 40  # how often the collision geometry is checked over the run


def _node_distances(x):
    d = x[:, None, :] - x[None, :, :]
    return np.sqrt(np.sum(d * d, axis=-1))


def _nodes_by_body(state):
    p = state.particles
    order = np.argsort(np.asarray(p.pid))
    x = np.asarray(p.x, np.float64)[order]
    body = np.asarray(p.body)[order]
    return x, body


def _drift(series):
    a = np.asarray(series, np.float64)
    return float(np.max(np.abs(a - a[0])))


def run_free_motion(overrides=()) -> CaseResult:
    scene, _ = load_scene("grain-free-motion", overrides)
    prep = prepare(scene)
    state, nbrs = prep.start()
    x0, _ = _nodes_by_body(state)
    res = prep.run(state, nbrs)
    d = res.diagnostics
    p = np.hypot(d["px"], d["py"])
    drift_p = _drift(np.stack([d["px"], d["py"]], 1)) / float(p[0])
    drift_l = _drift(d["angular"]) / abs(float(d["angular"][0]))
    x1, _ = _nodes_by_body(res.state)
    d0 = _node_distances(x0)
    drift_shape = float(np.max(np.abs(_node_distances(x1) - d0)) / np.max(d0))
    b = res.state.bodies
    measured = max(drift_p, drift_l, drift_shape)
    return CaseResult.compare(
        "grain-free-motion", "largest relative drift of momentum, angular momentum and node distances",
        measured, 0.0, 1e-12, particles=int(res.particles), steps=res.steps, wall_s=res.wall_s,
        reference_source="conservation: nothing acts on the grain",
        details={"momentum_drift": drift_p, "angular_momentum_drift": drift_l, "shape_drift": drift_shape,
                 "turns": float(np.asarray(b.theta)[0] - scene.grains[0].angles[0]) / (2 * np.pi),
                 "precision": scene.discretisation.precision})


def _min_gap(scene, state):
    """Smallest signed distance [m] of a node of one grain to another grain's polygon."""
    x, body = _nodes_by_body(state)
    b = state.bodies
    X, theta = np.asarray(b.X, np.float64), np.asarray(b.theta, np.float64)
    shapes = [grain_shape(g) for g in scene.grains]
    counts = [len(g.centres) for g in scene.grains]
    owner = np.repeat(np.arange(len(shapes)), counts)  # group of each body
    gap = np.inf
    for k in range(len(X)):
        others = x[(body >= 0) & (body != k)]
        h = signed_distance(shapes[owner[k]], X[k:k + 1], theta[k:k + 1], others)
        gap = min(gap, float(h.min()))
    return gap


def run_collision(overrides=()) -> CaseResult:
    scene, _ = load_scene("grain-collision", overrides)
    prep = prepare(scene)
    state, nbrs = prep.start()
    dx = scene.discretisation.dx
    gap = _min_gap(scene, state)
    pieces = []
    start = state
    for state, res in run_in_pieces(prep, start, nbrs, scene.time.t_end, SAMPLES):
        pieces.append(res)
        gap = min(gap, _min_gap(scene, state))
    d = joined_diagnostics(pieces)
    steps, wall = sum(r.steps for r in pieces), sum(r.wall_s for r in pieces)
    b0 = prep.built.bodies
    m = np.asarray(b0.mass, np.float64)
    V0 = np.asarray(b0.V, np.float64)
    X0 = np.asarray(b0.X, np.float64)
    P0 = np.sum(m[:, None] * V0, axis=0)
    scale_p = float(np.sum(m * np.linalg.norm(V0, axis=1)))  # sum |p_b|: |P| itself is ~0 here
    L0 = float(np.sum(np.asarray(b0.inertia) * np.asarray(b0.omega) + m * (X0[:, 0] * V0[:, 1] - X0[:, 1] * V0[:, 0])))
    drift_p = float(np.max(np.hypot(d["px"] - P0[0], d["py"] - P0[1]))) / scale_p
    drift_l = float(np.max(np.abs(d["angular"] - L0))) / abs(L0)
    energy = d["kinetic"] + d["contact"]
    e0 = float(energy[0])
    drift_e = float(np.max(np.abs(energy - e0))) / e0
    touched = float(np.max(d["contact"])) > 0.0
    measured = max(drift_p, drift_l)
    result = CaseResult.compare(
        "grain-collision", "relative drift of total linear and angular momentum", measured, 0.0, 1e-10,
        particles=int(prep.built.particles.n), steps=steps, wall_s=wall,
        reference_source="conservation: central, equal and opposite contact forces",
        details={"momentum_drift": drift_p, "angular_momentum_drift": drift_l, "energy_drift": drift_e,
                 "min_gap_over_dx": gap / dx, "peak_contact_over_energy": float(np.max(d["contact"])) / e0,
                 "final_velocities": np.asarray(state.bodies.V).tolist(),
                 "final_omega": np.asarray(state.bodies.omega).tolist(),
                 "precision": scene.discretisation.precision})
    result.passed = bool(result.passed and gap > 0.0 and touched and drift_e < 0.01)
    return result


FREE_MOTION = Case("grain-free-motion", "spinning, translating grain in vacuum: momentum, angular momentum and "
                   "shape to round-off (float64)", run_free_motion, precision="float64")
COLLISION = Case("grain-collision", "two grains collide: linear and angular momentum to 1e-10 (float64), no "
                 "interpenetration", run_collision, precision="float64")
