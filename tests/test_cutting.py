"""A tiny cutting run end to end: `awj run` on a grain-laden jet hitting Ti-6Al-4V writes the HDF5
(+XDMF), the kerf CSVs and the figures; the target mass is accounted for at every snapshot."""

import csv

import numpy as np
import pytest
from scenes import jet_on_plate_toml

from awj_jax.cli import main
from awj_jax.config import builtin_scenes, load_scene
from awj_jax.io import read_run
from awj_jax.scene import build

# 0.3 mm of TC4 under a 170 m/s water jet carrying one garnet triangle (h = 60 um) whose tip sticks out
# of the jet's front, 3 um above the surface: it strikes before the water does and indents the target
# (~0.25 us, about 400 steps).
TINY = jet_on_plate_toml(plate=((-1.5e-4, -1.0e-4), (1.5e-4, 0.0)), clamp=((-1.5e-4, -1.2e-4), (1.5e-4, -1.0e-4)),
                         jet=((-6.0e-5, 4.0e-5), (6.0e-5, 1.3e-4)), speed=170.0, plate_name="target", jet_first=False,
                         name="tiny-cut", lower=(-1.5e-4, -1.2e-4), upper=(1.5e-4, 1.4e-4), dx=1.0e-5, t_end=2.5e-7,
                         chunk_steps=100, snapshots=4, extra="""[[grains]]
shape = "triangle"
size = 6.0e-5
centres = [[0.0, 4.3e-5]]
velocity = [0.0, -170.0]
angles = [-1.5707963267948966]
""")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("cut")
    scene = d / "tiny.toml"
    scene.write_text(TINY)
    out = d / "tiny.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    return out


def test_outputs_exist(tiny_run):
    d, stem = tiny_run.parent, tiny_run.stem
    for name in (f"{stem}.xdmf", f"{stem}_kerf.csv", f"{stem}_profiles.csv", f"{stem}_snapshot_material.png",
                 f"{stem}_snapshot_damage.png", f"{stem}_kerf_profiles.png", f"{stem}_depth.png"):
        p = d / name
        assert p.is_file() and p.stat().st_size > 0, name
    assert (d / f"{stem}_depth.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.reader(open(d / f"{stem}_kerf.csv")))
    assert len(rows) == 1 + len(read_run(tiny_run).times)


def test_grain_dents_the_target_and_mass_is_accounted(tiny_run):
    run = read_run(tiny_run)
    k = run.tables["kerf"]
    print({c: k[c] for c in ("time", "depth", "top_width", "removed_area", "mass_detached", "mass_eroded",
                             "mass_outflow")})
    assert k["depth"][0] == 0.0
    assert k["depth"][-1] > 1e-5  # at least one column: the tip went in
    total = k["mass_connected"] + k["mass_detached"] + k["mass_eroded"] + k["mass_outflow"]
    np.testing.assert_allclose(total, total[0], rtol=1e-6)  # float32 masses summed in float64
    # the whole system: particles in the box + eroded + left the box = the initial mass (diagnostics)
    snap0, snap = run.snapshot(0), run.snapshot(-1)
    m = snap["mass"].astype(np.float64)
    inside = m[snap["active"]].sum()
    assert inside + m[~snap["active"]].sum() == pytest.approx(snap0["mass"].astype(np.float64).sum(), rel=1e-12)
    assert run.diagnostics["mass_outflow"][-1] == pytest.approx(m[~snap["active"]].sum(), rel=1e-5, abs=1e-12)


def test_cutting_scenes_compile_only_their_physics():
    for name in ("cutting", "paper-random", "paper-single-row", "paper-double-row", "paper-uniform",
                 "paper-random-600"):
        assert name in builtin_scenes()
        m = build(load_scene(name)[0]).model
        assert m.rigid and m.contact and m.solids and m.plasticity and m.failure
        assert not (m.viscosity or m.walls or m.axisymmetric or m.mirror_x or m.mirror_y or m.shifting
                    or m.node_acceleration), name
