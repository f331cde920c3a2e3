"""Gradient-safe functions (awj_jax/safe_math.py): the plain values away from 0, finite gradients at it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax.safe_math import safe_norm, safe_pow, safe_sqrt


def test_values_are_the_plain_functions_where_those_are_defined(x64):
    x = jnp.asarray([1e-12, 0.3, 2.0, 7.5])
    np.testing.assert_allclose(np.asarray(safe_pow(x, 0.31)), np.asarray(x) ** 0.31, rtol=1e-15)
    np.testing.assert_allclose(np.asarray(safe_sqrt(x)), np.sqrt(np.asarray(x)), rtol=1e-15)
    v = jnp.asarray([[3.0, 4.0], [0.0, 0.0], [-1.0, 1.0]])
    np.testing.assert_allclose(np.asarray(safe_norm(v)), [5.0, 0.0, 2**0.5], rtol=1e-15)
    assert float(safe_pow(0.0, 0.5)) == 0.0 and float(safe_sqrt(0.0)) == 0.0


@pytest.mark.parametrize("f", [lambda x: safe_pow(x, 0.31), safe_sqrt, lambda x: safe_norm(jnp.stack([x, x]))],
                         ids=["pow", "sqrt", "norm"])
def test_gradients_at_zero_are_zero_not_nan(x64, f):
    assert float(jax.grad(f)(0.0)) == 0.0
    g = float(jax.grad(f)(0.25))
    assert np.isfinite(g) and g > 0.0


def test_the_exponent_gradient_at_zero_is_zero(x64):
    """d/dp x^p = x^p ln x -> 0 as x -> 0+: the guarded form gives 0, not 0 x (-inf) = nan."""
    assert float(jax.grad(lambda p: safe_pow(0.0, p))(0.5)) == 0.0
    assert float(jax.grad(lambda p: safe_pow(2.0, p))(0.5)) == pytest.approx(2**0.5 * np.log(2.0), rel=1e-14)
