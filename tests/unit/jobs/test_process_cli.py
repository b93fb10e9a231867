"""``simt process`` end to end on a tiny generated H.264 clip."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import numpy as np
import pytest

from jobs.process import process_video
from pipeline.scanline import parse_scanlines
from simt.commands import process as process_cmd


def write_video(path: Path, frames: np.ndarray, fps: int = 30) -> None:
    """Encode grey frames, shape (n, h, w) uint8, as H.264 yuv420p."""
    n, h, w = frames.shape
    with av.open(str(path), mode="w") as out:
        st: Any = out.add_stream("libx264", rate=fps)
        st.width, st.height, st.pix_fmt = w, h, "yuv420p"
        st.options = {"crf": "12", "preset": "ultrafast"}
        st.time_base = Fraction(1, fps)
        for i in range(n):
            vf = av.VideoFrame.from_ndarray(
                np.repeat(frames[i][:, :, None], 3, axis=2), format="rgb24"
            )
            vf.pts = i
            for pkt in st.encode(vf):
                out.mux(pkt)
        for pkt in st.encode():
            out.mux(pkt)


W, H, FPS, N = 192, 64, 30, 150
#: (entry frame, speed px/frame, length px, grey)
VEHICLES = [(5, 3.0, 22, 220), (45, 2.5, 18, 30), (95, 3.0, 26, 200)]
SCANLINE = {"scanlines": [{"id": "EB", "points": [[4, 32], [187, 32]], "movement": "eastbound"}]}


def _frames() -> np.ndarray:
    rng = np.random.default_rng(0)
    fr = np.clip(110 + rng.normal(0, 2, (N, H, W)), 0, 255).astype(np.uint8)
    fr[:, :, 100:103] = 235  # a pole / marking across the lane: static noise
    for t0, v, length, grey in VEHICLES:
        for t in range(t0, N):
            front = 4 + v * (t - t0)
            a, b = int(front - length), int(front)
            if b < 0 or a >= W:
                continue
            fr[t, 24:40, max(0, a) : min(W, b + 1)] = grey
    return fr


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("clip")
    v = d / "clip.mp4"
    write_video(v, _frames(), fps=FPS)
    s = d / "scanlines.json"
    s.write_text(json.dumps(SCANLINE))
    return v, s


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="simt")
    sub = ap.add_subparsers(dest="command", required=True)
    process_cmd.register(sub)
    return ap


def test_process_video_finds_each_vehicle(clip: tuple[Path, Path]) -> None:
    video, sl = clip
    scan = parse_scanlines(json.loads(sl.read_text()), (W, H))
    calls: list[tuple[float, str]] = []
    pics: dict[str, np.ndarray] = {}
    res = process_video(
        video, scan, progress=lambda f, s: calls.append((f, s)), stmap_sink=pics.__setitem__
    )
    assert res.frames == N and res.fps == pytest.approx(FPS) and (res.width, res.height) == (W, H)
    assert len(res.tracks) == len(VEHICLES)
    starts = sorted(int(t.frame[0]) for t in res.tracks)
    for (t0, *_), s0 in zip(VEHICLES, starts, strict=True):
        assert abs(s0 - t0) <= 3  # front at the entry within 0.1 s
    for t in res.tracks:
        assert np.all(np.diff(t.s_px) >= 0)
        assert np.all(np.diff(t.frame) == 1)
        assert np.allclose(t.v, 32) and t.u.min() >= 4 and t.u.max() <= 187
        np.testing.assert_allclose(t.time_s, t.frame / FPS)
        assert len(t.track_id) == 32
    # front position: vehicle 0 at frame 30 is at 4 + 3 * 25 = 79 px from the image edge
    first = min(res.tracks, key=lambda t: t.frame[0])
    k = int(np.flatnonzero(first.frame == 30)[0])
    assert abs(first.s_px[k] - 75.0) <= 4
    assert calls[0][1] == "decode" and calls[-1] == (1.0, "done")
    assert {"decode", "extract", "done"} <= {s for _, s in calls}
    assert pics["EB"].ndim == 3 and pics["EB"].shape[0] == scan[0].length


def test_decode_ahead_gives_the_same_trajectories(clip: tuple[Path, Path]) -> None:
    """Decoding in a background thread changes when frames arrive, not what is found."""
    video, sl = clip
    scan = parse_scanlines(json.loads(sl.read_text()), (W, H))
    a = process_video(video, scan)
    b = process_video(video, scan, decode_ahead=16)
    assert len(a.tracks) == len(b.tracks) == len(VEHICLES)
    for ta, tb in zip(
        sorted(a.tracks, key=lambda t: t.frame[0]), sorted(b.tracks, key=lambda t: t.frame[0]),
        strict=True,
    ):
        np.testing.assert_array_equal(ta.frame, tb.frame)
        np.testing.assert_allclose(ta.s_px, tb.s_px)
    with pytest.raises(SystemExit):
        _parser().parse_args(
            ["process", str(video), "--scanlines", str(sl), "--out", "x", "--decode-ahead", "-1"]
        )


def test_cli_writes_outputs(clip: tuple[Path, Path], tmp_path: Path) -> None:
    video, sl = clip
    out = tmp_path / "out"
    args = _parser().parse_args(["process", str(video), "--scanlines", str(sl), "--out", str(out)])
    assert args.handler(args) == 0
    rows = list(csv.DictReader((out / "trajectories.csv").open()))
    assert {"track_id", "scanline_id", "frame", "time_s", "s_px", "u", "v"} <= set(rows[0])
    assert len({r["track_id"] for r in rows}) == len(VEHICLES)
    # measured: 1 where the front was seen on the STmap, 0 where extrapolated or bridged
    assert {r["measured"] for r in rows} <= {"0", "1"}
    assert sum(r["measured"] == "1" for r in rows) >= 0.5 * len(rows)
    # vehicles.csv: one row per vehicle, entering when its front reaches the first point
    veh = list(csv.DictReader((out / "vehicles.csv").open()))
    assert len(veh) == len(VEHICLES)
    assert "speed_mps" not in rows[0] and "mean_speed_mps" not in veh[0]  # not calibrated
    veh.sort(key=lambda r: float(r["first_time_s"]))
    for r, (t0, v, _, _) in zip(veh, VEHICLES, strict=True):
        assert r["movement"] == "eastbound"
        assert float(r["entry_time_s"]) == pytest.approx(t0 / FPS, abs=0.2)
        exit_frame = t0 + (187 - 4) / v
        if exit_frame < N - 2:
            assert float(r["exit_time_s"]) == pytest.approx(exit_frame / FPS, abs=0.2)
        else:
            assert r["exit_time_s"] == ""  # still on the scanline when the clip ends
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == N and summary["fps"] == pytest.approx(FPS)
    assert summary["scanlines"][0]["vehicle_count"] == len(VEHICLES)
    assert summary["processing_s"] > 0
    assert (out / "stmaps" / "EB.png").stat().st_size > 100
    # counts.csv: every vehicle once, in the interval holding its last time on the scanline
    counts = list(csv.DictReader((out / "counts.csv").open()))
    assert [c["scanline_id"] for c in counts] == ["EB"]  # one 15-minute interval
    assert int(counts[0]["vehicles"]) == len(VEHICLES)
    assert float(counts[0]["bin_end_s"]) == pytest.approx(N / FPS, abs=1e-3)
    fine = tmp_path / "fine"
    args = _parser().parse_args(
        ["process", str(video), "--scanlines", str(sl), "--out", str(fine), "--no-stmaps",
         "--bin-s", "1"]
    )  # fmt: skip
    assert args.handler(args) == 0
    per = list(csv.DictReader((fine / "counts.csv").open()))
    assert len(per) == math.ceil(N / FPS)
    last: dict[str, float] = {}
    for r in rows:
        last[r["track_id"]] = max(last.get(r["track_id"], 0.0), float(r["time_s"]))
    expect = [sum(1 for t in last.values() if math.floor(t) == k) for k in range(len(per))]
    assert [int(c["vehicles"]) for c in per] == expect


def test_cli_refuses_a_bad_interval(clip: tuple[Path, Path], tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    video, sl = clip
    for bad in ("0", "-5", "abc"):
        with pytest.raises(SystemExit) as exc:
            _parser().parse_args(["process", str(video), "--scanlines", str(sl), "--out",
                                  str(tmp_path / "o"), "--bin-s", bad])  # fmt: skip
        assert exc.value.code == 2
        assert "--bin-s" in capsys.readouterr().err


@pytest.mark.parametrize(
    "case", ["missing", "garbage", "bad_scanlines", "outside", "unknown_param", "param_bounds"]
)
def test_cli_bad_input_exit_code(
    case: str, clip: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    video, sl = clip
    if case == "missing":
        video = tmp_path / "none.mp4"
    elif case == "garbage":
        video = tmp_path / "g.mp4"
        video.write_bytes(b"\x00garbage" * 50)
    elif case == "bad_scanlines":
        sl = tmp_path / "s.json"
        sl.write_text("{not json")
    elif case == "outside":
        sl = tmp_path / "s.json"
        sl.write_text(json.dumps({"scanlines": [{"id": "x", "points": [[0, 0], [500, 10]]}]}))
    extra: list[str] = []
    if case in ("unknown_param", "param_bounds"):
        bad = {"windw_s": 60} if case == "unknown_param" else {"window_s": 1}
        (tmp_path / "p.json").write_text(json.dumps(bad))
        extra = ["--params", str(tmp_path / "p.json")]
    args = _parser().parse_args(
        ["process", str(video), "--scanlines", str(sl), "--out", str(tmp_path / "o"), *extra]
    )
    assert args.handler(args) != 0
    err = capsys.readouterr().err
    assert "simt process:" in err and "Traceback" not in err
    if extra:
        assert ("windw_s" if case == "unknown_param" else "window_s must be >= 5") in err
    assert not (tmp_path / "o" / "trajectories.csv").exists()


def test_process_video_stops_when_asked(clip: tuple[Path, Path]) -> None:
    video, sl = clip
    scan = parse_scanlines(json.loads(sl.read_text()))
    seen = []

    def stop() -> bool:
        seen.append(1)
        return len(seen) >= 60

    res = process_video(video, scan, stop=stop)
    assert res.stopped == "stopped" and res.frames == 60
    assert all(int(t.frame.max()) < 60 for t in res.tracks)
    capped = process_video(video, scan, max_frames=90)
    assert capped.stopped == "max_frames" and capped.frames == 90
    whole = process_video(video, scan)
    assert whole.stopped is None and whole.frames == N


def test_cli_reads_a_stream_from_stdin_up_to_max_seconds(clip: tuple[Path, Path], tmp_path: Path) -> None:
    import shutil
    import subprocess

    if shutil.which("ffmpeg") is None:
        pytest.fail("ffmpeg is needed (installed by .ci/run / make test)")
    video, sl = clip
    out = tmp_path / "live"
    ff = subprocess.Popen(
        ["ffmpeg", "-loglevel", "error", "-i", str(video), "-c", "copy", "-f", "mpegts", "-"],
        stdout=subprocess.PIPE,
    )  # fmt: skip
    assert ff.stdout is not None
    r = subprocess.run(
        [sys.executable, "-m", "simt", "process", "-", "--scanlines", str(sl), "--out", str(out),
         "--quiet", "--no-stmaps", "--max-seconds", "4"],
        stdin=ff.stdout, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    ff.stdout.close()
    ff.wait(timeout=30)
    assert r.returncode == 0, r.stderr
    assert "stopped at --max-seconds" in r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stream"] is True and summary["video"] == "-"
    assert summary["stopped"] == "max_frames" and summary["frames"] == 4 * FPS
    # the two vehicles that entered in the first 4 s are there
    assert summary["vehicle_count"] == sum(1 for t0, *_ in VEHICLES if t0 < 4 * FPS)
