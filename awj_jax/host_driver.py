"""The host's half of every stepping loop: one compiled chunk run without a truncated neighbour list, and the
stops its result is checked against. :class:`awj_jax.rollout.Runner` (one run) and
:class:`awj_jax.batch.BatchRunner` (every member of a batch) both drive their chunks through here.

* :func:`chunk_without_overflow` runs a compiled chunk; when the list's overflow flag (any member's, for a
  batch) is set it grows the buffer that overflowed, sized from the chunk's start and end positions
  (:meth:`~awj_jax.neighbours.NeighbourSearch.regrown`), reallocates the lists at the start positions and reruns
  the chunk from its start state, so a result is never computed with a truncated list.
* :func:`nonfinite_stop`: the report of a chunk whose end state holds a NaN/inf (:func:`nonfinite_report`),
  with the last good (start) step and time.
* :class:`RunStops`: the run-time stops on a chunk's diagnostics (energy growth, outflow, a starved inlet);
  :func:`stop_books` gives one run's (one member's) book-keeping they need. (The pre-run checks of a scene
  are :mod:`awj_jax.guards`; ``Guards`` and ``guard_books`` are deprecated names of these two, kept for one
  release.)
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from awj_jax.errors import AwjDeprecationWarning, SimulationError
from awj_jax.nonfinite import nonfinite_report

# Reruns of one chunk after which an overflow that every regrowth leaves in place stops the run: each regrowth
# grows the buffer at least by an eighth (NeighbourSearch.regrown), so 12 give at least 4 x what the chunk's
# start and end positions ask; a chunk that still overflows packs its particles inside the chunk in a way its
# ends do not show, and more capacity (a recompile each) will not fix it.
MAX_RERUNS = 12


def _rows(parts) -> tuple[list, list]:
    """([x (N, 2)], [active (N,)]) of one run's particles, or of every member of batched ones (B, N, ...)."""
    if parts.x.ndim == 2:
        return [parts.x], [parts.active]
    members = range(parts.x.shape[0])
    return [parts.x[b] for b in members], [parts.active[b] for b in members]


def chunk_without_overflow(advance, sizes, allocate, state, nbrs, members: int | None = None, on_overflow=None):
    """One chunk from ``state`` computed with lists that did not overflow. Returns (state, nbrs, diags).

    advance      ``advance(state, nbrs) -> (state, nbrs, diags)``: the compiled chunk
    sizes        the runner: its ``search`` (NeighbourSearch), ``width`` and ``cell_capacity`` (lower bounds of
                 the list's buffers) and ``reallocations`` (a count), raised here on an overflow
    allocate     ``allocate(particles) -> nbrs``: lists at the particles' positions, at least ``sizes.width``
                 wide with cells of at least ``sizes.cell_capacity``
    members      a batch (leading axis B): the overflow flags of its first ``members`` members are read (the
                 rest are device-padding copies); None: one run
    on_overflow  optional ``on_overflow(ids)`` before each rerun, ``ids`` the members that overflowed ([0]: one run)

    On an overflow the buffer that overflowed grows to what the chunk's start and end positions need (every
    member's), the lists are reallocated at the start positions and the chunk is rerun from ``state``. After
    :data:`MAX_RERUNS` reruns that all overflowed, SimulationError (a run-time stop, one line) instead of
    growing on: the list sizes no longer follow from the chunk's ends.
    """
    reruns = 0
    while True:
        new, new_nbrs, diags = advance(state, nbrs)
        over = np.asarray(new_nbrs.did_buffer_overflow).reshape(-1)
        if members is not None:
            over = over[:members]
        if not over.any():
            return new, new_nbrs, diags
        if reruns == MAX_RERUNS:
            t = float(np.max(np.asarray(getattr(state, "time", math.nan))))
            raise SimulationError(
                f"the neighbour lists overflowed in {MAX_RERUNS} reruns of the chunk from t = {t:.6g} s, up to width "
                f"{sizes.width} and cell capacity {sizes.cell_capacity}: the particles pack inside the chunk more "
                "densely than at its ends (as a grain polygon with edges far shorter than dx can); try a smaller "
                "time.chunk_steps", {"stop": "neighbour_overflow", "time": t, "reruns": reruns,
                                     "width": int(sizes.width), "cell_capacity": int(sizes.cell_capacity)})
        if on_overflow is not None:
            on_overflow(np.nonzero(over)[0].tolist())
        sizes.reallocations += 1
        reruns += 1
        (x0, a0), (x1, a1) = _rows(state.particles), _rows(new.particles)
        sizes.width, sizes.cell_capacity = sizes.search.regrown(new_nbrs, x0 + x1, a0 + a1)
        nbrs = allocate(state.particles)


def nonfinite_stop(new, step0: int, time0: float) -> dict | None:
    """None if the chunk's end state ``new`` (one run or one member) is finite, else :func:`nonfinite_report`'s
    report with ``guard`` = "nonfinite", ``last_good_step`` / ``last_good_time`` (the chunk's start, ``step0`` and
    ``time0``) and a ``message``."""
    report = nonfinite_report(new)
    if report is None:
        return None
    report |= {"guard": "nonfinite", "last_good_step": int(step0), "last_good_time": float(time0),
               "message": f"non-finite state within steps {int(step0)}..{int(new.step)} (t = {float(time0):.6g} s); "
                          f"last good state at step {int(step0)}; particle ids by field: "
                          f"{report['nonfinite_particle_ids']}"}
    return report


