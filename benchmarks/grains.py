"""What rigid grains cost: the step with and without 50 abrasive grains, at ~20k particles.

Scene: a water jet (``JET_W`` x ``JET_L``, 170 m/s, the source paper's water) just above a
Ti-6Al-4V plate (Johnson-Cook strength, damage and failure), plane strain.
The ``grains`` variant adds ``N_GRAINS`` garnet triangles of height
``GRAIN_H`` in the jet (the source paper's random layered layout, seed 0); the grains
displace the water they cover, so both variants have about the same particle
count. The grains compile the rigid-body dynamics, the node-water boundary
coupling and the contact force between bodies.

Each point runs in a fresh process: build, compile and run one warm-up chunk
(the neighbour list settles its capacity), then time ``--steps`` steps from
that state; a timed pass during which the neighbour list grew is rerun with
the grown capacity (compilation excluded, neighbour updates included).
Throughput is particle-steps per second over all particles (grain nodes
included); the JSON also gives the wall time per step, whose ratio is the
cost the grains add.

    python benchmarks/grains.py [--steps 200] [--target 20000] [--precisions float32 float64]
    python benchmarks/grains.py --quick         # a small scene (smoke test)

Results: ``benchmarks/results/grains.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from machine import machine_info
from timing import child_point, warm_then_time

RESULTS = Path(__file__).resolve().parent / "results"

JET_W, JET_L = 1.6e-3, 2.0e-3  # jet width and length [m]
PLATE_W, PLATE_H = 4.0e-3, 0.6e-3  # target plate [m]
SPEED = 170.0  # jet speed [m/s]
N_GRAINS = 50
GRAIN_H = 1.0e-4  # triangle height [m]


def scene_toml(target: int, grains: bool, precision: str, n_grains: int = N_GRAINS) -> tuple[str, float]:
    """(TOML, dx) of the benchmark scene with about ``target`` lattice particles."""
    dx = math.sqrt((JET_W * JET_L + PLATE_W * PLATE_H) / target)
    gap = 2.0 * dx
    text = f"""
name = "grains-benchmark"
[domain]
lower = [{-0.5 * PLATE_W!r}, {-PLATE_H!r}]
upper = [{0.5 * PLATE_W!r}, {gap + JET_L + 4 * dx!r}]
[discretisation]
dx = {dx!r}
precision = "{precision}"
[time]
t_end = 1.0
chunk_steps = 50
snapshots = 0
[[blocks]]
name = "jet"
material = "water"
lower = [{-0.5 * JET_W!r}, {gap!r}]
upper = [{0.5 * JET_W!r}, {gap + JET_L!r}]
velocity = [0.0, {-SPEED!r}]
[[blocks]]
name = "plate"
material = "ti6al4v"
role = "solid"
lower = [{-0.5 * PLATE_W!r}, {-PLATE_H!r}]
upper = [{0.5 * PLATE_W!r}, 0.0]
"""
    if grains:
        text += f"""
[[grains]]
shape = "triangle"
size = {GRAIN_H!r}
layout = "random"
jet = "jet"
count = {n_grains}
seed = 0
"""
    return text, dx


def point(target: int, grains: bool, precision: str, steps: int, n_grains: int) -> dict:
    """One measurement, in its own process."""
    from awj_jax import precision as precision_mode
    from awj_jax.config import parse_scene
    from awj_jax.simulate import prepare

    text, dx = scene_toml(target, grains, precision, n_grains)
    precision_mode.switch_on(precision)  # a point is its own process: the program's choice, at its start
    prep = prepare(parse_scene(text))
    runner = prep.runner
    state, nbrs = prep.start()
    res, start, _, compile_s, reruns, _ = warm_then_time(runner, state, nbrs, steps, min(steps, 50))
    parts = prep.built.particles
    n_nodes = int((parts.body >= 0).sum())
    return {"grains": n_grains if grains else 0, "precision": precision, "dx_m": dx, "particles": res.particles,
            "grain_nodes": n_nodes, "steps": res.steps, "wall_s": res.wall_s,
            "wall_s_per_step": res.wall_s / max(res.steps, 1), "particle_steps_per_s": res.particle_steps_per_s,
            "sim_time_s": [float(start.time), float(res.state.time)], "compile_and_warmup_s": compile_s,
            "neighbors_per_particle_capacity": int(res.nbrs.idx.shape[1]), "timed_pass_reruns": reruns,
            "contact_energy_end_J_per_m": float(res.diagnostics["contact"][-1]) if grains else 0.0}


def _child(args: list[str]) -> dict:
    return child_point(__file__, ["--point", *args])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--target", type=int, default=20000)
    ap.add_argument("--grains", type=int, default=N_GRAINS)
    ap.add_argument("--precisions", nargs="+", default=["float32"], choices=["float32", "float64"])
    ap.add_argument("--quick", action="store_true", help="small scene, few steps (smoke test)")
    ap.add_argument("--note", default="")
    ap.add_argument("--out", type=Path, default=RESULTS / "grains.json")
    ap.add_argument("--point", nargs=5, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.point:
        target, grains, precision, steps, n_grains = args.point
        print(json.dumps(point(int(target), grains == "1", precision, int(steps), int(n_grains))))
        return 0
    if args.quick:
        args.target, args.steps, args.grains = 3000, 20, 8
    points = []
    for precision in args.precisions:
        for grains in (False, True):
            p = _child([str(args.target), "1" if grains else "0", precision, str(args.steps), str(args.grains)])
            points.append(p)
            print(f"{precision:8s} grains {p['grains']:3d}: {p['particles']:6d} particles ({p['grain_nodes']} nodes)"
                  f"  {p['particle_steps_per_s'] / 1e6:6.3f} M particle-steps/s, {1e3 * p['wall_s_per_step']:.1f} ms"
                  f"/step", flush=True)
    by = {(p["precision"], p["grains"] > 0): p for p in points}
    cost = {prec: by[(prec, True)]["wall_s_per_step"] / by[(prec, False)]["wall_s_per_step"]
            for prec in args.precisions}
    report = {"machine": machine_info(), "note": args.note, "quick": args.quick,
              "scene": {"jet_m": [JET_W, JET_L], "plate_m": [PLATE_W, PLATE_H], "speed_m_s": SPEED,
                        "grain": f"triangle h = {GRAIN_H} m, garnet, random layout", "target_particles": args.target},
              "points": points, "step_time_ratio_with_grains": cost}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    for prec, r in cost.items():
        print(f"{prec}: a step with {args.grains} grains takes {r:.2f} x the time of one without")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
