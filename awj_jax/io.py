"""HDF5 run output with an XDMF 3 sidecar (ParaView) and a reader.

File layout (SI units throughout)::

    /                  attr format_version (int)
    /scene             attr 'toml' (str): the scene TOML text, verbatim
    /meta              attrs: free key -> scalar, str or 1-D array of str metadata; a run of ``awj run`` stores
                       there the material record (format >= 2): material_names, material_kinds, material_failure,
                       (M,) str indexed by the snapshot field 'mat' (:mod:`awj_jax.material_record`)
    /units             attrs: field name -> unit string (also a 'units' attr on each dataset of that name)
    /snapshots/NNNNNN  one group per snapshot (step zero-padded to 6+ digits), attrs step (int), time (float, s),
                       one dataset per field with shape (N,) or (N, ...): 'x' (N, 2) [m], 'v' (N, 2) [m/s],
                       'rho' (N,) [kg/m^3], 'p' (N,) [Pa], 'e' (N,) [J/kg], 'mat' (N,) int, 'active' (N,) bool
    /diagnostics       one resizable 1-D dataset per diagnostic ('time', 'dt', 'kinetic', ...)
    /tables/<name>     equal-length 1-D datasets (e.g. kerf metrics)

Booleans are stored as uint8 (attr bool=1, turned back into bool by the reader). For ParaView, 2-component
fields get a zero-padded 3-component companion dataset '<name>_xyz' ('xyz' for the positions 'x'), marked
with attr derived_from; the reader hides those. The root attr ``complete`` is 1 for a finished run (0 in a
partial file; a run stopped by a guard has attr ``stopped``, the reason). A run is written to
``<path>.partial`` and renamed onto ``<path>`` when complete (:class:`RunWriter`); the sidecar
``<path>.xdmf`` is then written atomically.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Self

import h5py
import numpy as np

from awj_jax import atomic
from awj_jax.xdmf import pad_name, xdmf_text

FORMAT_VERSION = 2  # 2: /meta holds the material record (awj_jax.material_record) of an awj run


def _as_array(name: str, value) -> tuple[np.ndarray, bool]:
    """(array as stored, whether it was boolean); booleans become uint8."""
    arr = np.asarray(value)
    if arr.dtype == np.bool_:
        return arr.astype(np.uint8), True
    if arr.dtype.kind not in "iuf":
        raise TypeError(
            f"field {name!r}: unsupported dtype {arr.dtype} (need bool, int, uint or float)"
        )
    return arr, False


def attr_value(key: str, value):
    """``value`` as an HDF5 attribute: a scalar or str as is, a list or tuple of str as a 1-D str array
    (TypeError for anything else)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return np.array(value, dtype=h5py.string_dtype())
    if not isinstance(value, (bool, int, float, str)):
        raise TypeError(
            f"meta {key!r}: value must be a scalar, str or list of str, got {type(value).__name__}"
        )
    return value


