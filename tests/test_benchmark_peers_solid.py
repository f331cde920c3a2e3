"""benchmarks/peers_solid.py: the LAMMPS inputs it writes, the logs and dumps it reads, the bar measures and
the report, without LAMMPS (a canned log, a synthetic dump); plus one slow test that runs a tiny LAMMPS bar
when benchmarks/.venv-lammps exists."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import lammps_inputs as li  # noqa: E402
import lammps_log  # noqa: E402
import lammps_venv  # noqa: E402
import peers_solid  # noqa: E402
import peers_solid_ours  # noqa: E402

# Trimmed from a 2-rank LAMMPS run of impact_2d_input (warm-up run, timed run), with a halt line added
CANNED_LOG = """LAMMPS (22 Jul 2025 - Update 4)
  using 1 OpenMP thread(s) per MPI task
dimension       2
Created orthogonal box = (-0.005 0 -0.0003) to (0.005 0.0266 0.0003)
  1 by 2 by 1 MPI processor grid
Created 492 atoms
TLSPH neighbors:
  max # of neighbors for a single particle = 12
  average # of neighbors/particle in group tlsph = 10.9309
Per MPI rank memory allocation (min/avg/max) = 25.28 | 25.28 | 25.28 Mbytes
   Step           Dt           v_time         KinEng      c_eps_p_max        CPU
         0   1e-16          0              17743.678      0              0
        10   2.7095925e-08  2.4386333e-07  17086.465      0.033359411    0.020022141
        20   2.5015085e-08  4.8847685e-07  16594.35       0.05830499     0.037270309
Loop time of 0.0373045 on 2 procs for 20 steps with 492 atoms

24.3% CPU use with 2 MPI tasks x 1 OpenMP threads
Per MPI rank memory allocation (min/avg/max) = 25.4 | 25.4 | 25.4 Mbytes
   Step           Dt           v_time         KinEng      c_eps_p_max        CPU
        20   2.6992196e-08  4.8847685e-07  16594.35       0.059966683    0
        30   2.5007823e-08  7.1073141e-07  16336.173      0.074624834    0.023442013
        40   2.0223398e-08  9.5064597e-07  16224.005      0.090872628    0.039766762
Fix halt condition for fix-id stop met on step 40 with value 9.5064597e-07
Loop time of 0.0397991 on 2 procs for 20 steps with 492 atoms

