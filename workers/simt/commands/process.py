"""``simt process VIDEO --scanlines SCANLINES.json --out DIR [--calibration CALIB.json]``.

Writes ``DIR/trajectories.csv`` (one row per vehicle per frame), ``DIR/vehicles.csv`` (one row
per vehicle: entry and exit times, travel time, speeds when calibrated), ``DIR/summary.json``,
``DIR/counts.csv`` (vehicles per scanline and interval) and ``DIR/stmaps/<scanline id>.png``
(STmaps with the trajectories drawn).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import shutil
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

WORLD_COLUMNS = ("x", "y", "z", "lon", "lat", "speed_mps", "accel_mps2")
BASE_COLUMNS = (
    "track_id", "scanline_id", "frame", "time_s", "s_px", "u", "v", "rear_s_px", "measured",
)  # fmt: skip


def register(sub: Any) -> None:
    """Add the ``process`` sub-command to an argparse subparsers object."""
    p = sub.add_parser(
        "process",
        help="extract vehicle trajectories along scanlines from a video (no server needed)",
        description="Scanline (STmap) trajectory extraction: one decode pass for all scanlines.",
    )
    p.add_argument(
        "video",
        help="video file (H.264, HEVC, ...), or a stream: a URL (rtsp://, tcp://, udp://, "
        "http://, ...) or - for standard input",
    )
    p.add_argument("--scanlines", type=Path, required=True, help="SCANLINES.json")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--calibration", type=Path, help="CALIB.json: adds world columns")
    p.add_argument("--params", type=Path, help="JSON file with EngineParams overrides")
    p.add_argument("--no-stmaps", action="store_true", help="do not write STmap pictures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--max-seconds",
        type=_seconds,
        default=None,
        metavar="SECONDS",
        help="stop reading after this much video (a live stream has no end); Ctrl-C also "
        "stops reading, and the frames read so far are processed",
    )
    p.add_argument(
        "--bin-s",
        type=_seconds,
        default=900.0,
        metavar="SECONDS",
        help="interval of DIR/counts.csv, vehicles per scanline and interval (default 900: "
        "15 minutes)",
    )
    p.add_argument(
        "--decode-ahead",
        type=_frames,
        default=0,
        metavar="FRAMES",
        help="let the decoder run up to FRAMES ahead in a thread while a time window is "
        "analysed (faster on long videos, ~25 MB more memory at 2.7K; default 0)",
    )
    p.set_defaults(handler=run)


def _frames(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of frames, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {n}")
    return n


@contextlib.contextmanager
def _stop_on_interrupt() -> Iterator[Callable[[], bool]]:
    """While processing, the first Ctrl-C stops reading (the frames read so far are still
    analysed and written); a second one aborts as usual."""
    flag = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield flag.is_set
        return

    def handler(signum: int, frame: Any) -> None:
        if flag.is_set():
            raise KeyboardInterrupt
        flag.set()
        print("\nsimt process: stopping; the frames read so far are processed "
              "(Ctrl-C again to abort)", file=sys.stderr)  # fmt: skip

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag.is_set
    finally:
        signal.signal(signal.SIGINT, previous)


def _seconds(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (x > 0 and math.isfinite(x)):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return x


def _load_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SystemExit(f"simt process: {what} file not found: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SystemExit(f"simt process: cannot read {what} {path}: {exc}") from None


def _resolution(mpp: tuple[float, float] | None) -> dict[str, float]:
    """summary.json keys for a scanline's metres of road per pixel (calibrated only)."""
    if mpp is None:
        return {}
    return {"entry_m_per_px": round(mpp[0], 4), "exit_m_per_px": round(mpp[1], 4)}


def _write_counts(path: Path, res: Any, scanlines: list[Any], bin_s: float) -> None:
    """``counts.csv``: vehicles per scanline and interval (:mod:`simt_api.counting`)."""
    from simt_api.counting import counts_csv, interval_counts

    rows = interval_counts(
        [(s.id, s.movement) for s in scanlines],
        [(t.scanline_id, float(t.time_s[-1])) for t in res.tracks if len(t.time_s)],
        res.frames / res.fps if res.fps else 0.0,
        bin_s,
    )
    tmp = path.with_suffix(".csv.tmp")
    tmp.write_text(counts_csv(rows), encoding="utf-8")
    tmp.replace(path)


