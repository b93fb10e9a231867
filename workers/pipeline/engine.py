"""The scanline trajectory engine: a pure, stateful object fed with frames.

Usage::

    eng = ScanlineEngine(scanlines, fps=30.0, frame_size=(w, h))
    # (2P,) uint8 per frame: luma, then the chroma cue (eng.channels == 2 by default)
    for samples in reader.iter_samples(eng.pixel_uv, chroma=eng.channels == 2):
        eng.push(samples)
    tracks = eng.finish()

``eng.pixel_uv`` holds the pixels of all scanlines concatenated, so a single decode pass
builds every STmap. Frames are buffered in overlapping time windows
(:class:`pipeline.stmap.WindowBuffer`); when a window is complete each scanline's STmap goes
through preprocessing (:mod:`pipeline.preprocess`), strand detection (:mod:`pipeline.strands`)
and the front-edge tracker (:mod:`pipeline.trajectory`). Memory is bounded by the window size,
not by the video length. :meth:`ScanlineEngine.finish` de-duplicates vehicles that invade a
scanline from an adjacent lane and maps trajectories back to pixels.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import numpy.typing as npt

from pipeline.config import EngineParams
from pipeline.errors import ParamsError, ScanlineError
from pipeline.following import fit_newell, newell_head
from pipeline.invaders import BodyBox, Camera, lane_directions, rays_through_body
from pipeline.preprocess import (
    RowStats,
    apply_offsets,
    canny_both,
    fill_rows,
    hidden_ends,
    histogram_valleys,
    illumination_offsets,
    occluded_rows,
    remove_shadows,
    replace_rows,
    row_histograms,
    segment_weights,
    static_noise_rows,
    still_rows,
)
from pipeline.scanline import Scanline
from pipeline.stmap import PictureAccumulator, Window, WindowBuffer
from pipeline.strands import (
    background_mask,
    clean_blobs,
    column_runs,
    fine_strands,
    fuse,
    label_components,
    shadow_fringes,
    subpixel_fronts,
    time_difference,
)
from pipeline.trajectory import Tracker, clean_track, keep_track, road_position, smooth_track

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
U8 = npt.NDArray[np.uint8]
STILL_PX = 0.15  # px/frame: a front slower than this is waiting
ENTRY_ROWS = 3.0  # a track starting this close to the first row entered through it
MOVING_PX = 0.5  # px/frame: a front at least this fast is driving


@dataclass
class EngineTrack:
    """One vehicle trajectory along one scanline.

    Attributes
    ----------
    scanline_id : str
    frames : ndarray of int64, shape (N,)
        Consecutive frame indices.
    s_px : ndarray of float64, shape (N,)
        Front distance from the scanline's first point (pixels), non-decreasing.
    u, v : ndarray of float64, shape (N,)
        Image position of the front.
    rear_s_px : ndarray of float64, shape (N,)
        Rear distance (NaN where unknown).
    strength : float
        Strand evidence (detected rows x frames).
    exited : bool
        The front reached the scanline's last point.
    own_frac : float
        Fraction of its moving frames measured on a strand of its own (not inside the run of
        the vehicle ahead).
    """

    scanline_id: str
    frames: I64
    s_px: F64
    u: F64
    v: F64
    rear_s_px: F64
    strength: float
    exited: bool
    rows: F64 = field(repr=False)
    own_frac: float = 1.0
    #: per frame: the front was measured (not coasted or extrapolated); empty when unknown
    det: npt.NDArray[np.bool_] = field(
        default_factory=lambda: np.zeros(0, dtype=bool), repr=False
    )


@dataclass
class _Lane:
    sl: Scanline
    offset: int
    length: int
    arclen: F64
    pix: I64
    stats: RowStats
    tracker: Tracker
    picture: PictureAccumulator
    prev_peak: I64 | None = None
    #: row histograms of the chroma STmap (when the chroma cue is on)
    cstats: RowStats | None = None
    crossings: int = 0
    motion_fwd: float = 0.0
    motion_abs: float = 0.0
    #: per row, moving stretches (about 2 s) in which it stayed still, and moving stretches
    still: I64 | None = None
    moving: int = 0
    #: ground distance (metres) of each pixel from the first one, when calibrated
    ground_m: F64 | None = None
    #: per window (first frame, end frame, rows): the rows rebuilt from their neighbours
    #: (an occluder filled, static noise replaced), where a front is not measured itself
    rebuilt: list[tuple[int, int, npt.NDArray[np.bool_]]] = field(default_factory=list)
    #: per window, the measured fronts refined to a fraction of a pixel
    #: (:func:`pipeline.strands.subpixel_fronts`): keys ``frame * (length + 1) + row`` and
    #: the refined arclengths
    subpx_keys: list[I64] = field(default_factory=list)
    subpx_s: list[F64] = field(default_factory=list)


class ScanlineEngine:
    """Stateful scanline engine (see module docstring).

    Parameters
    ----------
    scanlines : sequence of Scanline
    fps : float
        Frame rate of the video.
    frame_size : (w, h), optional
        When given, every scanline pixel must lie inside the frame.
    params : EngineParams, optional
    expected_frames : int, optional
        Frames the video announces: a short clip is cut into ``window_splits`` windows of at
        least ``min_window_s`` (see :class:`~pipeline.config.EngineParams`).
    camera : Camera, optional
        The calibration, when known. Three steps then reason in metres: adjacent-lane
        de-duplication asks whether a track looks through the body of the neighbour lane's
        vehicle (:mod:`pipeline.invaders`), waiting fronts of one lane closer than a car are
        merged (:func:`merge_standing_edges`), and fronts hidden in a moving platoon start
        tracks (``inner_births``).

    Raises
    ------
    ScanlineError
        No scanlines, duplicated ids or pixels outside the frame.
    ParamsError
        Non-positive frame rate.
    """

    def __init__(
        self,
        scanlines: Sequence[Scanline],
        fps: float,
        frame_size: tuple[int, int] | None = None,
        params: EngineParams | None = None,
        expected_frames: int | None = None,
        camera: Camera | None = None,
    ) -> None:
        if not scanlines:
            raise ScanlineError("at least one scanline is needed")
        ids = [s.id for s in scanlines]
        if len(set(ids)) != len(ids):
            raise ScanlineError("scanline ids must be unique")
        if not (fps > 0 and math.isfinite(fps)):
            raise ParamsError(f"frame rate must be positive, got {fps}")
        self.params = params or EngineParams()
        self.camera = camera
        self.fps = float(fps)
        self.frame_size = frame_size
        p = self.params
        lanes: list[_Lane] = []
        off = 0
        uv: list[I64] = []
        for sl in scanlines:
            pix = sl.pixels()
            if frame_size is not None:
                w, h = frame_size
                if (
                    pix[:, 0].min() < 0
                    or pix[:, 1].min() < 0
                    or pix[:, 0].max() >= w
                    or pix[:, 1].max() >= h
                ):
                    raise ScanlineError(f"scanline {sl.id!r} leaves the {w}x{h} frame")
            length = int(pix.shape[0])
            lanes.append(
                _Lane(
                    sl=sl,
                    offset=off,
                    length=length,
                    arclen=sl.arclength(),
                    pix=pix,
                    stats=RowStats(length),
                    tracker=Tracker(length, fps, p),
                    picture=PictureAccumulator(length, p.stmap_max_cols, expected_frames),
                    cstats=RowStats(length) if p.chroma else None,
                )
            )
            uv.append(pix)
            off += length
        self._lanes = lanes
        if camera is not None:
            for ln in lanes:
                ln.ground_m = _ground_arclength(camera, ln.pix)
                if self.params.inner_births:
                    ln.tracker.ground_m = ln.ground_m
        self.pixel_uv: I64 = np.concatenate(uv, axis=0)
        #: sample channels per pixel: luma, and the chroma cue ``|U-128|+|V-128|`` when on
        self.channels = 2 if p.chroma else 1
        self._n_pix = int(self.pixel_uv.shape[0])
        self.core = max(1, round(p.window_s * fps))
        if expected_frames and p.window_splits > 1:
            # a clip shorter than a few windows is cut into `window_splits` windows, so the
            # first ones are analysed while the decoder still runs (not all after it)
            short = max(round(p.min_window_s * fps), math.ceil(expected_frames / p.window_splits))
            self.core = max(1, min(self.core, short))
        self.crossing_frames = round(p.crossing_max_s * fps)
        self.margin = max(16, self.crossing_frames + 8)
        self._buf = WindowBuffer(self.channels * self._n_pix, self.core, self.margin)
        self.windows = 0
        #: worker threads for the last window (decoding is over by then)
        self.threads = max(1, min(4, os.cpu_count() or 1))
        self._finished = False
        #: when True, the last window's intermediate images are kept per scanline (debugging)
        self.keep_debug = False
        self.debug: dict[str, dict[str, U8]] = {}

    # ------------------------------------------------------------------------------------
    @property
    def frames(self) -> int:
        """Frames pushed so far."""
        return self._buf.frames

    @property
    def scanlines(self) -> list[Scanline]:
        """The scanlines, in input order."""
        return [ln.sl for ln in self._lanes]

    def push(self, samples: U8) -> bool:
        """Add one frame's samples. Returns True when a window was analysed.

        Parameters
        ----------
        samples : ndarray of uint8, shape (P,) or (2P,)
            Luma at :attr:`pixel_uv`, followed by the chroma cue when :attr:`channels` is 2
            (see :meth:`jobs.video_io.VideoReader.iter_samples`). Luma alone is accepted
            then too: the chroma cue is zero (a grey video).
        """
        if self._finished:
            raise RuntimeError("engine already finished")
        n = int(samples.shape[0])
        if n != self.channels * self._n_pix:
            if n != self._n_pix:
                raise ValueError(
                    f"expected {self.channels * self._n_pix} samples per frame, got {n}"
                )
            full = np.zeros(self.channels * self._n_pix, dtype=np.uint8)
            full[:n] = samples
            samples = full
        win = self._buf.push(samples)
        if win is None:
            return False
        self._process(win)
        return True

    def push_frame(self, luma: U8) -> bool:
        """Add one luma frame, shape (h, w) uint8 (sampled at :attr:`pixel_uv`; no chroma)."""
        return self.push(luma[self.pixel_uv[:, 1], self.pixel_uv[:, 0]])

    # ------------------------------------------------------------------------------------
    def _process(self, win: Window) -> None:
        p = self.params
        fps = self.fps
        n_core = win.core_end - win.core_start
        core = slice(win.core_start - win.start, win.core_end - win.start)
        decay_bg = math.exp(-n_core / (p.bg_memory_s * fps))
        decay_noise = math.exp(-n_core / (p.noise_memory_s * fps))

        def run(ln: _Lane) -> None:
            self._process_lane(ln, win, core, n_core, decay_bg, decay_noise)

        if win.last and len(self._lanes) > 1 and self.threads > 1:
            # the decoder is done: use the idle cores (OpenCV/numpy release the GIL)
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=self.threads) as ex:
                list(ex.map(run, self._lanes))
        else:
            for ln in self._lanes:
                run(ln)
        self.windows += 1

    def _process_lane(
        self,
        ln: _Lane,
        win: Window,
        core: slice,
        n_core: int,
        decay_bg: float,
        decay_noise: float,
    ) -> None:
        p = self.params
        fps = self.fps
        g0 = win.stmap(ln.offset, ln.length)
        ln.picture.add(g0[:, core], win.core_start)
        still, moving = still_rows(g0, core, p.diff_dt, p.diff_threshold, round(2.0 * fps))
        ln.still = still if ln.still is None else ln.still + still
        ln.moving += moving
        g = g0
        cstats = ln.cstats
        c = win.stmap(self._n_pix + ln.offset, ln.length) if cstats is not None else None
        if p.illumination_correction:
            level = ln.prev_peak
            if level is None:
                level = histogram_valleys(row_histograms(g, 4), p.bg_valley_frac, 1, 1)[0]
            g = apply_offsets(g, illumination_offsets(g, level))
        rebuilt: npt.NDArray[np.bool_] | None = None
        # blind spots: rows hidden by a static occluder (pole, mast arm) cut every strand
        if p.occluder_fill:
            widest = max(p.occluder_max_rows, round(p.occluder_max_frac * ln.length))
            occ = occluded_rows(
                g,
                core,
                p.diff_dt,
                p.diff_threshold,
                widest,
                wide_rows=min(p.occluder_wide_max_rows, round(p.occluder_wide_frac * ln.length)),
                chunk_cols=max(1, round(2.0 * fps)),
            )
            if occ.any():
                g = fill_rows(g, occ)
                if c is not None:
                    c = fill_rows(c, occ)
                rebuilt = occ.copy()
        # Algorithm 1: static noise
        edges, edges_d = canny_both(g, p.canny_low, p.canny_high)
        noise = static_noise_rows(
            edges_d, ln.stats, core, decay_noise, p.noise_threshold, p.noise_horizon_s * fps
        )
        if noise.any():
            rebuilt = noise.copy() if rebuilt is None else rebuilt | noise
            g = replace_rows(g, noise, p.noise_knn, p.noise_max_gap_rows)
            edges[noise] = 0
            if c is not None:
                c = replace_rows(c, noise, p.noise_knn, p.noise_max_gap_rows)
        if rebuilt is not None:
            end = win.core_start + n_core
            last = ln.rebuilt[-1] if ln.rebuilt else None
            if last is not None and last[1] == win.core_start and np.array_equal(last[2], rebuilt):
                ln.rebuilt[-1] = (last[0], end, last[2])  # the same rows: one entry (streams)
            else:
                ln.rebuilt.append((win.core_start, end, rebuilt))
        # Algorithm 3: row histograms over a long horizon
        gc = g[:, core]
        wts = (
            segment_weights(gc, p.bg_segment_jump, max(1, round(p.bg_segment_cap_s * fps)))
            if p.bg_segment_cap_s > 0
            else None
        )
        ln.stats.hist = ln.stats.hist * decay_bg + row_histograms(gc, 2, wts)
        peak, t1, t2 = histogram_valleys(
            ln.stats.hist,
            p.bg_valley_frac,
            p.bg_min_halfwidth,
            p.bg_max_halfwidth,
            prefer_consistent=p.bg_spatial_vote,
        )
        ln.prev_peak = peak
        # Algorithm 2: shadows (dark, textureless pixels)
        colour = ~background_mask(g, t1, t2)
        motion = time_difference(g, p.diff_dt, p.diff_threshold)
        if cstats is not None and c is not None:
            # the chroma cue: its own row background (the pavement is nearly neutral) and
            # time differencing; a car with the pavement's luma still stands out here
            cstats.hist = cstats.hist * decay_bg + row_histograms(c[:, core], 2, wts)
            _, c1, c2 = histogram_valleys(
                cstats.hist, p.bg_valley_frac, p.chroma_min_halfwidth, p.chroma_max_halfwidth
            )
            colour |= ~background_mask(c, c1, c2)
            motion |= time_difference(c, p.diff_dt, p.chroma_diff_threshold)
        mask = fuse(colour, motion, edges, p.close_rows)
        if p.shadow_enabled:
            mean_max = np.minimum(p.shadow_mean, p.shadow_mean_ratio * peak.astype(np.float64))
            _, shadow = remove_shadows(g, peak, mean_max, p.shadow_variance, p.shadow_floor_ratio)
            drop = shadow_fringes(mask, shadow, p.shadow_max_strand_frac, p.shadow_ends_only)
            if drop.any():
                colour &= ~drop
                motion &= ~drop
                edges = np.where(drop, np.uint8(0), edges)
                mask = fuse(colour, motion, edges, p.close_rows)
        mask, rep = clean_blobs(
            mask,
            p.min_blob_area,
            self.crossing_frames,
            p.crossing_max_progress_px,
            round(p.crossing_max_rows_frac * ln.length),
            protect_left=not win.first,
            protect_right=not win.last,
            deep_rows=max(1, round(p.crossing_entry_deep_frac * ln.length))
            if p.crossing_entry_deep_frac > 0
            else None,
        )
        ln.crossings += rep.crossing
        fwd, tot = motion_direction(g[:, core], mask[:, core])
        ln.motion_fwd += fwd
        ln.motion_abs += tot
        if self.keep_debug:
            self.debug[ln.sl.id] = {
                "grey": g0,
                "clean": g,
                "colour": colour.astype(np.uint8) * 255,
                "motion": motion.astype(np.uint8) * 255,
                "edges": edges,
                "mask": mask,
            }
            if c is not None:
                self.debug[ln.sl.id]["chroma"] = c
        col, st, en = column_runs(mask[:, core], min_len=2)
        fine_mask = fine_strands(colour[:, core], motion[:, core], mask[:, core])
        fine = column_runs(fine_mask, min_len=p.min_vehicle_px)
        edge_runs = (
            column_runs(
                np.where(edges[:, core] > 0, np.uint8(0), fine_mask), min_len=p.min_vehicle_px
            )
            if p.edge_fronts
            else None
        )
        up = (
            runs_reaching(mask[:, core], col, st, ln.tracker.birth_zone)
            if p.late_births
            else None
        )
        if p.hidden_exit:
            # a vehicle that reaches a hidden last stretch (a pole over the exit) has left
            _, hid = self._hidden(ln)
            ln.tracker.exit_row = ln.tracker.L - 1 - p.exit_margin_px - hid
        ln.tracker.step_block(win.core_start, n_core, col, st, en, fine, up, edge_runs)
        if p.subpixel_fronts:
            fr, rows = ln.tracker.measured_fronts(win.core_start)
            if fr.size:
                ref = subpixel_fronts(g0, fr - win.start, _on_lane(rows, ln)[0], ln.arclen)
                ok = np.isfinite(ref)
                ln.subpx_keys.append(_front_keys(fr[ok], rows[ok], ln.length))
                ln.subpx_s.append(ref[ok])

    # ------------------------------------------------------------------------------------
    def finish(self) -> list[EngineTrack]:
        """Flush the last window and return every scanline's trajectories.

        Returns
        -------
        list of EngineTrack
            Sorted by scanline (input order) and start frame.
        """
        if not self._finished:
            win = self._buf.finish()
            if win is not None:
                self._process(win)
            self._finished = True
        p = self.params
        out: list[EngineTrack] = []
        for ln in self._lanes:
            raws = ln.tracker.finish()
            for raw in raws:
                if not keep_track(raw, ln.length, self.fps, p):
                    continue
                tj = smooth_track(
                    raw,
                    ln.length,
                    self.fps,
                    ln.ground_m if p.ground_extrapolation else None,
                    last_frame=self.frames - 1,
                )
                s, u, v = _on_lane(tj.rows, ln)
                rear = np.full(tj.rows.shape, np.nan)
                ok = np.isfinite(tj.rear_rows)
                rear[ok] = np.interp(
                    tj.rear_rows[ok], np.arange(ln.length, dtype=np.float64), ln.arclen
                )
                out.append(
                    EngineTrack(
                        scanline_id=ln.sl.id,
                        frames=tj.frames,
                        s_px=s,
                        u=u,
                        v=v,
                        rear_s_px=rear,
                        strength=raw.strength,
                        exited=raw.exited,
                        rows=tj.rows,
                        own_frac=raw.moving_own_frac,
                        det=tj.det,
                    )
                )
        out = merge_duplicates(out, max(4.0, float(p.min_vehicle_px)), 0.8)
        if p.min_headway_s > 0:
            out = merge_inner_edges(out, p.min_headway_s * self.fps, 0.8, p.inner_own_frac)
        if self.camera is not None and p.standing_min_spacing_m > 0:
            out = merge_standing_edges(
                out, self.camera, p.standing_min_spacing_m, max(2, round(self.fps))
            )
        if self.camera is not None and p.moving_min_spacing_m > 0:
            out = merge_moving_edges(
                out, self.camera, p.moving_min_spacing_m, max(2, round(self.fps)),
                headway_frames=p.moving_min_headway_s * self.fps,
            )  # fmt: skip
        if p.dedup_enabled and len(self._lanes) > 1:
            diag = self._diagonal()
            lane_pix = {ln.sl.id: ln.pix for ln in self._lanes}
            out = deduplicate(
                out,
                {ln.sl.id: np.asarray(ln.sl.points, dtype=np.float64) for ln in self._lanes},
                p.dedup_along_frac * diag,
                p.dedup_lateral_frac * diag,
                p.dedup_overlap,
                p.dedup_strength_ratio,
                p.dedup_rigid_frac * diag,
                body=None
                if self.camera is None
                else _body_test(
                    self.camera,
                    lane_pix,
                    BodyBox(p.dedup_body_length_m, p.dedup_body_width_m, p.dedup_body_height_m),
                ),
                loose_along_px=p.dedup_loose_along_frac * diag
                if p.dedup_loose_along_frac > 0
                else None,
                farther=_farther_test(self.camera, lane_pix)
                if self.camera is not None and p.dedup_loose_along_frac > 0
                else None,
                extent=_extent_test({ln.sl.id: ln.ground_m for ln in self._lanes}),
                body_frac=p.dedup_body_frac,
            )
        lanes = {ln.sl.id: ln for ln in self._lanes}
        if p.follow_leader_s > 0:
            out = follow_leaders(out, lanes, self.fps, p.follow_leader_s)
        if p.passage_edge_px > 0:
            out = [
                t
                for t in out
                if passes_through(
                    t, float(lanes[t.scanline_id].arclen[-1]), self.frames, self.fps,
                    p.passage_edge_px,
                )
            ]  # fmt: skip
        out = [_cleaned(t, lanes[t.scanline_id], self.fps) for t in out]
        out = [
            unmeasured_rebuilt(t, lanes[t.scanline_id].rebuilt, lanes[t.scanline_id].length)
            for t in out
        ]
        if p.subpixel_fronts:
            refined = {ln.sl.id: _refined_fronts(ln) for ln in self._lanes}
            out = [_subpixel(t, lanes[t.scanline_id], *refined[t.scanline_id]) for t in out]
        order = {ln.sl.id: i for i, ln in enumerate(self._lanes)}
        out.sort(key=lambda t: (order[t.scanline_id], int(t.frames[0])))
        return out

    def _diagonal(self) -> float:
        if self.frame_size is not None:
            w, h = self.frame_size
        else:
            w = int(self.pixel_uv[:, 0].max()) + 1
            h = int(self.pixel_uv[:, 1].max()) + 1
        return math.hypot(w, h)

    def pictures(self) -> dict[str, tuple[U8, int]]:
        """Time-subsampled STmaps for pictures.

        Returns
        -------
        dict
            scanline id → (grey image, shape (L, W), stride): column ``j`` is frame
            ``j * stride``.
        """
        return {ln.sl.id: (ln.picture.image(), ln.picture.stride) for ln in self._lanes}

    def stats(self) -> dict[str, int]:
        """Diagnostics: crossing blobs removed per scanline."""
        return {ln.sl.id: ln.crossings for ln in self._lanes}

    def direction_scores(self) -> dict[str, float | None]:
        """How much of the strand motion goes from the first point towards the last.

        Returns
        -------
        dict
            scanline id → score in [-1, 1] (1: all strands move forward; negative: the
            scanline is probably drawn against the traffic); None when nothing moved.
        """
        return {
            ln.sl.id: (ln.motion_fwd / ln.motion_abs if ln.motion_abs > 0 else None)
            for ln in self._lanes
        }

    def hidden_ends(self) -> dict[str, tuple[int, int]]:
        """Pixels at the first and at the last point that never show the traffic.

        Returns
        -------
        dict
            scanline id → (pixels hidden from the first point, pixels hidden before the last
            one): consecutive rows still in (nearly) every stretch in which the rest of the
            scanline moved, starting within 5 % of the scanline from its end
            (:func:`pipeline.preprocess.hidden_ends`; at least 3 % of the scanline and 5 px).
            A pole or a sign covers them: the vehicles' entry or exit cannot be seen.
        """
        return {ln.sl.id: self._hidden(ln) for ln in self._lanes}

    @staticmethod
    def _hidden(ln: _Lane) -> tuple[int, int]:
        if ln.still is None:
            return 0, 0
        return hidden_ends(
            ln.still, ln.moving, max(5, round(0.03 * ln.length)), max(5, round(0.05 * ln.length))
        )

    def ground_resolution(self) -> dict[str, tuple[float, float] | None]:
        """Metres of road one scanline pixel covers at its first and at its last point.

        Returns
        -------
        dict
            scanline id → (entry, exit) metres per pixel, the median over the 5 pixels at
            each end; None when not calibrated or the scanline barely meets the ground.
        """
        return {ln.sl.id: end_resolution(ln.ground_m) for ln in self._lanes}


def end_resolution(ground_m: F64 | None, n: int = 5) -> tuple[float, float] | None:
    """Metres per pixel at a scanline's first and last point.

    Parameters
    ----------
    ground_m : ndarray, shape (L,), or None
        Ground distance of each pixel from the first one (:func:`_ground_arclength`).
    n : int
        The median is over the steps of the first and last ``n`` pixels.
    """
    if ground_m is None or ground_m.size < 2:
        return None
    dg = np.diff(ground_m)
    return float(np.median(dg[:n])), float(np.median(dg[-n:]))


def _ground_arclength(camera: Camera, pix: I64) -> F64 | None:
    """Ground distance (metres) of each scanline pixel from the first one.

    Pixels whose ray misses the ground take the position of their neighbours along the line;
    None when fewer than half of the scanline meets the ground (no metric reasoning there).
    """
    from pipeline.georef import metres_per_unit

    g = camera.pixel_to_ground(pix.astype(np.float64))
    ok = np.isfinite(g).all(axis=1)
    if ok.sum() < max(2, 0.5 * pix.shape[0]):
        return None
    idx = np.arange(pix.shape[0])
    for k in range(3):
        g[:, k] = np.interp(idx, idx[ok], g[ok, k])
    d = np.linalg.norm(np.diff(g, axis=0), axis=1) * metres_per_unit(camera.crs)
    return np.concatenate([[0.0], np.cumsum(d)])


def runs_reaching(mask: U8, col: I64, start: I64, zone: float) -> npt.NDArray[np.bool_]:
    """Per run of ``mask``: does its connected strand reach rows ``<= zone``?

    Parameters
    ----------
    mask : ndarray of uint8, shape (L, T)
    col, start : ndarray of int64, shape (R,)
        Runs of ``mask`` (:func:`pipeline.strands.column_runs`).
    zone : float
        Last row of the birth zone.

    Returns
    -------
    ndarray of bool, shape (R,)
    """
    if col.size == 0:
        return np.zeros(0, dtype=bool)
    _, lab, stats = label_components(np.ascontiguousarray(mask))
    top = stats[:, cv2.CC_STAT_TOP]
    return np.asarray(top[lab[start, col]] <= zone, dtype=np.bool_)


def motion_direction(g: U8, mask: U8) -> tuple[float, float]:
    """Oriented energy of strand edges: forward part and total.

    For a strand moving forward, ``I(r, t) = f(r - v t)`` with ``v > 0``, so
    ``dI/dt * dI/dr = -v f'^2 < 0``; backward motion gives a positive product.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    mask : ndarray of uint8, shape (L, T)
        Strand pixels (only they count).

    Returns
    -------
    forward, total : float
        ``sum(-min(gt*gr, 0)) - sum(max(gt*gr, 0))`` over strand pixels and ``sum(|gt*gr|)``.
    """
    import cv2

    g = np.ascontiguousarray(g[::2, ::2])  # a quarter of the pixels is plenty
    mask = mask[::2, ::2]
    if g.shape[1] < 3 or not mask.any():
        return 0.0, 0.0
    gt = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gr = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    prod = (gt * gr)[mask > 0]
    return float(-prod.sum()), float(np.abs(prod).sum())


BodyTest = Callable[[EngineTrack, EngineTrack, I64], "float | None"]


def _body_test(
    camera: Camera, lanes: dict[str, I64], box: BodyBox, min_frames: int = 5, stride: int = 3
) -> BodyTest:
    """The ``body`` test of :func:`deduplicate` for a calibrated camera."""
    from pipeline.georef import metres_per_unit  # pyproj: only when calibrated

    mpu = metres_per_unit(camera.crs)

    def test(weak: EngineTrack, strong: EngineTrack, frames: I64) -> float | None:
        fr = frames[::stride]
        if fr.size < min_frames:
            return None
        iw = fr - int(weak.frames[0])
        js = fr - int(strong.frames[0])
        ray = np.stack([weak.u[iw], weak.v[iw]], axis=1)
        front = np.stack([strong.u[js], strong.v[js]], axis=1)
        dirs = lane_directions(camera, lanes[strong.scanline_id], strong.rows[js])
        hits = rays_through_body(camera, ray, front, dirs, box, mpu)
        known = np.isfinite(dirs).all(axis=1)
        if int(known.sum()) < min_frames:
            return None
        return float(hits[known].mean())

    return test


#: a pair locked only loosely (beyond ``along_px``) is judged when one of them moves in at
#: least this share of their common frames
LOOSE_MOVING_FRAC = 0.5

#: ...and its weaker strand is at most this share of the other's length (a sliver of a body)
LOOSE_EXTENT_FRAC = 0.6


def _extent_test(ground: dict[str, F64 | None]) -> Callable[[EngineTrack], float | None]:
    """Median ground length (front to measured rear) of a track's strand, or None."""

    def extent(t: EngineTrack) -> float | None:
        g = ground.get(t.scanline_id)
        ok = np.isfinite(t.rear_s_px)
        if g is None or int(ok.sum()) < 5:
            return None
        rows = np.arange(g.size, dtype=np.float64)
        length = np.interp(t.s_px[ok], rows, g) - np.interp(t.rear_s_px[ok], rows, g)
        return float(np.median(length))

    return extent


