"""Removal against resolution: the speed below which one grain removes nothing, and its erosion ratio, at three dx.

The elementary event of the fed cut: the built-in scene ``grain-impact-tc4`` (one garnet triangle, s = 115 um,
tip first, at normal incidence into Ti-6Al-4V with Johnson-Cook damage and erosion) at dx = 10, 7, 5 um and a
ladder of speeds. The block extents are the scene's at every dx (:mod:`awj_jax.lattice` fills each block with
round(extent / dx) particles per axis); the one exception is the 14.4 um clamp under the target, which at dx =
10 um would be one row 44 % off dx, and is two rows of 10 um there (:data:`CLAMP_AT`; the target block is the
scene's). A run whose block spacing is more than 10 % off dx (:func:`awj_jax.lattice.spacing_deviations`) is
refused.

What is removed is the package's one rule (awj_jax/erosion.py REMOVED, the partition of awj_jax/kerf_history.py):
the target mass no longer intact and connected to the held body, mass_detached + mass_eroded + mass_outflow,
sampled along each run. The erosion ratio is E = removed target mass / grain mass (both per unit thickness).

A single grain's removal is a threshold event that depends on where the lattice sits under the tip, so every
figure is over an ensemble of grain offsets along x within one dx (``--offsets``, fractions of dx): mean, std and
95 % interval of the mean (Student t, :func:`awj_jax.convergence.t_interval`). Per dx:

* the threshold bracket: [the highest speed of the ladder at which no offset removes anything, the lowest at
  which any does] (``threshold.bracket``; the lowest speed whose mean removal exceeds zero is its upper end),
  narrowed by ``--bisect`` steps (the midpoint; where even the ladder's lowest speed removes, 0.7 times it);
* E and the removed mass at each speed (at 300 and 600 m/s over ``--e-offsets`` too), and their relative change
  from one dx to the next (``movement``) with its 95 % interval, against the issue's 10 % criterion.

Each run is its own process (its own JAX), cached in ``--work`` (written to ``.part``, then renamed), so a
killed study resumes. Writes ``benchmarks/results/removal.json`` and ``removal.png``.

    python benchmarks/removal.py [--dx 10e-6 7e-6 5e-6] [--speeds 70 100 130 170 200 250 300 400 600]
        [--offsets 0 0.333 0.667] [--bisect 2] [--until HH:MM] [--work runs/removal]
    python benchmarks/removal.py --quick      # smoke test: dx 10 um, two speeds, one offset
    python benchmarks/removal.py --replot     # the figure again from removal.json
    python benchmarks/removal.py --markdown   # the tables of docs/validation.md from removal.json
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
from removal_report import markdown, plot  # noqa: E402
from removal_stats import (  # noqa: E402, F401  (the helpers tests/test_removal_benchmark.py reads from here)
    CRITERION,
    DOWN,
    E_SPEEDS,
    FLOOR,
    SPEEDS,
    bisection_speed,
    bracket_change,
    ensemble,
    movement,
    overall_verdict,
    ratio_change,
    summarise,
    threshold,
    verdict,
)

SCENE = "grain-impact-tc4"
RESULTS = Path(__file__).resolve().parent / "results" / "removal.json"
DXS = (10e-6, 7e-6, 5e-6)
OFFSETS = (0.0, 1.0 / 3.0, 2.0 / 3.0)
E_OFFSETS = tuple(k / 12.0 for k in range(12) if k % 4)  # run besides at E_SPEEDS: twelve offsets dx / 12 apart
SAMPLES = 20  # removed mass sampled this many times along a run
SETTLED_FROM = 0.75  # the removal counts as settled if it does not change over the last quarter of the run
# dx [m] -> scene overrides: the clamp (blocks[1], 14.4 um thick) as two rows of 10 um at dx = 10 um (one row
# of 14.4 um would be 44 % off dx); the domain's lower edge follows it
CLAMP_AT = {10e-6: ("blocks[1].lower=[-0.0002, -0.000164]", "domain.lower=[-0.0002, -0.000164]")}


GAP = 26.9e-6  # the scene's tip above the target surface [m]: centre 93.6 um, tip 2/3 of the 100 um height below it
AFTER_CONTACT = 0.4e-6  # [s] run on after the tip reaches the surface: the contact, the rebound and the settling


def t_end_for(speed: float) -> float:
    """The run's end time [s] at ``speed`` [m/s]: the tip's free flight to the surface (:data:`GAP`) plus
    :data:`AFTER_CONTACT` (each run records whether the grain separated and the removal was flat over its last
    quarter: ``separated``, ``settled``)."""
    return GAP / speed + AFTER_CONTACT


def run_key(dx: float, speed: float, offset: float) -> str:
    """The cache file's stem of one run: dx [um], speed [m/s], offset [fraction of dx], rounded."""
    return f"dx{dx * 1e6:.4g}_v{speed:.5g}_o{offset:.3f}"


