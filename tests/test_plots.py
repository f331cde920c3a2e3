"""awj_jax.plots and ``awj plot`` on tiny synthetic run files (written with RunWriter, kerf data with h5py)."""

from pathlib import Path

import h5py
import matplotlib

matplotlib.use("Agg")

import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scenes import SWAPPED_MATERIALS, block, scene_toml

from awj_jax import plots  # noqa: E402
from awj_jax.cli import main  # noqa: E402
from awj_jax.io import RunWriter, read_run  # noqa: E402
from awj_jax.material_record import MaterialRecord, read_record  # noqa: E402

DX = 25e-6
SURFACE0 = 8 * DX  # top of the target block (its particles' centres at (k + 0.5) dx)
TIMES = (0.0, 1e-6, 2e-6)
STEPS = (0, 100, 200)
AREAS = (0.0, 1.0e-9, 3.0e-9)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _fields(k: int, solids: bool = True) -> dict:
    """Snapshot k of 200 particles: a 16 x 8 target (mat 0), 60 water (mat 1) and 12 grain nodes above it."""
    rng = np.random.default_rng(k)
    gx, gy = np.meshgrid((np.arange(16) - 7.5) * DX, (np.arange(8) + 0.5) * DX)
    target = np.column_stack([gx.ravel(), gy.ravel()])
    water = np.column_stack([rng.uniform(-4, 4, 60) * DX, SURFACE0 + rng.uniform(1, 8, 60) * DX])
    grain = np.column_stack([np.linspace(-1.5, 1.5, 12) * DX, SURFACE0 + (3 - k + np.sin(np.arange(12))) * DX])
    x = np.vstack([target, water, grain])
    n, nt = len(x), len(target)
    mat = np.r_[np.zeros(nt, np.int32), np.ones(n - nt, np.int32)]
    body = np.r_[-np.ones(nt + 60, np.int32), np.zeros(12, np.int32)]
    f = {"x": x, "v": rng.standard_normal((n, 2)), "rho": np.full(n, 1000.0), "p": rng.standard_normal(n) * 1e8,
         "mass": np.full(n, 1e-6), "mat": mat, "active": np.ones(n, bool), "wall": np.zeros(n, bool),
         "body": body, "pid": np.arange(n)}
    if solids:
        damage = np.zeros(n)
        damage[:nt] = np.clip(rng.random(nt) * 0.5 * k, 0, 1)
        damage[nt - 10:nt - 7] = 1.0 if k == 2 else damage[nt - 10:nt - 7]  # three failed at the surface
        f.update(damage=damage, failed=damage >= 1.0, von_mises=np.r_[rng.random(nt) * 1e9, np.zeros(n - nt)],
                 eps_p=damage * 0.1, T=np.full(n, 293.0))
    return f


def _write(path, solids=True, kerf=True, meta=None):
    meta = {"materials": "ti6al4v,water" if solids else "water", **(meta or {})}
    with RunWriter(path, "# synthetic\n", meta=meta, units={"x": "m", "p": "Pa"}) as w:
        for k, (step, t) in enumerate(zip(STEPS, TIMES)):
            f = _fields(k, solids)
            if not solids:
                f["mat"] = np.zeros_like(f["mat"])
            w.write_snapshot(step, t, f)
        w.append_diagnostics({"time": np.array(TIMES), "kinetic": np.ones(3), "p_max": np.ones(3),
                              "n_active": np.full(3, 200)})
    if kerf:
        centres = (np.arange(16) - 7.5) * DX
        profiles = np.array([np.full(16, SURFACE0) - d * DX * np.exp(-(centres / (3 * DX)) ** 2) for d in (0, 1, 3)])
        profiles[2, 8] = np.nan  # an empty column
        with h5py.File(path, "a") as f:
            g = f.create_group("kerf")
            g.create_dataset("centres", data=centres)
            g.create_dataset("profiles", data=profiles)
            g.create_dataset("time", data=np.array(TIMES))
            g.attrs["surface0"] = SURFACE0
            g.attrs["dx"] = DX
            t = f["tables"].create_group("kerf")
            cols = {"time": np.array(TIMES), "step": np.array(STEPS), "depth": np.array([0.0, 1.0, 3.0]) * DX,
                    "top_width": np.array([0.0, 4.0, 6.0]) * DX, "bottom_width": np.array([0.0, 1.0, 2.0]) * DX,
                    "taper_deg": np.array([0.0, 30.0, 20.0]), "removed_area": np.array(AREAS),
                    "wall_roughness": np.full(3, np.nan), "x_deepest": np.zeros(3), "mass_intact": np.ones(3),
                    "mass_eroded": np.zeros(3), "mass_outflow": np.zeros(3)}
            for name, col in cols.items():
                t.create_dataset(name, data=col)
    return path


@pytest.fixture
def run_path(tmp_path):
    return _write(tmp_path / "cut.h5")