#: which of two locked tracks is seen farther from the camera (0: the first, 1: the second,
#: None: neither clearly)
FartherTest = Callable[[EngineTrack, EngineTrack, I64], "int | None"]


def _farther_test(
    camera: Camera, lanes: dict[str, I64], margin_m: float = 0.5, stride: int = 3
) -> FartherTest:
    """The ``farther`` test of :func:`deduplicate` for a calibrated camera.

    A vehicle's image is its footprint plus its body projected *away* from the camera: it can
    invade the scanline of a lane beyond it, never one between it and the camera. For each
    frame, each front is located on the ground under its pixel and the other scanline's ground
    point nearest to it is found; the scanline whose points lie farther from the point below the
    camera (by at least ``margin_m``, median over the frames) is the one beyond, and its track
    the candidate invader.
    """
    from pipeline.georef import metres_per_unit  # pyproj: only when calibrated

    mpu = metres_per_unit(camera.crs)
    origin, _ = camera.pixel_to_ray(np.zeros((1, 2)))
    nadir = np.asarray(origin, dtype=np.float64)[:2]
    ground: dict[str, F64] = {}

    def lane_ground(sid: str) -> F64:
        if sid not in ground:
            g = np.asarray(camera.pixel_to_ground(lanes[sid].astype(np.float64)))[:, :2]
            ground[sid] = g[np.isfinite(g).all(axis=1)]
        return ground[sid]

    def front_ground(t: EngineTrack, fr: I64) -> F64:
        i = fr - int(t.frames[0])
        g = camera.pixel_to_ground(np.stack([t.u[i], t.v[i]], axis=1))
        return np.asarray(g, dtype=np.float64)[:, :2]

    def beyond(p: F64, other: F64) -> F64:
        """How much farther from the nadir the other lane lies than ``p``, beside ``p``."""
        if other.shape[0] == 0:
            return np.full(p.shape[0], np.nan)
        k = np.argmin(((p[:, None, :] - other[None, :, :]) ** 2).sum(axis=2), axis=1)
        q = other[k]
        return np.asarray(
            (np.hypot(*(q - nadir).T) - np.hypot(*(p - nadir).T)) * mpu, dtype=np.float64
        )

    def test(a: EngineTrack, b: EngineTrack, frames: I64) -> int | None:
        fr = frames[::stride]
        if fr.size < 3:
            return None
        # > 0: b's lane lies beyond a's
        d = np.concatenate([
            beyond(front_ground(a, fr), lane_ground(b.scanline_id)),
            -beyond(front_ground(b, fr), lane_ground(a.scanline_id)),
        ])  # fmt: skip
        d = d[np.isfinite(d)]
        if d.size < 3:
            return None
        m = float(np.median(d))
        return None if abs(m) < margin_m else (1 if m > 0 else 0)

    return test


