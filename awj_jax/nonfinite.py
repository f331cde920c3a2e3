"""The check of a state for NaN/inf, made on the host after every chunk (runner and batch).

:func:`nonfinite_report` looks at the fields of the active particles (x, v, rho, e, p; with solids S, eps_p
and T) and at the time and time step; a run stops with its report after writing the last good snapshot.
"""

from __future__ import annotations

import numpy as np

from awj_jax.state import SimState


def nonfinite_report(state: SimState) -> dict | None:
    """None if every active particle and the time and dt are finite, else a report dict:
    step, time, dt and ``nonfinite_particle_ids`` {field name: the first 20 particle ids with a NaN/inf in it}."""
    p = state.particles
    bad_fields = {}
    active = np.asarray(p.active)
    fields = {name: getattr(p, name) for name in ("x", "v", "rho", "e", "p")}
    if p.solid is not None:
        fields |= {"S": p.solid.S, "eps_p": p.solid.eps_p, "T": p.solid.T}
    for name, a in fields.items():
        a = np.asarray(a)
        ok = np.isfinite(a) if a.ndim == 1 else np.isfinite(a).all(axis=-1)
        bad = np.nonzero(active & ~ok)[0]
        if len(bad):
            bad_fields[name] = np.asarray(p.pid)[bad][:20].tolist()
    scalars_ok = bool(np.isfinite(np.asarray(state.dt)) and np.isfinite(np.asarray(state.time)))
    if not bad_fields and scalars_ok:
        return None
    return {"step": int(state.step), "time": float(state.time), "dt": float(state.dt),
            "nonfinite_particle_ids": bad_fields}
