"""Frozen dataclass pytrees (awj_jax/pytree.py): data fields are leaves, static fields are the program."""

import dataclasses

import jax
import jax.numpy as jnp
import pytest

from awj_jax.pytree import pytree_dataclass, replace, static_field


@pytree_dataclass
class Thing:
    a: jax.Array
    b: jax.Array
    kind: str = static_field(default="cubic")


def test_data_fields_are_leaves_and_static_fields_are_not():
    t = Thing(a=jnp.ones(2), b=jnp.zeros(3))
    leaves, treedef = jax.tree_util.tree_flatten(t)
    assert [x.shape for x in leaves] == [(2,), (3,)]
    assert jax.tree_util.tree_unflatten(treedef, leaves).kind == "cubic"
    doubled = jax.tree_util.tree_map(lambda x: 2 * x + 1, t)
    assert float(doubled.a[0]) == 3.0 and doubled.kind == "cubic"


def test_a_static_field_is_part_of_the_compiled_program():
    traces = []

    @jax.jit
    def f(t):
        traces.append(t.kind)
        return t.a.sum() if t.kind == "cubic" else -t.a.sum()

    t = Thing(a=jnp.ones(2, jnp.float32), b=jnp.zeros(1))
    assert float(f(t)) == 2.0
    assert float(f(replace(t, a=jnp.asarray([3.0, 3.0], jnp.float32)))) == 6.0  # new data: same program
    assert float(f(replace(t, kind="wendland"))) == -2.0  # new static value: retraced
    assert traces == ["cubic", "wendland"]


def test_frozen_and_replace():
    t = Thing(a=jnp.ones(1), b=jnp.ones(1))
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.a = jnp.zeros(1)
    u = replace(t, kind="x")
    assert u.kind == "x" and t.kind == "cubic" and u.a is t.a