def atomic_write_json(path: Path, doc) -> None:
    """Write ``doc`` as JSON to ``path`` through ``path.part`` renamed onto it: a reader (or a study killed
    mid-write) sees the old file or the whole new one, never a part."""
    path = Path(path)
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(doc, indent=1) + "\n")
    part.replace(path)


def read_cached(path: Path):
    """The finished run cached at ``path`` (None if there is none: a ``.part`` left by a killed run is not one)."""
    path = Path(path)
    return json.loads(path.read_text()) if path.exists() else None


def scene_overrides(dx: float, speed: float, offset: float, t_end: float) -> tuple[str, ...]:
    """The ``awj run --set`` overrides of one run: dx, the grain's velocity (straight down) and centre (moved
    ``offset`` dx along x), the end time, and the clamp at dx = 10 um (:data:`CLAMP_AT`)."""
    from awj_jax.config import load_scene

    y0 = load_scene(SCENE)[0].grains[0].centres[0][1]
    clamp = next((v for k, v in CLAMP_AT.items() if math.isclose(k, dx, rel_tol=1e-6)), ())
    return (f"discretisation.dx={dx!r}", f"grains[0].velocity=[0.0, {-speed!r}]",
            f"grains[0].centres=[[{offset * dx!r}, {y0!r}]]", f"time.t_end={t_end!r}", *clamp)


def removed_masses(state, origin, solid, dx: float) -> dict:
    """The target's mass partition of ``state`` (kerf_history's rule: the intact target connected to the held body)
    {"mass_connected", "mass_detached", "mass_eroded", "mass_outflow", "removed"} [kg/m], "removed" the sum of
    erosion.REMOVED. ``solid`` (N,) the model's solid kinds, ``origin`` the domain's lower corner."""
    from awj_jax.erosion import REMOVED
    from awj_jax.kerf_history import connected_mask, target_mask, target_masses
    from awj_jax.snapshot import snapshot_fields

    snap = snapshot_fields(state, origin)
    tgt = target_mask(snap, solid)
    parts = dict(zip(("mass_connected", "mass_detached", "mass_eroded", "mass_outflow"),
                     target_masses(snap, tgt, connected_mask(snap, tgt, dx))))
    return parts | {"removed": sum(parts[k] for k in REMOVED)}


