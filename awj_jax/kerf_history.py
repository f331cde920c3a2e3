"""Kerf metrics over the snapshots of a run, stored in its HDF5 file and as CSV.

The *target* is every particle of the scene's ``role = "solid"`` blocks: a
solid material (kind 'elastic' or 'plastic' in the run file's material record,
:mod:`awj_jax.material_record`; re-derived from the stored scene TOML for a
file of format < 2, :func:`legacy_run_materials`), not a wall, not a clamp,
not a grain node. A target
particle is *intact* while it is active and has not failed (Johnson-Cook
D < 1). At each snapshot k (time t_k):

* the intact target particles *connected* to the held body (the clamp
  particles, or the heaviest piece of a scene without clamps): a
  connected-component pass over the graph of intact target and clamp
  particles closer than 1.71 dx (:mod:`awj_jax.connected`). Intact particles
  in pieces that no longer touch it (chips flying off) are *detached*:
  ejected material, not surface;
* the surface profile y_s(x_c) of the connected target over columns ``dx``
  wide spanning the target's initial x extent (:mod:`awj_jax.profile`);
  the part of it below the initial surface is the dent (crater) contour;
* the kerf metrics of that profile (:func:`awj_jax.kerf.kerf_metrics`):
  depth, top and bottom width, taper, removed area, wall roughness;
* the target's mass in four parts that partition it,
  ``mass_connected`` (intact, joined to the held body) + ``mass_detached``
  (intact, in detached pieces) + ``mass_eroded`` (failed, still in the box)
  + ``mass_outflow`` (left the box) = the initial target mass.

Written to the run file as the group ``/kerf`` (``centres`` (C,) [m],
``time`` (S,) [s], ``profiles`` (S, C) [m], NaN for an empty column; attrs
``surface0``, ``x_lo``, ``x_hi``, ``connect_radius`` [m]; dx is the run's, read by
:meth:`awj_jax.io.RunData.spacing`) and the table ``/tables/kerf``,
and as ``<run>_kerf.csv`` (one row per snapshot) and ``<run>_profiles.csv``
(x then one column per snapshot).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import h5py
import numpy as np

from awj_jax import atomic
from awj_jax.config import Scene, parse_scene
from awj_jax.connected import CONNECT_RADIUS_DX, connected_to
from awj_jax.io import RunData, read_run
from awj_jax.kerf import kerf_metrics
from awj_jax.lattice import LATTICE_TOL
from awj_jax.material_record import MaterialRecord, read_record, scene_record
from awj_jax.output_policy import kerf_outputs
from awj_jax.profile import surface_profile
from awj_jax.scene import material_names

KERF_COLUMNS = ("time", "step", "depth", "top_width", "bottom_width", "taper_deg", "removed_area",
                "wall_roughness", "x_deepest", "mass_connected", "mass_detached", "mass_eroded", "mass_outflow")
UNITS = {"time": "s", "step": "1", "depth": "m", "top_width": "m", "bottom_width": "m", "taper_deg": "deg",
         "removed_area": "m^2", "wall_roughness": "m", "x_deepest": "m", "mass_connected": "kg/m",
         "mass_detached": "kg/m", "mass_eroded": "kg/m", "mass_outflow": "kg/m"}


# the fields of a snapshot the kerf reads ("clamped" and "failed" are optional), with what each holds
SNAPSHOT_FIELDS = {"x": "particle positions", "mat": "material indices", "wall": "wall flags",
                   "body": "grain body ids", "active": "active flags", "mass": "particle masses"}


class NoTargetError(ValueError):
    """The run has no target (no solid block) to cut."""


@dataclasses.dataclass(frozen=True)
class KerfHistory:
    """Kerf of every snapshot: centres (C,) [m], profiles (S, C) [m], table: KERF_COLUMNS -> (S,)."""

    centres: np.ndarray
    profiles: np.ndarray
    table: dict[str, np.ndarray]
    surface0: float
    dx: float
    x_range: tuple[float, float]


def stored_scene(run: RunData) -> Scene:
    """The scene stored in a run file (its resolved TOML, else the TOML as written), parsed again."""
    return parse_scene(run.meta.get("resolved_toml") or run.scene_toml)


def legacy_run_materials(run: RunData) -> MaterialRecord:
    """Fallback for run files of format < 2 (no material record in /meta): the record re-derived from the
    scene TOML the file stores (ConfigError if it does not parse)."""
    scene = stored_scene(run)
    return scene_record(scene, material_names(scene))


def run_materials(run: RunData) -> MaterialRecord:
    """The material record of a run file (:mod:`awj_jax.material_record`), as stored in /meta; for a
    file of format < 2, :func:`legacy_run_materials`."""
    record = read_record(run.meta)
    return record if record is not None else legacy_run_materials(run)


def target_mask(snap: dict, solid: np.ndarray) -> np.ndarray:
    """(N,) bool: target particles of a snapshot (solid material, not wall, clamp or grain node)."""
    target = solid[snap["mat"]] & ~snap["wall"] & (snap["body"] < 0)
    if "clamped" in snap:
        target &= ~snap["clamped"]
    return target


def intact_mask(snap: dict, target: np.ndarray) -> np.ndarray:
    """(N,) bool: target particles that are active and have not failed."""
    failed = snap.get("failed", np.zeros_like(target))
    return target & snap["active"] & ~failed


def held_mask(snap: dict) -> np.ndarray:
    """(N,) bool: the particles that hold the target (clamps: active, not failed); none without clamps."""
    if "clamped" not in snap:
        return np.zeros(len(snap["x"]), bool)
    failed = snap.get("failed", np.zeros_like(snap["clamped"]))
    return snap["clamped"] & snap["active"] & ~failed


def connected_mask(snap: dict, target: np.ndarray, dx: float) -> np.ndarray:
    """(N,) bool: intact target particles joined to the held body (:func:`connected.connected_to`, 1.71 dx)."""
    return connected_to(snap["x"], intact_mask(snap, target), held_mask(snap), CONNECT_RADIUS_DX * dx,
                        mass=snap["mass"])


def target_masses(snap: dict, target: np.ndarray, connected: np.ndarray) -> tuple[float, float, float, float]:
    """(connected, detached, eroded, outflow) target mass [kg/m]: intact and joined to the held body /
    intact in a detached piece / failed in the box / out of the box. They sum to the target's mass."""
    m = np.asarray(snap["mass"], np.float64)
    failed = snap.get("failed", np.zeros_like(target))
    active = snap["active"]
    joined = float(m[target & connected].sum())
    detached = float(m[target & active & ~failed & ~connected].sum())
    eroded = float(m[target & active & failed].sum())
    outflow = float(m[target & ~active].sum())
    return joined, detached, eroded, outflow


