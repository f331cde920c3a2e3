"""SPH smoothing kernels in two dimensions.

Each kernel has support radius ``2 h`` and exposes

* ``w(r2, h)`` -- the kernel value W(r, h) from the squared distance ``r2``;
* ``grad_factor(r2, h)`` -- F(r, h) = (1/r) dW/dr, so that
  ``grad_i W_ij = F(r_ij) * x_ij`` with ``x_ij = x_i - x_j``.

Working from r^2 and returning (1/r) dW/dr keeps both functions smooth at
r = 0 (no division by zero, finite derivatives for ``jax.grad``).

Kernels are static, hashable objects: the choice of kernel is a trace-time
fact of a scene, so only the kernel in use is compiled.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp

SUPPORT = 2.0  # support radius in units of h, for every kernel here


# r^2 / h^2 below this counts as r = 0 in W(r): W is flat there, and the floor keeps d sqrt(r^2) finite,
# so masked self/padding pairs at r = 0 do not put NaN into gradients (changes W(0) by ~1e-24).
_R2_FLOOR = 1e-24


@dataclasses.dataclass(frozen=True)
class CubicSpline:
    """Cubic B-spline (Monaghan & Lattanzio 1985), 2D normalisation.

    W = sigma * (1 - 1.5 q^2 + 0.75 q^3)  for 0 <= q < 1,
        sigma * 0.25 (2 - q)^3            for 1 <= q < 2,
    with q = r/h and sigma = 10 / (7 pi h^2)  (= 15/(7 pi h^2) * 2/3).
    """

    name: str = "cubic"

    @staticmethod
    def sigma(h):
        return 10.0 / (7.0 * math.pi * h * h)

    def w(self, r2, h):
        q = jnp.sqrt(jnp.maximum(r2, _R2_FLOOR * h * h)) / h  # floored: finite gradient at r = 0
        inner = 1.0 - 1.5 * q**2 + 0.75 * q**3
        outer = 0.25 * jnp.maximum(2.0 - q, 0.0) ** 3
        return self.sigma(h) * jnp.where(q < 1.0, inner, outer)

    def grad_factor(self, r2, h):
        # dW/dq / q : inner  -3 + 2.25 q ; outer  -0.75 (2-q)^2 / q
        q2 = jnp.maximum(r2, 0.0) / (h * h)
        q = jnp.sqrt(jnp.maximum(q2, 1e-12))
        inner = -3.0 + 2.25 * q
        outer = -0.75 * jnp.maximum(2.0 - q, 0.0) ** 2 / jnp.maximum(q, 1.0)
        return self.sigma(h) / (h * h) * jnp.where(q < 1.0, inner, outer)


@dataclasses.dataclass(frozen=True)
class WendlandC2:
    """Wendland C2 kernel, 2D (Wendland 1995; Dehnen & Aly 2012 scaling).

    W = sigma (1 - q/2)^4 (2 q + 1) for 0 <= q < 2, sigma = 7 / (4 pi h^2).
    """

    name: str = "wendland"

    @staticmethod
    def sigma(h):
        return 7.0 / (4.0 * math.pi * h * h)

    def w(self, r2, h):
        q = jnp.sqrt(jnp.maximum(r2, _R2_FLOOR * h * h)) / h  # floored: finite gradient at r = 0
        t = jnp.maximum(1.0 - 0.5 * q, 0.0)
        return self.sigma(h) * t**4 * (2.0 * q + 1.0)

    def grad_factor(self, r2, h):
        # dW/dq = -5 q (1 - q/2)^3 sigma  ->  (1/r) dW/dr = -5 sigma (1-q/2)^3 / h^2
        q = jnp.sqrt(jnp.maximum(r2, 1e-24 * h * h)) / h
        t = jnp.maximum(1.0 - 0.5 * q, 0.0)
        return -5.0 * self.sigma(h) / (h * h) * t**3


KERNELS = {"cubic": CubicSpline(), "wendland": WendlandC2()}


def get_kernel(name: str):
    """Return the kernel called ``name`` ('cubic' or 'wendland')."""
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(
            f"unknown kernel {name!r}; allowed: {', '.join(sorted(KERNELS))}"
        ) from None