def removal_run(dx: float, speed: float, offset: float, t_end: float, samples: int = SAMPLES) -> dict:
    """One impact: the removed target mass (erosion.REMOVED of kerf_history's partition) at ``samples`` times,
    the grain's velocity, the particles, steps, wall time and the block spacings against dx."""
    import warnings

    from awj_jax import compile_cache

    compile_cache.enable()
    from awj_jax.config import load_scene
    from awj_jax.lattice import SPACING_WARN, LatticeWarning, block_spacing, spacing_deviations
    from awj_jax.materials import resolve
    from awj_jax.scene_grains import grain_shape
    from awj_jax.simulate import prepare
    from awj_jax.validation import joined_diagnostics, run_in_pieces

    overrides = scene_overrides(dx, speed, offset, t_end)
    scene, _ = load_scene(SCENE, overrides)
    off = spacing_deviations(scene, SPACING_WARN)
    if off:
        raise SystemExit(f"dx = {dx:g} m: block spacings more than 10 % off dx: {off}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LatticeWarning)
        prep = prepare(scene)
    lattice_warnings = [str(w.message) for w in caught if issubclass(w.category, LatticeWarning)]
    built = prep.built
    solid = np.asarray(built.model.kinds.solid, bool)
    g = scene.grains[0]
    shape = grain_shape(g)
    grain_mass = float(shape.mass_properties(resolve([g.material], scene.materials)[0].rho0)[0])
    start, nbrs = prep.start()

    def removed(st) -> dict:
        return removed_masses(st, built.origin, solid, dx)

    first = removed(start)
    series = {k: [v] for k, v in first.items()} | {"time": [0.0], "grain_vy": [-speed]}
    pieces = []
    t0 = time.perf_counter()
    state = start
    for state, res in run_in_pieces(prep, start, nbrs, t_end, samples):
        pieces.append(res)
        for k, v in removed(state).items():
            series[k].append(v)
        series["time"].append(float(state.time))
        series["grain_vy"].append(float(np.asarray(state.bodies.V)[0, 1]))
    wall = time.perf_counter() - t0
    d = joined_diagnostics(pieces)
    p = state.particles
    rem = np.asarray(series["removed"])
    late = rem[np.asarray(series["time"]) >= SETTLED_FROM * t_end]
    return {"dx": dx, "speed": speed, "offset": offset, "t_end": t_end, "overrides": list(overrides),
            "particles": int(p.n), "steps": int(sum(r.steps for r in pieces)), "wall_s": wall,
            "spacings": [list(block_spacing(b, dx)) for b in scene.blocks], "lattice_warnings": lattice_warnings,
            "grain_mass_kg_m": grain_mass, "side_over_dx": float(shape.edge_lengths[0]) / dx,
            "target_mass_kg_m": first["mass_connected"] + first["removed"],
            "removed_kg_m": float(rem[-1]), "erosion_ratio": float(rem[-1]) / grain_mass,
            "settled": bool(np.ptp(late) <= 1e-9 * max(grain_mass, 1e-30)) if late.size else False,
            "late_change_kg_m": float(np.ptp(late)) if late.size else float("nan"),
            "separated": bool(float(d["contact"][-1]) == 0.0), "grain_vy_end": series["grain_vy"][-1],
            "n_failed": int(np.asarray(p.solid.failed).sum()), "series": series,
            "precision": scene.discretisation.precision}


class RunFailed(RuntimeError):
    """One run's process ended with an error (the study goes on without it and says so)."""


def one_run(dx: float, speed: float, offset: float, work: Path, t_end: float | None = None) -> dict:
    """:func:`removal_run` in its own process, cached in ``work`` (written to ``.part``, then renamed)."""
    path = Path(work) / f"{run_key(dx, speed, offset)}.json"
    cached = read_cached(path)
    if cached is not None:
        return cached
    t_end = t_end_for(speed) if t_end is None else t_end
    load0 = load_average()
    code = ("import json, sys; sys.path.insert(0, 'benchmarks'); from removal import removal_run, atomic_write_json; "
            f"from pathlib import Path; r = removal_run({dx!r}, {speed!r}, {offset!r}, {t_end!r}); "
            f"atomic_write_json(Path({str(path) + '.run'!r}), r)")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parent.parent)
    if proc.returncode:
        raise RunFailed(f"{run_key(dx, speed, offset)}: the run failed\n{proc.stderr[-3000:]}")
    run_path = Path(str(path) + ".run")
    r = json.loads(run_path.read_text()) | {"process_wall_s": time.perf_counter() - t0, "load_before": load0,
                                            "load_after": load_average()}
    atomic_write_json(path, r)
    run_path.unlink()
    return r


# ---- the study ----

def plan(dxs, speeds, offsets) -> list[tuple[float, float, float]]:
    """The ladder's runs in the order they are worth having when the study is cut short: the E speeds at
    every dx, then the speeds below them (ascending, every dx at each); and, apart (run after the threshold's
    bisection and the E speeds' further offsets), those above."""
    top = min(E_SPEEDS)
    first = [v for v in speeds if v in E_SPEEDS]
    below = sorted(v for v in speeds if v not in E_SPEEDS and v < top)
    above = sorted(v for v in speeds if v not in E_SPEEDS and v >= top)
    return [(dx, v, o) for group in (first, below) for v in group for dx in dxs for o in offsets], \
        [(dx, v, o) for v in above for dx in dxs for o in offsets]


