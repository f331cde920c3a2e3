"""Fixed wall particles (Adami, Hu & Adams 2012, J. Comput. Phys. 231).

Wall particles carry no dynamics of their own. Each step their pressure is
extrapolated from the surrounding fluid so that the wall pushes back with
the pressure the fluid has next to it, including hydrostatics:

    p_w = [ sum_f p_f W_wf + (g - a_w) . sum_f rho_f x_wf W_wf ] / sum_f W_wf

(a_w = 0 for a fixed wall), and their density follows from inverting the
fluid's equation of state at p_w. The no-slip velocity used by the viscous
term is v_w* = 2 v_w - sum_f v_f W_wf / sum_f W_wf (v_w = 0).

Several layers of wall particles (at least the kernel support) keep the
fluid from leaking through.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from awj_jax import eos as eos_lib


def shepard(model, parts, pairs):
    """Row-local sums for wall rows: (p_w, e_w, v_noslip_x, v_noslip_y), each (B,).

    Rows that are not walls, or walls with no fluid in reach, get zeros.
    """
    w = model.kernel_fn.w(pairs.r2, model.h)
    use = pairs.mask & ~pairs.gather(parts.wall) & pairs.own(parts.wall)[:, None]
    w = jnp.where(use, w, 0.0)
    wsum = jnp.sum(w, axis=1)
    num = jnp.sum(pairs.gather(parts.p) * w, axis=1)
    if model.has_gravity:
        gx, gy = model.gravity
        num = num + jnp.sum(pairs.gather(parts.rho) * (gx * pairs.dx + gy * pairs.dy) * w, axis=1)
    has = wsum > 0.0
    inv = jnp.where(has, 1.0 / jnp.where(has, wsum, 1.0), 0.0)
    return (num * inv,
            jnp.sum(pairs.gather(parts.e) * w, axis=1) * inv,
            -jnp.sum(pairs.gather(parts.v[:, 0]) * w, axis=1) * inv,
            -jnp.sum(pairs.gather(parts.v[:, 1]) * w, axis=1) * inv)


def apply(materials, parts, p_w, e_w, vx, vy):
    """Wall particles with their extrapolated pressure and EOS-consistent density.

    Returns (Particles, v_noslip (N, 2)); rows that are not walls are unchanged.
    """
    mat = parts.mat
    rho0 = materials.rho0[mat]
    c0 = materials.c0[mat]
    guess = rho0 * (1.0 + p_w / (rho0 * c0**2))
    rho_w = eos_lib.density_from_pressure(materials.pressure_fn(mat), p_w, e_w, guess, c0)
    iswall = parts.wall
    v_noslip = jnp.where(iswall[:, None], jnp.stack([vx, vy], axis=-1), parts.v)
    parts = dataclasses.replace(parts, p=jnp.where(iswall, p_w, parts.p), rho=jnp.where(iswall, rho_w, parts.rho))
    return parts, v_noslip
