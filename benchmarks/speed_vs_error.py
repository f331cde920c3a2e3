"""Speed against error: what each setting (resolution, precision, kernel, h/dx) costs and what it buys.

Four cases, each against a reference that is not the point itself:

* ``water-hammer``: reflected-shock plateau pressure against the Hugoniot
  (:mod:`awj_jax.validation.water_hammer`, analytic);
* ``taylor-green``: maximum speed at t = 2 against U exp(-8 pi^2 t / Re)
  (:mod:`awj_jax.validation.taylor_green`, analytic);
* ``taylor-bar``: the copper bar at 146 m/s, final length and face diameter against the
  axisymmetric finite-element bar of the same constants (:mod:`awj_jax.validation.taylor_bar`,
  :mod:`awj_jax.fem`; the case ``taylor-bar-cu-146-fem``), computed once per run;
* ``grain-impact``: the garnet triangle into TC4 at normal incidence, deepest tip penetration against
  the run at the finest dx of the sweep (:mod:`awj_jax.validation.grain_impact`).

The kerf's speed against error is an ensemble figure (a single seed's kerf is a threshold event: whether
its grain hits decides it), made by ``benchmarks/kerf_convergence.py`` from the same seeds at several dx.

Each point (and each reference run) is a fresh process (benchmarks/timing.child_point), so neither
compiled programs nor x64 leak between points. Per point: ``process_s`` (the whole child: start,
imports, build, compilation, run, measurement), ``compile_s`` (all JAX compilation in the child, as
``jax.monitoring`` reports it: tracing, lowering, XLA compile), ``run_s`` (the Runner.run calls) and
``stepping_s`` = ``run_s`` minus the compilation inside them: the figures' x axis, compilation
excluded. ``particle_steps_per_s`` = particles x steps / stepping_s (particles: all of them, walls
and grain nodes included).

Errors are |measured / reference - 1|. Each case's figure
(``benchmarks/results/speed_vs_error_<case>.png``) plots error against stepping time, log-log, each
point labelled by its setting, with the Pareto front (no other point both faster and more accurate)
drawn. Peers: PySPH on Taylor-Green (``benchmarks/results/peers.json``) and LAMMPS SMD on the bar
(``benchmarks/results/peers_solid.json``), read from those files, not re-run.

    python benchmarks/speed_vs_error.py [--cases water-hammer taylor-green ...] [--note TEXT]
    python benchmarks/speed_vs_error.py --quick --cases taylor-green   # tiny sizes (smoke test)

Results: ``benchmarks/results/speed_vs_error.json`` (``--out``) and the figures beside it.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from machine import load_average, machine_info
from speed_vs_error_peers import peers_taylor_bar, peers_taylor_green
from speed_vs_error_tables import markdown, pareto, picks, rel_error
from timing import child_point

RESULTS = Path(__file__).resolve().parent / "results"
CASES = ("water-hammer", "taylor-green", "taylor-bar", "grain-impact")
TG_T_END = 2.0  # Taylor-Green end time of the full sweep (the PySPH points' end time too)
FEM_NR = 6  # elements across the bar radius of the FEM reference (the validation case uses 12: 19.80 / 11.99 mm
# at 6 against 19.81 / 12.08 mm at 12, awj_jax.validation.taylor_bar; 6 is a quarter of the cost)


def _s(dx=None, nx=None, precision="float32", kernel=None, h_factor=None, reference=False) -> dict:
    """One setting: resolution (dx [m] or nx), precision, and the kernel / h_factor when not the scene's."""
    out = {"precision": precision}
    if dx is not None:
        out["dx"] = dx
    if nx is not None:
        out["nx"] = nx
    if kernel is not None:
        out["kernel"] = kernel
    if h_factor is not None:
        out["h_factor"] = h_factor
    if reference:
        out["reference"] = True
    return out


