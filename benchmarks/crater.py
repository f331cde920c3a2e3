"""SPH craters under refinement: the triangle crater, and the rigid cylinder against the finite elements.

``triangle``: ``grain-impact-tc4`` (a garnet triangle, tip first at 170 m/s into Ti-6Al-4V;
:func:`awj_jax.validation.grain_impact.run_tc4_impact`) at s/dx = 16, 24, 32, 48 (dx = 7.2, 4.8, 3.6, 2.4 um;
s = 115 um the grain's side), at normal incidence and at 30 deg. For the crater depth (tip at its deepest),
the residual crater depth, the rebound speed and the spin: every resolution's value and, on the three finest
and on the three coarsest (h = 1 / (s/dx)), the observed order, f_ext and GCI_21
(:func:`awj_jax.convergence.grid_study`); the spin's sign at each resolution says whether it is settled.

``cylinder``: ``cylinder-impact-tc4-fem`` (:func:`awj_jax.validation.indenter_impact.run_cylinder`) at
R/dx = 8, 12, 16 and 150, 400 m/s, and the same block in plane-strain finite elements at R/h = 8, 12, 16
(:func:`awj_jax.validation.indenter_impact.fem_cylinder`), each figure with its grid study, and the SPH's
finest run against the finite elements' Richardson value (else their finest) with the verification case's
tolerances (``comparison``). ``--probe NAME KEY=VALUE ...`` runs only the studies of ``--what`` again with
other scene settings (e.g. numerics) and writes them to ``cylinder.probes.NAME`` (with its own comparison)
and ``triangle.probes.NAME``; its settings are read into the studies' scenes first, as ``awj run --set`` reads
them, so that a bad key or value is a one-line error before any run starts.

Each run is its own process, kept in ``--work`` (a rerun runs only what is missing). Writes
``benchmarks/results/crater.json`` (the entries run now replace theirs, the others are kept) with the
machine, precision, particle counts and wall time of each run.

    python benchmarks/crater.py [--what triangle cylinder fem] [--side-over-dx 16 24 32 48] [--angles 0 30]
        [--radius-over-dx 8 12 16] [--cylinder-speeds 150 400] [--fem-radius-over-h 8 12 16] [--work runs/crater]
    python benchmarks/crater.py --what cylinder --probe taylor 'numerics.av_switch="reconstruction"' \
        numerics.density_diffusion=0.1
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info  # noqa: E402

from awj_jax import atomic  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "crater.json"
DX_OF = {16: 7.2e-6, 24: 4.8e-6, 32: 3.6e-6, 48: 2.4e-6}  # the scene's dx at each nominal s/dx
FIGURES = ("crater_depth_m", "residual_crater_depth_m", "rebound_speed", "spin")
SCENES = {"triangle": "grain-impact-tc4", "cylinder": "cylinder-impact-tc4-fem"}  # the scene of each SPH study


def one_run(dx: float, deg: float, path: Path, overrides: tuple = ()) -> dict:
    """Run one triangle impact in a subprocess (its own JAX process) with the scene ``overrides``, cached in
    ``path``."""
    call = f"f({dx!r}, {deg!r}, {tuple(overrides)!r})" if overrides else f"f({dx!r}, {deg!r})"
    return _cached(path, "from awj_jax.validation.grain_impact import run_tc4_impact as f", call)


def cylinder_run(dx: float, speed: float, path: Path, overrides: tuple = ()) -> dict:
    """Run one SPH cylinder impact (:func:`awj_jax.validation.indenter_impact.run_cylinder`) with the scene
    ``overrides`` (``KEY=VALUE`` strings, as ``awj run --set``), cached."""
    return _cached(path, "from awj_jax.validation.indenter_impact import run_cylinder as f",
                   f"f({dx!r}, {speed!r}, {tuple(overrides)!r})")


def fem_block_run(per_radius: float, speed: float, t_end: float, path: Path) -> dict:
    """The finite elements on the SPH scene's block (:func:`fem_block`), cached."""
    return _cached(path, "import sys; sys.path.insert(0, 'benchmarks'); from crater import fem_block as f",
                   f"f({per_radius!r}, {speed!r}, {t_end!r})")


def fem_block(per_radius: float, speed: float, t_end: float) -> dict:
    """The finite elements on the SPH scene's block (:func:`awj_jax.validation.indenter_impact.fem_cylinder`)."""
    from awj_jax.validation.indenter_impact import fem_cylinder

    return fem_cylinder(per_radius, speed, t_end)


