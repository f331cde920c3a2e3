"""The bodies of ``awj validate``, ``awj montecarlo``, ``awj kerf`` and ``awj plot`` (:mod:`awj_jax.cli` parses
the arguments and maps errors to exit codes), and the kerf analysis and figures ``awj run`` ends with.

Each command checks everything a user gave it before the work starts (case names, ``--markdown``, seeds,
output files; no JAX for the checks) and asks :mod:`awj_jax.output_policy` whether it may write each output:

* ``awj kerf RUN.h5`` recomputes the kerf history of a run: it replaces the ``/kerf`` group of the run file
  (that is what the command is for) and writes ``<stem>_kerf.csv`` and ``<stem>_profiles.csv``; when those
  CSVs exist (``awj run`` wrote them) it needs ``--overwrite``. The run file is read and the whole history
  computed before anything is written.
* ``awj plot RUN.h5`` writes ``<stem>_*.png``; an existing figure (``awj run`` wrote them) needs
  ``--overwrite``.
* ``awj montecarlo --no-resume`` replaces only a Monte Carlo file; its figures ``<stem>_mean_profile.png`` and
  ``<stem>_depth.png`` are replaced with a file resumed or replaced, and refused beside a new one unless
  ``--no-resume``; ``--seeds`` is at most :data:`MAX_SEEDS`
  (the file's table of every seed is held in memory), and a table larger than the available memory is refused.
  Its ``--target-ci REL --metric NAME`` flags are checked by :func:`awj_jax.ensemble_ci.parse_target` (REL in
  (0, 1), a known metric, ``--min-seeds`` in [2, --seeds], ``--at-time`` in (0, t_end]).
* ``awj validate --markdown FILE`` replaces only the part of FILE between its validation markers (a file
  without both is refused; a file that does not exist is created), checked before any case runs.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from awj_jax.ensemble_ci import parse_target, summary_line
from awj_jax.ensemble_ci import unit as metric_unit
from awj_jax.output_policy import (
    KINDS,
    GuardError,
    check_folder,
    check_same_kind,
    check_target,
    claim,
    file_kind,
    kerf_outputs,
    monte_carlo_outputs,
)

MAX_SEEDS = 1_000_000  # seeds per `awj montecarlo` command: every seed's table row is held in memory
METRIC_COUNT = 9  # len(awj_jax.montecarlo.METRICS), known here without importing it (it loads JAX)


def cmd_validate(args) -> int:
    from awj_jax.validation import case_names, check_case_name, check_markdown

    if args.list:
        from awj_jax.validation import list_cases

        for name, desc in list_cases().items():
            print(f"{name:24s} {desc}")
        return 0
    if args.table is not None:
        if args.case is not None or args.all or args.overrides or args.json:
            raise GuardError("--table runs no case: give it with --markdown alone")
        if not args.markdown:
            raise GuardError("--table needs --markdown FILE, the file whose table it writes")
        from awj_jax.validation import read_records, write_markdown

        check_markdown(args.markdown)
        results = read_records(args.table)
        write_markdown(args.markdown, results, f"awj validate --table {args.table}")
        print(f"wrote the table of {len(results)} cases from {args.table} to {args.markdown}")
        return 0
    if args.all and args.case is not None:
        raise GuardError(f"give a CASE or --all, not both (got {args.case!r} and --all)")
    names = case_names() if args.all else [args.case]
    if names == [None]:
        raise GuardError("give a CASE, --list or --all")
    for name in names:  # before any case module (and JAX) is loaded
        check_case_name(name)
    if args.markdown:
        check_markdown(args.markdown)  # before hours of cases
    from awj_jax import precision
    from awj_jax.validation import RECORD_FIELDS, run_case, write_markdown

    precision.switch_on(precision.requested(args.overrides))  # --set asks float64 of every case

    results = []
    for name in names:
        r = run_case(name, args.overrides)
        results.append(r)
        if args.json:  # one record, as --table reads it back
            print(json.dumps({k: getattr(r, k) for k in RECORD_FIELDS}))
        else:
            print(r.summary())
    if args.markdown:
        cmd = "awj validate " + ("--all" if args.all else args.case) + "".join(f" --set {o}" for o in args.overrides)
        write_markdown(args.markdown, results, cmd)
    return 0 if all(r.passed for r in results) else 1


def monte_carlo_table_bytes(scene, seeds: int) -> float:
    """Memory [B] of a Monte Carlo file's table of ``seeds`` seeds (:mod:`awj_jax.montecarlo`): per seed, the
    metrics and the profile (one column per dx of the widest solid block) at every sample time, float64."""
    times = (scene.time.snapshots or 10) + 1
    dx = scene.discretisation.dx
    widths = [b.bounds[1][0] - b.bounds[0][0] for b in scene.blocks if b.role == "solid"]
    columns = max([math.ceil(w / dx) + 1 for w in widths], default=0)
    return float(seeds) * times * (METRIC_COUNT + columns) * 8.0 + seeds * 64.0


def _check_seeds(args, scene) -> None:
    """Every seed of ``--first .. --first + --seeds - 1`` in range for every random group, and the table's cost."""
    from awj_jax.config import scene_for_seed
    from awj_jax.guards import available_memory

    if args.seeds > MAX_SEEDS:
        raise GuardError(f"--seeds {args.seeds} is out of range: must be <= {MAX_SEEDS:,} per command (the Monte "
                         "Carlo table of every seed is held in memory); run more seeds in parts into the same "
                         "--out with --first (finished seeds are kept)")
    top = 2 ** 32 - 1 - len(scene.grains)  # group i of member s draws from s + i (config.scene_for_seed)
    last = args.first + args.seeds - 1
    if last > top:
        raise GuardError(f"--first {args.first} --seeds {args.seeds}: the last seed {last} is out of range: every "
                         f"seed must be in [0, {top}] (32-bit PRNG seeds, group i draws from seed + i)")
    for seed in (args.first, last):
        scene_for_seed(scene, seed)  # the scene has a random layout
    need, have = monte_carlo_table_bytes(scene, args.seeds), available_memory()
    if need > have:
        raise GuardError(f"--seeds {args.seeds}: the Monte Carlo table needs about {need / 2 ** 30:.3g} GiB but "
                         f"{have / 2 ** 30:.3g} GiB is available; run fewer seeds per command into the same --out "
                         "with --first")


