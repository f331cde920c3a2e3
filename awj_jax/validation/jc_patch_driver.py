"""Driver of the jc-patch cases: a homogeneous patch moved by a prescribed affine motion through the SPH code.

The momentum equation is replaced by the prescribed affine motion x(t) = x_c + F(t) (X - x_c) about the
patch centre x_c, F = exp(L t) (diag(1, exp(-r t)) and [[1, g t], [0, 1]]), with v = L (x - x_c) on every
particle. Everything else is the SPH code path of :func:`awj_jax.integrate.step`: per step,

  S, rho, e  += dt/2 * old rates                     (first half kick, integrate.kick)
  x, v        = affine motion at t^{n+1}              (instead of the drift with v^{n+1/2})
  predicted   = second half kick with the old rates, then solid.cap_to_yield
  rates       = physics.fluid.rates(predicted)        (SPH velocity gradient -> Jaumann rate dS)
  S, rho, e   = half state + dt/2 * new rates, p and c from the EOS
  S, eps_p, T = solid.end_of_step (exact JC radial return with adiabatic heating)

in one jit-compiled ``lax.scan`` over the deformation gradients of the steps (:func:`drive`); the kicks
are :func:`awj_jax.integrate.kick` with the prescribed velocity kept. No wave travels (the velocity is
imposed), so the step is not CFL-limited and the steps are equal, dt = t_end / steps. The neighbour
list is computed once from the known motion: every pair that comes within the kernel support at
some step (:func:`path_neighbours`); pairs outside the support add exactly zero to every SPH sum,
so this is the list a search would give, without a search in the scan.

The scan is not :func:`awj_jax.time_loop.scan_steps`: it steps Particles and Rates (no SimState, no time
step control, no t_end to clip to), is fed one imposed F per step and carries no neighbour list.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from awj_jax import integrate
from awj_jax.physics import fluid
from awj_jax.physics import solid as solid_lib
from awj_jax.physics.strength import von_mises
from awj_jax.pytree import replace


def velocity_gradient(kind: str, rate: float) -> np.ndarray:
    """In-plane velocity gradient L[i, j] = dv_i/dx_j (2, 2) [1/s] of the drive."""
    if kind == "uniaxial":
        return np.array([[0.0, 0.0], [0.0, -rate]])
    return np.array([[0.0, rate], [0.0, 0.0]])


def deformation_gradient(kind: str, rate: float, t) -> np.ndarray:
    """F(t) = exp(L t), shape t.shape + (2, 2), closed form for the two drives."""
    t = np.asarray(t, dtype=np.float64)
    F = np.zeros(t.shape + (2, 2))
    F[..., 0, 0] = 1.0
    if kind == "uniaxial":
        F[..., 1, 1] = np.exp(-rate * t)
    else:
        F[..., 0, 1] = rate * t
        F[..., 1, 1] = 1.0
    return F


def _kick(parts, rates, half_dt):
    """rho, e and S advanced by half_dt with ``rates`` on moving particles (:func:`awj_jax.integrate.kick`);
    the velocity stays the prescribed one."""
    return replace(integrate.kick(parts, rates, half_dt), v=parts.v)


def _interior_stats(parts, interior):
    """Per-step record over the interior particles (mask ``interior`` (N,) bool): means and spread."""
    sol = parts.solid
    w = interior.astype(parts.rho.dtype)
    count = jnp.sum(w)

    def mean(a):
        return jnp.sum(w * a) / count

    S = sol.S
    seq = von_mises(S)
    big = jnp.asarray(jnp.inf, seq.dtype)
    return {"S": jnp.stack([mean(S[:, k]) for k in range(4)]), "seq": mean(seq),
            "seq_min": jnp.min(jnp.where(interior, seq, big)), "seq_max": jnp.max(jnp.where(interior, seq, -big)),
            "eps_p": mean(sol.eps_p), "T": mean(sol.T), "rho": mean(parts.rho),
            "n_failed": jnp.sum(sol.failed.astype(jnp.int32))}


@functools.partial(jax.jit, static_argnums=0)
def drive(model, params, parts, idx, L, F_seq, X, centre, dt, interior):
    """Run the driven patch through ``F_seq`` (n, 2, 2): one step per deformation gradient.

    parts: Particles at t = 0 (any velocity); idx (N, K) Dense neighbour index valid along the whole
    path (:func:`path_neighbours`); L (2, 2) [1/s]; X (N, 2) [m] initial positions relative to
    ``centre`` (2,) [m] (state frame); dt [s]; interior (N,) bool.
    Returns (Particles at t_end, dict of per-step arrays of the interior).
    """
    L = L.astype(parts.x.dtype)

    def motion(F):
        d = X @ F.T
        return centre + d, d @ L.T  # x = x_c + F X, v = L (x - x_c)

    x0, v0 = motion(jnp.eye(2, dtype=X.dtype))
    materials = params.materials
    rates, parts = fluid.rates(model, params, replace(parts, x=x0, v=v0), idx)

    def body(carry, F):
        parts, rates = carry
        half = _kick(parts, rates, 0.5 * dt)
        x, v = motion(F)
        half = replace(half, x=x, v=v)
        predicted = _kick(half, rates, 0.5 * dt)
        if model.plasticity:
            predicted = solid_lib.cap_to_yield(model.kinds, materials, predicted)
        rates, _ = fluid.rates(model, params, predicted, idx)
        parts = _kick(half, rates, 0.5 * dt)
        p, c = materials.pressure_and_sound_speed(model.kinds, parts.mat, parts.rho, parts.e)
        parts = solid_lib.end_of_step(model, materials, replace(parts, p=p, c=c), dt)
        return (parts, rates), _interior_stats(parts, interior)

    (parts, _), hist = jax.lax.scan(body, (parts, rates), F_seq)
    return parts, hist


def path_neighbours(X, F_seq, cutoff, width_multiple=16):
    """Dense neighbour index (N, K) holding every pair that comes within ``cutoff`` at some step.

    X (N, 2) reference positions [m]; F_seq (n, 2, 2) deformation gradients along the path. Pairs
    beyond the kernel support contribute exactly zero to every SPH sum (their kernel and gradient
    vanish), so this one list serves the whole run and the scan needs no neighbour search. Padding
    entries hold N; K is rounded up to ``width_multiple`` (cases with the same K share one compile).
    """
    from scipy.spatial import cKDTree

    n = len(X)
    s_min = np.linalg.svd(F_seq, compute_uv=False).min()  # |F dX| >= s_min |dX|
    cand = cKDTree(X).query_pairs(cutoff / s_min * (1.0 + 1e-9), output_type="ndarray")
    d = X[cand[:, 0]] - X[cand[:, 1]]
    r2 = np.full(len(cand), np.inf)
    for F in F_seq:
        r2 = np.minimum(r2, np.sum((d @ F.T) ** 2, axis=1))
    cand = cand[r2 < cutoff**2]
    pairs = np.concatenate([cand, cand[:, ::-1]])
    counts = np.bincount(pairs[:, 0], minlength=n)
    k = max(int(counts.max()), 1)
    k = -(-k // width_multiple) * width_multiple
    idx = np.full((n, k), n, dtype=np.int64)
    order = np.argsort(pairs[:, 0], kind="stable")
    pairs = pairs[order]
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(pairs)) - start[pairs[:, 0]]
    idx[pairs[:, 0], slot] = pairs[:, 1]
    return idx
