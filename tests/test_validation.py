"""Validation cases of the core engine (the same code `awj validate` runs)."""

import pytest

from awj_jax.materials import WATER
from awj_jax.validation import markdown_table, run_case
from awj_jax.validation.water_hammer import reflected_shock_pressure


def test_hugoniot_reference_matches_reference_md():
    p, us = reflected_shock_pressure(170.0, WATER)
    assert us == pytest.approx(1946.0, abs=1.0)
    assert p == pytest.approx(330.9e6, rel=1e-3)


@pytest.mark.parametrize("speed", [170.0, 300.0])
def test_water_hammer_plateau(speed):
    r = run_case("water-hammer", [f"blocks[1].velocity=[0.0, {-speed}]"])
    print(r.summary())
    assert r.details["jet_speed_m_s"] == speed
    assert r.reference == pytest.approx(reflected_shock_pressure(speed, WATER)[0])
    assert r.passed, r.summary()


def test_taylor_green_decay():
    r = run_case("taylor-green")
    print(r.summary())
    assert r.passed, r.summary()
    assert "| taylor-green |" in markdown_table([r])
