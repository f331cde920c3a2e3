"""The cross-section checks of a scene (awj_jax/scene_checks.py): the inlet's and the total-Lagrangian solver's.

The refusals themselves, one per condition, are in test_inflow.py and test_total_lagrangian.py (through
``parse_scene``); here the helpers the checks and the build share."""

import pytest

from awj_jax.config import load_scene
from awj_jax.scene_checks import check_inflow, check_total_lagrangian, inflow_band, inflow_grains
from awj_jax.schema import ConfigError


def test_the_fed_jets_grains_and_band():
    scene, _ = load_scene("cutting-long")
    stream = inflow_grains(scene)
    assert len(stream) == 1 and scene.grains[stream[0]].jet == scene.inflow.jet
    (x0, y0), (x1, y1) = inflow_band(scene)
    jet = next(b for b in scene.blocks if b.name == scene.inflow.jet)
    assert (x0, x1, y1) == (jet.lower[0], jet.upper[0], scene.domain.upper[1])
    assert y1 - y0 == pytest.approx(scene.inflow.rows(scene.discretisation) * scene.discretisation.dx)
    check_inflow(scene)
    assert inflow_grains(load_scene("cutting")[0]) == []  # no inlet: no fed grains


def test_the_total_lagrangian_check_refuses_grains_and_symmetry_planes():
    check_total_lagrangian(load_scene("oscillating-plate")[0])
    with pytest.raises(ConfigError, match="total-lagrangian.*the scene has grains"):
        check_total_lagrangian(load_scene("paper-random")[0])
    with pytest.raises(ConfigError, match="total-lagrangian' does not support periodic axes or mirror planes"):
        check_total_lagrangian(load_scene("water-on-tc4")[0])
