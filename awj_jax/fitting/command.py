"""``awj fit``: the command (awj_jax/cli.py parses its arguments).

Before JAX loads, in this order: the fit file (:func:`~awj_jax.fitting.spec.load_fit`), its scene, paths,
ranges and data (:func:`~awj_jax.fitting.precheck.check_fit`), and every output file
(:func:`~awj_jax.output_policy.claim`): <stem>.h5, .json, _loss.png, _data.png and _history.partial.json;
an existing one is refused unless --overwrite (and a <stem>.h5 or .json that is not a fit's result is never
replaced); with ``--scheduler``, that dask's distributed is installed and the fit has ``seeds``
(awj_jax.fitting.cluster). Then the fit runs; the figures of a replaced fit that this one does not write again
(``--no-plots``, an interrupted fit) are removed once its results are written.
"""

from __future__ import annotations

import sys
from pathlib import Path

from awj_jax.output_policy import GuardError, check_same_kind, claim


def list_fits() -> None:
    """Print the built-in fits with their descriptions."""
    import tomllib
    from importlib import resources

    for e in sorted(resources.files("awj_jax.fits").iterdir(), key=lambda e: e.name):
        if e.name.endswith(".toml"):
            print(f"{e.name[:-5]:28s} {tomllib.loads(e.read_text()).get('description', '')}")


def claim_outputs(stem, overwrite: bool) -> list[Path]:
    """Check every file a fit of ``stem`` writes (output_policy.claim); with ``overwrite``, its HDF5 and JSON
    files must be a fit's. Returns those that exist now."""
    from awj_jax.fitting.report import outputs

    names = outputs(stem)
    existing = claim(list(names.values()), overwrite=overwrite, what="--out")
    check_same_kind(names["hdf5"], "fit", "--overwrite")
    check_same_kind(names["json"], "fit-json", "--overwrite")
    return existing


def cmd_fit(args) -> int:
    if args.list or args.fit is None:
        list_fits()
        return 0 if args.list else 2
    from awj_jax.fitting.precheck import check_fit
    from awj_jax.fitting.spec import NO_SEEDS, load_fit

    scheduler = None
    if getattr(args, "scheduler", None) is not None:
        from awj_jax.montecarlo_dask import check_installed, parse_scheduler

        scheduler = parse_scheduler(args.scheduler)
        check_installed()
    spec, base = load_fit(args.fit, args.overrides)  # a bad fit file is an error before JAX loads
    if scheduler is not None and not spec.seeds:
        raise GuardError(NO_SEEDS)
    checked = check_fit(spec, base)
    stem = Path(args.out) if args.out else Path("fits") / spec.name
    existing = claim_outputs(stem, args.overwrite)
    if scheduler is not None:
        from awj_jax.montecarlo_dask import check_workers, open_client

        with open_client(scheduler) as client:  # (a tcp:// scheduler that does not answer: before JAX loads)
            check_workers(client)
            return _fit(args, spec, base, checked, stem, existing, client)
    return _fit(args, spec, base, checked, stem, existing, None)


def _fit(args, spec, base, checked, stem, existing, client) -> int:
    """The fit itself (JAX loads here), its summary printed."""
    # JAX loads from here on, the cache first (compile_cache)
    from awj_jax import compile_cache

    cache = compile_cache.enable()  # (the workers of a --scheduler fit too)
    from awj_jax import precision
    from awj_jax.fitting.report import outputs
    from awj_jax.fitting.run import run_fit

    precision.switch_on(checked.scene.discretisation.precision)  # once, for the process: the program's choice
    names = outputs(stem)
    before = _stamp(names["hdf5"])
    try:
        res = run_fit(spec, out=stem, progress=not args.quiet, plots=not args.no_plots, base=base, client=client,
                      compile_cache=cache is not None)
    except KeyboardInterrupt:  # stopped in the loop: the result so far is written, without figures
        if _stamp(names["hdf5"]) != before:
            _remove_stale(existing, names)
        raise
    if args.no_plots:
        _remove_stale(existing, names)
    print(f"{res['name']}: {res['optimizer']}, {res['iterations']} iterations ({res['stopped']}), loss "
          f"{res['loss_initial']:.4g} -> {res['loss_final']:.4g}")
    for path, p in res["parameters"].items():
        std = "" if res["uncertainty"] is None else f" +- {p['std']:.3g}" if p["std"] is not None else \
            " (not determined by the data)"
        prior = "" if p["prior"] is None else \
            f"  (prior {p['prior']:.5g}, sigma {p['prior_sigma']:.3g}{' relative' if p['scale'] == 'log' else ''}: " \
            f"{p['prior_source']})"
        print(f"  {path:34s} {p['initial']:.5g} -> {p['fitted']:.5g}{std}{prior}")
    from awj_jax.fitting.identify import summary_lines

    for line in summary_lines(res):  # what the data determine, the profile, the predictions with their sigma
        print(line)
    print("  wrote " + ", ".join(res["files"]))
    return 0


def _stamp(path: Path):
    """(modification time, size) of ``path``, or None: whether a fit wrote its result."""
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size, st.st_ino


def _remove_stale(existing, names) -> None:
    """Remove the figures of a replaced fit once this one's result is written without them (they show the old
    result)."""
    for p in existing:
        if p in (names["loss"], names["data"]):
            try:
                p.unlink(missing_ok=True)
            except OSError as exc:
                print(f"awj fit: warning: {p}: not removed ({exc.strerror or exc})", file=sys.stderr)
