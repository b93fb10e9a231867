"""Accuracy of detected scanline trajectories against ground truth (the seed's Table 2).

Pure metrics on arrays:

* **count accuracy** per scanline ``1 - |detected - truth| / truth`` and for the total
  (sums over scanlines, as in the seed's "Total Count" row);
* **point-level time accuracy**: the events "front reaches the scanline's first point" (entry)
  and "front reaches the last point" (exit) are matched one-to-one between truth and detection
  (Hungarian assignment on ``|dt|``, only pairs within ``tolerance_s``); accuracy = matched truth
  events / truth events, per scanline, pooled, and the mean over scanlines (the seed's
  "Average");
* **position error** along the scanline: detected tracks are matched one-to-one to truth
  vehicles by their ``s_px(t)`` curves; the error is ``|s_det - s_true|`` on common frames.

A detected track's entry (exit) time is the time its ``s_px`` crosses the first (last) point,
linearly interpolated; a track that starts more than ``edge_px`` inside the scanline has no
entry, one that ends more than ``edge_px`` before its end has no exit. When a track starts
(ends) within ``edge_px`` of the end point without crossing it, the crossing is extrapolated
from its first (last) samples by at most ``max_extrapolation_s``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

_BIG = 1e9

#: Why a truth event was not matched (see :func:`evaluate`, ``events``).
LOST_KINDS = ("no_track", "track_lacks_event", "off_early", "off_late")


@dataclass(frozen=True)
class Track:
    """One trajectory along one scanline.

    Attributes
    ----------
    id : str
        Track (or truth vehicle) id.
    scanline_id : str
    frame : ndarray of int, shape (N,)
        Frame indices, increasing.
    time_s : ndarray, shape (N,)
    s_px : ndarray, shape (N,)
        Front position along the scanline, pixels from its first point.
    s_px_ground : ndarray or None
        Truth only: the ground front point projected.
    """

    id: str
    scanline_id: str
    frame: IntArray
    time_s: FloatArray
    s_px: FloatArray
    s_px_ground: FloatArray | None = None


@dataclass(frozen=True)
class Event:
    """An entry or exit event."""

    track_id: str
    scanline_id: str
    kind: str  # "entry" or "exit"
    time_s: float


@dataclass
class ScanlineReport:
    """Metrics of one scanline."""

    scanline_id: str
    truth_count: int = 0
    detected_count: int = 0
    truth_events: int = 0
    detected_events: int = 0
    matched_events: int = 0
    truth_tracks: int = 0
    matched_tracks: int = 0
    time_errors_s: list[float] = field(default_factory=list)
    pos_errors_px: list[float] = field(default_factory=list)
    pos_errors_ground_px: list[float] = field(default_factory=list)
    lost: dict[str, int] = field(default_factory=lambda: dict.fromkeys(LOST_KINDS, 0))

    @property
    def count_accuracy(self) -> float:
        """``1 - |detected - truth| / truth`` (1 when both are 0, 0 when only truth is 0)."""
        return count_accuracy(self.detected_count, self.truth_count)

    @property
    def time_accuracy(self) -> float | None:
        """Matched truth events / truth events (None without truth events)."""
        return None if self.truth_events == 0 else self.matched_events / self.truth_events

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "scanline_id": self.scanline_id,
            "truth_count": self.truth_count,
            "detected_count": self.detected_count,
            "count_accuracy": self.count_accuracy,
            "truth_events": self.truth_events,
            "detected_events": self.detected_events,
            "matched_events": self.matched_events,
            "time_accuracy": self.time_accuracy,
            "event_precision": None
            if self.detected_events == 0
            else self.matched_events / self.detected_events,
            "time_error_median_s": _pct(self.time_errors_s, 50),
            "matched_tracks": self.matched_tracks,
            "track_recall": None
            if self.truth_count == 0
            else self.matched_tracks / self.truth_count,
            "track_precision": None
            if self.detected_count == 0
            else self.matched_tracks / self.detected_count,
            "position_error_median_px": _pct(self.pos_errors_px, 50),
            "position_error_p95_px": _pct(self.pos_errors_px, 95),
            "position_error_ground_median_px": _pct(self.pos_errors_ground_px, 50),
            "position_error_samples": len(self.pos_errors_px),
            "lost_events": dict(self.lost),
        }


def _pct(values: Sequence[float], q: float) -> float | None:
    if len(values) == 0:
        return None
    return float(np.percentile(np.asarray(values, dtype=np.float64), q))


def count_accuracy(detected: int, truth: int) -> float:
    """The seed's traffic count accuracy ``1 - |detected - truth| / truth``."""
    if truth == 0:
        return 1.0 if detected == 0 else 0.0
    return 1.0 - abs(detected - truth) / truth


