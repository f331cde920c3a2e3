"""benchmarks/damage_field.py's geometry and argument checks (no simulation): the rounded tip is tangent to the
triangle's edges, keeps the triangle elsewhere and lifts the lowest point by its radius."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import damage_field  # noqa: E402


def _area(poly):
    return 0.5 * float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1]))


@pytest.mark.parametrize("r", [5e-6, 20e-6])
def test_the_rounded_tip_is_an_arc_tangent_to_both_edges(r):
    h = 1e-4
    a = 2 * h / 3
    poly = damage_field.rounded_triangle(h, r)
    assert _area(poly) > 0  # counter-clockwise
    assert poly[:, 1].min() == pytest.approx(-a + r, rel=1e-12)  # the lowest point rises by r
    corners, arc = poly[:2], poly[2:]  # upper right, upper left, then the arc from left to right
    centre = np.array([0.0, -a + 2 * r])
    np.testing.assert_allclose(np.linalg.norm(arc - centre, axis=1), r, rtol=1e-12)
    # the arc's ends lie on the edges from the sharp tip to the upper corners (tangency: the edge's distance
    # from the centre is r, and the end is the foot of that perpendicular)
    for end, corner in ((arc[0], corners[1]), (arc[-1], corners[0])):
        tip = np.array([0.0, -a])
        edge = (corner - tip) / np.linalg.norm(corner - tip)
        foot = tip + np.dot(centre - tip, edge) * edge
        np.testing.assert_allclose(end, foot, atol=1e-12 * h)
    # the area lost is that between the two tangents and the arc: r^2 (cot 30 deg - (pi - 60 deg) / 2)
    sharp = math.sqrt(3) / 4 * (h / math.cos(math.pi / 6)) ** 2
    lost = r * r * (1 / math.tan(math.pi / 6) - (math.pi - math.pi / 3) / 2)
    assert _area(poly) == pytest.approx(sharp - lost, rel=2e-3)  # 16 chords under the arc


@pytest.mark.parametrize("argv, fragment", [(["--dx", "0"], "--dx 0"), (["--tip-radius=-1e-6"], "--tip-radius"),
                                            (["--speed", "-5"], "--speed -5")])
def test_out_of_range_arguments_are_one_line_before_any_run(argv, fragment, tmp_path, capsys):
    assert damage_field.main(argv + ["--work", str(tmp_path / "w"), "--out", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and fragment in err and "out of range" in err
    assert not (tmp_path / "w").exists() and not (tmp_path / "o.json").exists()
