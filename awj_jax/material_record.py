"""The material record of a run file: the name and kind of each material row, indexed by ``mat``.

A run file (and a Monte Carlo file) stores, per row k of the scene's material table (the particle
field ``mat == k``), three string attributes of equal length M, so that post-processing reads what
each material is instead of re-parsing the scene or guessing from a library name::

    material_names    (M,) str  the material's name (a scene-local material may reuse a library name)
    material_kinds    (M,) str  'fluid' (strength none), 'elastic', 'plastic' (Johnson-Cook), or
                                'rigid' (a grain material no block uses: only rigid grain nodes carry it)
    material_failure  (M,) str  the material's failure model: 'none' or 'johnson-cook'

In a run file they are attrs of ``/meta`` (from run-file format 2, :data:`awj_jax.io.FORMAT_VERSION`); in
a Monte Carlo file attrs of the root. Read them with h5py as ``f["meta"].attrs["material_kinds"]``.

Files of format < 2 hold no record: :func:`guess_record` rebuilds it from the scene TOML the file stores.

JAX-free (plain Python and numpy), like :mod:`awj_jax.materials`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from awj_jax.config import Scene, parse_scene
from awj_jax.materials import Material, resolve
from awj_jax.schema import ConfigError

KINDS = ("fluid", "elastic", "plastic", "rigid")
SOLID_KINDS = ("elastic", "plastic")  # materials with strength, the ones a target is made of
UNKNOWN = "unknown"  # guess_record only: a name neither the scene nor the library defines
ATTRS = ("material_names", "material_kinds", "material_failure")


def material_kind(material: Material, rigid: bool = False) -> str:
    """Kind of ``material`` from its strength model: 'fluid' (none), 'elastic', 'plastic' (johnson-cook);
    'rigid' when only grain nodes carry it (``rigid``)."""
    if rigid:
        return "rigid"
    return {"none": "fluid", "elastic": "elastic", "johnson-cook": "plastic"}[material.strength]


@dataclasses.dataclass(frozen=True)
class MaterialRecord:
    """Name, kind and failure model of each material row (M,), indexed by the particle field ``mat``."""

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    failure: tuple[str, ...]

    def __post_init__(self):
        if not len(self.names) == len(self.kinds) == len(self.failure):
            raise ValueError(f"material record: {len(self.names)} names, {len(self.kinds)} kinds and "
                             f"{len(self.failure)} failure models (must be equal)")

    @property
    def solid(self) -> np.ndarray:
        """(M,) bool: rows of a material with strength (elastic or plastic)."""
        return np.array([k in SOLID_KINDS for k in self.kinds], bool)

    @property
    def fluid(self) -> np.ndarray:
        """(M,) bool: rows of a material without strength."""
        return np.array([k == "fluid" for k in self.kinds], bool)

    def attrs(self) -> dict[str, tuple[str, ...]]:
        """The record as HDF5 attributes (:data:`ATTRS` -> tuple of str)."""
        return dict(zip(ATTRS, (self.names, self.kinds, self.failure)))


def scene_record(scene: Scene, names: Sequence[str]) -> MaterialRecord:
    """The record of ``scene`` whose material rows are ``names`` (:func:`awj_jax.scene.material_names`):
    scene-local materials first, then the library (:func:`awj_jax.materials.resolve`)."""
    in_blocks = {b.material for b in scene.blocks}
    mats = resolve(names, scene.materials)
    return MaterialRecord(names=tuple(names), kinds=tuple(material_kind(m, m.name not in in_blocks) for m in mats),
                          failure=tuple(m.failure for m in mats))


def read_record(attrs: Mapping) -> MaterialRecord | None:
    """The record stored in ``attrs`` (a file's meta or root attrs, as h5py or :func:`awj_jax.io.read_run`
    gives them), or None when they hold none (a file of format < 2)."""
    if not all(key in attrs for key in ATTRS):
        return None
    names, kinds, failure = (tuple(str(v) for v in np.atleast_1d(attrs[key])) for key in ATTRS)
    return MaterialRecord(names=names, kinds=kinds, failure=failure)


def guess_record(scene_toml: str, names: Sequence[str]) -> MaterialRecord:
    """Fallback for files of format < 2 (no record stored): the record re-derived from the scene TOML
    the file stores, for the material rows ``names`` (its meta 'materials').

    A TOML that does not parse as a scene leaves the library alone to resolve the names; a name found in
    neither has kind and failure :data:`UNKNOWN` (not fluid, not solid)."""
    try:
        scene = parse_scene(scene_toml)
    except (ConfigError, ValueError, TypeError, KeyError):  # TOMLDecodeError is a ValueError
        scene = None
    local = scene.materials if scene is not None else ()
    in_blocks = {b.material for b in scene.blocks} if scene is not None else None
    kinds, failure = [], []
    for name in names:
        try:
            (m,) = resolve([name], local)
        except ConfigError:
            kinds.append(UNKNOWN)
            failure.append(UNKNOWN)
            continue
        kinds.append(material_kind(m, in_blocks is not None and name not in in_blocks))
        failure.append(m.failure)
    return MaterialRecord(names=tuple(names), kinds=tuple(kinds), failure=tuple(failure))
