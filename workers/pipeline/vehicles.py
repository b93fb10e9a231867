"""One row per vehicle: when it entered and left its scanline, and how fast it went.

The entry (exit) time is the moment the vehicle's front reaches the scanline's first (last)
point, as :func:`pipeline.evaluate.track_events` reads it from the trajectory, so that a table
of these rows can be scored against any ground truth of the same events (the seed's
point-level time accuracy). A vehicle already on the scanline when the video starts has no
entry; one still on it when the video ends (or lost before the end) has no exit.

Pure: arrays in, rows out.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, Protocol

import numpy as np

from pipeline.evaluate import Track, in_clip, track_events

#: columns of ``vehicles.csv``; the last three only when the camera is calibrated
VEHICLE_COLUMNS = (
    "track_id", "scanline_id", "movement", "first_frame", "last_frame", "first_time_s",
    "last_time_s", "entry_time_s", "exit_time_s", "travel_time_s", "progress_px",
    "measured_frac",
)  # fmt: skip
WORLD_VEHICLE_COLUMNS = ("distance_m", "mean_speed_mps", "max_speed_mps")


class VehicleTrack(Protocol):
    """What :func:`vehicle_rows` reads of a track (e.g. ``jobs.process.TrackResult``)."""

    @property
    def track_id(self) -> str: ...
    @property
    def scanline_id(self) -> str: ...
    @property
    def frame(self) -> Any: ...
    @property
    def time_s(self) -> Any: ...
    @property
    def s_px(self) -> Any: ...
    @property
    def measured(self) -> Any: ...  # per frame bool, or None when unknown
    @property
    def world(self) -> Any: ...  # dict with speed_mps, or None


def vehicle_rows(
    tracks: Iterable[VehicleTrack],
    lengths_px: Mapping[str, float],
    movements: Mapping[str, str | None] | None = None,
    clip_s: tuple[float, float] | None = None,
) -> list[dict[str, Any]]:
    """Per-vehicle summary rows, in the order of ``tracks``.

    Parameters
    ----------
    tracks : iterable of VehicleTrack
    lengths_px : mapping
        Scanline id → arclength of its last point (pixels).
    movements : mapping, optional
        Scanline id → movement label.
    clip_s : (t0, t1), optional
        Time span of the video: an entry or exit outside ``(t0, t1]`` is not reported, by
        the rule of ``simt evaluate`` (:func:`pipeline.evaluate.in_clip`).

    Returns
    -------
    list of dict
        Keys :data:`VEHICLE_COLUMNS`, plus :data:`WORLD_VEHICLE_COLUMNS` for tracks with world
        columns. Times are seconds from the start of the video; ``None`` where a value does
        not exist (no entry, no speeds). ``distance_m`` integrates the smoothed speed over
        the track, ``mean_speed_mps`` is its time average and ``max_speed_mps`` its maximum.

    Raises
    ------
    KeyError
        A track on a scanline missing from ``lengths_px``.
    """
    out: list[dict[str, Any]] = []
    for t in tracks:
        frame = np.asarray(t.frame, dtype=np.int64)
        time_s = np.asarray(t.time_s, dtype=np.float64)
        s_px = np.asarray(t.s_px, dtype=np.float64)
        if frame.size == 0:
            continue
        length = float(lengths_px[t.scanline_id])
        entry, exit_ = track_events(Track(t.track_id, t.scanline_id, frame, time_s, s_px), length)
        entry = entry if entry is not None and in_clip(entry, clip_s) else None
        exit_ = exit_ if exit_ is not None and in_clip(exit_, clip_s) else None
        ok = np.isfinite(s_px)
        meas = t.measured
        row: dict[str, Any] = {
            "track_id": t.track_id,
            "scanline_id": t.scanline_id,
            "movement": (movements or {}).get(t.scanline_id),
            "first_frame": int(frame[0]),
            "last_frame": int(frame[-1]),
            "first_time_s": float(time_s[0]),
            "last_time_s": float(time_s[-1]),
            "entry_time_s": entry,
            "exit_time_s": exit_,
            "travel_time_s": None if entry is None or exit_ is None else exit_ - entry,
            "progress_px": float(s_px[ok].max() - s_px[ok].min()) if ok.any() else None,
            "measured_frac": None
            if meas is None
            else float(np.mean(np.asarray(meas, dtype=bool))),
        }
        world = t.world
        if world is not None and "speed_mps" in world:
            sp = np.asarray(world["speed_mps"], dtype=np.float64)
            fin = np.isfinite(sp) & np.isfinite(time_s)
            if fin.sum() >= 2:
                v, ts = sp[fin], time_s[fin]
                dist = float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(ts)))
                row.update(
                    distance_m=dist,
                    mean_speed_mps=float(np.mean(sp[fin])),
                    max_speed_mps=float(np.max(sp[fin])),
                )
            else:
                row.update(distance_m=None, mean_speed_mps=None, max_speed_mps=None)
        out.append(row)
    return out


__all__ = ["VEHICLE_COLUMNS", "WORLD_VEHICLE_COLUMNS", "VehicleTrack", "vehicle_rows"]
