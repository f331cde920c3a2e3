"""Fixed wall particles (Adami, Hu & Adams 2012, J. Comput. Phys. 231).

Wall particles carry no dynamics of their own. Each step their pressure is
extrapolated from the surrounding fluid so that the wall pushes back with
the pressure the fluid has next to it, including hydrostatics:

    p_w = [ sum_f p_f W_wf + (g - a_w) . sum_f rho_f x_wf W_wf ] / sum_f W_wf

(a_w = 0 for a fixed wall; the node acceleration for a rigid grain's
nodes, which are moving boundaries of the same kind), and their density follows from inverting the
fluid's equation of state at p_w. The no-slip velocity used by the viscous
term is v_w* = 2 v_w - sum_f v_f W_wf / sum_f W_wf (v_w = 0 on a fixed wall).

Several layers of wall particles (at least the kernel support) keep the
fluid from leaking through.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from awj_jax import eos as eos_lib


def shepard(model, parts, pairs, fluid=None, accel=None, gravity=None):
    """Row-local sums for boundary rows: (p_w, e_w, -v_avg_x, -v_avg_y, rho_avg), each (B,).

    Boundary rows are walls and rigid nodes (``Particles.boundary``); they
    extrapolate from the particles that are not boundaries. ``fluid`` (N,)
    bool, if given, restricts rigid nodes to fluid partners (a grain meets
    the target through the contact force only). ``accel`` (N, 2) is the
    acceleration a_w of moving boundary rows (rigid nodes), ``gravity`` (2,) the body acceleration
    [m/s^2] (None: none). rho_avg = sum_f rho_f W_wf / sum_f W_wf only starts the inversion of the EOS
    at p_w (:func:`apply`). Rows that are not boundaries, or boundaries with nothing in reach, get zeros.
    """
    boundary = parts.boundary
    w = model.kernel_fn.w(pairs.r2, model.h)
    use = pairs.mask & ~pairs.gather(boundary) & pairs.own(boundary)[:, None]
    if fluid is not None:
        use = use & (pairs.gather(fluid) | ~pairs.own(parts.rigid)[:, None])
    w = jnp.where(use, w, 0.0)
    wsum = jnp.sum(w, axis=1)
    num = jnp.sum(pairs.gather(parts.p) * w, axis=1)
    if gravity is not None or accel is not None:
        gx, gy = (0.0, 0.0) if gravity is None else (gravity[0], gravity[1])
        if accel is not None:
            gx = gx - pairs.own(accel[:, 0])[:, None]
            gy = gy - pairs.own(accel[:, 1])[:, None]
        num = num + jnp.sum(pairs.gather(parts.rho) * (gx * pairs.dx + gy * pairs.dy) * w, axis=1)
    has = wsum > 0.0
    inv = jnp.where(has, 1.0 / jnp.where(has, wsum, 1.0), 0.0)
    return (num * inv,
            jnp.sum(pairs.gather(parts.e) * w, axis=1) * inv,
            -jnp.sum(pairs.gather(parts.v[:, 0]) * w, axis=1) * inv,
            -jnp.sum(pairs.gather(parts.v[:, 1]) * w, axis=1) * inv,
            jnp.sum(pairs.gather(parts.rho) * w, axis=1) * inv)


def apply(kinds, materials, parts, p_w, e_w, vx, vy, rho_avg):
    """Boundary particles with their extrapolated pressure and EOS-consistent density (kinds: Model.kinds).

    The density inverts the row's EOS at p_w (:func:`~awj_jax.eos.density_from_pressure`), started
    from rho_avg where the row has fluid in reach (rho_avg > 0).

    Returns (Particles, v_noslip (N, 2)) with v_noslip = 2 v_w - v_avg on boundary rows
    (v_w = 0 on fixed walls); other rows are unchanged.
    """
    mat = parts.mat
    rho0 = materials.rho0[mat]
    c0 = materials.c0[mat]
    guess = jnp.where(rho_avg > 0.0, rho_avg, rho0)
    rho_w = eos_lib.density_from_pressure(materials.pressure_fn(kinds, mat), p_w, e_w, rho0, c0, guess)
    bnd = parts.boundary
    v_noslip = jnp.where(bnd[:, None], 2.0 * parts.v + jnp.stack([vx, vy], axis=-1), parts.v)
    parts = dataclasses.replace(parts, p=jnp.where(bnd, p_w, parts.p), rho=jnp.where(bnd, rho_w, parts.rho))
    return parts, v_noslip
