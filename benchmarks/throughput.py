"""Throughput of the SPH step: particle-steps per second.

Two scenes at ~5k, ~20k and ~80k particles, float32 and float64:

* ``water``: the default water-jet scene (Mie-Grueneisen water, artificial
  viscosity, fixed wall plate), spacing scaled to the particle count;
* ``taylor-green``: the Taylor-Green validation scene (linear EOS, Morris
  viscosity, density diffusion, shifting), nx^2 particles.

Each point compiles and warms up one chunk, runs ``--steps`` steps once to
settle the neighbour-list capacity, then times the same steps again from the
same state (neighbour-list updates and rebuilds included, because a real
run pays for them; compilation excluded). Writes ``benchmarks/results/throughput.json``.

    python benchmarks/throughput.py [--steps 200] [--sizes 5000 20000 80000]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

from machine import machine_info

RESULTS = Path(__file__).resolve().parent / "results"


def one_point(scene_name: str, target: int, dtype: str, steps: int) -> dict:
    """Run in a subprocess-free way: build, warm up, time ``steps`` steps."""
    import jax

    from awj_jax import precision
    from awj_jax.config import load_scene
    from awj_jax.simulate import prepare
    from awj_jax.validation.taylor_green import initial_particles

    if scene_name == "taylor-green":
        nx = int(round(math.sqrt(target)))
        ov = [f"discretisation.dx={1.0 / nx}"]
    else:
        base, _ = load_scene("water-jet")
        n0 = 4160  # particles of the default water-jet scene
        ov = [f"discretisation.dx={base.discretisation.dx * math.sqrt(n0 / target)}"]
    ov += [f"discretisation.precision={dtype}", "time.snapshots=0", "time.t_end=1.0",
           f"time.chunk_steps={min(steps, 100)}"]
    scene, _ = load_scene(scene_name, ov)
    precision.switch_on(dtype)  # a point is its own process: the program's choice, at its start
    prep = prepare(scene)
    parts = prep.built.particles
    if scene_name == "taylor-green":
        parts = initial_particles(scene, parts, scene.case.get("U", 1.0))
    state, nbrs = prep.start(parts)
    t0 = time.perf_counter()
    state, nbrs, _ = prep.runner.run_chunk(state, nbrs, 1.0)  # compile + warm-up
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t0
    # A first pass settles the neighbour-list capacity (a reallocation recompiles
    # the chunk); the timed pass reruns the same steps from the same state with
    # that capacity, so it measures stepping, neighbour updates and rebuilds only.
    first = prep.runner.run(state, nbrs, t_end=1.0, max_steps=steps)
    nbrs = prep.runner.allocate(state.particles.x)
    res = prep.runner.run(state, nbrs, t_end=1.0, max_steps=steps)
    return {"scene": scene_name, "precision": dtype, "particles": res.particles, "steps": res.steps,
            "wall_s": res.wall_s, "particle_steps_per_s": res.particle_steps_per_s,
            "neighbors_per_particle_capacity": int(nbrs.idx.shape[1]), "compile_and_warmup_s": compile_s,
            "reallocations_first_pass": first.reallocations,
            "reallocations_timed": res.reallocations - first.reallocations}


def markdown(report: dict) -> str:
    """Markdown table of a throughput report (for the README)."""
    m = report["machine"]
    lines = [f"Machine: {m['cpu']} ({m['cores']} cores), {m['backend']}, jax {m['jax']}.", "",
             "| scene | precision | particles | M particle-steps/s |", "|---|---|---|---|"]
    for p in report["points"]:
        lines.append(f"| {p['scene']} | {p['precision']} | {p['particles']} | {p['particle_steps_per_s'] / 1e6:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--sizes", type=int, nargs="+", default=[5000, 20000, 80000])
    ap.add_argument("--scenes", nargs="+", default=["water", "taylor-green"])
    ap.add_argument("--precisions", nargs="+", default=["float32", "float64"])
    ap.add_argument("--out", default=str(RESULTS / "throughput.json"))
    ap.add_argument("--point", nargs=4, metavar=("SCENE", "SIZE", "DTYPE", "STEPS"), help=argparse.SUPPRESS)
    ap.add_argument("--markdown", action="store_true", help="print the table of an existing --out JSON and exit")
    args = ap.parse_args(argv)
    if args.markdown:
        print(markdown(json.loads(Path(args.out).read_text())), end="")
        return 0
    if args.point:  # child process: one measurement, JSON on stdout
        scene, size, dtype, steps = args.point
        print(json.dumps(one_point("water-jet" if scene == "water" else scene, int(size), dtype, int(steps))))
        return 0
    points = []
    for scene in args.scenes:
        for dtype in args.precisions:
            for size in args.sizes:
                # a fresh process per point: float64 mode is process-wide in JAX
                out = subprocess.run([sys.executable, __file__, "--point", scene, str(size), dtype, str(args.steps)],
                                     capture_output=True, text=True, check=True)
                p = json.loads(out.stdout.strip().splitlines()[-1])
                p["scene"] = scene
                points.append(p)
                print(f"{scene:13s} {dtype:8s} {p['particles']:7d} particles  "
                      f"{p['particle_steps_per_s'] / 1e6:7.3f} M particle-steps/s  ({p['steps']} steps, "
                      f"{p['wall_s']:.1f} s)", flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"machine": machine_info(), "points": points}, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