F64 = "float64"
# (points, reference run or None), full sweep and --quick
SWEEPS = {
    "water-hammer": {  # dx <= 1.3e-5 m: the periodic slab (0.12 mm) must hold 3 neighbour cells
        "full": ([_s(dx=d) for d in (1e-5, 8e-6, 5e-6)] + [_s(dx=1e-5, precision=F64), _s(dx=1e-5, kernel="wendland")],
                 None),
        "quick": ([_s(dx=1e-5)], None)},
    "taylor-green": {
        "full": ([_s(nx=n) for n in (25, 35, 50)] + [_s(nx=25, precision=F64), _s(nx=35, h_factor=2.0)], None),
        "quick": ([_s(nx=n) for n in (12, 24)], None)},
    "taylor-bar": {  # dx must divide R0 = 3.81 mm and L0 = 25.4 mm: R0/3, R0/6, R0/15
        "full": ([_s(dx=d) for d in (1.27e-3, 6.35e-4, 2.54e-4)] + [_s(dx=6.35e-4, precision=F64)],
                 {"fem_nr": FEM_NR}),
        "quick": ([_s(dx=1.27e-3)], {"fem_nr": 2})},
    "grain-impact": {  # dx must divide 14.4 um (the scene's block edges)
        "full": ([_s(dx=d) for d in (1.44e-5, 7.2e-6)] + [_s(dx=1.44e-5, precision=F64)],
                 _s(dx=4.8e-6, reference=True)),
        "quick": ([_s(dx=1.44e-5)], _s(dx=7.2e-6, reference=True))},
}

DESCRIPTIONS = {
    "water-hammer": ("water slab at 170 m/s on a rigid wall: plateau pressure behind the reflected shock",
                     "Rankine-Hugoniot pressure of the scene's water (cubic Us-up), analytic"),
    "taylor-green": ("Taylor-Green vortex, Re 100, periodic: maximum speed at t_end",
                     "U exp(-8 pi^2 t / Re), closed form"),
    "taylor-bar": ("OFHC copper Taylor bar at 146 m/s, axisymmetric: final length (face diameter beside)",
                   "axisymmetric finite elements (awj_jax.fem), same constants, computed here"),
    "grain-impact": ("garnet triangle at 170 m/s into Ti-6Al-4V, normal incidence: deepest tip penetration",
                     "the same run at the finest dx (the reference run below)"),
}


def label(setting: dict) -> str:
    """Short text of a setting, for the figures: 'dx 10 um f64 wendland h1.6'."""
    parts = []
    if "nx" in setting:
        parts.append(f"nx {setting['nx']}")
    if "dx" in setting:
        dx = setting["dx"]
        parts.append(f"dx {dx * 1e3:g} mm" if dx >= 1e-4 else f"dx {dx * 1e6:g} um")
    parts.append("f64" if setting["precision"] == "float64" else "f32")
    if "kernel" in setting:
        parts.append(setting["kernel"])
    if "h_factor" in setting:
        parts.append(f"h{setting['h_factor']:g}")
    return " ".join(parts)


def overrides(setting: dict) -> list[str]:
    """Scene overrides (``--set`` syntax) of a setting."""
    ov = [f"discretisation.precision={setting['precision']}", "time.snapshots=0"]
    if "dx" in setting:
        ov.append(f"discretisation.dx={setting['dx']!r}")
    if "nx" in setting:
        ov.append(f"discretisation.dx={1.0 / setting['nx']!r}")
    if "kernel" in setting:
        ov.append(f"discretisation.kernel={setting['kernel']}")
    if "h_factor" in setting:
        ov.append(f"discretisation.h_factor={setting['h_factor']!r}")
    return ov


# --- in the child process -------------------------------------------------------------------------------

def _instrument() -> dict:
    """Count JAX compilation time (all of it, and the part inside Runner.run) and the Runner.run calls'
    wall time and steps in this process. Returns the live counters."""
    import jax

    from awj_jax import rollout

    clock = {"compile_s": 0.0, "compile_in_run_s": 0.0, "run_s": 0.0, "steps": 0, "particles": 0, "runs": 0,
             "reallocations": 0, "_in_run": False}

    def listener(name, duration, **_):
        if name.startswith("/jax/core/compile/"):
            clock["compile_s"] += duration
            if clock["_in_run"]:
                clock["compile_in_run_s"] += duration

    jax.monitoring.register_event_duration_secs_listener(listener)
    original = rollout.Runner.run

    def timed_run(self, *args, **kwargs):
        clock["_in_run"] = True
        t0 = time.perf_counter()
        try:
            res = original(self, *args, **kwargs)
        finally:
            clock["run_s"] += time.perf_counter() - t0
            clock["_in_run"] = False
        clock["steps"] += res.steps
        clock["particles"] = res.particles
        clock["runs"] += 1
        clock["reallocations"] = res.reallocations
        return res

    rollout.Runner.run = timed_run
    return clock


