"""What the figures read from a run file: its materials, particle spacing and kerf data.

Kerf data (optional): the HDF5 group ``/kerf`` (datasets centres (C,), profiles (S, C), time (S,); attrs
surface0, dx) and the table ``tables/kerf`` (time, step, depth, top_width, removed_area, x_deepest, ...).
Functions that need them raise :class:`KerfDataMissing` (a ValueError) without them.
"""

from __future__ import annotations

import math

import h5py
import numpy as np

from awj_jax.io import RunData, read_run
from awj_jax.material_record import MaterialRecord, guess_record, read_record


class KerfDataMissing(ValueError):
    """The run file has no kerf data (group /kerf or table tables/kerf)."""


def as_run(run) -> RunData:
    """``run`` itself if it is RunData, else the run file at that path read (:func:`awj_jax.io.read_run`)."""
    return run if isinstance(run, RunData) else read_run(run)


def material_names(run) -> list[str]:
    """Material names indexed by ``mat``: from the material record (meta 'material_names'), else meta
    'materials' (comma-separated), else 'material 0', ... (as many as the largest index in the first and last
    snapshots needs)."""
    run = as_run(run)
    record = read_record(run.meta)
    if record is not None:
        return list(record.names)
    names = run.meta.get("materials")
    if isinstance(names, str) and names.strip():
        return [n.strip() for n in names.split(",")]
    top = -1
    for i in {0, len(run.times) - 1} if len(run.times) else ():
        mat = run.snapshot(i).get("mat")
        if mat is not None and len(mat):
            top = max(top, int(np.max(mat)))
    return [f"material {k}" for k in range(top + 1)]


def materials_of(run) -> MaterialRecord:
    """The material record of a run (:mod:`awj_jax.material_record`): as stored in its meta; for a file of
    format < 2, guessed from its stored scene TOML (:func:`awj_jax.material_record.guess_record`: names
    the scene does not define resolve in the library, names neither knows have kind 'unknown', drawn as
    solids)."""
    run = as_run(run)
    record = read_record(run.meta)
    if record is not None:
        return record
    return guess_record(run.meta.get("resolved_toml") or run.scene_toml, material_names(run))


def particle_spacing(run, snap: dict | None = None) -> float:
    """Particle spacing dx [m]: the run file's (:meth:`~awj_jax.io.RunData.spacing`), else, for a file that
    stores none, the median nearest-neighbour distance of the first 2000 non-grain particles of ``snap``
    (default: first snapshot)."""
    run = as_run(run)
    dx = run.spacing()
    if dx is not None:
        return dx
    snap = run.snapshot(0) if snap is None else snap
    x = np.asarray(snap["x"])[:, :2]
    if "body" in snap:
        x = x[np.asarray(snap["body"]) < 0]
    x = x[:2000]
    if len(x) < 2:
        return 1.0
    from scipy.spatial import cKDTree  # (scipy is slow to import; only this estimate needs it)

    d, _ = cKDTree(x).query(x, k=2)
    d = d[:, 1][d[:, 1] > 0]
    return float(np.median(d)) if len(d) else 1.0


def read_kerf(run) -> dict | None:
    """The /kerf group of a run file as a dict (centres (C,), profiles (S, C), time (S,) [m, s]; surface0, and
    dx from :meth:`~awj_jax.io.RunData.spacing`, NaN where the file stores none), or None when the file has
    none."""
    run = as_run(run)
    with h5py.File(run.path, "r") as f:
        if "kerf" not in f or not isinstance(f["kerf"], h5py.Group):
            return None
        g = f["kerf"]
        if not {"centres", "profiles"} <= set(g):
            return None
        out = {"centres": g["centres"][()], "profiles": np.atleast_2d(g["profiles"][()])}
        out["time"] = g["time"][()] if "time" in g else run.times[: len(out["profiles"])]
        v = g.attrs.get("surface0")
        out["surface0"] = float(v) if v is not None else math.nan
    dx = run.spacing()
    out["dx"] = math.nan if dx is None else dx
    return out


def kerf_table(run) -> dict | None:
    """The kerf table (tables/kerf) of a run, columns sorted by time, or None when absent/empty."""
    run = as_run(run)
    t = run.tables.get("kerf")
    if not t or "time" not in t or not len(t["time"]):
        return None
    order = np.argsort(t["time"], kind="stable")
    return {k: np.asarray(v)[order] for k, v in t.items()}


def snapshot_removed_area(run) -> np.ndarray | None:
    """Kerf removed area [m²] at each snapshot (S,): the table row of the same step, else interpolated in
    time; None without a kerf table with 'removed_area'."""
    run = as_run(run)
    t = kerf_table(run)
    if t is None or "removed_area" not in t:
        return None
    area = np.asarray(t["removed_area"], np.float64)
    if "step" in t:
        row = {int(s): k for k, s in enumerate(t["step"])}
        if all(int(s) in row for s in run.steps):
            return np.array([area[row[int(s)]] for s in run.steps])
    ok = np.isfinite(area)
    if not ok.any():
        return np.full(len(run.times), np.nan)
    return np.interp(run.times, np.asarray(t["time"], np.float64)[ok], area[ok])
