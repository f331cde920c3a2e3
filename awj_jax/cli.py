"""The ``awj`` command.

    awj run [SCENE] [--set KEY=VALUE ...] [--out RUN.h5]   run a scene (default: cutting)
    awj scenes [--fields]                                  list built-in scenes / scene keys
    awj validate CASE [--set ...] [--json]                 run one validation case
    awj validate --list | --all [--markdown FILE]          list / run all cases
    awj plot RUN.h5 [--out DIR] [--color C,..] [--snapshot I]  PNG figures of a run
    awj kerf RUN.h5 [--tol M]                              (re)compute the kerf history of a run
    awj montecarlo SCENE --seeds N [--first K] [--batch B] [--set ...] [--out MC.h5]
                                                           kerf statistics over N random layouts

A run of a jet (a fluid block or grains) on a target (a role = "solid" block) also writes its kerf history (in the HDF5
file and as <run>_kerf.csv, <run>_profiles.csv) and its figures (<run>_*.png; --no-plots skips them).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_SCENE = "cutting"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="awj", description="SPH simulation of abrasive waterjet cutting")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scene")
    r.add_argument("scene", nargs="?", default=DEFAULT_SCENE, help="built-in scene name or TOML path")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene field, e.g. --set time.t_end=1e-6")
    r.add_argument("--out", help="output HDF5 path (default: runs/<scene>.h5)")
    r.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    r.add_argument("--seed", type=int, help="draw every random grain layout from this seed (group i from "
                   "seed + i): member SEED of `awj montecarlo`")

    s = sub.add_parser("scenes", help="list built-in scenes")
    s.add_argument("--fields", action="store_true", help="list every scene key with its range")

    v = sub.add_parser("validate", help="run validation cases")
    v.add_argument("case", nargs="?", help="case name")
    v.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    v.add_argument("--json", action="store_true", help="print one JSON object per case")
    v.add_argument("--list", action="store_true", help="list the cases")
    v.add_argument("--all", action="store_true", help="run every case")
    v.add_argument("--markdown", help="write the results table to this file (between the validation "
                   "markers if the file has them, e.g. README.md)")

    mc = sub.add_parser("montecarlo", help="kerf statistics over many random grain layouts of a scene")
    mc.add_argument("scene", help="built-in scene name or TOML path")
    mc.add_argument("--seeds", type=int, required=True, help="number of seeds N")
    mc.add_argument("--first", type=int, default=0, help="first seed (seeds FIRST .. FIRST + N - 1)")
    mc.add_argument("--batch", type=int, default=8, help="seeds per vmapped batch (default 8)")
    mc.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    mc.add_argument("--out", help="output HDF5 path (default: runs/<scene>_mc.h5)")
    mc.add_argument("--no-resume", action="store_true", help="start afresh even if --out holds finished seeds")
    mc.add_argument("--quiet", action="store_true", help="no progress bar")
    mc.add_argument("--distributed", action="store_true",
                    help="call jax.distributed.initialize() first (multi-host runs; its settings come from the "
                    "environment, e.g. a cluster scheduler)")

    k = sub.add_parser("kerf", help="(re)compute the kerf history of a run file (HDF5 + CSV)")
    k.add_argument("run", help="run HDF5 file")
    k.add_argument("--tol", type=float, help="how far below the initial surface a column counts as cut [m] "
                   "(default dx/2)")

    pl = sub.add_parser("plot", help="write PNG figures of a run file")
    pl.add_argument("run", help="run HDF5 file")
    pl.add_argument("--out", help="output folder (default: the run file's folder)")
    pl.add_argument("--color", default="material,damage,pressure,von_mises",
                    help="comma-separated snapshot colourings (default: all; missing fields are skipped)")
    pl.add_argument("--snapshot", type=int, default=-1, help="snapshot index (default -1: the last)")
    return p


def _cmd_run(args) -> int:
    from awj_jax.config import load_scene, resolved_toml
    from awj_jax.simulate import run_scene

    scene, text = load_scene(args.scene, args.overrides)
    if args.seed is not None:
        from awj_jax.batch import scene_for_seed

        scene = scene_for_seed(scene, args.seed)
        text = resolved_toml(scene)
    out = Path(args.out) if args.out else Path("runs") / f"{scene.name}.h5"
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.exists() and not args.overwrite:
        print(f"awj: {out} exists; pass --overwrite or --out", file=sys.stderr)
        return 2
    res = run_scene(scene, text, out, overrides=args.overrides, progress=not args.quiet, overwrite=args.overwrite)
    d = res.diagnostics
    print(f"{scene.name}: {res.particles} particles, {res.steps} steps to t = {float(res.state.time):.4g} s "
          f"in {res.wall_s:.1f} s ({res.particle_steps_per_s / 1e6:.3f} M particle-steps/s, "
          f"{res.reallocations} neighbour reallocations)")
    if len(d.get("p_max", [])):
        print(f"  max pressure {float(d['p_max'].max()) / 1e6:.2f} MPa; kinetic energy "
              f"{float(d['kinetic'][0]):.4g} -> {float(d['kinetic'][-1]):.4g} J/m")
    if res.failures:
        first = res.failures[0]
        print(f"  {res.n_failed} particles failed (Johnson-Cook damage D >= 1; they no longer interact), "
              f"the first at t = {first['time']:.4g} s (step {first['step']})")
    print(f"  wrote {out} and {out.with_suffix('.xdmf')}")
    cutting = bool(scene.grains) or any(b.role == "fluid" for b in scene.blocks)
    if scene.time.snapshots and cutting:
        _analyse(out, plots=not args.no_plots)
    elif scene.time.snapshots and not args.no_plots:
        _plot_files(out)
    return 0


def _analyse(path: Path, plots: bool, tol: float | None = None) -> bool:
    """Kerf history (+ figures) of a run file; False if its scene has no target."""
    from awj_jax.kerf_history import NoTargetError, analyse_run

    try:
        hist, csvs = analyse_run(path, tol=tol)
    except NoTargetError:
        if plots:
            _plot_files(path)
        return False
    t = hist.table
    print(f"  kerf at t = {t['time'][-1]:.4g} s: depth {t['depth'][-1] * 1e6:.1f} um, top width "
          f"{t['top_width'][-1] * 1e6:.1f} um, taper {t['taper_deg'][-1]:.1f} deg, removed area "
          f"{t['removed_area'][-1] * 1e12:.0f} um^2; eroded {t['mass_eroded'][-1]:.3g} kg/m, outflow "
          f"{t['mass_outflow'][-1]:.3g} kg/m")
    print(f"  wrote {', '.join(str(c) for c in csvs)}")
    if plots:
        _plot_files(path)
    return True


def _plot_files(path: Path) -> None:
    from awj_jax.plots import plot_run

    written = plot_run(path)
    if written:
        print(f"  wrote {len(written)} figures: {', '.join(p.name for p in written)}")


def _cmd_scenes(args) -> int:
    from awj_jax.config import Scene, builtin_scenes
    from awj_jax.schema import field_docs

    if args.fields:
        for path, tp, default, doc in field_docs(Scene):
            print(f"{path:40s} {tp:24s} {default:12s} {doc}")
        return 0
    for name, desc in builtin_scenes().items():
        print(f"{name:24s} {desc}")
    return 0


def _cmd_validate(args) -> int:
    from awj_jax.validation import list_cases, run_case, write_markdown

    if args.list:
        for name, desc in list_cases().items():
            print(f"{name:24s} {desc}")
        return 0
    names = list(list_cases()) if args.all else [args.case]
    if names == [None]:
        print("awj validate: give a CASE, --list or --all", file=sys.stderr)
        return 2
    results = []
    for name in names:
        r = run_case(name, args.overrides)
        results.append(r)
        if args.json:
            d = {k: getattr(r, k) for k in ("case", "metric", "measured", "reference", "tolerance",
                                             "rel_error", "passed", "particles", "steps", "wall_s")}
            d["units"] = r.units
            d["details"] = r.details
            print(json.dumps(d))
        else:
            print(r.summary())
    if args.markdown:
        cmd = "awj validate " + ("--all" if args.all else args.case) + "".join(f" --set {o}" for o in args.overrides)
        write_markdown(args.markdown, results, cmd)
    return 0 if all(r.passed for r in results) else 1


def _cmd_montecarlo(args) -> int:
    from awj_jax.config import load_scene
    from awj_jax.montecarlo import METRICS, plot_monte_carlo, read_monte_carlo
    from awj_jax.montecarlo import monte_carlo as run_mc

    if args.seeds < 1:
        print(f"awj montecarlo: --seeds {args.seeds} is out of range: must be >= 1", file=sys.stderr)
        return 2
    if args.batch < 1:
        print(f"awj montecarlo: --batch {args.batch} is out of range: must be >= 1", file=sys.stderr)
        return 2
    if args.first < 0:
        print(f"awj montecarlo: --first {args.first} is out of range: must be >= 0", file=sys.stderr)
        return 2
    if args.distributed:
        import jax

        jax.distributed.initialize()
    scene, _ = load_scene(args.scene, args.overrides)
    out = Path(args.out) if args.out else Path("runs") / f"{scene.name}_mc.h5"
    out.parent.mkdir(parents=True, exist_ok=True)
    seeds = range(args.first, args.first + args.seeds)
    try:
        res = run_mc(scene, seeds, out, batch_size=args.batch, resume=not args.no_resume, progress=not args.quiet)
    except ValueError as exc:
        print(f"awj montecarlo: {exc}", file=sys.stderr)
        return 2
    mc = read_monte_carlo(out)
    print(f"{scene.name}: {len(res.computed)} seeds run ({len(res.seeds) - len(res.computed)} already in {out}) in "
          f"{res.wall_s:.1f} s, {res.particle_steps_per_s / 1e6:.3f} M particle-steps/s summed over the batch")
    s, n = mc["summary"], int(mc["done"].sum())
    for m in METRICS:
        scale, unit = (1.0, "deg") if m == "taper_deg" else (1e12, "um^2") if m == "removed_area" else \
            (1.0, "kg/m") if m.startswith("mass") else (1e6, "um")
        print(f"  {m:14s} at t_end: mean {s['mean'][m][-1] * scale:.4g} {unit}, std {s['std'][m][-1] * scale:.3g}, "
              f"95 % CI [{s['ci95_low'][m][-1] * scale:.4g}, {s['ci95_high'][m][-1] * scale:.4g}] ({n} seeds)")
    written = plot_monte_carlo(out)
    print(f"  wrote {out}" + "".join(f", {p.name}" for p in written))
    return 0


def _cmd_kerf(args) -> int:
    path = Path(args.run)
    if not path.is_file():
        print(f"awj kerf: no such run file: {path}", file=sys.stderr)
        return 2
    try:
        found = _analyse(path, plots=False, tol=args.tol)
    except ValueError as exc:
        print(f"awj kerf: {exc}", file=sys.stderr)
        return 2
    if not found:
        print(f"awj kerf: {path}: the scene has no target (no block with role = 'solid')", file=sys.stderr)
        return 2
    return 0


def _cmd_plot(args) -> int:
    from awj_jax.plots import COLORS, plot_run

    path = Path(args.run)
    if not path.is_file():
        print(f"awj plot: no such run file: {path}", file=sys.stderr)
        return 2
    colors = tuple(c.strip() for c in args.color.split(",") if c.strip())
    unknown = [c for c in colors if c not in COLORS]
    if unknown:
        print(f"awj plot: unknown --color {', '.join(unknown)}; allowed: {', '.join(COLORS)}", file=sys.stderr)
        return 2
    try:
        written = plot_run(path, args.out, colors=colors, snapshot=args.snapshot)
    except (OSError, KeyError, IndexError, ValueError) as exc:  # not a run file, bad --snapshot
        print(f"awj plot: {path}: {exc}", file=sys.stderr)
        return 2
    for p in written:
        print(p)
    return 0


def main(argv=None) -> int:
    from awj_jax.schema import ConfigError

    args = _parser().parse_args(argv)
    try:
        cmds = {"run": _cmd_run, "scenes": _cmd_scenes, "validate": _cmd_validate, "plot": _cmd_plot,
                "kerf": _cmd_kerf, "montecarlo": _cmd_montecarlo}
        return cmds[args.command](args)
    except ConfigError as exc:
        print(f"awj: configuration error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