def target_grid(snap: dict, target: np.ndarray, dx: float) -> tuple[np.ndarray, float]:
    """(column edges (C + 1,) [m] spanning the active target's x extent, initial surface height [m]).

    One column per lattice column of the target: C = round((x_max - x_min) / dx) + 1 columns of its own
    spacing s_x = (x_max - x_min) / (C - 1) (a block holds round(extent / dx) columns of spacing extent / n,
    :mod:`awj_jax.lattice`, so this count is exact), edges x_min - s_x / 2 + k s_x. The surface is the top row's
    centre + dx/2, as the profile's (:func:`awj_jax.profile.surface_profile`): an intact column is at depth 0.
    """
    xt = snap["x"][target & snap["active"]]
    x_min, x_max = float(xt[:, 0].min()), float(xt[:, 0].max())
    columns = int(round((x_max - x_min) / dx)) + 1
    sx = (x_max - x_min) / (columns - 1) if columns > 1 else dx
    if abs(sx / dx - 1.0) <= LATTICE_TOL:  # a target a whole number of dx wide: the lattice's own dx
        sx = dx
    return x_min - 0.5 * sx + sx * np.arange(columns + 1), float(xt[:, 1].max() + 0.5 * dx)


def snapshot_kerf(snap: dict, solid: np.ndarray, edges, surface0: float, dx: float, tol: float, band: float = 0.1):
    """(Kerf, column centres (C,), profile (C,), (connected, detached, eroded, outflow) target mass) of one
    snapshot; the profile is that of the connected target (:func:`connected_mask`)."""
    tgt = target_mask(snap, solid)
    joined = connected_mask(snap, tgt, dx)
    centres, top = surface_profile(snap["x"], joined, edges, dx)
    return kerf_metrics(centres, top, surface0, tol, band), centres, top, target_masses(snap, tgt, joined)


def check_snapshot(path, snap: dict, i: int) -> None:
    """ValueError naming the file, the snapshot and each field of :data:`SNAPSHOT_FIELDS` it lacks."""
    missing = [k for k in SNAPSHOT_FIELDS if k not in snap]
    if missing:
        what = ", ".join(f"{k!r} ({SNAPSHOT_FIELDS[k]})" for k in missing)
        raise ValueError(f"{path}: snapshot {i} has no {what}; the kerf needs {', '.join(SNAPSHOT_FIELDS)} in "
                         "every snapshot (a run file written by `awj run`)")