def relative(path: Path) -> str:
    """``path`` relative to the repository (its name alone when outside it): no absolute path in the JSON."""
    root = Path(__file__).resolve().parent.parent
    try:
        return str(Path(path).resolve().relative_to(root))
    except ValueError:
        return Path(path).name


def public_run(r: dict) -> dict:
    """A cached run as results/removal.json keeps it (its series thinned to time, removed mass, grain vy)."""
    s = r["series"]
    return {k: v for k, v in r.items() if k != "series"} | {
        "series": {k: s[k] for k in ("time", "removed", "grain_vy")}}


def write_results(out: Path, runs: list[dict], meta: dict, complete: bool, missing: list) -> dict:
    per_dx = summarise(runs, meta.get("target_block_area_m2"))
    move = movement(per_dx)
    doc = meta | {"complete": complete, "missing_runs": [run_key(*m) for m in missing],
                  "runs_wall_s_total": sum(r["process_wall_s"] for r in runs),
                  "per_dx": per_dx, "movement": move, "verdict": overall_verdict(move),
                  "load_after": load_average(), "runs": [public_run(r) for r in runs]}
    atomic_write_json(out, doc)
    return doc


def until_passed(until: str | None) -> bool:
    """Whether the UTC clock has passed ``until`` ('HH:MM'; None: never)."""
    if not until:
        return False
    h, m = (int(x) for x in until.split(":"))
    now = time.gmtime()
    return (now.tm_hour, now.tm_min) >= (h, m)


def study(args) -> dict:
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    out = Path(args.out)
    meta = {"scene": SCENE, "precision": "float32", "rule": "removed = mass_detached + mass_eroded + mass_outflow "
            "(awj_jax.erosion.REMOVED; kerf_history: target no longer intact and connected to the held body)",
            "erosion_ratio": "removed target mass / grain mass, per unit thickness",
            "dx": list(args.dx), "speeds": list(args.speeds), "offsets_over_dx": list(args.offsets),
            "more_offsets_at_E_speeds": list(args.e_offsets),
            "t_end_rule": f"{GAP:g} m / speed + {AFTER_CONTACT:g} s", "samples_per_run": SAMPLES,
            "settled_rule": f"removed mass unchanged over t >= {SETTLED_FROM:g} t_end",
            "clamp_overrides": {f"{k * 1e6:g}um": list(v) for k, v in CLAMP_AT.items()},
            "criterion": CRITERION, "work": relative(work), "machine": machine_info(jax_runtime=False) | {
                "backend": "cpu"}, "load_before": load_average()}
    from awj_jax.config import load_scene

    (x0, y0), (x1, y1) = next(b for b in load_scene(SCENE)[0].blocks if b.role == "solid").bounds
    meta["target_block_area_m2"] = (x1 - x0) * (y1 - y0)
    t0 = time.perf_counter()
    first, later = plan(args.dx, args.speeds, args.offsets)
    runs, missing, failed = [], [], []

    def go(todo):
        for dx, v, o in todo:
            if until_passed(args.until) and read_cached(work / f"{run_key(dx, v, o)}.json") is None:
                missing.append((dx, v, o))
                continue
            try:
                r = one_run(dx, v, o, work)
            except RunFailed as err:
                failed.append(run_key(dx, v, o))
                missing.append((dx, v, o))
                print(err, flush=True)
                continue
            runs.append(r)
            print(f"dx {dx * 1e6:g} um, {v:g} m/s, offset {o:.3f} dx: removed {r['removed_kg_m']:.4g} kg/m, "
                  f"E {r['erosion_ratio']:.4g}, {r['n_failed']} failed, settled {r['settled']}, separated "
                  f"{r['separated']} ({r['particles']} particles, {r['steps']} steps, {r['wall_s']:.0f} s)",
                  flush=True)
            write_results(out, runs, meta | {"wall_s": time.perf_counter() - t0, "failed_runs": failed}, False,
                          missing)

    go(first)
    for _ in range(args.bisect):
        todo = []
        for rec in summarise(runs).values():
            v = bisection_speed(rec["threshold"], args.resolution)
            if v is not None:
                todo += [(rec["dx"], v, o) for o in args.offsets]
        go(todo)
    go([(dx, v, o) for v in E_SPEEDS if v in args.speeds for dx in args.dx for o in args.e_offsets])
    go(later)
    doc = write_results(out, runs, meta | {"wall_s": time.perf_counter() - t0, "failed_runs": failed}, not missing,
                        missing)
    plot(doc, Path(args.figure))
    return doc


