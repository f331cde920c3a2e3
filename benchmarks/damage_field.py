"""Why removal's threshold moves with dx: the target's plastic strain and damage under one grain, against dx.

``benchmarks/removal.py`` found that the speed below which one garnet triangle of ``grain-impact-tc4`` removes
nothing falls by about a third per step of dx (10 / 7 / 5 um). Two causes predict that direction:

* quantisation: material leaves only as whole failed particles, so the least removable mass shrinks as dx^2;
* localisation: the triangle's tip is a corner, where the continuum strain has no finite peak, so the largest
  particle strain (which decides the first failure) grows as dx shrinks while the strain's integral converges.

This study tells them apart. Each run is the removal study's run (its dx, speed, offset 0, end time and clamp:
:func:`removal.scene_overrides`), with the triangle's tip sharp or rounded to a radius ``r`` (an arc tangent to
both edges; the grain moved down by r so its lowest point keeps its gap to the surface). At the end it records,
over the intact-or-failed target particles (not the clamp): the largest equivalent plastic strain and its
integral over the area (sum of eps_p m / rho), the areas above 0.05, 0.1 and 0.2, the largest damage (capped at
1) and its integral, the failed particles and the removed mass (the kerf's rule, erosion.REMOVED).

Localisation shows as a peak that grows with 1/dx beside an integral that settles; a rounded tip resolved by
several dx should then give a peak that settles too.

    python benchmarks/damage_field.py [--dx 10e-6 7e-6 5e-6 3.5e-6] [--speed 100] [--tip-radius 0]
        [--work runs/damage_field]

Each run is its own process, cached in ``--work`` as JSON; writes ``benchmarks/results/damage_field.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import load_average, machine_info  # noqa: E402

from awj_jax import atomic  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "damage_field.json"
HEIGHT = 1.0e-4  # the scene's triangle: height [m] (size), tip down
ARC = 16  # segments of the rounded tip's arc
# the rounded tip's chunk: with the scene's 100 steps its lists overflow inside a chunk at every size
# (awj_jax.host_driver.MAX_RERUNS stops it); 40 steps run through
ROUNDED_CHUNK = 40


def rounded_triangle(height: float, r: float, arc: int = ARC) -> np.ndarray:
    """Vertices (arc + 3, 2) [m], counter-clockwise, of the tip-down equilateral triangle of ``height`` about
    its centroid (tip at (0, -2 height / 3)) with the tip replaced by an arc of radius r tangent to both edges:
    its centre on the axis 2 r above the tip (the tip's half-angle is 30 deg), so the lowest point rises by r."""
    a = 2.0 * height / 3.0
    corners = [np.array([a * math.cos(t), a * math.sin(t)]) for t in (-math.pi / 2 + 4 * math.pi / 3,
                                                                     -math.pi / 2 + 2 * math.pi / 3)]
    tip = np.array([a * math.cos(-math.pi / 2), a * math.sin(-math.pi / 2)])
    centre = tip + np.array([0.0, 2 * r])
    arc_pts = [centre + r * np.array([math.cos(t), math.sin(t)])
               for t in np.linspace(-math.pi / 6, -5 * math.pi / 6, arc + 1)]
    poly = np.array(arc_pts + corners)
    area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    return poly if area2 > 0 else poly[::-1]


def scene_of(dx: float, speed: float, r_tip: float, work: Path):
    """(scene, overrides) of one run: removal.py's overrides; with r_tip > 0 the triangle as the rounded polygon
    (a scene file written into ``work``: a polygon takes vertices, not size) moved down by r_tip."""
    import removal

    from awj_jax.config import load_scene

    t_end = removal.t_end_for(speed)
    overrides = list(removal.scene_overrides(dx, speed, 0.0, t_end))
    source = removal.SCENE
    if r_tip > 0:
        base, text = load_scene(removal.SCENE)
        y0 = base.grains[0].centres[0][1]
        old = 'shape = "triangle"\nsize = 1.0e-4\n'  # the scene's grain, HEIGHT as the file writes it
        if old not in text:
            raise SystemExit(f"{removal.SCENE}: its grain is no longer {old!r}; update damage_field.py")
        verts = rounded_triangle(HEIGHT, r_tip).tolist()
        path = work / f"tip_{r_tip:g}.toml"
        path.write_text(text.replace(old, f'shape = "polygon"\nvertices = {verts!r}\n'))
        source = str(path)
        overrides = [o for o in overrides if not o.startswith("grains[0].centres")]
        overrides += ["grains[0].angles=[0.0]", f"grains[0].centres=[[0.0, {y0 - r_tip!r}]]",
                      f"time.chunk_steps={ROUNDED_CHUNK}"]
    return load_scene(source, tuple(overrides))[0], overrides, t_end


def field_run(dx: float, speed: float, r_tip: float, work: str) -> dict:
    """One impact to removal.py's end time; the target's strain and damage at the end (module docstring)."""
    import removal

    from awj_jax import compile_cache

    compile_cache.enable()
    from awj_jax.simulate import prepare

    scene, overrides, t_end = scene_of(dx, speed, r_tip, Path(work))
    prep = prepare(scene)
    built = prep.built
    solid = np.asarray(built.model.kinds.solid, bool)
    start, nbrs = prep.start()
    t0 = time.perf_counter()
    res = prep.runner.run(start, nbrs, t_end)
    wall = time.perf_counter() - t0
    p = res.state.particles
    tgt = solid & (np.asarray(p.body) < 0) & ~np.asarray(p.clamped)
    area = np.asarray(p.mass, np.float64)[tgt] / np.asarray(p.rho, np.float64)[tgt]
    eps = np.asarray(p.solid.eps_p, np.float64)[tgt]
    dmg = np.minimum(np.asarray(p.solid.damage, np.float64)[tgt], 1.0)
    return {"dx": dx, "speed": speed, "tip_radius": r_tip, "t_end": t_end, "overrides": overrides,
            "particles": int(p.n), "steps": int(res.steps), "wall_s": wall,
            "eps_p_max": float(eps.max()), "eps_p_integral_m2": float((eps * area).sum()),
            "area_eps_p_above_m2": {str(c): float(area[eps > c].sum()) for c in (0.05, 0.1, 0.2)},
            "damage_max": float(dmg.max()), "damage_integral_m2": float((dmg * area).sum()),
            "failed": int(np.asarray(p.solid.failed)[tgt].sum()),
            "removed_kg_m": float(removal.removed_masses(res.state, built.origin, solid, dx)["removed"])}


def cached_run(dx: float, speed: float, r_tip: float, work: Path) -> dict:
    """The run, from ``work`` if it is there, else in its own process (written to .part, then renamed)."""
    path = work / f"f_{dx:g}_{speed:g}_{r_tip:g}.json"
    if not path.exists():
        load0 = load_average()
        code = ("import json, sys; sys.path.insert(0, {b!r}); import damage_field as d; "
                "r = d.field_run({dx!r}, {v!r}, {r!r}, {w!r}); open({p!r}, 'w').write(json.dumps(r))").format(
            b=str(Path(__file__).resolve().parent), dx=dx, v=speed, r=r_tip, w=str(work), p=str(path) + ".part")
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if proc.returncode:
            raise SystemExit(f"dx {dx:g}, {speed:g} m/s, tip radius {r_tip:g}: the run failed\n{proc.stderr[-2000:]}")
        part = Path(str(path) + ".part")
        doc = json.loads(part.read_text()) | {"load_before": load0, "load_after": load_average()}
        atomic.write_text(path, json.dumps(doc))
        part.unlink()
    return json.loads(path.read_text())


def trend(runs: list[dict], key: str) -> dict:
    """``key`` against dx, coarsest first, and the ratio of each value to the previous (coarser) one."""
    rows = sorted(runs, key=lambda r: -r["dx"])
    vals = [r[key] for r in rows]
    return {"dx": [r["dx"] for r in rows], "values": vals,
            "ratio_to_coarser": [b / a if a else math.nan for a, b in zip(vals, vals[1:])]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, nargs="+", default=[10e-6, 7e-6, 5e-6, 3.5e-6])
    ap.add_argument("--speed", type=float, default=100.0, help="[m/s]")
    ap.add_argument("--tip-radius", type=float, nargs="+", default=[0.0],
                    help="[m]; 0: sharp (a rounded tip: docs/validation.md)")
    ap.add_argument("--work", default="runs/damage_field")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args(argv)
    bad = [f"--dx {v:g}" for v in args.dx if not v > 0] + [f"--tip-radius {v:g}" for v in args.tip_radius if v < 0]
    if bad or not args.speed > 0:
        print(f"damage_field.py: {', '.join(bad) or f'--speed {args.speed:g}'} is out of range: dx and speed > 0, "
              "tip radius >= 0", file=sys.stderr)
        return 2
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    doc = {"machine": machine_info(jax_runtime=False), "scene": "grain-impact-tc4", "precision": "float32",
           "speed_m_s": args.speed, "offset": 0.0, "height_m": HEIGHT, "arc_segments": ARC, "tips": {}}
    for r_tip in args.tip_radius:
        runs = []
        for dx in args.dx:
            r = cached_run(dx, args.speed, r_tip, work)
            print(f"tip radius {r_tip * 1e6:g} um, dx {dx * 1e6:g} um: eps_p max {r['eps_p_max']:.3f}, integral "
                  f"{r['eps_p_integral_m2'] * 1e12:.1f} um^2, damage max {r['damage_max']:.3f}, failed {r['failed']}, "
                  f"removed {r['removed_kg_m'] * 1e6:.3f} mg/m ({r['wall_s']:.0f} s)", flush=True)
            runs.append(r)
        doc["tips"][f"{r_tip:g}"] = {"runs": runs, **{k: trend(runs, k) for k in (
            "eps_p_max", "eps_p_integral_m2", "damage_max", "damage_integral_m2", "removed_kg_m")}}
    out = atomic.write_text(args.out, json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
