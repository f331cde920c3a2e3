import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from awj_jax.io import RunWriter, read_run, write_xdmf
from awj_jax.xdmf import pad_name

SCENE = '# scene\n[domain]\nsize = [0.01, 0.02]   # m\nname = "jet é"\n\n'
UNITS = {"x": "m", "v": "m/s", "rho": "kg/m^3", "p": "Pa", "time": "s"}


def make_fields(n, seed, dtype=np.float64):
    rng = np.random.default_rng(seed)
    return {
        "x": rng.random((n, 2)).astype(dtype),
        "v": rng.standard_normal((n, 2)).astype(dtype),
        "rho": rng.random(n).astype(dtype) + 1000.0,
        "p": rng.standard_normal(n).astype(dtype),
        "e": rng.random(n).astype(dtype),
        "mat": rng.integers(0, 3, n).astype(np.int32),
        "active": rng.random(n) > 0.3,
        "S": rng.standard_normal((n, 2, 2)).astype(dtype),
        "T": rng.standard_normal((n, 3, 3)).astype(dtype),
    }


def write_run(path, snaps, **kwargs):
    with RunWriter(
        path, SCENE, meta={"version": "0.1", "n": 5, "dt": 1e-9}, units=UNITS, **kwargs
    ) as w:
        for step, time, fields in snaps:
            w.write_snapshot(step, time, fields)
    return path


@pytest.fixture
def snaps():
    # written out of step order on purpose; particle count changes between snapshots
    return [
        (20, 2e-6, make_fields(5, 2)),
        (0, 0.0, make_fields(5, 0, np.float32)),
        (10, 1e-6, make_fields(7, 1)),
    ]


def test_snapshot_round_trip(tmp_path, snaps):
    run = read_run(write_run(tmp_path / "run.h5", snaps))
    assert run.scene_toml == SCENE
    assert run.meta == {"version": "0.1", "n": 5, "dt": 1e-9}
    assert run.units == UNITS
    np.testing.assert_array_equal(run.steps, [0, 10, 20])
    np.testing.assert_array_equal(run.times, [0.0, 1e-6, 2e-6])
    by_step = {step: fields for step, _, fields in snaps}
    for i, step in enumerate(run.steps):
        got, want = run.snapshot(i), by_step[step]
        assert set(got) == set(want)
        for name in want:
            assert got[name].dtype == want[name].dtype, name
            np.testing.assert_array_equal(got[name], want[name])
    assert run.last_snapshot()["x"].shape == (5, 2)
    with h5py.File(tmp_path / "run.h5") as f:
        assert f["snapshots/000010/active"].dtype == np.uint8
        assert f["snapshots/000010/rho"].attrs["units"] == "kg/m^3"
        np.testing.assert_array_equal(f["snapshots/000010/xyz"][:, 2], 0.0)
        np.testing.assert_array_equal(
            f["snapshots/000010/v_xyz"][:, :2], by_step[10]["v"]
        )


def test_diagnostics_append_and_tables(tmp_path):
    path = tmp_path / "run.h5"
    with RunWriter(path, SCENE, units=UNITS) as w:
        w.append_diagnostics(
            {
                "time": np.array([0.0, 1.0]),
                "kinetic": np.array([5.0, 4.0]),
                "step": [0, 1],
            }
        )
        w.flush()
        w.append_diagnostics(
            {"time": np.array([2.0]), "kinetic": np.array([3.0]), "step": [2]}
        )
        w.append_diagnostics(
            {
                "time": np.arange(3.0, 2000.0),
                "kinetic": np.zeros(1997),
                "step": np.arange(3, 2000),
            }
        )
        w.write_table(
            "kerf", {"y": np.array([0.1, 0.2]), "width": np.array([1e-3, 2e-3])}
        )
        w.write_table(
            "kerf", {"y": np.array([0.3]), "width": np.array([3e-3])}
        )  # replaces
        w.write_table("other", {"id": np.arange(4)})
    run = read_run(path)
    np.testing.assert_array_equal(run.diagnostics["time"], np.arange(2000.0))
    np.testing.assert_array_equal(run.diagnostics["kinetic"][:4], [5.0, 4.0, 3.0, 0.0])
    np.testing.assert_array_equal(run.diagnostics["step"], np.arange(2000))
    assert {k: set(v) for k, v in run.tables.items()} == {
        "kerf": {"y", "width"},
        "other": {"id"},
    }
    np.testing.assert_array_equal(run.tables["kerf"]["width"], [3e-3])
    np.testing.assert_array_equal(run.tables["other"]["id"], np.arange(4))
    assert len(run.steps) == 0 and len(run.times) == 0
    with h5py.File(path) as f:
        assert f["diagnostics/time"].attrs["units"] == "s"