class RunWriter:
    """Writes one run to an HDF5 file (layout in the module docstring) plus its XDMF sidecar.

    path: the .h5 file; the sidecar is ``Path(path).with_suffix('.xdmf')``.
    scene_toml: scene TOML text, stored verbatim. meta: free key -> scalar, str or list of str metadata.
    units: field name -> unit string, stored as a 'units' attribute on every dataset of that name.
    overwrite: replace an existing file; default False raises FileExistsError.

    Nothing is written to ``path`` until the run is complete: the writer fills ``<path>.partial``
    (with its own sidecar ``<stem>.partial.xdmf``), flushed after every snapshot and diagnostics
    append, and :meth:`close` renames it onto ``path`` (so ``overwrite`` keeps the old file until the
    new one is whole). A run that stops early (:meth:`abort`, or an exception in a ``with`` block) leaves
    the partial file, closed and readable, for ``awj run --resume``; checkpoints go to ``<path>.ckpt``,
    replaced atomically (:meth:`write_checkpoint`).
    """

    def __init__(
        self,
        path,
        scene_toml: str,
        meta: dict | None = None,
        units: dict[str, str] | None = None,
        overwrite: bool = False,
        _resume: dict | None = None,
    ):
        self.path = Path(path)
        self.xdmf_path = self.path.with_suffix(".xdmf")
        if self.xdmf_path == self.path:
            raise ValueError(f"{self.path}: a run file must end in .h5 (its sidecar is <stem>.xdmf)")
        self.partial = partial_path(self.path)
        self.checkpoint_path = checkpoint_path(self.path)
        self.partial_xdmf = self.path.with_name(self.path.stem + ".partial.xdmf")
        self.units = dict(units or {})
        if _resume is not None:
            self._f = h5py.File(self.partial, "a")
            _truncate(self._f, **_resume)
            self.flush()
            return
        if self.path.exists() and not overwrite:
            raise FileExistsError(
                f"{self.path} exists; pass overwrite=True to RunWriter to replace it"
            )
        if self.partial.exists() and not overwrite:
            raise FileExistsError(f"{self.partial} holds a run that stopped early; resume it or pass "
                                  "overwrite=True to start afresh")
        meta = {key: attr_value(key, value) for key, value in (meta or {}).items()}
        self._f = h5py.File(self.partial, "w")
        self._f.attrs["format_version"] = FORMAT_VERSION
        self._f.attrs["complete"] = 0
        self._f.create_group("scene").attrs["toml"] = str(scene_toml)
        gmeta = self._f.create_group("meta")
        for key, value in meta.items():
            gmeta.attrs[key] = value
        gunits = self._f.create_group("units")
        for key, unit in self.units.items():
            gunits.attrs[key] = str(unit)
        self._f.create_group("snapshots")
        self._f.create_group("diagnostics")
        self._f.create_group("tables")
        with contextlib.suppress(FileNotFoundError):
            self.checkpoint_path.unlink()  # a stale checkpoint of an earlier run
        self.flush()

    @classmethod
    def resume(cls, path, diag_rows: int, last_step: int, units: dict[str, str] | None = None) -> RunWriter:
        """Reopen the partial file of ``path`` to go on from a checkpoint: diagnostics are cut back to
        ``diag_rows`` rows and snapshots after step ``last_step`` are dropped (written after the checkpoint)."""
        return cls(path, "", units=units, _resume={"diag_rows": int(diag_rows), "last_step": int(last_step)})

    @property
    def diagnostics_rows(self) -> int:
        g = self._f["diagnostics"]
        return int(next(iter(g.values())).shape[0]) if len(g) else 0

    @property
    def snapshot_steps(self) -> list[int]:
        return sorted(int(g.attrs["step"]) for g in self._f["snapshots"].values())

    def _dataset(
        self, group: h5py.Group, name: str, data: np.ndarray, **kwargs
    ) -> h5py.Dataset:
        ds = group.create_dataset(name, data=data, **kwargs)
        if name in self.units:
            ds.attrs["units"] = self.units[name]
        return ds

    def write_snapshot(
        self, step: int, time: float, fields: dict[str, np.ndarray]
    ) -> None:
        """Write the particle fields at one step. fields must contain 'x' (N, 2) or (N, 3) positions [m];
        every other field has shape (N,) or (N, ...). N may change between snapshots."""
        if "x" not in fields:
            raise ValueError(
                f"snapshot step {step}: fields must contain positions 'x', got {sorted(fields)}"
            )
        arrays = {name: _as_array(name, value) for name, value in fields.items()}
        x = arrays["x"][0]
        if x.ndim != 2 or x.shape[1] not in (2, 3):
            raise ValueError(
                f"snapshot step {step}: 'x' must have shape (N, 2) or (N, 3), got {x.shape}"
            )
        for name, (arr, _) in arrays.items():
            if arr.ndim == 0 or arr.shape[0] != x.shape[0]:
                raise ValueError(
                    f"snapshot step {step}: field {name!r} has shape {arr.shape}, but its first "
                    f"dimension must match positions 'x' with shape {x.shape}"
                )
            if arr.ndim == 2 and arr.shape[1] == 2 and pad_name(name) in arrays:
                raise ValueError(
                    f"field name {pad_name(name)!r} is reserved for the padded copy of {name!r}"
                )
        step = int(step)
        if step < 0:
            raise ValueError(f"step must be >= 0, got {step}")
        key = f"{step:06d}"
        if key in self._f["snapshots"]:
            raise ValueError(f"snapshot for step {step} already written")
        g = self._f["snapshots"].create_group(key)
        g.attrs["step"] = step
        g.attrs["time"] = float(time)
        for name, (arr, is_bool) in arrays.items():
            ds = self._dataset(g, name, arr)
            if is_bool:
                ds.attrs["bool"] = 1
            if arr.ndim == 2 and arr.shape[1] == 2:
                padded = np.zeros((arr.shape[0], 3), dtype=arr.dtype)
                padded[:, :2] = arr
                pad = g.create_dataset(pad_name(name), data=padded)
                pad.attrs["derived_from"] = name
                if name in self.units:
                    pad.attrs["units"] = self.units[name]
        self.flush()

    def append_diagnostics(self, rows: dict[str, np.ndarray]) -> None:
        """Append rows to /diagnostics. Each value is a 1-D array (or scalar) of the same length; the first
        call fixes the set of names and their dtypes."""
        cols = {name: np.atleast_1d(np.asarray(value)) for name, value in rows.items()}
        _check_columns("diagnostics", cols)
        g = self._f["diagnostics"]
        if len(g) and set(g) != set(cols):
            raise ValueError(
                f"diagnostics: names {sorted(cols)} differ from the first call's {sorted(g)}"
            )
        for name, col in cols.items():
            if name not in g:
                self._dataset(g, name, col, maxshape=(None,), chunks=(1024,))
            else:
                ds = g[name]
                n = ds.shape[0]
                ds.resize((n + len(col),))
                ds[n:] = col.astype(ds.dtype)
        self._f.flush()

    def write_table(self, name: str, columns: dict[str, np.ndarray]) -> None:
        """Write (or replace) the group /tables/<name> of equal-length 1-D datasets."""
        cols = {key: np.asarray(value) for key, value in columns.items()}
        _check_columns(f"table {name!r}", cols)
        if name in self._f["tables"]:
            del self._f["tables"][name]
        g = self._f["tables"].create_group(name)
        for key, col in cols.items():
            self._dataset(g, key, col)

    def flush(self) -> None:
        """Flush the HDF5 file and rewrite the partial file's XDMF sidecar atomically."""
        self._f.flush()
        atomic.write_text(self.partial_xdmf, xdmf_text(self._f, self.partial.name))

    def write_checkpoint(self, arrays: dict[str, np.ndarray], attrs: dict) -> None:
        """Flush the run file, then replace ``<path>.ckpt`` atomically with ``arrays`` (name -> array) and
        ``attrs`` (scalars, str), plus ``diag_rows``: the diagnostics rows written so far."""
        self.flush()
        with atomic.replacing(self.checkpoint_path) as tmp, h5py.File(tmp, "w") as f:
            for key, value in attrs.items():
                f.attrs[key] = attr_value(key, value)
            f.attrs["diag_rows"] = self.diagnostics_rows
            for name, arr in arrays.items():
                f.create_dataset(name, data=np.asarray(arr))

    def finish(self, status: str = "complete") -> Path:
        """Flush and close the partial file, marked complete (``status`` 'complete') or stopped (a
        message); returns its path. :meth:`commit` then moves it onto ``path``."""
        if self._f.id.valid:
            self._f.attrs["complete"] = int(status == "complete")
            if status != "complete":
                self._f.attrs["stopped"] = status
            self.flush()
            self._f.close()
        return self.partial

    def commit(self) -> Path:
        """Rename the finished partial file onto ``path`` and write its sidecar; drop the checkpoint."""
        os.replace(self.partial, self.path)
        write_xdmf(self.path)
        for stale in (self.partial_xdmf, self.checkpoint_path):
            with contextlib.suppress(FileNotFoundError):
                stale.unlink()
        return self.path

    def close(self, status: str = "complete") -> None:
        """Finish and commit (a complete run, or one stopped with ``status``). Safe to call twice."""
        if self._f.id.valid:
            self.finish(status)
            self.commit()

    def abort(self) -> None:
        """Flush and close the partial file without committing it (a run to resume)."""
        if self._f.id.valid:
            self._f.flush()
            self._f.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def partial_path(path) -> Path:
    """Where a run's file is written until the run is complete: ``<path>.partial``."""
    path = Path(path)
    return path.with_name(path.name + ".partial")


