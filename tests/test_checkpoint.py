"""Checkpoint arrays (awj_jax/checkpoint.py): a pytree to flat arrays and back, and the errors of a misfit."""

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

from awj_jax import checkpoint as ckpt
from awj_jax.errors import CheckpointError

TREE = {"x": jnp.arange(6.0, dtype=jnp.float32).reshape(3, 2), "n": jnp.asarray(7, jnp.int32), "flag": True,
        "tol": 0.5}


def test_arrays_and_restore_round_trip_bitwise():
    data = ckpt.arrays("state", TREE)
    assert sorted(data) == [f"state/{i:04d}" for i in range(4)]
    back = ckpt.restore("state", data | ckpt.arrays("other", {"y": jnp.zeros(9)}), TREE)
    np.testing.assert_array_equal(np.asarray(back["x"]), np.asarray(TREE["x"]))
    assert back["x"].dtype == jnp.float32 and int(back["n"]) == 7
    assert back["flag"] is True and type(back["tol"]) is float  # Python leaves stay Python values


@pytest.mark.parametrize("template, words", [
    ({"x": jnp.zeros((3, 2), jnp.int32), "n": jnp.asarray(0, jnp.int32), "flag": False, "tol": 0.0},
     r"run\.h5\.ckpt: checkpoint state/\d+: stored float32\[3, 2\], the scene needs int32\[3, 2\]"),
    ({"x": jnp.zeros((4, 2), jnp.float32), "n": jnp.asarray(0, jnp.int32), "flag": False, "tol": 0.0},
     r"stored float32\[3, 2\], the scene needs float32\[4, 2\]"),
    ({"x": jnp.zeros((3, 2), jnp.float32)}, r"checkpoint state: 4 arrays stored, the scene needs 1"),
])
def test_a_template_that_does_not_fit_is_a_checkpoint_error_naming_the_file(template, words):
    with pytest.raises(CheckpointError, match=words):
        ckpt.restore("state", ckpt.arrays("state", TREE), template, path="run.h5.ckpt")


def test_read_refuses_another_format(tmp_path):
    path = tmp_path / "run.h5.ckpt"
    with h5py.File(path, "w") as f:
        f["state/0000"] = np.arange(3)
        f.attrs["format"] = ckpt.FORMAT
        f.attrs["loop"] = '{"chunks": 4}'
    data, attrs = ckpt.read(path)
    assert attrs["loop"] == {"chunks": 4} and np.array_equal(data["state/0000"], np.arange(3))
    with h5py.File(path, "a") as f:
        f.attrs["format"] = ckpt.FORMAT - 1
    with pytest.raises(CheckpointError, match=rf"run\.h5\.ckpt: checkpoint format {ckpt.FORMAT - 1}, this version "
                                              rf"reads {ckpt.FORMAT}"):
        ckpt.read(path)