Nlocal:            246 ave         250 max         242 min
Total wall time: 0:01:05
"""


def test_taylor_input_has_the_issue_setup():
    dx = li.BAR_RADIUS / 7.5
    text = li.taylor_bar_input(dx)
    lines = text.splitlines()
    assert "dimension       3" in lines and "atom_style      smd" in lines and "units           si" in lines
    assert f"lattice         sc {dx!r} origin 0.5 0.5 0.5" in lines
    assert f"region          bar cylinder y 0.0 0.0 {li.BAR_RADIUS!r} 0.0 {li.BAR_LENGTH!r} units box" in lines
    assert f"set             group all volume {dx ** 3!r}" in lines
    assert f"set             group all diameter {2.01 * dx!r}" in lines  # kernel support h = 2.01 dx
    assert "fix             anvil anvil_layer smd/setvel NULL 0.0 NULL" in lines
    assert f"region          anvil_layer block EDGE EDGE EDGE {dx!r} EDGE EDGE units box" in lines
    assert "velocity        all set 0.0 -146.0 0.0 units box" in lines
    coeff = text[text.index("pair_coeff"):text.index("*END")]
    assert "*COMMON 8960.0 124000000000.0 0.34 0.06 0.0 10.0 383.0" in coeff  # rho E nu q1 q2 hg cp
    assert "*EOS_SHOCK 3940.0 1.49 2.0" in coeff
    assert "*JOHNSON_COOK 90000000.0 292000000.0 0.31 0.025 1.0 295.0 1356.0 1.09" in coeff
    assert "fix             stop all halt 10 v_time >= 8e-05 error continue" in lines
    assert "run             0 post no" in lines  # a thermo row at the halt step
    assert lines[-1].startswith("write_dump      all custom final.dump id x y z vx vy vz")
    assert any(line.startswith("write_dump      all custom initial.dump") for line in lines)
    assert li.bar_particles_estimate(dx) == pytest.approx(8600, rel=0.03)  # the issue's ~8.6k trial
    hg1 = li.taylor_bar_input(dx, li.SmdNumerics(hg=1.0, balance_every=0))
    assert " 0.06 0.0 1.0 383.0" in hg1 and "balance" not in hg1
    with pytest.raises(ValueError, match="dx"):
        li.taylor_bar_input(0.0)


def test_impact_2d_input_runs_warmup_then_timed_steps():
    dx = 2.0e-4
    text = li.impact_2d_input(dx, 7.62e-3, 25.4e-3, steps=300, warmup_steps=20)
    lines = text.splitlines()
    assert "dimension       2" in lines and "boundary        sm sm p" in lines
    assert f"set             group all volume {dx ** 2!r}" in lines
    assert [line for line in lines if line.startswith("run ")] == ["run             20", "run             300"]
    assert "shift xy " in text and "shift xyz" not in text  # fix balance takes only in-plane shifts in 2D
    with pytest.raises(ValueError, match="steps"):
        li.impact_2d_input(dx, 7.62e-3, 25.4e-3, steps=0)


def test_parse_log_reads_runs_thermo_and_timings():
    out = lammps_log.parse_log(CANNED_LOG)
    assert out["version"] == "22 Jul 2025 - Update 4"
    assert out["atoms_created"] == 492 and out["tlsph_neighbors_avg"] == pytest.approx(10.9309)
    assert out["halt_step"] == 40 and out["total_wall_s"] == 65 and out["errors"] == []
    warm, timed = out["runs"]
    assert (warm.procs, warm.steps, warm.atoms) == (2, 20, 492) and warm.loop_s == pytest.approx(0.0373045)
    assert timed.loop_s == pytest.approx(0.0397991)
    assert timed.particle_steps_per_s == pytest.approx(492 * 20 / 0.0397991)
    assert timed.thermo["Step"] == [20.0, 30.0, 40.0] and warm.thermo["Step"] == [0.0, 10.0, 20.0]
    assert timed.last("v_time") == pytest.approx(9.5064597e-07) and timed.last("c_eps_p_max") == pytest.approx(
        0.090872628)
    bad = lammps_log.parse_log("LAMMPS (x)\nERROR: Pair style tlsph requires ... (src/x.cpp:1)\n")
    assert bad["runs"] == [] and bad["errors"] == ["ERROR: Pair style tlsph requires ... (src/x.cpp:1)"]


def _lattice_bar(ratio: float, layers: int, dx: float = 1.0e-3) -> np.ndarray:
    """Simple-cubic sites (i + 1/2) dx inside a cylinder of radius ratio * dx along y, ``layers`` layers."""
    c = (np.arange(-40, 40) + 0.5) * dx
    X, Y, Z = np.meshgrid(c, (np.arange(layers) + 0.5) * dx, c, indexing="ij")
    keep = np.hypot(X, Z) <= ratio * dx * (1 + 1e-12)
    return np.stack([X[keep], Y[keep], Z[keep]], axis=1)


def _dump_text(p: np.ndarray) -> str:
    rows = "\n".join(f"{k + 1} {x:.10g} {y:.10g} {z:.10g} 0 0 0" for k, (x, y, z) in enumerate(p[::-1]))
    return (f"ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n{len(p)}\nITEM: BOX BOUNDS sm sm sm\n0 1\n0 1\n0 1\n"
            f"ITEM: ATOMS id x y z vx vy vz\n{rows}\n")


def test_dump_and_bar_measures_on_a_lattice_bar():
    dx, ratio, layers = 1.0e-3, 7.5, 50
    p = _lattice_bar(ratio, layers, dx)
    atoms = lammps_log.read_dump(_dump_text(p))
    assert np.array_equal(atoms["id"], np.arange(1, len(p) + 1))  # sorted by id
    m = lammps_log.bar_measures(atoms["x"], atoms["y"], atoms["z"], dx)
    assert m["length_as_ours_m"] == pytest.approx(layers * dx, rel=1e-9)  # L0: highest + dx/2 above y = 0
    assert m["span_m"] == pytest.approx((layers - 1) * dx, rel=1e-9)
    # our rule reads the cubic lattice's circle wide (largest site at (6.5, 3.5) dx); the hull measure does not
    assert m["face_as_ours_m"] == pytest.approx(2 * (math.hypot(6.5, 3.5) + 0.5) * dx, rel=1e-9)
    assert abs(m["face_hull_m"] / (2 * ratio * dx) - 1) < 0.025
    assert m["face_particles"] == 172 and m["axis_offset_m"] < 1e-12
    # a bar squashed to half its height and spread by sqrt(2) (same volume): length and face follow
    q = p * np.array([math.sqrt(2), 0.5, math.sqrt(2)])
    q[:, 1] += 0.25 * dx  # the lowest layer back at dx/2
    m2 = lammps_log.bar_measures(q[:, 0], q[:, 1], q[:, 2], dx)
    assert m2["span_m"] == pytest.approx(0.5 * (layers - 1) * dx, rel=1e-9)
    assert m2["face_hull_m"] > 1.35 * m["face_hull_m"]
    with pytest.raises(ValueError, match="cut short"):
        lammps_log.read_dump(_dump_text(p).rsplit("\n", 3)[0])


def test_lammps_command_and_environment(tmp_path):
    v = tmp_path / "v"
    (v / "lib" / "python3.11" / "site-packages").mkdir(parents=True)
    cmd = lammps_venv.command(Path("in.lmp"), Path("log.lammps"), ranks=2, venv=v)
    assert cmd[:4] == [f"{v}/bin/mpirun", "-np", "2", f"{v}/lib/python3.11/site-packages/lammps/lmp"]
    assert cmd[4:8] == ["-in", "in.lmp", "-log", "log.lammps"]
    env = lammps_venv.environment(v)
    assert env["LD_LIBRARY_PATH"].split(":")[0] == f"{v}/lib" and env["OMP_NUM_THREADS"] == "1"
    assert not lammps_venv.venv_ok(v) and not lammps_venv.venv_ok(tmp_path / "nonexistent-venv")


def test_no_softening_override_puts_copper_without_heating_in_the_scene():
    from awj_jax.config import load_scene, parse_scene

    scene, _ = load_scene(peers_solid_ours.BAR_SCENE, [peers_solid_ours.no_softening_override()])
    (cu,) = scene.materials
    assert cu.name == "copper-ofhc" and cu.taylor_quinney == 0.0
    assert (cu.jc_a, cu.jc_b, cu.jc_n, cu.jc_c, cu.jc_m) == (90.0e6, 292.0e6, 0.31, 0.025, 1.09)
    text, dx = peers_solid_ours.impact_scene_toml(5000, "float32", 100)
    s = parse_scene(text)
    (bar,) = s.blocks
    cells = ((bar.upper[0] - bar.lower[0]) / dx) * ((bar.upper[1] - bar.lower[1]) / dx)
    assert cells == pytest.approx(5000, rel=1e-9) and s.domain.mirror_y and not s.domain.mirror_x


def test_an_only_run_keeps_the_other_part(tmp_path):
    """``--only throughput`` replaces the throughput part and keeps the Taylor part of the file, with the run it
    came from (an earlier ``--only throughput`` run had dropped it)."""
    out = tmp_path / "peers_solid.json"
    out.write_text(json.dumps({"created": "then", "note": "first run", "taylor_bar": {"lammps": [1]},
                               "throughput_2d": {"old": True}}))
    report = {"created": "now"}
    peers_solid.keep_previous_part(report, out, "taylor_bar")
    assert report["taylor_bar"] == {"lammps": [1]} and "throughput_2d" not in report
    assert report["kept_from_previous"]["taylor_bar"]["created"] == "then"
    peers_solid.write_json(report, out)
    again = {"created": "later"}  # kept twice: the provenance is the run that measured it
    peers_solid.keep_previous_part(again, out, "taylor_bar")
    assert again["kept_from_previous"]["taylor_bar"]["note"] == "first run"
    peers_solid.keep_previous_part(again, tmp_path / "absent.json", "throughput_2d")
    assert "throughput_2d" not in again


def test_markdown_and_atomic_json(tmp_path):
    row = {"load_average_before": [0.5, 0.4, 0.3], "load_average_after": [0.9, 0.5, 0.3]}
    report = {"machine": {"cpu": "cpu", "cores": 2, "lammps": {"lammps": "2025.7.22.4.0"}, "jax_version": "0.10"},
              "ranks": 2,
              "taylor_bar": {"lammps": [{**row, "hg": 10.0, "r0_over_dx": 7.5, "particles": 8600, "steps": 4680,
                                         "loop_s": 150.0, "length_mm": 20.139, "face_mm": 10.178,
                                         "face_hull_mm": 9.9}],
                             "awj_sph": [{**row, "r0_over_dx": 15.0, "particles": 1500, "precision": "float32",
                                          "steps": 4230, "wall_s": 150.0, "length_mm": 20.4, "face_mm": 10.7}],
                             "awj_fem": [{**row, "elements_across": 12, "elements_along": 80, "elements": 960,
                                          "precision": "float64", "steps": 7866, "wall_s": 100.0,
                                          "length_mm": 19.85, "face_mm": 11.87}]},
              "throughput_2d": {"lammps": [{**row, "particles": 4950, "steps": 300, "wall_s": 6.0,
                                            "particle_steps_per_s": 247500.0, "kernel_support_over_dx": 2.01}],
                                "awj_jax": [{**row, "precision": "float32", "particles": 4950, "steps": 300,
                                             "kernel_support_over_dx": 2.6,
                                             "wall_s": 5.0, "particle_steps_per_s": 297000.0,
                                             "ratio_awj_over_lammps": 1.2}],
                                "errors": [{"what": "awj_jax 2D n=20000 float64", "error": "boom"}]}}
    md = peers_solid.markdown(report)
    assert "| LAMMPS smd/tlsph 3D, hg 10 | R0/dx 7.5 | 8600 | float64 | 4680 | 150.0 | 20.139 | 10.178 | 9.900 |" in md
    assert "| awj_jax finite elements | 12 x 80 | 960 | float64 | 7866 | 100.0 | 19.850 | 11.870 | | 0.5 -> 0.9 |" in md
    assert "| awj_jax, support 2.60 dx | float32 | 4950 | 300 | 5.00 | 0.297 | 1.20 | 0.5 -> 0.9 |" in md
    assert "| LAMMPS smd/tlsph 2D, support 2.01 dx | float64 | 4950 | 300 | 6.00 | 0.247 | | 0.5 -> 0.9 |" in md
    assert "| awj_jax 2D n=20000 float64 | failed: boom |" in md
    out = tmp_path / "r.json"
    peers_solid.write_json(report, out)
    assert json.loads(out.read_text()) == report and not (tmp_path / "r.json.tmp").exists()


def test_markdown_of_missing_file_is_one_line_error(tmp_path):
    r = subprocess.run([sys.executable, str(BENCH / "peers_solid.py"), "--markdown", "--out",
                        str(tmp_path / "none.json")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "does not exist" in r.stderr


@pytest.mark.slow  # runs LAMMPS (2 MPI ranks) on a 640-particle bar for 10 us: a few seconds plus start-up
@pytest.mark.skipif(not lammps_venv.venv_ok(), reason="benchmarks/.venv-lammps absent (peers_solid.py --setup-only)")
def test_tiny_lammps_bar_runs_and_shortens(tmp_path):
    r = peers_solid.lammps_taylor(3.0, 10.0, ranks=2, root=tmp_path, t_end=10.0e-6)
    assert r["particles"] == 640 and r["steps"] > 100 and r["loop_s"] > 0
    assert r["t_end_s"] == pytest.approx(10.0e-6, rel=0.05)
    assert r["initial_length_mm"] == pytest.approx(25.4, rel=1e-6)
    # 10 us at 146 m/s: the far end has moved; the plastic front has shortened the bar by a millimetre or more
    assert 20.0 < r["length_mm"] < 24.6 and r["face_mm"] > r["initial_face_mm"]
    assert r["max_plastic_strain"] > 0.05 and r["lammps_version"].startswith("22 Jul 2025")
