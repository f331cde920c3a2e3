"""The particle fields of a snapshot: a host copy of a state, as the HDF5 output writes it.

:func:`snapshot_fields` returns numpy arrays in particle-id order (pid 0, 1, ...), positions absolute
(the domain's lower corner added back to the state coordinates). With solids it adds the full stress
tensor sigma = -p I + S (N, 3, 3) and the von Mises stress (N,) (:func:`awj_jax.physics.strength.von_mises_np`).
"""

from __future__ import annotations

import numpy as np

from awj_jax.physics.strength import von_mises_np
from awj_jax.state import SimState


def snapshot_fields(state: SimState, origin) -> dict[str, np.ndarray]:
    """Host copy of the particle fields, in particle-id order, absolute positions (``origin`` (2,) [m] added)."""
    p = state.particles
    order = np.argsort(np.asarray(p.pid))
    out = {}
    for name in ("x", "v", "rho", "e", "p", "c", "mass", "mat", "active", "wall", "body", "pid"):
        out[name] = np.asarray(getattr(p, name))[order]
    if p.clamped is not None:
        out["clamped"] = np.asarray(p.clamped)[order]
    if p.solid is not None:
        sol = p.solid
        S = np.asarray(sol.S)[order]
        # Full stress sigma = -p I + S as a (N, 3, 3) tensor (ParaView reads it as a Tensor attribute)
        pr = out["p"]
        z = np.zeros_like(pr)
        out["stress"] = np.stack([S[:, 0] - pr, S[:, 2], z, S[:, 2], S[:, 1] - pr, z, z, z, S[:, 3] - pr],
                                 axis=1).reshape(-1, 3, 3)
        out["von_mises"] = von_mises_np(S)
        for name in ("eps_p", "eps_dot_p", "T", "damage", "failed"):
            out[name] = np.asarray(getattr(sol, name))[order]
    out["x"] = out["x"] + np.asarray(origin, dtype=out["x"].dtype)
    return out
