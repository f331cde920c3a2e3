"""Kerf history of a run file (awj_jax/kerf_history.py): target selection, the mass partition,
HDF5 and CSV output, on run files written with known contents."""

import csv

import h5py
import numpy as np
import pytest
from scenes import SWAPPED_MATERIALS, jet_on_plate_toml

from awj_jax.config import parse_scene
from awj_jax.io import RunWriter, read_run
from awj_jax.kerf_history import (
    KERF_COLUMNS,
    NoTargetError,
    analyse_run,
    connected_mask,
    legacy_run_materials,
    run_materials,
    target_mask,
    target_masses,
)
from awj_jax.material_record import scene_record
from awj_jax.scene import material_names

DX = 1e-5
# a TC4 target 0.4 x 0.1 mm on a clamp with a block of water at rest above it (the layout of snapshot())
SCENE = jet_on_plate_toml(plate=((-2e-4, -1e-4), (2e-4, 0.0)), clamp=((-3e-4, -2e-4), (3e-4, -1e-4)),
                          jet=((-5e-5, 5e-5), (5e-5, 1e-4)), speed=None, plate_name="target", jet_first=False,
                          lower=(-3e-4, -2e-4), upper=(3e-4, 2e-4), dx=DX, name="synthetic")


def lattice(lo, hi):
    nx, ny = (int(round((b - a) / DX)) for a, b in zip(lo, hi))
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    return np.stack([lo[0] + (i.ravel() + 0.5) * DX, lo[1] + (j.ravel() + 0.5) * DX], axis=1)


def snapshot(notch_depth, notch_half, eroded=0, out=0):
    """Target with a rectangular notch (|x| < notch_half, depth notch_depth), a clamp, water and a
    grain node; the notch's particles are failed (first ``eroded`` of them kept in the box, the rest
    moved out of the box and inactive) and ``out`` of them flagged inactive."""
    target = lattice((-2e-4, -1e-4), (2e-4, 0.0))
    base = lattice((-3e-4, -2e-4), (3e-4, -1e-4))
    water = lattice((-5e-5, 5e-5), (5e-5, 1e-4))
    x = np.concatenate([target, base, water, [[0.0, 1.5e-4]]])
    n_t, n_b, n_w = len(target), len(base), len(water)
    mat = np.concatenate([np.zeros(n_t + n_b, int), np.ones(n_w + 1, int)])
    clamped = np.zeros(len(x), bool)
    clamped[n_t:n_t + n_b] = True
    body = np.full(len(x), -1)
    body[-1] = 0
    failed = np.zeros(len(x), bool)
    active = np.ones(len(x), bool)
    notch = np.nonzero((np.abs(x[:, 0]) < notch_half) & (x[:, 1] > -notch_depth) & (np.arange(len(x)) < n_t))[0]
    failed[notch[:eroded]] = True
    active[notch[eroded:eroded + out]] = False
    failed[notch[eroded + out:]] = True  # the rest failed too (eroded)
    mass = np.full(len(x), 4430.0 * DX * DX)
    mass[mat == 1] = 1000.0 * DX * DX
    return {"x": x, "mat": mat, "wall": np.zeros(len(x), bool), "body": body, "clamped": clamped,
            "failed": failed, "active": active, "mass": mass, "pid": np.arange(len(x))}


# SCENE with the library names swapped: the target and clamp are a scene-local elastic solid named
# "water", the jet a scene-local fluid named "ti6al4v" (row 0 "water", row 1 "ti6al4v", as in snapshot())
SWAPPED = (SCENE.replace('"ti6al4v"', '"@"').replace('"water"', '"ti6al4v"').replace('"@"', '"water"')
           + SWAPPED_MATERIALS)


def write_run(path, snaps, toml=SCENE, meta=None):
    with RunWriter(path, toml, meta={"materials": "ti6al4v,water"} if meta is None else meta) as w:
        for k, s in enumerate(snaps):
            w.write_snapshot(100 * k, 1e-7 * k, s)


def test_target_excludes_clamps_water_and_grain_nodes():
    s = snapshot(0.0, 0.0)
    t = target_mask(s, np.array([True, False]))
    assert t.sum() == 40 * 10
    assert not t[s["clamped"]].any() and not t[s["mat"] == 1].any() and not t[s["body"] >= 0].any()


def test_mass_partition_is_exact():
    s = snapshot(5e-5, 5e-5, eroded=20, out=30)
    t = target_mask(s, np.array([True, False]))
    joined, detached, eroded, outflow = target_masses(s, t, connected_mask(s, t, DX))
    m = 4430.0 * DX * DX
    assert outflow == pytest.approx(30 * m, rel=1e-12)
    assert eroded == pytest.approx((10 * 5 - 30) * m, rel=1e-12)  # the notch holds 10 x 5 particles
    assert detached == 0.0  # the notched block is one piece, on its clamp
    assert joined + detached + eroded + outflow == pytest.approx(t.sum() * m, rel=1e-12)