def group_tracks(
    ids: Sequence[Any],
    scanline_ids: Sequence[Any],
    frame: npt.ArrayLike,
    time_s: npt.ArrayLike,
    s_px: npt.ArrayLike,
    s_px_ground: npt.ArrayLike | None = None,
) -> list[Track]:
    """Group row-wise columns (one row per track per frame) into tracks.

    Rows of one ``(id, scanline_id)`` are sorted by frame; duplicated frames keep the first row.

    Returns
    -------
    list of Track
    """
    ids_a = np.asarray([str(i) for i in ids], dtype=object)
    sl_a = np.asarray([str(s) for s in scanline_ids], dtype=object)
    fr = np.asarray(frame, dtype=np.int64)
    ts = np.asarray(time_s, dtype=np.float64)
    sp = np.asarray(s_px, dtype=np.float64)
    sg = None if s_px_ground is None else np.asarray(s_px_ground, dtype=np.float64)
    n = fr.size
    if not (ids_a.size == sl_a.size == ts.size == sp.size == n) or (
        sg is not None and sg.size != n
    ):
        raise ValueError("all columns must have the same length")
    keys: dict[tuple[str, str], list[int]] = {}
    for i in range(n):
        keys.setdefault((ids_a[i], sl_a[i]), []).append(i)
    out: list[Track] = []
    for (tid, sid), rows in keys.items():
        r = np.asarray(rows, dtype=np.int64)
        r = r[np.argsort(fr[r], kind="stable")]
        _, first = np.unique(fr[r], return_index=True)
        r = r[first]
        out.append(Track(tid, sid, fr[r], ts[r], sp[r], None if sg is None else sg[r]))
    return out


def track_events(
    track: Track, length_px: float, edge_px: float = 6.0, max_extrapolation_s: float = 0.5
) -> tuple[float | None, float | None]:
    """Entry and exit time of a detected track.

    Parameters
    ----------
    track : Track
    length_px : float
        Arclength of the scanline's last point.
    edge_px : float
        How close to an end point a track must start/end to have that event (at least 2.5
        times its displacement per sample there, so fast vehicles are not missed).
    max_extrapolation_s : float
        Limit of extrapolation when the track does not cross the end point itself.

    Returns
    -------
    entry, exit : float or None
    """
    t, s = track.time_s, track.s_px
    ok = np.isfinite(s) & np.isfinite(t)
    t, s = t[ok], s[ok]
    if t.size == 0:
        return None, None
    return (
        _crossing(t, s, 0.0, edge_px, max_extrapolation_s, first=True),
        _crossing(t, s, length_px, edge_px, max_extrapolation_s, first=False),
    )


def in_clip(time_s: float, clip_range_s: tuple[float, float] | None) -> bool:
    """Did an event at ``time_s`` happen inside the clip ``(t0, t1]`` (always, without one)?

    A front already at the first point in the first frame entered before the clip; an exit
    extrapolated past the last frame did not happen in it.
    """
    return clip_range_s is None or clip_range_s[0] < time_s <= clip_range_s[1] + 1e-6


def _step_px(s: FloatArray, first: bool) -> float:
    """Per-sample displacement at the start (end) of a track."""
    if s.size < 2:
        return 0.0
    d = s[1] - s[0] if first else s[-1] - s[-2]
    return float(max(0.0, d))


def _crossing(
    t: FloatArray, s: FloatArray, level: float, edge: float, max_ex: float, first: bool
) -> float | None:
    # a fast vehicle moves several pixels per frame: the end is "reached" within one step
    edge = max(edge, 2.5 * _step_px(s, first))
    if first:
        if s[0] > level + edge:
            return None
        if s[0] < level:
            above = np.flatnonzero(s >= level)
            if above.size == 0:
                return None
            i = int(above[0])
            return float(np.interp(level, [s[i - 1], s[i]], [t[i - 1], t[i]]))
        if s[0] == level or s.size < 2:
            return float(t[0])
        # starts just inside: extrapolate back with the initial speed
        v = (s[1] - s[0]) / max(t[1] - t[0], 1e-9)
        if v <= 0:
            return float(t[0])
        return float(t[0] - min(max_ex, (s[0] - level) / v))
    reach = np.flatnonzero(s >= level)
    if reach.size:
        i = int(reach[0])
        if i == 0:
            return float(t[0])
        return float(np.interp(level, [s[i - 1], s[i]], [t[i - 1], t[i]]))
    if s[-1] < level - edge or s.size < 2:
        return None
    v = (s[-1] - s[-2]) / max(t[-1] - t[-2], 1e-9)
    if v <= 0:
        return float(t[-1])
    return float(t[-1] + min(max_ex, (level - s[-1]) / v))


