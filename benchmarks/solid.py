"""Solid-mechanics benchmarks: throughput of the solid step, and speed against error.

**Throughput** (``--only throughput``): a Ti-6Al-4V block (library material
``ti6al4v``: Johnson-Cook strength, JC damage and failure, Mie-Grueneisen EOS,
role = "solid") hits a rigid frictionless anvil (``domain.mirror_y``) at
``VELOCITY`` m/s, so that a ~4.5 GPa impact stress (rho0 C0 V, far above the
1.06 GPa yield stress A) makes plasticity active from the first steps. The
block is ``BLOCK_W`` x ``BLOCK_H`` with a mirror plane at x = 0 (mirror_x):

* ``plane-strain``: half of a 2 W wide slab, per unit depth;
* ``axisymmetric``: a cylinder of radius W in r-z (x = r, lower x = 0, the
  axis is the mirror plane) -- same lattice, so the same particle count.

Each point (geometry x precision x size) runs in a fresh process (float64 is
process-wide in JAX): build, compile and run one warm-up chunk (the neighbour
list settles its capacity; the cell-sort pass is compiled too), then time
``--steps`` steps from that state. If the neighbour list had to grow during the
timed pass (a reallocation recompiles the chunk) the pass is rerun from the same
start state with the grown capacity, so the figure is steady-state stepping only
(neighbour updates and rebuilds included, compilation excluded), as in
``throughput.py``. The JSON also records the plastic fraction, max eps_p and
damage at the end, showing the state was not trivially elastic.

**Speed against error** (``--only taylor``): the validation case
``taylor-bar-cu-146`` (OFHC copper rod, 146 m/s, on a rigid frictionless
anvil, axisymmetric) at R0/dx = 6, 15, 30 (``--taylor-ratios``; dx must divide R0 and L0), one process
per resolution, via ``run_case(name, ["discretisation.dx=<m>", ...])``. It
records the case's stepping wall time and its final length / face diameter
errors, and plots |error| against wall time to ``benchmarks/results/solid_taylor.png``.

**Resolution study** (``--only taylor-resolution``): the same copper bar at R0/dx = 6, 15, 30
(``--taylor-ratios``) with the scene's numerics (``default``: the reconstructed viscosity with density
diffusion) and the variants of ``VARIANTS`` (``--variants``), against the finite-element bar of the same
constants (``taylor-bar-cu-146-fem``'s reference, read from ``results/validation.jsonl``); ``--bar steel``
runs the 42CrMo4 bar against DynELA/Abaqus instead (section ``taylor_resolution_steel``). Besides length
and face it records whether the bar came to rest: the energy
error max |E(t) - E(0)| / E(0), the fastest particle at the end and the particles lost (left the box). Points
are merged into the existing section by (variant, R0/dx), so a study can be run a part at a time.

Results go to ``benchmarks/results/solid.json`` (``--out``); a run of one
part keeps the other part's section of an existing file. Each section stores
the machine description and the load average before and after (the 1-minute
load shows whether other jobs shared the machine), plus ``--note``.

    python benchmarks/solid.py                       # both parts, default sizes
    python benchmarks/solid.py --only throughput [--sizes 5000 20000] [--steps 200]
    python benchmarks/solid.py --only taylor [--taylor-ratios 6 15 30] [--taylor-set key=value ...]
    python benchmarks/solid.py --quick               # tiny sizes (smoke test)
    python benchmarks/solid.py --markdown            # tables of an existing --out JSON
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

from machine import machine_info
from solid_tables import markdown, percent
from timing import child_point, warm_then_time

from awj_jax import atomic

RESULTS = Path(__file__).resolve().parent / "results"

MATERIAL = "ti6al4v"
VELOCITY = 200.0  # impact speed [m/s]
BLOCK_W = 5.0e-3  # half-width (plane strain) / radius (axisymmetric) [m]
BLOCK_H = 20.0e-3  # height [m]

TAYLOR_CASE = "taylor-bar-cu-146"
# the resolution study's bars (--bar): the case's scene and the report section it goes to
BARS = {"copper": ("taylor-bar-cu-146", "taylor_resolution"),
        "steel": ("taylor-bar-42crmo4-287", "taylor_resolution_steel")}
TAYLOR_R0 = 3.81e-3  # rod radius [m] (Johnson & Cook 1983 test: L0 25.4 mm, D0 7.62 mm), if the scene is absent

GEOMETRIES = ("plane-strain", "axisymmetric")
PRECISIONS = ("float32", "float64")


def load_average() -> list[float] | None:
    """1, 5 and 15-minute load averages (None where unavailable)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