def _water_hammer(setting: dict, quick: bool) -> dict:
    from awj_jax.validation import water_hammer

    r = water_hammer.run(overrides(setting))
    return {"measured": r.measured, "reference": r.reference, "units": r.units}


def _taylor_green(setting: dict, quick: bool) -> dict:
    from awj_jax.validation import taylor_green

    t_end = 1.0 if quick else TG_T_END
    _, res, vmax, reference, re = taylor_green.simulate([*overrides(setting), f"time.t_end={t_end!r}"])
    return {"measured": vmax, "reference": reference, "units": "m/s", "t_end": float(res.state.time),
            "reynolds": re}


def _taylor_bar(setting: dict, quick: bool) -> dict:
    from awj_jax.validation import taylor_bar

    _, res, length, diameter = taylor_bar.simulate(overrides(setting), taylor_bar.COPPER_146)
    return {"measured": {"length_mm": 1e3 * length, "diameter_mm": 1e3 * diameter}, "units": "mm",
            "kinetic_energy_left": float(res.diagnostics["kinetic"][-1] / res.diagnostics["kinetic"][0])}


def _grain_impact(setting: dict, quick: bool) -> dict:
    from awj_jax.config import load_scene
    from awj_jax.validation import grain_impact

    scene, _ = load_scene("grain-impact-tc4", overrides(setting))  # the scene's grain: normal incidence
    out = grain_impact._impact(scene)
    return {"measured": out["tip_penetration"], "units": "m", "residual_crater_depth_m": out["crater_depth"],
            "energy_drift": out["energy_drift"]}


MEASURE = {"water-hammer": _water_hammer, "taylor-green": _taylor_green, "taylor-bar": _taylor_bar,
           "grain-impact": _grain_impact}


def point(case: str, setting: dict, quick: bool) -> dict:
    """One setting of one case, measured in this (fresh) process."""
    t0 = time.perf_counter()
    load_before = load_average()
    clock = _instrument()
    from awj_jax import precision

    precision.switch_on(setting.get("precision", "float32"))  # its own process: the program's choice
    out = MEASURE[case](setting, quick)
    stepping = clock["run_s"] - clock["compile_in_run_s"]
    return {"setting": setting, "label": label(setting), **out, "particles": clock["particles"],
            "steps": clock["steps"], "stepping_s": stepping, "run_s": clock["run_s"],
            "compile_s": clock["compile_s"], "compile_in_run_s": clock["compile_in_run_s"],
            "particle_steps_per_s": clock["particles"] * clock["steps"] / stepping,
            "runner_calls": clock["runs"], "reallocations": clock["reallocations"],
            "child_s": time.perf_counter() - t0, "load_average_before": load_before,
            "load_average_after": load_average()}


def fem_point(nr: int) -> dict:
    """The finite-element bar of the copper scene (the taylor-bar reference), in this process."""
    from awj_jax.config import load_scene
    from awj_jax.validation import taylor_bar

    t0 = time.perf_counter()
    scene, _ = load_scene("taylor-bar-cu-146")
    length, diameter, fem = taylor_bar.fem_reference(scene, nr)
    return {"length_mm": 1e3 * length, "diameter_mm": 1e3 * diameter, "elements_across": fem.nr,
            "elements_along": fem.nz, "steps": fem.steps, "wall_s": fem.wall_s, "precision": "float64",
            "wall_s_definition": "FemResult.wall_s (awj_jax.fem.run)", "child_s": time.perf_counter() - t0}


# --- in the parent ----------------------------------------------------------------------------------------

def _run_child(args: list[str]) -> dict:
    t0 = time.perf_counter()
    out = child_point(__file__, args)
    out["process_s"] = time.perf_counter() - t0
    return out


