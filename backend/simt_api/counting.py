"""Vehicle counts per scanline (movement) and time interval: a turning-movement-count table.

A vehicle is counted once, in the interval holding the last time its front is on the scanline
(when it leaves through the last point, or when the clip ends or its track is lost). Every
scanline gets a row for every interval, zeros included, as count tables list them.

The one home of the rule: ``simt process`` counts its tracks with :func:`interval_counts`, the
portal API groups the stored tracks in PostGIS by :func:`n_bins` and fills the table with
:func:`count_rows` (``GET /api/v1/counts``), and both write CSV with :func:`counts_csv`.

Pure Python (standard library only), importable by the API and the CLI alike; no I/O.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence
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


def n_bins(duration_s: float, bin_s: float) -> int:
    """Intervals of ``bin_s`` covering ``duration_s`` (at least one; the last may be shorter).

    Raises
    ------
    ValueError
        ``bin_s`` not positive, ``duration_s`` negative or not finite.
    """
    if not (bin_s > 0 and math.isfinite(bin_s)):
        raise ValueError(f"the interval must be a positive number of seconds, got {bin_s}")
    if not (duration_s >= 0 and math.isfinite(duration_s)):
        raise ValueError(f"the duration must be a non-negative number of seconds, got {duration_s}")
    return max(1, math.ceil(duration_s / bin_s - 1e-9))


def count_rows(
    scanlines: Sequence[tuple[str, str | None]],
    counts: Mapping[tuple[str, int], int],
    duration_s: float,
    bin_s: float,
) -> list[CountRow]:
    """The zero-filled table from vehicles per ``(scanline id, interval index)``."""
    n = n_bins(duration_s, bin_s)
    return [
        CountRow(
            scanline_id=sid,
            movement=movement,
            bin_start_s=k * bin_s,
            bin_end_s=min((k + 1) * bin_s, duration_s) if duration_s > 0 else bin_s,
            vehicles=counts.get((sid, k), 0),
        )
        for sid, movement in scanlines
        for k in range(n)
    ]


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
    n = n_bins(duration_s, bin_s)
    known = {sid for sid, _ in scanlines}
    counts: dict[tuple[str, int], int] = {}
    for sid, t in leave_times:
        if sid not in known:
            raise ValueError(f"vehicle on scanline {sid!r}, which is not listed")
        k = min(n - 1, max(0, math.floor(t / bin_s))) if math.isfinite(t) else n - 1
        counts[(sid, k)] = counts.get((sid, k), 0) + 1
    return count_rows(scanlines, counts, duration_s, bin_s)


def counts_csv(rows: Iterable[CountRow]) -> str:
    """``counts.csv`` text: :data:`COUNT_COLUMNS`, times to the millisecond."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(COUNT_COLUMNS)
    for r in rows:
        wr.writerow([r.scanline_id, r.movement or "", f"{r.bin_start_s:.3f}",
                     f"{r.bin_end_s:.3f}", r.vehicles])  # fmt: skip
    return buf.getvalue()


__all__ = ["COUNT_COLUMNS", "DEFAULT_BIN_S", "CountRow", "count_rows", "counts_csv", "interval_counts", "n_bins"]
