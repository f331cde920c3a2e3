"""Runner: non-finite detection with a report, snapshots, HDF5/XDMF output, CLI."""

import json
import subprocess
import sys

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import box, stirred

from awj_jax.cli import main
from awj_jax.io import RunWriter, read_run
from awj_jax.pytree import replace
from awj_jax.rollout import SimulationError


def test_nonfinite_state_stops_with_report_and_keeps_last_good_snapshot(tmp_path, x64):
    scene, prep = box(overrides=["time.chunk_steps=20"])
    state, nbrs = prep.start(stirred(prep, amplitude=10.0))
    good, nbrs, _ = prep.runner.run_chunk(state, nbrs, 1.0)
    # Poison one particle's energy: the EOS turns it into a NaN pressure.
    bad_pid = int(good.particles.pid[7])
    poisoned = replace(good, particles=replace(good.particles, e=good.particles.e.at[7].set(jnp.nan)))
    path = tmp_path / "run.h5"
    writer = RunWriter(path, "name = 'box'")
    with pytest.raises(SimulationError) as err:
        prep.runner.run(poisoned, nbrs, t_end=1e-6, writer=writer, snapshots=2)
    report = err.value.report
    assert report["last_good_step"] == int(good.step) < report["step"]
    assert bad_pid in report["nonfinite_particle_ids"]["e"]
    assert "last good state at step" in str(err.value)
    run = read_run(path)
    assert int(run.steps[-1]) == int(good.step)


def test_cli_run_writes_hdf5_xdmf_and_diagnostics(tmp_path, capsys):
    out = tmp_path / "jet.h5"
    rc = main(["run", "water-hammer", "--quiet", "--out", str(out), "--set", "time.t_end=2e-8",
               "--set", "time.snapshots=2"])
    assert rc == 0
    run = read_run(out)
    assert "water-hammer" in run.scene_toml and "velocity = [0.0, -170.0]" in run.scene_toml
    assert "time.t_end=2e-8" in run.meta["overrides"]
    assert len(run.steps) >= 2 and run.times[-1] == pytest.approx(2e-8, rel=1e-6)
    snap = run.last_snapshot()
    assert snap["x"].shape[1] == 2 and snap["p"].shape == snap["rho"].shape
    assert np.all(np.isfinite(snap["p"]))
    for key in ("time", "dt", "kinetic", "internal", "px", "py", "p_max"):
        assert len(run.diagnostics[key]) == int(run.steps[-1])
    assert out.with_suffix(".xdmf").exists()
    assert "particles" in capsys.readouterr().out
    # refuses to overwrite without --overwrite
    assert main(["run", "water-hammer", "--quiet", "--out", str(out), "--set", "time.t_end=1e-8"]) == 2


def test_cli_reports_config_errors_cleanly(capsys):
    assert main(["run", "water-hammer", "--set", "discretisation.dx=-1"]) == 2
    assert "discretisation.dx = -1" in capsys.readouterr().err


def test_cli_lists_scenes_cases_and_fields(capsys):
    assert main(["scenes"]) == 0
    assert "water-jet" in capsys.readouterr().out
    assert main(["scenes", "--fields"]) == 0
    assert "discretisation.h_factor" in capsys.readouterr().out
    assert main(["validate", "--list"]) == 0
    out = capsys.readouterr().out
    assert "water-hammer" in out and "taylor-green" in out


def test_console_script_entry_point():
    out = subprocess.run([sys.executable, "-m", "awj_jax.cli", "validate", "--list"], capture_output=True,
                         text=True, check=True)
    assert "water-hammer" in out.stdout
    json.dumps({})
