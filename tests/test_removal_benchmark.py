"""benchmarks/removal.py's pure helpers: the ensemble statistics, the threshold bracket, the movement with dx and
the cache's atomic write (no simulation)."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.fixture(scope="module")
def removal():
    sys.path.insert(0, str(BENCH))
    spec = importlib.util.spec_from_file_location("removal_under_test", BENCH / "removal.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_ensemble_is_the_student_t_interval_of_the_mean(removal):
    e = removal.ensemble([1.0, 2.0, 3.0])
    assert e["mean"] == pytest.approx(2.0) and e["std"] == pytest.approx(1.0) and e["n"] == 3
    half = 4.302652729911275 / math.sqrt(3.0)  # t_{0.975, 2} sd / sqrt(n)
    assert e["ci95_low"] == pytest.approx(2.0 - half) and e["ci95_high"] == pytest.approx(2.0 + half)
    assert e["values"] == [1.0, 2.0, 3.0]
    zero = removal.ensemble([0.0, 0.0, 0.0])
    assert zero["mean"] == 0.0 and zero["ci95_low"] == 0.0 and zero["ci95_high"] == 0.0


def test_threshold_brackets_the_lowest_removal(removal):
    table = {300.0: [1.0, 2.0, 3.0], 100.0: [0.0, 0.0, 0.0], 170.0: [0.0, 0.5, 0.0], 130.0: [0.0, 0.0, 0.0],
             200.0: [0.1, 0.2, 0.3]}
    th = removal.threshold(table)
    assert th["bracket"] == [130.0, 170.0] and th["lowest_removing"] == 170.0
    assert th["lowest_all"] == 200.0 and th["non_monotone"] == []
    assert th["estimate"] == pytest.approx(150.0) and th["half_width"] == pytest.approx(20.0)
    assert removal.bisection_speed(th, 10.0) == 150.0
    assert removal.bisection_speed(th, 40.0) is None  # the bracket is no wider than the resolution


def test_threshold_open_brackets_and_a_gap(removal):
    below = removal.threshold({100.0: [1.0], 200.0: [2.0]})  # removal at the lowest speed of the ladder
    assert below["bracket"] == [None, 100.0] and below["estimate"] is None
    assert removal.bisection_speed(below, 1.0) == 70.0  # open below: on down the ladder
    assert removal.bisection_speed({"bracket": [None, 25.0]}, 1.0) is None  # not below the floor
    none = removal.threshold({100.0: [0.0, 0.0], 200.0: [0.0, 0.0]})
    assert none["bracket"] == [200.0, None] and none["lowest_removing"] is None and none["lowest_all"] is None
    assert removal.bisection_speed(none, 1.0) is None
    gap = removal.threshold({100.0: [0.0], 150.0: [1.0], 200.0: [0.0], 250.0: [2.0]})
    assert gap["bracket"] == [100.0, 150.0] and gap["non_monotone"] == [200.0]


def test_verdict_against_the_criterion(removal):
    assert removal.verdict(0.12, 0.30) == "moves" and removal.verdict(-0.5, -0.11) == "moves"
    assert removal.verdict(-0.05, 0.08) == "within"
    assert removal.verdict(0.05, 0.2) == "undecided" and removal.verdict(math.nan, 0.0) == "undecided"


def test_bracket_change_spans_every_pair_of_speeds(removal):
    a = {"bracket": [130.0, 170.0]}
    b = {"bracket": [70.0, 100.0]}
    c = removal.bracket_change(a, b)
    assert c["low"] == pytest.approx(70.0 / 170.0 - 1.0) and c["high"] == pytest.approx(100.0 / 130.0 - 1.0)
    assert c["rel_change"] == pytest.approx(170.0 / 300.0 - 1.0) and c["verdict"] == "moves"
    assert removal.bracket_change(a, {"bracket": [None, 70.0]})["verdict"] == "undecided"


def test_ratio_change_of_two_ensembles(removal):
    a = removal.ensemble([1.0, 1.0, 1.0])
    b = removal.ensemble([1.5, 1.5, 1.5])
    r = removal.ratio_change(a, b)
    assert r["rel_change"] == pytest.approx(0.5) and r["ci95_low"] == pytest.approx(0.5)
    assert r["verdict"] == "moves"
    wide = removal.ratio_change(removal.ensemble([0.5, 1.0, 1.5]), removal.ensemble([0.9, 1.0, 1.2]))
    assert wide["ci95_low"] < -0.10 < 0.10 < wide["ci95_high"] and wide["verdict"] == "undecided"
    assert math.isnan(removal.ratio_change(removal.ensemble([0.0, 0.0]), b)["rel_change"])


def test_summarise_and_movement_from_a_table_of_runs(removal):
    runs = []
    for dx, scale in ((10e-6, 1.0), (5e-6, 1.05)):
        for v, base in ((100.0, 0.0), (300.0, 1.0), (600.0, 3.0)):
            for o, wiggle in ((0.0, 0.99), (0.5, 1.01)):
                m = base * scale * wiggle
                runs.append({"dx": dx, "speed": v, "offset": o, "t_end": 1e-6, "removed_kg_m": m,
                             "erosion_ratio": m / 2.0, "n_failed": int(m > 0), "settled": True, "separated": True,
                             "particles": 10, "side_over_dx": 1e-4 / dx, "spacings": [[dx, dx]], "grain_vy_end": 40.0,
                             "wall_s": 1.0, "target_mass_kg_m": 8.0, "grain_mass_kg_m": 2.0})
    per_dx = removal.summarise(runs, target_area=4.0 * (10e-6) ** 2)  # the target: 4 particles at dx 10 um
    assert per_dx["10um"]["particle_mass_kg_m"] == pytest.approx(2.0) and per_dx["5um"]["E_of_one_particle"] == 0.25
    assert list(per_dx) == ["10um", "5um"]
    assert per_dx["10um"]["threshold"]["bracket"] == [100.0, 300.0]
    assert per_dx["5um"]["speeds"]["300"]["erosion_ratio"]["mean"] == pytest.approx(0.525)
    move = removal.movement(per_dx)["10um->5um"]
    assert move["E_300"]["rel_change"] == pytest.approx(0.05) and move["threshold"]["rel_change"] == 0.0
    assert removal.overall_verdict({"x": move}) in ("within", "undecided")
    assert removal.overall_verdict({"x": {"a": {"verdict": "within"}, "b": {"verdict": "moves"}}}) == "moves"


def test_atomic_write_leaves_no_part_and_a_part_is_no_run(removal, tmp_path):
    path = tmp_path / "run.json"
    assert removal.read_cached(path) is None
    (tmp_path / "run.json.part").write_text("{\"half\":")  # what a run killed mid-write leaves
    assert removal.read_cached(path) is None
    removal.atomic_write_json(path, {"a": [1, 2]})
    assert json.loads(path.read_text()) == {"a": [1, 2]} and not (tmp_path / "run.json.part").exists()
    removal.atomic_write_json(path, {"a": 3})
    assert removal.read_cached(path) == {"a": 3}


def test_plan_runs_the_erosion_speeds_first_and_the_end_time_covers_the_flight(removal):
    first, later = removal.plan([10e-6, 5e-6], [70.0, 300.0, 400.0, 600.0], [0.0, 0.5])
    assert [r[1] for r in first[:8]] == [300.0] * 4 + [600.0] * 4 and {r[1] for r in first[8:]} == {70.0}
    assert {r[1] for r in later} == {400.0} and len(first) + len(later) == 16
    for v in (70.0, 170.0, 600.0):
        assert removal.t_end_for(v) > removal.GAP / v + 0.2e-6
    assert removal.run_key(5e-6, 170.0, 1.0 / 3.0) == "dx5_v170_o0.333"
    assert np.isclose(removal.t_end_for(600.0), removal.GAP / 600.0 + removal.AFTER_CONTACT)


@pytest.mark.parametrize("argv, named", [(["--until", "25:99"], "--until"), (["--dx", "0"], "--dx"),
                                         (["--speeds", "nan"], "--speeds"), (["--offsets", "1.0"], "--offsets"),
                                         (["--bisect", "-1"], "--bisect")])
def test_an_argument_out_of_range_is_one_line_before_any_run(removal, tmp_path, capsys, argv, named):
    """A bad --until, --dx, --speeds, --offsets or --bisect exits 2 with one line naming it, before any run or
    any file is written."""
    with pytest.raises(SystemExit) as exc:
        removal.main([*argv, "--work", str(tmp_path / "w"), "--out", str(tmp_path / "r.json")])
    assert exc.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert named in last and "removal.py: error:" in last
    assert not (tmp_path / "r.json").exists() and not (tmp_path / "w").exists()
