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

import jax.numpy as jnp

from awj_jax import eos as eos_lib


def extrapolate(model, materials, parts, pairs):
    """Return (p_w, rho_w, v_noslip), each for all N rows (used on walls only).

    Shapes: (N,), (N,), (N, 2). Rows that are not walls keep their own values.
    """
    w = model.kernel_fn.w(pairs.r2, model.h)
    fluid_j = ~pairs.gather(parts.wall)
    use = pairs.mask & fluid_j & parts.wall[:, None]
    wsum = jnp.sum(jnp.where(use, w, 0.0), axis=1)
    pj = pairs.gather(parts.p)
    rhoj = pairs.gather(parts.rho)
    vj = pairs.gather(parts.v)
    ej = pairs.gather(parts.e)
    num = jnp.sum(jnp.where(use, pj * w, 0.0), axis=1)
    if model.has_gravity:
        g = jnp.asarray(model.gravity, dtype=parts.x.dtype)
        gx = jnp.sum(pairs.xij * g, axis=-1)
        num = num + jnp.sum(jnp.where(use, rhoj * gx * w, 0.0), axis=1)
    safe = jnp.where(wsum > 0.0, wsum, 1.0)
    has = wsum > 0.0
    p_w = jnp.where(has, num / safe, 0.0)
    e_w = jnp.where(has, jnp.sum(jnp.where(use, ej * w, 0.0), axis=1) / safe, 0.0)
    v_avg = jnp.sum(jnp.where(use[..., None], vj * w[..., None], 0.0), axis=1) / safe[:, None]
    v_noslip = jnp.where(has[:, None], -v_avg, 0.0)

    mat = parts.mat
    rho0 = materials.rho0[mat]
    c0 = materials.c0[mat]
    guess = rho0 * (1.0 + p_w / (rho0 * c0**2))
    rho_w = eos_lib.density_from_pressure(materials.pressure_fn(mat), p_w, e_w, guess, c0)
    iswall = parts.wall
    return (
        jnp.where(iswall, p_w, parts.p),
        jnp.where(iswall, rho_w, parts.rho),
        jnp.where(iswall[:, None], v_noslip, parts.v),
    )
