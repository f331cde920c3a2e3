"""The traced material table (awj_jax/material_table.py): columns, the kinds it reads, stand-ins, per-row EOS."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax.material_table import COLUMNS, NO_FAILURE, NO_YIELD, MaterialTable
from awj_jax.materials import GARNET, TI6AL4V, WATER, Material
from awj_jax.model import MaterialKinds

MUD = Material(name="mud", rho0=1800.0, eos="linear", c0=300.0, p_background=1.0e5)


def test_every_numeric_field_of_material_is_a_traced_column(x64):
    numeric = {f.name for f in dataclasses.fields(Material) if isinstance(getattr(WATER, f.name), float)}
    assert set(COLUMNS) == numeric
    table = MaterialTable.build((WATER, TI6AL4V), jnp.float64)
    leaves = jax.tree_util.tree_leaves(table)
    assert len(leaves) == len(COLUMNS) and all(a.shape == (2,) for a in leaves)
    for c in COLUMNS:
        np.testing.assert_array_equal(np.asarray(getattr(table, c)), [getattr(WATER, c), getattr(TI6AL4V, c)])


def test_kinds_are_static_and_the_table_holds_numbers_and_names():
    mats = (WATER, TI6AL4V, GARNET, MUD)
    table, kinds = MaterialTable.build(mats, jnp.float32), MaterialKinds.of(mats)
    assert table.names == ("water", "ti6al4v", "garnet", "mud")
    assert kinds.solid == (False, True, True, False) and kinds.plastic == (False, True, False, False)
    assert kinds.failing == (False, True, False, False)
    assert kinds.eos_kinds == ("mie-gruneisen", "linear") and kinds.count == 4
    assert kinds.has_solids and kinds.has_plasticity and kinds.has_failure
    np.testing.assert_array_equal(np.asarray(kinds.is_solid(jnp.asarray([3, 1, 0, 2]))), [False, True, False, True])
    hash(kinds)  # closed over by jit with the Model
    # nothing of what compiles is left on the traced table: its static part is the names alone
    assert not hasattr(table, "solid") and not hasattr(table, "eos_kinds")
    assert table.index("garnet") == 2
    with pytest.raises(KeyError, match="its materials: water, ti6al4v, garnet, mud"):
        table.index("copper-ofhc")


def test_stand_ins_are_finite_and_solids_read_their_own_constants(x64):
    mats = (WATER, TI6AL4V, GARNET)
    table, kinds = MaterialTable.build(mats, jnp.float64), MaterialKinds.of(mats)
    jc, dmg = table.jc(kinds), table.damage(kinds)
    assert float(jc.A[0]) == NO_YIELD and float(jc.A[2]) == NO_YIELD  # water and elastic garnet never yield
    assert float(jc.A[1]) == TI6AL4V.jc_a and float(jc.n[1]) == TI6AL4V.jc_n
    assert float(jc.G[0]) == 1.0 and float(jc.G[2]) == GARNET.shear_modulus
    assert float(dmg.D1[0]) == NO_FAILURE and float(dmg.D1[1]) == TI6AL4V.jc_d1
    for rec in (jc, dmg):
        assert all(np.all(np.isfinite(np.asarray(a))) for a in jax.tree_util.tree_leaves(rec))
    assert float(jc.T_melt[0]) > float(jc.T_room[0])  # no 0/0 in the homologous temperature


def test_a_mixed_table_gives_each_row_its_own_equation_of_state(x64):
    both, kinds = MaterialTable.build((WATER, MUD), jnp.float64), MaterialKinds.of((WATER, MUD))
    rho = jnp.asarray([1010.0, 990.0, 1818.0, 1782.0])
    e = jnp.asarray([1.0e3, 0.0, 0.0, 0.0])
    mat = jnp.asarray([0, 0, 1, 1])
    p, c = both.pressure_and_sound_speed(kinds, mat, rho, e)
    pw, cw = MaterialTable.build((WATER,), jnp.float64).pressure_and_sound_speed(
        MaterialKinds.of((WATER,)), jnp.zeros(2, int), rho[:2], e[:2])
    np.testing.assert_allclose(np.asarray(p[:2]), np.asarray(pw), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(c[:2]), np.asarray(cw), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(p[2:]), 300.0**2 * (np.asarray(rho[2:]) - 1800.0) + 1.0e5, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(c[2:]), 300.0, rtol=1e-12)


def test_a_solid_sound_speed_is_the_longitudinal_one(x64):
    table = MaterialTable.build((TI6AL4V,), jnp.float64)
    _, c = table.pressure_and_sound_speed(MaterialKinds.of((TI6AL4V,)), jnp.zeros(1, int),
                                          jnp.asarray([TI6AL4V.rho0]), jnp.zeros(1))
    assert float(c[0]) == pytest.approx(TI6AL4V.longitudinal_speed(), rel=1e-12)
