"""File-level orchestration: one video + scanlines (+ calibration) → trajectories.

:func:`process_video` is the single entry point used by both the ``simt process`` CLI and the
Celery task. It decodes the video once (luma only, :mod:`jobs.video_io`), feeds the scanline
engine window by window, optionally georeferences each track and hands the STmap pictures to a
sink.
"""

from __future__ import annotations

import logging
import os
import time
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from jobs.video_io import VideoReader
from pipeline.config import EngineParams
from pipeline.engine import EngineTrack, ScanlineEngine
from pipeline.errors import CalibrationError, ScanlineError, SimtError
from pipeline.scanline import Scanline
from pipeline.strands import FRONT_LEAD_PX

if TYPE_CHECKING:
    from pipeline.calibration.model import Calibration

PICTURE_BUDGET = 32 << 20  # bytes of BGR STmap pictures rendered at the same time
#: metres of road per pixel at a scanline's first point above which entries are imprecise (on
#: the generated tuning scenes 37 % of entries match at 0.4 m/px or more, 76 % below 0.05)
COARSE_ENTRY_M_PER_PX = 0.3
#: direction score at or below which a scanline is said to be drawn against the traffic (on
#: the 12 generated accuracy scenes, correctly drawn scanlines score -0.29 at the lowest and
#: reversed ones -0.77 to -0.91, except through lanes swept by crossing traffic, near 0 both ways)
AGAINST_TRAFFIC_SCORE = -0.5

log = logging.getLogger(__name__)

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

ProgressFn = Callable[[float, str], None]
StmapSink = Callable[[str, np.ndarray], None]


@dataclass
class TrackResult:
    """One vehicle along one scanline (see docs/contracts.md).

    Attributes
    ----------
    track_id : str
        Random ``uuid4().hex``.
    scanline_id : str
    frame : ndarray of int64, shape (N,)
    time_s : ndarray of float64, shape (N,)
    s_px, u, v : ndarray of float64, shape (N,)
    rear_s_px : ndarray of float64, shape (N,), optional
    measured : ndarray of bool, shape (N,), optional
        The front was measured on the STmap in that frame; False where it was extrapolated
        (a head before the first measurement) or bridged (an occlusion, a merged stretch).
    world : dict of str to ndarray, optional
        ``x, y, z, lon, lat, speed_mps, accel_mps2`` when calibrated.
    """

    track_id: str
    scanline_id: str
    frame: I64
    time_s: F64
    s_px: F64
    u: F64
    v: F64
    rear_s_px: F64 | None = None
    world: dict[str, F64] | None = None
    measured: npt.NDArray[np.bool_] | None = None


@dataclass
class ProcessResult:
    """Result of :func:`process_video`."""

    fps: float
    frames: int
    width: int
    height: int
    processing_s: float
    tracks: list[TrackResult]
    #: scanline id → share of strand motion from the first point towards the last (-1..1)
    direction: dict[str, float | None] = field(default_factory=dict)
    #: scanline id → metres of road per pixel at its first and last point (calibrated only)
    resolution: dict[str, tuple[float, float] | None] = field(default_factory=dict)
    #: what the user should know about the scanlines (also logged): drawn against the traffic,
    #: first point too coarse; ``{"scanline_id", "code", "message"}`` each
    warnings: list[dict[str, str]] = field(default_factory=list)
    #: why reading ended before the video did: ``max_frames``, ``stopped``, or ``stream_error``
    #: (a stream broke off; the frames before are used); None: at its end
    stopped: str | None = None


def _count(tracks: list[TrackResult], scanlines: list[Scanline]) -> dict[str, int]:
    c = {s.id: 0 for s in scanlines}
    for t in tracks:
        c[t.scanline_id] = c.get(t.scanline_id, 0) + 1
    return c


def vehicle_counts(result: ProcessResult, scanlines: list[Scanline]) -> dict[str, int]:
    """Vehicles per scanline id (every scanline listed, 0 when none)."""
    return _count(result.tracks, scanlines)