# ---------------------------------------------------------------------------------------------------------------
# Throughput


def block_scene_toml(geometry: str, target: int, precision: str, chunk_steps: int) -> tuple[str, float]:
    """(TOML text, dx [m]) of the impact scene with about ``target`` particles.

    dx = sqrt(W H / target) gives (W/dx)(H/dx) ~ target lattice sites in the block.
    """
    dx = math.sqrt(BLOCK_W * BLOCK_H / target)
    text = f"""
name = "solid-benchmark"
description = "{MATERIAL} block at {VELOCITY} m/s on a rigid frictionless anvil ({geometry})"
[domain]
lower = [0.0, 0.0]
upper = [{3.0 * BLOCK_W!r}, {1.2 * BLOCK_H!r}]
geometry = "{geometry}"
mirror_x = true
mirror_y = true
[discretisation]
dx = {dx!r}
precision = "{precision}"
[time]
t_end = 1.0
chunk_steps = {chunk_steps}
snapshots = 0
[[blocks]]
name = "block"
material = "{MATERIAL}"
role = "solid"
lower = [0.0, 0.0]
upper = [{BLOCK_W!r}, {BLOCK_H!r}]
velocity = [0.0, {-VELOCITY!r}]
"""
    return text, dx


def throughput_point(geometry: str, target: int, precision: str, steps: int) -> dict:
    """One measurement (run in its own process): build, warm up, time ``steps`` steps."""
    import numpy as np

    from awj_jax import precision as precision_mode
    from awj_jax.config import parse_scene
    from awj_jax.simulate import prepare

    chunk = min(steps, 100)
    text, dx = block_scene_toml(geometry, target, precision, chunk)
    precision_mode.switch_on(precision)  # a point is its own process: the program's choice, at its start
    prep = prepare(parse_scene(text))
    runner = prep.runner
    state, nbrs = prep.start()
    res, start, warm, compile_s, reruns, realloc_timed = warm_then_time(runner, state, nbrs, steps, chunk)
    sol = res.state.particles.solid
    eps_p = np.asarray(sol.eps_p)
    return {"geometry": geometry, "precision": precision, "material": MATERIAL, "impact_velocity_m_s": VELOCITY,
            "dx_m": dx, "particles": res.particles, "steps": res.steps, "wall_s": res.wall_s,
            "particle_steps_per_s": res.particle_steps_per_s,
            "sim_time_s": [float(start.time), float(res.state.time)],
            "neighbors_per_particle_capacity": int(res.nbrs.idx.shape[1]), "compile_and_warmup_s": compile_s,
            "reallocations_warmup": int(warm.reallocations), "timed_pass_reruns": reruns,
            "reallocations_timed": realloc_timed,
            "plastic_fraction_end": float((eps_p > 0).mean()), "eps_p_max_end": float(eps_p.max()),
            "damage_max_end": float(np.asarray(sol.damage).max()),
            "failed_end": int(np.asarray(sol.failed).sum())}


def run_throughput(args) -> dict:
    load0 = load_average()
    points = []
    for geometry in args.geometries:
        for precision in args.precisions:
            for size in args.sizes:
                p = _child(["--point", geometry, str(size), precision, str(args.steps)])
                points.append(p)
                print(f"{geometry:13s} {precision:8s} {p['particles']:7d} particles  "
                      f"{p['particle_steps_per_s'] / 1e6:7.3f} M particle-steps/s  ({p['steps']} steps, "
                      f"{p['wall_s']:.1f} s; plastic {100 * p['plastic_fraction_end']:.0f} %)", flush=True)
    return {"machine": machine_info(), "note": args.note, "load_average_before": load0,
            "load_average_after": load_average(),
            "scene": {"material": MATERIAL, "impact_velocity_m_s": VELOCITY, "block_m": [BLOCK_W, BLOCK_H],
                      "mirror_x": True, "mirror_y": True},
            "points": points}


# ---------------------------------------------------------------------------------------------------------------
# Taylor bar: speed against error


def taylor_radius(case: str = TAYLOR_CASE) -> float:
    """Rod radius R0 [m]: from the case's scene (its solid block's width) when it loads, else TAYLOR_R0."""
    try:
        from awj_jax.config import load_scene

        scene, _ = load_scene(case)
    except Exception:  # the scene is not there (yet): the documented rod
        return TAYLOR_R0
    for b in scene.blocks:
        if b.role == "solid" and b.shape == "rectangle" and b.lower is not None and b.upper is not None:
            return float(b.upper[0] - b.lower[0])
    return TAYLOR_R0