def _overlapping_pairs(
    tracks: Sequence[EngineTrack], drop: npt.NDArray[np.bool_]
) -> Iterator[tuple[int, int, int, int]]:
    """Pairs ``(i, j, a, b)`` of tracks on the same scanline whose frames overlap in [a, b].

    Tracks are visited in order of their first frame; pairs with a track already marked in
    ``drop`` (which the caller updates while iterating) are skipped.
    """
    by: dict[str, list[int]] = {}
    for k, t in enumerate(tracks):
        by.setdefault(t.scanline_id, []).append(k)
    for idx in by.values():
        idx.sort(key=lambda k: int(tracks[k].frames[0]))
        for ii, i in enumerate(idx):
            ti = tracks[i]
            for j in idx[ii + 1 :]:
                tj = tracks[j]
                if tj.frames[0] > ti.frames[-1]:
                    break
                if drop[i] or drop[j]:
                    continue
                a = max(int(ti.frames[0]), int(tj.frames[0]))
                b = min(int(ti.frames[-1]), int(tj.frames[-1]))
                yield i, j, a, b


def merge_duplicates(
    tracks: list[EngineTrack], max_rows: float, overlap: float
) -> list[EngineTrack]:
    """Drop the weaker of two tracks of the same scanline that follow the same strand.

    Parameters
    ----------
    tracks : list of EngineTrack
    max_rows : float
        Fronts closer than this (STmap rows) are the same vehicle...
    overlap : float
        ...when they are that close over this fraction of the shorter track.

    Returns
    -------
    list of EngineTrack
    """
    drop = np.zeros(len(tracks), dtype=bool)
    for i, j, a, b in _overlapping_pairs(tracks, drop):
        ti, tj = tracks[i], tracks[j]
        shorter = min(len(ti.frames), len(tj.frames))
        if b - a + 1 < overlap * shorter:
            continue
        ri = ti.rows[a - int(ti.frames[0]) : b - int(ti.frames[0]) + 1]
        rj = tj.rows[a - int(tj.frames[0]) : b - int(tj.frames[0]) + 1]
        if float(np.mean(np.abs(ri - rj) <= max_rows)) * (b - a + 1) >= overlap * shorter:
            drop[i if ti.strength < tj.strength else j] = True
    return [t for k, t in enumerate(tracks) if not drop[k]]