def process_video(
    path: Path | VideoReader,
    scanlines: list[Scanline],
    *,
    calibration: dict[str, Any] | None = None,
    params: EngineParams | None = None,
    progress: ProgressFn | None = None,
    stmap_sink: StmapSink | None = None,
    decode_ahead: int = 0,
    max_frames: int | None = None,
    stop: Callable[[], bool] | None = None,
) -> ProcessResult:
    """Extract vehicle trajectories along scanlines from a video file or stream.

    Parameters
    ----------
    path : Path or VideoReader
        Video file (anything FFmpeg decodes), or a reader of it opened and not yet read (a
        caller that checked the frame size first need not open the file twice); it is closed
        when done.
    scanlines : list of Scanline
        Full-frame pixel coordinates; validated against the frame size.
    calibration : dict, optional
        CALIB.json content; when given each track gets ``world`` columns from
        ``pipeline.georef.georeference_track``.
    params : EngineParams, optional
    progress : callable (fraction, stage), optional
        Called at least once per time window; stages ``decode``, ``extract``,
        ``georeference``, ``done``.
    stmap_sink : callable (scanline id, BGR ndarray (L, W, 3)), optional
        Receives each STmap picture with the trajectories drawn. It is called from worker
        threads, concurrently for different scanlines.
    decode_ahead : int
        Frames the decoder may run ahead in a background thread while a time window is
        analysed (0: decode and analyse in turn). It overlaps the analysis of long videos
        with decoding, at the price of the decoder's working memory during the analysis
        (+25 MB peak on a 20-minute 2.7K video; see bench/README.md).
    max_frames : int, optional
        Stop reading after this many frames (a live stream has no end of its own).
    stop : callable () -> bool, optional
        Asked after every frame; when it returns True reading stops (Ctrl-C on a stream).
        Either way the frames read so far are analysed as a whole clip and
        :attr:`ProcessResult.stopped` says why it ended early.

    Returns
    -------
    ProcessResult

    Raises
    ------
    VideoError
        Unreadable, truncated or empty video.
    ScanlineError
        Scanlines missing or outside the frame.
    CalibrationError
        Calibration rejected by the georeferencing.
    """
    t0 = time.perf_counter()
    if not scanlines:
        raise ScanlineError("at least one scanline is needed")
    camera = _parse_calibration(calibration) if calibration is not None else None

    def report(frac: float, stage: str) -> None:
        if progress is not None:
            progress(float(min(max(frac, 0.0), 1.0)), stage)

    reader = path if isinstance(path, VideoReader) else VideoReader(path)
    if reader.frames_read:
        raise ValueError("process_video needs a reader that has not been read from")
    with reader:
        fps = reader.fps
        engine = ScanlineEngine(
            scanlines,
            fps,
            (reader.width, reader.height),
            params,
            reader.expected_frames or None,
            camera=camera,
        )
        known = reader.expected_frames
        if max_frames is not None:
            known = min(known, max_frames) if known else max_frames
        expected = max(known, 1)
        report(0.0, "decode")
        step = max(1, round(fps))  # progress about once per second of video
        samples_iter = reader.iter_samples(
            engine.pixel_uv, prefetch=max(0, decode_ahead), chroma=engine.channels == 2
        )
        stopped: str | None = None
        for n, samples in enumerate(samples_iter, start=1):
            analysed = engine.push(samples)
            if analysed or n % step == 0:
                report(0.9 * min(n / expected, 1.0) if known else 0.0, "decode")
            if max_frames is not None and n >= max_frames:
                stopped = "max_frames"
                break
            if stop is not None and stop():
                stopped = "stopped"
                break
        # a stop mid-stream: end the decoder (and its thread) before the container closes
        close = getattr(samples_iter, "close", None)
        if close is not None:
            close()
        if stopped is None and reader.stream_error is not None:
            stopped = "stream_error"
        frames = engine.frames  # pushed (a prefetching decoder may have read a few more)
        width, height = reader.width, reader.height
    report(0.9, "extract")
    etracks = engine.finish()
    direction = engine.direction_scores()
    resolution = engine.ground_resolution()
    lengths = {s.id: s.length for s in scanlines}
    warnings = scanline_warnings(direction, resolution, engine.hidden_ends(), lengths)
    for w in warnings:
        log.warning("scanline %s: %s", w["scanline_id"], w["message"])
    tracks = [_to_result(t, fps) for t in etracks]
    if camera is not None:
        report(0.93, "georeference")
        _georeference(tracks, camera, scanlines)
    if stmap_sink is not None:
        from pipeline.render import render_stmap

        by_id: dict[str, list[EngineTrack]] = {}
        for t in etracks:
            by_id.setdefault(t.scanline_id, []).append(t)
        sink = stmap_sink

        def picture(item: tuple[str, tuple[Any, int]]) -> None:
            sid, (img, stride) = item
            sink(sid, render_stmap(img, stride, by_id.get(sid, [])))

        # drawing and PNG encoding release the GIL: use the cores the decoder has left, with
        # at most PICTURE_BUDGET bytes of colour pictures in flight (long videos have wide
        # pictures, and the peak memory must not grow with the video)
        from concurrent.futures import ThreadPoolExecutor

        pics = engine.pictures()
        widest = max((3 * img.size for img, _ in pics.values()), default=1)
        workers = max(1, min(4, os.cpu_count() or 1, PICTURE_BUDGET // max(1, widest)))
        with ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(picture, pics.items()))
    report(1.0, "done")
    return ProcessResult(
        fps=fps,
        frames=frames,
        width=width,
        height=height,
        processing_s=time.perf_counter() - t0,
        tracks=tracks,
        direction=direction,
        resolution=resolution,
        warnings=warnings,
        stopped=stopped,
    )


def scanline_warnings(
    direction: dict[str, float | None],
    resolution: dict[str, tuple[float, float] | None],
    hidden: dict[str, tuple[int, int]] | None = None,
    lengths: Mapping[str, float] | None = None,
) -> list[dict[str, str]]:
    """Warnings about the scanlines from what the engine measured, in scanline order.

    ``against_traffic``: most strand motion goes from the last point towards the first
    (score at most :data:`AGAINST_TRAFFIC_SCORE`; the first point must be where traffic
    enters). ``coarse_entry``: one pixel covers at least :data:`COARSE_ENTRY_M_PER_PX` metres
    of road at the first point (calibrated runs only). ``hidden_entry`` / ``hidden_exit``:
    the pixels next to the first / last point stayed still whenever the traffic on the rest
    of the scanline moved (``hidden``: pixels per end, from
    :meth:`pipeline.engine.ScanlineEngine.hidden_ends`): something static hides them, and the
    vehicles' entry / exit there cannot be seen.
    """
    hidden = hidden or {}
    lengths = lengths or {}
    out: list[dict[str, str]] = []
    for sid in dict.fromkeys([*direction, *resolution, *hidden]):
        score = direction.get(sid)
        if score is not None and score <= AGAINST_TRAFFIC_SCORE:
            out.append({
                "scanline_id": sid,
                "code": "against_traffic",
                "message": "most strands move from its last point towards its first; is it drawn "
                "against the traffic? (first point = where traffic enters)",
            })  # fmt: skip
        mpp = resolution.get(sid)
        if mpp is not None and mpp[0] >= COARSE_ENTRY_M_PER_PX:
            out.append({
                "scanline_id": sid,
                "code": "coarse_entry",
                "message": f"one pixel covers {mpp[0]:.2f} m of road at its first point (a car "
                f"is about {4.5 / mpp[0]:.0f} px long there): entry times will be imprecise; "
                "start it nearer the camera or use a higher resolution",
            })  # fmt: skip
        n_in, n_out = hidden.get(sid, (0, 0))
        total = lengths.get(sid) or 0.0
        for code, n, where, fix in (
            ("hidden_entry", n_in, "first", "start it after"),
            ("hidden_exit", n_out, "last", "end it before"),
        ):
            if n <= 0:
                continue
            share = f" ({100 * n / total:.0f} % of it)" if total > 0 else ""
            out.append({
                "scanline_id": sid,
                "code": code,
                "message": f"its {n} px next to its {where} point{share} never show the traffic "
                "that moves on the rest of it: something static (a pole, a sign, a parked "
                f"vehicle) seems to hide them, so vehicles cannot be seen there; {fix} it",
            })  # fmt: skip
    return out


def _to_result(t: EngineTrack, fps: float) -> TrackResult:
    return TrackResult(
        track_id=uuid.uuid4().hex,
        scanline_id=t.scanline_id,
        frame=t.frames.astype(np.int64),
        time_s=t.frames.astype(np.float64) / fps,
        s_px=t.s_px,
        u=t.u,
        v=t.v,
        rear_s_px=t.rear_s_px,
        world=None,
        measured=t.det.copy() if t.det.size == t.frames.size else None,
    )


def _parse_calibration(calibration: dict[str, Any]) -> Calibration:
    """Parse CALIB.json once, before decoding (a clear error when it cannot be used).

    The result serves the engine (metric counting) and the georeferencing.
    """
    from pipeline.calibration.model import Calibration  # scipy: only when calibrated

    try:
        return Calibration.from_json(calibration)
    except SimtError:
        raise
    except (KeyError, ValueError, TypeError) as exc:
        raise CalibrationError(f"calibration cannot be used: {exc}") from exc


def _georeference(
    tracks: list[TrackResult],
    camera: Calibration,
    scanlines: list[Scanline],
    lead_px: float = FRONT_LEAD_PX,
) -> None:
    """World columns per track: the ground front point under a nominal vehicle profile.

    The tracked ``s_px`` is the strand's leading image edge, ``lead_px`` ahead of it (the
    engine's :data:`pipeline.strands.FRONT_LEAD_PX` by default; 0 for true edges);
    :class:`FrontModel` turns it into the vehicle's ground front point (removing the roof
    parallax of receding vehicles), under the vehicle profile of
    :data:`~pipeline.silhouette.VEHICLE_PROFILES` that :func:`choose_profile` fits to the
    track's two edges (a van's roof is higher than a sedan's, and its parallax larger).
    Where a scanline's model cannot be built (it barely meets the ground), the front pixel's
    own ray is used.
    """
    from pipeline import georef
    from pipeline.silhouette import VEHICLE_PROFILES, FrontModel, choose_profile

    units_per_m = 1.0 / georef.metres_per_unit(camera.crs)
    used = {t.scanline_id for t in tracks}
    models = {
        s.id: [FrontModel(camera, s.points, box=box, units_per_m=units_per_m, lead_px=lead_px)
               for box in VEHICLE_PROFILES.values()]
        for s in scanlines
        if s.id in used
    }  # fmt: skip
    for t in tracks:
        try:
            bank = models.get(t.scanline_id)
            fm = bank[choose_profile(bank, t.s_px, t.rear_s_px, t.measured)] if bank else None
            X = mpp = path = None
            if fm is not None and fm.valid:
                X = fm.ground_front(t.s_px)
                path = fm.path_distance(t.s_px)
                mpp = fm.metres_per_px(t.s_px)  # coarser road: noisier samples
            if X is not None and np.isfinite(X).all():
                w = georef.georeference_points(camera, t.time_s, X, m_per_px=mpp, path_m=path,
                                               measured=t.measured)  # fmt: skip
            else:
                w = georef.georeference_track(camera, t.time_s, t.u, t.v)
        except SimtError:
            raise
        except (KeyError, ValueError, TypeError) as exc:
            raise CalibrationError(f"calibration cannot be used: {exc}") from exc
        t.world = {k: np.asarray(val, dtype=np.float64) for k, val in w.items()}