def measure_case(case: str, quick: bool, log=print, save=None) -> dict:
    """The points and the reference run of one case; ``save(result so far)`` after each point."""
    points_spec, ref_spec = SWEEPS[case]["quick" if quick else "full"]
    q = ["--quick"] if quick else []
    result = {"description": DESCRIPTIONS[case][0], "reference_source": DESCRIPTIONS[case][1]}
    reference_run = None
    if case == "taylor-bar":
        reference_run = _run_child(["--fem", str(ref_spec["fem_nr"]), *q])
        log(f"  taylor-bar reference: FEM nr {reference_run['elements_across']}: length "
            f"{reference_run['length_mm']:.3f} mm, face {reference_run['diameter_mm']:.3f} mm "
            f"({reference_run['process_s']:.0f} s)")
    elif ref_spec is not None:
        reference_run = _run_child(["--point", case, json.dumps(ref_spec), *q])
        log(f"  {case} reference {reference_run['label']}: {reference_run['measured']:.6g} "
            f"({reference_run['process_s']:.0f} s)")
    points = []
    for setting in points_spec:
        try:
            p = _run_child(["--point", case, json.dumps(setting), *q])
        except RuntimeError as err:
            points.append({"setting": setting, "label": label(setting), "failed": str(err)[-600:]})
            log(f"  {case} {label(setting)}: FAILED")
            continue
        if case == "taylor-bar":
            p["reference"] = {"length_mm": reference_run["length_mm"], "diameter_mm": reference_run["diameter_mm"]}
            p["errors"] = {k: rel_error(p["measured"][k], p["reference"][k]) for k in ("length_mm", "diameter_mm")}
            p["error"] = p["errors"]["length_mm"]
        else:
            if reference_run is not None:
                p["reference"] = reference_run["measured"]
            p["error"] = rel_error(p["measured"], p["reference"])
        points.append(p)
        if save is not None:
            save({**result, "points": points, "reference_run": reference_run, "partial": True})
        log(f"  {case} {p['label']:24s} {p['particles']:6d} particles {p['steps']:6d} steps  stepping "
            f"{p['stepping_s']:7.2f} s (process {p['process_s']:5.1f} s)  {p['particle_steps_per_s'] / 1e6:6.3f} "
            f"M particle-steps/s  error {p['error']:.3e}", flush=True)
    ok = [p for p in points if "failed" not in p]
    result.update(points=points, reference_run=reference_run, pareto=pareto(ok), pick_for_error_budget=picks(ok))
    if case == "taylor-bar":
        result["pareto_diameter"] = pareto([{**p, "d": p["errors"]["diameter_mm"]} for p in ok], "d")
    return result