def test_xdmf_matches_hdf5(tmp_path, snaps):
    path = write_run(tmp_path / "run.h5", snaps)
    root = ET.parse(tmp_path / "run.xdmf").getroot()
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    (coll,) = [g for g in root.iter("Grid") if g.get("GridType") == "Collection"]
    assert coll.get("CollectionType") == "Temporal"
    grids = coll.findall("Grid")
    assert [float(g.find("Time").get("Value")) for g in grids] == [0.0, 1e-6, 2e-6]
    assert [int(g.find("Topology").get("NumberOfElements")) for g in grids] == [5, 7, 5]
    n_checked = 0
    with h5py.File(path) as f:
        for grid, n in zip(grids, [5, 7, 5]):
            assert grid.find("Topology").get("TopologyType") == "Polyvertex"
            assert grid.find("Geometry").get("GeometryType") == "XYZ"
            assert grid.find("Geometry/DataItem").get("Dimensions") == f"{n} 3"
            atts = {a.get("Name"): a for a in grid.findall("Attribute")}
            assert {
                "v",
                "rho",
                "p",
                "e",
                "mat",
                "active",
                "T",
                "S_0_0",
                "S_1_1",
            } <= set(atts)
            assert atts["v"].get("AttributeType") == "Vector"
            assert atts["rho"].get("AttributeType") == "Scalar"
            assert atts["T"].get("AttributeType") == "Tensor"
            for item in grid.iter("DataItem"):
                if item.get("Format") != "HDF":
                    continue
                fname, dset = item.text.strip().split(":")
                assert fname == "run.h5"
                assert dset in f, dset
                assert list(f[dset].shape) == [
                    int(d) for d in item.get("Dimensions").split()
                ]
                assert int(item.get("Precision")) == f[dset].dtype.itemsize
                n_checked += 1
            slab = atts["S_0_1"].find("DataItem")
            assert (
                slab.get("ItemType") == "HyperSlab"
                and slab.get("Dimensions") == f"{n} 1 1"
            )
            assert slab.find("DataItem").text.split() == [
                "0",
                "0",
                "1",
                "1",
                "1",
                "1",
                str(n),
                "1",
                "1",
            ]
    assert n_checked > 3 * 10


def test_xdmf_refreshed_on_flush(tmp_path):
    path = tmp_path / "run.h5"
    w = RunWriter(path, SCENE)
    partial_xdmf = tmp_path / "run.partial.xdmf"
    assert (
        ET.parse(partial_xdmf).getroot().find("Domain/Grid").findall("Grid")
        == []
    )
    w.write_snapshot(0, 0.0, {"x": np.zeros((3, 2))})
    # the run "crashes" here: the partial file's sidecar already describes snapshot 0; nothing at path yet
    root = ET.parse(partial_xdmf).getroot()
    assert len(root.find("Domain/Grid").findall("Grid")) == 1
    assert "run.h5.partial:" in root.find(".//DataItem").text
    assert not path.exists() and not (tmp_path / "run.xdmf").exists()
    assert not list(tmp_path.glob("*.tmp"))
    w.write_snapshot(1, 0.5, {"x": np.zeros((3, 3))})
    w.close()
    w.close()
    grids = (
        ET.parse(tmp_path / "run.xdmf").getroot().find("Domain/Grid").findall("Grid")
    )
    assert grids[1].find("Geometry/DataItem").text.endswith("/snapshots/000001/x")
    (tmp_path / "run.xdmf").unlink()
    assert write_xdmf(path) == tmp_path / "run.xdmf"
    assert (
        len(
            ET.parse(tmp_path / "run.xdmf")
            .getroot()
            .find("Domain/Grid")
            .findall("Grid")
        )
        == 2
    )