def _headway(lead: EngineTrack, fol: EngineTrack, a: int, b: int) -> F64:
    """Frames after the leader's front the follower's front reaches the same rows.

    Only frames ``a..b`` where the follower moves and the leader has already been at its row
    are used; returns shape (n,).
    """
    fr = fol.rows[a - int(fol.frames[0]) : b - int(fol.frames[0]) + 1]
    tf = np.arange(a, b + 1, dtype=np.float64)
    mv = np.gradient(fr) > 0.3 if fr.size > 1 else np.zeros(fr.size, dtype=bool)
    lr = np.maximum.accumulate(lead.rows)
    lr = lr + 1e-6 * np.arange(lr.size)  # strictly increasing for the inverse
    ok = mv & (fr >= lr[0]) & (fr <= lr[-1])
    if not ok.any():
        return np.zeros(0)
    t_lead = np.interp(fr[ok], lr, lead.frames.astype(np.float64))
    return np.asarray(tf[ok] - t_lead, dtype=np.float64)


def merge_inner_edges(
    tracks: list[EngineTrack], max_headway_frames: float, overlap: float, own_frac: float = 1.0
) -> list[EngineTrack]:
    """Drop tracks that follow another track of the same scanline too closely to be a car.

    A vehicle that is long on the STmap (a tall vehicle in perspective, a bus) has inner edges
    — windscreen, roof, trailer joints — that may be tracked as fronts of their own. Such a
    second front reaches every row a fraction of a second after the real front, while a real
    follower keeps a time headway of a second or more (no driver follows at less than
    ``max_headway_frames``). A track whose median headway behind its leader, over the frames
    where it moves, is below ``max_headway_frames`` and that was seen on a strand of its own
    (outside the leader's run) in less than ``own_frac`` of its moving frames, is an inner edge
    of the leader and dropped.

    Parameters
    ----------
    tracks : list of EngineTrack
    max_headway_frames : float
    overlap : float
        The two tracks must share this fraction of the shorter one's frames.
    own_frac : float

    Returns
    -------
    list of EngineTrack
    """
    drop = np.zeros(len(tracks), dtype=bool)
    for i, j, a, b in _overlapping_pairs(tracks, drop):
        ti, tj = tracks[i], tracks[j]
        shorter = min(len(ti.frames), len(tj.frames))
        if b - a + 1 < max(10, overlap * shorter):
            continue
        ri = ti.rows[a - int(ti.frames[0]) : b - int(ti.frames[0]) + 1]
        rj = tj.rows[a - int(tj.frames[0]) : b - int(tj.frames[0]) + 1]
        lead, fol, kf = (ti, tj, j) if ri.mean() >= rj.mean() else (tj, ti, i)
        if fol.own_frac >= own_frac:
            continue
        h = _headway(lead, fol, a, b)
        if h.size >= 10 and float(np.median(h)) < max_headway_frames:
            drop[kf] = True
    return [t for k, t in enumerate(tracks) if not drop[k]]


