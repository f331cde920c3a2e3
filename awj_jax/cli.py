"""The ``awj`` command.

    awj run [SCENE] [--set KEY=VALUE ...] [--out RUN.h5]   run a scene (default: cutting)
    awj scenes [--fields]                                  list built-in scenes / scene keys
    awj validate CASE [--set ...] [--json]                 run one validation case
    awj validate --list | --all [--markdown FILE]          list / run all cases
    awj validate --table JSONL --markdown FILE             the table of stored results
    awj plot RUN.h5 [--out DIR] [--color C,..] [--snapshot I] [--overwrite]  PNG figures of a run
    awj kerf RUN.h5 [--tol M] [--overwrite]                (re)compute the kerf history of a run
    awj montecarlo SCENE --seeds N [--first K] [--batch B] [--set ...] [--out MC.h5] [--scheduler local:K]
                   [--target-ci REL --metric NAME [--at-time T] [--min-seeds M]]
                                                           kerf statistics over N random layouts (or fewer:
                                                           until the 95 % interval of NAME's mean is +-REL)
    awj fit FIT.toml [--set ...] [--out STEM] [--overwrite] [--scheduler local:K]   fit parameters to measured data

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
    r.add_argument("scene", nargs="?", help=f"built-in scene name or TOML path (default: {DEFAULT_SCENE})")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene field, e.g. --set time.t_end=1e-6")
    r.add_argument("--out", help="output HDF5 path (default: runs/<scene>.h5)")
    r.add_argument("--overwrite", action="store_true", help="replace existing output files (the old ones are kept "
                   "until the new run is complete)")
    r.add_argument("--resume", metavar="RUN.h5", help="go on from the last checkpoint of a run of RUN.h5 that "
                   "stopped early (killed, interrupted); the scene comes from the run file")
    r.add_argument("--force", action="store_true", help="run a fixed time.dt above the stability limit")
    r.add_argument("--yes", action="store_true", help="run even if the run is estimated to be very long")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    r.add_argument("--seed", type=int, help="draw every random grain layout from this seed (group i from "
                   "seed + i): member SEED of `awj montecarlo`")
    r.add_argument("--strict", action="store_true",
                   help="a block that is not a whole number of dx along an axis is an error")

    s = sub.add_parser("scenes", help="list built-in scenes")
    s.add_argument("--fields", action="store_true", help="list every scene key with its range")

    v = sub.add_parser("validate", help="run validation cases")
    v.add_argument("case", nargs="?", help="case name")
    v.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    v.add_argument("--json", action="store_true", help="print one JSON object per case")
    v.add_argument("--list", action="store_true", help="list the cases")
    v.add_argument("--all", action="store_true", help="run every case")
    v.add_argument("--table", metavar="JSONL", help="run nothing: write --markdown's table from these records of "
                   "awj validate --json (each case's last record; append a rerun to update it)")
    v.add_argument("--markdown", help="write the results table between the validation markers of this file "
                   "(e.g. README.md; a file without both is refused, a new file is created)")

    mc = sub.add_parser("montecarlo", help="kerf statistics over many random grain layouts of a scene")
    mc.add_argument("scene", help="built-in scene name or TOML path")
    mc.add_argument("--seeds", type=int, required=True, help="number of seeds N")
    mc.add_argument("--first", type=int, default=0, help="first seed (seeds FIRST .. FIRST + N - 1)")
    mc.add_argument("--batch", type=int, default=8, help="seeds per vmapped batch (default 8)")
    mc.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    mc.add_argument("--out", help="output HDF5 path (default: runs/<scene>_mc.h5)")
    mc.add_argument("--no-resume", action="store_true", help="start afresh even if --out holds finished seeds")
    mc.add_argument("--quiet", action="store_true", help="no progress bar")
    mc.add_argument("--force", action="store_true", help="run a fixed time.dt above the stability limit")
    mc.add_argument("--yes", action="store_true", help="run even if the run is estimated to be very long")
    mc.add_argument("--scheduler", metavar="SPEC", help="run each batch as a task of a dask.distributed cluster: "
                    "local:K (K worker processes on this machine) or tcp://HOST:PORT (a running scheduler); needs "
                    "pip install 'awj_jax[distributed]'")
    mc.add_argument("--target-ci", type=float, metavar="REL", help="stop adding batches once the 95 %% "
                    "confidence interval of the mean of --metric is within +-REL of the mean (REL in (0, 1)), or at "
                    "--seeds seeds; decided after each batch (docs/montecarlo.md)")
    mc.add_argument("--metric", metavar="NAME", help="the metric of --target-ci: depth, top_width, bottom_width, "
                    "taper_deg, removed_area, wall_roughness, mass_detached, mass_eroded, mass_outflow")
    mc.add_argument("--at-time", type=float, metavar="T", help="the time of --target-ci [s] (the nearest sample "
                    "time; default: the last)")
    mc.add_argument("--min-seeds", type=int, metavar="M", help="valid seeds before --target-ci decides (default "
                    "4, at most --seeds)")
    mc.add_argument("--distributed", action="store_true", help=argparse.SUPPRESS)  # removed: a one-line error

    k = sub.add_parser("kerf", help="(re)compute the kerf history of a run file (HDF5 + CSV)")
    k.add_argument("run", help="run HDF5 file")
    k.add_argument("--tol", type=float, help="how far below the initial surface a column counts as cut [m] "
                   "(default dx/2)")
    k.add_argument("--overwrite", action="store_true", help="replace the kerf CSVs <run>_kerf.csv and "
                   "<run>_profiles.csv if they exist (awj run wrote them); the run file's /kerf is always replaced")

    ft = sub.add_parser("fit", help="fit scene parameters (e.g. Johnson-Cook constants) to measured data")
    ft.add_argument("fit", help="FIT.toml path or built-in fit name (awj fit --list)", nargs="?")
    ft.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a fit field, e.g. --set iterations=5 or --set 'set=[\"discretisation.dx=1e-4\"]'")
    ft.add_argument("--out", help="output stem (default fits/<name>): <stem>.h5, .json, _loss.png, _data.png")
    ft.add_argument("--overwrite", action="store_true", help="replace the output files of an earlier fit (the old "
                    "ones are kept until the new ones are complete)")
    ft.add_argument("--no-plots", action="store_true", help="do not write the figures")
    ft.add_argument("--quiet", action="store_true", help="no progress bar")
    ft.add_argument("--list", action="store_true", help="list the built-in fits")
    ft.add_argument("--scheduler", metavar="SPEC", help="run each member of an ensemble fit (FIT.toml seeds) as a "
                    "task of a dask.distributed cluster: local:K or tcp://HOST:PORT, as awj montecarlo; needs "
                    "pip install 'awj_jax[distributed]'")

    pl = sub.add_parser("plot", help="write PNG figures of a run file")
    pl.add_argument("run", help="run HDF5 file")
    pl.add_argument("--out", help="output folder (default: the run file's folder)")
    pl.add_argument("--color", default="material,damage,pressure,von_mises",
                    help="comma-separated snapshot colourings (default: all; missing fields are skipped)")
    pl.add_argument("--snapshot", type=int, default=-1, help="snapshot index (default -1: the last)")
    pl.add_argument("--overwrite", action="store_true", help="replace figures that exist (awj run wrote them)")
    return p


def _resume_scene(args):
    """(scene, text, out) of ``awj run --resume RUN.h5``: the resolved scene stored in the partial file."""
    import h5py

    from awj_jax.config import parse_scene
    from awj_jax.guards import GuardError, work_files

    out = Path(args.resume)
    if args.scene is not None or args.overrides or args.seed is not None:
        raise GuardError("--resume takes the scene from the run file: drop SCENE, --set and --seed")
    if out.suffix != ".h5":
        raise GuardError(f"--resume {out}: a run file must end in .h5")
    partial, ckpt = work_files(out)
    if not partial.exists() or not ckpt.exists():
        done = " (it is complete)" if out.exists() and not partial.exists() else ""
        raise GuardError(f"--resume {out}: nothing to resume{done}: no {partial.name} with its checkpoint "
                         f"{ckpt.name} (a run writes a checkpoint at each snapshot)")
    try:
        with h5py.File(partial, "r") as f:
            text = str(f["meta"].attrs["resolved_toml"])
    except (OSError, KeyError) as exc:
        raise GuardError(f"--resume {out}: {partial} is not a readable run file ({exc}); it cannot go on: start "
                         f"afresh with `awj run SCENE --out {out} --overwrite`") from None
    scene = parse_scene(text)
    args.again = _start_afresh(scene, text, out)
    try:  # a truncated checkpoint is found here, before JAX loads
        with h5py.File(ckpt, "r") as f:
            ok = "format" in f.attrs
    except OSError as exc:
        raise GuardError(f"--resume {out}: the checkpoint {ckpt} is not readable (truncated or not HDF5: "
                         f"{str(exc).split(' (', 1)[0]}); start afresh with {args.again}") from None
    if not ok:
        raise GuardError(f"--resume {out}: {ckpt} is not a checkpoint of `awj run` (no format attribute); start "
                         f"afresh with {args.again}")
    return scene, text, out


def _start_afresh(scene, text: str, out: Path) -> str:
    """The command that starts the run of ``out`` (resolved scene ``text``) again, for a message: exact when the
    run was a built-in scene as it is, else with SCENE [--set ...] to fill in."""
    from awj_jax.config import builtin_scenes, load_scene, resolved_toml

    exact = scene.name in builtin_scenes() and resolved_toml(load_scene(scene.name)[0]) == resolved_toml(scene)
    return f"`awj run {scene.name if exact else 'SCENE [--set ...]'} --out {out} --overwrite`"


def _cmd_run(args) -> int:
    from awj_jax.config import load_scene, resolved_toml, scene_for_seed
    from awj_jax.guards import check_output, check_scene, run_outputs

    if args.resume:
        scene, text, out = _resume_scene(args)
        existing = []
    else:
        scene, text = load_scene(args.scene or DEFAULT_SCENE, args.overrides)
        if args.seed is not None:
            scene = scene_for_seed(scene, args.seed)
            text = resolved_toml(scene)
        out = Path(args.out) if args.out else Path("runs") / f"{scene.name}.h5"
        existing = check_output(out, overwrite=args.overwrite)
    args.resume_command = f"`awj run --resume {out}`"
    check_scene(scene, force=args.force, yes=args.yes)
    if args.strict:
        from awj_jax.lattice import check_lattice

        check_lattice(scene, strict=True)
    # JAX loads from here on: the scene and the output path are valid. The cache first: importing jax-md
    # compiles programs too (compile_cache)
    from awj_jax import compile_cache

    compile_cache.enable()
    from awj_jax import precision

    precision.switch_on(scene.discretisation.precision)  # once, for the process: the program's choice
    from awj_jax.cli_commands import analyse as analyse_kerf
    from awj_jax.cli_commands import plot_files
    from awj_jax.simulate import run_scene

    cutting = bool(scene.grains) or any(b.role == "fluid" for b in scene.blocks)
    analyse = scene.time.snapshots and cutting
    found = {}

    def kerf(partial):
        found["kerf"] = analyse_kerf(partial, plots=False, stem=out.with_suffix(""), in_place=True)

    res = run_scene(scene, text, out, overrides=args.overrides, progress=not args.quiet,
                    overwrite=args.overwrite, resume=bool(args.resume), before_commit=kerf if analyse else None)
    from awj_jax.io import read_run

    d = read_run(out).diagnostics  # the whole run's, also after a resume
    total = int(res.state.step)  # the run's steps, the ones before a resume included
    resumed = f"; {res.steps} of them after the resume" if args.resume else ""
    print(f"{scene.name}: {res.particles} particles, {total} steps to t = {float(res.state.time):.4g} s{resumed} "
          f"in {res.wall_s:.1f} s ({res.particle_steps_per_s / 1e6:.3f} M particle-steps/s, "
          f"{res.reallocations} neighbour reallocations)")
    if len(d.get("p_max", [])):
        print(f"  max pressure {float(d['p_max'].max()) / 1e6:.2f} MPa; kinetic energy "
              f"{float(d['kinetic'][0]):.4g} -> {float(d['kinetic'][-1]):.4g} J/m")
    if res.failures:
        first = res.failures[0]
        print(f"  {res.n_failed} particles failed (Johnson-Cook damage D >= 1; they carry compression only), "
              f"the first at t = {first['time']:.4g} s (step {first['step']})")
    blocked = d.get("inflow_blocked_grains", [])
    if len(blocked) and int(blocked[-1]) > 0:
        print(f"  warning: {int(blocked[-1])} grains of the stream were dropped at the inlet (a grain slowed near it "
              "was in the way); give the jet a longer free path above the target (domain.upper)", file=sys.stderr)
    print(f"  wrote {out} and {out.with_suffix('.xdmf')}")
    written = {out, out.with_suffix(".xdmf")}
    if found.get("kerf"):
        written |= set(found["kerf"])
    if scene.time.snapshots and not args.no_plots:
        written |= set(plot_files(out))
    stale = [p for p in existing if p not in written and p in run_outputs(out)]
    for p in stale:  # companions of the replaced run that this run did not write again
        p.unlink(missing_ok=True)
    return 0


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


def _cmd_fit(args) -> int:
    from awj_jax.fitting.command import cmd_fit

    return cmd_fit(args)


EXIT_BAD_INPUT, EXIT_BLOW_UP, EXIT_INTERRUPT, EXIT_TERMINATED = 2, 3, 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an interrupt so that the run's files are flushed and closed."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _deprecations_on_stderr(prog: str) -> None:
    """Within a ``warnings.catch_warnings()``: each AwjDeprecationWarning (an old scene key, in a file or
    ``--set``) shown once per command, as one line on stderr; Python's default filters would hide it. Other
    warnings are shown as before."""
    import warnings

    from awj_jax.errors import AwjDeprecationWarning

    warnings.simplefilter("always", AwjDeprecationWarning)  # the command's own once, below, not the process's
    shown, seen = warnings.showwarning, set()

    def show(message, category, filename, lineno, file=None, line=None):
        if not issubclass(category, AwjDeprecationWarning):
            return shown(message, category, filename, lineno, file, line)
        if str(message) not in seen:
            seen.add(str(message))
            print(f"{prog}: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


def main(argv=None) -> int:
    """The ``awj`` command. Exit codes: 0 done, 1 a validation case failed, 2 bad input (one line naming the
    field or file, or a checkpoint that does not fit), 3 a numerical blow-up or guard (with its report),
    130 interrupted (Ctrl-C; 143 for SIGTERM) after the partial run file was flushed and closed
    (``awj run --resume`` goes on)."""
    import signal

    from awj_jax.errors import CheckpointError, SimulationError
    from awj_jax.schema import ConfigError

    args = _parser().parse_args(argv)
    prog = f"awj {args.command}"
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread
        pass
    try:
        import warnings

        from awj_jax import cli_commands as c

        cmds = {"run": _cmd_run, "scenes": _cmd_scenes, "validate": c.cmd_validate, "plot": c.cmd_plot,
                "kerf": c.cmd_kerf, "montecarlo": c.cmd_montecarlo, "fit": _cmd_fit}
        with warnings.catch_warnings():  # the filters and showwarning as they were once the command is done
            _deprecations_on_stderr(prog)
            return cmds[args.command](args)
    except ConfigError as exc:
        print(f"{prog}: {exc}" if type(exc).__name__ == "GuardError" else f"{prog}: configuration error: {exc}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    except CheckpointError as exc:
        again = {"run": f"start it again with {getattr(args, 'again', '--overwrite (without --resume)')}",
                 "montecarlo": "start afresh with --no-resume"}.get(args.command, "start afresh")
        print(f"{prog}: cannot resume: {exc}; {again}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SimulationError as exc:
        print(f"{prog}: the run stopped: {exc}", file=sys.stderr)
        if exc.report:
            print(f"{prog}: report: {json.dumps(exc.report, default=str)}", file=sys.stderr)
        return EXIT_BLOW_UP
    except KeyboardInterrupt as exc:
        term = isinstance(exc, Terminated)
        kept = ("what was computed is flushed and closed" if args.command in ("run", "montecarlo", "fit") else
                "no output was left half-written (each is renamed into place when complete)")
        print(f"{prog}: {'terminated' if term else 'interrupted'}; {kept}"
              + (f"; go on with {getattr(args, 'resume_command', '`awj run --resume RUN.h5`')}"
                 if args.command == "run" else "")
              + (f" ({exc})" if str(exc) else ""), file=sys.stderr)
        return EXIT_TERMINATED if term else EXIT_INTERRUPT
    except UnicodeDecodeError as exc:
        print(f"{prog}: a file is not UTF-8 text ({exc.reason} at byte {exc.start}); scene files are UTF-8 TOML",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"{prog}: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
