"""Material records (data, not code) and their stacked per-scene table.

A :class:`Material` is a validated, frozen record of constants in SI units.
The built-in library holds the seed paper's water; later modules add solids
(Ti-6Al-4V, copper, steel, garnet) by adding fields and records, never code
branches. A scene may define its own materials in TOML ``[[materials]]``
tables with the same keys; a scene material with a library name replaces the
library record for that scene.

:class:`MaterialTable` stacks the materials used by a scene into arrays of
shape (M,) so per-particle constants are a gather by material id, and records
statically which equations of state occur, so only those are compiled.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import jax.numpy as jnp
import numpy as np

from awj_jax import eos as eos_lib
from awj_jax.pytree import pytree_dataclass, static_field
from awj_jax.schema import ConfigError, spec

EOS_KINDS = ("mie-gruneisen", "tait", "linear")


@dataclasses.dataclass(frozen=True)
class Material:
    """Constants of one material. SI units."""

    name: str = spec(doc="material name, referenced by blocks")
    rho0: float = spec(doc="reference density", units="kg/m^3", min=0.0, min_exclusive=True)
    eos: Literal["mie-gruneisen", "tait", "linear"] = spec(doc="equation of state")
    c0: float = spec(doc="bulk sound speed C0", units="m/s", min=0.0, min_exclusive=True)
    gamma0: float = spec(0.0, doc="Grueneisen gamma0", min=0.0, max=10.0)
    a: float = spec(0.0, doc="first-order volume correction to gamma0", min=-10.0, max=10.0)
    s1: float = spec(0.0, doc="Us-up slope S1", min=0.0, max=10.0)
    s2: float = spec(0.0, doc="Us-up coefficient S2", min=-20.0, max=20.0)
    s3: float = spec(0.0, doc="Us-up coefficient S3", min=-20.0, max=20.0)
    tait_gamma: float = spec(7.0, doc="Tait exponent", min=1.0, max=20.0)
    p_background: float = spec(0.0, doc="background pressure (Tait/linear)", units="Pa")
    p_min: float = spec(-1.0e30, doc="pressure floor (cavitation / spall)", units="Pa")
    viscosity: float = spec(0.0, doc="dynamic viscosity", units="Pa s", min=0.0)
    source: str = spec("", doc="where the constants come from")


WATER = Material(
    name="water",
    rho0=1000.0,
    eos="mie-gruneisen",
    c0=1480.0,
    gamma0=0.5,
    a=0.0,
    s1=2.56,
    s2=1.986,
    s3=1.2268,
    # Cavitation: liquid water cannot hold much tension at AWJ time scales;
    # -0.1 MPa gauge (about vapour pressure at 1 atm) is the usual floor.
    p_min=-1.0e5,
    viscosity=1.0e-3,
    source="Feng et al. 2021 Table 1 (Mie-Grueneisen, cubic Us-up); viscosity 1 mPa s at 20 C",
)

LIBRARY: dict[str, Material] = {m.name: m for m in (WATER,)}


def resolve(names, scene_materials=()) -> tuple[Material, ...]:
    """Materials for ``names`` (in order), scene definitions first, then library."""
    local = {m.name: m for m in scene_materials}
    out = []
    for n in names:
        if n in local:
            out.append(local[n])
        elif n in LIBRARY:
            out.append(LIBRARY[n])
        else:
            known = sorted(set(local) | set(LIBRARY))
            raise ConfigError(f"unknown material {n!r}; known materials: {', '.join(known)}")
    return tuple(out)


@pytree_dataclass
class MaterialTable:
    """Materials of a scene stacked into arrays of shape (M,).

    ``eos_kinds`` is static: the set of equations of state that occur, so the
    compiled step evaluates only those.
    """

    rho0: jnp.ndarray
    c0: jnp.ndarray
    gamma0: jnp.ndarray
    a: jnp.ndarray
    s1: jnp.ndarray
    s2: jnp.ndarray
    s3: jnp.ndarray
    tait_gamma: jnp.ndarray
    p_background: jnp.ndarray
    p_min: jnp.ndarray
    viscosity: jnp.ndarray
    eos_id: jnp.ndarray  # (M,) int32 index into EOS_KINDS
    names: tuple = static_field()
    eos_kinds: tuple = static_field()

    @classmethod
    def build(cls, materials, dtype) -> MaterialTable:
        def col(attr):
            return jnp.asarray(np.array([getattr(m, attr) for m in materials]), dtype=dtype)

        kinds = tuple(k for k in EOS_KINDS if any(m.eos == k for m in materials))
        return cls(
            rho0=col("rho0"),
            c0=col("c0"),
            gamma0=col("gamma0"),
            a=col("a"),
            s1=col("s1"),
            s2=col("s2"),
            s3=col("s3"),
            tait_gamma=col("tait_gamma"),
            p_background=col("p_background"),
            p_min=col("p_min"),
            viscosity=col("viscosity"),
            eos_id=jnp.asarray([EOS_KINDS.index(m.eos) for m in materials], dtype=jnp.int32),
            names=tuple(m.name for m in materials),
            eos_kinds=kinds,
        )

    def pressure_fn(self, mat):
        """Return ``f(rho, e) -> p`` for particles of material ids ``mat`` (N,)."""
        g = {f: getattr(self, f)[mat] for f in (
            "rho0", "c0", "gamma0", "a", "s1", "s2", "s3", "tait_gamma", "p_background", "p_min")}
        eos_id = self.eos_id[mat]
        kinds = self.eos_kinds

        def f(rho, e):
            parts = []
            for kind in kinds:
                if kind == "mie-gruneisen":
                    p = eos_lib.mie_gruneisen(rho, e, g["rho0"], g["c0"], g["gamma0"], g["a"],
                                              g["s1"], g["s2"], g["s3"], g["p_min"])
                elif kind == "tait":
                    p = eos_lib.tait(rho, g["rho0"], g["c0"], g["tait_gamma"], g["p_background"], g["p_min"])
                else:
                    p = eos_lib.linear(rho, g["rho0"], g["c0"], g["p_background"], g["p_min"])
                parts.append((EOS_KINDS.index(kind), p))
            out = parts[0][1]
            for kid, p in parts[1:]:
                out = jnp.where(eos_id == kid, p, out)
            return out

        return f

    def pressure_and_sound_speed(self, mat, rho, e):
        """(p, c), each (N,), for particles of material ``mat``."""
        c_floor = 0.1 * self.c0[mat]
        return eos_lib.pressure_and_sound_speed(self.pressure_fn(mat), rho, e, c_floor)

