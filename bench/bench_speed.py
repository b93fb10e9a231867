"""Speed: ``simt process`` wall time vs ``ffmpeg -i VIDEO -f null -`` on the same file.

Both are measured in the same run, alternating, and the median of ``--repeat`` runs is
reported as a ratio. Target (issue 3): ratio <= 1.25 on a 2704x1520 30 fps H.264 clip with
9 scanlines.

Usage::

    python bench/bench_speed.py                       # makes a 20 s 2.7K testsrc2 clip
    python bench/bench_speed.py --video V.mp4 --scanlines S.json [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (
    first_scanlines,
    grid_scanlines,
    make_testsrc,
    need_ffmpeg,
    simt_command,
    timed,
    write_json,
)


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--video", type=Path)
    ap.add_argument("--scanlines", type=Path, help="SCANLINES.json (default: 9 grid scanlines)")
    ap.add_argument("--max-scanlines", type=int, default=9, help="use the first N scanlines")
    ap.add_argument("--size", default="2704x1520")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--bitrate", default="20M")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--params", type=Path, help="EngineParams overrides passed to simt process")
    ap.add_argument(
        "--decode-ahead",
        type=int,
        default=0,
        metavar="FRAMES",
        help="passed to simt process (the decoder runs on while a window is analysed)",
    )
    args = ap.parse_args()

    ff = need_ffmpeg()
    tmp = Path(tempfile.mkdtemp(prefix="simt-bench-"))
    video = args.video
    if video is None:
        video = tmp / f"testsrc_{args.size}.mp4"
        print(f"encoding {args.seconds:.0f} s {args.size} test clip ...", file=sys.stderr)
        make_testsrc(video, args.size, args.seconds, bitrate=args.bitrate)
    import av

    with av.open(str(video)) as c:
        st = c.streams.video[0]
        w, h = st.codec_context.width, st.codec_context.height
        fps = float(st.average_rate or 30)
        frames = st.frames
        codec = st.codec_context.name
    if args.scanlines is not None:
        sl = first_scanlines(args.scanlines, args.max_scanlines)
    else:
        sl = grid_scanlines(w, h, args.max_scanlines)
    sl_path = tmp / "scanlines.json"
    write_json(sl_path, sl)
    from pipeline.scanline import parse_scanlines

    pixels = sum(s.length for s in parse_scanlines(sl, (w, h)))

    simt = simt_command()
    ff_cmd = [ff, "-loglevel", "error", "-i", str(video), "-f", "null", "-"]
    out_dir = tmp / "out"
    simt_cmd = [
        *simt,
        "process",
        str(video),
        "--scanlines",
        str(sl_path),
        "--out",
        str(out_dir),
        "--quiet",
        *(["--params", str(args.params)] if args.params else []),
        *(["--decode-ahead", str(args.decode_ahead)] if args.decode_ahead else []),
    ]
    # warm the page cache once
    timed(ff_cmd)
    ff_t: list[float] = []
    simt_t: list[float] = []
    for _ in range(args.repeat):
        t, code, _ = timed(ff_cmd)
        if code != 0:
            raise SystemExit("ffmpeg failed")
        ff_t.append(t)
        t, code, _ = timed(simt_cmd)
        if code != 0:
            raise SystemExit("simt process failed")
        simt_t.append(t)
    summary = json.loads((out_dir / "summary.json").read_text())
    res = {
        "video": str(video),
        "size": f"{w}x{h}",
        "codec": codec,
        "fps": fps,
        "frames": frames,
        "scanlines": len(sl["scanlines"]),
        "scanline_pixels": pixels,
        "ffmpeg_null_s": ff_t,
        "simt_process_s": simt_t,
        "ffmpeg_median_s": statistics.median(ff_t),
        "simt_median_s": statistics.median(simt_t),
        "ratio": statistics.median(simt_t) / statistics.median(ff_t),
        # the spread on a shared machine: each pair's ratio, and the fastest of each side
        "ratios_per_run": [a / b for a, b in zip(simt_t, ff_t, strict=True)],
        "ratio_of_minimums": min(simt_t) / min(ff_t),
        "simt_internal_processing_s": summary.get("processing_s"),
        "vehicles": summary.get("vehicle_count"),
    }
    print(
        f"| {res['size']} {codec} {fps:.0f} fps, {frames} frames, {res['scanlines']} scanlines "
        f"({pixels} px) | ffmpeg -f null {res['ffmpeg_median_s']:.2f} s "
        f"({frames / res['ffmpeg_median_s']:.0f} fps) | simt process {res['simt_median_s']:.2f} s "
        f"({frames / res['simt_median_s']:.0f} fps) | ratio **{res['ratio']:.3f}** |"
    )
    print(
        "per run: " + ", ".join(f"{r:.3f}" for r in res["ratios_per_run"])
        + f"; fastest against fastest: {res['ratio_of_minimums']:.3f}"
    )
    if args.json:
        write_json(args.json, res)
    return 0 if res["ratio"] <= 1.25 else 1


if __name__ == "__main__":
    raise SystemExit(main())
