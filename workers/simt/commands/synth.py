"""``simt synth OUTDIR``: generate a ground-truth intersection scenario (video + truth)."""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

X264_PRESETS = (
    "ultrafast",
    "superfast",
    "veryfast",
    "faster",
    "fast",
    "medium",
    "slow",
    "slower",
    "veryslow",
)

HELP = """Render a synthetic signalised intersection seen from a high pole camera, with known
vehicle motion, and write: video.mp4 (H.264), scanlines.json, truth.csv, truth_events.csv,
camera.json (CALIB.json format) and scene.json. See docs/synth.md."""


def _size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"size must look like 1280x720, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < 64 or h < 64 or w > 7680 or h > 4320:
        raise argparse.ArgumentTypeError(f"size {w}x{h} out of range (64x64 .. 7680x4320)")
    if w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"size must be even (yuv420p), got {w}x{h}")
    return w, h


def register(subparsers: Any) -> None:
    """Add the ``synth`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``simt`` subparsers.
    """
    p = subparsers.add_parser(
        "synth", help="generate a ground-truth scenario video", description=HELP
    )
    p.add_argument("outdir", type=Path, metavar="OUTDIR", help="output folder (created)")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="random seed: geometry, camera, traffic, noise (default 0)",
    )
    p.add_argument(
        "--seconds", type=float, default=90.0, help="clip length in seconds (default 90)"
    )
    p.add_argument(
        "--size",
        type=_size,
        default=(1280, 720),
        metavar="WxH",
        help="frame size (default 1280x720)",
    )
    p.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    p.add_argument(
        "--crf", type=int, default=23, help="x264 CRF, lower is better quality (default 23)"
    )
    p.add_argument(
        "--preset",
        default="veryfast",
        choices=X264_PRESETS,
        metavar="PRESET",
        help="x264 preset, ultrafast..veryslow (default veryfast)",
    )
    p.add_argument(
        "--noise",
        type=float,
        default=None,
        metavar="SIGMA",
        help="sensor noise sigma in DN (default: drawn from the seed, 1.8..3.6)",
    )
    p.add_argument(
        "--clouds",
        choices=("auto", "on", "off"),
        default="auto",
        help="drifting soft cloud shadows (default auto: half of the seeds)",
    )
    p.add_argument(
        "--no-video",
        action="store_true",
        help="write only the truth, scanlines, camera and scene files",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(handler=run)


def _fmt(x: float | None, nd: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return ""
    return f"{x:.{nd}f}"


def _write_truth(path: Path, rows: dict[str, np.ndarray], origin: np.ndarray) -> None:
    from pipeline.synth.truth import TRUTH_COLUMNS

    cols = list(TRUTH_COLUMNS)
    n = int(rows["frame"].size)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        vid, sid, fr = rows["vehicle_id"], rows["scanline_id"], rows["frame"]
        t, s, sg, u, v = rows["time_s"], rows["s_px"], rows["s_px_ground"], rows["u"], rows["v"]
        x = rows["x"] + origin[0] if n else rows["x"]
        y = rows["y"] + origin[1] if n else rows["y"]
        for i in range(n):
            w.writerow(
                [
                    int(vid[i]),
                    sid[i],
                    int(fr[i]),
                    f"{t[i]:.4f}",
                    f"{s[i]:.2f}",
                    f"{sg[i]:.2f}",
                    f"{u[i]:.2f}",
                    f"{v[i]:.2f}",
                    f"{x[i]:.3f}",
                    f"{y[i]:.3f}",
                ]
            )


def _write_events(path: Path, events: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["vehicle_id", "scanline_id", "entry_time_s", "exit_time_s"])
        for e in events:
            w.writerow(
                [e["vehicle_id"], e["scanline_id"], _fmt(e["entry_time_s"]), _fmt(e["exit_time_s"])]
            )


def _rendered(renderer: Any, n_frames: int, depth: int = 6) -> Iterator[np.ndarray]:
    """Frames rendered in a background thread (OpenCV and x264 release the GIL, so rendering
    and encoding overlap on two cores); the order, and so the output, is unchanged."""
    from jobs.background import background_iter

    return background_iter((renderer.render(f)[0] for f in range(n_frames)), depth, "synth-render")


def run(args: argparse.Namespace) -> int:
    """Run ``simt synth``; returns the exit code."""
    from pipeline.synth import build_scenario

    out: Path = args.outdir
    w, h = args.size
    if not (0 < args.seconds <= 3600):
        print(f"simt synth: --seconds must be in (0, 3600], got {args.seconds}", file=sys.stderr)
        return 2
    if not (1 <= args.fps <= 120):
        print(f"simt synth: --fps must be in [1, 120], got {args.fps}", file=sys.stderr)
        return 2
    if not (0 <= args.crf <= 51):
        print(f"simt synth: --crf must be in [0, 51], got {args.crf}", file=sys.stderr)
        return 2
    if args.noise is not None and not (0 <= args.noise <= 30):
        print(f"simt synth: --noise must be in [0, 30], got {args.noise}", file=sys.stderr)
        return 2
    if out.exists() and not out.is_dir():
        print(f"simt synth: {out} exists and is not a folder", file=sys.stderr)
        return 2
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"simt synth: cannot create {out}: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    sc = build_scenario(seed=args.seed, seconds=args.seconds, size=(w, h), fps=args.fps)
    if not sc.scanlines:
        print(
            "simt synth: this seed gives no usable scanline (try another --seed)", file=sys.stderr
        )
        return 1
    (out / "scanlines.json").write_text(json.dumps(sc.scanlines_json(), indent=1))
    (out / "camera.json").write_text(json.dumps(sc.camera_json(), indent=1))
    scene = sc.scene_json()
    _write_truth(out / "truth.csv", sc.truth.rows, sc.origin)
    _write_events(out / "truth_events.csv", sc.truth.events)
    t_truth = time.perf_counter() - t0
    t_video = 0.0
    if not args.no_video:
        from jobs.video_writer import VideoWriter

        t1 = time.perf_counter()
        clouds = {"auto": None, "on": True, "off": False}[args.clouds]
        renderer = sc.renderer(noise_sigma=args.noise, clouds=clouds)
        scene["render"] = {
            "noise_sigma": round(renderer.noise_sigma, 3),
            "clouds": renderer.clouds,
            "illumination_drift": [round(v, 4) for v in renderer.drift],
            "pedestrians": len(renderer.pedestrians),
            "crf": args.crf,
            "preset": args.preset,
        }
        bar = None
        if not args.quiet and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=sc.n_frames, unit="frame", desc="render", file=sys.stderr)
        tmp = out / "video.partial.mp4"
        with VideoWriter(tmp, w, h, args.fps, crf=args.crf, preset=args.preset) as vw:
            for frame in _rendered(renderer, sc.n_frames):
                vw.write(frame)
                if bar is not None:
                    bar.update(1)
        if bar is not None:
            bar.close()
        tmp.replace(out / "video.mp4")
        t_video = time.perf_counter() - t1
    (out / "scene.json").write_text(json.dumps(scene, indent=1))
    if not args.quiet:
        n_veh = (
            len({int(v) for v in sc.truth.rows["vehicle_id"]}) if sc.truth.rows["frame"].size else 0
        )
        print(
            f"simt synth: seed {args.seed}, {w}x{h} @ {args.fps:g} fps, {sc.n_frames} frames, "
            f"{len(sc.scanlines)} scanlines, {len(sc.traffic.vehicles)} vehicles ({n_veh} on scanlines); "
            f"truth {t_truth:.1f} s, video {t_video:.1f} s -> {out}"
        )
    return 0