def match_times(
    truth: Sequence[float], detected: Sequence[float], tolerance_s: float
) -> list[tuple[int, int, float]]:
    """One-to-one matching of event times within a tolerance (Hungarian, max matches first).

    Returns
    -------
    list of (truth index, detected index, |dt|)
    """
    from scipy.optimize import linear_sum_assignment  # 0.3 s to import: only when scoring

    if len(truth) == 0 or len(detected) == 0:
        return []
    a = np.asarray(truth, dtype=np.float64)[:, None]
    b = np.asarray(detected, dtype=np.float64)[None, :]
    d = np.abs(a - b)
    cost = np.where(d <= tolerance_s, d, _BIG)
    ri, ci = linear_sum_assignment(cost)
    return [
        (int(r), int(c), float(d[r, c]))
        for r, c in zip(ri, ci, strict=True)
        if d[r, c] <= tolerance_s
    ]


def match_tracks(
    truth: Sequence[Track], detected: Sequence[Track], gate_px: float = 25.0, min_overlap: int = 5
) -> list[tuple[int, int]]:
    """One-to-one matching of detected tracks to truth tracks on one scanline.

    The cost of a pair is the median ``|s_det - s_true|`` over the frames both cover; pairs with
    fewer than ``min_overlap`` common frames (or 30 % of the shorter track) or a median above
    ``gate_px`` are not allowed.

    Returns
    -------
    list of (truth index, detected index)
    """
    from scipy.optimize import linear_sum_assignment

    if not truth or not detected:
        return []
    f0 = min(int(min(t.frame.min() for t in truth)), int(min(d.frame.min() for d in detected)))
    f1 = max(int(max(t.frame.max() for t in truth)), int(max(d.frame.max() for d in detected)))
    nf = f1 - f0 + 1
    cost = np.full((len(truth), len(detected)), _BIG)
    ts = np.full((len(truth), nf), np.nan)
    for i, t in enumerate(truth):
        ts[i, t.frame - f0] = t.s_px
    for j, d in enumerate(detected):
        ds = np.full(nf, np.nan)
        ds[d.frame - f0] = d.s_px
        diff = np.abs(ts - ds[None, :])
        common = np.isfinite(diff)
        n_common = common.sum(axis=1)
        lens = np.array([min(t.frame.size, d.frame.size) for t in truth])
        okp = n_common >= np.maximum(min_overlap, np.ceil(0.3 * lens))
        for ii in np.flatnonzero(okp):
            i = int(ii)
            med = float(np.median(diff[i, common[i]]))
            if med <= gate_px:
                cost[i, j] = med
    ri, ci = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(ri, ci, strict=True) if cost[r, c] < _BIG]


def _event_row(
    e: Event,
    matched: tuple[float, str] | None,
    track_id: str | None,
    own_ev: Mapping[str, Mapping[str, float | None]],
) -> dict[str, Any]:
    """One truth event and what became of it."""
    row: dict[str, Any] = {
        "scanline_id": e.scanline_id,
        "vehicle_id": e.track_id,
        "kind": e.kind,
        "truth_time_s": e.time_s,
        "detected_time_s": None,
        "error_s": None,
        "track_id": track_id,
        "outcome": "matched",
    }
    if matched is not None:
        row.update(detected_time_s=matched[0], error_s=matched[0] - e.time_s, track_id=matched[1])
        return row
    if track_id is None:
        row["outcome"] = "no_track"
        return row
    val = own_ev[track_id][e.kind]
    if val is None:
        row["outcome"] = "track_lacks_event"
        return row
    row.update(detected_time_s=val, error_s=val - e.time_s)
    row["outcome"] = "off_early" if val < e.time_s else "off_late"
    return row


