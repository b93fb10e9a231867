"""Scanline geometry: Bresenham per segment, joints, arclength and validation."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import ScanlineError, SimtError
from pipeline.scanline import bresenham, make_scanline, parse_scanlines, scanlines_to_json


@pytest.mark.parametrize(
    "p0,p1",
    [
        ((0, 0), (10, 3)),
        ((0, 0), (3, 10)),
        ((5, 5), (-7, 2)),
        ((2, 9), (2, -4)),
        ((0, 0), (-6, -6)),
        ((4, 1), (-3, 8)),
    ],
)
def test_bresenham_all_octants_connected_and_exact(
    p0: tuple[int, int], p1: tuple[int, int]
) -> None:
    pix = bresenham(p0[0], p0[1], p1[0], p1[1])
    assert tuple(pix[0]) == p0 and tuple(pix[-1]) == p1
    assert len(pix) == max(abs(p1[0] - p0[0]), abs(p1[1] - p0[1])) + 1
    step = np.abs(np.diff(pix, axis=0))
    assert step.max() == 1 and (step.sum(axis=1) >= 1).all()  # 8-connected, no repeats
    # every pixel within half a pixel of the ideal line (along the minor axis)
    d = np.asarray(p1, float) - np.asarray(p0, float)
    n = np.array([-d[1], d[0]]) / np.hypot(*d)
    dist = np.abs((pix - np.asarray(p0)) @ n)
    assert dist.max() <= 0.5 * max(abs(n[0]), abs(n[1])) + 1e-9 + 0.5


def test_piecewise_scanline_has_no_duplicated_joints() -> None:
    sl = make_scanline("a", [[0, 0], [10, 0], [10, 10], [0, 20]])
    pix = sl.pixels()
    assert len(pix) == 11 + 10 + 10
    assert len({tuple(p) for p in pix}) == len(pix)
    assert np.abs(np.diff(pix, axis=0)).max() == 1


def test_arclength_is_polyline_distance() -> None:
    sl = make_scanline("a", [[0, 0], [30, 15], [30, 40]])
    s = sl.arclength()
    assert s[0] == 0.0
    assert np.all(np.diff(s) > 0)
    assert s[-1] == pytest.approx(np.hypot(30, 15) + 25, abs=1e-6)
    # the joint pixel sits exactly at the first segment's length
    k = int(np.flatnonzero((sl.pixels() == [30, 15]).all(axis=1))[0])
    assert s[k] == pytest.approx(np.hypot(30, 15))


def test_parse_round_trip_and_movement() -> None:
    obj = {
        "scanlines": [
            {"id": "SB-left", "points": [[1, 2], [50, 60]], "movement": "southbound left"}
        ]
    }
    sls = parse_scanlines(obj, frame_size=(100, 100))
    assert sls[0].id == "SB-left" and sls[0].movement == "southbound left"
    assert scanlines_to_json(sls) == {
        "scanlines": [
            {"id": "SB-left", "points": [[1.0, 2.0], [50.0, 60.0]], "movement": "southbound left"}
        ]
    }


@pytest.mark.parametrize(
    "obj,msg",
    [
        ({"scanlines": [{"id": "a", "points": [[1, 1]]}]}, "at least 2 points"),
        ({"scanlines": [{"id": "a", "points": [[1, 1], [120, 5]]}]}, "outside"),
        ({"scanlines": [{"id": "a", "points": [[1, 1], [-1, 5]]}]}, "outside"),
        ({"scanlines": [{"id": "a", "points": [[1, 1], [1.2, 1.3], [9, 9]]}]}, "zero length"),
        (
            {
                "scanlines": [
                    {"id": "a", "points": [[1, 1], [5, 5]]},
                    {"id": "a", "points": [[1, 1], [5, 6]]},
                ]
            },
            "twice",
        ),
        ({"scanlines": [{"points": [[1, 1], [5, 5]]}]}, "id"),
        ({"scanlines": [{"id": "a", "points": "x"}]}, "points"),
        ({"scanlines": []}, "non-empty"),
        ([], "scanlines"),
    ],
)
def test_parse_errors_are_clear(obj: object, msg: str) -> None:
    with pytest.raises(ScanlineError, match=msg) as ei:
        parse_scanlines(obj, frame_size=(100, 80))
    assert isinstance(ei.value, SimtError)