def kerf_history(path, tol: float | None = None, band: float = 0.1) -> KerfHistory:
    """Kerf metrics of every snapshot of the run file ``path``.

    tol   how far below the initial surface a column counts as cut [m] (default dx/2)
    band  bottom band of the bottom width, as a fraction of the depth (kerf.kerf_metrics)
    """
    if tol is not None and not tol >= 0.0:
        raise ValueError(f"kerf tol = {tol} m is out of range: must be >= 0 (default dx/2)")
    if not 0.0 <= band < 1.0:
        raise ValueError(f"kerf band = {band} is out of range: must be in [0, 1) (a fraction of the depth)")
    run = read_run(path)
    solid = run_materials(run).solid
    dx = run.spacing()
    if dx is None:
        raise ValueError(f"run file {str(run.path)!r} stores no particle spacing (no scene TOML with "
                         "discretisation.dx, no meta 'dx')")
    if not len(run.steps):
        raise ValueError(f"{path}: the run has no snapshots (set time.snapshots > 0)")
    first = run.snapshot(0)
    check_snapshot(path, first, 0)
    target = target_mask(first, solid)
    if not target.any():
        raise NoTargetError(f"{path}: the scene has no target (no block with role = 'solid')")
    edges, surface0 = target_grid(first, target, dx)
    tol = 0.5 * dx if tol is None else float(tol)
    rows = {k: [] for k in KERF_COLUMNS}
    profiles = []
    centres = None
    for i, (step, time) in enumerate(zip(run.steps, run.times)):
        snap = first if i == 0 else run.snapshot(i)
        check_snapshot(path, snap, i)
        k, centres, top, masses = snapshot_kerf(snap, solid, edges, surface0, dx, tol, band)
        profiles.append(top)
        for key, value in dataclasses.asdict(k).items():
            rows[key].append(value)
        rows["time"].append(float(time))
        rows["step"].append(int(step))
        for key, value in zip(("mass_connected", "mass_detached", "mass_eroded", "mass_outflow"), masses):
            rows[key].append(value)
    table = {k: np.asarray(v, np.int64 if k == "step" else np.float64) for k, v in rows.items()}
    return KerfHistory(centres=np.asarray(centres), profiles=np.asarray(profiles), table=table,
                       surface0=surface0, dx=dx, x_range=(float(edges[0]), float(edges[-1])))


def write_hdf5(path, hist: KerfHistory) -> None:
    """Store ``hist`` in the run file (replacing an earlier analysis): /kerf and /tables/kerf."""
    with h5py.File(path, "a") as f:
        for name in ("kerf", "tables/kerf"):
            if name in f:
                del f[name]
        g = f.create_group("kerf")
        g.attrs.update({"surface0": hist.surface0, "x_lo": hist.x_range[0],
                        "x_hi": hist.x_range[1], "connect_radius": CONNECT_RADIUS_DX * hist.dx})
        for name, data in (("centres", hist.centres), ("time", hist.table["time"]), ("profiles", hist.profiles)):
            g.create_dataset(name, data=data).attrs["units"] = "s" if name == "time" else "m"
        t = f.require_group("tables").create_group("kerf")
        for key in KERF_COLUMNS:
            t.create_dataset(key, data=hist.table[key]).attrs["units"] = UNITS[key]


def write_csv(stem, hist: KerfHistory) -> tuple[Path, Path]:
    """Write ``<stem>_kerf.csv`` (metrics per snapshot) and ``<stem>_profiles.csv``; returns both paths."""
    metrics, profiles = kerf_outputs(stem)
    with atomic.replacing(metrics) as tmp, tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([f"{k} [{UNITS[k]}]" for k in KERF_COLUMNS])
        for i in range(len(hist.table["time"])):
            w.writerow([int(hist.table[k][i]) if k == "step" else f"{float(hist.table[k][i]):.9g}"
                        for k in KERF_COLUMNS])
    with atomic.replacing(profiles) as tmp, tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["x [m]"] + [f"y_s at t = {t:.6g} s [m]" for t in hist.table["time"]])
        for c in range(len(hist.centres)):
            w.writerow([f"{float(hist.centres[c]):.9g}"] + [f"{float(v):.9g}" for v in hist.profiles[:, c]])
    return metrics, profiles


def write_analysis(path, hist: KerfHistory, stem=None, in_place: bool = False) -> list[Path]:
    """Store ``hist`` in the run file ``path`` (edited in a copy renamed onto it, unless ``in_place``, for a file
    not yet committed) and write its CSVs (``stem``: default ``path`` without its suffix); returns the CSVs."""
    path = Path(path)
    if in_place:
        write_hdf5(path, hist)
    else:
        with atomic.replacing(path, copy_from_existing=True) as tmp:
            write_hdf5(tmp, hist)
    return list(write_csv(path.with_suffix("") if stem is None else stem, hist))


def analyse_run(path, tol: float | None = None, band: float = 0.1, stem=None,
                in_place: bool = False) -> tuple[KerfHistory, list[Path]]:
    """Kerf history of the run file ``path``, written into it and beside it as CSV (:func:`write_analysis`:
    each file replaced atomically, and only once the whole history is computed).

    stem  of the CSV names (default: ``path`` without its suffix). Returns (history, [kerf CSV, profiles CSV]).
    """
    hist = kerf_history(path, tol, band)
    return hist, write_analysis(path, hist, stem, in_place)