def checkpoint_path(path) -> Path:
    """A run's checkpoint file: ``<path>.ckpt``."""
    path = Path(path)
    return path.with_name(path.name + ".ckpt")


def _truncate(f: h5py.File, diag_rows: int, last_step: int) -> None:
    """Cut a partial run file back to a checkpoint: diagnostics to ``diag_rows`` rows, no snapshot after
    ``last_step``."""
    for ds in f["diagnostics"].values():
        if ds.shape[0] < diag_rows:
            raise ValueError(f"{f.filename}: diagnostics hold {ds.shape[0]} rows, fewer than the checkpoint's "
                             f"{diag_rows}")
        ds.resize((diag_rows,))
    snaps = f["snapshots"]
    kept = {key for key, _ in _complete_snapshots(snaps)}
    for key in [k for k in snaps.keys() if k not in kept or int(snaps[k].attrs["step"]) > last_step]:
        del snaps[key]  # after the checkpoint, or cut short by a kill while it was written


def _complete_snapshots(snaps: h5py.Group, partial: bool = True) -> list[tuple[str, h5py.Group]]:
    """(key, group) of the snapshots of /snapshots that were written out, in step order. A process killed while
    it wrote a snapshot can leave its entry unresolvable or without its step, time or (in a ``partial`` file)
    positions: such an entry is left out (the checkpoint a run resumes from is older than it, and the resume
    deletes it). In a complete file a snapshot without positions is listed, for its reader to name."""
    out = []
    for key in snaps.keys():
        try:
            g = snaps.get(key)
        except (KeyError, OSError, RuntimeError):  # a link to an object whose header was never written
            g = None
        if isinstance(g, h5py.Group) and "step" in g.attrs and "time" in g.attrs and ("x" in g or not partial):
            out.append((key, g))
    return sorted(out, key=lambda kg: int(kg[1].attrs["step"]))