def evaluate(
    truth_tracks: Sequence[Track],
    truth_events: Sequence[Event],
    detected_tracks: Sequence[Track],
    lengths_px: Mapping[str, float],
    tolerance_s: float = 0.5,
    edge_px: float = 6.0,
    gate_px: float = 25.0,
    min_frames: int = 1,
    clip_range_s: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """Compare detected tracks with the truth.

    Parameters
    ----------
    truth_tracks : sequence of Track
        Truth (``s_px`` = rendered leading edge) per vehicle per scanline.
    truth_events : sequence of Event
        Truth entry/exit events inside the clip.
    detected_tracks : sequence of Track
        Detected tracks.
    lengths_px : mapping
        Scanline id -> arclength of its last point (pixels).
    tolerance_s : float
        Event matching tolerance (the seed uses ±0.5 s).
    edge_px : float
        See :func:`track_events`.
    gate_px : float
        See :func:`match_tracks`.
    min_frames : int
        Tracks (truth and detected) with fewer frames are ignored for counts and matching.
    clip_range_s : (t0, t1), optional
        Detected events outside ``(t0, t1]`` are dropped (e.g. a track already at the entry in
        the first frame, whose entry happened before the clip).

    Returns
    -------
    dict
        ``{"scanlines": [...], "total": {...}, "unknown_scanlines": [...], "events": [...],
        "params": {...}}``. Each scanline and the total count their ``lost_events`` by cause;
        ``events`` has one row per truth event: ``scanline_id, vehicle_id, kind,
        truth_time_s, detected_time_s, error_s, track_id, outcome``. The outcome is
        ``matched``, or why not: ``no_track`` (no detected track follows the vehicle, by
        :func:`match_tracks`), ``track_lacks_event`` (its track starts inside / ends before the
        end point), ``off_early`` / ``off_late`` (its track has the event, more than the
        tolerance away, or it was taken by another truth event).
    """
    tt = [t for t in truth_tracks if t.frame.size >= min_frames]
    dt_ = [d for d in detected_tracks if d.frame.size >= min_frames]
    sids = list(lengths_px)
    unknown = sorted({d.scanline_id for d in dt_} - set(sids))
    reports: list[ScanlineReport] = []
    events_out: list[dict[str, Any]] = []
    for sid in sids:
        rep = ScanlineReport(sid)
        t_sl = [t for t in tt if t.scanline_id == sid]
        d_sl = [d for d in dt_ if d.scanline_id == sid]
        rep.truth_count = len({t.id for t in t_sl})
        rep.detected_count = len({d.id for d in d_sl})
        rep.truth_tracks = len(t_sl)
        length = float(lengths_px[sid])
        det_ev: dict[str, list[tuple[float, str]]] = {"entry": [], "exit": []}
        own_ev: dict[str, dict[str, float | None]] = {}
        for d in d_sl:
            en, ex = track_events(d, length, edge_px)
            own_ev[d.id] = {"entry": en, "exit": ex}
            for kind, val in (("entry", en), ("exit", ex)):
                if val is None:
                    continue
                if not in_clip(val, clip_range_s):
                    continue
                det_ev[kind].append((val, d.id))
        pairs = match_tracks(t_sl, d_sl, gate_px)
        track_of = {t_sl[i].id: d_sl[j].id for i, j in pairs}
        for kind in ("entry", "exit"):
            tev = [e for e in truth_events if e.scanline_id == sid and e.kind == kind]
            tru = [e.time_s for e in tev]
            rep.truth_events += len(tru)
            rep.detected_events += len(det_ev[kind])
            m = match_times(tru, [v for v, _ in det_ev[kind]], tolerance_s)
            rep.matched_events += len(m)
            rep.time_errors_s += [x[2] for x in m]
            got = {i: det_ev[kind][j] for i, j, _ in m}
            for i, e in enumerate(tev):
                row = _event_row(e, got.get(i), track_of.get(e.track_id), own_ev)
                if row["outcome"] != "matched":
                    rep.lost[str(row["outcome"])] += 1
                events_out.append(row)
        rep.matched_tracks = len(pairs)
        for i, j in pairs:
            t, d = t_sl[i], d_sl[j]
            common, it, jd = np.intersect1d(t.frame, d.frame, return_indices=True)
            del common
            rep.pos_errors_px += np.abs(d.s_px[jd] - t.s_px[it]).tolist()
            if t.s_px_ground is not None:
                rep.pos_errors_ground_px += np.abs(d.s_px[jd] - t.s_px_ground[it]).tolist()
        reports.append(rep)
    tot = ScanlineReport("TOTAL")
    for r in reports:
        tot.truth_count += r.truth_count
        tot.detected_count += r.detected_count
        tot.truth_events += r.truth_events
        tot.detected_events += r.detected_events
        tot.matched_events += r.matched_events
        tot.truth_tracks += r.truth_tracks
        tot.matched_tracks += r.matched_tracks
        tot.time_errors_s += r.time_errors_s
        tot.pos_errors_px += r.pos_errors_px
        tot.pos_errors_ground_px += r.pos_errors_ground_px
        for k, n in r.lost.items():
            tot.lost[k] += n
    accs = [r.time_accuracy for r in reports if r.time_accuracy is not None]
    total = tot.as_dict()
    total["time_accuracy_mean"] = float(np.mean(accs)) if accs else None
    return {
        "scanlines": [r.as_dict() for r in reports],
        "total": total,
        "unknown_scanlines": unknown,
        "events": events_out,
        "params": {
            "tolerance_s": tolerance_s,
            "edge_px": edge_px,
            "gate_px": gate_px,
            "min_frames": min_frames,
        },
    }