def taylor_point(ratio: float, extra: list[str]) -> dict:
    """One resolution (own process): run_case with dx = R0 / ratio."""
    from awj_jax.validation import run_case

    r0 = taylor_radius()
    dx = r0 / ratio
    t0 = time.perf_counter()
    r = run_case(TAYLOR_CASE, [f"discretisation.dx={dx!r}", *extra])
    d = r.details
    return {"r0_over_dx": ratio, "r0_m": r0, "dx_m": dx, "overrides": [f"discretisation.dx={dx!r}", *extra],
            "particles": r.particles, "steps": r.steps, "wall_s": r.wall_s,
            "process_wall_s": time.perf_counter() - t0,
            "final_length_mm": d.get("final_length_mm"), "face_diameter_mm": d.get("face_diameter_mm"),
            "length_error": d.get("length_error"), "diameter_error": d.get("diameter_error"),
            "passed": r.passed, "summary": r.summary(), "result": dataclasses.asdict(r)}


def run_taylor(args) -> dict:
    load0 = load_average()
    points = []
    for ratio in args.taylor_ratios:
        cmd = ["--taylor-point", repr(ratio)] + [a for kv in args.taylor_set for a in ("--taylor-set", kv)]
        p = _child(cmd)
        points.append(p)
        print(f"R0/dx = {ratio:g}: {p['particles']} particles, {p['steps']} steps, {p['wall_s']:.1f} s; "
              f"length error {percent(p['length_error'])}, diameter error {percent(p['diameter_error'])}  "
              f"[{p['summary']}]", flush=True)
    return {"machine": machine_info(), "note": args.note, "load_average_before": load0,
            "load_average_after": load_average(), "case": TAYLOR_CASE, "extra_overrides": list(args.taylor_set),
            "points": points}


# default: the scene's own numerics (the reconstructed viscosity, numerics.av_switch =
# "reconstruction", with density diffusion 0.1); reconstruction: that without the diffusion (an earlier
# default); monaghan-diffusion: Monaghan's plain viscosity with the diffusion; monaghan: Monaghan's plain
# viscosity alone (the first default); corrected: that with the Bonet & Lok corrected stress force.
NO_DIFFUSION = "numerics.density_diffusion=0.0"
VARIANTS = {"default": [], "reconstruction": [NO_DIFFUSION],
            "monaghan-diffusion": ['numerics.av_switch="none"'],
            "monaghan": ['numerics.av_switch="none"', NO_DIFFUSION],
            "corrected": ['numerics.av_switch="none"', "numerics.solid_force_correction=true", NO_DIFFUSION]}


def fem_reference_mm() -> tuple[float, float, str]:
    """(length, face diameter) [mm] of the finite-element copper bar and where they come from: the stored
    ``taylor-bar-cu-146-fem`` result of results/validation.jsonl, else a run of the finite elements."""
    path = RESULTS / "validation.jsonl"
    if path.exists():
        for line in path.read_text().splitlines():
            r = json.loads(line)
            if r.get("case") == "taylor-bar-cu-146-fem":
                return r["reference"], r["details"]["face_diameter_reference_mm"], str(path.name)
    from awj_jax.config import load_scene
    from awj_jax.validation import taylor_bar

    length, diameter, _ = taylor_bar.fem_reference(load_scene(TAYLOR_CASE)[0])
    return 1e3 * length, 1e3 * diameter, "awj_jax.fem (run now)"


def bar_reference(bar: str):
    """The resolution study's reference of a bar: (length, face diameter) [mm] and where they come from:
    copper, the finite-element bar of the same constants (:func:`fem_reference_mm`); steel, DynELA/Abaqus."""
    if bar == "copper":
        return fem_reference_mm()
    from awj_jax.validation.taylor_bar import STEEL_287

    return STEEL_287.length_mm, STEEL_287.diameter_mm, STEEL_287.source