def _check_columns(what: str, cols: dict[str, np.ndarray]) -> None:
    lengths = {name: col.shape for name, col in cols.items()}
    if (
        any(col.ndim != 1 for col in cols.values())
        or len({s[0] for s in lengths.values()}) > 1
    ):
        raise ValueError(
            f"{what}: columns must be 1-D arrays of equal length, got shapes {lengths}"
        )


def write_xdmf(path) -> Path:
    """(Re)write the XDMF sidecar of an existing run file; returns the sidecar path."""
    path = Path(path)
    with h5py.File(path, "r") as f:
        text = xdmf_text(f, path.name)
    return atomic.write_text(path.with_suffix(".xdmf"), text)


def read_attr(value):
    """An HDF5 attribute as Python: a numpy scalar as a Python scalar, a 1-D array of str as a tuple of str."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray) and value.ndim == 1 and value.dtype == object:
        return tuple(v.decode() if isinstance(v, bytes) else str(v) for v in value)
    return value


def _attrs(obj) -> dict:
    return {k: read_attr(v) for k, v in obj.attrs.items()}


@dataclass
class RunData:
    """A run read back by read_run. steps (S,) int and times (S,) [s] are in step order; snapshot(i) loads
    the i-th snapshot's fields lazily from path (derived padded copies hidden, booleans restored)."""

    path: Path
    scene_toml: str
    meta: dict
    units: dict[str, str]
    steps: np.ndarray
    times: np.ndarray
    diagnostics: dict[str, np.ndarray]
    tables: dict[str, dict[str, np.ndarray]]
    _keys: list[str] = field(default_factory=list, repr=False)

    def snapshot(self, i: int) -> dict[str, np.ndarray]:
        """Fields of the i-th snapshot in step order (negative i counts from the end)."""
        with h5py.File(self.path, "r") as f:
            g = f["snapshots"][self._keys[i]]
            return {
                name: ds[()].astype(bool) if ds.attrs.get("bool", 0) else ds[()]
                for name, ds in g.items()
                if "derived_from" not in ds.attrs
            }

    def last_snapshot(self) -> dict[str, np.ndarray]:
        return self.snapshot(-1)

    def spacing(self) -> float | None:
        """Particle spacing dx [m] of the run, the one reader of it: discretisation.dx of the resolved scene
        TOML (meta 'resolved_toml', where ``awj run`` writes dx, once), else, for a file written before that,
        meta 'dx', else discretisation.dx of the scene TOML as written; None where none holds a positive
        number. (Older files also hold dx in the /kerf attrs, which is not read.)"""
        import tomllib

        def toml_dx(text):
            try:
                return tomllib.loads(text).get("discretisation", {}).get("dx")
            except (ValueError, AttributeError, TypeError):  # no text, or TOML that does not parse
                return None

        candidates = [toml_dx(self.meta.get("resolved_toml")), self.meta.get("dx"), toml_dx(self.scene_toml)]
        dx = next((v for v in candidates if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0), None)
        return None if dx is None else float(dx)


def read_run(path) -> RunData:
    """Read a run file written by RunWriter (snapshot fields are loaded lazily by RunData.snapshot)."""
    path = Path(path)
    with h5py.File(path, "r") as f:
        groups = [g for _, g in _complete_snapshots(f["snapshots"], partial=not f.attrs.get("complete", 1))]
        return RunData(
            path=path,
            scene_toml=str(f["scene"].attrs["toml"]),
            meta=_attrs(f["meta"]),
            units=_attrs(f["units"]) if "units" in f else {},
            steps=np.array([int(g.attrs["step"]) for g in groups], dtype=np.int64),
            times=np.array([float(g.attrs["time"]) for g in groups], dtype=np.float64),
            diagnostics={k: ds[()] for k, ds in f["diagnostics"].items()},
            tables={
                t: {k: ds[()] for k, ds in g.items()} for t, g in f["tables"].items()
            },
            _keys=[g.name.rsplit("/", 1)[-1] for g in groups],
        )
