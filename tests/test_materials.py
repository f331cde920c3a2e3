"""Material records (awj_jax/materials.py): the library, scene materials, and clear errors."""

import dataclasses

import pytest
from scenes import periodic_box_toml

from awj_jax.config import parse_scene
from awj_jax.materials import LIBRARY, TI6AL4V, WATER, Material, resolve
from awj_jax.schema import ConfigError


def _mud_box(**fields):
    """A box of the scene material 'mud' (linear EOS) with its fields changed (a value None leaves a key out)."""
    mud = {"name": '"mud"', "rho0": "1800.0", "eos": '"linear"', "c0": "300.0"} | fields
    return periodic_box_toml(material="mud") + "\n[[materials]]\n" + "".join(
        f"{k} = {v}\n" for k, v in mud.items() if v is not None)


def test_the_library_resolves_in_the_order_asked_and_every_record_is_valid():
    assert resolve(["ti6al4v", "water", "ti6al4v"]) == (TI6AL4V, WATER, TI6AL4V)
    for name, m in LIBRARY.items():
        assert m.name == name
        m.validate()  # raises on an inconsistent record


def test_an_unknown_material_names_the_known_ones():
    with pytest.raises(ConfigError, match=r"unknown material 'mud'; known materials: .*copper-ofhc.*water"):
        resolve(["water", "mud"])


def test_a_scene_material_is_found_and_one_with_a_library_name_replaces_it():
    scene = parse_scene(_mud_box() + '[[materials]]\nname = "water"\nrho0 = 1000.0\neos = "linear"\nc0 = 1480.0\n'
                        'p_background = 1.0e5\n')
    mud, water = resolve(["mud", "water"], scene.materials)
    assert (mud.rho0, mud.eos, mud.c0) == (1800.0, "linear", 300.0)
    assert water.eos == "linear" and water.p_background == 1.0e5 and water != WATER  # the scene's, not the library's
    assert resolve(["water"]) == (WATER,)  # the library itself is untouched


@pytest.mark.parametrize("fields, words", [
    ({"c0": "-3.0"}, r"materials\[0\]\.c0 = -3.0 .*must be > 0"),
    ({"jc_n": "9.0"}, r"materials\[0\]\.jc_n = 9.0"),
    ({"eos": '"ideal-gas"'}, r"materials\[0\]\.eos = 'ideal-gas'"),
    ({"c0": None}, r"c0"),
    ({"colour": '"brown"'}, r"unknown key 'colour'"),
    ({"strength": '"elastic"'}, r"material 'mud': strength = 'elastic' needs shear_modulus > 0"),
    ({"shear_modulus": "1.0e9"}, r"shear_modulus = 1000000000.0 is set but strength = 'none'"),
    ({"strength": '"johnson-cook"', "shear_modulus": "1.0e9"}, r"jc_a = 0.0 must be > 0"),
    ({"failure": '"johnson-cook"'}, r"failure = 'johnson-cook' needs strength = 'johnson-cook'"),
])
def test_bad_values_are_config_errors_that_name_the_field(fields, words):
    parse_scene(_mud_box())  # the unchanged record is fine
    with pytest.raises(ConfigError, match=words):
        parse_scene(_mud_box(**fields))


def test_derived_moduli_are_their_formulas():
    assert WATER.bulk_modulus() == pytest.approx(1000.0 * 1480.0**2, rel=1e-15)
    K, G = TI6AL4V.bulk_modulus(), TI6AL4V.shear_modulus
    assert TI6AL4V.longitudinal_speed() == pytest.approx(((K + 4 * G / 3) / 4430.0) ** 0.5, rel=1e-15)
    assert TI6AL4V.is_solid and not WATER.is_solid
    with pytest.raises(dataclasses.FrozenInstanceError):
        WATER.rho0 = 1.0
    assert isinstance(dataclasses.replace(WATER, name="w2"), Material)