def _cached(path: Path, imports: str, call: str) -> dict:
    if path.exists():
        return json.loads(path.read_text())
    code = (f"import json; {imports}; "
            f"r = {call}; open({str(path)!r} + '.part', 'w').write(json.dumps(r))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(f"{call}: the run failed\n{proc.stderr[-3000:]}")
    Path(str(path) + ".part").replace(path)
    return json.loads(path.read_text())


def studies(runs: list[dict], figures=FIGURES, level: str = "side_over_dx") -> dict:
    """Grid studies of each figure on the three finest and the three coarsest runs (runs finest first;
    h = 1 / runs[level])."""
    from awj_jax.convergence import grid_study

    out = {}
    for key in figures:
        f = [r[key] for r in runs]
        h = [1.0 / r[level] for r in runs]
        rec = {"values": f, level: [r[level] for r in runs]}
        if len(runs) >= 3:
            rec["finest_three"] = grid_study(f[:3], h[:3]).as_dict()
        if len(runs) >= 4:
            rec["coarsest_three"] = grid_study(f[-3:], h[-3:]).as_dict()
        out[key] = rec
    return out


def triangle_study(args, work: Path, overrides: tuple = (), tag: str = "", levels=None) -> dict:
    """The ``triangle`` entry: grain-impact-tc4 at each s/dx and incidence, with the scene ``overrides`` (a
    numerics probe, cached under its ``tag``)."""
    levels = sorted(levels or args.side_over_dx)  # coarsest first: a run cut short leaves the cheap ones done
    triangle = {"scene": SCENES["triangle"], "precision": "float32", "overrides": list(overrides), "incidences": {}}
    for deg in args.angles:
        runs = []
        for k in levels:
            r = one_run(DX_OF[k], deg, work / f"tc4{tag and '_' + tag}_{deg:g}deg_sdx{k}.json", overrides)
            print(f"{tag and tag + ' '}{deg:g} deg, s/dx {k}: depth {r['crater_depth_m'] * 1e6:.3f} um, residual "
                  f"{r['residual_crater_depth_m'] * 1e6:.3f} um, rebound {r['rebound_speed']:.1f} m/s, spin "
                  f"{r['spin']:.4g} rad/s ({r['particles']} particles, {r['steps']} steps, {r['wall_s']:.0f} s)",
                  flush=True)
            runs.append(r)
        runs = runs[::-1]  # finest first
        st = studies(runs)
        st["spin_sign"] = [int((r["spin"] > 0) - (r["spin"] < 0)) for r in runs]
        triangle["incidences"][f"{deg:g}deg"] = {"runs": runs, "studies": st}
    return triangle


CYLINDER_FIGURES = ("depth_max", "depth_final", "depth_rebound_mean", "diameter", "pile_up", "restitution")
SPH_FIGURES = CYLINDER_FIGURES + ("floor_depth_max", "cushion_at_deepest")


def cylinder_study(args, work: Path, overrides: tuple = (), tag: str = "") -> dict:
    """The SPH half of the ``cylinder`` entry: cylinder-impact-tc4-fem at each R/dx and speed, with the scene
    ``overrides`` (a numerics probe, cached under its ``tag``)."""
    out = {"scene": SCENES["cylinder"], "precision": "float32", "overrides": list(overrides), "speeds": {}}
    for speed in args.cylinder_speeds:
        runs = []
        for k in sorted(args.radius_over_dx):
            dx = 5.0e-5 / k
            r = cylinder_run(dx, speed, work / f"cylinder{tag and '_' + tag}_{speed:g}_rdx{k:g}.json", overrides)
            if "depth_rebound_mean" not in r:  # a run kept from before the figure existed: from its floor history
                from awj_jax.validation.indenter_impact import after_rebound

                r |= after_rebound(r["time"], -np.asarray(r["floor"]), r["time"][-1])
            print(f"cylinder{tag and ' ' + tag} {speed:g} m/s, R/dx {k:g}: crater floor at its deepest "
                  f"{r['floor_depth_max'] * 1e6:.3f} "
                  f"um, tip {r['depth_max'] * 1e6:.3f} um (final "
                  f"{r['depth_final'] * 1e6:.3f}), diameter {r['diameter'] * 1e6:.2f} um, pile-up "
                  f"{r['pile_up'] * 1e6:.3f} um, e {r['restitution']:.3f} ({r['particles']} particles, "
                  f"{r['steps']} steps, {r['wall_s']:.0f} s)", flush=True)
            runs.append({k_: v for k_, v in r.items()
                         if k_ not in ("time", "z_tip", "v", "floor", "surface_x", "surface_y")})
        runs = runs[::-1]
        out["speeds"][f"{speed:g}"] = {"runs": runs, "studies": studies(runs, SPH_FIGURES, "radius_over_dx")}
    return out


def fem_study(args, work: Path) -> dict:
    """The finite-element half of the ``cylinder`` entry: the same block at each R/h and speed."""
    from awj_jax.config import load_scene
    from awj_jax.validation.indenter_impact import SCENE

    t_end = load_scene(SCENE)[0].time.t_end
    out = {"solver": "awj_jax.fem plane strain, uniform mesh on the scene's block, float64", "t_end_s": t_end,
           "speeds": {}}
    for speed in args.cylinder_speeds:
        runs = []
        for k in sorted(args.fem_radius_over_h):
            r = fem_block_run(k, speed, t_end, work / f"fem_block_{speed:g}_rh{k:g}.json")
            print(f"FEM {speed:g} m/s, R/h {k:g}: depth {r['depth_max'] * 1e6:.3f} um (final "
                  f"{r['depth_final'] * 1e6:.3f}), diameter {r['diameter'] * 1e6:.2f} um, pile-up "
                  f"{r['pile_up'] * 1e6:.3f} um, e {r['restitution']:.3f} ({r['elements']} elements, {r['steps']} "
                  f"steps, {r['wall_s']:.0f} s)", flush=True)
            runs.append(r)
        runs = runs[::-1]
        out["speeds"][f"{speed:g}"] = {"runs": runs, "studies": studies(runs, CYLINDER_FIGURES, "radius_over_h")}
    return out


def block_width() -> float:
    """The width [m] of the ``cylinder-impact-tc4-fem`` target block (its first block, the one the finite
    elements mesh: :func:`awj_jax.validation.indenter_impact.fem_cylinder`)."""
    from awj_jax.config import load_scene

    (x0, _), (x1, _) = load_scene(SCENES["cylinder"])[0].blocks[0].bounds
    return float(x1 - x0)


def comparison(sph: dict, fem: dict) -> dict:
    """SPH's finest run against the finite elements' Richardson value (else their finest) per figure, at each
    speed both studied (:func:`awj_jax.validation.indenter_impact.compared_figures`, the verification case's
    rule and tolerances)."""
    from awj_jax.validation.indenter_impact import compared_figures, reference_figures

    width = block_width()
    return {speed: compared_figures(rec["runs"][0], reference_figures(fem["speeds"][speed], width))
            for speed, rec in sph["speeds"].items() if speed in fem["speeds"]}


def check_probe(probe: list[str], what) -> tuple[str, tuple[str, ...]]:
    """(NAME, the KEY=VALUE overrides) of ``--probe NAME KEY=VALUE ...``, each override read into the scene of
    each SPH study of ``what`` as ``awj run --set`` reads it (:func:`awj_jax.config.load_scene`): a bad NAME or
    override is a one-line ConfigError before any run starts."""
    from awj_jax.config import load_scene
    from awj_jax.output_policy import safe_name
    from awj_jax.schema import ConfigError

    name, overrides = probe[0], tuple(probe[1:])
    if "=" in name:
        raise ConfigError(f"--probe {name!r}: the first argument is the probe's NAME, then its KEY=VALUE settings")
    safe_name(name, "--probe NAME")  # it names the cached runs' files
    for study in (s for s in SCENES if s in what):
        try:
            load_scene(SCENES[study], overrides)
        except ConfigError as exc:
            raise ConfigError(f"--probe {name}: scene {SCENES[study]}: {exc}") from None
    return name, overrides


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--what", nargs="+", default=["triangle", "cylinder", "fem"],
                    choices=["triangle", "cylinder", "fem"])
    ap.add_argument("--side-over-dx", type=int, nargs="+", default=[16, 24, 32, 48], choices=sorted(DX_OF))
    ap.add_argument("--angles", type=float, nargs="+", default=[0.0, 30.0], help="incidence from the normal [deg]")
    ap.add_argument("--radius-over-dx", type=float, nargs="+", default=[8, 12, 16], help="cylinder R/dx")
    ap.add_argument("--cylinder-speeds", type=float, nargs="+", default=[150.0, 400.0], help="[m/s]")
    ap.add_argument("--fem-radius-over-h", type=float, nargs="+", default=[8, 12, 16], help="finite-element R/h")
    ap.add_argument("--probe", nargs="+", metavar="ARG", default=None,
                    help="NAME KEY=VALUE ...: only the studies of --what again with these scene settings (the same "
                         "speeds, angles and resolutions), written to cylinder.probes.NAME (with its comparison) "
                         "and triangle.probes.NAME")
    ap.add_argument("--work", default="runs/crater")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args(argv)
    if args.probe:
        from awj_jax.schema import ConfigError

        try:
            probe = check_probe(args.probe, args.what)
        except ConfigError as exc:
            print(f"crater.py: {exc}", file=sys.stderr)
            return 2
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    out = Path(args.out)
    doc = json.loads(out.read_text()) if out.exists() else {}
    doc["machine"] = machine_info(jax_runtime=False)
    if "triangle" in args.what and not args.probe:
        doc["triangle"] = triangle_study(args, work) | {"probes": doc.get("triangle", {}).get("probes", {})}
    if "cylinder" in args.what and not args.probe:
        doc.setdefault("cylinder", {})["sph"] = cylinder_study(args, work)
    if "fem" in args.what and not args.probe:
        doc.setdefault("cylinder", {})["fem_same_block"] = fem_study(args, work)
    if args.probe:
        name, overrides = probe
        if "cylinder" in args.what:
            doc.setdefault("cylinder", {}).setdefault("probes", {})[name] = cylinder_study(args, work, overrides, name)
        if "triangle" in args.what:
            doc.setdefault("triangle", {}).setdefault("probes", {})[name] = triangle_study(args, work, overrides, name)
    cyl = doc.get("cylinder", {})
    if "sph" in cyl and "fem_same_block" in cyl:
        cyl["comparison"] = comparison(cyl["sph"], cyl["fem_same_block"])
        for probe in cyl.get("probes", {}).values():
            probe["comparison"] = comparison(probe, cyl["fem_same_block"])
    atomic.write_text(out, json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