def test_errors(tmp_path):
    path = tmp_path / "run.h5"
    with RunWriter(path, SCENE) as w:
        with pytest.raises(ValueError, match=r"'rho'.*\(4,\).*\(5, 2\)"):
            w.write_snapshot(0, 0.0, {"x": np.zeros((5, 2)), "rho": np.zeros(4)})
        with pytest.raises(ValueError, match="'x'"):
            w.write_snapshot(0, 0.0, {"rho": np.zeros(5)})
        with pytest.raises(ValueError, match="'x'"):
            w.write_snapshot(0, 0.0, {"x": np.zeros(5)})
        with pytest.raises(ValueError, match="reserved"):
            w.write_snapshot(
                0,
                0.0,
                {
                    "x": np.zeros((5, 2)),
                    "v": np.zeros((5, 2)),
                    "v_xyz": np.zeros((5, 3)),
                },
            )
        with pytest.raises(TypeError, match="'name'"):
            w.write_snapshot(
                0, 0.0, {"x": np.zeros((5, 2)), "name": np.array(["a"] * 5)}
            )
        w.write_snapshot(0, 0.0, {"x": np.zeros((5, 2))})
        with pytest.raises(ValueError, match="already written"):
            w.write_snapshot(0, 1.0, {"x": np.zeros((5, 2))})
        w.append_diagnostics({"a": [1.0], "b": [2.0]})
        with pytest.raises(ValueError, match="equal length"):
            w.append_diagnostics({"a": [1.0, 2.0], "b": [2.0]})
        with pytest.raises(ValueError, match="differ"):
            w.append_diagnostics({"a": [1.0]})
        with pytest.raises(ValueError, match="equal length"):
            w.write_table("t", {"a": np.zeros(3), "b": np.zeros(2)})
    assert len(read_run(path).steps) == 1  # failed writes left nothing behind
    with pytest.raises(FileExistsError, match="run.h5"):
        RunWriter(path, SCENE)
    with pytest.raises(TypeError, match="'bad'"):
        RunWriter(tmp_path / "other.h5", SCENE, meta={"bad": [1, 2]})
    RunWriter(path, "new", overwrite=True).close()
    assert read_run(path).scene_toml == "new"


def test_meta_holds_lists_of_str_and_the_run_meta_material_record(tmp_path):
    """/meta takes lists of str (the material record: one str per material row, h5py-readable); awj run's
    meta (simulate.run_meta) carries the record of its scene, and the file says format 2."""
    from types import SimpleNamespace

    from helpers import periodic_box_toml

    from awj_jax.config import parse_scene
    from awj_jax.io import FORMAT_VERSION
    from awj_jax.material_record import ATTRS, read_record, scene_record
    from awj_jax.scene import material_names
    from awj_jax.simulate import run_meta

    scene = parse_scene(periodic_box_toml())
    meta = run_meta(scene, SimpleNamespace(built=SimpleNamespace(particles=SimpleNamespace(n=0))))  # not built
    record = scene_record(scene, material_names(scene))
    assert read_record(meta) == record and record.names == tuple(meta["materials"].split(","))
    assert record.kinds == ("fluid",) and record.failure == ("none",)
    path = tmp_path / "run.h5"
    with RunWriter(path, SCENE, meta=meta) as w:
        w.write_snapshot(0, 0.0, {"x": np.zeros((3, 2)), "mat": np.zeros(3, np.int32)})
    run = read_run(path)
    assert {k: run.meta[k] for k in ATTRS} == record.attrs() and read_record(run.meta) == record
    with h5py.File(path) as f:
        assert f.attrs["format_version"] == FORMAT_VERSION == 2
        assert list(f["meta"].attrs["material_kinds"]) == ["fluid"]
    with pytest.raises(TypeError, match="'bad'"), RunWriter(tmp_path / "bad.h5", SCENE, meta={"bad": [1, 2]}):
        pass


