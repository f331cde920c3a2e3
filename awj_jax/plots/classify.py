"""Which particles a figure draws how: the groups of a snapshot and the fluid rows of its material record."""

from __future__ import annotations

import numpy as np

from awj_jax.material_record import MaterialRecord
from awj_jax.plots.style import FLUID_COLOUR, SOLID_PALETTE


def particle_groups(snap: dict, window=None, margin: float = 0.0) -> dict[str, np.ndarray]:
    """Boolean masks (N,) of the particle groups drawn: 'main', 'wall', 'failed', 'grain' (active particles,
    within ``window`` ((x0, x1), (y0, y1)) [m] widened by ``margin`` when given)."""
    x = np.asarray(snap["x"])
    n = len(x)
    active = np.asarray(snap.get("active", np.ones(n, bool)), bool)
    if window is not None:
        (x0, x1), (y0, y1) = window
        active &= (x[:, 0] >= x0 - margin) & (x[:, 0] <= x1 + margin)
        active &= (x[:, 1] >= y0 - margin) & (x[:, 1] <= y1 + margin)
    grain = active & (np.asarray(snap["body"]) >= 0 if "body" in snap else np.zeros(n, bool))
    wall = active & ~grain & np.asarray(snap.get("wall", np.zeros(n, bool)), bool)
    failed = active & ~grain & ~wall & np.asarray(snap.get("failed", np.zeros(n, bool)), bool)
    main = active & ~grain & ~wall & ~failed
    return {"main": main, "wall": wall, "failed": failed, "grain": grain}


def fluid_particles(snap: dict, materials: MaterialRecord) -> np.ndarray:
    """(N,) bool: particles of a fluid material (kind 'fluid' in the record; a ``mat`` beyond it is not)."""
    mat = np.asarray(snap["mat"]) if "mat" in snap else np.zeros(len(snap["x"]), int)
    if not len(mat):
        return np.zeros(0, bool)
    rows = np.zeros(max(int(mat.max()) + 1, 1), bool)
    n = min(len(rows), len(materials.kinds))
    rows[:n] = materials.fluid[:n]
    return rows[np.clip(mat, 0, None)]


def material_label(k: int, materials: MaterialRecord) -> str:
    """Legend label of material row ``k``: its name, 'material k' beyond the record."""
    return materials.names[k] if 0 <= k < len(materials.names) else f"material {k}"


def material_colour(k: int, materials: MaterialRecord) -> str:
    """Colour of material row ``k``: one light blue for fluids, else the k-th colour of the solid palette."""
    fluid = 0 <= k < len(materials.kinds) and materials.kinds[k] == "fluid"
    return FLUID_COLOUR if fluid else SOLID_PALETTE[k % len(SOLID_PALETTE)]