def _check_png(p):
    assert p.is_file() and p.stat().st_size > 1000
    assert p.read_bytes()[:8] == PNG_SIGNATURE
    img = mpimg.imread(p)
    assert img.ndim == 3 and img.shape[2] in (3, 4) and img.shape[0] > 100 and img.shape[1] > 100


def test_plot_run_writes_all_pngs(run_path, tmp_path):
    out = tmp_path / "figs"
    before = set(plt.get_fignums())
    written = plots.plot_run(run_path, out)
    names = sorted(p.name for p in written)
    expected = sorted([f"cut_snapshot_{c}.png" for c in plots.COLORS] + ["cut_kerf_profiles.png", "cut_depth.png"])
    assert names == expected
    for p in written:
        assert p.parent == out
        _check_png(p)
    assert set(plt.get_fignums()) == before  # plot_run leaves no pyplot figures open


def test_unknown_colour_names_the_allowed_values(run_path):
    with pytest.raises(ValueError, match="material, damage, pressure, von_mises"):
        plots.plot_snapshot(read_run(run_path), color="speed")
    with pytest.raises(ValueError, match="allowed values"):
        plots.plot_run(run_path, colors=("material", "speed"))
    with pytest.raises(ValueError, match="allowed values"):
        plots.plot_layouts([run_path], color="speed")


def test_water_only_run_without_kerf(tmp_path):
    path = _write(tmp_path / "jet.h5", solids=False, kerf=False)
    run = read_run(path)
    with pytest.raises(ValueError, match="damage"):
        plots.plot_snapshot(run, color="damage")
    with pytest.raises(plots.KerfDataMissing):
        plots.plot_depth(run)
    with pytest.raises(plots.KerfDataMissing):
        plots.plot_kerf_profiles(run)
    written = plots.plot_run(path)  # next to the run file
    assert sorted(p.name for p in written) == ["jet_snapshot_material.png", "jet_snapshot_pressure.png"]
    for p in written:
        assert p.parent == tmp_path
        _check_png(p)


def test_plot_snapshot_window_and_fields(run_path):
    run = read_run(run_path)
    fig, axes = plt.subplots(1, 3)
    try:
        ax = plots.plot_snapshot(run, 1, "damage", ax=axes[0], window=((-4 * DX, 4 * DX), (0.0, 12 * DX)))
        assert ax is axes[0]
        assert ax.get_xlim() == pytest.approx((-4 * DX, 4 * DX))
        assert "1 µs" in ax.get_title() and "µm" in ax.get_xlabel()
        assert len(fig.axes) == 4  # the colourbar's axes
        ax = plots.plot_snapshot(run, color="material", ax=axes[1])
        assert [t.get_text() for t in ax.get_legend().get_texts()] == ["ti6al4v", "water", "grain", "failed"]
        plots.plot_snapshot(run, color="von_mises", ax=axes[2])
    finally:
        plt.close(fig)


def test_particle_spacing(tmp_path, run_path):
    est = plots.particle_spacing(read_run(run_path))  # no dx in meta or TOML: nearest-neighbour estimate
    assert est == pytest.approx(DX, rel=1e-6)
    path = _write(tmp_path / "meta.h5", kerf=False, meta={"dx": 1e-5})
    assert plots.particle_spacing(read_run(path)) == 1e-5


def test_material_names_default(tmp_path):
    path = tmp_path / "bare.h5"
    with RunWriter(path, "", meta={}) as w:
        w.write_snapshot(0, 0.0, _fields(0))
    assert plots.material_names(read_run(path)) == ["material 0", "material 1"]


def test_pick_closest():
    assert plots.pick_closest([0.0, 1e-9, 3e-9, np.nan], [0.9e-9, 2.6e-9, 1.0, 0.0]) == [1, 2, 2, 0]
    assert plots.pick_closest([0.0, 1.0, 2.0], 1.4) == [1]
    with pytest.raises(ValueError):
        plots.pick_closest([np.nan], [1.0])


def test_snapshot_removed_area(run_path):
    run = read_run(run_path)
    np.testing.assert_allclose(plots.snapshot_removed_area(run), AREAS)
    with h5py.File(run_path, "a") as f:  # a table at other steps: interpolated at the snapshot times
        del f["tables/kerf/step"]
        f["tables/kerf/time"][...] = np.array([0.0, 2e-6, 4e-6])
    np.testing.assert_allclose(plots.snapshot_removed_area(read_run(run_path)), [0.0, 0.5e-9, 1e-9])