def cmd_montecarlo(args) -> int:
    from awj_jax.config import load_scene
    from awj_jax.guards import check_scene

    for flag, value, low in (("--seeds", args.seeds, 1), ("--batch", args.batch, 1), ("--first", args.first, 0)):
        if value < low:
            raise GuardError(f"{flag} {value} is out of range: must be >= {low}")
    if args.distributed:
        raise GuardError("--distributed (jax.distributed over several hosts) was removed: it had no multi-process "
                         "test; spread the seeds over hosts with --scheduler tcp://HOST:PORT (docs/montecarlo.md)")
    spec = None
    if args.scheduler is not None:
        from awj_jax.montecarlo_dask import check_installed, parse_scheduler

        spec = parse_scheduler(args.scheduler)
        check_installed()
    scene, _ = load_scene(args.scene, args.overrides)
    target = parse_target(args.target_ci, args.metric, args.at_time, args.min_seeds, args.seeds, scene.time.t_end)
    _check_seeds(args, scene)
    out = Path(args.out) if args.out else Path("runs") / f"{scene.name}_mc.h5"
    if out.suffix != ".h5":
        raise GuardError(f"--out {out}: a Monte Carlo file must end in .h5")
    check_target(out)
    check_folder(out)
    if args.no_resume:
        check_same_kind(out, "montecarlo", "--no-resume")
    elif out.exists() and file_kind(out) != "montecarlo":
        raise GuardError(f"--out {out} exists and is {_kind_text(out)}, not {KINDS['montecarlo']} to resume; "
                         "choose another --out or move the file away")
    # its figures go with the file: replaced when it is resumed or replaced, else existing ones are refused
    claim(monte_carlo_outputs(out), overwrite=args.no_resume or out.exists(), what="the Monte Carlo figures",
          instead="--no-resume")
    check_scene(scene, force=args.force, yes=args.yes, batch=min(args.batch, args.seeds))
    seeds = range(args.first, args.first + args.seeds)
    say = print if args.quiet else _bar_write  # the target's line after each batch
    if spec is not None:
        from awj_jax.montecarlo_dask import check_workers, monte_carlo_dask, open_client

        with open_client(spec) as client:  # (a tcp:// scheduler that does not answer: before JAX loads)
            check_workers(client)
            from awj_jax import compile_cache, precision

            cache = compile_cache.enable()  # the workers use it too
            precision.switch_on(scene.discretisation.precision)  # the workers scope theirs (run_task)
            res = monte_carlo_dask(scene, seeds, out, client, batch_size=args.batch, resume=not args.no_resume,
                                   progress=not args.quiet, compile_cache=cache is not None, target=target,
                                   report=say)
    else:
        # JAX loads from here on, the cache first (compile_cache)
        from awj_jax import compile_cache

        compile_cache.enable()
        from awj_jax import precision
        from awj_jax.montecarlo import monte_carlo as run_mc

        precision.switch_on(scene.discretisation.precision)  # once, for the process: the program's choice
        res = run_mc(scene, seeds, out, batch_size=args.batch, resume=not args.no_resume, progress=not args.quiet,
                     target=target, report=say)
    from awj_jax.montecarlo import METRICS, plot_monte_carlo, read_monte_carlo

    mc = read_monte_carlo(out)
    s, n = mc["summary"], int(mc["done"].sum())
    print(f"{scene.name}: {len(res.computed)} seeds run ({n - len(res.computed)} already in {out}) in "
          f"{res.wall_s:.1f} s, {res.particle_steps_per_s / 1e6:.3f} M particle-steps/s summed over the batch")
    for m in METRICS:
        scale, unit = metric_unit(m)
        print(f"  {m:14s} at t_end: mean {s['mean'][m][-1] * scale:.4g} {unit}, std {s['std'][m][-1] * scale:.3g}, "
              f"95 % CI [{s['ci95_low'][m][-1] * scale:.4g}, {s['ci95_high'][m][-1] * scale:.4g}] ({n} seeds)")
    from awj_jax.scene_checks import inflow_grains

    if inflow_grains(scene) and n:
        from awj_jax.erosion import monte_carlo_rates

        r = monte_carlo_rates(out)
        for key, unit in (("depth_rate", "m/s (um/us)"), ("removal_rate", "kg/(m s)"),
                          ("erosion_ratio", "removed / delivered grain mass")):
            q = {k: v[0] for k, v in r[f"{key}_summary"].items()}
            print(f"  {key:14s} after t = {r['t0']:.3g} s: mean {q['mean']:.4g} {unit}, std {q['std']:.3g}, "
                  f"95 % CI [{q['ci95_low']:.4g}, {q['ci95_high']:.4g}] ({n} seeds)")
    written = plot_monte_carlo(out)
    print(f"  wrote {out}" + "".join(f", {p.name}" for p in written))
    if target is not None:
        print(summary_line(mc["target_ci"], args.seeds))
    return 0


