"""User-facing errors (awj_jax/errors.py): what they carry, and that they load without JAX."""

import subprocess
import sys

import pytest

from awj_jax.errors import CheckpointError, SimulationError


def test_simulation_error_carries_its_report():
    err = SimulationError("stopped", {"step": 3})
    assert str(err) == "stopped" and err.report == {"step": 3}
    assert SimulationError("x").report == {} and isinstance(err, RuntimeError)
    assert SimulationError("a").report is not SimulationError("b").report  # no shared default


def test_checkpoint_error_is_a_value_error():
    with pytest.raises(ValueError, match="format 1"):
        raise CheckpointError("cannot resume: checkpoint format 1")


def test_the_errors_and_the_config_import_without_jax():
    """The command line catches these before JAX loads: importing them must not load it."""
    code = ("import sys; import awj_jax.errors, awj_jax.schema, awj_jax.config, awj_jax.guards; "
            "assert 'jax' not in sys.modules, sorted(m for m in sys.modules if m.startswith('jax'))")
    subprocess.run([sys.executable, "-c", code], check=True)
