"""Observables of a final state for differentiable rollouts and fits: ``obs(built, state) -> array``.

Each factory returns a pure, jit-able function of the :class:`~awj_jax.scene.Built` scene (static) and a
:class:`~awj_jax.state.SimState` (traced). Positions are in state coordinates (relative to the domain's
lower corner; the Taylor bar's anvil is y = 0, its axis x = 0). SI units.

The target of a cut or crater is the scene's ``role = "solid"`` blocks (not clamps, walls, water or grain
nodes); a particle of it is *intact* while active and not failed. Observables that select particles
(the top one, those in a band) are piecewise smooth: their gradient is that of the particles selected,
and changes where the selection changes. The profiles' soft maxima (:func:`awj_jax.kerf.smooth_surface_profile`)
are smooth everywhere.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from awj_jax import integrate
from awj_jax.kerf import smooth_surface_profile


def target_mask(built, blocks):
    """(N,) bool: particles of the blocks ``blocks`` (indices; :func:`solid_blocks`). ``built.block`` may be
    traced (a vmapped ensemble's members)."""
    return jnp.isin(jnp.asarray(built.block), jnp.asarray(np.asarray(blocks, int)))


def solid_blocks(scene) -> tuple[int, ...]:
    """Indices of the scene's ``role = "solid"`` blocks (the target of a cut, the Taylor bar)."""
    return tuple(i for i, b in enumerate(scene.blocks) if b.role == "solid")


def intact(particles, target=True):
    """(N,) bool: the particles that count (active, not failed: ``solid.failed``) among ``target`` ((N,) bool,
    or True: all)."""
    ok = particles.active & target
    return ok if particles.solid is None else ok & ~particles.solid.failed


def _intact(state, target):
    return intact(state.particles, target)


def bar_extent(x, use, dx: float):
    """The one bar rule: (final length, impact-face diameter) [m] of a Taylor bar on the anvil y = 0 with its
    axis at x = 0, from positions ``x`` (N, 2) [m] (state coordinates), ``use`` (N,) bool (the bar's intact
    particles, :func:`intact`) and the spacing ``dx`` [m]:

        L = max_{i in use} y_i + dx/2
        D = 2 (max_{i in face} x_i + dx/2),   face = {i in use : y_i < min_{j in use} y_j + dx/2}

    (each particle stands for its dx-wide cell). numpy arrays give numpy scalars (awj validate measures in
    float64 on the host), JAX arrays traced ones (the fits' observables)."""
    xp = np if isinstance(x, np.ndarray) else jnp
    y = x[:, 1]
    length = xp.max(xp.where(use, y, -xp.inf)) + 0.5 * dx
    face = use & (y < xp.min(xp.where(use, y, xp.inf)) + 0.5 * dx)
    diameter = 2.0 * (xp.max(xp.where(face, x[:, 0], -xp.inf)) + 0.5 * dx)
    return length, diameter


def bar_length(scene):
    """Taylor bar final length [m] of the intact particles of the solid blocks (:func:`bar_extent`, the rule
    validation/taylor_bar.measure applies too)."""
    blocks = solid_blocks(scene)

    def obs(built, state):
        return bar_extent(state.particles.x, _intact(state, target_mask(built, blocks)), built.model.dx)[0]

    return obs


def bar_face_diameter(scene):
    """Taylor bar impact-face diameter [m] of the intact particles of the solid blocks (:func:`bar_extent`)."""
    blocks = solid_blocks(scene)

    def obs(built, state):
        return bar_extent(state.particles.x, _intact(state, target_mask(built, blocks)), built.model.dx)[1]

    return obs


def bar_radius_at(scene, heights):
    """Taylor bar radius [m] at heights z (K,) [m] above the anvil: the largest r + dx/2 among the intact bar
    particles within dx/2 of each height (NaN where none is); the deformed profile r(z)."""
    blocks = solid_blocks(scene)
    z = np.asarray(heights, float)

    def obs(built, state):
        use = _intact(state, target_mask(built, blocks))
        x = state.particles.x
        dx = built.model.dx
        near = use[None, :] & (jnp.abs(x[None, :, 1] - jnp.asarray(z, x.dtype)[:, None]) <= 0.5 * dx)
        r = jnp.max(jnp.where(near, x[None, :, 0], -jnp.inf), axis=1) + 0.5 * dx
        return jnp.where(jnp.any(near, axis=1), r, jnp.nan)

    return obs


def bar_diameter_at(scene, height: float):
    """Taylor bar diameter [m] at one height [m] above the anvil: 2 x :func:`bar_radius_at`."""
    radius = bar_radius_at(scene, [height])
    return lambda built, state: 2.0 * radius(built, state)[0]


def bar_radius_smooth(scene, heights, width: float | None = None, tau: float | None = None):
    """Smooth Taylor-bar profile r(z) [m] at heights (K,): a soft maximum of the radii near each height
    (:func:`awj_jax.kerf.smooth_surface_profile` with r and z exchanged; width and tau default to dx/2)."""
    blocks = solid_blocks(scene)
    z = np.asarray(heights, float)

    def obs(built, state):
        use = _intact(state, target_mask(built, blocks))
        dx = built.model.dx
        return smooth_surface_profile(state.particles.x[:, ::-1], use, z, width or 0.5 * dx, tau or 0.5 * dx, dx)

    return obs


def surface_profile_smooth(scene, centres, width: float | None = None, tau: float | None = None, weight=None):
    """Smooth surface y(x) [m] of the intact target at column centres (C,) [m] in state coordinates
    (:func:`awj_jax.kerf.smooth_surface_profile`; width, tau default to dx and dx/4).

    weight: optional ``weight(built, state) -> (N,)`` in [0, 1] multiplying the intact mask (e.g. a
    smooth failure weight, :func:`awj_jax.physics.damage.intact_weight`).
    """
    blocks = solid_blocks(scene)
    c = np.asarray(centres, float)

    def obs(built, state):
        w = _intact(state, target_mask(built, blocks)).astype(state.particles.x.dtype)
        if weight is not None:
            w = w * weight(built, state)
        return _surface(built, state.particles.x, w, c, width, tau)

    return obs


def _surface(built, x, w, c, width, tau):
    """smooth_surface_profile of positions x (N, 2) weighted by w (N,) at centres c (C,); width, tau default
    to dx and dx/4."""
    dx = built.model.dx
    return smooth_surface_profile(x, w, c, width or dx, tau or 0.25 * dx, dx)


def crater_depth(scene, centres, width: float | None = None, tau: float | None = None, weight=None):
    """Crater depth [m]: the largest sinking of the smooth surface profile at the column centres (C,) [m],
    max_c (y0(x_c) - y(x_c)), y0 the same profile of the initial state (the same estimator at both ends:
    its offset from the top particle row, which depends on the lattice, cancels). The columns should span
    the crater and a margin of flat surface."""
    profile = surface_profile_smooth(scene, centres, width, tau, weight)
    blocks = solid_blocks(scene)
    c = np.asarray(centres, float)

    def obs(built, state):
        target = target_mask(built, blocks).astype(built.particles.x.dtype)
        return jnp.max(_surface(built, built.particles.x, target, c, width, tau) - profile(built, state))

    return obs


def eroded_mass(scene):
    """Mass per unit depth [kg/m] of failed target particles still in the box (scenes with failure)."""
    blocks = solid_blocks(scene)

    def obs(built, state):
        p = state.particles
        use = p.active & target_mask(built, blocks) & p.solid.failed
        return jnp.sum(jnp.where(use, p.mass, 0.0))

    return obs


def energy(name: str):
    """A scalar of :func:`awj_jax.integrate.diagnostics`: 'kinetic', 'internal' [J/m], 'px', 'py', ..."""

    def obs(built, state):
        return integrate.diagnostics(state)[name]

    return obs
