import jax
import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax.kernels import KERNELS, SUPPORT, get_kernel


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_kernel_integrates_to_one(name, x64):
    k = get_kernel(name)
    h = 0.7
    n = 801
    s = np.linspace(-SUPPORT * h, SUPPORT * h, n)
    dx = s[1] - s[0]
    gx, gy = np.meshgrid(s, s)
    w = np.asarray(k.w(jnp.asarray(gx**2 + gy**2), h))
    assert abs(w.sum() * dx * dx - 1.0) < 1e-4


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_kernel_compact_support_and_positive(name, x64):
    k = get_kernel(name)
    h = 1.3
    r = jnp.linspace(0.0, 3.0 * h, 301)
    w = np.asarray(k.w(r**2, h))
    assert np.all(w[np.asarray(r) >= SUPPORT * h] == 0.0)
    assert np.all(w[np.asarray(r) < SUPPORT * h * 0.999] > 0.0)
    assert np.all(np.diff(w) <= 1e-15)  # monotone non-increasing


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_grad_factor_matches_derivative_and_sign(name, x64):
    """F = (1/r) dW/dr from the closed form equals autodiff of W, and is < 0 inside the support."""
    k = get_kernel(name)
    h = 0.9
    r = jnp.linspace(0.05 * h, 1.98 * h, 97)
    dwdr = jax.vmap(jax.grad(lambda rr: k.w(rr**2, h)))(r)
    f = k.grad_factor(r**2, h)
    np.testing.assert_allclose(np.asarray(f * r), np.asarray(dwdr), rtol=1e-10, atol=1e-12)
    assert np.all(np.asarray(f) < 0.0)
    # finite at r = 0 (no division by zero), and so is its gradient
    assert np.isfinite(float(k.grad_factor(jnp.zeros(()), h)))
    assert np.isfinite(float(jax.grad(lambda r2: k.grad_factor(r2, h))(jnp.zeros(()))))


def test_unknown_kernel_is_a_clear_error():
    with pytest.raises(ValueError, match="allowed: cubic, wendland"):
        get_kernel("gaussian")
