"""The fast luma reader: exact pixels, frame counts and clear errors."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import numpy as np
import pytest

from jobs.video_io import VideoReader, probe
from pipeline.errors import SimtError, VideoError


def write_video(path: Path, frames: np.ndarray, fps: int = 30, codec: str = "libx264") -> None:
    """Encode grey frames, shape (n, h, w) uint8, as yuv420p."""
    n, h, w = frames.shape
    with av.open(str(path), mode="w") as out:
        st: Any = out.add_stream(codec, rate=fps)
        st.width, st.height, st.pix_fmt = w, h, "yuv420p"
        if codec == "libx264":
            st.options = {"crf": "10", "preset": "ultrafast"}
        st.time_base = Fraction(1, fps)
        for i in range(n):
            rgb = np.repeat(frames[i][:, :, None], 3, axis=2)
            vf = av.VideoFrame.from_ndarray(rgb, format="rgb24")
            vf.pts = i
            for pkt in st.encode(vf):
                out.mux(pkt)
        for pkt in st.encode():
            out.mux(pkt)


@pytest.fixture(scope="module")
def ramp_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    n, h, w = 40, 64, 96
    fr = np.zeros((n, h, w), np.uint8)
    for i in range(n):
        fr[i] = 40 + 4 * i  # uniform frames of increasing grey
        fr[i, 10:20, 60:80] = 230
    p = tmp_path_factory.mktemp("v") / "ramp.mp4"
    write_video(p, fr)
    return p


def test_reads_every_frame_and_samples_luma(ramp_video: Path) -> None:
    uv = np.array([[5, 5], [70, 15], [90, 60]])
    with VideoReader(ramp_video) as r:
        assert (r.width, r.height) == (96, 64)
        assert r.fps == pytest.approx(30.0)
        assert r.expected_frames == 40
        got = np.stack(list(r.iter_samples(uv)))
        assert r.frames_read == 40
    assert got.shape == (40, 3) and got.dtype == np.uint8
    # BT.601 limited range luma of grey g: 16 + 219 * g / 255
    expect = 16 + 219 * (40 + 4 * np.arange(40)) / 255
    assert np.abs(got[:, 0] - expect).max() <= 3
    assert np.abs(got[:, 2] - expect).max() <= 3
    assert np.all(got[:, 1] > 200)


def test_iter_luma_matches_samples(ramp_video: Path) -> None:
    with VideoReader(ramp_video) as r:
        first = next(iter(r.iter_luma()))
        assert first.shape == (64, 96)
    with VideoReader(ramp_video) as r:
        s = next(iter(r.iter_samples(np.array([[70, 15], [3, 3]]))))
    assert s.tolist() == [int(first[15, 70]), int(first[3, 3])]


def test_probe(ramp_video: Path) -> None:
    info = probe(ramp_video)
    assert info["codec"] == "h264" and info["expected_frames"] == 40


def test_missing_empty_and_garbage_files(tmp_path: Path) -> None:
    with pytest.raises(VideoError, match="not found"):
        VideoReader(tmp_path / "nope.mp4")
    (tmp_path / "empty.mp4").write_bytes(b"")
    with pytest.raises(VideoError, match="empty"):
        VideoReader(tmp_path / "empty.mp4")
    (tmp_path / "junk.mp4").write_bytes(b"this is not a video at all" * 100)
    with pytest.raises(SimtError):
        VideoReader(tmp_path / "junk.mp4")


def test_truncated_video_is_an_error(ramp_video: Path, tmp_path: Path) -> None:
    data = ramp_video.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(VideoError):
        with VideoReader(cut) as r:
            for _ in r.iter_samples(np.array([[1, 1]])):
                pass


def test_an_mp4_cut_before_its_index_says_so(ramp_video: Path, tmp_path: Path) -> None:
    # a recorder stopped early writes the frames but not the 'moov' index after them; FFmpeg
    # only says "invalid data", the error names the cause
    data = ramp_video.read_bytes()
    assert data.find(b"moov") > data.find(b"mdat")  # the muxer's default: index at the end
    cut = tmp_path / "cut_early.mp4"
    cut.write_bytes(data[: data.find(b"mdat") + 200])
    with pytest.raises(VideoError, match=r"truncated.*'mdat'.*before its index"):
        VideoReader(cut)
    # the frames complete, the index missing
    moov_at = data.find(b"moov") - 4
    no_index = tmp_path / "no_index.mp4"
    no_index.write_bytes(data[:moov_at])
    with pytest.raises(VideoError, match="no index"):
        VideoReader(no_index)
    # not an MP4 at all: FFmpeg's own message
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"this is not a video at all" * 100)
    with pytest.raises(VideoError, match=r"cannot open video junk\.mp4") as err:
        VideoReader(junk)
    assert "moov" not in str(err.value)


def test_pixels_outside_frame_rejected(ramp_video: Path) -> None:
    with VideoReader(ramp_video) as r, pytest.raises(VideoError, match="outside"):
        next(iter(r.iter_samples(np.array([[96, 0]]))))


def write_rgb_video(path: Path, frames: np.ndarray, pix_fmt: str = "yuv420p") -> None:
    """Encode RGB frames, shape (n, h, w, 3) uint8 (libx264, near lossless)."""
    n, h, w, _ = frames.shape
    with av.open(str(path), mode="w") as out:
        st: Any = out.add_stream("libx264", rate=30)
        st.width, st.height, st.pix_fmt = w, h, pix_fmt
        st.options = {"crf": "4", "preset": "ultrafast"}
        st.time_base = Fraction(1, 30)
        for i in range(n):
            vf = av.VideoFrame.from_ndarray(frames[i], format="rgb24")
            vf.pts = i
            for pkt in st.encode(vf):
                out.mux(pkt)
        for pkt in st.encode():
            out.mux(pkt)


@pytest.mark.parametrize("pix_fmt", ["yuv420p", "yuv444p"])
def test_chroma_cue_sees_a_car_with_the_pavements_luma(tmp_path: Path, pix_fmt: str) -> None:
    """A blue patch whose luma equals the grey pavement: luma cannot tell them apart, chroma can."""
    n, h, w = 6, 64, 96
    grey = (100, 100, 100)
    blue = (40, 100, 238)  # BT.601 luma 0.299 R + 0.587 G + 0.114 B = 98.8, like the grey
    fr = np.empty((n, h, w, 3), np.uint8)
    fr[:] = grey
    fr[:, 16:32, 40:64] = blue
    p = tmp_path / f"blue_{pix_fmt}.mp4"
    write_rgb_video(p, fr, pix_fmt)
    uv = np.array([[50, 24], [10, 10], [39, 24], [64, 24], [52, 13], [52, 34]])
    with VideoReader(p) as r:
        got = np.stack(list(r.iter_samples(uv, chroma=True)))
    assert got.shape == (n, 2 * uv.shape[0])
    luma, chroma = got[:, : uv.shape[0]].astype(int), got[:, uv.shape[0] :].astype(int)
    assert np.abs(luma[:, 0] - luma[:, 1]).max() <= 4  # the same luma ...
    assert chroma[:, 0].min() >= 60  # ... very different chroma
    # pavement and pixels just outside the patch (the subsampled planes are indexed right;
    # the RGB to 4:2:0 conversion itself blurs chroma by a pixel vertically)
    assert chroma[:, 1:].max() <= 6
    # luma-only samples are unchanged by the option
    with VideoReader(p) as r:
        plain = np.stack(list(r.iter_samples(uv)))
    assert np.array_equal(plain, got[:, : uv.shape[0]])


def test_chroma_of_a_grey_video_is_zero(ramp_video: Path) -> None:
    with VideoReader(ramp_video) as r:
        got = np.stack(list(r.iter_samples(np.array([[5, 5], [70, 15]]), chroma=True)))
    assert got.shape == (40, 4)
    assert got[:, 2:].max() <= 3


@pytest.mark.parametrize("fmt", ["yuv420p", "nv12", "nv21", "yuv422p", "yuv444p"])
def test_chroma_sampler_reads_planar_and_interleaved_chroma(fmt: str) -> None:
    from jobs.video_io import _ChromaSampler

    rgb = np.full((48, 64, 3), 100, np.uint8)
    rgb[8:24, 16:40] = (40, 100, 238)
    frame = av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format=fmt)
    uv = np.array([[20, 12], [38, 22], [5, 5], [50, 40], [14, 12], [42, 12]])
    out = np.zeros(len(uv), np.uint8)
    sampler = _ChromaSampler(frame, uv[:, 0], uv[:, 1])
    assert sampler.fits(frame)
    sampler.sample(frame, out)
    assert out[:2].min() >= 60  # inside the blue patch
    assert out[2:].max() <= 6  # grey, and two pixels left and right of the patch


def test_stream_sources_are_recognised_and_named_without_credentials() -> None:
    from jobs.video_io import is_stream, stream_name

    for s in ("rtsp://cam/1", "tcp://127.0.0.1:9000", "udp://@:1234", "https://x/y.mp4", "-"):
        assert is_stream(s)
    for s in ("clip.mp4", "/data/rtsp.mp4", Path("a/b.mkv"), "C:/video.mp4"):
        assert not is_stream(s)
    assert stream_name("rtsp://admin:secret@10.0.0.5:554/ch1") == "rtsp://10.0.0.5:554/ch1"
    assert stream_name("tcp://127.0.0.1:9000") == "tcp://127.0.0.1:9000"
    assert stream_name("clip.mp4") == "clip.mp4"


def test_a_tcp_stream_gives_the_files_samples(ramp_video: Path) -> None:
    import time

    from services import tcp_stream

    uv = np.array([[5, 5], [70, 15], [90, 60]])
    with VideoReader(ramp_video) as r:
        want = np.stack(list(r.iter_samples(uv)))
    with tcp_stream(ramp_video) as url:
        for _ in range(50):  # until ffmpeg listens
            try:
                reader = VideoReader(url, timeout_s=5)
                break
            except VideoError:
                time.sleep(0.1)
        else:
            pytest.fail(f"cannot connect to {url}")
        with reader:
            assert reader.stream and reader.expected_frames == 0
            assert (reader.width, reader.height) == (96, 64)
            got = np.stack(list(reader.iter_samples(uv)))
            assert reader.stream_error is None
    assert np.array_equal(got, want)


def test_an_unreachable_stream_is_a_clear_error() -> None:
    from services import free_port

    port = free_port()
    with pytest.raises(VideoError, match=r"cannot open stream tcp://127\.0\.0\.1") as exc:
        VideoReader(f"tcp://user:secret@127.0.0.1:{port}", timeout_s=2)
    assert "secret" not in str(exc.value)  # the URL's credentials never reach a message
