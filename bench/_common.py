"""Shared helpers of the scanline benchmarks (test clips, running ``simt process``)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: a tiny runner used when the full ``simt`` CLI cannot start (a command module missing)
_RUNNER = (
    "import argparse, sys\n"
    "from simt.commands import process\n"
    "ap = argparse.ArgumentParser(prog='simt'); sub = ap.add_subparsers(dest='command')\n"
    "process.register(sub)\n"
    "a = ap.parse_args(sys.argv[1:]); sys.exit(a.handler(a))\n"
)


def simt_command() -> list[str]:
    """The command that runs ``simt`` (console script, else an equivalent runner)."""
    exe = Path(sys.executable).with_name("simt")
    if exe.exists():
        ok = subprocess.run([str(exe), "process", "--help"], capture_output=True, check=False)
        if ok.returncode == 0:
            return [str(exe)]
    return [sys.executable, "-c", _RUNNER]


def need_ffmpeg() -> str:
    ff = shutil.which("ffmpeg")
    if ff is None:
        raise SystemExit("ffmpeg is needed for this benchmark (apt-get install ffmpeg)")
    return ff


def make_testsrc(
    path: Path, size: str, seconds: float, fps: int = 30, bitrate: str = "20M"
) -> None:
    """Encode an H.264 clip from ffmpeg's testsrc2 with temporal noise (realistic bitrate)."""
    ff = need_ffmpeg()
    cmd = [
        ff, "-loglevel", "error", "-y", "-f", "lavfi",
        "-i", f"testsrc2=size={size}:rate={fps}", "-t", str(seconds),
        "-vf", "noise=alls=8:allf=t", "-c:v", "libx264", "-preset", "veryfast",
        "-b:v", bitrate, "-pix_fmt", "yuv420p", str(path),
    ]  # fmt: skip
    subprocess.run(cmd, check=True)


def loop_video(src: Path, dst: Path, times: int) -> None:
    """Concatenate a clip with itself without re-encoding (long videos cheaply)."""
    ff = need_ffmpeg()
    lst = dst.with_suffix(".txt")
    lst.write_text("".join(f"file '{src.resolve()}'\n" for _ in range(times)))
    subprocess.run(
        [ff, "-loglevel", "error", "-y", "-f", "concat", "-safe", "0", "-i", str(lst),
         "-c", "copy", str(dst)],
        check=True,
    )  # fmt: skip


def grid_scanlines(w: int, h: int, n: int = 9, length: int = 1500) -> dict[str, object]:
    """``n`` piecewise scanlines of about ``length`` pixels spread over a ``w`` x ``h`` frame."""
    out = []
    length = min(length, int(0.9 * max(w, h)))
    for k in range(n):
        y0 = int((k + 0.5) * h / n)
        x0 = int(0.05 * w)
        dx = min(length * 0.7, 0.9 * w - x0)
        x1 = x0 + dx
        y1 = min(h - 1, max(0, y0 + (length * 0.3 if k % 2 else -length * 0.3) * h / w))
        x2 = min(w - 1, x1 + 0.25 * length)
        out.append(
            {"id": f"L{k + 1}", "points": [[x0, y0], [int(x1), int(y1)], [int(x2), int(y1)]]}
        )
    return {"scanlines": out}


def first_scanlines(path: Path, n: int) -> dict[str, object]:
    """The first ``n`` scanlines of a SCANLINES.json file."""
    obj = json.loads(path.read_text())
    obj["scanlines"] = obj["scanlines"][:n]
    return dict(obj)


def write_json(path: Path, obj: object) -> None:
    path.write_text(json.dumps(obj, indent=1))


def timed(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, int, int]:
    """Run a command; return (wall seconds, exit code, peak RSS of the child in kB)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env or os.environ.copy()
    )
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = ""
    if proc.stderr is not None:
        err = proc.stderr.read().decode(errors="replace")
        proc.stderr.close()
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        sys.stderr.write(err[-2000:])
    return wall, code, int(ru.ru_maxrss)