def _write_vehicles(path: Path, res: Any, scanlines: list[Any], world: bool) -> None:
    """``vehicles.csv``: one row per vehicle (:func:`pipeline.vehicles.vehicle_rows`)."""
    from pipeline.vehicles import VEHICLE_COLUMNS, WORLD_VEHICLE_COLUMNS, vehicle_rows

    rows = vehicle_rows(
        res.tracks,
        {s.id: float(s.arclength()[-1]) for s in scanlines},
        {s.id: s.movement for s in scanlines},
        clip_s=(0.0, (res.frames - 1) / res.fps if res.fps else 0.0),
    )
    cols = list(VEHICLE_COLUMNS) + (list(WORLD_VEHICLE_COLUMNS) if world else [])

    def cell(k: str, x: Any) -> str:
        if x is None:
            return ""
        if isinstance(x, float):
            return _fmt(x) if k.endswith(("_s", "_px", "_m", "_mps")) else f"{x:.4f}"
        return str(x)

    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh)
        wr.writerow(cols)
        for r in rows:
            wr.writerow([cell(k, r.get(k)) for k in cols])
    tmp.replace(path)


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return ""
    return f"{x:.3f}"


def _fmt_world(key: str, x: float) -> str:
    if not math.isfinite(x):
        return ""
    if key in ("lon", "lat"):
        return f"{x:.8f}"
    return f"{x:.3f}"


def run(args: argparse.Namespace) -> int:
    """Handler of ``simt process``; returns the exit code (0 ok, 2 bad input)."""
    from jobs.background import limit_malloc_arenas

    limit_malloc_arenas()  # bounded peak memory whatever the thread timing
    try:
        return _run(args)
    except SystemExit as exc:
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
            return 2
        raise


