"""Balsara limiter of the artificial viscosity (numerics.av_switch, physics/balsara.py): it keeps the
viscosity in compression and removes it from shearing flow, on prescribed periodic fields."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import box

from awj_jax.integrate import compute_rates
from awj_jax.pytree import replace
from awj_jax.schema import ConfigError

N, DX, U = 24, 1.0e-4, 20.0  # a 24 x 24 periodic water box and a 20 m/s velocity amplitude


def _dissipation(switch, field):
    """Total artificial-viscosity heating sum_i m_i de_i [W/m] of a sine velocity field."""
    _, prep = box(n=N, dx=DX, overrides=[f"numerics.av_switch={switch}"])
    p = prep.built.particles
    x = np.asarray(p.x)
    k = 2 * np.pi / (N * DX)
    if field == "compression":  # v_x = U sin(k x): curl 0
        v = np.c_[U * np.sin(k * x[:, 0]), 0 * x[:, 0]]
    else:  # shear v_x = U sin(k y): div 0
        v = np.c_[U * np.sin(k * x[:, 1]), 0 * x[:, 0]]
    p = replace(p, v=jnp.asarray(v))
    nbrs = prep.built.model.search.allocate(p.x)
    r, _ = compute_rates(prep.built.model, prep.built.params, p, nbrs.idx)
    return float(np.sum(np.asarray(p.mass) * np.asarray(r.de)))


def test_balsara_keeps_compression_and_drops_shear(x64):
    comp = _dissipation("balsara", "compression") / _dissipation("none", "compression")
    shear = _dissipation("balsara", "shear") / _dissipation("none", "shear")
    print(f"AV heating with the Balsara factor / without: compression {comp:.3f}, shear {shear:.2e}")
    assert _dissipation("none", "shear") > 0.0  # Monaghan's term alone does heat a shear flow
    assert comp > 0.8
    assert shear < 1e-3


def test_av_switch_name_is_checked():
    with pytest.raises(ConfigError, match="av_switch"):
        box(n=8, overrides=["numerics.av_switch=monaghan"])