def bad_argument(args) -> str | None:
    """One line naming the first argument out of range (None: all are in range)."""
    for name, values, ok, allowed in (("--dx", args.dx, lambda v: v > 0.0, "> 0 m"),
                                      ("--speeds", args.speeds, lambda v: v > 0.0, "> 0 m/s"),
                                      ("--offsets", args.offsets, lambda v: 0.0 <= v < 1.0, "in [0, 1) dx"),
                                      ("--e-offsets", args.e_offsets, lambda v: 0.0 <= v < 1.0, "in [0, 1) dx")):
        for v in values:
            if not (math.isfinite(v) and ok(v)):
                return f"argument {name}: {v!r} is out of range: must be {allowed}"
    if args.bisect < 0:
        return f"argument --bisect: {args.bisect} is out of range: must be >= 0"
    if args.until is not None:
        h, _, m = args.until.partition(":")
        if not (h.isdigit() and m.isdigit() and int(h) < 24 and int(m) < 60):
            return f"argument --until: {args.until!r} is not a UTC time HH:MM (00:00 to 23:59)"
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="removal.py", description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, nargs="+", default=list(DXS), help="[m], coarsest first")
    ap.add_argument("--speeds", type=float, nargs="+", default=list(SPEEDS), help="the ladder [m/s]")
    ap.add_argument("--offsets", type=float, nargs="+", default=list(OFFSETS), help="grain offsets along x [dx]")
    ap.add_argument("--e-offsets", type=float, nargs="*", default=list(E_OFFSETS),
                    help="more grain offsets [dx] run at 300 and 600 m/s only, after the ladder and its bisection")
    ap.add_argument("--bisect", type=int, default=2,
                    help="steps on each dx's threshold bracket: its midpoint, or 0.7 times its lowest speed where the "
                         "ladder holds no speed without removal")
    ap.add_argument("--resolution", type=float, default=10.0, help="no bisection of a bracket this narrow [m/s]")
    ap.add_argument("--until", default=None, help="HH:MM UTC: start no run after it (the results say partial)")
    ap.add_argument("--work", default="runs/removal")
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--figure", default=None)
    ap.add_argument("--quick", action="store_true", help="smoke test: dx 10 um, 300 and 600 m/s, one offset")
    ap.add_argument("--replot", action="store_true", help="only the figure, from --out")
    ap.add_argument("--markdown", action="store_true", help="print the tables of docs/validation.md from --out")
    args = ap.parse_args(argv)
    problem = bad_argument(args)
    if problem:
        ap.error(problem)
    if args.quick:
        args.dx, args.speeds, args.offsets, args.e_offsets, args.bisect = [10e-6], [300.0, 600.0], [0.0], [], 0
        if args.out == str(RESULTS):
            args.out = str(Path(args.work) / "removal_quick.json")
    args.figure = args.figure or str(Path(args.out).with_suffix(".png"))
    if args.markdown:
        print(markdown(json.loads(Path(args.out).read_text())))
        return 0
    if args.replot:
        plot(json.loads(Path(args.out).read_text()), Path(args.figure))
    else:
        doc = study(args)
        print(f"verdict: {doc['verdict']}; " + "; ".join(
            f"{k}: threshold {v['threshold']['bracket']}" for k, v in doc["per_dx"].items()))
    print(f"wrote {args.out} and {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