def resolution_point(ratio: float, variant: str, bar: str = "copper") -> dict:
    """One point of the resolution study (own process): the bar (copper or steel) at dx = R0 / ratio."""
    import numpy as np

    from awj_jax.validation import taylor_bar

    case = BARS[bar][0]
    dx = taylor_radius(case) / ratio
    overrides = [f"discretisation.dx={dx!r}", *VARIANTS[variant]]
    t0 = time.perf_counter()
    ref = taylor_bar.COPPER_146 if bar == "copper" else taylor_bar.STEEL_287
    scene, res, length, diameter = taylor_bar.simulate(overrides, ref=ref)
    parts, d = res.state.particles, res.diagnostics
    active = np.asarray(parts.active)
    speed = np.linalg.norm(np.asarray(parts.v, dtype=np.float64), axis=1)
    energy = np.asarray(d["kinetic"], dtype=np.float64) + np.asarray(d["internal"], dtype=np.float64)
    finite = all(bool(np.all(np.isfinite(np.asarray(a)))) for a in (parts.x, parts.v, parts.solid.S))
    return {"variant": variant, "r0_over_dx": ratio, "dx_m": dx, "overrides": overrides,
            "particles": int(res.particles), "steps": int(res.steps), "wall_s": res.wall_s,
            "wall_s_per_step": res.wall_s / max(res.steps, 1), "process_wall_s": time.perf_counter() - t0,
            "final_length_mm": 1e3 * length, "face_diameter_mm": 1e3 * diameter,
            "energy_error": float(np.abs(energy - energy[0]).max() / energy[0]),
            "kinetic_energy_left": float(d["kinetic"][-1] / d["kinetic"][0]),
            "max_speed_end_m_s": float(speed[active].max()), "particles_lost": int((~active).sum()),
            "max_plastic_strain": float(np.asarray(parts.solid.eps_p)[active].max()), "finite": finite,
            "precision": scene.discretisation.precision}


def run_taylor_resolution(args, old: dict | None, save) -> dict:
    """The resolution study section, passed to ``save`` after each point; points of ``old`` not rerun are
    kept."""
    length_ref, face_ref, source = bar_reference(args.bar)
    points = {(p["variant"], p["r0_over_dx"]): p for p in (old or {}).get("points", [])}
    load0 = load_average()

    def section():
        return {"machine": machine_info(), "note": args.note, "load_average_before": load0,
                "load_average_after": load_average(), "case": BARS[args.bar][0],
                "fem_reference": {"final_length_mm": length_ref, "face_diameter_mm": face_ref, "source": source},
                "variants": {k: VARIANTS[k] for k in sorted({v for v, _ in points})},
                "points": sorted(points.values(), key=lambda p: (p["variant"], p["r0_over_dx"]))}

    for variant in args.variants:
        for ratio in args.taylor_ratios:
            try:
                p = _child(["--resolution-point", repr(ratio), variant, args.bar])
            except RuntimeError as exc:  # an unstable run (the runner's guards stop it): a measured result
                points[(variant, ratio)] = {"variant": variant, "r0_over_dx": ratio, "failed": str(exc)[-600:],
                                            "load_average_after": load_average()}
                print(f"{variant} R0/dx = {ratio:g}: FAILED {str(exc)[-300:]}", flush=True)
                save(section())
                continue
            p["length_error"] = p["final_length_mm"] / length_ref - 1.0
            p["diameter_error"] = p["face_diameter_mm"] / face_ref - 1.0
            p["load_average_after"] = load_average()
            points[(variant, ratio)] = p
            print(f"{variant} R0/dx = {ratio:g}: length {p['final_length_mm']:.3f} mm ({percent(p['length_error'])}), "
                  f"face {p['face_diameter_mm']:.3f} mm ({percent(p['diameter_error'])}), energy error "
                  f"{p['energy_error']:.2e}, max speed {p['max_speed_end_m_s']:.2f} m/s, lost {p['particles_lost']}, "
                  f"{p['steps']} steps in {p['wall_s']:.1f} s", flush=True)
            save(section())
    return section()


