"""Pixel trajectories from strand masks: one monotone front-edge curve ``s(t)`` per vehicle.

The strand mask of each STmap column is a set of foreground runs along the scanline. A
column-by-column tracker follows the vehicles' front edges (the lower end of their run, as
traffic moves towards increasing rows):

* vehicles keep their order inside a lane, so tracks are associated leader first and a
  follower's gate ends behind its leader (this splits touching strands of queued vehicles);
* a track whose prediction lies inside a foreground run it cannot claim (merged with the
  leader, a crossing vehicle or an invader) coasts, *supported*;
* a track without any support coasts through short occlusions (``max_gap_s`` while moving)
  and through long stops (``max_stop_s`` once halted: a waiting vehicle does not vanish when
  the background model absorbs it);
* new tracks start near the entry (or anywhere in the first ``start_birth_s`` of the video)
  and must be confirmed by ``confirm_frames`` detections; a track born on a strand that comes
  in through the first rows is traced back along that strand's end to where it came in
  (``entry_trace_s``: a creeping vehicle's strand is long enough to start a track only
  seconds after its front crossed the first point).

Finished tracks are made monotone by weighted isotonic regression and extrapolated to the
entry point when they were first seen just after it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from pipeline.config import EngineParams

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

STOP_V = 0.15  # px/frame below which a track counts as halted
ENTRY_START_ROWS = 2  # a run starting this close to the first row comes in through it
MIN_BIRTH_PROGRESS = 3.0  # px a new track must advance before it is confirmed
EXIT_TAIL_ROWS = 8.0  # an exit this far before the last row was through a hidden stretch
# a late track that came out from behind something standing over the entry is kept when it
# drives this share of the scanline, for this long, measured in this share of its frames
COVERED_MIN_PROGRESS_FRAC = 0.2
COVERED_MIN_S = 0.5
COVERED_MIN_DET = 0.9


@dataclass
class _Track:
    tid: int
    s: float
    v: float
    born: int
    last_det: int
    last_support: int
    start_born: bool
    frames: list[int] = field(default_factory=list)
    fronts: list[float] = field(default_factory=list)
    rears: list[float] = field(default_factory=list)
    det: list[bool] = field(default_factory=list)
    sup: list[bool] = field(default_factory=list)
    moving: list[bool] = field(default_factory=list)
    own: list[bool] = field(default_factory=list)
    n_det: int = 0
    strength: float = 0.0
    rear: float = math.nan
    exited: bool = False
    halted: bool = False
    confirmed: bool = False
    s_birth: float = 0.0
    reason: str = ""
    late: bool = False
    inner: bool = False
    covered: bool = False


@dataclass
class RawTrack:
    """A finished track, before smoothing.

    Attributes
    ----------
    frames : ndarray of int64, shape (N,)
    fronts, rears : ndarray of float64, shape (N,)
        Front and rear row per frame (rear NaN when unknown, fronts coasted when not detected).
    det : ndarray of bool, shape (N,)
        Whether the front was measured in that frame.
    strength : float
        Sum of the detected run lengths (rows x frames): evidence for de-duplication.
    exited : bool
        The front reached the last scanline pixel.
    start_born : bool
        Born in the first seconds of the video (possibly mid-scanline).
    open_end : bool
        Still being tracked when the video ended.
    """

    tid: int
    frames: I64
    fronts: F64
    rears: F64
    det: npt.NDArray[np.bool_]
    strength: float
    exited: bool
    start_born: bool
    open_end: bool
    reason: str = ""
    moving_det_frac: float = 1.0
    moving_own_frac: float = 1.0
    late: bool = False
    inner: bool = False
    covered: bool = False


class Tracker:
    """Column-by-column front-edge tracker of one scanline.

    Parameters
    ----------
    length : int
        Scanline pixels ``L`` (rows of the STmap).
    fps : float
    params : EngineParams
    """

    def __init__(self, length: int, fps: float, params: EngineParams) -> None:
        self.L = int(length)
        self.fps = float(fps)
        p = params
        self.p = p
        self.max_gap = max(1, round(p.max_gap_s * fps))
        self.max_stop = max(1, round(p.max_stop_s * fps))
        self.max_unseen_stop = max(1, round(p.max_unseen_stop_s * fps))
        self.birth_zone = max(p.min_vehicle_px + 2, p.birth_zone_frac * self.L)
        self.start_frames = round(p.start_birth_s * fps)
        self.cover_frames = max(0, round(p.covered_entry_s * fps))
        self.confirm_limit = max(p.confirm_frames + 2, round(fps))
        self.exit_row = self.L - 1 - p.exit_margin_px
        self.active: list[_Track] = []
        self.finished: list[RawTrack] = []
        self._next = 0
        #: ground distance (metres) of each row from the first one, when calibrated: a
        #: front inside a merged platoon may then start a track a car's spacing behind
        #: the vehicle ahead
        self.ground_m: F64 | None = None
        #: per column of the last ``entry_trace_s`` seconds, up to frame ``_entry_last``: end
        #: row of the run that starts at the first rows (-1: none); a new track's front is
        #: traced back through it to where its strand came in
        self.entry_trace = max(0, round(p.entry_trace_s * fps))
        self._entry_end: deque[int] = deque(maxlen=max(1, self.entry_trace))
        self._entry_last = -1
        #: finished tracks already handed out by :meth:`measured_fronts`
        self._finished_seen = 0

    # ------------------------------------------------------------------------------------
    def step_block(
        self,
        frame0: int,
        ncols: int,
        col: I64,
        start: I64,
        end: I64,
        fine: tuple[I64, I64, I64] | None = None,
        upstream: npt.NDArray[np.bool_] | None = None,
        edge_runs: tuple[I64, I64, I64] | None = None,
    ) -> None:
        """Consume ``ncols`` consecutive STmap columns.

        Parameters
        ----------
        frame0 : int
            Global frame of column 0.
        ncols : int
        col, start, end : ndarray of int64, shape (R,)
            Runs as returned by :func:`pipeline.strands.column_runs` (sorted by column).
        fine : (col, start, end), optional
            Runs of a less merged mask; their ends are extra front candidates for tracks
            whose front is hidden inside a run (touching strands of queued vehicles).
        upstream : ndarray of bool, shape (R,), optional
            Per run: its strand (connected blob) reaches back into the birth zone. Only such
            runs may start a track beyond the birth zone (a vehicle that came out of clutter
            near the entry, not a vehicle crossing the scanline).
        edge_runs : (col, start, end), optional
            Runs of the less merged mask cut at Canny edges: their ends are further front
            candidates for moving tracks (a follower's front edge inside a merged platoon).
        """
        bounds = np.searchsorted(col, np.arange(ncols + 1)).tolist()
        st_all = start.tolist()
        en_all = end.tolist()
        if fine is not None:
            fb = np.searchsorted(fine[0], np.arange(ncols + 1)).tolist()
            fe_all = fine[2].tolist()
        up_all = upstream.tolist() if upstream is not None else None
        if edge_runs is not None:
            eb = np.searchsorted(edge_runs[0], np.arange(ncols + 1)).tolist()
            ee_all = edge_runs[2].tolist()
        for c in range(ncols):
            i0, i1 = bounds[c], bounds[c + 1]
            if self.entry_trace:
                self._entry_end.append(
                    en_all[i0] if i0 < i1 and st_all[i0] <= ENTRY_START_ROWS else -1
                )
                self._entry_last = frame0 + c
            if i0 == i1 and not self.active:
                continue
            fe = fe_all[fb[c] : fb[c + 1]] if fine is not None else []
            up = up_all[i0:i1] if up_all is not None else None
            ee = ee_all[eb[c] : eb[c + 1]] if edge_runs is not None else []
            self._step(frame0 + c, st_all[i0:i1], en_all[i0:i1], fe, up, ee)

    def _step(
        self,
        t: int,
        st: list[int],
        en: list[int],
        fe: list[int] | None = None,
        up: list[bool] | None = None,
        ee: list[int] | None = None,
    ) -> None:
        p = self.p
        fe = fe or []
        ee = ee or []
        nr = len(st)
        taken = [False] * nr
        self.active.sort(key=lambda tr: -tr.s)
        leader_limit = math.inf
        done: list[_Track] = []
        leader_v = 0.0
        leader_run = -1
        ghosts: list[_Track] = []
        # a halted track nobody has seen for a while, reached by the strand of the vehicle
        # behind it, was a false halt (its vehicle left unseen): end it before association
        if len(self.active) > 1:
            for k in range(len(self.active) - 1):
                tr = self.active[k]
                if not tr.halted or t - tr.last_support <= self.max_gap:
                    continue
                fol = self.active[k + 1].s
                for j in range(nr):
                    if st[j] - 2 <= fol <= en[j] + 2 and en[j] >= tr.s - p.gate_back_px:
                        tr.reason = "ghost"
                        ghosts.append(tr)
                        break
            for tr in ghosts:
                self.active.remove(tr)
                self._finish(tr, open_end=False)
        for tr in self.active:
            if not tr.confirmed and tr.n_det >= p.confirm_frames:
                # a new vehicle must move (it is entering), or be there from the start
                tr.confirmed = tr.start_born or tr.s - tr.s_birth >= max(
                    MIN_BIRTH_PROGRESS, p.min_vehicle_px
                ) * (2 if tr.late else 1)
            confirmed = tr.confirmed
            gap = t - tr.last_det
            pred = tr.s + tr.v
            if confirmed:
                hi = pred + p.gate_fwd_px + 0.5 * tr.v + 0.5 * min(gap, 60)
            else:
                hi = tr.s + p.vmax_px_per_frame
            hi = min(hi, tr.s + p.vmax_px_per_frame * gap, leader_limit)
            lo = tr.s - p.gate_back_px
            best = -1
            bestd = math.inf
            for j in range(nr):
                if taken[j]:
                    continue
                e = en[j]
                if lo <= e <= hi:
                    d = abs(e - pred)
                    if d < bestd:
                        best, bestd = j, d
            merged = False
            hold = best
            meas_fine = math.nan
            if best < 0 and (confirmed or tr.inner) and (fe or ee):
                bd = math.inf
                # edge fronts only while moving: a halted follower would take the inner
                # edges of its leader driving off
                for e in fe if tr.halted else fe + ee:
                    if lo <= e <= hi and abs(e - pred) < bd and e < leader_limit:
                        meas_fine, bd = float(e), abs(e - pred)
            if best >= 0 or not math.isnan(meas_fine):
                if best >= 0:
                    taken[best] = True
                    meas = float(en[best])
                    rear = float(st[best])
                    size = en[best] - st[best] + 1
                else:
                    meas = meas_fine
                    rear = math.nan
                    size = 0
                    for j in range(nr):
                        if st[j] - 2 <= meas <= en[j] + 2:
                            hold = j
                            break
                innov = meas - pred
                if not confirmed:
                    # fast initial velocity estimate
                    dt = max(1, t - tr.last_det)
                    vnew = (meas - tr.s) / dt
                    tr.v = min(max(0.5 * tr.v + 0.5 * vnew, 0.0), p.vmax_px_per_frame)
                    tr.s = max(meas, tr.s - p.gate_back_px)
                else:
                    tr.s = max(pred + 0.6 * innov, tr.s - p.gate_back_px)
                    # a vehicle brakes at a few m/s^2: its speed cannot collapse within a
                    # few frames (a track dragged onto a slow pedestrian's strand would)
                    v_floor = tr.v * (1.0 - p.max_decel_frac) - 0.05
                    tr.v = min(max(tr.v + p.track_beta * innov, v_floor, 0.0), p.vmax_px_per_frame)
                tr.halted = confirmed and tr.v < STOP_V
                tr.last_det = t
                tr.last_support = t
                tr.n_det += 1
                tr.rear = rear
                tr.strength += size
                tr.frames.append(t)
                tr.fronts.append(meas)
                tr.rears.append(rear)
                tr.det.append(True)
                tr.sup.append(True)
                tr.moving.append(tr.v > STOP_V)
                # measured on a strand of its own, not inside the run of its leader's front
                tr.own.append(leader_run < 0 or hold != leader_run)
            else:
                supported = False
                for j in range(nr):
                    if st[j] - 2 <= pred <= en[j] + 2:
                        supported = True
                        merged = j == leader_run
                        hold = j
                        break
                behind_leader = merged or leader_limit - tr.s < p.min_vehicle_px
                if tr.halted:
                    tr.v = 0.0
                elif merged:
                    tr.v = leader_v  # moves with the platoon it is merged into
                elif behind_leader:
                    tr.v = min(tr.v, leader_v)
                new_s = min(tr.s + tr.v, max(hi, tr.s))
                tr.s = max(tr.s, new_s)
                if supported:
                    tr.last_support = t
                tr.frames.append(t)
                tr.fronts.append(tr.s)
                tr.rears.append(math.nan)
                tr.det.append(False)
                tr.sup.append(supported)
                tr.moving.append(tr.v > STOP_V)
                tr.own.append(False)
                unsup = t - tr.last_support
                if not confirmed:
                    if gap > 2 or t - tr.born > self.confirm_limit:
                        tr.reason = "unconfirmed"
                        done.append(tr)
                        continue
                elif tr.halted or behind_leader:
                    if unsup > self.max_unseen_stop or gap > self.max_stop:
                        tr.reason = "stop-timeout"
                        done.append(tr)
                        continue
                elif unsup > self.max_gap or gap > 2 * self.max_gap:
                    tr.reason = "lost-unsupported" if unsup > self.max_gap else "lost-supported"
                    done.append(tr)
                    continue
            if not confirmed and t - tr.born > self.confirm_limit:
                tr.reason = "unconfirmed"
                done.append(tr)
                continue
            if tr.s >= self.exit_row and confirmed:
                tr.exited = True
                tr.reason = "exit"
                done.append(tr)
                continue
            leader_limit = tr.s - p.min_vehicle_px
            leader_v = tr.v
            # the run holding this track's front (claimed, or merged into the leader's)
            leader_run = hold
        for tr in done:
            self.active.remove(tr)
            self._finish(tr, open_end=False)
        if self.ground_m is not None and nr and (fe or ee) and t >= self.start_frames:
            self._inner_births(t, st, en, fe + ee)
        # births
        if nr and not all(taken):
            start_phase = t < self.start_frames
            stuck_px = 2 * p.min_vehicle_px
            zone = self.birth_zone

            def stuck(tr: _Track) -> bool:
                return tr.s <= zone and tr.s - tr.s_birth < stuck_px

            rear_most = math.inf
            for j in range(nr - 1, -1, -1):
                if taken[j]:
                    continue
                a, e = st[j], en[j]
                if e - a + 1 < p.min_vehicle_px or e >= self.exit_row:
                    continue
                late = covered = False
                if not start_phase and e > zone:
                    # a clean strand nobody claims, downstream of the birth zone: a vehicle
                    # whose front was lost in the clutter near the entry (a discharging queue)
                    if not (
                        up is not None and up[j] and e - a + 1 >= 2 * p.min_vehicle_px
                    ):
                        continue
                    # clear of the vehicle ahead (an inner part of its body is no vehicle)
                    ahead = min((tr.s for tr in self.active if tr.s > e), default=math.inf)
                    if ahead - e < max(4 * p.min_vehicle_px, 0.1 * self.L):
                        continue
                    # and of any track right behind it (its own, lost in clutter)
                    if any(a - 2 * p.min_vehicle_px <= tr.s < a for tr in self.active):
                        continue
                    late = True
                    covered = self.cover_frames > 0 and any(
                        tr.s <= min(zone, e - p.min_vehicle_px)
                        and len(tr.fronts) > self.cover_frames
                        and tr.s - tr.fronts[-self.cover_frames] <= 2.0
                        for tr in self.active
                    )
                if rear_most == math.inf:
                    rear_most = min((tr.s for tr in self.active if not stuck(tr)), default=math.inf)
                if any(a - 2 <= tr.s <= e + 2 for tr in self.active):
                    continue
                if (
                    not start_phase
                    and not late
                    and (e > self.birth_zone or e >= rear_most - p.min_vehicle_px)
                ):
                    continue
                # tracks stuck behind the new strand near the entry, which never moved, were
                # fragments of it (its shadow, or its body seen before its front)
                for tr in [tr for tr in self.active if tr.s < a and stuck(tr)]:
                    self.active.remove(tr)
                tr = self._spawn(t, float(e), float(a), start_born=start_phase, late=late)
                tr.covered = covered
                tr.strength = e - a + 1
                if self.entry_trace and not start_phase and not late and a <= ENTRY_START_ROWS:
                    self._trace_entry(tr)
                if rear_most == math.inf:
                    rear_most = min((x.s for x in self.active if not stuck(x)), default=math.inf)
                rear_most = min(rear_most, float(e))

    def _spawn(
        self, t: int, front: float, rear: float, *, start_born: bool, late: bool = False,
        inner: bool = False,
    ) -> _Track:  # fmt: skip
        """A new track at ``front``, measured once in frame ``t`` (on its own strand unless
        ``inner``), added to the active ones."""
        tr = _Track(tid=self._next, s=front, v=0.0, born=t, last_det=t, last_support=t,
                    start_born=start_born, s_birth=front, late=late, inner=inner)  # fmt: skip
        self._next += 1
        tr.n_det = 1
        tr.rear = rear
        tr.frames.append(t)
        tr.fronts.append(front)
        tr.rears.append(rear)
        tr.det.append(True)
        tr.sup.append(True)
        tr.moving.append(False)
        tr.own.append(not inner)
        self.active.append(tr)
        return tr

    def _trace_entry(self, tr: _Track) -> None:
        """Prepend a new track's front as it came in through the first rows.

        A strand is only born once it is ``min_vehicle_px`` long, which a vehicle creeping in
        at a fraction of a pixel per frame reaches seconds after its front crossed the first
        point. In the columns before, the same strand is the run starting at the first rows,
        its end (the front) lower the earlier the column. The trace follows that end back while
        it is not ahead of the later one (by more than a pixel) and stops where no run starts
        at the first rows; it is kept only if it gets down to within ``ENTRY_START_ROWS`` + 2
        rows of the first one (else it ran into the strand of the vehicle ahead). The traced
        columns count as measurements (they are the strand's end).
        """
        if self._entry_last != tr.born:
            return
        prev = tr.s
        fr: list[int] = []
        fo: list[float] = []
        # the columns before the birth, latest first (the last entry is the birth column)
        for k, e in enumerate(reversed(self._entry_end)):
            if k == 0:
                continue
            if e < 0 or e > prev + 1 or e < prev - self.p.vmax_px_per_frame:
                break
            fr.append(tr.born - k)
            fo.append(float(e))
            prev = min(prev, float(e))
        if not fr or fo[-1] > ENTRY_START_ROWS + 2:
            return
        fr.reverse()
        fo.reverse()
        # monotone up to the birth front
        fo_arr = np.minimum.accumulate(np.minimum(fo, tr.s)[::-1])[::-1].tolist()
        n = len(fr)
        tr.frames[:0] = fr
        tr.fronts[:0] = fo_arr
        tr.rears[:0] = [math.nan] * n
        tr.det[:0] = [True] * n
        tr.sup[:0] = [True] * n
        tr.moving[:0] = [False] * n
        tr.own[:0] = [True] * n

    def _inner_births(self, t: int, st: list[int], en: list[int], cands: list[int]) -> None:
        """Tracks for fronts hidden in the merged strand of the vehicle ahead (calibrated).

        A candidate front (an end of the less merged mask, or an edge cut) inside a strand
        and inside the birth zone starts a track when the vehicle ahead of it is moving and
        no track is within ``inner_spacing_m`` on the ground (much more than a car and its
        gap: a platoon whose followers no track follows). Such tracks must later drive
        through the scanline to be kept (:func:`keep_track`).
        """
        g = self.ground_m
        assert g is not None
        p = self.p
        last = self.L - 1
        # (row, ground metres, speed) of the active fronts, upstream first; births join them
        fronts = sorted((tr.s, float(g[min(round(tr.s), last)]), tr.v) for tr in self.active)
        for c in sorted(set(cands), reverse=True):
            if c > self.birth_zone or c < p.min_vehicle_px:
                continue
            if not any(st[j] + p.min_vehicle_px <= c <= en[j] for j in range(len(st))):
                continue
            # only inside a platoon on the move (a waiting queue's inner edges are static)
            ahead = next((f for f in fronts if f[0] > c), None)
            if ahead is None or ahead[2] < p.inner_leader_v_px:
                continue
            gc = float(g[min(c, last)])
            if any(abs(gm - gc) < p.inner_spacing_m for _, gm, _ in fronts):
                continue
            self._spawn(t, float(c), math.nan, start_born=False, inner=True)
            fronts = sorted([*fronts, (float(c), gc, 0.0)])

    def _finish(self, tr: _Track, open_end: bool) -> None:
        if not tr.confirmed:
            return
        det = np.asarray(tr.det, dtype=bool)
        last = int(np.flatnonzero(det)[-1]) + 1
        if tr.exited:
            last = len(det)
        elif open_end and tr.halted:
            # a queued vehicle at the end of the clip: keep it while its strand is visible
            last = int(np.flatnonzero(np.asarray(tr.sup, dtype=bool))[-1]) + 1
        self.finished.append(
            RawTrack(
                tid=tr.tid,
                frames=np.asarray(tr.frames[:last], dtype=np.int64),
                fronts=np.asarray(tr.fronts[:last], dtype=np.float64),
                rears=np.asarray(tr.rears[:last], dtype=np.float64),
                det=det[:last],
                moving_det_frac=_moving_det_frac(det, tr.moving),
                moving_own_frac=_moving_det_frac(np.asarray(tr.own, dtype=bool), tr.moving),
                strength=float(tr.strength),
                exited=tr.exited,
                start_born=tr.start_born,
                open_end=open_end,
                reason=tr.reason or ("end-of-video" if open_end else ""),
                late=tr.late,
                inner=tr.inner,
                covered=tr.covered,
            )
        )

    def measured_fronts(self, frame0: int) -> tuple[I64, F64]:
        """Frames and fronts of the measurements made from ``frame0`` on.

        Of the tracks still active and of those finished since the last call: called after
        each :meth:`step_block`, while the window's STmap is at hand (the engine refines
        them, :func:`pipeline.strands.subpixel_fronts`).
        """
        frames: list[int] = []
        fronts: list[float] = []
        for tr in self.active:
            i = len(tr.frames)
            while i > 0 and tr.frames[i - 1] >= frame0:
                i -= 1
            for q in range(i, len(tr.frames)):
                if tr.det[q]:
                    frames.append(tr.frames[q])
                    fronts.append(tr.fronts[q])
        f_out = [np.asarray(frames, dtype=np.int64)]
        s_out = [np.asarray(fronts, dtype=np.float64)]
        for raw in self.finished[self._finished_seen :]:
            sel = raw.det & (raw.frames >= frame0)
            f_out.append(raw.frames[sel])
            s_out.append(raw.fronts[sel])
        self._finished_seen = len(self.finished)
        return np.concatenate(f_out), np.concatenate(s_out)

    def finish(self) -> list[RawTrack]:
        """End of video: close every active track and return all finished tracks.

        Tracks born beyond the birth zone are joined to the lost track of their vehicle
        (:func:`join_fragments`).
        """
        for tr in self.active:
            self._finish(tr, open_end=True)
        self.active = []
        self.finished = join_fragments(
            self.finished,
            self.p.vmax_px_per_frame,
            self.max_stop,
            min_cover_progress=COVERED_MIN_PROGRESS_FRAC * self.L,
            min_cover_frames=round(COVERED_MIN_S * self.fps),
        )
        return self.finished


def join_fragments(
    raws: list[RawTrack],
    vmax: float,
    max_gap: int,
    min_cover_progress: float = math.inf,
    min_cover_frames: int = 0,
    min_cover_det: float = COVERED_MIN_DET,
) -> list[RawTrack]:
    """Join each late-born track to the lost track its vehicle had upstream, or drop it.

    A vehicle lost in clutter near the entry (a discharging queue, a merged platoon) comes
    out downstream as a clean strand that starts a *late* track. Its earlier track ended
    without exiting, upstream of the late track's start and at most ``max_gap`` frames
    before it, reachable at ``vmax`` px/frame. Vehicles keep their order in a lane, so late
    tracks are taken in order of birth and each takes the unjoined candidate furthest
    downstream. The joined track keeps the earlier part up to its last detection before the
    late track starts, bridges the gap linearly, then follows the late track. A late track
    with no such predecessor is dropped (a blob crossing the scanline, a part of a body).

    Parameters
    ----------
    raws : list of RawTrack
    vmax : float
        Largest plausible front speed, px/frame.
    max_gap : int
        Frames between the end of the earlier part and the late start.

    Returns
    -------
    list of RawTrack
    """
    late = sorted((r for r in raws if r.late), key=lambda r: int(r.frames[0]))
    if not late:
        return raws
    used: set[int] = set()
    out_ids: dict[int, RawTrack] = {r.tid: r for r in raws}
    for b in late:
        f0, s0 = int(b.frames[0]), float(b.fronts[0])
        best: RawTrack | None = None
        best_i = -1
        best_s = -math.inf
        for a in out_ids.values():
            if a.late or a.exited or a.tid in used or a.tid == b.tid:
                continue
            det = np.flatnonzero(a.det)
            if det.size == 0 or int(a.frames[det[-1]]) >= f0 + 3:
                continue  # still seen while the late track runs: another vehicle
            before = det[a.frames[det] < f0]
            if before.size == 0:
                continue
            i = int(before[-1])
            fa, sa = int(a.frames[i]), float(a.fronts[i])
            if not (f0 - max_gap <= fa < f0 and sa <= s0 + 2.0):
                continue
            if s0 - sa > vmax * (f0 - fa) + 10.0:
                continue
            if _crosses_others(fa, sa, f0, s0, [c for c in out_ids.values() if c not in (a, b)]):
                continue  # another vehicle passes between: order would be broken
            if sa > best_s:
                best, best_i, best_s = a, i, sa
        if best is None:
            if (
                b.covered
                and b.exited
                and float(b.fronts[-1] - b.fronts[0]) >= min_cover_progress
                and int(b.frames[-1] - b.frames[0]) >= min_cover_frames
                and float(np.mean(b.det)) >= min_cover_det
            ):
                # it came out from behind something standing over the entry (a tall vehicle
                # of the next lane, a bus at its stop) and drove out: a vehicle of its own
                out_ids[b.tid] = replace(b, late=False)
                continue
            # no lost vehicle to continue: a blob crossing the scanline or a part of a body
            out_ids.pop(b.tid)
            continue
        used.add(best.tid)
        out_ids.pop(b.tid)
        out_ids[best.tid] = _join(best, best_i, b)
    return list(out_ids.values())


def _crosses_others(fa: int, sa: float, f0: int, s0: float, others: list[RawTrack]) -> bool:
    """Does any other track cross the straight bridge from ``(fa, sa)`` to ``(f0, s0)``?"""
    margin = 2.0
    for c in others:
        if c.frames[0] > f0 or c.frames[-1] < fa:
            continue
        sel = (c.frames >= fa) & (c.frames <= f0)
        if not sel.any():
            continue
        fr = c.frames[sel]
        d = c.fronts[sel] - (sa + (fr - fa) / max(1, f0 - fa) * (s0 - sa))
        if d.min() < -margin and d.max() > margin:
            return True
    return False


def _join(a: RawTrack, last: int, b: RawTrack) -> RawTrack:
    """``a`` up to its sample ``last``, a linear bridge, then ``b``."""
    f0 = int(b.frames[0])
    k = last + 1
    fa, sa = int(a.frames[last]), float(a.fronts[last])
    gap = np.arange(fa + 1, f0, dtype=np.int64)
    w = (gap - fa) / max(1, f0 - fa)
    s_gap = sa + w * (float(b.fronts[0]) - sa)
    n_a, n_b = k, b.frames.size
    return RawTrack(
        tid=a.tid,
        frames=np.concatenate([a.frames[:k], gap, b.frames]),
        fronts=np.concatenate([a.fronts[:k], s_gap, b.fronts]),
        rears=np.concatenate([a.rears[:k], np.full(gap.size, np.nan), b.rears]),
        det=np.concatenate([a.det[:k], np.zeros(gap.size, dtype=bool), b.det]),
        strength=a.strength + b.strength,
        exited=b.exited,
        start_born=a.start_born,
        open_end=b.open_end,
        reason=f"{a.reason}+{b.reason}",
        moving_det_frac=(a.moving_det_frac * n_a + b.moving_det_frac * n_b) / (n_a + n_b),
        moving_own_frac=(a.moving_own_frac * n_a + b.moving_own_frac * n_b) / (n_a + n_b),
        late=False,
    )


def _moving_det_frac(det: npt.NDArray[np.bool_], moving: list[bool]) -> float:
    mv = np.asarray(moving, dtype=bool)
    if mv.sum() < 10:
        return 1.0
    return float(det[mv].mean())


def _moving_own_frac(det: npt.NDArray[np.bool_], own: list[bool], moving: list[bool]) -> float:
    """Of the frames where the track moved and was measured, the fraction on its own strand."""
    mv = np.asarray(moving, dtype=bool) & det
    if mv.sum() < 10:
        return 1.0
    return float(np.asarray(own, dtype=bool)[mv].mean())


@dataclass
class Trajectory:
    """A smoothed, monotone front trajectory in STmap rows.

    Attributes
    ----------
    frames : ndarray of int64, shape (N,)
        Consecutive frames.
    rows : ndarray of float64, shape (N,)
        Front row (0 … L-1), non-decreasing.
    rear_rows : ndarray of float64, shape (N,)
        Rear row (NaN where unknown), never ahead of the front.
    raw : RawTrack
    det : ndarray of bool, shape (N,)
        Whether the front was measured in that frame (not coasted or extrapolated).
    """

    frames: I64
    rows: F64
    rear_rows: F64
    raw: RawTrack
    det: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))


def isotonic_increasing(y: F64, w: F64) -> F64:
    """Weighted least-squares non-decreasing fit (pool adjacent violators).

    Parameters
    ----------
    y, w : ndarray of float64, shape (N,)
        Values and positive weights.

    Returns
    -------
    ndarray of float64, shape (N,)
    """
    vals: list[float] = []
    wts: list[float] = []
    cnt: list[int] = []
    for yi, wi in zip(y.tolist(), w.tolist(), strict=True):
        v, ww, c = yi, wi, 1
        while vals and vals[-1] > v:
            pv, pw, pc = vals.pop(), wts.pop(), cnt.pop()
            v = (pv * pw + v * ww) / (pw + ww)
            ww += pw
            c += pc
        vals.append(v)
        wts.append(ww)
        cnt.append(c)
    return np.repeat(np.asarray(vals, dtype=np.float64), cnt)


def smooth_track(
    raw: RawTrack,
    length: int,
    fps: float,
    ground_m: F64 | None = None,
    last_frame: int | None = None,
) -> Trajectory:
    """Monotone smoothing and entry extrapolation of one track.

    Parameters
    ----------
    raw : RawTrack
    length : int
        Scanline pixels ``L``.
    fps : float
    ground_m : ndarray, shape (L,), optional
        Ground distance (metres) of each row from the first one, when calibrated: the head
        is then extrapolated at a constant speed on the ground, not in rows (a row covers
        more road the farther it is from the camera).
    last_frame : int, optional
        Last frame of the video: a tail extrapolated through a hidden last stretch stops there.

    Returns
    -------
    Trajectory
    """
    w = np.where(raw.det, 1.0, 0.05)
    y = isotonic_increasing(raw.fronts, w)
    y = np.clip(y, 0.0, length - 1.0)
    frames = raw.frames
    det = raw.det.copy()
    rear = np.where(raw.det, np.minimum(raw.rears, y), np.nan)
    if raw.exited:
        gap = length - 1.0 - float(y[-1])
        k = min(len(y) - 1, max(3, round(0.3 * fps)))
        v1 = (y[-1] - y[-1 - k]) / max(1, frames[-1] - frames[-1 - k]) if k > 0 else 0.0
        if gap > EXIT_TAIL_ROWS and v1 > 0.2:
            # it left through a hidden last stretch: on at its last speed to the last point
            n_fwd = min(math.ceil(gap / v1), round(2 * fps))
            if last_frame is not None:
                n_fwd = max(0, min(n_fwd, last_frame - int(frames[-1])))
            ff = np.arange(frames[-1] + 1, frames[-1] + 1 + n_fwd, dtype=np.int64)
            yf = np.minimum(y[-1] + v1 * (ff - frames[-1]), length - 1.0)
            if n_fwd and math.ceil(gap / v1) <= n_fwd:
                yf[-1] = length - 1.0
            frames = np.concatenate([frames, ff])
            y = np.concatenate([y, yf])
            rear = np.concatenate([rear, np.full(n_fwd, np.nan)])
            det = np.concatenate([det, np.zeros(n_fwd, dtype=bool)])
        else:
            y[-1] = length - 1.0
    # a head that waits near the entry and then leaves at speed was not this vehicle (no car
    # goes from standing to that speed at once): its shadow or body ahead of its front
    if not raw.start_born and y.size > 2:
        head = _false_head(y, fps)
        if head > 0:
            frames, y, rear, det = frames[head:], y[head:], rear[head:], det[head:]
    # extrapolate back to the entry point when first seen just after it
    if not raw.start_born and y[0] > 0.5 and frames[0] > 0:
        k = min(len(y) - 1, max(3, round(0.3 * fps)))
        v0 = (y[k] - y[0]) / max(1, frames[k] - frames[0]) if k > 0 else 0.0
        if v0 > 0.2:
            rows_to_g, g_to_rows, _ = road_position(ground_m, length)
            g0, gk = rows_to_g(y[0]), rows_to_g(y[k])
            vg = (gk - g0) / max(1, frames[k] - frames[0])  # per frame, rows or metres
            # frames back to the first point (a whole number stays whole under rounding)
            n_back = min(math.ceil(g0 / vg - 1e-9), int(frames[0]), round(2 * fps))
            if n_back > 0:
                fb = np.arange(frames[0] - n_back, frames[0], dtype=np.int64)
                yb = np.maximum(g_to_rows(np.maximum(g0 - vg * (frames[0] - fb), 0.0)), 0.0)
                frames = np.concatenate([fb, frames])
                y = np.concatenate([yb, y])
                rear = np.concatenate([np.full(n_back, np.nan), rear])
                det = np.concatenate([np.zeros(n_back, dtype=bool), det])
    return Trajectory(frames=frames, rows=y, rear_rows=rear, raw=raw, det=det)


def road_position(
    ground_m: F64 | None, length: int
) -> tuple[Callable[[Any], Any], Callable[[Any], Any], bool]:
    """Rows → position along the road and back, and whether that position is in metres.

    Metres on the ground when ``ground_m`` (each row's ground distance from the first, when
    calibrated) is strictly increasing; otherwise rows themselves (the identity).
    """
    if ground_m is None or ground_m.size != length or not bool(np.all(np.diff(ground_m) > 0)):
        return (lambda r: r), (lambda x: x), False
    idx = np.arange(length, dtype=np.float64)
    g = ground_m

    def to_x(rows: Any) -> Any:
        return np.interp(rows, idx, g)

    def to_rows(x: Any) -> Any:
        return np.interp(x, g, idx)

    return to_x, to_rows, True


LEAP_PX = 4.0  # a front this far (plus twice its motion) ahead of the last one has leapt
HOLD_S = 0.3  # ... onto something static when it then advances at under half its speed
STILL_PX = 1.5
LAND_FRAMES = 3  # a leap may take this many frames


def reject_leaps(
    frames: I64, fronts: F64, det: npt.NDArray[np.bool_], fps: float
) -> tuple[F64, npt.NDArray[np.bool_]]:
    """Drop measured fronts that leapt ahead of a moving vehicle onto something static.

    A moving vehicle's strand that touches static clutter ahead (a marking the background
    has not absorbed, the tail of a waiting queue) ends at the clutter: its front leaps
    forward and then stays put (advances at less than half the vehicle's speed) while the
    vehicle catches up. No vehicle does that (it would need an impossible acceleration and
    then an impossible stop). Such fronts, from the leap until the front moves again, are
    replaced by the straight line between the measurements around them and no longer count
    as measured. Stalls, the mirror image, are treated alike (:func:`_reject_stalls`).

    Parameters
    ----------
    frames : ndarray of int64, shape (N,)
    fronts : ndarray of float64, shape (N,)
    det : ndarray of bool, shape (N,)
    fps : float

    Returns
    -------
    fronts, det : ndarray
        The leapt samples unmarked; they and the coasted samples between measurements lie on
        the line between the accepted measurements around them (:func:`bridge_gaps`).
        Unchanged inputs when nothing leapt.
    """
    idx = np.flatnonzero(det)
    if idx.size < 6:
        return fronts, det
    yy = fronts[idx]
    # both patterns need a jump between consecutive measurements: most tracks have none
    cands = (np.flatnonzero(np.diff(yy) > LEAP_PX) + 1).tolist()
    if not cands:
        return fronts, det
    f = frames[idx].astype(np.float64).tolist()
    y = yy.tolist()
    n = len(y)
    hold = max(2.0, HOLD_S * fps)
    reject = [False] * n
    for k in cands:
        if reject[k]:
            continue
        acc = _accepted_before(reject, k)
        if not acc:
            continue
        v = _speed(f, y, acc)
        last = acc[-1]
        if v < 0.3 or y[k] - y[last] <= LEAP_PX + 2.0 * v * (f[k] - f[last]):
            continue
        # it may land over a few frames (the strand grows onto the clutter) ...
        k2 = k
        while k2 + 1 < n and f[k2 + 1] - f[k] <= LAND_FRAMES and y[k2 + 1] - y[k2] > STILL_PX:
            k2 += 1
        # ... then holds until it advances, over the last HOLD_S, at half that speed again
        m = k2
        j = k2
        while m + 1 < n:
            while f[j] < f[m + 1] - hold:
                j += 1
            if y[m + 1] - y[j] > STILL_PX + 0.5 * v * (f[m + 1] - f[j]):
                break
            m += 1
        if f[m] - f[k2] >= hold and m + 1 < n:
            for q in range(k, m + 1):
                reject[q] = True
    _reject_stalls(f, y, reject, hold, cands)
    rej = np.asarray(reject, dtype=bool)
    if not rej.any():
        return fronts, det
    d = det.copy()
    d[idx[rej]] = False
    # every rejection lies between two accepted measurements: the line between them
    return bridge_gaps(frames, fronts, d), d


def _accepted_before(reject: list[bool], k: int, count: int = 10) -> list[int]:
    """Indices of the last ``count`` accepted measurements before ``k`` (in order).

    Rejected ones are skipped, not counted: right after a rejected leap the measurements
    before it still tell the vehicle's speed.
    """
    out: list[int] = []
    q = k - 1
    while q >= 0 and len(out) < count:
        if not reject[q]:
            out.append(q)
        q -= 1
    return out[::-1]


def _speed(f: list[float], y: list[float], acc: list[int]) -> float:
    """Mean front speed (px/frame) over measurements ``acc`` (whole-pixel rows: a slow
    vehicle's per-frame steps are mostly 0 or 1, so not a median of steps)."""
    if len(acc) >= 3 and f[acc[-1]] > f[acc[0]]:
        return max(0.0, (y[acc[-1]] - y[acc[0]]) / (f[acc[-1]] - f[acc[0]]))
    return 0.0


def _reject_stalls(
    f: list[float], y: list[float], reject: list[bool], hold: float, cands: list[int]
) -> None:
    """Mark fronts that stalled while their vehicle drove on (in place).

    The mirror image of a leap: a moving front stops for ``HOLD_S`` or more (its vehicle
    crosses rows where the strand is lost, such as markings the static-noise removal
    rebuilt), then leaps ahead by about the distance the vehicle covered meanwhile. A
    vehicle that really stopped starts gradually, and its first move does not make up for
    the wait.
    """
    for k in cands:
        m = k - 1
        if reject[k] or reject[m]:
            continue
        i = m
        while i > 0 and not reject[i - 1] and y[m] - y[i - 1] <= STILL_PX:
            i -= 1
        if i == 0 or f[m] - f[i] < hold:
            continue
        v = _speed(f, y, _accepted_before(reject, i + 1))
        if (
            v >= 0.3
            and y[k] - y[m] > LEAP_PX + 2.0 * v * (f[k] - f[m])
            and y[k] - y[i] >= 0.4 * v * (f[k] - f[i])
        ):
            for q in range(i + 1, m + 1):
                reject[q] = True


def clean_fronts(frames: I64, rows: F64, det: npt.NDArray[np.bool_], fps: float) -> F64:
    """Output fronts of a finished track: leaps and stalls removed, gaps bridged.

    Applied to the monotone rows of a track once counting and de-duplication are done (they
    keep deciding on the rows as tracked); the result stays non-decreasing.
    """
    return clean_track(frames, rows, det, fps)[0]


def clean_track(
    frames: I64, rows: F64, det: npt.NDArray[np.bool_], fps: float
) -> tuple[F64, npt.NDArray[np.bool_]]:
    """:func:`clean_fronts`, and which fronts are still measurements: the leapt and stalled
    ones it replaced by a line are not."""
    if det.size != rows.size:
        return rows, det
    _, d = reject_leaps(frames, rows, det, fps)
    return np.maximum.accumulate(bridge_gaps(frames, rows, d)), d


def bridge_gaps(frames: I64, fronts: F64, det: npt.NDArray[np.bool_]) -> F64:
    """Fronts between two measurements on the straight line joining them.

    While unmeasured the tracker coasts a front on a prediction (at its speed, or at its
    leader's when merged into the leader's strand, which is 0 behind a waiting queue). Once
    the front is measured again, where the vehicle went in between is known better from both
    ends: a vehicle that rolled on behind a standing queue did not stand still and then leap.
    Samples before the first and after the last measurement are left as predicted.

    Returns
    -------
    ndarray of float64
        A copy of ``fronts``.
    """
    idx = np.flatnonzero(det)
    out = fronts.copy()
    if idx.size < 2:
        return out
    inner = np.arange(int(idx[0]), int(idx[-1]) + 1)
    gap = inner[~det[inner]]
    if gap.size:
        out[gap] = np.interp(frames[gap], frames[idx], fronts[idx])
    return out


def _false_head(y: F64, fps: float, still_px: float = 2.0, fast: float = 1.0) -> int:
    """Frames of a stationary start followed at once by fast motion (0 when there is none).

    The head is the first stretch where the front stays within ``still_px`` of its first
    value for at least 0.3 s; it is false when the front then moves more than ``fast``
    px/frame on average over the next 0.3 s — a start from standstill is gradual.
    """
    k = max(2, round(0.3 * fps))
    still = np.flatnonzero(y > y[0] + still_px)
    if still.size == 0:
        return 0
    i0 = int(still[0]) - 1
    if i0 < k or i0 + k >= y.size:
        return 0
    if (y[i0 + k] - y[i0]) / k <= fast:
        return 0
    return i0


def keep_track(raw: RawTrack, length: int, fps: float, params: EngineParams) -> bool:
    """Reporting rule: a real vehicle progressed, exited, or was cut by the clip's ends.

    Parameters
    ----------
    raw : RawTrack
    length : int
    fps : float
    params : EngineParams
    """
    if raw.det.sum() < params.confirm_frames:
        return False
    if raw.moving_det_frac < 0.25:
        # never seen on its own while moving: a second track on another vehicle's strand
        return False
    if raw.moving_own_frac < params.min_own_frac:
        # its front moved inside its leader's strand nearly all the time: an inner edge of
        # the leader (windscreen, roof, the body of a tall vehicle in perspective)
        return False
    if raw.inner and not (raw.exited or raw.open_end):
        # born inside another vehicle's strand: only a vehicle that drives through counts
        return False
    prog = float(raw.fronts[raw.det].max() - raw.fronts[raw.det].min())
    if raw.exited or prog >= params.min_track_progress_frac * length:
        return True
    # cut by the clip: waiting at its start or still approaching/waiting at its end
    long_enough = raw.det.sum() >= max(params.confirm_frames, round(0.5 * fps))
    return bool((raw.start_born or raw.open_end) and long_enough)
