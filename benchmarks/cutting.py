"""Speed of the cutting scenes, and what each scene's physics costs.

Points (each in a fresh process):

* ``default-run``: the whole default scene (``awj run cutting``: build, compile, run to t_end,
  write the HDF5, the kerf history and the figures), wall time and particle-steps/s of the stepping;
* ``large``: the ``cutting`` scene refined to about ``--large`` (default 100k) particles, float32,
  timed over ``--steps`` steps after a warm-up chunk (compilation excluded);
* step-time variants of the ``cutting`` scene, the same way: as built (water, Johnson-Cook TC4,
  grains: no viscosity, walls, mirrors or shifting compiled), ``+viscosity`` (the Newtonian
  viscous term switched on), ``no-grains`` (no rigid bodies or contact compiled) and
  ``water-only`` (the target and clamps made water walls, no grains: no strength, damage or
  contact compiled). The model flags each variant compiled are listed with its time.

Throughput is particle-steps per second over all particles (grain nodes included).

    python benchmarks/cutting.py [--steps 300] [--large 100000]
    python benchmarks/cutting.py --quick        # two variants, few steps, a 10k "large" scene (smoke test)

Results: ``benchmarks/results/cutting.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

from machine import machine_info
from timing import child_point, warm_then_time

RESULTS = Path(__file__).resolve().parent / "results"
SCENE = "cutting"
FLAGS = ("viscosity", "walls", "solids", "plasticity", "failure", "rigid", "contact", "interfaces", "clamps",
         "shifting", "artificial_stress")


def variant_scene(variant: str, target_particles: int | None = None):
    """The ``cutting`` scene changed for one variant (a Scene)."""
    import tomllib

    from awj_jax.config import parse_scene, scene_text
    from awj_jax.schema import dumps_toml

    data = tomllib.loads(scene_text(SCENE))
    data["time"]["snapshots"] = 0
    if variant == "+viscosity":
        data.setdefault("numerics", {})["viscosity"] = True
    if variant in ("no-grains", "water-only"):
        data.pop("grains")
    if variant == "water-only":
        for b in data["blocks"]:
            if b.get("role") in ("solid", "clamp"):
                b["material"], b["role"] = "water", "wall"
    scene = parse_scene(dumps_toml(data))
    if target_particles is not None:
        from awj_jax.scene import build

        n0 = int(build(scene).particles.n)
        dx = scene.discretisation.dx * math.sqrt(n0 / target_particles)
        data["discretisation"]["dx"] = dx
        scene = parse_scene(dumps_toml(data))
    return scene


def step_point(variant: str, steps: int, target_particles: int | None) -> dict:
    """Steady-state step time of one variant (compilation excluded)."""
    from awj_jax.simulate import prepare

    scene = variant_scene(variant, target_particles)
    prep = prepare(scene)
    state, nbrs = prep.start()
    res, start, _, compile_s, reruns, _ = warm_then_time(prep.runner, state, nbrs, steps, min(steps, 100))
    m = prep.built.model
    return {"variant": variant, "precision": scene.discretisation.precision, "dx_m": scene.discretisation.dx,
            "particles": res.particles, "grain_nodes": int((prep.built.particles.body >= 0).sum()),
            "steps": res.steps, "wall_s": res.wall_s, "wall_s_per_step": res.wall_s / max(res.steps, 1),
            "particle_steps_per_s": res.particle_steps_per_s, "compile_and_warmup_s": compile_s,
            "timed_pass_reruns": reruns, "sim_time_s": [float(start.time), float(res.state.time)],
            "compiled": {f: bool(getattr(m, f)) for f in FLAGS} | {
                "artificial_stress": bool(m.solids and m.artificial_stress > 0.0)}}  # a solids-only term


def default_run_point() -> dict:
    """``awj run cutting`` end to end, as a user runs it (with the compile cache of ``$AWJ_COMPILE_CACHE``)."""
    from awj_jax.cli import main

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "cutting.h5"
        t0 = time.perf_counter()
        rc = main(["run", SCENE, "--out", str(out), "--quiet"])
        total = time.perf_counter() - t0
        from awj_jax.io import read_run

        run = read_run(out)
        steps = len(run.diagnostics["time"])
        k = run.tables["kerf"]
        particles = int(run.meta["particles"])
        figures = len(list(Path(d).glob("*.png")))
    if rc != 0:
        raise RuntimeError(f"awj run {SCENE} returned {rc}")
    return {"variant": "default-run", "particles": particles, "steps": steps, "wall_s_total": total,
            "sim_time_s": float(run.diagnostics["time"][-1]), "figures": figures,
            "overall_particle_steps_per_s": particles * steps / total,
            "kerf_end": {c: float(k[c][-1]) for c in ("depth", "top_width", "taper_deg", "removed_area")}}


def _child(args: list[str], env: dict | None = None) -> dict:
    return child_point(__file__, ["--point", *args], env=env)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--large", type=int, default=100_000, help="particles of the large scene")
    ap.add_argument("--large-steps", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="few steps, a 20k-particle large scene, no default run")
    ap.add_argument("--note", default="")
    ap.add_argument("--out", type=Path, default=RESULTS / "cutting.json")
    ap.add_argument("--point", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.point:
        variant, steps, target = args.point
        if variant == "default-run":
            print(json.dumps(default_run_point()))
        else:
            print(json.dumps(step_point(variant, int(steps), int(target) if int(target) else None)))
        return 0
    variants = ("cutting", "+viscosity", "no-grains", "water-only")
    if args.quick:
        args.steps, args.large, args.large_steps = 20, 10_000, 10
        variants = ("cutting", "water-only")
    points = []
    for variant in variants:
        p = _child([variant, str(args.steps), "0"])
        points.append(p)
        on = ", ".join(f for f, v in p["compiled"].items() if v)
        print(f"{variant:12s} {p['particles']:6d} particles  {p['particle_steps_per_s'] / 1e6:6.3f} M particle-steps/s"
              f"  {1e3 * p['wall_s_per_step']:6.2f} ms/step  compiled: {on}", flush=True)
    p = _child(["large", str(args.large_steps), str(args.large)])
    p["variant"] = "large"
    points.append(p)
    print(f"large        {p['particles']:6d} particles  {p['particle_steps_per_s'] / 1e6:6.3f} M particle-steps/s"
          f"  {1e3 * p['wall_s_per_step']:6.1f} ms/step", flush=True)
    if not args.quick:
        # the first run on an empty compile cache, then a second one in a new process on what it stored
        with tempfile.TemporaryDirectory() as cache:
            for variant, label in (("default-run", "cold cache"), ("default-run-warm", "warm cache")):
                p = _child(["default-run", "0", "0"], env={"AWJ_COMPILE_CACHE": cache})
                p["variant"] = variant
                points.append(p)
                print(f"default run  {p['particles']:6d} particles, {p['steps']} steps to {p['sim_time_s']:.3g} s "
                      f"in {p['wall_s_total']:.1f} s total, {label} ({p['overall_particle_steps_per_s'] / 1e6:.3f} M "
                      f"particle-steps/s including build, compile, output)", flush=True)
    base = points[0]["wall_s_per_step"]
    report = {"machine": machine_info(), "note": args.note, "quick": args.quick, "scene": SCENE,
              "points": points,
              "step_time_relative_to_cutting": {p["variant"]: p["wall_s_per_step"] / base
                                                for p in points if "wall_s_per_step" in p}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