def merge_moving_edges(
    tracks: list[EngineTrack], camera: Camera, min_spacing_m: float, min_frames: int,
    stride: int = 3, headway_frames: float = 0.0,
) -> list[EngineTrack]:  # fmt: skip
    """Two fronts of one lane that drive together closer than any car is long are one vehicle.

    The moving counterpart of :func:`merge_standing_edges`, with the same parameters: over the
    frames where both fronts move (at least ``min_frames``), their pixels are located on the
    ground; when the median distance is below ``min_spacing_m`` (front to front, less than the
    shortest car) plus the distance driven in ``headway_frames`` (no driver follows closer
    than a short car and that time gap at speed) less what two pixels of front position cover
    there (never below ``min_spacing_m``), the two tracks follow one vehicle (an inner
    edge of it, its shadow, a second track on its strand). The track with more of the
    vehicle's events, then more strand evidence, is kept and takes the other's entry or exit
    when only the other has it (:func:`_absorb`).
    """

    def driving(si: F64, sj: F64) -> npt.NDArray[np.bool_]:
        return (np.gradient(si) >= MOVING_PX) & (np.gradient(sj) >= MOVING_PX)

    return _merge_close_fronts(
        tracks, camera, min_spacing_m, min_frames, stride, driving, headway_frames=headway_frames
    )


