"""Memory: peak RSS of ``simt process`` on a long video vs a short one.

The long video is the short clip concatenated with itself (no re-encoding), so the content
statistics are the same and only the length differs. Target (issue 3): a 20-minute 2.7K
video peaks at <= 1.5 GB and within 20 % of the peak for a 2-minute video.

The default clip is ffmpeg's testsrc2, which has few vehicle-like strands. ``--synth SEED``
uses a rendered intersection instead (``simt synth``, ``--synth-s`` seconds, looped to the
short length), whose first ``--scanlines`` scanlines carry real traffic: the memory that
grows with the number of tracks is then measured too.

Usage::

    python bench/bench_memory.py                     # 2 min vs 20 min, 2704x1520
    python bench/bench_memory.py --size 1280x720 --short-s 60 --times 10
    python bench/bench_memory.py --synth 31          # traffic: a 20 s scene looped
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (
    first_scanlines,
    grid_scanlines,
    loop_video,
    make_testsrc,
    simt_command,
    timed,
    write_json,
)


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--size", default="2704x1520")
    ap.add_argument("--short-s", type=float, default=120.0, help="short clip length (s)")
    ap.add_argument("--times", type=int, default=10, help="long = short x times")
    ap.add_argument("--bitrate", default="8M")
    ap.add_argument("--scanlines", type=int, default=9)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--short-video", type=Path, help="reuse this clip as the short video")
    ap.add_argument(
        "--synth", type=int, metavar="SEED", help="a rendered intersection (simt synth) instead"
    )
    ap.add_argument("--synth-s", type=float, default=20.0, help="length of the rendered scene")
    ap.add_argument(
        "--scanlines-file",
        type=Path,
        help="SCANLINES.json for --short-video (its first --scanlines; default: a grid)",
    )
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="simt-mem-"))
    short = tmp / "short.mp4"
    long = tmp / "long.mp4"
    w, h = (int(x) for x in args.size.split("x"))
    sl = tmp / "scanlines.json"
    simt = simt_command()
    lines_file: Path | None = args.scanlines_file
    if args.synth is not None:
        scene = tmp / "scene"
        print(f"rendering a {args.synth_s:.0f} s {args.size} scene ...", file=sys.stderr)
        subprocess.run(
            [sys.executable, "-m", "simt", "synth", str(scene), "--seed", str(args.synth), "--seconds",
             str(args.synth_s), "--size", args.size, "--crf", "18", "--quiet"],
            check=True,
        )  # fmt: skip
        loop_video(scene / "video.mp4", short, max(1, round(args.short_s / args.synth_s)))
        lines_file = scene / "scanlines.json"
    elif args.short_video is not None:
        short = args.short_video
    else:
        print(f"encoding {args.short_s:.0f} s {args.size} clip ...", file=sys.stderr)
        make_testsrc(short, args.size, args.short_s, bitrate=args.bitrate)
    write_json(
        sl,
        first_scanlines(lines_file, args.scanlines)
        if lines_file is not None
        else grid_scanlines(w, h, args.scanlines),
    )
    loop_video(short, long, args.times)
    res: dict[str, object] = {
        "size": args.size,
        "short_s": args.short_s,
        "long_s": args.short_s * args.times,
    }
    for name, video in (("short", short), ("long", long)):
        wall, code, rss_kb = timed(
            [
                *simt,
                "process",
                str(video),
                "--scanlines",
                str(sl),
                "--out",
                str(tmp / name),
                "--quiet",
            ]
        )
        if code != 0:
            raise SystemExit(f"simt process failed on the {name} video")
        summ = json.loads((tmp / name / "summary.json").read_text())
        vehicles = int(summ.get("vehicle_count", 0))
        res[name] = {
            "wall_s": wall,
            "peak_rss_mb": rss_kb / 1024,
            "frames": summ["frames"],
            "vehicles": vehicles,
        }
        print(
            f"{name:5s}: {summ['frames']} frames, {vehicles} vehicles, {wall:.1f} s, "
            f"peak RSS {rss_kb / 1024:.0f} MB",
            file=sys.stderr,
        )
    s_mb = res["short"]["peak_rss_mb"]  # type: ignore[index]
    l_mb = res["long"]["peak_rss_mb"]  # type: ignore[index]
    res["long_over_short"] = l_mb / s_mb
    print(
        f"| {args.size}, {args.scanlines} scanlines | short {args.short_s / 60:.0f} min: {s_mb:.0f} MB "
        f"| long {args.short_s * args.times / 60:.0f} min: {l_mb:.0f} MB | long/short **{l_mb / s_mb:.2f}** |"
    )
    if args.json:
        write_json(args.json, res)
    return 0 if (l_mb <= 1536 and l_mb <= 1.2 * s_mb) else 1


if __name__ == "__main__":
    raise SystemExit(main())