def test_the_spacing_of_a_run_file_one_rule(tmp_path):
    """RunData.spacing: the resolved scene TOML's discretisation.dx, else (a file written before dx was
    stored once) meta 'dx', else the TOML as written; None where none holds a positive number (kerf_history
    and the figures both read it)."""
    def spacing(toml, meta):
        path = tmp_path / f"run{len(list(tmp_path.iterdir()))}.h5"
        with RunWriter(path, toml, meta=meta) as w:
            w.write_snapshot(0, 0.0, {"x": np.zeros((2, 2))})
        return read_run(path).spacing()

    written = "[discretisation]\ndx = 3e-5\n"
    assert spacing(written, {"resolved_toml": "[discretisation]\ndx = 2e-5\n"}) == 2e-5
    assert spacing(written, {"dx": 1e-5, "resolved_toml": "[discretisation]\ndx = 2e-5\n"}) == 2e-5
    assert spacing(written, {"dx": 1e-5}) == 1e-5  # an old-style file: meta 'dx', no resolved TOML
    assert spacing(written, {"dx": 1e-5, "resolved_toml": "not toml ["}) == 1e-5
    assert spacing(written, {"dx": True, "resolved_toml": "not toml ["}) == 3e-5
    assert spacing("not a scene", {"dx": -1.0}) is None


def test_a_run_file_written_now_holds_dx_once(tmp_path):
    """run_meta stores no 'dx' of its own: the resolved scene TOML holds it, and spacing reads it back; an
    old-style file (meta 'dx' and the /kerf attr, as awj run wrote them) still reads."""
    from scenes import periodic_box_toml

    from awj_jax.config import parse_scene
    from awj_jax.simulate import prepare, run_meta

    text = periodic_box_toml(n=16, dx=2.5e-5, precision="float32")
    scene = parse_scene(text)
    meta = run_meta(scene, prepare(scene))
    assert "dx" not in meta and "dx = 2.5e-05" in meta["resolved_toml"]
    path = tmp_path / "now.h5"
    with RunWriter(path, text, meta=meta) as w:
        w.write_snapshot(0, 0.0, {"x": np.zeros((2, 2))})
    with h5py.File(path) as f:
        assert "dx" not in f["meta"].attrs
    assert read_run(path).spacing() == 2.5e-5
    old = tmp_path / "old.h5"
    with RunWriter(old, "", meta={"dx": 2.5e-5}) as w:
        w.write_snapshot(0, 0.0, {"x": np.zeros((2, 2))})
    with h5py.File(old, "a") as f:
        g = f.create_group("kerf")
        g.create_dataset("centres", data=np.zeros(2))
        g.create_dataset("profiles", data=np.zeros((1, 2)))
        g.attrs.update({"surface0": 0.0, "dx": 2.5e-5})
    from awj_jax.plots import read_kerf

    assert read_run(old).spacing() == 2.5e-5 and read_kerf(read_run(old))["dx"] == 2.5e-5


def test_a_snapshot_cut_short_by_a_kill_is_left_out_and_dropped_on_resume(tmp_path):
    """A process killed while it wrote a snapshot can leave an entry that does not resolve (a link to an object
    never written) or a group without its attributes or positions: read_run lists the complete snapshots only,
    and the resume from a checkpoint deletes what came after it, so the run writes that step again."""
    import h5py

    path = tmp_path / "run.h5"
    w = RunWriter(path, SCENE)
    for step in (0, 10):
        w.write_snapshot(step, 1e-9 * step, {"x": np.zeros((3, 2)), "v": np.ones((3, 2))})
    w.append_diagnostics({"time": np.array([0.0, 1e-8])})
    w._f.close()  # killed: no close(), the file stays partial
    with h5py.File(tmp_path / "run.h5.partial", "a") as f:
        f["snapshots"]["000020"] = h5py.SoftLink("/nowhere")  # the entry of a snapshot never written
        g = f["snapshots"].create_group("000030")  # a group whose attributes and positions never came
        g.create_dataset("v", data=np.ones((3, 2)))
    part = read_run(tmp_path / "run.h5.partial")
    assert part.steps.tolist() == [0, 10] and part.times.tolist() == [0.0, 1e-8]
    assert pad_name("x") == "xyz" and set(part.snapshot(-1)) == {"x", "v"}
    w = RunWriter.resume(path, diag_rows=2, last_step=10)
    assert w.snapshot_steps == [0, 10]
    w.write_snapshot(20, 2e-8, {"x": np.zeros((3, 2)), "v": np.ones((3, 2))})  # the step written again
    w.close()
    assert read_run(path).steps.tolist() == [0, 10, 20]