def test_plot_layouts_compares_at_equal_removed_area(run_path, tmp_path):
    other = _write(tmp_path / "other.h5")
    with h5py.File(other, "a") as f:  # the second run removes material faster
        f["tables/kerf/removed_area"][...] = np.array([0.0, 2.8e-9, 6e-9])
    fig = plots.plot_layouts([run_path, other], ["A", "B"], at_removed_area=[1e-9, 3e-9])
    try:
        panels = [ax for ax in fig.axes if ax.get_title()]
        assert len(panels) == 4
        titles = [ax.get_title() for ax in panels]  # row-major: (row 0: A, B), (row 1: A, B)
        assert titles[0].startswith("A\n") and "t = 1 µs" in titles[0]
        assert titles[1].startswith("B\n") and "t = 0 µs" in titles[1]  # B's 0 is closer to 1e-9 than 2.8e-9
        assert "t = 2 µs" in titles[2] and "A = 3000 µm²" in titles[2]
        assert "t = 1 µs" in titles[3] and "A = 2800 µm²" in titles[3]
        x0, x1 = panels[0].get_xlim()
        assert x1 - x0 == pytest.approx(12 * DX)  # +- the largest top width, 6 dx
        y0, y1 = panels[0].get_ylim()
        assert y1 > SURFACE0 > SURFACE0 - 4.5 * DX > y0
    finally:
        plt.close(fig)
    fig = plots.plot_layouts([run_path], n_rows=2, color="material")  # equal fractions of the end time
    try:
        titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
        assert "t = 1 µs" in titles[0] and "t = 2 µs" in titles[1]
    finally:
        plt.close(fig)


def test_cli_plot(run_path, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["plot", str(run_path), "--out", str(out), "--color", "material,damage", "--snapshot", "1"]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(printed) == sorted(str(out / f"cut_{n}.png") for n in
                                     ("snapshot_material", "snapshot_damage", "kerf_profiles", "depth"))
    for p in printed:
        _check_png(Path(p))
    assert main(["plot", str(tmp_path / "missing.h5")]) == 2
    assert "missing.h5" in capsys.readouterr().err
    assert main(["plot", str(run_path), "--color", "speed"]) == 2
    assert main(["plot", str(run_path), "--snapshot", "3"]) == 2
    assert "out of range" in capsys.readouterr().err


# a scene whose scene-local "water" is an elastic solid (the target) and whose scene-local "ti6al4v" is a
# fluid: library names of the other kind
SWAPPED = scene_toml(block("water", (-4e-4, 0.0), (4e-4, 2e-4), role="solid"),
                     block("ti6al4v", (-1e-4, 2.5e-4), (1e-4, 4e-4)), lower=(-4e-4, -1e-4), upper=(4e-4, 5e-4),
                     dx=DX, name="swapped", t_end=2e-6, extra=SWAPPED_MATERIALS)


def _legend_colours(ax) -> dict[str, tuple]:
    return {t.get_text(): matplotlib.colors.to_rgba(h.get_color())
            for t, h in zip(ax.get_legend().get_texts(), ax.get_legend().legend_handles)}


def test_a_scene_local_material_with_a_library_name_is_drawn_by_its_kind(tmp_path):
    """mat 0 is a scene-local fluid named "ti6al4v", mat 1 a scene-local solid named "water": coloured by the
    file's material record, or (a file of format < 2) by the kinds re-derived from its scene TOML, not by the
    library's "water"."""
    fluid_blue = matplotlib.colors.to_rgba(plots.style.FLUID_COLOUR)
    record = MaterialRecord(names=("ti6al4v", "water"), kinds=("fluid", "elastic"), failure=("none", "none"))
    stored = tmp_path / "stored.h5"
    with RunWriter(stored, "# not a scene\n", meta={"materials": "ti6al4v,water", **record.attrs()}) as w:
        w.write_snapshot(0, 0.0, _fields(1))
    legacy = tmp_path / "legacy.h5"
    with RunWriter(legacy, SWAPPED, meta={"materials": "ti6al4v,water"}) as w:
        w.write_snapshot(0, 0.0, _fields(1))
    for path in (stored, legacy):
        run = read_run(path)
        assert plots.materials_of(run).kinds == ("fluid", "elastic")
        snap = run.snapshot(0)
        np.testing.assert_array_equal(plots.classify.fluid_particles(snap, plots.materials_of(run)), snap["mat"] == 0)
        fig, ax = plt.subplots()
        try:
            colours = _legend_colours(plots.plot_snapshot(run, color="material", ax=ax))
        finally:
            plt.close(fig)
        assert colours["ti6al4v"] == fluid_blue and colours["water"] != fluid_blue
    # a file of format < 2 whose TOML is no scene: the names resolve in the library (water is a fluid)
    guessed = tmp_path / "guessed.h5"
    with RunWriter(guessed, "# not a scene\n", meta={"materials": "ti6al4v,water,gold"}) as w:
        w.write_snapshot(0, 0.0, _fields(1))
    assert plots.materials_of(read_run(guessed)).kinds == ("plastic", "fluid", "unknown")


def test_material_record_of_a_run_file_names_each_row(run_path):
    assert read_record(read_run(run_path).meta) is None  # written without one (as before format 2)
    record = plots.materials_of(run_path)
    assert record.names == ("ti6al4v", "water") and record.kinds == ("plastic", "fluid")
    assert record.failure == ("johnson-cook", "none")
