"""The compiled time loop (awj_jax/time_loop.py): the t_end rule, single and batched, on a toy clock."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax.pytree import pytree_dataclass
from awj_jax.time_loop import scan_steps, where_members


@pytree_dataclass
class Clock:
    time: jax.Array
    dt: jax.Array
    steps: jax.Array


def tick(s, nb):
    return Clock(time=s.time + s.dt, dt=s.dt, steps=s.steps + 1), nb + 1


def diag(s):
    return {"time": s.time, "dt": s.dt}


def test_no_step_starts_at_or_after_t_end_and_the_last_ends_on_it(x64):
    s0 = Clock(time=jnp.asarray(0.0), dt=jnp.asarray(0.3), steps=jnp.asarray(0))
    s, nb, d = jax.jit(lambda s: scan_steps(tick, diag, s, jnp.asarray(0), 8, t_end=1.0))(s0)
    assert int(s.steps) == 4 and int(nb) == 4  # 0.3, 0.6, 0.9, then clipped to 1.0; four steps do nothing
    assert float(s.time) == 1.0 and float(s.dt) == pytest.approx(0.1)
    np.testing.assert_allclose(np.asarray(d["time"]), [0.3, 0.6, 0.9, 1.0, 1.0, 1.0, 1.0, 1.0])
    # without t_end every step is taken
    s, _, d = scan_steps(tick, diag, s0, jnp.asarray(0), 5)
    assert int(s.steps) == 5 and float(s.time) == pytest.approx(1.5) and d["time"].shape == (5,)


def test_a_batch_keeps_each_member_to_its_own_end(x64):
    s0 = Clock(time=jnp.asarray([0.0, 0.5, 1.0]), dt=jnp.asarray([0.3, 0.3, 0.3]), steps=jnp.zeros(3, int))

    def step(s, nb, running):
        assert running.shape == (3,)
        new, _ = jax.vmap(tick)(s, jnp.zeros(3, int))
        return new, nb + jnp.sum(running)

    s, nb, d = scan_steps(step, diag, s0, jnp.asarray(0), 6, t_end=1.0, members=True)
    np.testing.assert_array_equal(np.asarray(s.steps), [4, 2, 0])  # a member already at t_end never steps
    np.testing.assert_allclose(np.asarray(s.time), [1.0, 1.0, 1.0])
    assert int(nb) == 6 and d["time"].shape == (3, 6)
    with pytest.raises(ValueError, match="t_end"):
        scan_steps(step, diag, s0, jnp.asarray(0), 2, members=True)


def test_where_members_selects_whole_members():
    new = {"a": jnp.ones((3, 2)), "b": jnp.ones(3)}
    old = {"a": jnp.zeros((3, 2)), "b": jnp.zeros(3)}
    out = where_members(jnp.asarray([True, False, True]), new, old)
    np.testing.assert_array_equal(np.asarray(out["a"]), [[1, 1], [0, 0], [1, 1]])
    np.testing.assert_array_equal(np.asarray(out["b"]), [1, 0, 1])