def stop_books(particles) -> dict:
    """What :meth:`RunStops.check` needs of one run (one member) at its start: movable0 (active non-wall
    particles), walls (active wall particles) and energy0 (None: set at the first check)."""
    active, wall = np.asarray(particles.active), np.asarray(particles.wall)
    return {"movable0": int(np.sum(active & ~wall)), "walls": int(np.sum(active & wall)), "energy0": None}


@dataclasses.dataclass(frozen=True)
class RunStops:
    """Stops for a run gone wrong, checked after every chunk (scene keys ``numerics.max_outflow_fraction``
    and ``numerics.max_energy_growth``).

    max_outflow_fraction  largest fraction of the movable (non-wall) particles that may leave the box
    max_energy_growth     largest relative growth of the total energy books, (E - E0) / E0, with
                          E = kinetic + internal + contact + the energy carried out (diagnostics)
    """

    max_outflow_fraction: float = 1.0
    max_energy_growth: float = math.inf

    @classmethod
    def from_numerics(cls, numerics) -> RunStops:
        """The stops a scene's ``numerics`` table sets (what ``awj run`` and a batch apply)."""
        return cls(numerics.max_outflow_fraction, numerics.max_energy_growth)

    def check(self, rows: dict[str, np.ndarray], loop: dict) -> dict | None:
        """None, or a report with a ``guard`` name and a ``message``, for one chunk's diagnostics ``rows``;
        ``loop`` carries movable0 (the movable particle count at the start), walls and energy0 (set here at the
        first call): :func:`stop_books`."""
        energy = total_energy(rows)
        if energy is not None and len(energy):
            if loop.get("energy0") is None:
                loop["energy0"] = float(energy[0])
            e0 = loop["energy0"]
            growth = (float(np.max(energy)) - e0) / e0 if e0 > 0.0 else 0.0
            if growth > self.max_energy_growth:
                return {"guard": "energy", "time": float(rows["time"][-1]), "energy0": e0,
                        "energy": float(np.max(energy)),
                        "message": f"the total energy grew from {e0:.4g} to {float(np.max(energy)):.4g} J/m "
                                   f"(+{100 * growth:.3g} %, more than numerics.max_energy_growth = "
                                   f"{self.max_energy_growth:g}) by t = {float(rows['time'][-1]):.4g} s: the run "
                                   "is unstable (time step too large?)"}
        for key, what, fix in (("inflow_missing", "water particles found no free slot at the inlet", "inflow.reserve"),
                               ("inflow_missing_grains", "times a grain due found no free node slot at the inlet",
                                "inflow.grain_slots")):
            if key in rows and len(rows[key]) and int(rows[key][-1]) > 0:
                return {"guard": key, "time": float(rows["time"][-1]), "count": int(rows[key][-1]),
                        "message": f"{int(rows[key][-1])} {what} by t = {float(rows['time'][-1]):.4g} s: raise {fix}"}
        movable0 = loop.get("movable0", 0)
        if "n_active" in rows and movable0 > 0 and self.max_outflow_fraction < 1.0:
            left = movable0 - (int(rows["n_active"][-1]) - loop.get("walls", 0))
            if left > self.max_outflow_fraction * movable0:
                frac = left / movable0
                return {"guard": "outflow", "time": float(rows["time"][-1]), "left": left, "movable": movable0,
                        "message": f"{left} of {movable0} particles ({100 * frac:.3g} %) left the box by t = "
                                   f"{float(rows['time'][-1]):.4g} s, more than numerics.max_outflow_fraction = "
                                   f"{self.max_outflow_fraction:g}: the run is unstable or the box too small"}
        return None


def total_energy(rows: dict[str, np.ndarray]) -> np.ndarray | None:
    """E = kinetic + internal + contact + outflow_kinetic + outflow_internal [J/m] per row (the energy books
    of :func:`awj_jax.integrate.diagnostics`), less what an inlet fed and the work of its band
    (inflow_kinetic + inflow_internal + inlet_work), or None without those columns."""
    if "kinetic" not in rows or "internal" not in rows:
        return None
    e = np.asarray(rows["kinetic"], np.float64) + np.asarray(rows["internal"], np.float64)
    for k in ("contact", "outflow_kinetic", "outflow_internal"):
        if k in rows:
            e = e + np.asarray(rows[k], np.float64)
    for k in ("inflow_kinetic", "inflow_internal", "inlet_work"):
        if k in rows:
            e = e - np.asarray(rows[k], np.float64)
    return e


def stops_argument(stops, guards):
    """The ``stops`` argument of a run, or the deprecated keyword ``guards`` (a DeprecationWarning) where that
    is given instead; a TypeError for both."""
    if guards is None:
        return stops
    warnings.warn("the keyword guards= is deprecated: use stops= (awj_jax.host_driver.RunStops)",
                  AwjDeprecationWarning, stacklevel=3)
    if stops is not None:
        raise TypeError("give stops= or the deprecated guards=, not both")
    return guards


DEPRECATED = {"Guards": "RunStops", "guard_books": "stop_books"}  # old name -> new, kept for one release


def deprecated_name(module: str, name: str, namespace: dict):
    """The object of a deprecated name of :data:`DEPRECATED` (a module ``__getattr__``), with a
    DeprecationWarning naming the new one; AttributeError for any other name."""
    if name in DEPRECATED:
        new = DEPRECATED[name]
        warnings.warn(f"{module}.{name} is deprecated: use {module}.{new} (the run-time stops; awj_jax.guards "
                      "holds the pre-run checks)", AwjDeprecationWarning, stacklevel=3)
        return namespace[new]
    raise AttributeError(f"module {module!r} has no attribute {name!r}")


def __getattr__(name: str):
    return deprecated_name(__name__, name, globals())