def merge_standing_edges(
    tracks: list[EngineTrack],
    camera: Camera,
    min_spacing_m: float,
    min_frames: int,
    stride: int = 5,
) -> list[EngineTrack]:
    """Calibrated: two waiting fronts of one lane closer than a car are one vehicle.

    Vehicles queued in one lane stand at least a short car's length plus a jam gap apart
    (``min_spacing_m`` between their fronts, located on the ground). Closer fronts waiting
    together for at least ``min_frames`` are edges of one vehicle's image (windscreen, roof,
    the body of a tall vehicle in perspective, its shadow) or a fragment of its track. Two
    tracks that both drove out, one after the other, are two vehicles and kept. Otherwise
    the track with more of the vehicle's events (entering at the first row, leaving at the
    last), then more strand evidence, is kept, and takes the other's entry or exit when only
    the other has it (:func:`_absorb`).

    Parameters
    ----------
    tracks : list of EngineTrack
    camera : Camera
    min_spacing_m : float
    min_frames : int
        Frames both must wait together (also: the least gap between two exits).
    stride : int
        Waiting frames sampled for the ground distance.

    Returns
    -------
    list of EngineTrack
    """

    def waiting(si: F64, sj: F64) -> npt.NDArray[np.bool_]:
        return (np.abs(np.gradient(si)) < STILL_PX) & (np.abs(np.gradient(sj)) < STILL_PX)

    def apart(ti: EngineTrack, tj: EngineTrack) -> bool:
        # both drove out, one after the other: two vehicles
        return ti.exited and tj.exited and abs(int(ti.frames[-1]) - int(tj.frames[-1])) > min_frames

    return _merge_close_fronts(
        tracks, camera, min_spacing_m, min_frames, stride, waiting, apart
    )


def _merge_close_fronts(
    tracks: list[EngineTrack],
    camera: Camera,
    min_spacing_m: float,
    min_frames: int,
    stride: int,
    together: Callable[[F64, F64], npt.NDArray[np.bool_]],
    apart: Callable[[EngineTrack, EngineTrack], bool] | None = None,
    headway_frames: float = 0.0,
) -> list[EngineTrack]:
    """Merge pairs of one lane whose fronts are closer than ``min_spacing_m`` (plus the
    ground the pair drives in ``headway_frames``) on the ground over at least ``min_frames``
    common frames selected by ``together`` (shared by :func:`merge_standing_edges` and
    :func:`merge_moving_edges`)."""
    from pipeline.georef import metres_per_unit  # pyproj: only when calibrated

    mpu = metres_per_unit(camera.crs)
    drop = np.zeros(len(tracks), dtype=bool)
    ground: dict[int, F64] = {}  # track index -> ground point of each front (located once)

    def located(k: int) -> F64:
        if k not in ground:
            t = tracks[k]
            ground[k] = camera.pixel_to_ground(np.stack([t.u, t.v], axis=1))
        return ground[k]

    for i, j, a, b in _overlapping_pairs(tracks, drop):
        ti, tj = tracks[i], tracks[j]
        if b - a + 1 < min_frames:
            continue
        if apart is not None and apart(ti, tj):
            continue
        si = slice(a - int(ti.frames[0]), b - int(ti.frames[0]) + 1)
        sj = slice(a - int(tj.frames[0]), b - int(tj.frames[0]) + 1)
        sel = together(ti.s_px[si], tj.s_px[sj])
        if int(sel.sum()) < min_frames:
            continue
        k = np.flatnonzero(sel)[::stride]
        gi = located(i)[si]
        gj = located(j)[sj]
        d = np.linalg.norm(gi[k] - gj[k], axis=1) * mpu
        limit = np.full(d.shape, min_spacing_m)
        if headway_frames > 0 and gi.shape[0] > 1:
            # metres per frame of the pair, at each sampled frame
            gsi = np.linalg.norm(np.gradient(gi, axis=0), axis=1) * mpu
            gsj = np.linalg.norm(np.gradient(gj, axis=0), axis=1) * mpu
            # ... less what two pixels of front position cover there (far from the camera a
            # pixel is most of a metre: the distance is not known better than that)
            pi = np.hypot(np.gradient(ti.u[si]), np.gradient(ti.v[si]))
            pj = np.hypot(np.gradient(tj.u[sj]), np.gradient(tj.v[sj]))
            with np.errstate(invalid="ignore", divide="ignore"):
                mpp = np.fmax(np.where(pi > 0.3, gsi / pi, np.nan), np.where(pj > 0.3, gsj / pj, np.nan))
            extra = headway_frames * 0.5 * (gsi + gsj) - 2.0 * mpp
            limit = limit + np.clip(np.nan_to_num(extra[k], nan=0.0), 0.0, None)
        ok = np.isfinite(d) & np.isfinite(limit)
        if ok.sum() < 2 or float(np.median(d[ok] - limit[ok])) >= 0.0:
            continue
        keep, gone = (i, j) if _events_evidence(ti) >= _events_evidence(tj) else (j, i)
        drop[gone] = True
        tracks[keep] = _absorb(tracks[keep], tracks[gone])
        ground.pop(keep, None)
    return [t for k, t in enumerate(tracks) if not drop[k]]


FOLLOW_MOVING_M = 0.02  # m/frame (0.6 m/s at 30 fps): a follower sample used in the fit moves
FOLLOW_MOVING_PX = 0.1  # px/frame, the same without calibration


def follow_leaders(
    tracks: list[EngineTrack], lanes: dict[str, _Lane], fps: float, fit_s: float
) -> list[EngineTrack]:
    """Entries of tracks first measured inside their scanline, from the vehicle they follow.

    A track that starts beyond the entry rows (no entry: neither measured there nor
    extrapolated through it) and has a track of its lane ahead of it when it is first measured
    is fitted against that leader with Newell's car-following shift (:mod:`pipeline.following`)
    on its measured moving samples of the first ``fit_s`` seconds. The fit must be tight, its
    entry before the first measurement, and the leader measured where the entry is read off
    it. The head before the first measurement is then the leader's trajectory shifted back
    (not measured, so ``det`` stays False there). Tracks with an entry are left as they are: a
    shifted head replacing a straight back-extrapolation was worse on the generated scenes.
    Tracks are visited in the order of their first measurement, so a leader's own head is
    already reconstructed when its follower uses it.
    """
    out = list(tracks)
    by_lane: dict[str, list[int]] = {}
    for i, t in enumerate(out):
        if t.det.size == t.frames.size and t.det.any():
            by_lane.setdefault(t.scanline_id, []).append(i)
    for sid, idxs in by_lane.items():
        ln = lanes[sid]
        # positions along the road: metres on the ground when calibrated, else rows
        to_x, to_rows, metric = road_position(ln.ground_m, ln.length)
        moving = FOLLOW_MOVING_M if metric else FOLLOW_MOVING_PX
        d_step = 0.25 if metric else 0.5
        idxs.sort(key=lambda i: int(out[i].frames[int(np.argmax(out[i].det))]))
        xs = {i: to_x(out[i].rows) for i in idxs}
        span = {i: (int(out[i].frames[0]), int(out[i].frames[-1])) for i in idxs}
        for j in idxs:
            b = out[j]
            if b.rows[0] <= ENTRY_ROWS:
                continue  # measured or extrapolated through the first point already
            k0 = int(np.argmax(b.det))
            f0 = int(b.frames[k0])
            xb = xs[j]
            x0 = float(xb[k0])
            lead: tuple[float, int] | None = None
            for i in idxs:
                a0, a1 = span[i]
                if i == j or a0 >= f0 or a1 < f0:
                    continue
                xa = float(xs[i][f0 - a0])
                if xa > x0 + d_step and (lead is None or xa < lead[0]):
                    lead = (xa, i)
            if lead is None:
                continue
            a = out[lead[1]]
            xa_all = xs[lead[1]]
            win = (b.frames >= f0) & (b.frames < f0 + round(fit_s * fps))
            speed = np.gradient(xb) if xb.size > 1 else np.zeros_like(xb)
            sel = b.det & win & (speed > moving)
            fit = fit_newell(
                a.frames, xa_all, b.frames[sel], xb[sel], fps,
                d_max=lead[0] - x0, d_step=d_step,
            )  # fmt: skip
            if fit is None or fit.entry >= f0:
                continue
            # the leader must have been seen where the follower's entry is read off it
            ia = round(fit.entry - fit.tau) - int(a.frames[0])
            near = a.det[max(0, ia - round(0.25 * fps)) : ia + round(0.25 * fps) + 1]
            if not near.any():
                continue
            hf, hx = newell_head(a.frames, xa_all, fit, f0, x0)
            if hf.size == 0:
                continue
            head_rows = np.minimum(to_rows(hx), b.rows[k0])
            rows = np.concatenate([head_rows, b.rows[k0:]])
            s, u, v = _on_lane(rows, ln)
            xs[j] = np.concatenate([hx, xb[k0:]])
            span[j] = (int(hf[0]), span[j][1])
            out[j] = replace(
                b,
                frames=np.concatenate([hf, b.frames[k0:]]),
                rows=rows,
                s_px=s,
                u=u,
                v=v,
                rear_s_px=np.concatenate([np.full(hf.size, np.nan), b.rear_s_px[k0:]]),
                det=np.concatenate([np.zeros(hf.size, dtype=bool), b.det[k0:]]),
            )
    return out