def _bar_write(text: str) -> None:
    """Print a line above the progress bar (tqdm.write), the bar redrawn below it."""
    from tqdm.auto import tqdm

    tqdm.write(text, file=sys.stdout)


def _kind_text(path) -> str:
    found = file_kind(path)
    return KINDS.get(found, {"unreadable": "an unreadable or truncated HDF5 file",
                             "text": "not an HDF5 file"}.get(found, found))


def check_run_file(path: Path) -> None:
    """One-line error unless ``path`` is a run file of ``awj run``, saying what it is otherwise."""
    if not path.is_file():
        raise GuardError(f"no such run file: {path}")
    if file_kind(path) != "run":
        raise GuardError(f"{path} is not {KINDS['run']}: it is {_kind_text(path)}")


def analyse(path: Path, plots: bool, tol: float | None = None, stem=None, in_place: bool = False) -> list[Path]:
    """Kerf history (+ figures) of a run file; returns the CSVs written ([] if its scene has no target). The
    history and its summary are computed from the file first; the run file and the CSVs are written after."""
    from awj_jax.kerf_history import NoTargetError, kerf_history, write_analysis

    try:
        hist = kerf_history(path, tol=tol)
    except NoTargetError:
        if plots:
            plot_files(path)
        return []
    t = hist.table
    lines = [f"  kerf at t = {t['time'][-1]:.4g} s: depth {t['depth'][-1] * 1e6:.1f} um, top width "
             f"{t['top_width'][-1] * 1e6:.1f} um, taper {t['taper_deg'][-1]:.1f} deg, removed area "
             f"{t['removed_area'][-1] * 1e12:.0f} um^2; eroded {t['mass_eroded'][-1]:.3g} kg/m, outflow "
             f"{t['mass_outflow'][-1]:.3g} kg/m", *_fed_rates(path, t)]
    csvs = write_analysis(path, hist, stem=stem, in_place=in_place)
    print("\n".join(lines))
    print(f"  wrote {', '.join(str(c) for c in csvs)}")
    if plots:
        plot_files(path)
    return csvs