def _run(args: argparse.Namespace) -> int:
    import cv2

    from jobs.process import process_video, vehicle_counts
    from jobs.video_io import VideoReader, is_stream, stream_name
    from pipeline.config import EngineParams
    from pipeline.errors import SimtError
    from pipeline.scanline import parse_scanlines

    source: str = str(args.video)
    video = Path(source)
    if not is_stream(source) and not video.is_file():
        print(f"simt process: video file not found: {video}", file=sys.stderr)
        return 2
    sl_obj = _load_json(args.scanlines, "scanlines")
    calib = _load_json(args.calibration, "calibration") if args.calibration else None
    try:
        params = EngineParams.from_dict(_load_json(args.params, "params")) if args.params else None
    except ValueError as exc:
        print(f"simt process: invalid params: {exc}", file=sys.stderr)
        return 2

    out: Path = args.out
    reader: VideoReader | None = None
    try:
        # opened once: the frame size checks the scanlines, then the same reader decodes
        reader = VideoReader(source)
        scanlines = parse_scanlines(sl_obj, frame_size=(reader.width, reader.height))
        out.mkdir(parents=True, exist_ok=True)
        stdir = out / "stmaps"
        if not args.no_stmaps:
            stdir.mkdir(exist_ok=True)
    except SimtError as exc:
        if reader is not None:
            reader.close()
        print(f"simt process: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if reader is None:
            print(f"simt process: cannot read video {video}: {exc}", file=sys.stderr)
            return 2
        reader.close()
        print(f"simt process: cannot create output directory {out}: {exc}", file=sys.stderr)
        return 2

    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        term_cols = shutil.get_terminal_size((100, 20)).columns or 100
        bar = tqdm(
            total=1000,
            unit="‰",
            desc="decode",
            file=sys.stderr,
            leave=True,
            ncols=term_cols,
            bar_format="{desc:>12} {percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
        )

    def progress(frac: float, stage: str) -> None:
        if bar is not None:
            bar.set_description(stage, refresh=False)
            bar.n = round(1000 * frac)
            bar.refresh()

    # fast deflate, no per-row PNG filter: 40 % less encoding time for 7 % larger files
    png = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]

    def sink(sid: str, img: np.ndarray) -> None:
        cv2.imwrite(str(stdir / f"{sid}.png"), img, png)

    max_frames = math.ceil(args.max_seconds * reader.fps) if args.max_seconds else None
    try:
        with _stop_on_interrupt() as stop:
            res = process_video(
                reader,
                scanlines,
                calibration=calib,
                params=params,
                progress=progress,
                stmap_sink=None if args.no_stmaps else sink,
                decode_ahead=args.decode_ahead,
                max_frames=max_frames,
                stop=stop,
            )
    except SimtError as exc:
        if bar is not None:
            bar.close()
        print(f"simt process: {exc}", file=sys.stderr)
        return 2
    finally:
        reader.close()  # closed already unless process_video failed before decoding
    if bar is not None:
        bar.close()

    world = any(t.world is not None for t in res.tracks)
    cols = list(BASE_COLUMNS) + (list(WORLD_COLUMNS) if world else [])
    tmp = out / "trajectories.csv.tmp"
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh)
        wr.writerow(cols)
        for t in res.tracks:
            rear = t.rear_s_px if t.rear_s_px is not None else np.full(t.frame.shape, np.nan)
            meas = ["1" if m else "0" for m in t.measured] if t.measured is not None else None
            wcols = [t.world.get(k) for k in WORLD_COLUMNS] if (world and t.world) else None
            for i in range(t.frame.shape[0]):
                row = [
                    t.track_id,
                    t.scanline_id,
                    str(int(t.frame[i])),
                    f"{t.time_s[i]:.4f}",
                    _fmt(float(t.s_px[i])),
                    _fmt(float(t.u[i])),
                    _fmt(float(t.v[i])),
                    _fmt(float(rear[i])),
                    meas[i] if meas is not None else "",
                ]
                if world:
                    if wcols is None:
                        row += [""] * len(WORLD_COLUMNS)
                    else:
                        row += [
                            _fmt_world(k, float(c[i])) if c is not None else ""
                            for k, c in zip(WORLD_COLUMNS, wcols, strict=True)
                        ]
                wr.writerow(row)
    tmp.replace(out / "trajectories.csv")
    _write_vehicles(out / "vehicles.csv", res, scanlines, world)
    counts = vehicle_counts(res, scanlines)
    summary = {
        "video": stream_name(source) if is_stream(source) else str(video),
        "stream": is_stream(source),
        # why reading ended early: "max_frames" (--max-seconds), "stopped" (Ctrl-C) or
        # "stream_error" (a stream broke off; the frames before it are used)
        "stopped": res.stopped,
        "frames": res.frames,
        "fps": res.fps,
        "width": res.width,
        "height": res.height,
        "duration_s": res.frames / res.fps if res.fps else 0.0,
        "processing_s": round(res.processing_s, 3),
        "realtime_factor": round((res.frames / res.fps) / res.processing_s, 3)
        if res.processing_s > 0
        else None,
        "georeferenced": world,
        "vehicle_count": sum(counts.values()),
        "scanlines": [
            {
                "id": s.id,
                "movement": s.movement,
                "pixels": s.length,
                "vehicle_count": counts[s.id],
                "direction_score": None
                if res.direction.get(s.id) is None
                else round(float(res.direction[s.id] or 0.0), 3),
                **_resolution(res.resolution.get(s.id)),
            }
            for s in scanlines
        ],
        "counts": counts,
        "warnings": res.warnings,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    _write_counts(out / "counts.csv", res, scanlines, args.bin_s)
    print(
        f"simt process: {summary['vehicle_count']} vehicles on {len(scanlines)} scanlines, "
        f"{res.frames} frames in {res.processing_s:.1f} s → {out}"
        + {
            "max_frames": " (stopped at --max-seconds)",
            "stopped": " (stopped by Ctrl-C)",
            "stream_error": " (the stream broke off)",
        }.get(res.stopped or "", ""),
        file=sys.stderr,
    )
    return 0