def passes_through(
    t: EngineTrack, length_px: float, n_frames: int, fps: float, edge_px: float
) -> bool:
    """Did the track come in at the first point or leave at the last, or is it cut by the clip?

    On a scanline along a lane, a vehicle enters at the first point and leaves at the last.
    A track that does neither and lies wholly inside the clip (more than a second from its
    first and last frames) followed no vehicle of its own.

    Parameters
    ----------
    t : EngineTrack
    length_px : float
        Arclength of the scanline (``s_px`` of its last point).
    n_frames : int
        Frames in the clip.
    fps : float
    edge_px : float
        How close to an end point the track must get.
    """
    if t.s_px.size == 0:
        return False
    if t.s_px[0] <= edge_px or t.exited or t.s_px[-1] >= length_px - edge_px:
        return True
    margin = round(fps)
    return int(t.frames[0]) <= margin or int(t.frames[-1]) >= n_frames - 1 - margin


def _cleaned(t: EngineTrack, ln: _Lane, fps: float) -> EngineTrack:
    """The track's output positions and measurement flags from
    :func:`pipeline.trajectory.clean_track`."""
    rows, det = clean_track(t.frames, t.rows, t.det, fps)
    if (rows is t.rows or np.array_equal(rows, t.rows)) and np.array_equal(det, t.det):
        return t
    s, u, v = _on_lane(rows, ln)
    return replace(
        t, rows=rows, s_px=s, u=u, v=v, rear_s_px=np.minimum(t.rear_s_px, s), det=det
    )


def _front_keys(frames: I64, rows: F64, length: int) -> I64:
    """One integer per (frame, nearest row) of a lane of ``length`` rows: the key under which
    a refined front is stored and looked up (:attr:`_Lane.subpx_keys`)."""
    return np.asarray(frames * (length + 1) + np.rint(rows).astype(np.int64), dtype=np.int64)


def _refined_fronts(ln: _Lane) -> tuple[I64, F64]:
    """The lane's refined fronts, sorted by key (see :attr:`_Lane.subpx_keys`)."""
    if not ln.subpx_keys:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    keys = np.concatenate(ln.subpx_keys)
    vals = np.concatenate(ln.subpx_s)
    order = np.argsort(keys, kind="stable")
    return keys[order], vals[order]


def _subpixel(t: EngineTrack, ln: _Lane, keys: I64, vals: F64) -> EngineTrack:
    """The track with its measured fronts at their sub-pixel edges.

    A measured front takes the refined position of the same frame and row, when the engine
    refined one there (:func:`pipeline.strands.subpixel_fronts`, while the window's STmap was
    at hand); the fronts stay non-decreasing.
    """
    if keys.size == 0 or t.det.size != t.frames.size or not t.det.any():
        return t
    finite = np.isfinite(t.rows)
    k = _front_keys(t.frames, np.where(finite, t.rows, -1.0), ln.length)
    pos = np.minimum(np.searchsorted(keys, k), keys.size - 1)
    hit = t.det & finite & (keys[pos] == k)
    if not hit.any():
        return t
    s = t.s_px.copy()
    s[hit] = vals[pos[hit]]
    s = np.maximum.accumulate(s)
    rows = np.interp(s, ln.arclen, np.arange(ln.length, dtype=np.float64))
    s, u, v = _on_lane(rows, ln)
    return replace(t, rows=rows, s_px=s, u=u, v=v, rear_s_px=np.minimum(t.rear_s_px, s))


def unmeasured_rebuilt(
    t: EngineTrack, rebuilt: list[tuple[int, int, npt.NDArray[np.bool_]]], length: int
) -> EngineTrack:
    """The track with its fronts in rebuilt rows not measured.

    ``rebuilt`` holds, per analysis window, its first and end frame and which of the
    scanline's ``length`` rows were rebuilt from their neighbours there.

    Such a row shows its neighbours (an occluder's rows filled, static noise replaced), so a
    front there says only that the vehicle is somewhere across them: a strand crosses a
    filled block at once, and its front holds at the block's end while the vehicle drives
    through. Only ``det`` changes (the speeds' weights); the positions stay.
    """
    if not rebuilt or t.det.size != t.frames.size:
        return t
    hit = np.zeros(t.frames.size, dtype=bool)
    rows = np.clip(np.rint(t.rows), 0, length - 1).astype(np.int64)
    for f0, f1, mask in rebuilt:
        sel = (t.frames >= f0) & (t.frames < f1)
        hit[sel] = mask[rows[sel]]
    if not (hit & t.det).any():
        return t
    return replace(t, det=t.det & ~hit)


def _on_lane(rows: F64, ln: _Lane) -> tuple[F64, F64, F64]:
    """Arclength ``s_px`` and pixel ``(u, v)`` of fractional STmap rows of a lane."""
    idx = np.arange(ln.length, dtype=np.float64)
    return (
        np.interp(rows, idx, ln.arclen),
        np.interp(rows, idx, ln.pix[:, 0].astype(np.float64)),
        np.interp(rows, idx, ln.pix[:, 1].astype(np.float64)),
    )


def _events_evidence(t: EngineTrack, entry_rows: float = ENTRY_ROWS) -> tuple[int, float]:
    """Events a track has (entered at the first row, left at the last), then its evidence."""
    return int(t.rows[0] <= entry_rows) + int(t.exited), t.strength


def _absorb(keep: EngineTrack, other: EngineTrack, entry_rows: float = ENTRY_ROWS) -> EngineTrack:
    """``keep`` with the entry (exit) of ``other`` when only ``other`` has it (one vehicle)."""
    f0, f1 = int(keep.frames[0]), int(keep.frames[-1])
    head = (
        other.frames[0] < f0 and other.rows[0] <= entry_rows and keep.rows[0] > entry_rows
    )
    tail = other.exited and not keep.exited and other.frames[-1] > f1
    if not (head or tail):
        return keep
    parts: list[tuple[EngineTrack, npt.NDArray[np.bool_]]] = []
    if head:
        parts.append((other, other.frames < f0))
    parts.append((keep, np.ones(keep.frames.size, dtype=bool)))
    if tail:
        parts.append((other, other.frames > f1))

    def cat(attr: str) -> F64:
        return np.concatenate([getattr(t, attr)[m] for t, m in parts])

    frames = np.concatenate([t.frames[m] for t, m in parts])
    rows = np.maximum.accumulate(cat("rows"))
    s = np.maximum.accumulate(cat("s_px"))
    return EngineTrack(
        scanline_id=keep.scanline_id,
        frames=frames,
        s_px=s,
        u=cat("u"),
        v=cat("v"),
        rear_s_px=cat("rear_s_px"),
        strength=keep.strength + other.strength,
        exited=keep.exited or tail,
        rows=rows,
        own_frac=keep.own_frac,
        det=np.concatenate([t.det[m] for t, m in parts])
        if all(t.det.size == t.frames.size for t, _ in parts)
        else np.zeros(0, dtype=bool),
    )