def _fed_rates(path: Path, table) -> list[str]:
    """For a scene fed through an inlet with grains: the depth and removal rates of the run (awj_jax/erosion.py)."""
    import h5py

    from awj_jax.config import parse_scene
    from awj_jax.scene_checks import inflow_grains
    from awj_jax.schema import ConfigError

    with h5py.File(path, "r") as f:  # the resolved scene, else the scene as written (kerf_history.stored_scene)
        text = str(f["meta"].attrs.get("resolved_toml", "") or f["scene"].attrs.get("toml", ""))
    try:
        scene = parse_scene(text)
    except ConfigError as exc:
        raise GuardError(f"{path}: the scene stored in the run file (meta resolved_toml) does not parse: {exc}; "
                         "the file was left as it is") from None
    if not inflow_grains(scene) or len(table["time"]) < 3:
        return []
    from awj_jax.erosion import run_rates

    r = run_rates(scene, table)
    return [f"  fed cut: depth rate {r['depth_rate']:.4g} m/s ({r['depth_rate']:.3g} um/us), removal rate "
            f"{r['removal_rate']:.4g} kg/(m s) after the first arrival (t = {r['t0']:.3g} s); {r['grains_arrived']} "
            f"grains arrived, removed / delivered grain mass {r['erosion_ratio']:.3g}"]


def plot_files(path: Path) -> list[Path]:
    from awj_jax.plots import plot_run

    written = plot_run(path)
    if written:
        print(f"  wrote {len(written)} figures: {', '.join(p.name for p in written)}")
    return written


def cmd_kerf(args) -> int:
    path = Path(args.run)
    check_run_file(path)
    if args.tol is not None and not (math.isfinite(args.tol) and args.tol >= 0.0):
        raise GuardError(f"--tol {args.tol} is out of range: must be a finite depth >= 0 m (default dx/2)")
    claim(kerf_outputs(path.with_suffix("")), overwrite=args.overwrite, what="the kerf CSVs")
    try:
        found = analyse(path, plots=False, tol=args.tol)
    except (ValueError, KeyError) as exc:
        if isinstance(exc, GuardError):
            raise
        what = f"has no {exc.args[0]!r}" if isinstance(exc, KeyError) else str(exc).removeprefix(f"{path}: ")
        raise GuardError(f"{path}: {what}; the file was left as it is") from None
    if not found:
        raise GuardError(f"{path}: the scene has no target (no block with role = 'solid')")
    return 0


def cmd_plot(args) -> int:
    path = Path(args.run)
    check_run_file(path)  # before matplotlib loads
    from awj_jax.plots import COLORS, plot_run

    colors = tuple(c.strip() for c in args.color.split(",") if c.strip())
    unknown = [c for c in colors if c not in COLORS]
    if unknown:
        raise GuardError(f"unknown --color {', '.join(unknown)}; allowed: {', '.join(COLORS)}")
    try:
        written = plot_run(path, args.out, colors=colors, snapshot=args.snapshot, overwrite=args.overwrite)
    except (KeyError, IndexError, ValueError) as exc:  # an incomplete run file, bad --snapshot
        if isinstance(exc, GuardError):
            raise
        what = f"has no {exc.args[0]!r}" if isinstance(exc, KeyError) else str(exc).removeprefix(f"{path}: ")
        raise GuardError(f"{path}: {what}") from None
    for p in written:
        print(p)
    return 0
