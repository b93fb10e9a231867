"""Reported tracks pass through the scanline's first or last point, or are cut by the clip."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.engine import EngineTrack, passes_through

FPS = 30.0
L_PX = 200.0
N_FRAMES = 900


def _track(f0: int, f1: int, s0: float, s1: float, exited: bool = False) -> EngineTrack:
    frames = np.arange(f0, f1 + 1, dtype=np.int64)
    s = np.linspace(s0, s1, frames.size)
    return EngineTrack(
        scanline_id="a",
        frames=frames,
        s_px=s,
        u=np.zeros(s.size),
        v=s.copy(),
        rear_s_px=np.full(s.size, np.nan),
        strength=float(s.size),
        exited=exited,
        rows=s.copy(),
        det=np.ones(s.size, dtype=bool),
    )


@pytest.mark.parametrize(
    ("track", "passes"),
    [
        (_track(100, 300, 20.0, 150.0), False),  # appears and vanishes inside: a fragment
        (_track(100, 300, 5.0, 150.0), True),  # came in at the first point
        (_track(100, 300, 20.0, 195.0), True),  # left at the last point
        (_track(100, 300, 20.0, 150.0, exited=True), True),
        (_track(0, 300, 20.0, 150.0), True),  # inside when the clip starts
        (_track(30, 300, 20.0, 150.0), True),  # ... within its first second
        (_track(32, 300, 20.0, 150.0), False),
        (_track(600, N_FRAMES - 1, 20.0, 150.0), True),  # still inside when it ends
        (_track(600, N_FRAMES - 40, 20.0, 150.0), False),
    ],
)
def test_passes_through(track: EngineTrack, passes: bool) -> None:
    assert passes_through(track, L_PX, N_FRAMES, FPS, 6.0) is passes