def figure(case: str, result: dict, path: Path, machine: dict) -> None:
    """Error against stepping time, log-log, labelled points, the Pareto front; peers in grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("error", "length", "pareto")]
    if case == "taylor-bar":
        panels = [("length_mm", "final length", "pareto"), ("diameter_mm", "face diameter", "pareto_diameter")]
    ok = [p for p in result["points"] if "failed" not in p and p["error"] > 0]
    if not ok:
        return
    fig, axes = plt.subplots(1, len(panels), figsize=(6.4 * len(panels), 4.8), squeeze=False)

    def err(p, key):
        return p["error"] if key == "error" else p["errors"][key]

    for ax, (key, name, front_key) in zip(axes[0], panels):
        for prec, marker in (("float32", "o"), ("float64", "s")):
            sel = [p for p in ok if p["setting"]["precision"] == prec]
            ax.scatter([p["stepping_s"] for p in sel], [err(p, key) for p in sel], marker=marker, label=prec, zorder=3)
        for p in ok:
            ax.annotate(p["label"], (p["stepping_s"], err(p, key)), textcoords="offset points", xytext=(4, 3),
                        fontsize=7)
        by_label = {p["label"]: p for p in ok}
        front = [by_label[lbl] for lbl in result[front_key]]
        ax.step([p["stepping_s"] for p in front], [err(p, key) for p in front], where="post", color="k", lw=1,
                label="Pareto front")
        for peer in result.get("peers", []):
            ax.scatter([peer["stepping_s"]], [err(peer, key)], marker="^", color="grey", zorder=3)
            ax.annotate(peer["label"], (peer["stepping_s"], err(peer, key)), textcoords="offset points",
                        xytext=(4, -9), fontsize=7, color="grey")
        if result.get("peers"):
            ax.scatter([], [], marker="^", color="grey", label=f"peer ({result['peers'][0]['source']})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("stepping wall time [s] (compilation excluded)")
        ax.set_ylabel(f"relative error of {name}" if case == "taylor-bar" else "relative error")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    loads = [v[0] for p in ok for v in (p.get("load_average_before"), p.get("load_average_after")) if v]
    loads += [v[0] for v in result.get("load_average_run", [])]  # (points measured before loads were recorded)
    load = f", load average {min(loads):.1f}-{max(loads):.1f} during the points" if loads else ""
    fig.suptitle(f"{case}: {result['description']}\nreference: {result['reference_source']}\n"
                 f"{machine['cpu']}, {machine['cores']} cores, {machine['backend']}{load}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    ap.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    ap.add_argument("--note", default="")
    ap.add_argument("--out", type=Path, default=RESULTS / "speed_vs_error.json")
    ap.add_argument("--merge", nargs="+", type=Path, help="combine result files of --cases runs made side by side "
                    "into --out (and draw its figures)")
    ap.add_argument("--markdown", action="store_true", help="print the tables of an existing --out and exit")
    ap.add_argument("--point", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--fem", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.point:
        print(json.dumps(point(args.point[0], json.loads(args.point[1]), args.quick)))
        return 0
    if args.fem:
        print(json.dumps(fem_point(args.fem)))
        return 0
    if args.markdown:
        print(markdown(json.loads(args.out.read_text())), end="")
        return 0
    if args.merge:
        return merge(args.merge, args.out, args.note)
    t0 = time.perf_counter()
    cases = {}
    report = {"benchmark": "speed_vs_error", "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "note": args.note,
              "quick": args.quick, "machine": machine_info(), "load_average_at_start": load_average(),
              "reproduce": "python benchmarks/speed_vs_error.py" + (" --quick" if args.quick else "")
              + (" --cases " + " ".join(args.cases) if list(args.cases) != list(CASES) else ""),
              "time_definitions": {
                  "stepping_s": "wall time of the Runner.run calls minus the JAX compilation inside them (the x axis)",
                  "run_s": "wall time of the Runner.run calls, compilation included",
                  "compile_s": "all JAX compilation in the point's process (jax.monitoring /jax/core/compile/*)",
                  "process_s": "the point's whole fresh process: start, imports, build, compile, run, measure",
                  "particle_steps_per_s": "particles x steps / stepping_s"},
              "error_definition": "|measured / reference - 1|", "cases": cases}
    args.out.parent.mkdir(parents=True, exist_ok=True)

    def save(partial: bool) -> None:
        report.update(partial=partial, load_average_at_end=load_average(), wall_s_total=time.perf_counter() - t0)
        args.out.write_text(json.dumps(report, indent=2) + "\n")

    for case in args.cases:
        print(f"{case}:", flush=True)

        def save_case(result, case=case):
            cases[case] = result
            save(True)

        cases[case] = measure_case(case, args.quick, save=save_case)
        if case == "taylor-green":
            cases[case]["peers"] = peers_taylor_green(1.0 if args.quick else TG_T_END)
        if case == "taylor-bar":
            cases[case]["peers"] = peers_taylor_bar()
        save(True)
    save(False)
    machine = report["machine"]
    for case, result in cases.items():
        figure(case, result, args.out.with_name(f"{args.out.stem}_{case}.png"), machine)
    print(f"wrote {args.out} ({report['wall_s_total']:.0f} s)")
    return 0


def merge(paths: list[Path], out: Path, note: str) -> int:
    """One result file (and its figures) from several ``--cases`` runs made side by side: their cases
    together; each run's machine, load averages, wall time and command kept under ``parts``."""
    parts = [json.loads(p.read_text()) for p in paths]
    cases = {case: r for part in parts for case, r in part["cases"].items()}
    for part in parts:
        for r in part["cases"].values():
            r["load_average_run"] = [part["load_average_at_start"], part["load_average_at_end"]]
    for case, r in cases.items():  # a case cut short (partial) has neither front nor budget table yet
        ok = [p for p in r["points"] if "failed" not in p]
        r.update(pareto=pareto(ok), pick_for_error_budget=picks(ok))
        if case == "taylor-bar":
            r["pareto_diameter"] = pareto([{**p, "d": p["errors"]["diameter_mm"]} for p in ok], "d")
    keep = ("created", "note", "load_average_at_start", "load_average_at_end", "wall_s_total", "reproduce",
            "partial")
    report = {**{k: v for k, v in parts[0].items() if k not in ("cases",)}, "note": note or parts[0]["note"],
              "reproduce": "python benchmarks/speed_vs_error.py",
              "load_average_at_start": parts[0]["load_average_at_start"],
              "load_average_at_end": parts[-1]["load_average_at_end"],
              "wall_s_total": max(p["wall_s_total"] for p in parts),
              "parts": [{k: p.get(k) for k in keep} | {"cases": list(p["cases"])} for p in parts], "cases": cases}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    for case, result in cases.items():
        figure(case, result, out.with_name(f"{out.stem}_{case}.png"), report["machine"])
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