def taylor_plot(section: dict, path: Path) -> None:
    """Speed against error: x = stepping wall time [s], y = |relative error| [%] of length and diameter."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = section["points"]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for key, label, marker in (("length_error", "final length", "o"), ("diameter_error", "face diameter", "s")):
        xs = [p["wall_s"] for p in pts if p.get(key) is not None]
        ys = [100 * abs(p[key]) for p in pts if p.get(key) is not None]
        ax.plot(xs, ys, marker=marker, label=label)
        for p in pts:
            if p.get(key) is not None:
                ax.annotate(f"dx = {1e3 * p['dx_m']:.3g} mm (R0/{p['r0_over_dx']:g})", (p["wall_s"], 100 * abs(p[key])),
                            textcoords="offset points", xytext=(5, 4), fontsize=7)
    # tolerances of the case: 3 % on the length, 5 % on the diameter (details of the CaseResult)
    for key, label, color in (("length_tolerance", "length tolerance", "C0"),
                              ("diameter_tolerance", "diameter tolerance", "C1")):
        tol = next((p["result"]["details"].get(key) for p in pts if "result" in p), None)
        if tol is not None:
            ax.axhline(100 * tol, color=color, ls="--", lw=0.8, label=label)
    walls = [p["wall_s"] for p in pts if p["wall_s"] > 0]
    if walls and max(walls) > 5 * min(walls):
        ax.set_xscale("log")
    ax.set_xlabel("stepping wall time [s]")
    ax.set_ylabel("|relative error| [%]")
    m = section["machine"]
    ax.set_title(f"{section['case']}: speed against error\n{m['cpu']} ({m['cores']} cores), {m['backend']}",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------------------------
# Driver


def _child(extra: list[str]) -> dict:
    return child_point(__file__, extra)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=["throughput", "taylor", "taylor-resolution"],
                    help="run one part (default: throughput and taylor)")
    ap.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=sorted(VARIANTS),
                    help="solid force of the resolution study (default: both)")
    ap.add_argument("--quick", action="store_true",
                    help="tiny sizes for a smoke test: --sizes 400 --steps 20 --taylor-ratios 3 6 unless given")
    ap.add_argument("--sizes", type=int, nargs="+", help="target particle counts (default 5000 20000)")
    ap.add_argument("--steps", type=int, help="timed steps per throughput point (default 200)")
    ap.add_argument("--geometries", nargs="+", choices=GEOMETRIES, default=list(GEOMETRIES))
    ap.add_argument("--precisions", nargs="+", choices=PRECISIONS, default=list(PRECISIONS))
    ap.add_argument("--taylor-ratios", type=float, nargs="+",
                    help="R0/dx of the Taylor runs (default 6 15 30; dx must divide R0 and L0)")
    ap.add_argument("--taylor-set", action="append", default=[], metavar="KEY=VALUE",
                    help="extra override for every Taylor run (repeatable)")
    ap.add_argument("--note", default="", help="free text stored with the results (e.g. 'machine shared')")
    ap.add_argument("--out", default=str(RESULTS / "solid.json"))
    ap.add_argument("--plot", default=str(RESULTS / "solid_taylor.png"), help="speed-vs-error PNG")
    ap.add_argument("--markdown", action="store_true", help="print the tables of an existing --out JSON and exit")
    ap.add_argument("--point", nargs=4, metavar=("GEOMETRY", "SIZE", "DTYPE", "STEPS"), help=argparse.SUPPRESS)
    ap.add_argument("--taylor-point", metavar="RATIO", help=argparse.SUPPRESS)
    ap.add_argument("--bar", choices=sorted(BARS), default="copper",
                    help="bar of the resolution study: copper (against the finite elements, section "
                    "taylor_resolution) or steel (against DynELA/Abaqus, section taylor_resolution_steel)")
    ap.add_argument("--resolution-point", nargs=3, metavar=("RATIO", "VARIANT", "BAR"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.markdown:
        print(markdown(json.loads(Path(args.out).read_text())), end="")
        return 0
    if args.point:  # child process: one throughput measurement, JSON on stdout
        geometry, size, dtype, steps = args.point
        print(json.dumps(throughput_point(geometry, int(size), dtype, int(steps))))
        return 0
    if args.taylor_point:  # child process: one Taylor resolution, JSON on stdout
        print(json.dumps(taylor_point(float(args.taylor_point), args.taylor_set), default=str))
        return 0
    if args.resolution_point:  # child process: one point of the resolution study, JSON on stdout
        ratio, variant, bar = args.resolution_point
        print(json.dumps(resolution_point(float(ratio), variant, bar)))
        return 0

    args.sizes = args.sizes or ([400] if args.quick else [5000, 20000])
    args.steps = args.steps or (20 if args.quick else 200)
    args.taylor_ratios = args.taylor_ratios or ([3.0, 6.0] if args.quick else [6.0, 15.0, 30.0])
    out = Path(args.out)
    report = json.loads(out.read_text()) if out.exists() else {}
    if args.only in (None, "throughput"):
        report["throughput"] = run_throughput(args)
        report["throughput"]["quick"] = args.quick
    if args.only in (None, "taylor"):
        from awj_jax.validation import list_cases

        if TAYLOR_CASE not in list_cases():
            msg = f"validation case {TAYLOR_CASE!r} is not registered (awj_jax/validation/taylor_bar.py)"
            if args.only == "taylor":
                print(f"error: {msg}", file=sys.stderr)
                return 2
            print(f"skipping the Taylor part: {msg}", file=sys.stderr)
        else:
            report["taylor"] = run_taylor(args)
            report["taylor"]["quick"] = args.quick
            taylor_plot(report["taylor"], Path(args.plot))
            print(f"wrote {args.plot}")
    if args.only == "taylor-resolution":
        key = BARS[args.bar][1]

        def save(section):  # after every point: a long study keeps what it measured
            report[key] = section
            atomic.write_text(out, json.dumps(report, indent=2, default=str))

        run_taylor_resolution(args, report.get(key), save)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(out, json.dumps(report, indent=2, default=str))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
