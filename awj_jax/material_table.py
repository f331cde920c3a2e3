"""The materials of a scene stacked into traced arrays: the table the compiled step reads.

:class:`MaterialTable` holds every constant of the scene's M materials as an array of shape (M,), one
leaf per constant, named as the :class:`~awj_jax.materials.Material` field it comes from (so a fit names
``materials.<name>.jc_a``). Per-particle constants are a gather by material id (``Particles.mat``).
What the step compiles is static and lives in the :class:`~awj_jax.model.Model`, not here:
:class:`~awj_jax.model.MaterialKinds` (``Model.kinds``) says which equation of state each material has and which have
strength, plasticity and failure (tuples of Python values, part of the compiled program). The table holds
the numbers only, all traced: changing one does not recompile, and the step can be differentiated with
respect to any of them. Its methods that depend on the kinds take them as their first argument.

Each constant is held once. The Johnson-Cook strength and damage records of
:mod:`awj_jax.physics.strength` and :mod:`awj_jax.physics.damage` are views built from the flat columns
(:attr:`MaterialTable.jc`, :attr:`MaterialTable.damage`): the shear modulus G, rho0, the reference rate and
the temperatures are the same leaves as the EOS and elastic constants.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax import eos as eos_lib
from awj_jax.materials import EOS_KINDS, Material
from awj_jax.model import MaterialKinds
from awj_jax.physics.damage import JohnsonCookDamageParams
from awj_jax.physics.strength import JohnsonCookParams
from awj_jax.pytree import pytree_dataclass, static_field

NO_YIELD = 1.0e30  # Johnson-Cook A [Pa] seen by materials without plasticity: never yields
NO_FAILURE = 1.0e30  # Johnson-Cook D1 seen by materials without failure: never fails

# The traced columns: every numeric field of Material.
COLUMNS = tuple(f.name for f in dataclasses.fields(Material) if f.type in ("float", float))


@pytree_dataclass
class MaterialTable:
    """Materials of a scene as (M,) arrays, in the order of ``Particles.mat``.

    Traced leaves (SI units, see :class:`~awj_jax.materials.Material` for each): rho0, c0, gamma0, a, s1,
    s2, s3, tait_gamma, p_background, p_min, viscosity, shear_modulus, jc_a, jc_b, jc_n, jc_c, jc_m,
    eps_dot0, t_room, t_melt, cp, taylor_quinney, jc_d1 .. jc_d5.

    Static: names (M,), the labels a parameter path uses (``materials.<name>.<field>``). What each
    material compiles is :class:`~awj_jax.model.MaterialKinds`.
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
    shear_modulus: jnp.ndarray
    jc_a: jnp.ndarray
    jc_b: jnp.ndarray
    jc_n: jnp.ndarray
    jc_c: jnp.ndarray
    jc_m: jnp.ndarray
    eps_dot0: jnp.ndarray
    t_room: jnp.ndarray
    t_melt: jnp.ndarray
    cp: jnp.ndarray
    taylor_quinney: jnp.ndarray
    jc_d1: jnp.ndarray
    jc_d2: jnp.ndarray
    jc_d3: jnp.ndarray
    jc_d4: jnp.ndarray
    jc_d5: jnp.ndarray
    names: tuple = static_field()

    @classmethod
    def build(cls, materials: tuple[Material, ...], dtype) -> MaterialTable:
        """Stack ``materials`` (in ``Particles.mat`` order) into a table of ``dtype`` arrays."""
        cols = {c: jax.device_put(np.array([getattr(m, c) for m in materials], float).astype(np.dtype(dtype)))
                for c in COLUMNS}  # cast on the host and copied: no one-operation program
        return cls(**cols, names=tuple(m.name for m in materials))

    def index(self, name: str) -> int:
        """Row of material ``name``; KeyError naming the scene's materials otherwise."""
        if name not in self.names:
            raise KeyError(f"material {name!r} is not in this scene (its materials: {', '.join(self.names)})")
        return self.names.index(name)

    def _mask(self, flags):
        return jnp.asarray(np.asarray(flags, bool))

    def jc(self, kinds: MaterialKinds) -> JohnsonCookParams:
        """Strength constants (M,) as :class:`JohnsonCookParams`; A = NO_YIELD where a material is not plastic.

        Rows of materials without plasticity get harmless stand-ins (B = C = 0, n = m = 1, eps_dot0 = cp = 1,
        T_melt = T_room + 1, no heating, and G = 1 for fluids): the return runs over every row and its results
        are masked, and a fluid's G = 0 or eps_dot0 = 0 would make 0/0 whose NaN derivative leaks through the
        mask (a masked NaN still poisons a gradient). The solid rows read their own leaves.
        """
        on, solid = self._mask(kinds.plastic), self._mask(kinds.solid)

        def own(leaf, stand_in):
            return jnp.where(on, leaf, stand_in)

        return JohnsonCookParams(
            G=jnp.where(solid, self.shear_modulus, 1.0), A=own(self.jc_a, NO_YIELD), B=own(self.jc_b, 0.0),
            n=own(self.jc_n, 1.0), C=own(self.jc_c, 0.0), m=own(self.jc_m, 1.0), eps_dot0=own(self.eps_dot0, 1.0),
            T_room=self.t_room, T_melt=own(self.t_melt, self.t_room + 1.0), cp=own(self.cp, 1.0), rho0=self.rho0,
            taylor_quinney=own(self.taylor_quinney, 0.0))

    def damage(self, kinds: MaterialKinds) -> JohnsonCookDamageParams:
        """Failure constants (M,); D1 = NO_FAILURE, D2..D5 = 0, eps_dot0 = 1 and T_melt = T_room + 1 where a
        material has no failure model (finite stand-ins, as in :attr:`jc`)."""
        on = self._mask(kinds.failing)
        return JohnsonCookDamageParams(
            D1=jnp.where(on, self.jc_d1, NO_FAILURE), D2=jnp.where(on, self.jc_d2, 0.0),
            D3=jnp.where(on, self.jc_d3, 0.0), D4=jnp.where(on, self.jc_d4, 0.0),
            D5=jnp.where(on, self.jc_d5, 0.0), eps_dot0=jnp.where(on, self.eps_dot0, 1.0), T_room=self.t_room,
            T_melt=jnp.where(on, self.t_melt, self.t_room + 1.0))

    def pressure_fn(self, kinds: MaterialKinds, mat):
        """Return ``f(rho, e) -> p`` for particles of material ids ``mat`` (N,)."""
        g = {f: getattr(self, f)[mat] for f in (
            "rho0", "c0", "gamma0", "a", "s1", "s2", "s3", "tait_gamma", "p_background", "p_min")}
        eos_kinds = kinds.eos_kinds
        eos_id = jnp.asarray(kinds.eos_id, jnp.int32)[mat] if len(eos_kinds) > 1 else None

        def f(rho, e):
            out = None
            for kind in eos_kinds:
                if kind == "mie-gruneisen":
                    p = eos_lib.mie_gruneisen(rho, e, g["rho0"], g["c0"], g["gamma0"], g["a"],
                                              g["s1"], g["s2"], g["s3"], g["p_min"])
                elif kind == "tait":
                    p = eos_lib.tait(rho, g["rho0"], g["c0"], g["tait_gamma"], g["p_background"], g["p_min"])
                else:
                    p = eos_lib.linear(rho, g["rho0"], g["c0"], g["p_background"], g["p_min"])
                out = p if out is None else jnp.where(eos_id == EOS_KINDS.index(kind), p, out)
            return out

        return f

    def pressure_and_sound_speed(self, kinds: MaterialKinds, mat, rho, e):
        """(p, c), each (N,), for particles of material ``mat``.

        For solids c is the longitudinal speed, c^2 = c_bulk^2 + 4 G / (3 rho), which bounds the
        time step and scales the artificial viscosity.
        """
        c_floor = 0.1 * self.c0[mat]
        p, c = eos_lib.pressure_and_sound_speed(self.pressure_fn(kinds, mat), rho, e, c_floor)
        if kinds.has_solids:
            c = jnp.sqrt(c * c + (4.0 / 3.0) * self.shear_modulus[mat] / rho)
        return p, c
