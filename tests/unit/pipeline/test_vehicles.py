"""Per-vehicle rows (vehicles.csv) from trajectories."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from pipeline.vehicles import VEHICLE_COLUMNS, WORLD_VEHICLE_COLUMNS, vehicle_rows


@dataclass
class T:
    track_id: str
    scanline_id: str
    frame: Any
    time_s: Any
    s_px: Any
    measured: Any = None
    world: Any = None


def _track(tid: str, f0: int, s0: float, v: float, n: int, **kw: Any) -> T:
    f = np.arange(f0, f0 + n)
    return T(tid, "A", f, f / 10.0, s0 + v * np.arange(n), **kw)


def test_entry_exit_and_travel_time() -> None:
    # 2 px per frame at 10 fps from s = -3 (frame 10) to past the end (length 50)
    tr = _track("a", 10, -3.0, 2.0, 30, measured=np.r_[np.zeros(5, bool), np.ones(25, bool)])
    (r,) = vehicle_rows([tr], {"A": 50.0}, {"A": "eastbound"})
    assert set(r) == set(VEHICLE_COLUMNS)
    assert r["movement"] == "eastbound"
    assert r["entry_time_s"] == pytest.approx(1.0 + 1.5 / 10)  # s = 0 at frame 11.5
    assert r["exit_time_s"] == pytest.approx(1.0 + 26.5 / 10)  # s = 50 at frame 36.5
    assert r["travel_time_s"] == pytest.approx(2.5)
    assert r["measured_frac"] == pytest.approx(25 / 30)
    assert (r["first_frame"], r["last_frame"]) == (10, 39)


def test_no_entry_when_already_inside_or_before_the_clip() -> None:
    inside = _track("b", 0, 20.0, 1.0, 10)  # starts 20 px in: entered unseen
    at_start = _track("c", 0, 0.0, 1.0, 10)  # at the first point in the first frame
    rows = vehicle_rows([inside, at_start], {"A": 100.0}, clip_s=(0.0, 9.9))
    assert [r["entry_time_s"] for r in rows] == [None, None]
    assert [r["exit_time_s"] for r in rows] == [None, None]
    assert rows[0]["travel_time_s"] is None
    # without the clip rule the second one entered at t = 0
    assert vehicle_rows([at_start], {"A": 100.0})[0]["entry_time_s"] == pytest.approx(0.0)


def test_speeds_when_calibrated() -> None:
    sp = np.full(21, 10.0)
    sp[5] = np.nan
    tr = _track("d", 0, 0.0, 1.0, 21, world={"speed_mps": sp})
    (r,) = vehicle_rows([tr], {"A": 100.0})
    assert set(WORLD_VEHICLE_COLUMNS) <= set(r)
    assert r["mean_speed_mps"] == pytest.approx(10.0)
    assert r["max_speed_mps"] == pytest.approx(10.0)
    assert r["distance_m"] == pytest.approx(20.0)  # 2 s at 10 m/s (the gap is bridged)
    plain = vehicle_rows([_track("e", 0, 0.0, 1.0, 5)], {"A": 100.0})[0]
    assert not set(WORLD_VEHICLE_COLUMNS) & set(plain)


def test_unknown_scanline_is_an_error() -> None:
    with pytest.raises(KeyError):
        vehicle_rows([_track("f", 0, 0.0, 1.0, 5)], {"B": 10.0})
