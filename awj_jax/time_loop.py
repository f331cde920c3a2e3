"""The compiled time loop: ``n_steps`` steps of a step function in one ``lax.scan``, stopping at t_end.

One driver for every stepping loop of a rollout (the host runner's chunks, :func:`awj_jax.integrate.scan_steps`,
a batch's vmapped chunks): it owns the scan, the t_end rule and the per-step diagnostics.

t_end rule (with ``t_end`` given): no step starts at or beyond t_end, and a step that would pass it is
clipped to end on it,

  dt^n = min(dt^n, t_end - t^n)  where t^n < t_end;  otherwise the state is left as it is,

so the last step of a run ends on t_end exactly and the scan's remaining steps do nothing (their
diagnostics repeat the final state's). A single state takes the rule in a ``lax.cond``; a batch of
members (leading axis B on every leaf) keeps, member by member, the stepped state of those still before
t_end and the old state of the others (a ``select``: a vmapped cond would run both branches anyway).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from awj_jax.pytree import replace


def clipped_to_end(state, t_end):
    """``state`` with dt = min(dt, t_end - time): a step from it ends on t_end at the latest (any batch shape)."""
    return replace(state, dt=jnp.minimum(state.dt, t_end - state.time))


def where_members(take, new, old):
    """Batched pytree holding ``new``'s member b where take[b] (B,) bool, else ``old``'s."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(take.reshape(take.shape + (1,) * (a.ndim - 1)), a, b),
                                  new, old)


def scan_steps(step, diagnostics, state, nbrs, n_steps: int, t_end=None, checkpoint: bool = False,
               members: bool = False):
    """``n_steps`` steps of ``step`` in one ``lax.scan``. Returns (state, nbrs, diags).

    step         ``step(state, nbrs) -> (state, nbrs)``, one time step; with ``members``,
                 ``step(state, nbrs, running) -> (state, nbrs)`` on the batched state, ``running`` (B,) bool
                 the members still before t_end (the step may use it, e.g. to skip their neighbour update)
    diagnostics  ``diagnostics(state) -> dict of () arrays`` of one state, recorded after every step
    t_end        None: every step is taken; else the t_end rule of the module docstring
    checkpoint   rematerialise each step in the backward pass (``jax.checkpoint``): memory
                 O(n_steps x state) instead of O(n_steps x intermediates)
    members      the state is a batch (leading axis B on every leaf, t_end required): diagnostics are
                 vmapped over the members and diags has shape (B, n_steps), else (n_steps,)
    """
    if members and t_end is None:
        raise ValueError("a batch of members steps to a t_end")
    record = jax.vmap(diagnostics) if members else diagnostics

    def body(carry, _):
        s, nb = carry
        if t_end is None:
            s, nb = step(s, nb)
        elif members:
            running = s.time < t_end  # (B,)
            new, nb = step(clipped_to_end(s, t_end), nb, running)
            s = where_members(running, new, s)
        else:
            s, nb = jax.lax.cond(s.time < t_end, lambda a: step(clipped_to_end(a[0], t_end), a[1]), lambda a: a,
                                 (s, nb))
        return (s, nb), record(s)

    if checkpoint:
        body = jax.checkpoint(body)
    (state, nbrs), diags = jax.lax.scan(body, (state, nbrs), None, length=n_steps)
    if members:
        diags = {k: jnp.moveaxis(v, 0, 1) for k, v in diags.items()}  # (n_steps, B) -> (B, n_steps)
    return state, nbrs, diags