def test_history_of_a_growing_notch(tmp_path):
    path = tmp_path / "run.h5"
    depths = [0.0, 2e-5, 5e-5]
    write_run(path, [snapshot(d, 5e-5, eroded=5) for d in depths])
    hist, csvs = analyse_run(path)
    print(hist.table)
    assert hist.surface0 == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(hist.table["depth"], depths, atol=1e-12)
    np.testing.assert_allclose(hist.table["top_width"], [0.0, 1e-4, 1e-4], atol=1e-12)
    np.testing.assert_allclose(hist.table["removed_area"], [0.0, 2e-9, 5e-9], rtol=1e-9)
    total = sum(hist.table[k] for k in ("mass_connected", "mass_detached", "mass_eroded", "mass_outflow"))
    np.testing.assert_allclose(total, total[0], rtol=1e-12)
    # stored in the file ...
    run = read_run(path)
    np.testing.assert_array_equal(run.tables["kerf"]["depth"], hist.table["depth"])
    with h5py.File(path) as f:
        assert f["kerf/profiles"].shape == (3, 40)
        assert f["kerf"].attrs["surface0"] == pytest.approx(0.0, abs=1e-12)
        assert "dx" not in f["kerf"].attrs  # the run's dx is in its scene TOML, once
    # ... and as CSV, one row per snapshot / per column
    rows = list(csv.reader(open(csvs[0])))
    assert [h.split(" ")[0] for h in rows[0]] == list(KERF_COLUMNS)
    assert [float(r[2]) for r in rows[1:]] == pytest.approx(depths, abs=1e-12)
    prof = list(csv.reader(open(csvs[1])))
    assert len(prof) == 41 and len(prof[0]) == 4
    # a second analysis replaces the first
    analyse_run(path, tol=3e-5)
    assert read_run(path).tables["kerf"]["depth"][1] == 0.0  # 20 um is within the new tolerance


def test_scene_without_target_is_a_clear_error(tmp_path):
    path = tmp_path / "water.h5"
    toml = SCENE.replace('material = "ti6al4v"\nrole = "solid"', 'material = "water"\nrole = "wall"', 1)
    toml = toml.replace('material = "ti6al4v"\nrole = "clamp"', 'material = "water"\nrole = "wall"')
    s = snapshot(0.0, 0.0)
    s["mat"] = np.zeros_like(s["mat"])  # one material: water
    write_run(path, [s], toml)
    with pytest.raises(NoTargetError, match="no target"):
        analyse_run(path)


def test_bad_tolerances_name_the_field(tmp_path):
    path = tmp_path / "run.h5"
    write_run(path, [snapshot(0.0, 0.0)])
    with pytest.raises(ValueError, match="tol = -1e-06 m is out of range"):
        analyse_run(path, tol=-1e-6)
    with pytest.raises(ValueError, match="band = 1.5 is out of range"):
        analyse_run(path, band=1.5)


def test_a_scene_local_material_with_a_library_name_is_classified_by_its_kind(tmp_path):
    """The record says which rows are solid: a scene-local solid named "water" is the target, a scene-local
    fluid named "ti6al4v" is not (a guess by library name would have it the other way round)."""
    scene = parse_scene(SWAPPED)
    record = scene_record(scene, material_names(scene))
    assert record.names == ("water", "ti6al4v") and record.kinds == ("elastic", "fluid")
    assert record.failure == ("none", "none")
    depths = [0.0, 2e-5]
    snaps = [snapshot(d, 5e-5, eroded=5) for d in depths]
    # a file with the record (as awj run writes it): read as stored, the scene TOML is not parsed again
    stored = tmp_path / "stored.h5"
    write_run(stored, snaps, toml="not a scene", meta={"materials": "water,ti6al4v", "dx": DX, **record.attrs()})
    assert run_materials(read_run(stored)) == record
    hist, _ = analyse_run(stored)
    np.testing.assert_allclose(hist.table["depth"], depths, atol=1e-12)
    # a file of format < 2 (no record): the same kinds re-derived from its scene TOML
    legacy = tmp_path / "legacy.h5"
    write_run(legacy, snaps, toml=SWAPPED, meta={"materials": "water,ti6al4v"})
    assert run_materials(read_run(legacy)) == legacy_run_materials(read_run(legacy)) == record
    np.testing.assert_array_equal(analyse_run(legacy)[0].table["depth"], hist.table["depth"])


def test_the_record_decides_over_the_scene_toml(tmp_path):
    """A stored record is read as is: here it calls both rows fluid, so there is no target."""
    path = tmp_path / "run.h5"
    meta = {"materials": "ti6al4v,water", "dx": DX, "material_names": ["ti6al4v", "water"],
            "material_kinds": ["fluid", "fluid"], "material_failure": ["none", "none"]}
    write_run(path, [snapshot(0.0, 0.0)], meta=meta)
    with pytest.raises(NoTargetError):
        analyse_run(path)