def _polyline_distance(pts: F64, poly: F64) -> F64:
    """Distance of points, shape (n, 2), to a polyline, shape (m, 2); returns shape (n,)."""
    a = poly[:-1][None, :, :]
    b = poly[1:][None, :, :]
    p = pts[:, None, :]
    ab = b - a
    den = np.maximum((ab * ab).sum(axis=2), 1e-12)
    t = np.clip(((p - a) * ab).sum(axis=2) / den, 0.0, 1.0)
    q = a + t[:, :, None] * ab
    return np.asarray(np.sqrt(((p - q) ** 2).sum(axis=2)).min(axis=1), dtype=np.float64)


def deduplicate(
    tracks: list[EngineTrack],
    polylines: dict[str, F64],
    along_px: float,
    lateral_px: float,
    overlap: float,
    ratio: float,
    rigid_px: float = math.inf,
    body: BodyTest | None = None,
    body_frac: float = 0.7,
    loose_along_px: float | None = None,
    farther: FartherTest | None = None,
    extent: Callable[[EngineTrack], float | None] | None = None,
) -> list[EngineTrack]:
    """Drop tracks that are another scanline's vehicle invading this scanline.

    A vehicle that covers part of the neighbouring lane draws a strand on that lane's STmap
    too, locked to its own: at every moving frame both fronts sit side by side — the image
    offset between them is the lateral gap between the scanlines (at most ``lateral_px``)
    and the offset *along* the lane is at most ``along_px``. Two tracks on different
    scanlines locked like this for at least ``overlap`` of their common moving frames (and
    sharing at least ``overlap`` of the shorter track) are one vehicle; the one with less
    strand evidence is dropped when its strength is at most ``ratio`` times the other's.
    Frames where both stand still are ignored: queues in parallel lanes wait side by side.
    The two fronts of an invader belong to one rigid body, so their image offset barely
    changes while it moves (standard deviation at most ``rigid_px``); two vehicles driving
    side by side in parallel lanes — a platoon leaving a green light — drift relative to
    each other and are both kept. With a calibrated camera the ``body`` test decides
    instead: the invader's front pixel looks through the other vehicle's body.

    With a calibrated camera and ``loose_along_px``, a second pass takes the pairs locked only
    within ``loose_along_px`` along the lane: a tall vehicle near the camera invades the next
    lane further along than ``along_px``. Such a pair must pass the body test *and* the rigid
    offset, one of the two must move in at least half of their common frames (standing side
    by side in a queue tells nothing), the track it would be kept for must not itself be
    seen beyond a vehicle it is locked to in the first pass (``farther``: an invader of a
    third lane, whose body box would be placed at its false front), and the dropped strand
    must be a sliver of the other (``extent``: the part of a body that reaches over the next
    scanline is shorter than the vehicle's strand on its own; a car driving beside it draws
    one as long).

    Parameters
    ----------
    tracks : list of EngineTrack
    polylines : dict
        Scanline id → turning points, shape (N, 2).
    along_px, lateral_px : float
    overlap : float
    ratio : float
    rigid_px : float
        Largest standard deviation (pixels) of the image offset between locked fronts.
    body : callable (weak, strong, frames) -> float or None, optional
        With a calibrated camera: the fraction of ``frames`` in which the weak track's front
        pixel looks through the strong track's vehicle body
        (:func:`pipeline.invaders.rays_through_body`); it replaces the rigid-offset test
        wherever it returns a value.
    body_frac : float
        The weak track is an invader when ``body`` returns at least this.
    loose_along_px : float, optional
        Along-lane offset of the second pass (needs ``body``).
    farther : callable (a, b, frames) -> 0, 1 or None, optional
        Which of two tracks is seen beyond the other from the camera (:func:`_farther_test`).
    extent : callable (track) -> float or None, optional
        Length of a track's strand (front to rear, median; metres on the ground when
        calibrated); the second pass needs it.

    Returns
    -------
    list of EngineTrack
    """
    n = len(tracks)
    if n < 2:
        return tracks
    f0 = np.array([int(t.frames[0]) for t in tracks])
    f1 = np.array([int(t.frames[-1]) for t in tracks])
    order = np.argsort(f0, kind="stable")
    drop = np.zeros(n, dtype=bool)
    #: seen beyond a track it is strictly locked to (an invader or not)
    beyond = np.zeros(n, dtype=bool)
    second = body is not None and loose_along_px is not None
    #: pairs locked only within loose_along_px, judged once every strict pair is: an invader
    #: the strict pairs drop cannot then take a real vehicle of the lane beyond it with it
    loose_pairs: list[tuple[int, int, I64, F64]] = []

    def judge(i: int, j: int, fr: I64, off: F64, loose: bool) -> None:
        weak, strong = (i, j) if tracks[i].strength < tracks[j].strength else (j, i)
        if tracks[weak].strength > ratio * tracks[strong].strength:
            return
        if loose:
            if beyond[strong]:
                return  # its "vehicle" is itself seen beyond a vehicle of a third lane
            ew = extent(tracks[weak]) if extent is not None else None
            es = extent(tracks[strong]) if extent is not None else None
            if ew is None or es is None or ew > LOOSE_EXTENT_FRAC * es:
                return  # not a sliver of the other: a vehicle of its own beside it
        rigid = float(np.hypot(*off.std(axis=0))) <= rigid_px
        frac = body(tracks[weak], tracks[strong], fr) if body is not None else None
        if frac is not None:
            # calibrated: the weak front must look through the strong vehicle's body (and,
            # locked only loosely, keep a rigid offset from its front too)
            if frac >= body_frac and (rigid or not loose):
                drop[weak] = True
        elif rigid and not loose:  # else not one rigid body: two vehicles side by side
            drop[weak] = True

    for ii, i in enumerate(order):
        for j in order[ii + 1 :]:
            if f0[j] > f1[i]:
                break
            ti, tj = tracks[i], tracks[j]
            if ti.scanline_id == tj.scanline_id or drop[i] or drop[j]:
                continue
            a = max(f0[i], f0[j])
            b = min(f1[i], f1[j])
            common = b - a + 1
            shorter = min(f1[i] - f0[i] + 1, f1[j] - f0[j] + 1)
            if common < 10 or common < overlap * shorter:
                continue
            si = slice(a - f0[i], b - f0[i] + 1)
            sj = slice(a - f0[j], b - f0[j] + 1)
            mi = np.abs(np.gradient(ti.s_px[si])) > 0.3
            mj = np.abs(np.gradient(tj.s_px[sj])) > 0.3
            moving = mi | mj
            if moving.sum() < 10:
                continue
            pi = np.stack([ti.u[si], ti.v[si]], axis=1)[moving]
            pj = np.stack([tj.u[sj], tj.v[sj]], axis=1)[moving]
            d = np.hypot(*(pi - pj).T)
            lat = _polyline_distance(pi, polylines[tj.scanline_id])
            along = np.sqrt(np.maximum(d * d - lat * lat, 0.0))
            fr = np.arange(a, b + 1, dtype=np.int64)[moving]
            if float(np.mean((lat <= lateral_px) & (along <= along_px))) < overlap:
                if (
                    second
                    and float(np.mean((lat <= lateral_px) & (along <= loose_along_px))) >= overlap
                    and moving.sum() >= LOOSE_MOVING_FRAC * common
                ):
                    loose_pairs.append((i, j, fr, pi - pj))
                continue
            if second and farther is not None:
                k = farther(ti, tj, fr)
                if k is not None:
                    beyond[(i, j)[k]] = True
            judge(i, j, fr, pi - pj, loose=False)
    for i, j, fr, off in loose_pairs:
        if not (drop[i] or drop[j]):
            judge(i, j, fr, off, loose=True)
    return [t for k, t in enumerate(tracks) if not drop[k]]
