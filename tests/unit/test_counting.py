"""Vehicle counts per scanline and interval (simt_api.counting)."""

from __future__ import annotations

import math

import pytest

from simt_api.counting import interval_counts


def test_each_vehicle_counts_once_in_the_interval_it_leaves() -> None:
    rows = interval_counts(
        [("SB-left", "southbound left"), ("NB", None)],
        [("SB-left", 0.0), ("SB-left", 9.99), ("SB-left", 10.0), ("NB", 24.0), ("NB", 25.0)],
        duration_s=25.0,
        bin_s=10.0,
    )
    table = [(r.scanline_id, r.bin_start_s, r.bin_end_s, r.vehicles) for r in rows]
    assert table == [
        ("SB-left", 0.0, 10.0, 2), ("SB-left", 10.0, 20.0, 1), ("SB-left", 20.0, 25.0, 0),
        ("NB", 0.0, 10.0, 0), ("NB", 10.0, 20.0, 0), ("NB", 20.0, 25.0, 2),
    ]  # fmt: skip
    assert rows[0].movement == "southbound left" and rows[3].movement is None
    # a time at the very end (or past it, or unknown) goes into the last interval
    last = interval_counts([("a", None)], [("a", 30.0), ("a", math.nan)], 25.0, 10.0)
    assert [r.vehicles for r in last] == [0, 0, 2]


def test_one_interval_when_the_clip_is_shorter_than_it() -> None:
    rows = interval_counts([("a", None)], [("a", 3.0)], duration_s=40.0)
    assert [(r.bin_start_s, r.bin_end_s, r.vehicles) for r in rows] == [(0.0, 40.0, 1)]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bin_s": 0.0}, "positive"),
        ({"bin_s": math.inf}, "positive"),
        ({"duration_s": -1.0}, "non-negative"),
        ({"times": [("zz", 1.0)]}, "not listed"),
    ],
)
def test_bad_input_is_refused(kwargs: dict, match: str) -> None:
    times = kwargs.pop("times", [("a", 1.0)])
    args = {"duration_s": 10.0, "bin_s": 5.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        interval_counts([("a", None)], times, args["duration_s"], args["bin_s"])
