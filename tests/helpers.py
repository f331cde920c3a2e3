"""Helpers of the fluid and solid box tests (the scenes themselves come from tests/scenes.py)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from scenes import periodic_box_toml

from awj_jax.config import parse_scene
from awj_jax.material_table import MaterialTable
from awj_jax.model import MaterialKinds
from awj_jax.pytree import replace
from awj_jax.simulate import prepare


def stirred(prep, amplitude=30.0, seed=0):
    """Scene particles with Gaussian random velocities [m/s] (net momentum left as drawn)."""
    p = prep.built.particles
    rng = np.random.default_rng(seed)
    v = amplitude * rng.standard_normal(p.v.shape)
    return replace(p, v=jnp.asarray(v, p.v.dtype))


def totals(state):
    """(momentum (2,), kinetic, internal energy) of all particles of a state."""
    p = state.particles
    m = np.asarray(p.mass)
    v = np.asarray(p.v)
    return (m[:, None] * v).sum(0), 0.5 * (m * (v**2).sum(1)).sum(), (m * np.asarray(p.e)).sum()


def material_point_params(material):
    """(JohnsonCookParams, JohnsonCookDamageParams) of one library material as a run reads them (its row of
    MaterialTable.jc and .damage for the material's kinds), every field a Python float of the float64 table."""
    def row(rec):
        return jax.tree_util.tree_map(lambda a: float(np.ravel(a)[0]), rec)

    with jax.enable_x64(True):
        table, kinds = MaterialTable.build((material,), jnp.float64), MaterialKinds.of((material,))
        return row(table.jc(kinds)), row(table.damage(kinds))


def box(n=16, overrides=(), **kw):
    scene = parse_scene(periodic_box_toml(n=n, **kw), overrides)
    return scene, prepare(scene)


def run_pre_pass(prep, particles, pre_pass):
    """``pre_pass(model, inp, particles, idx, pairs_of)`` of physics/ (a corrected-gradient pass) on the plane-strain
    pair inputs of ``particles`` (eta = rho, no pressure; a fresh neighbour list of ``prep``'s model)."""
    from awj_jax.physics.pair_inputs import PairInputs
    from awj_jax.physics.pairs import build_pairs

    model, p = prep.built.model, particles
    inp = PairInputs(mass=p.mass, rho=p.rho, c=p.c, vx=p.v[:, 0], vy=p.v[:, 1], ux=p.v[:, 0], uy=p.v[:, 1],
                     mat=p.mat, moving=p.moving, eta=p.rho, Ap=jnp.zeros_like(p.rho))
    idx = model.search.allocate(p.x).idx
    return pre_pass(model, inp, p, idx, lambda ib, r: build_pairs(model, p.x, p.active, ib, r))


class NoEnsemble:
    """The seed-scatter part of a FitProblem for a stand-in without an ensemble (``measured``: per experiment
    the Measured data): the residuals' sigma is each datum's own, and there is no scatter to set."""

    scatter = None

    def sigmas(self):
        return [[np.broadcast_to(m.sigma, np.shape(m.value)) for m in row] for row in self.measured]

    def seed_scatter(self, u):
        return None

    def set_scatter(self, scatter):
        assert scatter is None


def pair_block(prep, particles, refl=(1, 1), model=None, **fields):
    """(model, inp, pairs, st) of every row of ``particles`` for a pair term of physics/ on its own: plane-strain
    pair inputs (eta = rho, Ap = p / rho^2, ``fields`` added to the PairInputs), the Pairs of all rows (a fresh
    neighbour list of ``prep``'s model) and their PairState (physics/pair_state.py) under ``model`` (default:
    ``prep``'s)."""
    from awj_jax.physics.pair_inputs import PairInputs
    from awj_jax.physics.pair_state import pair_state
    from awj_jax.physics.pairs import build_pairs

    model, p = model or prep.built.model, particles
    base = dict(mass=p.mass, rho=p.rho, c=p.c, vx=p.v[:, 0], vy=p.v[:, 1], ux=p.v[:, 0], uy=p.v[:, 1], mat=p.mat,
                moving=p.moving, eta=p.rho, Ap=p.p / p.rho**2)
    inp = PairInputs(**(base | fields))
    idx = model.search.allocate(p.x).idx
    pairs = build_pairs(model, p.x, p.active, idx, jnp.arange(p.n))
    return model, inp, pairs, pair_state(model, inp, pairs, refl)


def pair_matrix(pairs, a):
    """The (N, N) numpy matrix of a pair quantity ``a`` (B, K) of all N rows: entry [i, j] holds a of the pair
    (i, j) where it enters (``pairs.mask``), 0 elsewhere; for checking a term's (anti)symmetry pair by pair."""
    i = np.broadcast_to(np.asarray(pairs.i)[:, None], pairs.j.shape)
    out = np.zeros((pairs.i.shape[0],) * 2)
    m = np.asarray(pairs.mask)
    np.add.at(out, (i[m], np.asarray(pairs.j)[m]), np.broadcast_to(np.asarray(a), m.shape)[m])
    return out
