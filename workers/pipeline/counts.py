"""Vehicle counts per scanline (movement) and time interval: a turning-movement-count table.

A vehicle is counted once, in the interval holding the last time its front is on the scanline
(when it leaves through the last point, or when the clip ends or its track is lost). Every
scanline gets a row for every interval, zeros included, as count tables list them. The portal
API applies the same rule to the stored tracks (``GET /api/v1/counts``).

Pure Python; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

#: the interval of traffic counts in the field (15 minutes)
DEFAULT_BIN_S = 900.0

COUNT_COLUMNS = ("scanline_id", "movement", "bin_start_s", "bin_end_s", "vehicles")


@dataclass(frozen=True)
class CountRow:
    """Vehicles of one scanline whose last time on it falls in ``[bin_start_s, bin_end_s)``."""

    scanline_id: str
    movement: str | None
    bin_start_s: float
    bin_end_s: float
    vehicles: int


def interval_counts(
    scanlines: Sequence[tuple[str, str | None]],
    leave_times: Iterable[tuple[str, float]],
    duration_s: float,
    bin_s: float = DEFAULT_BIN_S,
) -> list[CountRow]:
    """Count vehicles per scanline and interval.

    Parameters
    ----------
    scanlines : sequence of (id, movement)
        Every scanline of the run, in output order.
    leave_times : iterable of (scanline id, seconds)
        One entry per vehicle: the last time its front is on the scanline.
    duration_s : float
        Length of the video; the last interval ends there (it may be shorter than ``bin_s``).
    bin_s : float
        Interval length in seconds.

    Returns
    -------
    list of CountRow
        Scanline by scanline, interval by interval.

    Raises
    ------
    ValueError
        ``bin_s`` not positive, ``duration_s`` negative or not finite, or a vehicle on a
        scanline that is not listed.
    """
    if not (bin_s > 0 and math.isfinite(bin_s)):
        raise ValueError(f"the interval must be a positive number of seconds, got {bin_s}")
    if not (duration_s >= 0 and math.isfinite(duration_s)):
        raise ValueError(f"the duration must be a non-negative number of seconds, got {duration_s}")
    n_bins = max(1, math.ceil(duration_s / bin_s - 1e-9))
    counts = {sid: [0] * n_bins for sid, _ in scanlines}
    for sid, t in leave_times:
        if sid not in counts:
            raise ValueError(f"vehicle on scanline {sid!r}, which is not listed")
        k = min(n_bins - 1, max(0, math.floor(t / bin_s))) if math.isfinite(t) else n_bins - 1
        counts[sid][k] += 1
    return [
        CountRow(
            scanline_id=sid,
            movement=movement,
            bin_start_s=k * bin_s,
            bin_end_s=min((k + 1) * bin_s, duration_s) if duration_s > 0 else bin_s,
            vehicles=counts[sid][k],
        )
        for sid, movement in scanlines
        for k in range(n_bins)
    ]


__all__ = ["COUNT_COLUMNS", "DEFAULT_BIN_S", "CountRow", "interval_counts"]
